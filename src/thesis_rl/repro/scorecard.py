"""The reproduction scorecard: every recorded claim as a table, an HTML page and a JSON/CSV export.

Reads the records that chapters write with :func:`thesis_rl.repro.claims.record`; verdicts are
computed by :func:`thesis_rl.repro.claims.verdict`, never stored by hand.
"""

from __future__ import annotations

import csv
import dataclasses
import io
import json
import os
from pathlib import Path
from typing import Any

from thesis_rl.core.results import atomic_write_text
from thesis_rl.core.stats import Estimate, interval_kind
from thesis_rl.repro.claims import (
    CHECK_FAILED,
    INCONCLUSIVE,
    NOT_REPRODUCED,
    REPRODUCED,
    SMALLER,
    VERDICTS,
    Claim,
    checks_of,
    claims_dir,
    detectable,
    export_dir,
    load_all,
    runs_needed_text,
    verdict,
    verdict_label,
)
from thesis_rl.repro.scorecard_assets import CSS, JS


def _row(c: Claim, checks: dict[str, Claim]) -> dict[str, Any]:
    """One claim as a flat record (the columns of :func:`table` and of the CSV export)."""
    unit = f" {c.unit}" if c.unit else ""
    smallest = detectable(c)
    return {
        "claim": c.id,
        "source": c.source,
        "thesis says": c.statement,
        "kind": c.kind,
        "thesis value": "" if c.thesis_value is None else f"{c.thesis_value:g}{unit}",
        "ours (95 % CI)": f"{c.ours.value:.3g} [{c.ours.low:.3g}, {c.ours.high:.3g}]{unit}",
        "n": c.ours.n,
        "interval": interval_kind(c.ours),
        "equal by construction": c.identical,
        "scale": c.scale,
        "verdict": verdict_label(c, checks),
        "depends on the reading": c.depends_on_reading,
        "runs needed": runs_needed_text(c),
        "smallest detectable": "" if smallest is None else f"±{smallest:.3g}{unit}",
    }


def table(directory: str | os.PathLike | None = None):
    """All recorded claims as a ``pandas.DataFrame`` (one row per claim), for the scorecard page."""
    import pandas as pd

    recs = load_all(directory)
    checks = checks_of(recs)
    return pd.DataFrame(
        [_row(c, checks) for c in recs],
        columns=[
            "claim",
            "source",
            "thesis says",
            "kind",
            "thesis value",
            "ours (95 % CI)",
            "n",
            "interval",
            "scale",
            "verdict",
            "equal by construction",
            "depends on the reading",
            "runs needed",
        ],
    )


def export(
    out_dir: str | os.PathLike | None = None, directory: str | os.PathLike | None = None
) -> tuple[Path, Path]:
    """Write every record to ``out_dir`` as ``claims.json`` and ``claims.csv``.

    ``claims.json`` holds the full records, ``claims.csv`` one row per claim. Both files are
    written atomically; returns their paths. ``out_dir`` defaults to
    :func:`~thesis_rl.repro.claims.export_dir`.
    """
    out = Path(out_dir) if out_dir is not None else export_dir()
    recs = load_all(directory)
    checks = checks_of(recs)
    docs = []
    for c in recs:
        doc = dataclasses.asdict(c)
        doc["verdict"] = verdict(c, checks)
        doc["verdict_label"] = verdict_label(c, checks)
        doc["provisional"] = c.provisional
        doc["depends_on_reading"] = c.depends_on_reading
        doc["runs_needed"] = runs_needed_text(c)
        for r, rd in zip(c.other_readings, doc["other_readings"]):
            rd["verdict"] = c.reading_verdict(r)
        docs.append(doc)
    json_path = atomic_write_text(out / "claims.json", json.dumps(docs, indent=1, sort_keys=True))
    fields = [
        "id",
        "source",
        "kind",
        "statement",
        "thesis_value",
        "unit",
        "null",
        "direction",
        "value",
        "ci_low",
        "ci_high",
        "n",
        "scale",
        "verdict",
        "provisional",
        "depends_on_reading",
        "runs_needed",
        "checks",
        "reading",
        "measure",
        "other_readings",
        "note",
    ]
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=fields, lineterminator="\n")
    w.writeheader()
    for c in recs:
        w.writerow(
            {
                "id": c.id,
                "source": c.source,
                "kind": c.kind,
                "statement": c.statement,
                "thesis_value": "" if c.thesis_value is None else c.thesis_value,
                "unit": c.unit,
                "null": c.null,
                "direction": c.direction,
                "value": c.ours.value,
                "ci_low": c.ours.low,
                "ci_high": c.ours.high,
                "n": c.ours.n,
                "scale": c.scale,
                "verdict": verdict(c, checks),
                "provisional": c.provisional,
                "depends_on_reading": c.depends_on_reading,
                "runs_needed": runs_needed_text(c),
                "checks": " ".join(c.checks),
                "reading": c.reading,
                "measure": c.measure,
                "other_readings": "; ".join(
                    f"{r.name}: {r.ours} -> {c.reading_verdict(r)}" for r in c.other_readings
                ),
                "note": c.note,
            }
        )
    csv_path = atomic_write_text(out / "claims.csv", buf.getvalue())
    return json_path, csv_path


