"""CarRacing decisions per second: gymnasium's env, today's render-skipping env and the culled
renderer, in one run; and the culled renderer's identity check over whole episodes.

All run ``CarRacing-v3`` with action repeat 8 (Table 4.1) on the same seeds and the
same actions (the smoothed random policy of ``thesis_rl.representation.carracing``):

- ``reference``: ``gym.make("CarRacing-v3")`` wrapped in ``ActionRepeat(8)``, which
  draws the 96 x 96 state pixels on every one of the 8 frames;
- ``render_skip``: ``make_env(CarRacingConfig(renderer="gymnasium"))``, which draws only the
  frame the agent sees, with gymnasium's drawing code (the library's env before the culled
  renderer);
- ``culled``: ``make_env()``, which draws that frame with
  :mod:`thesis_rl.representation.carracing.render` (the same pixels);
- ``no_frames``: ``make_env(CarRacingConfig(frames=False))``, physics only: the floor.

Each repeat times ``--decisions`` decisions of each variant, rotating which goes first,
so that a change of load on the shared machine hits all alike; the per-repeat ratios
culled / render_skip (the headline), render_skip / reference and culled / reference give the
median and its spread (min, max and a bootstrap 95 % CI of the median over repeats). A further
timing, collection, gives rollouts per second of
:func:`thesis_rl.representation.carracing.rollout` (one process, whole 125-decision episodes unless
``--quick``), to size the 2,000-rollout collection of §4.3.1. Env construction and reset
(track generation) are timed apart from stepping. The summary goes to
``benchmarks/results/carracing.json`` (``carracing_quick.json``; ``carracing_<part>.json`` for
one part) with the load average before and after, and is printed.

``policies`` says what the random policies of §4.3.1 do: for the uniform
and the smoothed policy, the statistics of :func:`thesis_rl.representation.carracing.rollout_stats`
(mean speed, fraction of frames on the road, distance from the start, ...) over whole episodes.

``identity`` (not in ``all``: it takes minutes) runs
:func:`thesis_rl.representation.carracing.identity.compare_episode` over whole episodes: the
smoothed random policy, the scripted
:class:`~thesis_rl.representation.carracing.identity.TrackFollower` (which drives like a trained
agent), a slower follower that finishes the lap (time limit 2,000
frames), and an episode that leaves the playfield; every frame of gymnasium's env against the
culled renderer's, and every decision's frame of today's env and the culled one.

    python benchmarks/bench_carracing.py [--quick] [--part all|speed|policies|identity] \
        [--repeats R] [--decisions D]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
# runs as a plain script (no install needed): thesis_rl is imported from src/, put on the path
# first, so the imports below follow code (hence their noqa for E402)
sys.path.insert(0, str(ROOT / "src"))

from thesis_rl.core.results import atomic_write_text, package_versions  # noqa: E402
from thesis_rl.core.stats import bootstrap_ci  # noqa: E402
from thesis_rl.representation.carracing import (  # noqa: E402
    ActionRepeat,
    CarRacingConfig,
    RandomPolicy,
    gym,
    make_env,
    rollout,
    rollout_stats,
)
from thesis_rl.representation.carracing.identity import (  # noqa: E402
    TrackFollower,
    compare_episode,
)

VARIANTS = {
    "reference": None,  # gymnasium's env, plain repeat
    "render_skip": CarRacingConfig(renderer="gymnasium"),
    "culled": CarRacingConfig(),
    "no_frames": CarRacingConfig(frames=False),
}
RATIOS = (("culled", "render_skip"), ("render_skip", "reference"), ("culled", "reference"))


def time_decisions(variant: str, seed: int, decisions: int) -> tuple[float, float]:
    """(decisions per second of stepping, seconds of make + reset) for one episode segment."""
    t0 = time.perf_counter()
    cfg = VARIANTS[variant]
    env = ActionRepeat(gym.make("CarRacing-v3"), 8) if cfg is None else make_env(cfg)
    env.reset(seed=seed)
    setup = time.perf_counter() - t0
    actions = RandomPolicy().actions(decisions, np.random.default_rng(seed))
    done, t0 = 0, time.perf_counter()
    for a in actions:
        _, _, term, trunc, _ = env.step(a)
        done += 1
        if term or trunc:
            break
    rate = done / (time.perf_counter() - t0)
    env.close()
    return rate, setup


def _ratio_summary(ratios: list[float]) -> dict:
    ci = bootstrap_ci(np.asarray(ratios), statistic=np.median, seed=0)
    return {
        "median": statistics.median(ratios),
        "min": min(ratios),
        "max": max(ratios),
        "ci95_of_median": [ci.low, ci.high],
        "all": ratios,
    }


def speed(repeats: int, decisions: int, collect_n: int, quick: bool) -> dict:
    names = list(VARIANTS)
    rates: dict[str, list[float]] = {k: [] for k in names}
    setups: dict[str, list[float]] = {k: [] for k in names}
    ratios: dict[str, list[float]] = {f"{a}_over_{b}": [] for a, b in RATIOS}
    for r in range(repeats):
        order = names[r % len(names) :] + names[: r % len(names)]  # rotate who goes first
        got = {}
        for variant in order:
            got[variant], setup = time_decisions(variant, seed=100 + r, decisions=decisions)
            rates[variant].append(got[variant])
            setups[variant].append(setup)
        for a, b in RATIOS:
            ratios[f"{a}_over_{b}"].append(got[a] / got[b])
    t0, c0 = time.perf_counter(), time.process_time()
    n_decisions = sum(
        len(rollout(1000 + i, CarRacingConfig(), max_decisions=20 if quick else None)["actions"])
        for i in range(collect_n)
    )
    collect_s, collect_cpu = time.perf_counter() - t0, time.process_time() - c0
    out = {
        "decisions_per_s": {k: statistics.median(v) for k, v in rates.items()},
        "decisions_per_s_all": rates,
        "make_and_reset_s": {k: statistics.median(v) for k, v in setups.items()},
        **{f"ratio_{k}": _ratio_summary(v) for k, v in ratios.items()},
        "collection": {
            "rollouts": collect_n,
            "decisions": n_decisions,
            "wall_s": collect_s,
            "rollouts_per_s_one_process": collect_n / collect_s,
            "decisions_per_s_one_process": n_decisions / collect_s,
            "cpu_s_per_rollout": collect_cpu / collect_n,
        },
        "repeats": repeats,
        "decisions_per_repeat": decisions,
        "action_repeat": 8,
    }
    for k, v in out["decisions_per_s"].items():
        print(f"{k:<12} {v:8.1f} decisions/s   (make + reset {out['make_and_reset_s'][k]:.2f} s)")
    for k in ratios:
        q = out[f"ratio_{k}"]
        print(
            f"{k.replace('_over_', ' / '):<24} median {q['median']:.2f}x  "
            f"(min {q['min']:.2f}, max {q['max']:.2f}, 95% CI of median "
            f"{q['ci95_of_median'][0]:.2f}-{q['ci95_of_median'][1]:.2f}, "
            f"{repeats} interleaved repeats)"
        )
    c = out["collection"]
    print(
        f"collection: {c['rollouts_per_s_one_process']:.3f} rollouts/s, "
        f"{c['decisions_per_s_one_process']:.1f} decisions/s in one process "
        f"({c['decisions']} decisions, {c['cpu_s_per_rollout']:.1f} CPU s per rollout)"
    )
    return out


def _off_the_playfield(env) -> None:
    """Translate the car beyond the game-over boundary (PLAYFIELD + 1), the same in every env."""
    car = env.unwrapped.car
    dx = 2000 / 6.0 + 1.0 - car.hull.position[0]
    for body in [car.hull, *car.wheels]:
        body.position = (body.position[0] + dx, body.position[1])


def identity(quick: bool) -> dict:
    """The culled renderer against gymnasium's env and today's over whole episodes (module
    docstring)."""
    n_random, n_follow, n_lap = (2, 1, 1) if quick else (12, 8, 4)
    lap_driver = TrackFollower(lookahead=5, speed=35.0)  # visits every tile, so it ends the lap
    runs = (
        [dict(seed=s, policy="random") for s in range(n_random)]
        + [dict(seed=100 + s, policy="follow") for s in range(n_follow)]
        + [
            dict(seed=200 + s, policy="follow", follower=lap_driver, max_episode_steps=2000)
            for s in range(n_lap)
        ]
        + [dict(seed=300, policy="random", before_steps=_off_the_playfield)]
    )
    if quick:
        for r in runs:
            r["max_decisions"] = 20
    episodes, t0 = [], time.perf_counter()
    for spec in runs:
        r = compare_episode(**spec)
        r["max_episode_steps"] = spec.get("max_episode_steps", 1000)
        episodes.append(r)
        print(
            f"seed {r['seed']:>3} {r['policy']:<6} {r['decisions']:>3} decisions "
            f"{r['frames_compared']:>4} frames  end {r['end']:<13} return {r['return']:7.1f}  "
            f"tiles recoloured {r['tiles_recoloured']:>3}  "
            f"{'identical' if r['identical'] else 'DIFFERENT ' + str(r['mismatches'])}",
            flush=True,
        )
    total = {
        k: sum(e[k] for e in episodes)
        for k in ("decisions", "frames_compared", "decision_frames_compared", "zoom_frames")
    }
    out = {
        "identical": all(e["identical"] for e in episodes),
        "episodes": len(episodes),
        "by_policy": {p: sum(e["policy"] == p for e in episodes) for p in ("random", "follow")},
        "ends": {
            k: sum(e["end"] == k for e in episodes) for k in ("truncated", "lap", "off_playfield")
        },
        **total,
        "tiles_recoloured": sum(e["tiles_recoloured"] for e in episodes),
        "wall_s": time.perf_counter() - t0,
        "per_episode": episodes,
    }
    print(
        f"identity: {'all identical' if out['identical'] else 'DIFFERENCES'} over "
        f"{out['episodes']} episodes ({out['by_policy']}; ends {out['ends']}): "
        f"{total['frames_compared']} frames of every physics step and "
        f"{total['decision_frames_compared']} decision frames compared, "
        f"{total['zoom_frames']} of them zooming in, {out['tiles_recoloured']} tiles recoloured"
    )
    return out


def policies(n: int, quick: bool) -> dict:
    out = {}
    for kind in ("uniform", "smoothed"):
        rows = [
            rollout_stats(
                rollout(
                    2000 + i, policy=RandomPolicy(kind=kind), max_decisions=20 if quick else None
                )
            )
            for i in range(n)
        ]
        out[kind] = {
            "policy": dataclasses.asdict(RandomPolicy(kind=kind)),
            "rollouts": n,
            "mean": {k: float(np.mean([r[k] for r in rows])) for k in rows[0]},
            "per_rollout": rows,
        }
        m = out[kind]["mean"]
        print(
            f"{kind:<9} speed {m['mean_speed']:5.1f}  on road {m['on_road_fraction']:.2f}  "
            f"curve ahead (on road) {m['curve_ahead_fraction_on_road']:.2f}  "
            f"farthest {m['max_distance_from_start']:5.1f}  "
            f"return {m['return']:7.1f}  ({n} rollouts)"
        )
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--part", choices=("all", "speed", "policies", "identity"), default="all")
    ap.add_argument("--repeats", type=int, default=None)
    ap.add_argument("--decisions", type=int, default=None)
    args = ap.parse_args()
    repeats, decisions, collect_n, policy_n = (3, 20, 1, 1) if args.quick else (7, 60, 2, 4)
    repeats, decisions = args.repeats or repeats, args.decisions or decisions
    name = (
        "carracing"
        + ("_quick" if args.quick else "")
        + ("" if args.part == "all" else f"_{args.part}")
    )
    summary: dict = {"cpu_count": os.cpu_count(), "loadavg_before": os.getloadavg()}
    if args.part in ("all", "speed"):
        summary["speed"] = speed(repeats, decisions, collect_n, args.quick)
    if args.part in ("all", "policies"):
        summary["policies"] = policies(policy_n, args.quick)
    if args.part == "identity":
        summary["identity"] = identity(args.quick)
    summary.update(
        loadavg_after=os.getloadavg(), versions=package_versions(), command=" ".join(sys.argv)
    )
    out = ROOT / "benchmarks" / "results" / f"{name}.json"
    atomic_write_text(out, json.dumps(summary, indent=1))
    print(
        f"load average before/after: {summary['loadavg_before']} / {summary['loadavg_after']}  "
        f"-> {out}"
    )


if __name__ == "__main__":
    main()
