"""The Ray backend of thesis_rl.repro.sweep on a local Ray instance: the same run files (same
numbers for the same seeds) as the local backend, finished runs skipped, a failing run reported.

Runs in ``make check-ray`` (called by ``make check``), which installs the ``ray`` extra and sets
``THESIS_RL_TEST_RAY=1``; then a missing ray is an error, not a skip. ``make test`` skips it:
starting Ray costs tens of seconds and the extra is not part of the test environment.
"""

import os
import time

import numpy as np
import pytest

from thesis_rl.core.results import load_run
from thesis_rl.repro import experiments
from thesis_rl.repro.sweep import Task, run_sweep

if os.environ.get("THESIS_RL_TEST_RAY") != "1":
    pytest.skip(
        "the Ray backend is tested by `make check-ray` (part of `make check`), which installs the "
        "'ray' extra",
        allow_module_level=True,
    )
import ray  # noqa: E402,F401  (under make check-ray a missing ray fails here, loudly)


def _grid(root):
    return (
        experiments.tasks("dyna_maze", "smoke", (0, 1), root)
        + experiments.tasks("bandit", "smoke", (0, 1), root)
        + experiments.tasks("ppo", "smoke", (0,), root, ["pendulum"])
    )


def _tables_equal(a: Task, b: Task) -> None:
    ra, rb = load_run(a.out), load_run(b.out)
    assert ra.table.keys() == rb.table.keys()
    for k in ra.table:
        if k != "wall_time_s":
            np.testing.assert_array_equal(ra.table[k], rb.table[k], err_msg=f"{a.out}: {k}")
    assert ra.meta["config"] == rb.meta["config"] and ra.meta["seed"] == rb.meta["seed"]


def test_ray_gives_the_same_results_as_local_processes(tmp_path):
    local, on_ray = _grid(tmp_path / "local"), _grid(tmp_path / "ray")
    t0 = time.perf_counter()
    rep_local = run_sweep(local, workers=2, progress=False)
    t_local = time.perf_counter() - t0
    t0 = time.perf_counter()
    rep_ray = run_sweep(on_ray, workers=2, progress=False, backend="ray")
    t_ray = time.perf_counter() - t0
    print(f"\n{len(local)} runs: local processes {t_local:.1f} s, local Ray instance {t_ray:.1f} s")
    assert not rep_local.failed and not rep_ray.failed, rep_ray.failed
    assert len(rep_ray.finished) == len(on_ray)
    for a, b in zip(local, on_ray):
        _tables_equal(a, b)
    again = run_sweep(
        on_ray, progress=False, backend="ray"
    )  # all done: skipped without starting Ray
    assert again.finished == [] and len(again.done_before) == len(on_ray)


def test_ray_reports_a_failing_run_and_finishes_the_others(tmp_path):
    good = experiments.tasks("dyna_maze", "smoke", (0,), tmp_path, ["n0"])
    bad = Task(
        "thesis_rl.repro.runners:run_ppo",
        0,
        {"env_id": "NoSuchEnv-v0", "scale": "smoke"},
        tmp_path / "bad.json",
    )
    rep = run_sweep(good + [bad], workers=2, progress=False, backend="ray")
    assert rep.finished == [str(good[0].out)]
    assert "unknown gymnasium environment id 'NoSuchEnv-v0'" in rep.failed[str(bad.out)]
