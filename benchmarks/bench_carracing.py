"""CarRacing decisions per second: the render-skipping env against gymnasium's env with a plain
repeat.

Both run ``CarRacing-v3`` with action repeat 8 (Table 4.1) on the same seeds and the
same actions (the smoothed random policy of ``thesis_rl.representation.carracing``):

- ``reference``: ``gym.make("CarRacing-v3")`` wrapped in ``ActionRepeat(8)``, which
  draws the 96 x 96 state pixels on every one of the 8 frames;
- ``render_skip``: ``make_env()``, which draws only the frame the agent sees.

Each repeat times ``--decisions`` decisions of each variant, alternating which goes first,
so that a change of load on the shared machine hits both alike; the per-repeat ratio
render_skip / reference gives the median and its spread (min, max and a bootstrap 95 %
CI of the median over repeats). A third timing, collection, gives rollouts per second of
:func:`thesis_rl.representation.carracing.rollout` (one process, whole 125-decision episodes unless
``--quick``), to size the 2,000-rollout collection of §4.3.1. Env construction and reset
(track generation) are timed apart from stepping. The summary goes to
``benchmarks/results/carracing.json`` (``carracing_quick.json``) with the load average
before and after, and is printed.

A fourth part, ``policies``, says what the random policies of §4.3.1 do: for the uniform
and the smoothed policy, the statistics of :func:`thesis_rl.representation.carracing.rollout_stats`
(mean speed, fraction of frames on the road, distance from the start, ...) over whole episodes.

    python benchmarks/bench_carracing.py [--quick] [--part all|speed|policies] [--repeats R] \
        [--decisions D]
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


def time_decisions(variant: str, seed: int, decisions: int) -> tuple[float, float]:
    """(decisions per second of stepping, seconds of make + reset) for one episode segment."""
    t0 = time.perf_counter()
    env = make_env() if variant == "render_skip" else ActionRepeat(gym.make("CarRacing-v3"), 8)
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


def speed(repeats: int, decisions: int, collect_n: int, quick: bool) -> dict:
    rates: dict[str, list[float]] = {"reference": [], "render_skip": []}
    setups: dict[str, list[float]] = {"reference": [], "render_skip": []}
    ratios = []
    for r in range(repeats):
        order = ("reference", "render_skip") if r % 2 == 0 else ("render_skip", "reference")
        got = {}
        for variant in order:
            got[variant], setup = time_decisions(variant, seed=100 + r, decisions=decisions)
            rates[variant].append(got[variant])
            setups[variant].append(setup)
        ratios.append(got["render_skip"] / got["reference"])
    ci = bootstrap_ci(np.asarray(ratios), statistic=np.median, seed=0)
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
        "ratio_render_skip_over_reference": {
            "median": statistics.median(ratios),
            "min": min(ratios),
            "max": max(ratios),
            "ci95_of_median": [ci.low, ci.high],
            "all": ratios,
        },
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
    q = out["ratio_render_skip_over_reference"]
    print(
        f"render_skip / reference: median {q['median']:.2f}x  "
        f"(min {q['min']:.2f}, max {q['max']:.2f}, "
        f"95% CI of median {ci.low:.2f}-{ci.high:.2f}, {repeats} interleaved repeats)"
    )
    c = out["collection"]
    print(
        f"collection: {c['rollouts_per_s_one_process']:.3f} rollouts/s, "
        f"{c['decisions_per_s_one_process']:.1f} decisions/s in one process "
        f"({c['decisions']} decisions, {c['cpu_s_per_rollout']:.1f} CPU s per rollout)"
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
    ap.add_argument("--part", choices=("all", "speed", "policies"), default="all")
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
