"""Random-policy rollouts of §4.3.1: the policy, one rollout, compressed shards written
atomically, a resumable parallel collection, and the loaders."""

from __future__ import annotations

import dataclasses
import io
import json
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
from thesis_rl.representation.carracing.env import (
    ACTION_HIGH,
    ACTION_LOW,
    CURVE_THRESHOLD,
    SHARD_FORMAT,
    STATE_NAMES,
    CarRacingConfig,
    car_state,
    make_env,
    preprocess,
)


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
    float32 array per ``STATE_NAMES``.
    ``max_decisions`` stops the episode early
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
            f"{path}: no such rollout shard (collect it with `thesis-rl run carracing_rollouts`)"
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
            f"{out}: no such rollout folder (collect it with `thesis-rl run carracing_rollouts`)"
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
