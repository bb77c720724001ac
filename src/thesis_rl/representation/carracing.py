"""CarRacing-v3, second half of Chapter 4: the environment, its frames and random-policy rollouts.

Thesis Section 4.3 and Table 4.1. The agent sees top-down 96 x 96 RGB frames of
gymnasium's ``CarRacing-v3`` (§4.3; the thesis used ``CarRacing-v0``, whose dynamics
and rewards are the same), resized to 64 x 64 x 3 (Table 4.1, "Input screen size"),
without the indicator bar at the bottom of the frame (§4.3: "the additional
information described above is not used"). Each chosen action is repeated for 8
frames (Table 4.1, "Action repeat"). The VAE and VAE/GAN of §4.3.1 are trained on
frames of 2,000 rollouts of a random policy.

What is here, top to bottom:

- :class:`CarRacingConfig` -- the environment's settings (Table 4.1 defaults).
- :class:`ActionRepeat` -- the plain repeat-k wrapper (the reference), and
  :class:`RenderSkipCarRacing` + :class:`RenderSkipActionRepeat` -- the same
  environment that draws the 96 x 96 state pixels only for the frame the agent
  sees. Gymnasium's ``CarRacing.step`` draws the frame on every physics step
  (``self.state = self._render("state_pixels")``), about 7 of its 8 ms; with an
  action repeat of 8, seven of those eight frames are thrown away. Drawing reads
  the simulation and writes nothing it reads back, so skipping it changes no
  physics, reward or termination; the test suite checks that observations,
  rewards, terminations and truncations are identical to the reference.
- :func:`preprocess` / :func:`to_model_input` -- 96 x 96 x 3 uint8 frames to
  64 x 64 x 3 uint8 (stored) and to (N, 3, 64, 64) float32 in [0, 1] (models).
- :func:`car_state` -- ground-truth variables of the simulation for each frame
  (speed, angular velocity, heading relative to the track, curvature of the road
  ahead, wheels on the road), for probing the learned codes later.
- :class:`RandomPolicy` -- what "a random policy" (§4.3.1) means here.
- :func:`collect` -- rollouts in parallel processes, one compressed ``.npz`` shard
  per rollout, written atomically, resumable; ``thesis-rl run carracing_rollouts`` collects the
  2,000 of §4.3.1.

The indicator bar is the bottom 12 rows of the 96-row frame (``CarRacing._render_indicators``
draws a black band of height 5/40 of the window: true speed, four ABS sensors, the
steering wheel position, the gyroscope and the score). By default it is *masked*
(set to black) before the resize, not cropped: the 64 x 64 frame then has the
thesis's geometry (the whole 96 x 96 frame scaled by 2/3, square pixels, the car
at the same place), its bottom 8 rows are black in every frame and carry no
information, and the score printed in the bar cannot leak into the codes.
``indicator="crop"`` keeps the top 84 rows instead and stretches them to 64 x 64.
"""

from __future__ import annotations

import dataclasses
import io
import json
import math
import os
import sys
import time
import zipfile
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np

