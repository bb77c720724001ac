"""The replication report as HTML (printed to PDF by ``make report``) and as terminal text.

Renders an :class:`~thesis_rl.repro.replication.Article` in the sections of a ReScience C
replication: metadata, abstract, introduction, methods, results, discussion, reproducibility,
references. The page is self-contained (its CSS inline, its figures copied beside it) and lays
out for A4 print: figures and table rows are kept whole across page breaks.
"""

from __future__ import annotations

import html as html_lib
import shutil
import textwrap
from pathlib import Path

from thesis_rl.core.stats import interval_kind
from thesis_rl.repro import scorecard
from thesis_rl.repro.claims import VERDICTS, Claim, verdict
from thesis_rl.repro.replication import Article, Headline, what_would_decide
from thesis_rl.repro.scorecard import CHECK_WORDS

esc = html_lib.escape
TITLE = (
    "[Re] Towards Data Efficiency on Model-Based Reinforcement Learning: "
    "Model Confidence and Representation"
)
FIGURE_DIR = "figures"
"""Where, beside the HTML, the figures' image files are copied."""

CSS = """
@page { size: A4; margin: 16mm 15mm 18mm 15mm; }
html { font: 10pt/1.34 "DejaVu Serif", Georgia, serif; color: #1b1b1b; background: #fff; }
body { margin: 0; }
article { max-width: 180mm; margin: 0 auto; padding: 0 4mm; }
h1 { font-size: 17pt; line-height: 1.2; margin: 0 0 2mm; }
h2 { font-size: 13pt; margin: 7mm 0 2mm; border-bottom: 1px solid #bbb; break-after: avoid; }
h3 { font-size: 11pt; margin: 4mm 0 1.5mm; break-after: avoid; break-inside: avoid; }
p, li { text-align: left; hyphens: auto; overflow-wrap: anywhere; }
.meta { display: grid; grid-template-columns: 30mm 1fr; gap: 0.5mm 3mm; font-size: 9pt;
  border: 1px solid #ccc; border-radius: 2mm; padding: 2mm 3mm; margin: 3mm 0; }
.meta dt { font-weight: bold; } .meta dd { margin: 0; overflow-wrap: anywhere; }
.abstract { font-size: 9.8pt; background: #f6f6f6; padding: 2mm 4mm; border-radius: 2mm; }
table { border-collapse: collapse; width: 100%; font-size: 8.8pt; margin: 2mm 0 3mm;
  table-layout: fixed; }
th, td { border-bottom: 1px solid #ddd; padding: 1mm 1.5mm; vertical-align: top;
  text-align: left; overflow-wrap: anywhere; }
tr { break-inside: avoid; }
th { background: #efefef; }
.v { display: inline-block; padding: 0 1.5mm; border-radius: 1mm; color: #fff;
  font: bold 8pt sans-serif; white-space: nowrap; }
figure { break-inside: avoid; margin: 3mm 0; text-align: center; }
figure img { max-width: 100%; max-height: 72mm; }
figcaption { font-size: 8.8pt; text-align: left; }
.small, .small li { font-size: 8.4pt; }
blockquote { margin: 2mm 0 2mm 4mm; padding-left: 3mm; border-left: 2px solid #999; }
code { font: 8.3pt "DejaVu Sans Mono", monospace; overflow-wrap: anywhere; }
ul { padding-left: 5mm; margin: 1mm 0; }
@media screen and (max-width: 600px) {
  article { padding: 0 3mm; } .meta { grid-template-columns: 1fr; }
  table { font-size: 7.5pt; } .v { white-space: normal; }
}
"""


def _badge(v: str, check: bool = False) -> str:
    """A verdict as a small badge, in the scorecard's colours (its own CSS class: the report
    does not load the scorecard's stylesheet)."""
    bg, fg = scorecard._COLOURS[v]
    word = CHECK_WORDS.get(v, v) if check else v
    return f"<span class='v' style='background:{bg};color:{fg}'>{esc(word)}</span>"


def _num(x: float) -> str:
    return f"{x:.3g}"


def _unit(c: Claim) -> str:
    return f" {c.unit}" if c.unit else ""


