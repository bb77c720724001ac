"""Reading a Fig. 4.9 grid: an arm with runs missing is partial and draws no verdict, the
verdict's interval counts encoders, and the task check waits for complete state and blind arms."""

from __future__ import annotations

import numpy as np
import pytest

from thesis_rl.core.results import Run
from thesis_rl.repro import fig49_grid

SEEDS = {
    "vae": (0, 1, 2, 3, 4, 5),
    "vaegan": (0, 1, 2, 3, 4, 5),
    "state": (0, 1, 2),
    "blind": (0, 1, 2),
}
NAMES = {"vae": "VAE", "vaegan": "VAE/GAN", "state": "state", "blind": "blind"}


def _run(arm: str, seed: int, level: float, climb: float = 0.0) -> Run:
    rng = np.random.default_rng(seed + 100 * len(arm))
    n = 400
    returns = level + climb * np.linspace(0, 1, n) + rng.normal(0, 5, n)
    models = {"vae": f"ch4_encoders/{arm}_paper_s{seed % 3}"} if arm.startswith("vae") else {}
    return Run(
        meta={"models": models, "wall_time_s": 1800.0},
        table={"end_step": 125 * np.arange(1, n + 1), "return": returns, "length": np.full(n, 125)},
        path=f"data/ch4_drive/{arm}_paper_s{seed}.json.gz",
    )


def _grid(levels, missing=()):
    return {
        arm: {s: _run(arm, s, levels[arm]) for s in seeds if (arm, s) not in missing}
        for arm, seeds in SEEDS.items()
    }


def test_a_complete_pair_gives_the_verdicts_interval_over_encoders():
    grid = _grid({"vae": 100.0, "vaegan": 300.0, "state": 800.0, "blind": -50.0})
    table, done = fig49_grid.differences(grid, SEEDS, [("vaegan", "vae")], NAMES, 100, 200)
    assert table.loc["VAE/GAN − VAE", "state"] == "complete"
    e = done["vaegan", "vae"]
    assert e.n == 3 and 150 < e.value < 250 and e.low > 0  # three encoders a side, not six runs
    arms = fig49_grid.arm_table(grid, SEEDS, NAMES, 100, 200)
    assert arms.loc["VAE", "runs stored"] == "6 of 6" and arms.loc["VAE", "encoders read"] == 3
    files = fig49_grid.run_files(grid, ["vae"])
    assert "data/ch4_encoders/vae_paper_s0.json.gz" in files and len(files) == 6 + 3


def test_a_partial_arm_draws_no_verdict_and_the_task_check_waits():
    grid = _grid(
        {"vae": 100.0, "vaegan": 300.0, "state": 800.0, "blind": -50.0},
        missing={("vae", 5), ("blind", 2)},
    )
    table, done = fig49_grid.differences(
        grid, SEEDS, [("vaegan", "vae"), ("state", "blind")], NAMES, 100, 200
    )
    assert done == {}
    assert set(table["state"]) == {"partial"}
    task = fig49_grid.task_readings(grid, SEEDS, 100)
    assert task["beats_blind"] is None and task["plateau"] is not None  # the state arm is whole
    text = fig49_grid.task_text(task, grid, SEEDS)
    assert "blind 2 of 3 stored" in text and text[0].isupper()
    status = fig49_grid.status_text(grid, SEEDS)
    assert status.startswith("16 of 18 runs stored") and "8.0 CPU-hours" in status


def test_the_task_check_passes_on_a_learner_and_fails_on_a_climb():
    grid = _grid({"vae": 100.0, "vaegan": 300.0, "state": 800.0, "blind": -50.0})
    task = fig49_grid.task_readings(grid, SEEDS, 100)
    assert task["beats_blind"].low > 0 and task["plateau"].low > 0
    assert "passes" in fig49_grid.task_text(task, grid, SEEDS)
    grid["state"] = {s: _run("state", s, 100.0, climb=400.0) for s in SEEDS["state"]}
    task = fig49_grid.task_readings(grid, SEEDS, 100)
    assert task["plateau"].high < 0  # still climbing
    assert "(fails)" in fig49_grid.task_text(task, grid, SEEDS)


def test_a_run_that_climbs_and_falls_back_is_counted_as_collapsed():
    import pandas as pd

    def run(returns, kl, std=None):
        curve = {"approx_kl": kl} if std is None else {"approx_kl": kl, "policy_std": std}
        return Run(meta={"curve": curve}, table={"return": np.asarray(returns, float)})

    climb_fall = np.r_[np.full(100, -50.0), np.linspace(-50, 250, 200), np.full(100, -45.0)]
    flat = np.random.default_rng(0).normal(-50, 20, 400)  # noise about a flat curve
    narrowing = np.linspace(1.0, 0.1, 20)  # the last tenth: 0.147 and 0.1
    grid = {
        "vae": {0: run(climb_fall, [0.01, 15.9], narrowing)},
        "state": {0: run(flat, [0.01, 0.02])},  # a run stored before the spread was logged
    }
    rows = fig49_grid.collapse_rows(grid, NAMES)
    assert rows["VAE"]["collapsed"] == "1 of 1" and rows["VAE"]["largest approx-KL"] == 15.9
    assert rows["VAE"]["policy std at the end"] == pytest.approx(np.mean(narrowing[-2:]))
    assert rows["state"]["collapsed"] == "0 of 1"
    assert np.isnan(rows["state"]["policy std at the end"])
    text = fig49_grid.collapse_text(pd.DataFrame.from_dict(rows, orient="index"))
    assert (
        text.startswith("So far, the VAE (1 run) climbed from -50") and "1 of 1 collapsed" in text
    )
    assert "standard deviation at the end 0.12)" in text and text.count("standard dev") == 1
    assert fig49_grid.collapse_text(pd.DataFrame()) == "No run of this grid is stored yet."


def test_a_plateau_interval_that_covers_zero_is_not_called_a_fail():
    from thesis_rl.core.stats import ci

    grid = _grid({"vae": 100.0, "vaegan": 300.0, "state": 800.0, "blind": -50.0})
    task = fig49_grid.task_readings(grid, SEEDS, 100)
    task["plateau"] = ci(np.array([-0.06, 0.03, 0.01]))  # 2 % minus rises of 8, -1 and 1 %
    text = fig49_grid.task_text(task, grid, SEEDS)
    assert "(not shown: the interval covers 0), a rise of 2.7 % of its level" in text
    assert "(fails)" not in text


def test_the_pages_finding_carries_the_task_check_before_the_grid_is_whole():
    import pandas as pd

    from thesis_rl.repro.chapters import carracing_checks

    grid = _grid({"vae": 100.0, "vaegan": 300.0, "state": 800.0, "blind": -50.0},
                 missing={("vae", 5)})  # fmt: skip
    diffs, done = fig49_grid.differences(grid, SEEDS, [("vaegan", "vae")], NAMES, 100, 200)
    task = fig49_grid.task_readings(grid, SEEDS, 100)
    args = (diffs, done, grid, NAMES, pd.DataFrame())  # no run collapsed
    text = carracing_checks.drive_found_text(*args, task)
    assert "is still being run" in text and "Its task check is made already." in text
    assert "blind agent in final return is" in text and "(passes)" in text
    assert "task check" not in carracing_checks.drive_found_text(*args)
