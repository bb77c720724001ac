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
from thesis_rl.core.stats import Estimate
from thesis_rl.repro.claims import (
    CHECK_FAILED,
    INCONCLUSIVE,
    NOT_REPRODUCED,
    REPRODUCED,
    SMALLER,
    VERDICTS,
    Claim,
    checks_of,
    export_dir,
    load_all,
    runs_needed_text,
    verdict,
    verdict_label,
)


def _row(c: Claim, checks: dict[str, Claim]) -> dict[str, Any]:
    """One claim as a flat record (the columns of :func:`table` and of the CSV export)."""
    unit = f" {c.unit}" if c.unit else ""
    return {
        "claim": c.id,
        "source": c.source,
        "thesis says": c.statement,
        "kind": c.kind,
        "thesis value": "" if c.thesis_value is None else f"{c.thesis_value:g}{unit}",
        "ours (95 % CI)": f"{c.ours.value:.3g} [{c.ours.low:.3g}, {c.ours.high:.3g}]{unit}",
        "n": c.ours.n,
        "scale": c.scale,
        "verdict": verdict_label(c, checks),
        "depends on the reading": c.depends_on_reading,
        "runs needed": runs_needed_text(c),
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
            "scale",
            "verdict",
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
_CSS = """
<style>
.sc-wrap{overflow-x:auto;margin-bottom:1.5em}
table.scorecard{min-width:1100px;width:100%;font-size:0.84em;border-collapse:collapse;word-break:normal;
  overflow-wrap:normal;hyphens:none}
table.scorecard td,table.scorecard th{vertical-align:top;padding:5px 7px;
  border-bottom:1px solid #8884;text-align:left}
table.scorecard td.sc-num,table.scorecard td.sc-nowrap{white-space:nowrap}
table.scorecard small{opacity:.75}
.sc-badge{display:inline-block;padding:1px 8px;border-radius:10px;font-size:.85em;font-weight:600;
  white-space:nowrap;line-height:1.6}
.sc-prov{display:inline-block;padding:0 6px;border:1px solid currentColor;border-radius:10px;
  font-size:.75em;white-space:nowrap;opacity:.8;margin-top:2px}
.sc-bar{display:flex;height:14px;border-radius:4px;overflow:hidden;min-width:200px;max-width:420px}
.sc-bar span{display:block;height:100%}
table.sc-summary td{padding:3px 8px;vertical-align:middle;white-space:nowrap}
.scorecard details summary{cursor:pointer;white-space:nowrap}
</style>
"""


def _badge(v: str) -> str:
    bg, fg = _COLOURS[v]
    return f"<span class='sc-badge' style='background:{bg};color:{fg}'>{v}</span>"


def _fmt(e: Estimate, unit: str) -> str:
    return f"{e.value:.4g}{unit}<br><small>[{e.low:.4g}, {e.high:.4g}], n&nbsp;=&nbsp;{e.n}</small>"


def html(directory: str | os.PathLike | None = None) -> str:
    """The scorecard as HTML, per chapter: a verdict summary (badges, a stacked bar), then a table.

    Each row: the thesis's words and source, the thesis's number, ours with its 95 % CI, a verdict
    badge (marked provisional below paper scale), the scale, the reading used, and the other
    readings collapsed. Implementation checks (kind ``check``) are summarised apart from thesis
    claims.
    """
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

    def summary_row(label: str, group: list[Claim]) -> str:
        counts = Counter(verdict(c, checks) for c in group)
        badges = " ".join(f"{_badge(v)}&nbsp;{counts[v]}" for v in VERDICTS if counts[v])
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
            f"<td>{badges}</td><td><small>{prov} provisional</small></td></tr>"
        )

    rows = []
    for ch, group in by_chapter.items():
        thesis = [c for c in group if c.kind != "check"]
        own_checks = [c for c in group if c.kind == "check"]
        if thesis:
            rows.append(summary_row(_CHAPTERS.get(ch, ch), thesis))
        if own_checks:
            rows.append(summary_row(f"{_CHAPTERS.get(ch, ch)}: implementation checks", own_checks))
    scales = ", ".join(
        f"{n} at {s} scale" for s, n in sorted(Counter(c.scale for c in recs).items())
    )
    parts = [
        _CSS,
        f"<p><b>{len(recs)} records</b> ({scales}).</p>",
        "<div class='sc-wrap'><table class='sc-summary'><tr><th>chapter</th><th>claims</th>"
        "<th>verdicts</th><th></th><th></th></tr>" + "".join(rows) + "</table></div>",
    ]
    head = (
        "<tr><th style='width:25%'>the thesis says</th><th style='width:9%'>thesis's number</th>"
        "<th style='width:11%'>ours (95&nbsp;% CI)</th><th style='width:12%'>verdict</th>"
        "<th style='width:6%'>scale</th><th style='width:22%'>reading used</th>"
        "<th style='width:15%'>other readings</th></tr>"
    )
    for ch, group in by_chapter.items():
        body = []
        for c in group:
            unit = f" {c.unit}" if c.unit else ""
            thesis_num = "&mdash;" if c.thesis_value is None else f"{c.thesis_value:g}{esc(unit)}"
            v = verdict(c, checks)
            prov = "<br><span class='sc-prov'>provisional</span>" if c.provisional else ""
            if c.depends_on_reading:
                prov += "<br><span class='sc-prov'>depends on the reading</span>"
            needed = runs_needed_text(c)
            if needed:
                prov += f"<br><small>{needed} would decide it</small>"
            if v == CHECK_FAILED:
                failed = [
                    k for k in c.checks if k not in checks or verdict(checks[k]) != REPRODUCED
                ]
                prov += f"<br><small>rests on {esc(', '.join(failed))}</small>"
            reading = (f"<b>{esc(c.reading)}</b><br>" if c.reading else "") + esc(c.measure)
            if c.note:
                reading += f"<br><small>{esc(c.note)}</small>"
            if c.other_readings:
                items = "".join(
                    f"<li><b>{esc(r.name)}</b>: {_fmt(r.ours, esc(unit))} "
                    f"{_badge(c.reading_verdict(r))}"
                    + (f"<br><small>{esc(r.measure)}</small>" if r.measure else "")
                    + (f"<br><small>{esc(r.note)}</small>" if r.note else "")
                    + "</li>"
                    for r in c.other_readings
                )
                others = (
                    f"<details><summary>{len(c.other_readings)} other reading"
                    f"{'s' if len(c.other_readings) > 1 else ''}</summary>"
                    f"<ul>{items}</ul></details>"
                )
            else:
                others = "<small>none</small>"
            body.append(
                "<tr>"
                f"<td>{esc(c.statement)}<br><small>{esc(c.source)} &middot; {esc(c.kind)} &middot; "
                f"<code>{esc(c.id)}</code></small></td>"
                f"<td class='sc-num'>{thesis_num}</td>"
                f"<td class='sc-num'>{_fmt(c.ours, esc(unit))}</td>"
                f"<td class='sc-nowrap'>{_badge(v)}{prov}</td>"
                f"<td class='sc-nowrap'>{esc(c.scale)}</td>"
                f"<td>{reading}</td>"
                f"<td>{others}</td>"
                "</tr>"
            )
        parts.append(
            f"<h3>{esc(_CHAPTERS.get(ch, ch))}</h3><div class='sc-wrap'><table class='scorecard'>"
            + head
            + "".join(body)
            + "</table></div>"
        )
    return "\n".join(parts)
