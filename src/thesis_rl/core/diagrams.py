"""Block diagrams drawn from code: boxes, arrows and labelled layer stacks on a white canvas
(:mod:`thesis_rl.core.diagram_check` checks a drawn diagram's layout).

The diagrams of the systems the thesis draws are built from these primitives next to the code
they picture, so that a change to a model redraws its diagram:

- the agent-environment loop (Fig. 2.1) and the Dyna-PPO flow (Fig. 3.3):
  :mod:`thesis_rl.rl.diagrams`;
- the VAE/GAN (Fig. 4.2): :mod:`thesis_rl.representation.generative.diagram`;
- the latent-PPO agent (Fig. 4.7): :mod:`thesis_rl.representation.latent_diagram`.

Conventions. A diagram is one :class:`DiagramFigure` on an opaque white background
(legible in a dark-mode page too), 7 inches wide (the ~700 px text column at 100 dpi), whose
single axes is measured in inches: ``(0, 0)`` is the bottom-left corner. Fills are light tints
of the Okabe & Ito (2008) colour-blind-safe palette with black text; what the colour says is
said again in words (or by a dashed line), never by colour alone. Every box label is fitted
into its box (the font shrinks if needed), and
:func:`thesis_rl.core.diagram_check.layout_problems` checks a finished figure: text inside the
figure and inside its box, no two texts overlapping, arrow labels off the boxes, arrow tips on
their target box.
"""

from __future__ import annotations

import io
import weakref
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import to_rgb
from matplotlib.figure import Figure
from matplotlib.patches import FancyArrowPatch, FancyBboxPatch
from matplotlib.path import Path
from matplotlib.text import Text

WIDTH = 7.0
"""figure width in inches: the book's text column (about 700 px at 100 dpi)"""
INK = "#1a1a1a"
OKABE_ITO = {
    "orange": "#E69F00",
    "sky": "#56B4E9",
    "green": "#009E73",
    "yellow": "#F0E442",
    "blue": "#0072B2",
    "vermillion": "#D55E00",
    "purple": "#CC79A7",
    "grey": "#7F7F7F",
}
"""the colour-blind-safe palette of Okabe & Ito (2008)"""
ROLES = {
    "env": OKABE_ITO["blue"],
    "data": OKABE_ITO["sky"],
    "model": OKABE_ITO["orange"],
    "gate": OKABE_ITO["vermillion"],
    "policy": OKABE_ITO["green"],
    "loss": OKABE_ITO["purple"],
    "frozen": OKABE_ITO["grey"],
    "plain": INK,
}
"""what a box is, by colour: edge in the full hue, fill a light tint of it"""
GID = "diagram"
"""prefix of the ``gid`` of every box, label and arrow (the layout check finds them by it)"""
_TIPS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()  # arrow patch -> its tip (inches)


def tint(colour: str, amount: float = 0.8) -> tuple[float, float, float]:
    """``colour`` mixed with white; ``amount`` = 1 is white, 0 the colour itself."""
    rgb = np.asarray(to_rgb(colour))
    return tuple(float(c) for c in rgb + (1.0 - rgb) * amount)


class DiagramFigure(Figure):
    """A matplotlib ``Figure`` that shows itself as a PNG in any notebook.

    Matplotlib's inline backend registers its PNG formatter only once pyplot has made a
    figure; a diagram is made without pyplot (no global state, nothing to close), so it brings
    its own ``_repr_png_`` for IPython and ``myst_nb.glue``.
    """

    def _repr_png_(self) -> bytes:
        buf = io.BytesIO()
        self.savefig(buf, format="png", facecolor="white")
        return buf.getvalue()


def canvas(height: float, width: float = WIDTH) -> tuple[Figure, Axes]:
    """A blank diagram: a white figure and one axes measured in inches.

    Parameters
        height : float
            Figure height in inches.
        width : float
            Figure width in inches (default :data:`WIDTH`).

    Returns
        tuple of (Figure, Axes)
            The figure (with an Agg canvas, so text can be measured while drawing) and its axes,
            spanning the whole figure, with x in [0, width] and y in [0, height].
    """
    fig = DiagramFigure(figsize=(width, height), dpi=100, facecolor="white")
    FigureCanvasAgg(fig)
    ax = fig.add_axes((0.0, 0.0, 1.0, 1.0))
    ax.set_xlim(0, width)
    ax.set_ylim(0, height)
    ax.set_axis_off()
    ax.set_facecolor("white")
    return fig, ax


