"""Chapter 5.1's plumbing (repro.chapters.entropy_lr) on small stand-ins for the bandit's and the
mazes' results: the claims carry the thesis's comparisons, the maze gain is paired by seed, and
the findings count wins and losses as the verdicts say."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from thesis_rl.core.stats import Estimate
from thesis_rl.repro import claims
from thesis_rl.repro.chapters import entropy_lr
from thesis_rl.rl import bandit, nonstationary

BETTER = Estimate(0.1, 0.05, 0.15, 5, "t")  # dynamic better: static - dynamic above 0
WORSE = Estimate(-0.1, -0.15, -0.05, 5, "t")


def _bandit_claims():
    fig52 = {"pre_flip_gap": BETTER, "halfway_time": WORSE, "post_flip_area": BETTER}
    fig53 = dict(zip(bandit.METRICS, (BETTER, WORSE, WORSE)))
    best = dict(zip(bandit.METRICS, ("static 0.005", "static 0.005", "static 0.004")))
    return entropy_lr.bandit_claims(fig52, fig53, best, "static 0.003", "smoke")


class _Maze:
    """A maze result whose entropy-adaptive agent gains `gain` goals over every other, run by
    run, on top of run-to-run noise shared by all agents (paired by seed)."""

    def __init__(self, gain: float, seed: int):
        self.noise = np.random.default_rng(seed).normal(0, 10, 6)
        self.gain = gain
        self.step_size = {a: np.full(6, 0.5) for a in nonstationary.AGENTS}

    def reward_after_change(self, agent: str) -> np.ndarray:
        return 100 + self.noise + (self.gain if agent == "entropy_dyna_q" else 0.0)


def test_the_bandit_claims_name_their_comparison_and_metric_table_formats():
    records = _bandit_claims()
    assert [c.id for c in records[:2]] == [
        "ch5.fig5_2.dynamic_closer_before_flip",
        "ch5.fig5_2.dynamic_faster_after_flip",
    ]
    assert "best static rate (static 0.004) minus dynamic" in records[4].measure
    assert [c.unit for c in records[2:]] == list(entropy_lr.METRIC_UNITS)
    table = entropy_lr.metric_table({"dynamic": {"pre_flip_gap": BETTER}})
    assert table.loc["dynamic", "pre_flip_gap"] == "0.1 [0.05, 0.15]"
    view = entropy_lr.verdict_table(records, "static − dynamic")
    assert list(view.columns) == ["claim", "static − dynamic", "verdict", "scale"]


def test_the_maze_gain_is_paired_by_seed_and_the_findings_count_verdicts():
    mazes = {"blocking": _Maze(5.0, 0), "shortcut": _Maze(-5.0, 1)}
    reward_after, gain = entropy_lr.maze_gains(mazes)
    assert gain["blocking", "dyna_q"].value == pytest.approx(5.0)
    assert gain["blocking", "dyna_q"].high - gain["blocking", "dyna_q"].low < 1e-6  # noise cancels
    maze_records = entropy_lr.maze_claims(mazes, gain, "smoke")
    assert len(maze_records) == 2 * len(entropy_lr.REFS)
    table = entropy_lr.maze_table(mazes, reward_after)
    assert len(table) == 2 * len(nonstationary.AGENTS)
    records = _bandit_claims()
    res = SimpleNamespace(lr_mean=np.full((1, 3000), 0.002), index=lambda name: 0)
    cfg = SimpleNamespace(flip_at=1500, static_learning_rates=(0.001, 0.005))
    sens = {"wins": np.array([[3, 1], [2, 0]]), "lr_at_uniform": np.array([[0.01, 0.004]] * 2)}
    values, markdown = entropy_lr.findings(records, maze_records, res, "dynamic", cfg, sens, mazes)
    won = sum(claims.verdict(c) == claims.REPRODUCED for c in records[2:])
    assert won == 1 and "the dynamic rate on one" in markdown["bandit_answer"]
    assert values["n_all3"] == 1 and values["n_cells"] == 4
    assert "learning faster than any tested static rate" in markdown["grid_reason"]
    assert values["wins_small"] == 2 and values["wins_large"] == 2  # blocking wins, shortcut loses
    assert values["losses_large"] == 2 and values["step_blocking"] == 0.5
    assert markdown["blocking_dyna_q"].endswith(claims.verdict(maze_records[0]))
