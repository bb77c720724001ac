"""Fig. 4.9's task check: a curve still climbing fails the plateau check, a flat one passes, the
state arm must beat the blind agent, and the budget's words follow the runs."""

from __future__ import annotations

import numpy as np

from thesis_rl.core.results import Run
from thesis_rl.repro import task_check


def _run(returns, seed: int = 0) -> Run:
    returns = np.asarray(returns, float) + np.random.default_rng(seed).normal(0, 1, len(returns))
    end = 125 * np.arange(1, len(returns) + 1)
    return Run(
        meta={}, table={"end_step": end, "return": returns, "length": np.full(len(end), 125)}
    )


def test_a_climbing_curve_fails_and_a_flat_one_passes():
    climbing = [_run(np.linspace(0, 500, 800), s) for s in range(3)]
    flat = [_run(np.r_[np.linspace(0, 500, 400), np.full(400, 500.0)], s) for s in range(3)]
    assert task_check.relative_rise(climbing[0]) > 0.05
    assert abs(task_check.relative_rise(flat[0])) < 0.01
    assert task_check.plateau_margin(climbing).high < 0  # fails
    assert task_check.plateau_margin(flat).low > 0  # passes
    assert task_check.plateau_margin([]) is None
    assert np.isnan(task_check.relative_rise(_run([1.0, 2.0])))


def test_state_must_beat_blind_and_the_budget_is_read_from_the_curve():
    gap = task_check.beats_blind([600.0, 620.0, 640.0], [-50.0, -40.0, -60.0])
    assert gap.low > 0
    assert task_check.beats_blind([600.0], []) is None
    flat = _run(np.r_[np.linspace(0, 500, 400), np.full(1600, 500.0)])
    level = task_check.plateau_decisions(flat)
    assert 125 * 400 < level < 125 * 800  # once the 400-episode window has left the ramp
    assert task_check.plateau_decisions(_run([1.0] * 10)) is None
    text = task_check.budget_text({"state_driving": flat, "blind": _run(np.full(800, -50.0))})
    assert "the driving state ends at a mean return of 500" in text and "the blind agent" in text
    assert "within 5 % of its level" in text
    assert "not stored" in task_check.budget_text({})