from thesis_rl.core.results import atomic_write_bytes, package_versions
from thesis_rl.core.seeding import limit_threads  # rollout workers run on one thread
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

    def __post_init__(self) -> None:
        check_field_types(self)  # a wrong type is a ValueError naming the field
        if self.action_repeat < 1:
            raise ValueError(f"action_repeat must be >= 1, got {self.action_repeat}")
        if not 8 <= self.image_size <= FRAME_SIZE:
            raise ValueError(f"image_size must be in [8, {FRAME_SIZE}], got {self.image_size}")
        if self.indicator not in ("mask", "crop"):
            raise ValueError(f"indicator must be 'mask' or 'crop', got {self.indicator!r}")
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
    """Gymnasium's ``CarRacing`` whose per-step drawing of the state pixels can be switched off.

    While ``skip_state_pixels`` is true, ``step()`` does its physics, rewards and
    terminations as usual but does not draw the 96 x 96 frame (its observation is then
    ``None``). Drawing only reads the simulation, so nothing else changes. The score
    printed in the indicator bar is the one at drawing time, inside ``step()`` before
    the -0.1 of that frame; it is remembered, so that :meth:`state_pixels` can draw the
    skipped frame afterwards exactly as ``step()`` would have.
    """

    def __init__(self, *args: Any, **kwargs: Any):
        super().__init__(*args, **kwargs)
        self.skip_state_pixels = False
        self._score_at_step: float | None = None

    def _render(self, mode: str):
        if mode == "state_pixels" and self.skip_state_pixels:
            self._score_at_step = self.reward  # what the skipped frame would have printed
            return None
        return super()._render(mode)

    def state_pixels(self) -> np.ndarray:
        """The frame of the last ``step()``, drawn now if it was skipped."""
        if self.state is not None:
            return self.state
        score, self.reward = self.reward, self._score_at_step
        try:
            self.state = super()._render("state_pixels")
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
    """``CarRacing-v3`` with the action repeat of ``cfg`` (render-skipping if ``cfg.render_skip``).

    The inner env is built by ``gym.make`` from gymnasium's own spec (same time limit and
    order enforcing), only its class swapped for :class:`RenderSkipCarRacing` when render
    skipping is on; gymnasium's passive env checker, which only inspects the first call,
    is left out there because the first frame it would see is a skipped one (``None``).
    """
    spec = gym.spec(ENV_ID)
    if cfg.render_skip:
        spec = dataclasses.replace(spec, entry_point=RenderSkipCarRacing)
        env = gym.make(spec, max_episode_steps=cfg.max_episode_steps, disable_env_checker=True)
        return RenderSkipActionRepeat(env, cfg.action_repeat)
    return ActionRepeat(gym.make(spec, max_episode_steps=cfg.max_episode_steps), cfg.action_repeat)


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
def _area_matrix(n_in: int, n_out: int) -> np.ndarray:
    """(n_out, n_in) weights of an area-average resize: each output pixel averages its footprint."""
    w = np.zeros((n_out, n_in))
    scale = n_in / n_out
    for o in range(n_out):
        lo, hi = o * scale, (o + 1) * scale
        for i in range(int(math.floor(lo)), min(int(math.ceil(hi)), n_in)):
            w[o, i] = min(hi, i + 1) - max(lo, i)
    return w / w.sum(axis=1, keepdims=True)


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
    rows = _area_matrix(x.shape[-3], image_size).astype(np.float32)  # (S, H)
    cols = _area_matrix(x.shape[-2], image_size).astype(np.float32)  # (S, W)
    y = np.einsum("sh,...hwc,tw->...stc", rows, x, cols, optimize=True)  # (..., S, S, 3)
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
      :data:`CURVE_LOOKAHEAD_TILES` tiles further; ``|curvature_ahead| >`` :data:`CURVE_THRESHOLD`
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


