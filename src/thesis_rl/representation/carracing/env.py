"""CarRacing-v3 for §4.3: action repeat 8 drawing only the frames the agent sees, 64 x 64
frames with the indicator bar masked, and the car's ground-truth state. The package docstring
(:mod:`thesis_rl.representation.carracing`) tells the whole story."""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from thesis_rl.core.validation import check_field_types

ENV_ID = "CarRacing-v3"
FRAME_SIZE = 96
"""side of gymnasium's state pixels (§4.3: "RGB images of size (96, 96, 3)")"""
INDICATOR_ROWS = 12
"""rows of the indicator bar at the bottom of a 96-row frame (5/40 of the window height)"""
ACTION_LOW = np.array([-1.0, 0.0, 0.0], dtype=np.float32)
ACTION_HIGH = np.array([1.0, 1.0, 1.0], dtype=np.float32)
"""the 3-d action (§4.3): steer in [-1, 1] (-1 full left), gas in [0, 1], brake in [0, 1]"""
STATE_NAMES = (
    "speed",
    "angular_velocity",
    "heading_error",
    "curvature_ahead",
    "wheels_on_road",
    "x",
    "y",
)
"""ground-truth variables stored per frame (see :func:`car_state`)"""
SHARD_FORMAT = "thesis-rl-carracing-rollout/1"


@dataclass(frozen=True)
class CarRacingConfig:
    """The environment as the agent and the models see it; defaults are Table 4.1's."""

    action_repeat: int = 8
    """frames each action is held for (Table 4.1, "Action repeat")"""
    image_size: int = 64
    """side of the frames given to the models (Table 4.1, "Input screen size")"""
    indicator: Literal["mask", "crop"] = "mask"
    """how the indicator bar (§4.3, not used by the thesis) is removed: 'mask' (black rows) or
    'crop'"""
    max_episode_steps: int = 1000
    """frames per episode before truncation (gymnasium's CarRacing-v3 limit; 125 decisions)"""
    render_skip: bool = True
    """draw the state pixels only for the frame the agent sees (identical results, several times
    faster)"""
    renderer: Literal["culled", "gymnasium"] = "culled"
    """who draws a frame: 'culled' (:mod:`~thesis_rl.representation.carracing.render`, gymnasium's
    pixels bit for bit, faster) or 'gymnasium' (its own per-polygon Python)"""
    frames: bool = True
    """draw the state frames; False for arms that read none (the ground-truth state, a blind
    agent): every observation is then the black ``BLANK_FRAME`` and nothing is drawn"""

    def __post_init__(self) -> None:
        check_field_types(self)  # a wrong type is a ValueError naming the field
        if self.action_repeat < 1:
            raise ValueError(f"action_repeat must be >= 1, got {self.action_repeat}")
        if not 8 <= self.image_size <= FRAME_SIZE:
            raise ValueError(f"image_size must be in [8, {FRAME_SIZE}], got {self.image_size}")
        if self.indicator not in ("mask", "crop"):
            raise ValueError(f"indicator must be 'mask' or 'crop', got {self.indicator!r}")
        if self.renderer not in ("culled", "gymnasium"):
            raise ValueError(f"renderer must be 'culled' or 'gymnasium', got {self.renderer!r}")
        if self.max_episode_steps < 1:
            raise ValueError(f"max_episode_steps must be >= 1, got {self.max_episode_steps}")


# ----------------------------------------------------------------------------- environment
def _gym():
    try:
        import gymnasium as gym
        from gymnasium.envs.box2d.car_racing import CarRacing
    except ImportError as exc:  # Box2D or pygame missing
        raise ImportError(f"CarRacing needs gymnasium[box2d] (Box2D and pygame): {exc}") from exc
    return gym, CarRacing


gym, _CarRacing = _gym()
# after the Box2D check above, which says what to install when gymnasium[box2d] is missing
from thesis_rl.representation.carracing.render import draw_state_frame  # noqa: E402

BLANK_FRAME = np.zeros((FRAME_SIZE, FRAME_SIZE, 3), dtype=np.uint8)
BLANK_FRAME.flags.writeable = False
"""the observation of an env that draws no frames (``CarRacingConfig(frames=False)``): all black,
read-only"""