_CHAPTERS = {"ch2": "Chapter 2", "ch3": "Chapter 3", "ch4": "Chapter 4", "ch5": "Chapter 5"}
# badge colours (background, text): readable on the light and the dark theme alike
_COLOURS = {
    REPRODUCED: ("#1a7f37", "#ffffff"),
    SMALLER: ("#9a6700", "#ffffff"),
    INCONCLUSIVE: ("#6e7781", "#ffffff"),
    NOT_REPRODUCED: ("#cf222e", "#ffffff"),
    CHECK_FAILED: ("#8250df", "#ffffff"),
}
CHECK_WORDS = {REPRODUCED: "passes", NOT_REPRODUCED: "fails"}
"""How a validity check's verdict reads (a check passes or fails; it is not a thesis claim)."""


def _badge(v: str, check: bool = False) -> str:
    bg, fg = _COLOURS[v]
    word = CHECK_WORDS.get(v, v) if check else v
    return f"<span class='sc-badge' style='background:{bg};color:{fg}'>{word}</span>"


def _fmt(e: Estimate, unit: str) -> str:
    kind = interval_kind(e)
    kind = f", {kind}" if kind else ""
    return (
        f"{e.value:.3g}{unit} <small>[{e.low:.3g}, {e.high:.3g}], n&nbsp;=&nbsp;{e.n}{kind}</small>"
    )


def _seed_text(seeds: list[int]) -> str:
    """Seeds as the CLI's --seeds value: "0-9" for a range, else "0,3,7"."""
    seeds = sorted(set(seeds))
    if len(seeds) > 2 and seeds == list(range(seeds[0], seeds[-1] + 1)):
        return f"{seeds[0]}-{seeds[-1]}"
    return ",".join(map(str, seeds))


def commands(runs: dict[str, str]) -> list[str]:
    """The ``thesis-rl run`` commands that regenerate the run files ``runs`` (paths under the
    project root). A file named by :func:`~thesis_rl.repro.experiments.run_file` in a folder named
    after a registered experiment gets that experiment's command, one per folder and scale;
    another file's command is the one stored in its metadata."""
    from thesis_rl.core.results import RunFileError, project_root, read_meta
    from thesis_rl.repro import experiments

    groups: dict[tuple[str, str, str], tuple[set, set]] = {}
    out: list[str] = []
    for path in runs:
        p = Path(path)
        try:
            variant, scale, seed = experiments.parse_run_file(p)
            exp = experiments.get(p.parent.name)
            known = variant in exp.variants(scale)
        except ValueError:
            known = False
        if known:
            key = (p.parent.name, scale, p.parent.parent.as_posix())
            variants, seeds = groups.setdefault(key, (set(), set()))
            variants.add(variant)
            seeds.add(seed)
            continue
        try:
            stored = read_meta(p if p.is_absolute() else project_root() / p).get("command")
        except (OSError, RunFileError, ValueError):
            stored = None
        if stored and stored not in out:
            out.append(str(stored))
    for (name, scale, folder), (variants, seeds) in sorted(groups.items()):
        chosen = "".join(f" --variant {v}" for v in sorted(variants))
        out.insert(
            0,
            f"thesis-rl run {name} --scale {scale} --out-dir {folder}{chosen} "
            f"--seeds {_seed_text(sorted(seeds))}",
        )
    return out