def _ours(c: Claim) -> str:
    return f"{_num(c.ours.value)} [{_num(c.ours.low)}, {_num(c.ours.high)}]{_unit(c)}"


def _counts_text(counts: dict[str, int]) -> str:
    return ", ".join(f"{n} {v}" for v, n in counts.items())


def abstract(a: Article) -> list[str]:
    """The abstract as paragraphs of plain text: the verdicts counted, then each headline's
    sentence (the preface's)."""
    n = len(a.thesis_claims)
    passed, n_checks = a.check_counts
    first = (
        f"We re-ran the experiments of Nagata (2022) with an independent implementation and "
        f"judged each of its {n} quantitative claims by one rule, fixed before the runs were "
        f"read: {_counts_text(a.counts)}. The verdicts rest on {n_checks} validity checks of "
        f"our own (a model that beats copying the state, an agent that learns the task, a "
        f"known result of the literature), of which {passed} pass; a claim whose check fails "
        f"is not judged. The numbers come from a {a.scale}-scale build."
    )
    heads = [f"{h.label}, {h.says}: {h.sentence}" for h in a.headlines]
    return [first, *heads]


def _intro(a: Article) -> str:
    parts = [
        "<p>The thesis asks how a reinforcement-learning agent can learn from fewer "
        "interactions with its environment, along two lines. Chapter 3 lets PPO learn from "
        "a learned transition model (Dyna-PPO, Algorithm 1) and admits the model's "
        "simulated transitions only when the model is confident, as judged by the spread of "
        "its Monte-Carlo-dropout predictions (§3.2). Chapter 4 asks which learned "
        "representation serves a downstream agent: codes of a VAE or of a VAE/GAN, on "
        "CarRacing (§4.3) and on the dSprites disentanglement benchmark (§4.4). Chapter 5 "
        "sketches an entropy-adaptive learning rate on a bandit (§5.1). Its headline claims, "
        "in its own words:</p><ul>"
    ]
    for h in a.headlines:
        quotes = "".join(
            f"<li>&ldquo;{esc(c.statement)}&rdquo; <small>({esc(c.source)})</small></li>"
            for c in h.claims
            if c.kind != "check"
        )
        parts.append(
            f"<li><b>{esc(h.label)}</b>: {esc(h.says)}.<ul class='small'>{quotes}</ul></li>"
        )
    parts.append(
        "</ul><p>Each claim is measured as an effect with a 95&nbsp;% interval over "
        "independent runs and judged by the book's rule: <i>reproduced</i> when the interval "
        "lies on the thesis's side of no effect (and, for a number, covers it or exceeds it), "
        "<i>not reproduced</i> when it excludes the thesis's effect, <i>inconclusive</i> when "
        "it cannot tell, and <i>model check failed</i> when a part the claim rests on does "
        "not work.</p>"
    )
    return "".join(parts)


def _methods(h: Headline, a: Article) -> str:
    out = [f"<h3>{esc(h.label)}: {esc(h.says)}</h3>"]
    if h.experiments:
        items = "".join(
            f"<li><code>{esc(e.name)}</code>, {esc(e.where)}: {esc(e.description)}. "
            f"{e.files} run files at {esc(', '.join(e.scales))} scale; "
            f"variants {esc(', '.join(e.variants))}; seeds {esc(_seeds(e.seeds))}; "
            f"{e.cpu_hours:.1f} CPU-hours.</li>"
            for e in h.experiments
        )
        out.append(f"<p><b>What was run.</b></p><ul class='small'>{items}</ul>")
    else:
        out.append(
            "<p><b>What was run.</b> Computed on its page while the book was built, at "
            f"{esc(a.scale)} scale (no stored runs).</p>"
        )
    measured = [c for c in h.claims if c.kind != "check"]
    same: dict[tuple[str, str], list[str]] = {}
    for c in measured:
        same.setdefault((c.reading, c.measure), []).append(c.id.split(".", 1)[1])
    lines = "".join(
        f"<li><b>{esc(', '.join(ids))}</b>: "
        + (f"<i>{esc(reading)}</i>: " if reading else "")
        + f"{esc(measure)}</li>"
        for (reading, measure), ids in same.items()
    )
    out.append(f"<p><b>The primary reading.</b></p><ul class='small'>{lines}</ul>")
    names = list(dict.fromkeys(r.name for c in measured for r in c.other_readings))
    if names:
        lines = "".join(f"<li>{esc(n)}</li>" for n in names)
        out.append(
            "<p><b>Other readings</b>, each judged by the same rule (their verdicts are "
            f"counted in the results):</p><ul class='small'>{lines}</ul>"
        )
    out.append(_checks(h, a))
    ambiguous = [c for c in measured if c.depends_on_reading]
    if ambiguous:
        names = ", ".join(esc(c.id.split(".", 1)[1]) for c in ambiguous)
        out.append(
            f"<p><b>Where the thesis is ambiguous.</b> The verdict of {names} changes with the "
            "reading: the thesis does not fix it, so the primary reading above was chosen "
            "before the runs were read and the others are reported beside it.</p>"
        )
    return "".join(out)