class ActionRepeat(gym.Wrapper):
    """Hold each action for ``repeat`` frames and sum their rewards (Table 4.1, action repeat 8).

    The episode stops at the first frame that terminates or truncates; the observation,
    ``terminated``, ``truncated`` and ``info`` are that frame's. This is the plain wrapper
    that :class:`RenderSkipActionRepeat` is tested against.
    """

    def __init__(self, env: gym.Env, repeat: int = 8):
        super().__init__(env)
        if repeat < 1:
            raise ValueError(f"repeat must be >= 1, got {repeat}")
        self.repeat = repeat

    def step(self, action):
        total, obs, terminated, truncated, info = 0.0, None, False, False, {}
        for _ in range(self.repeat):
            obs, reward, terminated, truncated, info = self.env.step(action)
            total += float(reward)
            if terminated or truncated:
                break
        return obs, total, terminated, truncated, info


class RenderSkipCarRacing(_CarRacing):
    """Gymnasium's ``CarRacing`` whose per-step drawing of the state pixels can be switched off,
    drawn faster, or not drawn at all.

    While ``skip_state_pixels`` is true, ``step()`` does its physics, rewards and
    terminations as usual but does not draw the 96 x 96 frame (its observation is then
    ``None``). Drawing only reads the simulation, so nothing else changes. The score
    printed in the indicator bar is the one at drawing time, inside ``step()`` before
    the -0.1 of that frame; it is remembered, so that :meth:`state_pixels` can draw the
    skipped frame afterwards exactly as ``step()`` would have.

    ``renderer`` says who draws a frame: ``"culled"``
    (:func:`thesis_rl.representation.carracing.render.draw_state_frame`, gymnasium's pixels
    bit for bit, a fraction of its time) or ``"gymnasium"`` (its own ``_render``). With
    ``draw_frames`` false no frame is ever drawn: every observation is ``BLANK_FRAME``.
    :func:`make_env` sets both from :class:`CarRacingConfig`; an env built directly draws as
    gymnasium does.
    """

    def __init__(self, *args: Any, **kwargs: Any):
        super().__init__(*args, **kwargs)
        self.skip_state_pixels = False
        self.renderer: Literal["culled", "gymnasium"] = "gymnasium"
        self.draw_frames = True
        self._score_at_step: float | None = None
        self._culled_vertices: np.ndarray | None = None  # the track's polygons, for "culled"

    def reset(self, *args: Any, **kwargs: Any):
        self._culled_vertices = None  # a new track
        return super().reset(*args, **kwargs)

    def _render(self, mode: str):
        if mode != "state_pixels":
            return super()._render(mode)
        if not self.draw_frames:
            return BLANK_FRAME
        if self.skip_state_pixels:
            self._score_at_step = self.reward  # what the skipped frame would have printed
            return None
        return self._draw_state_pixels()

    def _draw_state_pixels(self) -> np.ndarray | None:
        if self.renderer == "culled":
            return draw_state_frame(self)
        return super()._render("state_pixels")

    def state_pixels(self) -> np.ndarray:
        """The frame of the last ``step()``, drawn now if it was skipped."""
        if self.state is not None:
            return self.state
        score, self.reward = self.reward, self._score_at_step
        try:
            self.state = self._draw_state_pixels()
        finally:
            self.reward = score
        return self.state


class RenderSkipActionRepeat(ActionRepeat):
    """:class:`ActionRepeat` over :class:`RenderSkipCarRacing` that draws only the frame it returns.

    Frames 1..k-1 of a decision skip drawing; frame k draws as usual. If the episode
    ends on an earlier frame, that frame is drawn after the fact (same pixels).
    """

    def __init__(self, env: gym.Env, repeat: int = 8):
        super().__init__(env, repeat)
        if not isinstance(env.unwrapped, RenderSkipCarRacing):
            raise TypeError(
                "RenderSkipActionRepeat needs a RenderSkipCarRacing env, got "
                f"{type(env.unwrapped).__name__}"
            )

    def step(self, action):
        car = self.env.unwrapped
        total, terminated, truncated, info = 0.0, False, False, {}
        try:
            for i in range(self.repeat):
                car.skip_state_pixels = i < self.repeat - 1
                _, reward, terminated, truncated, info = self.env.step(action)
                total += float(reward)
                if terminated or truncated:
                    break
        finally:
            car.skip_state_pixels = False
        return car.state_pixels(), total, terminated, truncated, info