def _page_link(c: Claim, here: str) -> str:
    """A relative link from the page ``here`` (docname) to the page and section of ``c``."""
    import posixpath

    if not c.page:
        return ""
    rel = posixpath.relpath(c.page + ".html", posixpath.dirname(here) or ".")
    return rel + (f"#{c.section}" if c.section else "")


def _provenance(c: Claim, here: str, esc) -> str:
    """Where a claim was measured, the run files it rests on (with their commits) and the command
    that regenerates them, as the items of a definition list."""
    items = []
    link = _page_link(c, here)
    if link:
        title = c.page.rsplit("/", 1)[-1]
        items.append(f"<dt>measured on</dt><dd><a href='{esc(link)}'>{esc(title)}</a></dd>")
    if c.runs:
        folders: dict[str, list[str]] = {}
        for path, commit in c.runs.items():
            folders.setdefault(str(Path(path).parent.as_posix()), []).append(commit[:7] or "?")
        files = "; ".join(
            f"{len(cs)} in <code>{esc(f)}/</code> (commit{'s' if len(set(cs)) > 1 else ''} "
            f"{esc(', '.join(sorted(set(cs))))})"
            for f, cs in folders.items()
        )
        items.append(f"<dt>run files</dt><dd>{files}</dd>")
        cmds = "".join(f"<li><code>{esc(x)}</code></li>" for x in commands(c.runs))
        if cmds:
            items.append(f"<dt>regenerate</dt><dd><ul>{cmds}</ul></dd>")
    else:
        items.append(
            f"<dt>runs</dt><dd>computed on that page while the book was built "
            f"({esc(c.scale)} scale); rebuild it to regenerate</dd>"
        )
    return "".join(items)


def _details(c: Claim, checks: dict[str, Claim], here: str, esc) -> str:
    """What opens below a claim's line: reading, checks, runs needed, notes, provenance."""
    unit = esc(f" {c.unit}" if c.unit else "")
    rows = [f"<dt>record</dt><dd><code>{esc(c.id)}</code> &middot; {esc(c.kind)}</dd>"]
    scale = esc(c.scale) + (" <span class='sc-tag'>provisional</span>" if c.provisional else "")
    rows.append(f"<dt>scale</dt><dd>{scale}</dd>")
    reading = (f"<b>{esc(c.reading)}</b>: " if c.reading else "") + esc(c.measure)
    rows.append(f"<dt>reading used</dt><dd>{reading}</dd>")
    if c.note:
        rows.append(f"<dt>note</dt><dd>{esc(c.note)}</dd>")
    if c.checks:
        lines = []
        for k in c.checks:
            chk = checks.get(k)
            state = (
                _badge(verdict(chk), check=True)
                if chk is not None
                else "<small>not recorded</small>"
            )
            lines.append(f"<li><code>{esc(k)}</code> {state}</li>")
        rows.append(f"<dt>rests on</dt><dd><ul>{''.join(lines)}</ul></dd>")
    smallest = detectable(c)
    if smallest is not None:
        rows.append(
            f"<dt>smallest detectable effect</dt><dd>about ±{smallest:.3g}{unit} "
            "(80 % power, α = 0.05, from the interval's width and n)</dd>"
        )
    needed = runs_needed_text(c)
    if needed:
        rows.append(f"<dt>runs needed to decide</dt><dd>{needed}, if the spread stays</dd>")
    if c.other_readings:
        items = "".join(
            f"<li><b>{esc(r.name)}</b>: {_fmt(r.ours, unit)} {_badge(c.reading_verdict(r))}"
            + (f"<br><small>{esc(r.measure)}</small>" if r.measure else "")
            + (f"<br><small>{esc(r.note)}</small>" if r.note else "")
            + "</li>"
            for r in c.other_readings
        )
        rows.append(f"<dt>other readings</dt><dd><ul>{items}</ul></dd>")
    rows.append(_provenance(c, here, esc))
    return f"<div class='sc-more'><dl>{''.join(rows)}</dl></div>"