def _checks(h: Headline, a: Article) -> str:
    ids = list(dict.fromkeys(k for c in h.claims for k in c.checks))
    if not ids:
        return "<p><b>Validity checks.</b> None: the claim needs no trained part.</p>"
    lines = []
    for k in ids:
        chk = a.checks.get(k)
        if chk is None:
            lines.append(f"<li><code>{esc(k)}</code>: not recorded</li>")
            continue
        lines.append(
            f"<li>{_badge(verdict(chk), check=True)} {esc(chk.statement)} "
            f"<small>(<code>{esc(k.split('.', 2)[-1])}</code>: {_ours(chk)}, "
            f"n = {chk.ours.n})</small></li>"
        )
    return f"<p><b>Validity checks.</b></p><ul class='small'>{''.join(lines)}</ul>"


def _seeds(seeds: tuple[int, ...]) -> str:
    """Seeds as the scorecard writes them (the CLI's ``--seeds`` value), or "none"."""
    return scorecard._seed_text(list(seeds)) if seeds else "none"


def _tally(c: Claim) -> dict[str, int]:
    """The verdicts of a claim's other readings, counted, in the verdicts' order."""
    n = [c.reading_verdict(r) for r in c.other_readings]
    return {v: n.count(v) for v in VERDICTS if n.count(v)}


def _other_counts(c: Claim) -> str:
    """The verdicts of a claim's other readings, counted, for its line of the results."""
    return f"<br>other readings: {esc(_counts_text(_tally(c)))}" if c.other_readings else ""


def _results(h: Headline, a: Article, figures: dict[str, str]) -> str:
    rows = "".join(
        f"<tr><td>{esc(c.source)}<br><small>{esc(c.id.split('.', 1)[1])}"
        f"{_other_counts(c)}</small></td>"
        f"<td>{'' if c.thesis_value is None else esc(f'{c.thesis_value:g}{_unit(c)}')}</td>"
        f"<td>{esc(_ours(c))}</td><td>{esc(interval_kind(c.ours) or 'exact')}, "
        f"n = {c.ours.n}</td><td>{_badge(verdict(c, a.checks))}</td></tr>"
        for c in h.claims
    )
    out = [
        f"<h3>{esc(h.label)}: {esc(h.sentence)}</h3>",
        "<table><colgroup><col style='width:30%'><col style='width:10%'>"
        "<col style='width:25%'><col style='width:17%'><col style='width:18%'></colgroup>"
        "<thead><tr><th>claim</th><th>thesis</th><th>ours (95 % CI)</th><th>interval</th>"
        f"<th>verdict</th></tr></thead>{rows}</table>",
    ]
    ids = list(dict.fromkeys(k for c in h.claims for k in c.checks))
    if ids:
        marks = " ".join(
            f"{_badge(verdict(a.checks[k]), check=True)} <code>{esc(k.split('.', 2)[-1])}</code>"
            if k in a.checks
            else f"<code>{esc(k)}</code> not recorded"
            for k in ids
        )
        out.append(f"<p class='small'><b>Rests on</b> (the checks of §2): {marks}</p>")
    if h.figure is not None and h.figure.label in figures:
        out.append(
            f"<figure id='{esc(h.figure.label)}'><img src='{esc(figures[h.figure.label])}' "
            f"alt='{esc(h.label)}'><figcaption>{esc(h.figure.caption)} <i>(The book's "
            f"figure for {esc(h.label)}.)</i></figcaption></figure>"
        )
    return "".join(out)