def make_env(cfg: CarRacingConfig = CarRacingConfig()) -> gym.Env:
    """``CarRacing-v3`` with the action repeat of ``cfg``: render-skipping if ``cfg.render_skip``,
    its frames drawn by ``cfg.renderer``, or none drawn if not ``cfg.frames``.

    The inner env is built by ``gym.make`` from gymnasium's own spec (same time limit and
    order enforcing), only its class swapped for :class:`RenderSkipCarRacing` unless the config
    asks for gymnasium's env as it is (``render_skip=False, renderer="gymnasium"``);
    gymnasium's passive env checker, which only inspects the first call,
    is left out there because the first frame it would see may be a skipped one (``None``).
    """
    spec = gym.spec(ENV_ID)
    if not cfg.render_skip and cfg.renderer == "gymnasium" and cfg.frames:
        env = gym.make(spec, max_episode_steps=cfg.max_episode_steps)
        return ActionRepeat(env, cfg.action_repeat)
    spec = dataclasses.replace(spec, entry_point=RenderSkipCarRacing)
    env = gym.make(spec, max_episode_steps=cfg.max_episode_steps, disable_env_checker=True)
    env.unwrapped.renderer, env.unwrapped.draw_frames = cfg.renderer, cfg.frames
    wrapper = RenderSkipActionRepeat if cfg.render_skip else ActionRepeat
    return wrapper(env, cfg.action_repeat)


def check_action(action: Any) -> np.ndarray:
    """The action as a float32 (3,) array; a wrong shape or an out-of-bounds value is an error."""
    a = np.asarray(action, dtype=np.float32)
    if a.shape != (3,):
        raise ValueError(
            f"a CarRacing action is (steer, gas, brake) with shape (3,), got shape {a.shape}"
        )
    if not (np.all(a >= ACTION_LOW) and np.all(a <= ACTION_HIGH)):
        raise ValueError(
            f"action {a.tolist()} outside the bounds steer [-1, 1], gas [0, 1], brake [0, 1]"
        )
    return a


# ----------------------------------------------------------------------------- frames
@functools.lru_cache(maxsize=8)
def _area_matrix(n_in: int, n_out: int) -> np.ndarray:
    """(n_out, n_in) float32 weights of an area-average resize: each output pixel averages its
    footprint (cached: every decision's frame uses the same two; read-only)."""
    w = np.zeros((n_out, n_in))
    scale = n_in / n_out
    for o in range(n_out):
        lo, hi = o * scale, (o + 1) * scale
        for i in range(int(math.floor(lo)), min(int(math.ceil(hi)), n_in)):
            w[o, i] = min(hi, i + 1) - max(lo, i)
    w = (w / w.sum(axis=1, keepdims=True)).astype(np.float32)
    w.flags.writeable = False
    return w


def preprocess(frames: np.ndarray, image_size: int = 64, indicator: str = "mask") -> np.ndarray:
    """96 x 96 RGB uint8 frames -> ``image_size`` x ``image_size`` RGB uint8, indicator bar removed.

    ``frames``: (..., 96, 96, 3) uint8. Returns (..., S, S, 3) uint8 in [0, 255]
    (the stored form; :func:`to_model_input` makes the models' float form). The resize
    is an area average (each output pixel the mean of the input pixels it covers),
    rounded to the nearest integer. ``indicator="mask"`` sets the bottom 12 input rows
    to 0 first (for S = 64, output rows 56..63 are then exactly 0); ``"crop"`` drops
    them and stretches the top 84 rows to S.
    """
    frames = np.asarray(frames)
    if frames.ndim < 3 or frames.shape[-3:] != (FRAME_SIZE, FRAME_SIZE, 3):
        raise ValueError(
            f"frames must be (..., {FRAME_SIZE}, {FRAME_SIZE}, 3) RGB, got shape {frames.shape}"
        )
    if frames.dtype != np.uint8:
        raise ValueError(
            f"frames must be uint8 in [0, 255] as the env gives them, got {frames.dtype}"
        )
    if indicator not in ("mask", "crop"):
        raise ValueError(f"indicator must be 'mask' or 'crop', got {indicator!r}")
    x = frames.astype(np.float32)
    if indicator == "mask":
        x[..., FRAME_SIZE - INDICATOR_ROWS :, :, :] = 0.0
    else:
        x = x[..., : FRAME_SIZE - INDICATOR_ROWS, :, :]
    rows = _area_matrix(x.shape[-3], image_size)  # (S, H)
    cols = _area_matrix(x.shape[-2], image_size)  # (S, W)
    # einsum("sh,...hwc,tw->...stc") as the two tensordots its optimised path makes, in the same
    # order: the same float32 sums, so the same pixels (tested), without einsum's planning
    y = np.moveaxis(np.tensordot(rows, x, axes=([1], [-3])), 0, -3)  # (..., S, W, 3)
    y = np.moveaxis(np.tensordot(y, cols, axes=([-2], [1])), -1, -2)  # (..., S, S, 3)
    return np.clip(np.rint(y), 0, 255).astype(np.uint8)