def claim_line(c: Claim, checks: dict[str, Claim], here: str = "book/06b_scorecard") -> str:
    """One claim as a line that opens on demand (an HTML ``details``): the verdict badge, the
    thesis's words and source, the thesis's number, ours with its 95 % CI; below it, the reading,
    checks, runs needed, other readings and provenance. ``here`` is the page it is shown on (for
    the relative link to the page that measured it)."""
    import html as html_lib

    esc = html_lib.escape
    unit = esc(f" {c.unit}" if c.unit else "")
    v = verdict(c, checks)
    tags = ""
    if c.provisional:
        tags += " <span class='sc-tag'>provisional</span>"
    if c.depends_on_reading:
        tags += " <span class='sc-tag'>depends on the reading</span>"
    thesis_num = "" if c.thesis_value is None else f"<small>thesis</small> {c.thesis_value:g}{unit}"
    return (
        f"<details class='sc-claim' data-chapter='{esc(c.id.split('.')[0])}' "
        f"data-verdict='{esc(v)}' data-kind='{esc(c.kind)}'>"
        f"<summary><span class='sc-v'>{_badge(v, check=c.kind == 'check')}{tags}</span>"
        f"<span class='sc-s'>{esc(c.statement)} <small>{esc(c.source)}</small>"
        + (f"<br><small class='sc-why'>{esc(c.identical)}</small>" if c.identical else "")
        + "</span>"
        f"<span class='sc-n'><span class='sc-num'>{thesis_num}</span>"
        f"<span class='sc-num'><small>ours</small> {_fmt(c.ours, unit)}</span></span></summary>"
        + _details(c, checks, here, esc)
        + "</details>"
    )


def html(directory: str | os.PathLike | None = None, here: str = "book/06b_scorecard") -> str:
    """The scorecard as HTML: a verdict summary per chapter (badges, a stacked bar), filters by
    chapter and verdict (plain JavaScript, no network), then one line per claim that opens on
    demand (:func:`claim_line`). Implementation checks (kind ``check``) are counted apart from
    thesis claims. ``here`` is the page's docname, for relative links."""
    import html as html_lib
    from collections import Counter

    recs = load_all(directory)
    if not recs:
        return ""
    checks = checks_of(recs)
    esc = html_lib.escape
    by_chapter: dict[str, list[Claim]] = {}
    for c in recs:
        by_chapter.setdefault(c.id.split(".")[0], []).append(c)

    def summary_row(label: str, group: list[Claim], check: bool = False) -> str:
        counts = Counter(verdict(c, checks) for c in group)
        badges = " ".join(
            f"<span class='sc-count'>{_badge(v, check)}&nbsp;{counts[v]}</span>"
            for v in VERDICTS
            if counts[v]
        )
        bar = "".join(
            f"<span title='{v}: {counts[v]}' style='width:{100 * counts[v] / len(group):.1f}%;"
            f"background:{_COLOURS[v][0]}'></span>"
            for v in VERDICTS
            if counts[v]
        )
        prov = sum(c.provisional for c in group)
        return (
            f"<tr><td><b>{esc(label)}</b></td><td>{len(group)}</td>"
            f"<td><div class='sc-bar'>{bar}</div></td>"
            f"<td>{badges} <small class='sc-count'>&middot; {prov} provisional</small></td></tr>"
        )

    rows = []
    for ch, group in by_chapter.items():
        thesis = [c for c in group if c.kind != "check"]
        own_checks = [c for c in group if c.kind == "check"]
        if thesis:
            rows.append(summary_row(_CHAPTERS.get(ch, ch), thesis))
        if own_checks:
            rows.append(summary_row(f"{_CHAPTERS.get(ch, ch)}: checks", own_checks, True))
    scales = ", ".join(
        f"{n} at {s} scale" for s, n in sorted(Counter(c.scale for c in recs).items())
    )
    present = Counter(verdict(c, checks) for c in recs)

    def button(key: str, value: str, label: str) -> str:
        pressed = "true" if value == "all" else "false"
        return (
            f"<button type='button' data-key='{key}' data-value='{esc(value)}' "
            f"aria-pressed='{pressed}'>{esc(label)}</button>"
        )

    filters = (
        "<div class='sc-filters'><span class='sc-label'>chapter</span>"
        + button("chapter", "all", "all")
        + "".join(button("chapter", ch, _CHAPTERS.get(ch, ch)) for ch in by_chapter)
        + "<span class='sc-label'>verdict</span>"
        + button("verdict", "all", "all")
        + "".join(button("verdict", v, f"{v} ({present[v]})") for v in VERDICTS if present[v])
        + "</div>"
    )
    head = (
        "<div class='sc-head'><span>verdict</span><span>the thesis says</span>"
        "<span>thesis's number</span><span>ours (95&nbsp;% CI)</span></div>"
    )
    parts = [
        "<div class='sc'>",
        CSS,
        f"<p><b>{len(recs)} records</b> ({scales}).</p>",
        "<div class='sc-wrap'><table class='sc-summary'><tr><th>chapter</th><th>claims</th>"
        "<th>verdicts</th><th></th></tr>" + "".join(rows) + "</table></div>",
        filters,
    ]
    for ch, group in by_chapter.items():
        lines = "".join(claim_line(c, checks, here) for c in group)
        parts.append(
            f"<div class='sc-group' data-chapter='{esc(ch)}'>"
            f"<h3>{esc(_CHAPTERS.get(ch, ch))}</h3>{head}{lines}</div>"
        )
    parts += [JS, "</div>"]
    return "\n".join(parts)


