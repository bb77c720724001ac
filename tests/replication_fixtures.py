"""A stand-in book build for the replication report's tests: claim records and built pages.

Three headline claims (Table 3.1 reproduced, Table 3.1 resting on a failed check, Fig. 5.3 not
reproduced), one check that passes and one that fails, and the pages that the report reads: a
"What we found" section (Chapter 3's form) and admonition (Chapter 5's), and the figures
labelled as the report expects.
"""

from __future__ import annotations

import io
from pathlib import Path

from thesis_rl.core.stats import Estimate
from thesis_rl.repro import claims, replication

SECTION_PAGE = """<html><body><article>
<figure class="align-default" id="{fig}"><img src="../_images/{img}" />
<figcaption><p><span class="caption-text">Fig. 3.5 · mean return per
epoch</span></p></figcaption></figure>
<section id="what-we-found"><h2>What we found</h2>
<p><strong>The answer.</strong> The gate keeps <span class="pasted-text">nothing</span> .</p>
<p>The evidence.</p></section></article></body></html>"""
ADMONITION_PAGE = """<html><body><article>
<figure id="{fig}"><img src="../_images/{img}" /><figcaption><p>
<span class="caption-text">Fig. 5.3 · Q(A)</span></p></figcaption></figure>
<div class="admonition tip"><p class="admonition-title">What we found</p>
<p>On the bandit the static rate wins.</p></div></article></body></html>"""


def png(width: int = 320, height: int = 200) -> bytes:
    """A small opaque figure with a line and some text."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(width / 80, height / 80), dpi=80)
    ax.plot([0, 1, 2], [0, 2, 1], color="black")
    ax.set_title("return per epoch")
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    plt.close(fig)
    return buf.getvalue()


def _claim(id_, value, low, high, **kw) -> claims.Claim:
    base = dict(
        statement=f"the thesis says {id_}",
        source="§3.3.2, Table 3.1",
        kind="ordering",
        measure="difference of means over paired seeds",
        scale="paper",
        page="book/03_confidence",
    )
    base.update(kw)
    return claims.Claim(id=id_, ours=Estimate(value, low, high, 10, "t"), **base)


def stand_in_build(root: Path) -> tuple[Path, Path]:
    """Write the stand-in build under ``root``; return (records folder, html folder)."""
    rec, html = root / "claims" / "k", root / "html"
    rec.mkdir(parents=True)
    for c in (
        _claim("ch3.check.model_works", 1.0, 0.5, 1.5, kind="check", statement="the model works"),
        _claim("ch3.check.agent_learns", -1.0, -2.0, 1.0, kind="check", statement="it learns"),
        _claim(
            "ch3.table3_1.hopper.model",
            2.0,
            1.0,
            3.0,
            checks=("ch3.check.model_works",),
            reading="primary model",
            other_readings=(claims.Reading("literal model", Estimate(0.1, -1.0, 1.2, 10, "t")),),
        ),
        _claim("ch3.table3_1.pendulum.model", 2.0, 1.0, 3.0, checks=("ch3.check.agent_learns",)),
        _claim(
            "ch5.fig5_3.dynamic_beats_best_static",
            -3.0,
            -4.0,
            -2.0,
            source="§5.1, Fig. 5.3",
            scale="book",
            page="book/05a_entropy_lr",
        ),
    ):
        claims.record(c, rec)
    (html / "_images").mkdir(parents=True)
    (html / "book").mkdir()
    shown = [
        (page, f)
        for page, fig in replication.FIGURES.values()
        for f in (fig.values() if isinstance(fig, dict) else [fig])
    ]
    for page, fig in shown:
        img = f"{fig}.png"
        (html / "_images" / img).write_bytes(png())
        form = ADMONITION_PAGE if page.endswith("05a_entropy_lr") else SECTION_PAGE
        form = form.replace("{fig}", fig).replace("{img}", img)
        path = html / f"{page}.html"
        if not path.exists():
            path.write_text(form)
        elif fig not in path.read_text():  # a second figure on the same page
            figure = "<figure" + form.split("<figure", 1)[1].split("</figure>")[0] + "</figure>"
            path.write_text(path.read_text().replace("<article>", "<article>" + figure))
    return rec, html
