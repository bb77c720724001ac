"""Chapter 3's plumbing (repro.chapters.confidence) on a small stand-in grid: the run files are
named as the grids store them, Table 3.1's estimates pair seeds against PPO, its claims carry
every reading, and the deciding grid's progress counts finished runs."""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from thesis_rl.core.results import Run
from thesis_rl.repro import dyna_grid
from thesis_rl.repro.chapters import confidence as ch3

ENVS = ("Pendulum-v1", "Hopper-v5", "Swimmer-v5")


def _run(level: float, seed: int) -> Run:
    noise = np.random.default_rng(seed).normal(0, 1, 10)
    sums = level * (1 + 0.01 * noise)  # the epoch reward sums, all of one sign
    table = {"update": np.arange(10), "real_reward_sum": sums, "mean_return": sums / 10}
    return Run(meta={"wall_time_s": 60.0}, table=table)


def _grid(gain: float = 0.1):
    """Three seeds of PPO and of the two gated/ungated arms on each env; the model arms beat PPO by
    `gain` (10 %) of its reward, seed by seed."""
    runs = {}
    for env in ENVS:
        sign = -1.0 if env == "Pendulum-v1" else 1.0  # Pendulum's rewards are negative
        for s in range(3):
            runs[("ppo", env, s)] = _run(sign * 100.0, s)
            for arm in ("dyna", "dyna_ci"):
                base = runs[("ppo", env, s)].table["real_reward_sum"]
                run = _run(sign * 100.0, s)
                run.table["real_reward_sum"] = base + gain * np.abs(base)
                runs[(arm, env, s)] = run
    return runs


def test_table31_pairs_seeds_against_ppo_and_its_claims_carry_every_reading(tmp_path):
    runs = _grid()
    est = ch3.table31_estimates(runs)
    e = est[("dyna", "Pendulum-v1", "epoch reward sum", True)]
    assert e.value == pytest.approx(10.0) and e.n == 3  # sign-safe: better is positive
    assert est[("dyna", "Pendulum-v1", "epoch reward sum", False)].value == pytest.approx(-10.0)
    table = ch3.table31(est, runs)
    assert table.iloc[0, 0] == "+2.89" and table.columns[1] == ("detectable (%)", "80 % power")
    g = ch3.Grids(tmp_path / "store", runs, tmp_path / "grid", {})
    stored = ch3.stored_table31_claims(est, g)
    c = stored["ch3.table3_1.hopper.ci"]
    assert c.thesis_value == 31.84 and c.ours.value == pytest.approx(10.0)
    assert len(c.other_readings) == 3  # the other R reading and the literal ratio
    assert [Path(f).parent for f in c.runs] == [tmp_path / "store"] * 6  # ppo and dyna_ci, 3 seeds
    first = dyna_grid.run_file(tmp_path / "store", "dyna_ci", "Hopper-v5", 0)
    assert Path(next(iter(c.runs))) == first  # in (arm, env, seed) order


def test_the_grids_name_their_files_and_the_progress_counts_what_finished(tmp_path):
    grid = {("dyna_res", "Hopper-v5/1M", 2): None, ("ppo", "Hopper-v5", 0): None}
    g = ch3.Grids(tmp_path, {}, tmp_path / "ch3_grid", grid)
    (f,) = g.grid_files(("dyna_res",), "Hopper-v5/1M")
    assert f.name == "dyna_res__Hopper-v5__1M_paper_s2.json.gz"
    done = tmp_path / "done.json.gz"
    done.write_text("x")
    tasks = [
        SimpleNamespace(params={"variant": "ppo__Hopper-v5"}, out=tmp_path / "no.json.gz"),
        SimpleNamespace(params={"variant": "ppo__Hopper-v5"}, out=done),
    ]
    monkey = pytest.MonkeyPatch()
    monkey.setattr("thesis_rl.repro.sweep.is_done", lambda t: Path(t.out).exists())
    try:
        progress = ch3.deciding_progress(tasks)
    finally:
        monkey.undo()
    assert progress.loc["ppo", "Hopper-v5"] == "1/2"


def test_the_model_check_reads_the_model_against_copying_the_state():
    curve = {
        "update": np.arange(12),
        "err1_model": np.full(12, 0.5),
        "err1_copy": np.full(12, 1.0),
    }
    (c,) = ch3.model_check_claims({("Hopper-v5", "primary"): SimpleNamespace(curve=curve)}, "smoke")
    assert c.id == "ch3.check.model_beats_copy.hopper.primary"
    assert c.ours.value == pytest.approx(0.5) and c.kind == "check"
