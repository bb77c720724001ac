"""CarRacing's 96 x 96 state frame drawn with gymnasium's own pixels in a fraction of its time.

Gymnasium's ``CarRacing._render("state_pixels")`` draws a 1000 x 800 canvas and shrinks it to
96 x 96. On every frame it rotates, scales and bounds-checks each vertex of its ~780 polygons
(the field, 400 grass patches, the road tiles and kerbs) one ``pygame.math.Vector2`` at a time
in Python, though only a few dozen of them reach the screen, and it loads its font from disk.
That Python, not the drawing, is most of the frame's time.

:func:`draw_state_frame` draws the same frame with the same pygame calls, in the same order, on
the same arguments, for every polygon that can touch the frame (its speed against gymnasium's:
``benchmarks/bench_carracing.py --part speed``):

1. **One NumPy transform.** The vertices of the grass and the road are one (4, N, 2) array,
   kept per track; each frame transforms all of them at once with the arithmetic of
   ``Vector2.rotate_rad`` (x' = cos x - sin y, y' = sin x + cos y, with cos and sin taken from
   pygame itself, so its special cases at multiples of 90 degrees come along), then
   ``* zoom + translation``: the same IEEE operations in the same order, hence the same floats.
2. **A cull.** Gymnasium's own test (some vertex within ``MAX_SHAPE_DIM`` of the window) is
   kept, and a polygon whose bounding box lies wholly outside the canvas by more than
   :data:`CULL_MARGIN` pixels is also left out: the rasteriser clips every pixel it would
   draw, so leaving it out changes no pixel. The canvas here starts below its top
   :data:`BAND` rows, which the flip takes to the indicator band, painted over (step 5).
3. **Live colours.** A tile's colour changes when the car first touches it (gymnasium's
   ``FrictionDetector`` writes it in place), so colours are read from ``road_poly`` at each
   frame, for the polygons drawn.
4. **The field as a fill.** When the field (the background square, drawn first) contains the
   whole canvas with :data:`CULL_MARGIN` to spare, its polygon paints every pixel in its
   colour and its outline none, so ``Surface.fill`` paints the same, 4x faster; otherwise
   (while the camera zooms in, near the field's edge) gymnasium's own call draws it.
5. **No flip of the canvas.** Gymnasium flips the canvas upside down, draws the indicators on
   its bottom :data:`BAND` rows (the first of them a black band that paints every pixel of
   those rows) and shrinks it with ``smoothscale``, which shrinks each row on its own first,
   then the columns. So the rows of the scene are shrunk unflipped and flipped at 96 pixels
   wide, the band is drawn and shrunk on its own, and the columns are shrunk last: the same
   integers in the same order. If an indicator would rise above the band (speeds near 200),
   gymnasium's order is kept.
6. **Gymnasium for the rest.** The car, the indicators, the zoom-in of the first second
   (through ``zoom``) and the shrinks are gymnasium's calls; the score's text is rendered once
   per string with a font loaded once. The canvas surfaces are kept and drawn over.

The frames are bit-identical to gymnasium's: ``tests/test_carracing_render.py`` compares them
over whole episodes, and ``benchmarks/bench_carracing.py --part identity`` over 20 and more.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pygame
from gymnasium.envs.box2d import car_racing as _gcr
from pygame import gfxdraw

WINDOW_W, WINDOW_H = _gcr.WINDOW_W, _gcr.WINDOW_H
"""gymnasium's canvas, drawn before the shrink to 96 x 96"""
CULL_MARGIN = 4.0
"""pixels outside the canvas beyond which a polygon's bounding box draws nothing (the
rasteriser truncates coordinates to integers and anti-aliases one pixel beyond an edge)"""
BAND = int(WINDOW_H * 5 / 40)
"""rows of the indicator band (``CarRacing._render_indicators``): the bottom rows of the flipped
canvas, painted black, every pixel, before the indicators; the canvas's top rows before the flip"""
_GYM_BOUND = _gcr.MAX_SHAPE_DIM  # gymnasium's own cull: some vertex within this of the window


