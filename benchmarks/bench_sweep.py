"""The sweep backends on one small grid: local processes against a local Ray instance.

    python benchmarks/bench_sweep.py [--workers 2]

The grid is Dyna maze (3 variants x 4 seeds), the bandit (4 seeds) and PPO on Pendulum-v1
(2 seeds), all at smoke scale: 18 runs of 0.1-10 s. Each backend runs it from scratch into its own
folder (Ray's time includes starting and stopping the instance), then the run files are compared
(same numbers for the same seeds). Writes ``benchmarks/results/sweep.json``. Needs the ``ray``
extra (``make check-ray`` installs it); without it the script says so and stops.
"""

import argparse
import json
import os
import platform
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from thesis_rl.core.optional import MissingDependency, require
from thesis_rl.core.results import atomic_write_text, load_run
from thesis_rl.repro import experiments
from thesis_rl.repro.sweep import run_sweep


def grid(root: Path):
    return (
        experiments.tasks("dyna_maze", "smoke", (0, 1, 2, 3), root)
        + experiments.tasks("bandit", "smoke", (0, 1, 2, 3), root)
        + experiments.tasks("ppo", "smoke", (0, 1), root, ["pendulum"])
    )


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--workers", type=int, default=os.cpu_count())
    p.add_argument("--repeats", type=int, default=2)
    p.add_argument("--quick", action="store_true", help="one repeat")
    a = p.parse_args()
    try:
        ray = require("ray", feature="the Ray half of this benchmark")
    except MissingDependency as exc:
        print(f"skipped: {exc}")
        return
    repeats = 1 if a.quick else a.repeats
    times: dict[str, list[float]] = {"local": [], "ray": []}
    same = True
    for r in range(repeats):
        tmp = Path(tempfile.mkdtemp(prefix="bench_sweep_"))
        try:
            for backend in ("local", "ray"):
                tasks = grid(tmp / backend)
                t0 = time.perf_counter()
                rep = run_sweep(tasks, workers=a.workers, progress=False, backend=backend)
                times[backend].append(time.perf_counter() - t0)
                assert not rep.failed, rep.failed
            for ta, tb in zip(grid(tmp / "local"), grid(tmp / "ray")):
                ra, rb = load_run(ta.out), load_run(tb.out)
                same &= all(
                    np.array_equal(ra.table[k], rb.table[k]) for k in ra.table if k != "wall_time_s"
                )
        finally:
            shutil.rmtree(tmp, ignore_errors=True)
        print(
            f"repeat {r}: local {times['local'][-1]:.1f} s, ray {times['ray'][-1]:.1f} s",
            flush=True,
        )
    n = len(grid(Path("x")))
    res = {
        "grid": (
            f"{n} runs: dyna_maze 3 variants x 4 seeds, bandit x 4 seeds, "
            "ppo pendulum x 2 seeds (smoke scale)"
        ),
        "workers": a.workers,
        "cpu_count": os.cpu_count(),
        "repeats": repeats,
        "local_s": times["local"],
        "ray_s": times["ray"],
        "ray_over_local": float(np.median(times["ray"]) / np.median(times["local"])),
        "same_numbers": bool(same),
        "versions": {"python": platform.python_version(), "ray": ray.__version__},
    }
    print(json.dumps(res, indent=1))
    out = Path(__file__).resolve().parent / "results" / "sweep.json"
    atomic_write_text(out, json.dumps(res, indent=1) + "\n")
    print(f"wrote {out}")
    if not same:
        sys.exit("the two backends wrote different numbers")


if __name__ == "__main__":
    main()
