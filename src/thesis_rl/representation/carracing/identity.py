"""The identity check of the culled renderer: whole episodes through gymnasium's env, today's
render-skip env and the culled one, compared frame by frame.

:func:`compare_episode` steps, in lockstep and with the same actions,

- ``reference``: gymnasium's own ``gym.make("CarRacing-v3")``, one physics frame at a time;
- ``every_frame``: the culled renderer drawing every physics frame
  (``CarRacingConfig(render_skip=False)``), compared with ``reference`` at each frame, so that
  the zoom-in of the first second (50 frames) is compared frame by frame;
- ``render_skip`` (today's env, ``renderer="gymnasium"``) and ``culled`` (``make_env()``), compared
  with ``reference`` at each decision: observation, summed reward, ``terminated``, ``truncated``.

Every frame is the whole 96 x 96 x 3 observation, indicator bar included. The policies are the
smoothed random policy of §4.3.1 and :class:`TrackFollower`, a scripted driver that mostly
stays on the road and scores like a trained agent (595-830 in 1,000 frames on 6 of 8 tracks,
about 100 where it loses the road; ``benchmarks/results/carracing_identity.json``), so that
tiles are visited (and recoloured) and the car is fast; slower, it finishes the lap.
``tests/test_carracing_render.py`` runs short episodes; ``benchmarks/bench_carracing.py --part
identity`` runs 20 and more, whole.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from thesis_rl.representation.carracing.env import CarRacingConfig, gym, make_env
from thesis_rl.representation.carracing.rollouts import RandomPolicy


@dataclass(frozen=True)
class TrackFollower:
    """A scripted driver (ours, for the identity check; not a baseline of the thesis): steer toward
    the centre line ``lookahead`` tiles ahead, hold ``speed`` with light gas and brake."""

    lookahead: int = 10
    """tiles ahead of the nearest one that the car steers toward"""
    steer_gain: float = 1.0
    """steering per radian of heading error toward the target"""
    speed: float = 50.0
    """speed held (gas below it, brake 10 above it)"""

    def act(self, env: gym.Env) -> np.ndarray:
        """(3,) float32 action for the current frame of ``env`` (a reset CarRacing env)."""
        car = env.unwrapped
        hull = car.car.hull
        track = np.asarray(car.track)  # (N, 4): alpha, beta, x, y
        pos = np.array(hull.position)
        i = int(np.argmin(np.sum((track[:, 2:4] - pos) ** 2, axis=1)))
        tx, ty = track[(i + self.lookahead) % len(track), 2:4]
        bearing = math.atan2(-(tx - pos[0]), ty - pos[1])  # forward is (-sin a, cos a)
        error = (bearing - hull.angle + math.pi) % (2 * math.pi) - math.pi  # > 0: target left
        v = math.hypot(*hull.linearVelocity)
        steer = min(1.0, max(-1.0, -self.steer_gain * error))  # steer -1 is full left
        gas = 0.3 if v < self.speed else 0.0
        brake = 0.5 if v > self.speed + 10 else 0.0
        return np.array([steer, gas, brake], dtype=np.float32)


def _end(terminated: bool, truncated: bool, info: dict) -> str:
    if truncated:
        return "truncated"
    if terminated:
        return "lap" if info.get("lap_finished") else "off_playfield"
    return "none"


def _recoloured(car: Any) -> int:
    """Road tiles whose colour changed since the track was made (the car touched them: gymnasium
    then sets a tile to the plain road colour; tiles with ``idx % 3 == 0`` already have it)."""
    made = [car.road_color + 0.01 * (t.idx % 3) * 255 for t in car.road]
    return sum(not np.array_equal(t.color, c) for t, c in zip(car.road, made))


def compare_episode(
    seed: int,
    policy: Literal["random", "follow"] = "random",
    max_episode_steps: int = 1000,
    max_decisions: int | None = None,
    before_steps: Callable[[gym.Env], Any] | None = None,
    action_repeat: int = 8,
    follower: TrackFollower = TrackFollower(),
) -> dict[str, Any]:
    """One episode through the four envs of the module docstring; what was compared and what
    differed.

    ``policy``: the smoothed ``RandomPolicy`` (``"random"``, seeded by ``seed``) or
    ``follower`` (``"follow"``), which acts on the reference env's frame. ``before_steps(env)``,
    if given, is applied to each env after its reset (the same change in
    each, e.g. moving the car off the playfield). Returns ``identical`` (bool), ``mismatches``
    (up to 5, each naming the env, decision and frame), ``decisions``, ``frames_compared``
    (every-frame comparisons), ``decision_frames_compared`` (of ``render_skip`` and
    ``culled``, at reset and each decision), ``zoom_frames`` (frames compared during the first
    second), ``tiles_recoloured`` (road tiles whose colour changed), ``tiles_visited``,
    ``return`` and ``end`` ('truncated', 'off_playfield', 'lap' or 'none').
    """
    if policy not in ("random", "follow"):
        raise ValueError(f"policy must be 'random' or 'follow', got {policy!r}")
    cfg = CarRacingConfig(action_repeat=action_repeat, max_episode_steps=max_episode_steps)
    reference = gym.make("CarRacing-v3", max_episode_steps=max_episode_steps)
    every = make_env(dataclasses.replace(cfg, render_skip=False)).env  # the per-frame env
    today = make_env(dataclasses.replace(cfg, renderer="gymnasium"))
    culled = make_env(cfg)
    envs = {"every_frame": every, "render_skip": today, "culled": culled}
    out: dict[str, Any] = {"seed": seed, "policy": policy, "mismatches": []}
    if policy == "follow":
        out["follower"] = dataclasses.asdict(follower)
    counts = dict(decisions=0, frames=0, decision_frames=0, zoom=0)

    def check(name: str, got: Any, want: Any, decision: int, frame: int | None) -> None:
        if isinstance(want, np.ndarray):  # a frame: same shape, dtype and every byte
            same = isinstance(got, np.ndarray) and got.dtype == want.dtype
            same = same and got.shape == want.shape and np.array_equal(got, want)
        else:  # (reward, terminated, truncated)
            same = got == want
        if not same and len(out["mismatches"]) < 5:
            out["mismatches"].append({"env": name, "decision": decision, "frame": frame})

    try:
        ref_obs, _ = reference.reset(seed=seed)
        for name, env in envs.items():
            obs, _ = env.reset(seed=seed)
            check(name, obs, ref_obs, 0, 0)
        if before_steps is not None:
            for env in (reference, *envs.values()):
                before_steps(env)
        counts.update(zoom=1, frames=1, decision_frames=2)  # the reset frames
        limit = -(-max_episode_steps // action_repeat)
        n = limit if max_decisions is None else min(limit, max_decisions)
        planned = RandomPolicy().actions(n, np.random.default_rng([seed, 1]))
        total, terminated, truncated, info = 0.0, False, False, {}
        for d in range(n):
            a = follower.act(reference) if policy == "follow" else planned[d]
            reward = 0.0
            for f in range(action_repeat):
                ref_obs, r, terminated, truncated, info = reference.step(a)
                reward += float(r)
                obs, r2, te2, tr2, _ = every.step(a)
                check("every_frame", obs, ref_obs, d + 1, f + 1)
                check(
                    "every_frame",
                    (float(r2), te2, tr2),
                    (float(r), terminated, truncated),
                    d + 1,
                    f + 1,
                )
                counts["frames"] += 1
                counts["zoom"] += reference.unwrapped.t < 1.0  # the camera still zooms in
                if terminated or truncated:
                    break
            for name in ("render_skip", "culled"):
                obs, r2, te2, tr2, _ = envs[name].step(a)
                check(name, obs, ref_obs, d + 1, None)
                check(name, (r2, te2, tr2), (reward, terminated, truncated), d + 1, None)
                counts["decision_frames"] += 1
            counts["decisions"] += 1
            total += reward
            if terminated or truncated:
                break
        car = reference.unwrapped
        out.update(
            identical=not out["mismatches"],
            decisions=counts["decisions"],
            frames_compared=counts["frames"],
            decision_frames_compared=counts["decision_frames"],
            zoom_frames=counts["zoom"],
            tiles_recoloured=_recoloured(car),
            tiles_visited=car.tile_visited_count,
            tiles=len(car.track),
            end=_end(terminated, truncated, info),
        )
        out["return"] = total
    finally:
        for env in (reference, *envs.values()):
            env.close()
    return out