HEADLINES = (
    ("Table 3.1", ("ch3.table3_1.",), "Dyna-PPO improves on PPO, more so with the confidence gate"),
    ("Fig. 3.6", ("ch3.fig3_6.",), "the ±σ gate improves on Dyna-PPO without it (Hopper)"),
    ("Fig. 4.9", ("ch4.fig4_9.",), "PPO learns better from VAE/GAN codes than from VAE codes"),
    ("Fig. 4.11", ("ch4.fig4_11.",), "the VAE scores better than VAE/GAN on dSprites' metric"),
    (
        "Figs. 5.2-5.3",
        ("ch5.fig5_2.", "ch5.fig5_3."),
        "an entropy-adaptive learning rate adapts faster than static ones",
    ),
)
"""The thesis's headline results for the preface, each as (its figure or table, the prefixes of
the claim ids that measure it, what the thesis claims there)."""


def headline_groups(recs: list[Claim], checks: dict[str, Claim]) -> list[dict[str, Any]]:
    """Each of :data:`HEADLINES` with the records that measure it: ``label``, ``says``,
    ``claims`` (the records), ``counts`` (verdict -> count) and ``sentence`` (its verdicts
    counted in words, as the preface and the replication report say them)."""
    from collections import Counter

    out = []
    for label, prefixes, says in HEADLINES:
        group = [c for c in recs if c.id.startswith(prefixes)]
        counts = Counter(verdict(c, checks) for c in group)
        if not group:
            sentence = "not measured in this build."
        else:
            parts = [f"{counts[v]} {v}" for v in VERDICTS if counts[v]]
            scales = sorted({c.scale for c in group})
            sentence = (
                f"of {len(group)} measured claim{'s' if len(group) > 1 else ''}, "
                + ", ".join(parts)
                + f" ({', '.join(scales)} scale)."
            )
        counts = {v: counts[v] for v in VERDICTS if counts[v]}
        out.append(
            {"label": label, "says": says, "claims": group, "counts": counts, "sentence": sentence}
        )
    return out


def headlines(directory: str | os.PathLike | None = None, here: str = "book/00_preface") -> str:
    """The answer first: for each of :data:`HEADLINES`, its verdicts counted in one sentence
    (:func:`headline_groups`), a link to the page that measured it, and its claims as
    :func:`claim_line` lines. Read from the claim records; a headline with no record says it was
    not measured in this build."""
    import html as html_lib

    esc = html_lib.escape
    recs = load_all(directory) if Path(directory or claims_dir()).is_dir() else []
    checks = checks_of(recs)
    out = ["<div class='sc'>", CSS]
    for h in headline_groups(recs, checks):
        group = h["claims"]
        target = _page_link(group[0], here) if group else ""
        link = f" <a href='{esc(target)}'>Read it</a>." if target else ""
        lines = "".join(claim_line(c, checks, here) for c in group)
        out.append(
            f"<div class='sc-group'><p><b>{esc(h['label'])}</b> &middot; {esc(h['says'])}: "
            f"{esc(h['sentence'])}{link}</p>{lines}</div>"
        )
    out.append("</div>")
    return "\n".join(out)