def _grass_vertices() -> np.ndarray:
    """(400, 4, 2) the grass patches of ``CarRacing._render_road``, in its drawing order."""
    g = _gcr.GRASS_DIM
    return np.array(
        [
            [(g * x + g, g * y + 0), (g * x + 0, g * y + 0), (g * x + 0, g * y + g)]
            + [(g * x + g, g * y + g)]
            for x in range(-20, 20, 2)
            for y in range(-20, 20, 2)
        ],
        dtype=np.float64,
    )


_GRASS = _grass_vertices()
_FIELD = np.array(
    [
        (_gcr.PLAYFIELD, _gcr.PLAYFIELD),
        (_gcr.PLAYFIELD, -_gcr.PLAYFIELD),
        (-_gcr.PLAYFIELD, -_gcr.PLAYFIELD),
        (-_gcr.PLAYFIELD, _gcr.PLAYFIELD),
    ]
)  # the background, drawn first (``clip=False``)


class _Score:
    """The score's text surfaces, rendered once per string with a font loaded once (gymnasium
    loads the font file on every frame; ``Font.render`` of a string is deterministic)."""

    font: Any = None
    texts: dict[str, pygame.Surface] = {}

    @classmethod
    def text(cls, reward: float) -> pygame.Surface:
        s = f"{reward:04.0f}"
        if s not in cls.texts:
            if cls.font is None or not pygame.font.get_init():  # pygame.quit() drops fonts
                pygame.font.init()
                cls.font = pygame.font.Font(pygame.font.get_default_font(), 42)
            if len(cls.texts) > 4096:  # scores span a few thousand strings at most
                cls.texts.clear()
            cls.texts[s] = cls.font.render(s, True, (255, 255, 255), (0, 0, 0))
        return cls.texts[s]


def polygon_vertices(env: Any) -> np.ndarray:
    """(4, N, 2) float64, vertex-major: the grass patches, then ``env.road_poly`` (tiles and
    kerbs), in gymnasium's drawing order. Fixed for a track; :func:`draw_state_frame` keeps it
    on ``env``. (Vertex-major, so that the cull's minima and maxima are elementwise.)"""
    road = np.array([poly for poly, _ in env.road_poly], dtype=np.float64).reshape(-1, 4, 2)
    return np.concatenate([_GRASS, road]).transpose(1, 0, 2).copy()


def screen_coordinates(
    vertices: np.ndarray, zoom: float, translation: tuple[float, float], angle: float
) -> np.ndarray:
    """(..., 2) world vertices -> canvas coordinates, float for float as gymnasium computes them.

    Gymnasium: ``v = Vector2(c).rotate_rad(angle)``, then ``(v[0] * zoom + t[0], v[1] * zoom +
    t[1])``. ``rotate_rad`` computes ``(cos x - sin y, sin x + cos y)`` after reducing the angle,
    and is exact at multiples of 90 degrees; rotating (1, 0) gives its (cos, sin) in every case.
    """
    cos, sin = pygame.math.Vector2(1.0, 0.0).rotate_rad(angle)
    x, y = vertices[..., 0], vertices[..., 1]
    out = np.empty(vertices.shape, dtype=np.float64)
    out[..., 0] = (cos * x - sin * y) * zoom + translation[0]
    out[..., 1] = (sin * x + cos * y) * zoom + translation[1]
    return out


_CANVAS = np.array([WINDOW_W, WINDOW_H], dtype=np.float64)


