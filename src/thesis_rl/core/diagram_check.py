"""The layout check of the diagrams of :mod:`thesis_rl.core.diagrams`: is every text inside the
figure and inside its box, do two texts overlap, does an arrow label cover a box, does every
arrow end on the border of the box it points at? Measured in display pixels on the drawn
figure, so it holds for whatever a config puts in the labels."""

from __future__ import annotations

import itertools

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import FancyArrowPatch, FancyBboxPatch
from matplotlib.text import Text
from matplotlib.transforms import Bbox

from thesis_rl.core.diagrams import GID, arrow_tip


def _extent(t: Text, renderer):
    """A text's extent in pixels, with its background patch (an arrow label's white pad)."""
    e = t.get_window_extent(renderer)
    patch = t.get_bbox_patch()
    return Bbox.union([e, patch.get_window_extent(renderer)]) if patch is not None else e


def layout_problems(fig: Figure, tolerance: float = 1.0) -> list[str]:
    """What is wrong with a drawn diagram's layout, as sentences (an empty list: nothing).

    Draws ``fig`` and measures, in display pixels: every text lies inside the figure; no two
    texts overlap; every box label (of :func:`thesis_rl.core.diagrams.box` and
    :func:`thesis_rl.core.diagrams.layer_stack`) lies inside its box;
    no arrow label covers a box; every arrow that points at a box ends on that box's border.

    Parameters
        fig : Figure
            A figure drawn with the primitives of :mod:`thesis_rl.core.diagrams` (other texts
            are measured too).
        tolerance : float
            Pixels of slack in each comparison.

    Returns
        list of str
    """
    if not hasattr(fig.canvas, "get_renderer"):
        FigureCanvasAgg(fig)
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    out: list[str] = []
    texts = [t for t in fig.findobj(Text) if t.get_visible() and t.get_text().strip()]
    texts = [t for t in texts if t.axes is None or t in t.axes.texts or t is t.axes.title]
    boxes = {
        p.get_gid(): p
        for p in fig.findobj(FancyBboxPatch)
        if (p.get_gid() or "").startswith(f"{GID}-box-")
    }
    ext = {id(t): _extent(t, renderer) for t in texts}
    fb = fig.bbox
    for t in texts:
        e = ext[id(t)]
        if (
            e.x0 < fb.x0 - tolerance
            or e.y0 < fb.y0 - tolerance
            or e.x1 > fb.x1 + tolerance
            or e.y1 > fb.y1 + tolerance
        ):
            out.append(f"text {t.get_text()!r} leaves the figure ({e.bounds} vs {fb.bounds})")
    for a, b in itertools.combinations(texts, 2):
        ea, eb = ext[id(a)], ext[id(b)]
        w = min(ea.x1, eb.x1) - max(ea.x0, eb.x0)
        h = min(ea.y1, eb.y1) - max(ea.y0, eb.y0)
        if w > tolerance and h > tolerance:
            out.append(f"texts {a.get_text()!r} and {b.get_text()!r} overlap")
    for t in texts:
        gid = t.get_gid() or ""
        e = ext[id(t)]
        if gid.startswith(f"{GID}-box-") and gid.endswith("-label"):
            p = boxes[gid[: -len("-label")]].get_window_extent(renderer)
            if (
                e.x0 < p.x0 - tolerance
                or e.x1 > p.x1 + tolerance
                or e.y0 < p.y0 - tolerance
                or e.y1 > p.y1 + tolerance
            ):
                out.append(f"label {t.get_text()!r} sticks out of its box")
        elif gid.startswith(f"{GID}-arrow-"):
            for p in boxes.values():
                pe = p.get_window_extent(renderer)
                w = min(e.x1, pe.x1) - max(e.x0, pe.x0)
                h = min(e.y1, pe.y1) - max(e.y0, pe.y0)
                if w > tolerance and h > tolerance:
                    out.append(f"arrow label {t.get_text()!r} covers a box")
                    break
    for a in fig.findobj(FancyArrowPatch):
        gid = a.get_gid() or ""
        if "-to-" not in gid or arrow_tip(a) is None:
            continue
        target = boxes[gid.split("-to-", 1)[1]].get_window_extent(renderer)
        tip = a.axes.transData.transform(arrow_tip(a))  # where the head's point is
        inside = (
            target.x0 - tolerance <= tip[0] <= target.x1 + tolerance
            and target.y0 - tolerance <= tip[1] <= target.y1 + tolerance
        )
        depth = min(tip[0] - target.x0, target.x1 - tip[0], tip[1] - target.y0, target.y1 - tip[1])
        if not inside or depth > tolerance + 1:
            out.append(f"arrow {gid} does not end on the border of its box")
    return out