# ----------------------------------------------------------------------------- random policy
@dataclass(frozen=True)
class RandomPolicy:
    """The "random policy" of §4.3.1, one action per decision (held for the action repeat).

    The thesis does not say which random policy it used. Ours is the uniform random
    policy (steer, gas, brake each uniform on its range, independently per decision)
    with one change: the steering is *smoothed*, a clipped AR(1) process
    s_t = clip(rho s_{t-1} + sigma e_t, -1, 1), e_t ~ N(0, 1), so that the car follows
    arcs instead of jittering left and right every decision. Gas and brake stay
    uniform: the uniform brake (mean 0.5) is what keeps the car slow enough to stay
    near the road. On four tracks, whole episodes (``benchmarks/bench_carracing.py --part
    policies``, stored in ``benchmarks/results/carracing.json``), both policies
    move the car at about 4 speed units and some 80 units from the start; the smoothed one
    keeps it on the road in slightly more of the frames (3 of the 4 tracks). Variants we
    tried while choosing (not stored) with little or no braking drove off the road within
    seconds at 4-10 times that speed, so that most of their frames were grass: fewer road
    images for the models to learn from.

    ``kind="uniform"`` gives the plain uniform policy.
    """

    kind: Literal["smoothed", "uniform"] = "smoothed"
    """'smoothed' (AR(1) steering, uniform gas and brake) or 'uniform' (each action ~
    U(action box))"""
    steer_rho: float = 0.8
    """AR(1) coefficient of the smoothed steering"""
    steer_sigma: float = 0.3
    """AR(1) innovation scale of the smoothed steering (stationary std 0.5 before clipping;
    uniform's is 0.58)"""

    def __post_init__(self) -> None:
        check_field_types(self)  # a wrong type is a ValueError naming the field
        if self.kind not in ("smoothed", "uniform"):
            raise ValueError(f"kind must be 'smoothed' or 'uniform', got {self.kind!r}")
        if not (0 <= self.steer_rho < 1 and self.steer_sigma >= 0):
            raise ValueError(f"need 0 <= steer_rho < 1 and steer_sigma >= 0; got {self}")

    def actions(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """(n, 3) float32 actions within the bounds."""
        a = rng.uniform(ACTION_LOW, ACTION_HIGH, size=(n, 3))
        if self.kind == "smoothed":
            s = 0.0
            for t, e in enumerate(rng.standard_normal(n)):
                s = min(1.0, max(-1.0, self.steer_rho * s + self.steer_sigma * float(e)))
                a[t, 0] = s
        return a.astype(np.float32)


# ----------------------------------------------------------------------------- rollouts
def rollout(
    seed: int,
    cfg: CarRacingConfig = CarRacingConfig(),
    policy: RandomPolicy = RandomPolicy(),
    max_decisions: int | None = None,
) -> dict[str, np.ndarray]:
    """One episode of ``policy`` from ``env.reset(seed=seed)``; arrays of its T decisions.

    Returns ``frames`` (T+1, S, S, 3) uint8 (the reset frame, then one per decision),
    ``actions`` (T, 3) float32, ``rewards`` (T,) float32 (summed over the repeat),
    ``terminated`` / ``truncated`` () bool (of the last decision), and one (T+1,)
    float32 array per :data:`STATE_NAMES`. ``max_decisions`` stops the episode early
    (``truncated`` stays as the env said). Gymnasium zooms the camera in during the first
    second (50 frames), so the first 7 frames of a rollout (the reset frame and 6
    decisions) show the track from farther away than the rest.
    """
    if max_decisions is not None and max_decisions < 1:
        raise ValueError(f"max_decisions must be >= 1 or None, got {max_decisions}")
    env = make_env(cfg)
    try:
        obs, _ = env.reset(seed=int(seed))
        limit = -(-cfg.max_episode_steps // cfg.action_repeat)
        n = limit if max_decisions is None else min(limit, max_decisions)
        planned = policy.actions(n, np.random.default_rng([int(seed), 1]))
        frames, states, acts, rews = [obs], [car_state(env)], [], []
        terminated = truncated = False
        for a in planned:
            obs, r, terminated, truncated, _ = env.step(a)
            frames.append(obs)
            states.append(car_state(env))
            acts.append(a)
            rews.append(r)
            if terminated or truncated:
                break
    finally:
        env.close()
    out = {
        "frames": preprocess(np.stack(frames), cfg.image_size, cfg.indicator),
        "actions": np.asarray(acts, dtype=np.float32).reshape(-1, 3),
        "rewards": np.asarray(rews, dtype=np.float32),
        "terminated": np.asarray(terminated),
        "truncated": np.asarray(truncated),
    }
    for name in STATE_NAMES:
        out[name] = np.asarray([s[name] for s in states], dtype=np.float32)
    return out


def rollout_stats(data: dict[str, np.ndarray]) -> dict[str, float]:
    """What a rollout covers: decisions, return, mean speed, fraction of frames on the road and
    before a curve, mean absolute heading error, farthest distance from the start, terminated."""
    on_road = data["wheels_on_road"] > 0
    return {
        "decisions": float(len(data["actions"])),
        "return": float(data["rewards"].sum()),
        "mean_speed": float(data["speed"].mean()),
        "on_road_fraction": float(on_road.mean()),
        "curve_ahead_fraction_on_road": float(
            (np.abs(data["curvature_ahead"][on_road]) > CURVE_THRESHOLD).mean()
        )
        if on_road.any()
        else float("nan"),
        "mean_abs_heading_error": float(np.abs(data["heading_error"]).mean()),
        "max_distance_from_start": float(
            np.hypot(data["x"] - data["x"][0], data["y"] - data["y"][0]).max()
        ),
        "terminated": float(data["terminated"]),
    }


class ShardError(ValueError):
    """A rollout shard is missing, truncated, corrupt or of the wrong format."""


def shard_path(out: str | os.PathLike, index: int) -> Path:
    return Path(out) / f"rollout_{index:05d}.npz"


def save_shard(path: str | os.PathLike, data: dict[str, np.ndarray], meta: dict[str, Any]) -> Path:
    """Write one rollout as a compressed ``.npz`` atomically (temporary file + rename)."""
    buf = io.BytesIO()
    meta_json = json.dumps({"format": SHARD_FORMAT, **meta}, sort_keys=True)
    np.savez_compressed(buf, meta=np.asarray(meta_json), **data)
    return atomic_write_bytes(path, buf.getvalue())


def load_shard(path: str | os.PathLike) -> dict[str, Any]:
    """Read and check a shard; returns its arrays and ``meta`` (dict). A bad file raises
    :class:`ShardError`."""
    path = Path(path)
    if not path.is_file():
        raise ShardError(
            f"{path}: no such rollout shard "
            "(collect it with `thesis-rl run carracing_rollouts`)"
        )
    try:
        with np.load(path, allow_pickle=False) as z:
            data = {k: z[k] for k in z.files}
    except (zipfile.BadZipFile, OSError, ValueError, EOFError) as exc:
        raise ShardError(
            f"{path}: not a readable .npz, the file is truncated or corrupt ({exc})"
        ) from exc
    try:
        meta = json.loads(str(data.pop("meta")))
    except (KeyError, json.JSONDecodeError) as exc:
        raise ShardError(f"{path}: missing or unreadable meta record") from exc
    if meta.get("format") != SHARD_FORMAT:
        raise ShardError(f"{path}: not a {SHARD_FORMAT} shard (format {meta.get('format')!r})")
    need = ("frames", "actions", "rewards", "terminated", "truncated", *STATE_NAMES)
    missing = [k for k in need if k not in data]
    if missing:
        raise ShardError(f"{path}: missing arrays {missing}")
    t = len(data["actions"])
    f = data["frames"]
    if f.dtype != np.uint8 or f.ndim != 4 or f.shape[0] != t + 1 or f.shape[-1] != 3:
        raise ShardError(
            f"{path}: frames {f.dtype} {f.shape} do not fit {t} decisions "
            f"(want uint8 ({t + 1}, S, S, 3))"
        )
    bad = [k for k in ("rewards", *STATE_NAMES) if len(data[k]) != (t if k == "rewards" else t + 1)]
    if data["actions"].shape != (t, 3) or bad:
        raise ShardError(
            f"{path}: inconsistent lengths (actions {data['actions'].shape}, wrong: {bad})"
        )
    data["meta"] = meta
    return data


def _collect_one(
    index: int,
    out: str,
    seed: int,
    cfg: CarRacingConfig,
    policy: RandomPolicy,
    max_decisions: int | None,
) -> tuple[int, int, float]:
    t0 = time.process_time()
    data = rollout(seed + index, cfg, policy, max_decisions)
    meta = {
        "index": index,
        "seed": seed + index,
        "config": dataclasses.asdict(cfg),
        "policy": dataclasses.asdict(policy),
        "max_decisions": max_decisions,
        "versions": package_versions(),
    }
    save_shard(shard_path(out, index), data, meta)
    return index, len(data["actions"]), time.process_time() - t0  # CPU seconds of this rollout


def _is_done(path: Path) -> bool:
    if not path.exists():
        return False
    try:
        load_shard(path)
    except ShardError as exc:
        bad = path.with_name(path.name + ".corrupt")
        os.replace(path, bad)
        print(f"warning: {exc}; moved aside to {bad.name} and collecting it again", file=sys.stderr)
        return False
    return True


def collect(
    rollouts: int,
    out: str | os.PathLike,
    *,
    seed: int = 0,
    workers: int | None = None,
    cfg: CarRacingConfig = CarRacingConfig(),
    policy: RandomPolicy = RandomPolicy(),
    max_decisions: int | None = None,
    progress: bool = True,
) -> dict[str, Any]:
    """Collect rollouts 0..``rollouts``-1 into ``out`` (one shard each), skipping finished ones.

    Rollout ``i`` starts from ``env.reset(seed=seed + i)`` and its policy's own RNG,
    so a shard's content does not depend on the worker that made it or on
    interruptions. Shards are written atomically; leftover temporary files of a
    killed run (``.rollout_*.tmp``) are removed first, so run one collection per
    folder at a time. ``workers`` processes (default: one per core); ``workers=1``
    runs in this process. Returns counts, wall time and CPU seconds per rollout
    (the figure to size a collection by on a shared machine).
    """
    if rollouts < 1:
        raise ValueError(f"rollouts must be >= 1, got {rollouts}")
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise NotADirectoryError(f"--out {out} exists and is not a folder")
    out.mkdir(parents=True, exist_ok=True)
    for tmp in out.glob(".rollout_*.tmp"):
        tmp.unlink()
    todo = [i for i in range(rollouts) if not _is_done(shard_path(out, i))]
    workers = max(1, min(workers or os.cpu_count() or 1, len(todo) or 1))
    from tqdm import tqdm  # plain bar: tqdm.auto warns in notebooks without ipywidgets

    t0, decisions, cpu = time.perf_counter(), 0, 0.0
    bar = tqdm(
        total=rollouts,
        initial=rollouts - len(todo),
        desc="rollouts",
        unit="rollout",
        disable=not progress,
    )
    args = (str(out), seed, cfg, policy, max_decisions)
    try:
        if workers == 1:
            for i in todo:
                _, n, c = _collect_one(i, *args)
                decisions, cpu = decisions + n, cpu + c
                bar.update()
        elif todo:
            with ProcessPoolExecutor(workers, initializer=limit_threads) as pool:
                for fut in as_completed([pool.submit(_collect_one, i, *args) for i in todo]):
                    _, n, c = fut.result()
                    decisions, cpu = decisions + n, cpu + c
                    bar.update()
    finally:
        bar.close()
    wall = time.perf_counter() - t0
    return {
        "rollouts": rollouts,
        "collected": len(todo),
        "skipped": rollouts - len(todo),
        "decisions": decisions,
        "workers": workers,
        "wall_s": wall,
        "rollouts_per_s": len(todo) / wall if todo else float("nan"),
        "cpu_s_per_rollout": cpu / len(todo) if todo else float("nan"),
    }


def load_rollouts(
    out: str | os.PathLike, indices: Sequence[int] | None = None
) -> list[dict[str, Any]]:
    """The shards in ``out`` (all, or those of ``indices``), checked by :func:`load_shard`."""
    out = Path(out)
    if not out.is_dir():
        raise FileNotFoundError(
            f"{out}: no such rollout folder "
            "(collect it with `thesis-rl run carracing_rollouts`)"
        )
    paths = (
        sorted(out.glob("rollout_*.npz"))
        if indices is None
        else [shard_path(out, i) for i in indices]
    )
    if not paths:
        raise ShardError(f"{out}: no rollout shards in this folder")
    return [load_shard(p) for p in paths]


# ----------------------------------------------------------------------------- command line