def visible(coords: np.ndarray, top: float = 0.0) -> np.ndarray:
    """(K, N, 2) canvas coordinates of N polygons -> (N,) bool: those that can put a pixel on the
    canvas.

    Gymnasium's test (some vertex inside the window grown by ``MAX_SHAPE_DIM``) and a bounding
    box that reaches the canvas rows from ``top`` down, grown by :data:`CULL_MARGIN`.
    """
    near = (coords >= -_GYM_BOUND) & (coords <= _CANVAS + _GYM_BOUND)  # (K, N, 2)
    gym_test = (near[..., 0] & near[..., 1]).any(axis=0)
    reach = (coords.max(axis=0) >= (-CULL_MARGIN, top - CULL_MARGIN)) & (
        coords.min(axis=0) <= _CANVAS + CULL_MARGIN
    )
    return gym_test & reach[:, 0] & reach[:, 1]


def field_covers_canvas(field: Any) -> bool:
    """Whether the (4, 2) canvas coordinates of the field (a convex quad) contain the canvas grown
    by :data:`CULL_MARGIN`: its polygon then paints every pixel and its outline none."""
    quad = [(float(x), float(y)) for x, y in np.asarray(field).tolist()]  # plain floats: fast
    if max(max(abs(x), abs(y)) for x, y in quad) > 30000:  # the rasteriser's ints are 16-bit
        return False
    m = CULL_MARGIN
    corners = ((-m, -m), (WINDOW_W + m, -m), (WINDOW_W + m, WINDOW_H + m), (-m, WINDOW_H + m))
    signs = set()
    for (x0, y0), (x1, y1) in zip(quad, quad[1:] + quad[:1]):  # each edge, vertex i -> i + 1
        for cx, cy in corners:
            cross = (x1 - x0) * (cy - y0) - (y1 - y0) * (cx - x0)
            signs.add(cross > 0 if cross != 0 else None)
    return signs in ({True}, {False})  # every corner strictly on the inner side of every edge


def road_colour(env: Any, j: int) -> list[int]:
    """The colour of ``env.road_poly[j]`` now, as gymnasium passes it: read at every frame,
    because the car's first touch recolours a tile in place."""
    return [int(c) for c in env.road_poly[j][1]]


def _draw_road(env: Any, zoom: float, translation: tuple[float, float], angle: float) -> None:
    """``CarRacing._render_road`` with one transform and a cull (module docstring, steps 1-4) on
    ``env.surf``, a canvas of any content."""
    field = screen_coordinates(_FIELD, zoom, translation, angle)  # (4, 2)
    bg = np.asarray(env.bg_color)
    if field_covers_canvas(field) and np.array_equal(bg, np.rint(bg)):
        env.surf.fill(env.bg_color)  # what the field's polygon paints, 4x faster
    else:
        env.surf.fill((0, 0, 0))  # a new pygame Surface is black
        env._draw_colored_polygon(
            env.surf, _FIELD, env.bg_color, zoom, translation, angle, clip=False
        )
    if getattr(env, "_culled_vertices", None) is None:
        env._culled_vertices = polygon_vertices(env)
    coords = screen_coordinates(env._culled_vertices, zoom, translation, angle)  # (4, N, 2)
    shown = np.flatnonzero(visible(coords, top=BAND))  # rows above BAND end under the band
    n_grass = _GRASS.shape[0]
    for i, points in zip(shown.tolist(), coords[:, shown].transpose(1, 0, 2).tolist()):
        if i < n_grass:
            color = env.grass_color
        else:
            color = road_colour(env, i - n_grass)
        gfxdraw.aapolygon(env.surf, points, color)
        gfxdraw.filled_polygon(env.surf, points, color)


def indicators_stay_in_band(env: Any) -> bool:
    """Whether ``CarRacing._render_indicators`` draws only inside the bottom :data:`BAND` rows.

    Its vertical bars rise ``h * val`` above the band's bottom row ``H - h``, with ``val`` 0.02
    times the speed or 0.01 times a wheel's angular speed; they stay inside for ``val <= 4``
    (3.9 here, to keep off the edge). Its other bars and the score are inside by construction.
    """
    v = env.car.hull.linearVelocity
    if 0.02 * float(np.sqrt(np.square(v[0]) + np.square(v[1]))) > 3.9:
        return False
    return all(0.01 * float(w.omega) <= 3.9 for w in env.car.wheels)


