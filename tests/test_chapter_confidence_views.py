"""Chapter 3's figures and display tables (repro.chapters.confidence_figures and
confidence_tables) on the small stand-in grid of test_chapter_confidence: each figure draws what
its caption says from the runs it is given, and each table and glued value reads the right
column."""

from __future__ import annotations

from types import SimpleNamespace

import matplotlib
import numpy as np
import pytest

from tests.test_chapter_confidence import _gated, _grid
from thesis_rl.core.stats import Estimate
from thesis_rl.repro.chapters import confidence_figures as figs
from thesis_rl.repro.chapters import confidence_tables as tabs

matplotlib.use("Agg")


def _with_episodes(runs):
    for run in runs.values():
        run.table["episodes"] = np.arange(1, 11) * 5.0
    return runs


def test_fig_32_centres_its_intervals_on_the_mean():
    obs = np.random.default_rng(0).normal(3.0, 2.0, (500, 9))
    fig = figs.gate_intervals(obs, dims=(0, 8))
    ax = fig.axes[1]
    spans = [p for p in ax.patches if p.get_alpha() == 0.12]
    assert len(fig.axes) == 2 and len(spans) == 3 and ax.get_title() == "Hopper state dim 8"
    one = spans[0]  # the ±1σ span
    mu, sd = obs[:, 8].mean(), obs[:, 8].std()
    assert (one.get_x(), one.get_x() + one.get_width()) == pytest.approx((mu - sd, mu + sd))


def test_fig_35_names_each_arm_with_its_seeds_and_leaves_out_a_lone_seed():
    runs = _with_episodes(_grid())
    del runs[("dyna", "Hopper-v5", 1)], runs[("dyna", "Hopper-v5", 2)]
    envs = ("Pendulum-v1", "Hopper-v5")
    fig = figs.learning_curves(runs, envs, figs.STORED_STYLE, count="{label} ({n} seeds)")
    labels = [t.get_text() for t in fig.axes[1].get_legend().get_texts()]
    assert labels == ["PPO (no model steps) (3 seeds)", "Dyna-PPO + ±1σ gate (3 seeds)"]
    line = fig.axes[0].get_lines()[0]  # PPO's mean over seeds on Pendulum
    assert np.mean(line.get_ydata()) == pytest.approx(-10.0, abs=0.1)
    fig, table = figs.million_steps(runs, ("ppo", "dyna"), "Hopper-v5")
    assert list(table.index) == ["PPO"]  # one seed of dyna: no curve, no row
    final = table.loc["PPO", "final return"]  # the last tenth of the epochs, over 3 seeds
    assert float(final.split()[0]) == pytest.approx(10.0, abs=0.5) and final.endswith("(n=3)")


def test_the_acceptance_figure_and_the_shrinkage_marks_read_the_gates_columns():
    runs = _gated(_grid(), ("dyna_ci",), accept=(0.2, 0.6))
    for run in runs.values():
        run.table |= {"err1_model": np.full(10, 0.5), "pilot_accept_k1": np.full(10, 0.3)}
        run.table["ref_centred_k1"] = np.full(10, 0.02)
    fig = figs.acceptance(runs, {"dyna_ci": "±1σ"}, epochs=8)
    (line,) = fig.axes[0].get_lines()
    assert len(line.get_ydata()) == 8 and line.get_ydata()[0] == pytest.approx(0.2)
    assert [ln.get_ydata()[0] for ln in fig.axes[1].get_lines()] == pytest.approx([0.3, 0.02])
    marks = figs.shrinkage_marks(runs)
    assert set(marks) == {(e, "dyna_ci") for e in ("Hopper-v5", "Pendulum-v1", "Swimmer-v5")}
    m = marks[("Hopper-v5", "dyna_ci")]
    assert m["sim_skipped"] == 0 and m["err1_model"] == pytest.approx(0.5)
    assert figs.shrinkage_curves(None) == {}
    fig = figs.shrinkage({}, marks)  # the marks alone, before the replay is stored
    assert len(fig.axes[0].get_lines()) == 3