@dataclass(frozen=True)
class Box:
    """A drawn box: its centre ``(x, y)`` and size ``(w, h)`` in inches, its patch and label."""

    x: float
    y: float
    w: float
    h: float
    patch: FancyBboxPatch
    label: Text | None

    @property
    def left(self) -> float:
        return self.x - self.w / 2

    @property
    def right(self) -> float:
        return self.x + self.w / 2

    @property
    def top(self) -> float:
        return self.y + self.h / 2

    @property
    def bottom(self) -> float:
        return self.y - self.h / 2

    def point(self, side: str, at: float = 0.5) -> tuple[float, float]:
        """A point on the border: ``side`` is 'left', 'right', 'top' or 'bottom', ``at`` the
        fraction along it (0 is the bottom or left end)."""
        if side in ("left", "right"):
            return (self.left if side == "left" else self.right, self.bottom + at * self.h)
        if side in ("top", "bottom"):
            return (self.left + at * self.w, self.top if side == "top" else self.bottom)
        raise ValueError(f"side must be 'left', 'right', 'top' or 'bottom', got {side!r}")

    def toward(self, xy: tuple[float, float]) -> tuple[float, float]:
        """Where the line from the centre toward ``xy`` leaves the box."""
        dx, dy = xy[0] - self.x, xy[1] - self.y
        if dx == 0 and dy == 0:
            return (self.x, self.y)
        s = min((self.w / 2) / abs(dx) if dx else np.inf, (self.h / 2) / abs(dy) if dy else np.inf)
        return (self.x + s * dx, self.y + s * dy)


def _renderer(fig: Figure):
    return fig.canvas.get_renderer() if hasattr(fig.canvas, "get_renderer") else None


def fit_text(text: Text, width: float, height: float, min_size: float = 5.5) -> None:
    """Shrink ``text``'s font, in half points, until it fits ``width`` x ``height`` inches."""
    fig = text.get_figure(root=True)
    renderer = _renderer(fig)
    if renderer is None:
        return
    while True:
        ext = text.get_window_extent(renderer)
        if (ext.width <= width * fig.dpi and ext.height <= height * fig.dpi) or (
            text.get_fontsize() <= min_size
        ):
            return
        text.set_fontsize(text.get_fontsize() - 0.5)


def box(
    ax: Axes,
    xy: tuple[float, float],
    size: tuple[float, float],
    text: str = "",
    *,
    role: str = "data",
    fontsize: float = 9.0,
    weight: str = "normal",
    dashed: bool = False,
    fill: str | None = None,
    pad: float = 0.06,
) -> Box:
    """Draw a rounded box with a centred label fitted inside it.

    Parameters
        ax : Axes
            An axes of :func:`canvas`.
        xy : tuple of float
            The box's centre, in inches.
        size : tuple of float
            Its width and height, in inches.
        text : str
            The label (may hold several lines and matplotlib mathtext).
        role : str
            A key of :data:`ROLES`: the box's colour.
        fontsize : float
            The label's largest font size in points; it shrinks until the label fits.
        weight : str
            Font weight of the label.
        dashed : bool
            A dashed border (for what is simulated, optional or frozen).
        fill : str or None
            A fill colour instead of the role's tint.
        pad : float
            Clear margin, in inches, between the label and the border.

    Returns
        Box
    """
    if role not in ROLES:
        raise ValueError(f"role must be one of {tuple(ROLES)}, got {role!r}")
    (x, y), (w, h) = xy, size
    n = sum(1 for p in ax.patches if (p.get_gid() or "").startswith(f"{GID}-box-"))
    gid = f"{GID}-box-{n}"
    patch = FancyBboxPatch(
        (x - w / 2, y - h / 2),
        w,
        h,
        boxstyle="round,pad=0,rounding_size=0.06",
        facecolor=fill if fill is not None else tint(ROLES[role]),
        edgecolor=ROLES[role],
        linewidth=1.3,
        linestyle=(0, (4, 2)) if dashed else "-",
        zorder=2,
        gid=gid,
    )
    ax.add_patch(patch)
    label = None
    if text:
        label = ax.text(
            x,
            y,
            text,
            ha="center",
            va="center",
            fontsize=fontsize,
            fontweight=weight,
            color=INK,
            linespacing=1.3,
            zorder=4,
            gid=f"{gid}-label",
        )
        fit_text(label, w - 2 * pad, h - 2 * pad)
    return Box(x, y, w, h, patch, label)