def _finish(env: Any, canvas: pygame.Surface) -> np.ndarray:
    """The flip, the indicator band and the shrink of gymnasium's ``_render``, without flipping
    the 1000 x 800 canvas (module docstring, step 5)."""
    env.surf = env._culled_band  # its bottom BAND rows: the band, painted black by its 1st call
    env._render_indicators(WINDOW_W, WINDOW_H)
    _blit_score(env)
    band = env.surf.subsurface((0, WINDOW_H - BAND, WINDOW_W, BAND))
    scene = canvas.subsurface((0, BAND, WINDOW_W, WINDOW_H - BAND))  # the rest, once flipped
    # smoothscale shrinks the rows first, each on its own, then the columns: so the rows of the
    # flipped scene, shrunk, are the shrunk rows of the scene, flipped
    rows = env._culled_rows  # (96, 800): every row shrunk, before the columns are
    scene_rows = pygame.transform.smoothscale(scene, (_gcr.STATE_W, WINDOW_H - BAND))
    rows.blit(pygame.transform.flip(scene_rows, False, True), (0, 0))
    rows.blit(pygame.transform.smoothscale(band, (_gcr.STATE_W, BAND)), (0, WINDOW_H - BAND))
    return env._create_image_array(rows, (_gcr.STATE_W, _gcr.STATE_H))  # shrinks the columns


def _blit_score(env: Any) -> None:
    text = _Score.text(env.reward)
    text_rect = text.get_rect()
    text_rect.center = (60, WINDOW_H - WINDOW_H * 2.5 / 40.0)
    env.surf.blit(text, text_rect)


def draw_state_frame(env: Any) -> np.ndarray | None:
    """What ``env._render("state_pixels")`` returns, for a gymnasium ``CarRacing`` ``env``.

    The same pixels as gymnasium's ``_render``, drawn as the module docstring says.
    ``env._culled_vertices`` caches the track's vertices and must be set to ``None`` when the
    track changes (at reset); ``env.surf`` is left holding the indicator band, not the whole
    flipped canvas as gymnasium leaves it (nothing reads it between frames).
    """
    if "t" not in env.__dict__:
        return None  # reset() not called yet
    if getattr(env, "_culled_canvas", None) is None:  # drawn over at every frame
        env._culled_canvas = pygame.Surface((WINDOW_W, WINDOW_H))
        env._culled_band = pygame.Surface((WINDOW_W, WINDOW_H))
        env._culled_rows = pygame.Surface((_gcr.STATE_W, WINDOW_H))
    env.surf = canvas = env._culled_canvas
    angle = -env.car.hull.angle
    # the zoom-in of the first second, as gymnasium animates it
    zoom = 0.1 * _gcr.SCALE * max(1 - env.t, 0) + _gcr.ZOOM * _gcr.SCALE * min(env.t, 1)
    scroll_x = -(env.car.hull.position[0]) * zoom
    scroll_y = -(env.car.hull.position[1]) * zoom
    trans = pygame.math.Vector2((scroll_x, scroll_y)).rotate_rad(angle)
    trans = (WINDOW_W / 2 + trans[0], WINDOW_H / 4 + trans[1])
    _draw_road(env, zoom, trans, angle)
    env.car.draw(canvas, zoom, trans, angle, False)
    if indicators_stay_in_band(env):
        return _finish(env, canvas)
    env.surf = pygame.transform.flip(canvas, False, True)  # gymnasium's own order
    env._render_indicators(WINDOW_W, WINDOW_H)
    _blit_score(env)
    return env._create_image_array(env.surf, (_gcr.STATE_W, _gcr.STATE_H))