def _discussion(a: Article) -> str:
    out = []
    pages: dict[str, list[Headline]] = {}
    for h in a.headlines:
        pages.setdefault(h.page, []).append(h)
    for heads in pages.values():
        labels = " and ".join(h.label for h in heads)
        out.append(f"<h3>{esc(labels)}</h3>")
        if heads[0].finding:
            out.append(f"<blockquote>{esc(heads[0].finding)}</blockquote>")
        lines = [
            f"<li><b>{esc(c.source)}</b> ({esc(verdict(c, a.checks))}): {esc(w)}.</li>"
            for h in heads
            for c in h.claims
            if (w := what_would_decide(c, a.checks))
        ]
        if lines:
            out.append(
                "<p><b>What would still change the answer.</b></p>"
                f"<ul class='small'>{''.join(lines)}</ul>"
            )
        else:
            out.append(
                "<p><b>What would still change the answer.</b> Nothing within reach: every "
                "interval here already decides its claim.</p>"
            )
        loose = [c for h in heads for c in h.claims if c.depends_on_reading]
        if loose:
            items = "".join(
                f"<li>{esc(c.source)} ({esc(c.id.split('.', 1)[1])}): the primary reading "
                f"gives <i>{esc(verdict(c, a.checks))}</i>; its {len(c.other_readings)} other "
                f"readings give {esc(_counts_text(_tally(c)))}.</li>"
                for c in loose
            )
            out.append(
                "<p><b>What the thesis left unspecified</b>, where it changes the verdict:</p>"
                f"<ul class='small'>{items}</ul>"
            )
    return "".join(out)


def _reproducibility(a: Article) -> str:
    cmds = "".join(f"<li><code>{esc(c)}</code></li>" for c in a.commands)
    rows = "".join(
        f"<tr><td><code>data/{esc(e.name)}/</code></td><td>{e.files}</td>"
        f"<td>{esc(_seeds(e.seeds))}</td><td>{esc(', '.join(e.commits[:4]))}"
        + (f" and {len(e.commits) - 4} more" if len(e.commits) > 4 else "")
        + f"</td><td>{e.cpu_hours:.1f}</td></tr>"
        for e in a.experiments
    )
    build = ", ".join(f"{k} {v}" for k, v in a.versions.items())
    runs = ", ".join(f"{k} {' / '.join(v)}" for k, v in a.run_versions.items())
    return (
        "<p>Every number above is read from the claim records of one build; the build reads "
        "the stored run files below. <code>make report</code> regenerates this article from "
        "the latest build (<code>make book</code> first); each command regenerates its run "
        "files, and resumes where it was interrupted.</p>"
        f"<p><b>Commands.</b></p><ul class='small'>{cmds}</ul>"
        "<p><b>Run files.</b> Training time is the runs' wall-clock time, one core a run, on "
        "a 2-core CPU machine.</p>"
        "<table><colgroup><col style='width:30%'><col style='width:9%'><col style='width:14%'>"
        "<col style='width:35%'><col style='width:12%'></colgroup><tr><th>folder</th>"
        "<th>files</th><th>seeds</th><th>commits</th><th>CPU-hours</th></tr>"
        f"{rows}<tr><td><b>all</b></td><td>{sum(e.files for e in a.experiments)}</td><td></td>"
        f"<td></td><td><b>{a.cpu_hours:.1f}</b></td></tr></table>"
        f"<p class='small'><b>Software.</b> This build: {esc(build)}. "
        f"Recorded by the run files: {esc(runs)}.</p>"
    )