@dataclass(frozen=True)
class Stack:
    """A labelled layer stack: the outer ``box`` (arrows attach to it) and one box per row."""

    box: Box
    rows: tuple[Box, ...]


def layer_stack(
    ax: Axes,
    top: tuple[float, float],
    width: float,
    title: str,
    rows: Sequence[str],
    *,
    role: str = "model",
    highlight: Sequence[int] = (),
    row_height: float = 0.22,
    title_height: float = 0.42,
    fontsize: float = 8.0,
    dashed: bool = False,
) -> Stack:
    """A network as a card: a title, then one white row per layer, first layer on top.

    Parameters
        ax : Axes
            An axes of :func:`canvas`.
        top : tuple of float
            The centre of the card's top edge, in inches.
        width : float
            The card's width, in inches.
        title : str
            The network's name (one or two lines).
        rows : sequence of str
            One label per layer, in the order the input passes through them.
        role : str
            A key of :data:`ROLES`: the card's colour.
        highlight : sequence of int
            Indices of rows filled with the role's tint instead of white (e.g. a feature layer).
        row_height, title_height : float
            Heights of a row and of the title band, in inches.
        fontsize : float
            Largest font size of the rows (the title's is 1 pt larger).
        dashed : bool
            A dashed card border (e.g. a frozen network).

    Returns
        Stack
    """
    gap, margin = 0.035, 0.07
    height = title_height + len(rows) * (row_height + gap) + margin
    x, y_top = top
    card = box(ax, (x, y_top - height / 2), (width, height), role=role, dashed=dashed)
    label = ax.text(
        x,
        y_top - title_height / 2,
        title,
        ha="center",
        va="center",
        fontsize=fontsize + 1,
        fontweight="bold",
        color=INK,
        linespacing=1.2,
        zorder=4,
        gid=f"{card.patch.get_gid()}-label",
    )
    fit_text(label, width - 0.12, title_height - 0.06)
    card = Box(card.x, card.y, card.w, card.h, card.patch, label)
    out = []
    y = y_top - title_height - row_height / 2
    for i, text in enumerate(rows):
        fill = tint(ROLES[role], 0.55) if i in highlight else "white"
        out.append(
            box(
                ax,
                (x, y),
                (width - 2 * margin, row_height),
                text,
                role=role,
                fontsize=fontsize,
                fill=fill,
                pad=0.03,
            )
        )
        y -= row_height + gap
    same_size([r.label for r in out if r.label is not None])
    return Stack(card, tuple(out))


def same_size(texts: Sequence[Text]) -> None:
    """Set every text to the smallest font size among them (rows of one stack read alike)."""
    if texts:
        size = min(t.get_fontsize() for t in texts)
        for t in texts:
            t.set_fontsize(size)


def _end(p: Box | tuple[float, float], toward: tuple[float, float]) -> tuple[float, float]:
    return p.toward(toward) if isinstance(p, Box) else (float(p[0]), float(p[1]))


def _centre(p: Box | tuple[float, float]) -> tuple[float, float]:
    return (p.x, p.y) if isinstance(p, Box) else (float(p[0]), float(p[1]))