def test_the_tables_read_the_benchmark_and_the_healthy_bonus():
    bench = {
        "median_seconds": dict(
            ppo_collect=1.0, ppo_update=0.5, dyna_collect=1.0, dyna_fit=2.0, dyna_sim=0.5,
            dyna_update=0.5,
        ),
        "mc_dropout": {"B=1": {"ratio": 6.0}, "B=256": {"ratio": 1.01}},
        "ratio_dyna_over_ppo": 2.67, "epochs": 5, "load_avg_at_start": [1.5], "cpu_count": 2,
    }  # fmt: skip
    cost, text = tabs.epoch_cost(bench)
    assert cost.loc["epoch"].tolist() == [1.5, 4.0]
    assert "= 2.67 (median of 4 epochs" in text and "6.0x for B = 1" in text
    assert tabs.healthy_values({}, 2048) == {
        "healthy_share": pytest.approx(np.nan, nan_ok=True),
        "hopper_epoch_sum": pytest.approx(np.nan, nan_ok=True),
    }
    v = tabs.healthy_values(_grid(), 50)  # PPO's epoch sums on Hopper are about 100
    assert v["healthy_share"] == pytest.approx(0.5, rel=0.02)
    import pandas as pd

    reference = pd.DataFrame({"±1σ centred": [0.015, 0.42]}, index=["Hopper-v5", "Pendulum-v1"])
    assert tabs.reference_values(reference, 1000) == {
        "ref_steps": 1000, "ref_hopper": "2%", "ref_pendulum": "42%"
    }  # fmt: skip


def test_a_gate_that_keeps_nothing_is_ppo_seed_for_seed():
    runs = _gated(_grid(), ("dyna_ci",))
    for s in range(3):  # a gate that skipped everything on Hopper: PPO's numbers
        run = runs[("dyna_ci", "Hopper-v5", s)]
        run.table["real_reward_sum"] = runs[("ppo", "Hopper-v5", s)].table["real_reward_sum"]
        run.table["sim_kept"] = np.zeros(10)
        run.table["sim_skipped"] = np.ones(10)
    grid = {("dyna_ci_res",) + k[1:] if k[0] == "dyna_ci" else k: r for k, r in runs.items()}
    same, table = tabs.same_as_ppo(grid, ("Hopper-v5", "Swimmer-v5"), ("dyna_ci_res", "x"))
    assert table.loc[("Hopper-v5", "dyna_ci_res"), "seeds equal to PPO"] == 3
    v = tabs.skip_values(same, "Hopper-v5/1M")
    assert v["ppo_hopper_skipped"] == "100%" and v["ppo_hopper_kept"] == "0"
    assert v["ppo_hopper_same"] == "3 of 3" and v["ppo_1m_same"] == "0 of 0"
    assert v["ppo_env_same"] == "Swimmer 0 of 3"


def test_the_glued_values_of_the_gates():
    mech = {"real": 0.015, "literal": 0.6, "primary": 0.02}
    v = tabs.mechanism_values(mech, {})
    assert v["mech_real"] == "1.5%" and v["mech_times"] == "40" and "mech_lit_err" not in v
    cfg = SimpleNamespace(model_steps=128, ppo=SimpleNamespace(horizon=2048))
    assert tabs.bias_values([{"selection KL": np.nan}], cfg) == {
        "selection_bias": "not measured yet", "sim_share": "128 of an epoch's 2,176"
    }  # fmt: skip
    b = tabs.bias_values([{"selection KL": 0.1}, {"selection KL": 0.3}], cfg)
    assert b["selection_bias"] == "0.10 to 0.30 nats per state"
    e = Estimate(5.0, 1.0, 9.0, 5, "t")
    v = tabs.keep_values({("a", "b"): e}, [("a", "b"), ("c", "b")])
    assert v["keep_a_over_b_kind"].endswith("5 seeds") and v["keep_a_over_b"].startswith("+5.0")
    assert v["keep_c_over_b"] == "not stored yet" and v["keep_c_over_b_kind"] == "—"