def copy_figures(a: Article, out_dir: Path) -> dict[str, str]:
    """Copy each headline's figure image next to the report; label -> relative path."""
    figures = {}
    (out_dir / FIGURE_DIR).mkdir(parents=True, exist_ok=True)
    for h in a.headlines:
        if h.figure is not None and h.figure.image.is_file():
            name = f"{h.figure.label}{h.figure.image.suffix}"
            shutil.copyfile(h.figure.image, out_dir / FIGURE_DIR / name)
            figures[h.figure.label] = f"{FIGURE_DIR}/{name}"
    return figures


def to_html(a: Article, figures: dict[str, str]) -> str:
    """The whole article as one HTML page; ``figures`` maps figure labels to image paths
    relative to the page (:func:`copy_figures`)."""
    meta = (
        f"<dt>Replication of</dt><dd>{esc(a.thesis)}</dd>"
        f"<dt>Code</dt><dd>{esc(a.repository)}, commit <code>{esc(a.commit)}</code></dd>"
        f"<dt>Build</dt><dd>{esc(a.scale)} scale; claim records "
        f"<code>{esc(a.records_dir.name)}</code></dd>"
        f"<dt>Date</dt><dd>{esc(a.date)}</dd>"
        f"<dt>Claims</dt><dd>{len(a.thesis_claims)} thesis claims, "
        f"{a.check_counts[1]} validity checks</dd>"
    )
    abst = abstract(a)
    body = [
        f"<header><h1>{esc(TITLE)}</h1><p>A replication of Nagata (2022), generated from "
        "the claim records of one build of the thesis-rl book</p>"
        f"<dl class='meta'>{meta}</dl></header>",
        "<section class='abstract'><h2>Abstract</h2>"
        f"<p>{esc(abst[0])}</p><ul>"
        + "".join(f"<li>{esc(x)}</li>" for x in abst[1:])
        + "</ul></section>",
        f"<section><h2>1 Introduction</h2>{_intro(a)}</section>",
        "<section><h2>2 Methods</h2>" + "".join(_methods(h, a) for h in a.headlines) + "</section>",
        "<section><h2>3 Results</h2>"
        + "".join(_results(h, a, figures) for h in a.headlines)
        + "</section>",
        f"<section><h2>4 Discussion</h2>{_discussion(a)}</section>",
        f"<section><h2>5 Reproducibility</h2>{_reproducibility(a)}</section>",
        "<section><h2>References</h2><ul class='small'>"
        + "".join(f"<li>{esc(r)}</li>" for r in a.references)
        + "</ul></section>",
    ]
    return (
        "<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'>"
        "<meta name='viewport' content='width=device-width, initial-scale=1'>"
        f"<title>{esc(TITLE)}</title><style>{CSS}</style></head><body><article>"
        + "\n".join(body)
        + "</article></body></html>\n"
    )


def to_text(a: Article, width: int = 100) -> str:
    """The abstract and the verdict table of the headline claims, for a terminal."""
    fill = lambda s, ind="": textwrap.fill(s, width, initial_indent=ind, subsequent_indent=ind)  # noqa: E731
    lines = [fill(TITLE), "", fill(f"{a.thesis}"), f"commit {a.commit} · {a.scale} scale"]
    lines += ["", "ABSTRACT", *(fill(p) + "\n" for p in abstract(a)[:1])]
    lines += [fill(f"- {p}", "") for p in abstract(a)[1:]]
    lines += ["", "VERDICTS"]
    for h in a.headlines:
        lines.append(f"\n{h.label}: {h.says}")
        for c in h.claims:
            unit = f" {c.unit}" if c.unit else ""
            thesis = "" if c.thesis_value is None else f"thesis {c.thesis_value:g}{unit}; "
            kind = interval_kind(c.ours) or "exact"
            lines.append(f"  {verdict(c, a.checks):<20} {c.id.split('.', 1)[1]} ({c.source})")
            lines.append(f"  {'':<20} {thesis}ours {_ours(c)} ({kind}, n = {c.ours.n})")
    passed, n = a.check_counts
    lines += [
        "",
        f"{len(a.thesis_claims)} thesis claims: {_counts_text(a.counts)}; "
        f"{passed} of {n} checks pass",
    ]
    return "\n".join(lines) + "\n"