def to_model_input(frames: np.ndarray) -> np.ndarray:
    """Stored (N, S, S, 3) uint8 frames -> (N, 3, S, S) float32 in [0, 1]
    (channels first, for torch)."""
    frames = np.asarray(frames)
    if frames.ndim != 4 or frames.shape[-1] != 3:
        raise ValueError(f"frames must be (N, S, S, 3), got shape {frames.shape}")
    if frames.dtype != np.uint8:
        raise ValueError(f"frames must be uint8 (the stored form), got {frames.dtype}")
    return np.ascontiguousarray(frames.transpose(0, 3, 1, 2), dtype=np.float32) / 255.0


# ----------------------------------------------------------------------------- ground truth
CURVE_LOOKAHEAD_TILES = 10
"""tiles ahead over which the road's turn is measured (~35 m: about the road visible ahead of the
car)"""
CURVE_THRESHOLD = 0.35
"""a turn of more than this many radians (~20 degrees) over the look-ahead counts as a curve"""


def _wrap(angle: np.ndarray | float) -> np.ndarray | float:
    return (np.asarray(angle) + np.pi) % (2 * np.pi) - np.pi


def car_state(env: gym.Env) -> dict[str, float]:
    """Ground-truth variables of the current frame, read from the Box2D simulation.

    - ``speed``: the norm of the hull's linear velocity (what the speed indicator shows);
    - ``angular_velocity``: of the hull, rad/s (the gyroscope indicator);
    - ``heading_error``: the car's heading minus the direction of the nearest track
      tile, wrapped to [-pi, pi) (both angles in gymnasium's convention: forward is
      (-sin a, cos a));
    - ``curvature_ahead``: the road's signed turn (rad) from the nearest tile to
      ``CURVE_LOOKAHEAD_TILES`` tiles further; ``|curvature_ahead| >`` ``CURVE_THRESHOLD``
      is "the road ahead curves";
    - ``wheels_on_road``: wheels touching a road tile (0..4; 0 = off the track);
    - ``x``, ``y``: the hull position.
    """
    car = env.unwrapped
    if getattr(car, "car", None) is None:
        raise RuntimeError("car_state needs a CarRacing env that has been reset")
    hull = car.car.hull
    track = np.asarray(car.track)  # (N, 4): alpha, beta (direction), x, y
    pos = np.array(hull.position)
    i = int(np.argmin(np.sum((track[:, 2:4] - pos) ** 2, axis=1)))
    ahead = track[(i + CURVE_LOOKAHEAD_TILES) % len(track), 1]
    vel = hull.linearVelocity
    return {
        "speed": float(math.hypot(vel[0], vel[1])),
        "angular_velocity": float(hull.angularVelocity),
        "heading_error": float(_wrap(hull.angle - track[i, 1])),
        # beta is unwrapped along the loop, except at the seam where it jumps by 2 pi
        "curvature_ahead": float(_wrap(ahead - track[i, 1])),
        "wheels_on_road": float(sum(len(w.tiles) > 0 for w in car.car.wheels)),
        "x": float(pos[0]),
        "y": float(pos[1]),
    }