def arrow(
    ax: Axes,
    start: Box | tuple[float, float],
    end: Box | tuple[float, float],
    label: str = "",
    *,
    via: Sequence[tuple[float, float]] = (),
    target: Box | None = None,
    dashed: bool = False,
    colour: str = INK,
    label_at: float = 0.5,
    label_segment: int | None = None,
    label_offset: tuple[float, float] = (0.0, 0.0),
    fontsize: float = 8.0,
    ha: str = "center",
    head: bool = True,
) -> tuple[FancyArrowPatch, Text | None]:
    """An arrow from ``start`` to ``end`` through the points ``via``, with an optional label.

    Parameters
        ax : Axes
            An axes of :func:`canvas`.
        start, end : Box or tuple of float
            A box (the arrow leaves or meets its border on the line to the next point) or a point
            in inches (used as it is; give ``target`` so that the layout check knows which box a
            point-ended arrow points at).
        label : str
            Text set on a white patch over the path.
        via : sequence of tuple of float
            Corner points in inches, for elbow arrows.
        target : Box or None
            The box the tip should touch, when ``end`` is a point.
        dashed : bool
            A dashed line (simulated or derived quantities).
        colour : str
            Line colour.
        label_at : float
            Where along the path (as a fraction of its length) the label sits.
        label_segment : int or None
            Put the label at the middle of this segment of the path instead (0 is the first).
        label_offset : tuple of float
            Shift of the label from that point, in inches.
        fontsize : float
            Label font size in points.
        ha : str
            Horizontal alignment of the label at its point.
        head : bool
            Draw the arrow head (``False``: a plain line, e.g. one that merges into an arrow).

    Returns
        tuple of (FancyArrowPatch, Text or None)
    """
    via = [(float(a), float(b)) for a, b in via]
    p0 = _end(start, via[0] if via else _centre(end))
    p1 = _end(end, via[-1] if via else _centre(start))
    pts = np.array([p0, *via, p1])
    n = sum(1 for p in ax.patches if (p.get_gid() or "").startswith(f"{GID}-arrow-"))
    goal = end if isinstance(end, Box) else target
    gid = f"{GID}-arrow-{n}" + (f"-to-{goal.patch.get_gid()}" if goal is not None else "")
    patch = FancyArrowPatch(
        path=Path(pts),
        arrowstyle="-|>,head_length=5,head_width=2.6" if head else "-",
        mutation_scale=1.4,
        color=colour,
        linewidth=1.2,
        linestyle=(0, (4, 2.5)) if dashed else "-",
        shrinkA=0,
        shrinkB=0,
        zorder=3,
        gid=gid,
        joinstyle="miter",
    )
    ax.add_patch(patch)
    _TIPS[patch] = tuple(p1)
    text = None
    if label:
        seg = np.diff(pts, axis=0)
        lengths = np.hypot(seg[:, 0], seg[:, 1])
        if label_segment is not None:
            i = label_segment
            s = lengths[:i].sum() + lengths[i] / 2
        else:
            s = label_at * lengths.sum()
            i = min(int(np.searchsorted(np.cumsum(lengths), s)), len(seg) - 1)
        s0 = lengths[:i].sum()
        xy = pts[i] + seg[i] * ((s - s0) / lengths[i] if lengths[i] else 0.0)
        text = ax.text(
            xy[0] + label_offset[0],
            xy[1] + label_offset[1],
            label,
            ha=ha,
            va="center",
            fontsize=fontsize,
            color=INK,
            linespacing=1.25,
            zorder=5,
            gid=f"{gid}-label",
            bbox=dict(boxstyle="round,pad=0.15", facecolor="white", edgecolor="none"),
        )
    return patch, text


def arrow_tip(patch: FancyArrowPatch) -> tuple[float, float] | None:
    """Where an arrow of :func:`arrow` points (inches), or ``None`` for another patch."""
    return _TIPS.get(patch)


def note(ax: Axes, xy: tuple[float, float], text: str, *, fontsize: float = 8.0, **kw) -> Text:
    """Free text (a caption line or an aside) at ``xy`` inches; keyword arguments go to
    ``matplotlib.axes.Axes.text``."""
    kw = {"ha": "center", "va": "center", "color": INK, "linespacing": 1.25, **kw}
    return ax.text(xy[0], xy[1], text, fontsize=fontsize, zorder=5, gid=f"{GID}-note", **kw)
