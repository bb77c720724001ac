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


def test_the_ablation_reads_the_grid_that_decides_once_it_has_finished(tmp_path):
    from thesis_rl.core.stats import Estimate

    g = ch3.Grids(tmp_path, {}, tmp_path / "grid", {})
    stored = Estimate(5.0, 1.0, 9.0, 5, "t")
    assert ch3.ablation_claim({}, None, {}, {}, {}, 5, False, g) is None
    c = ch3.ablation_claim({}, stored, {}, {}, {}, 5, False, g)
    assert "(stored grid)" in c.measure and c.ours is stored
    primary = Estimate(-2.0, -4.0, 0.5, 10, "t")
    keep = {("res_ci_drop", "dyna_res"): Estimate(3.0, 1.0, 5.0, 5, "t")}
    c = ch3.ablation_claim(
        {"primary": primary, "literal": stored},
        stored,
        keep,
        {"res_ci_drop": "drop a rejected transition"},
        {"res_ci_drop": "random_drop"},
        5,
        True,
        g,
    )
    assert c.ours is primary and c.thesis_value == 14.94 and "is PPO, seed for seed" in c.note
    names = [r.name for r in c.other_readings]
    assert names == [
        "literal model (grid that decides)",
        "stored grid (5 seeds, literal model)",
        "drop a rejected transition over no gate (primary model, 5 seeds)",
    ]


def test_the_grid_check_waits_for_a_finished_arm_and_the_ratios_read_one_step(tmp_path):
    import pandas as pd

    g = ch3.Grids(tmp_path, {}, tmp_path / "grid", {})  # nothing finished
    assert ch3.grid_check_claims({("Hopper-v5", "primary"): np.array([0.4, 0.5])}, g) == []
    table = pd.DataFrame({"model": [0.4], "copy": [1.0], "linear": [0.5]}, index=["1-step"])
    valid = {("Hopper", "primary"): table}
    assert ch3.copy_ratios(valid) == {("Hopper", "primary"): pytest.approx(0.4)}
    from thesis_rl.core.stats import Estimate

    values, markdown = ch3.grid_model_findings(valid, {("Hopper", 1): Estimate(0.8, 0.7, 0.9, 3)})
    assert markdown["grid_ratio"] == "Hopper primary 0.40"
    assert values["lin_hopper_word"] == "better than" and values["lin_hopper_1"].startswith("0.80")


def test_convergence_on_hopper_moves_to_the_1m_runs_once_they_have_finished(tmp_path):
    from thesis_rl.core.stats import Estimate

    g = ch3.Grids(tmp_path, {}, tmp_path / "grid", {})
    stored = {"Pendulum-v1": Estimate(1.0, 0.5, 1.5, 5, "t"), "Hopper-v5": Estimate(2.0, 1, 3, 5)}
    before = ch3.convergence_claims(stored, {}, "", g)
    assert [c.id for c in before] == ["ch3.fig3_5.pendulum.converge", "ch3.fig3_5.hopper.converge"]
    assert before[1].ours is stored["Hopper-v5"]
    one_m = {"dyna_res": Estimate(4.0, 2, 6, 3), "dyna_ci_res": Estimate(0.0, 0, 0, 3)}
    after = ch3.convergence_claims(stored, one_m, "it is PPO", g)
    hop = after[1]
    assert hop.ours is one_m["dyna_res"] and "1M steps" in hop.measure
    assert hop.other_readings[0].note == "it is PPO" and after[0].ours is stored["Pendulum-v1"]


def test_the_gate_readings_and_their_random_control(tmp_path):
    from thesis_rl.core.stats import Estimate
    from thesis_rl.repro.chapters import confidence_gates as gates

    runs = _grid()
    for run in runs.values():
        run.table["t_fit_s"] = np.full(10, 2.0)
        run.table["t_sim_s"] = np.full(10, 0.5)
    table = gates.readings_table(runs, {"dyna": "no gate", "dyna_ci": "±1σ"}, epochs=5)
    assert table.loc["no gate", "vs Dyna-PPO (%)"] == "—" and table.loc["±1σ", "seeds"] == 3
    assert table.loc["±1σ", "fit s/epoch"] == 2.0
    g = ch3.Grids(tmp_path, runs, tmp_path / "grid", {})
    matched = {"res_ci_drop": "random_drop", "res_calibrated": "random_cal"}
    assert gates.random_control_claim({}, matched, None, g) is None
    stored = Estimate(1.0, -2.0, 4.0, 3, "t")
    c = gates.random_control_claim({}, matched, stored, g)
    assert c.ours is stored and "rate-matched random gate" in c.measure
    drop = Estimate(3.0, 1.0, 5.0, 5, "t")
    c = gates.random_control_claim({("res_ci_drop", "random_drop"): drop}, matched, stored, g)
    assert c.ours is drop and len(c.other_readings) == 1  # the stored grid beside it


def test_table31_on_the_grid_that_decides_waits_for_its_primary_arms(tmp_path, monkeypatch):
    from thesis_rl.repro import settings
    from thesis_rl.repro.chapters import confidence_table31 as t31

    monkeypatch.setitem(settings.DECIDING_SEEDS, "Hopper-v5", (0, 1, 2))
    runs = _grid()
    est = ch3.table31_estimates(runs)
    g = ch3.Grids(tmp_path, runs, tmp_path / "grid", {})
    stored31 = ch3.stored_table31_claims(est, g)
    mech = {"real": 0.05, "primary": 0.01, "literal": 0.9}
    key = ("primary", "dyna_ci", "Hopper-v5")
    x = np.array([1.0, 2.0, 3.0])
    assert not t31.complete({key: x[:2]}, key) and t31.complete({key: x}, key)
    kept = {("Hopper-v5", "dyna_ci_res"): {"kept": 40, "identical": 0, "seeds": 3}}
    final = t31.final_claims(stored31, {key: x}, mech, kept, g)
    by_id = {c.id: c for c in final}
    hop = by_id["ch3.table3_1.hopper.ci"]
    assert "the grid that decides" in hop.measure and hop.ours.value == pytest.approx(2.0)
    assert hop.identical == ""
    same = {("Hopper-v5", "dyna_ci_res"): {"kept": 0, "identical": 3, "seeds": 3}}
    assert t31.is_ppo(same, "Hopper-v5", "dyna_ci_res")
    (ppo_hop,) = [
        c
        for c in t31.final_claims(stored31, {key: np.zeros(3)}, mech, same, g)
        if c.id == "ch3.table3_1.hopper.ci"
    ]
    assert ppo_hop.identical.startswith("the ±1σ gate kept no simulated transition")
    assert by_id["ch3.table3_1.pendulum.ci"] is stored31["ch3.table3_1.pendulum.ci"]
    assert hop.other_readings[0].name.startswith("stored grid (3 seeds")
    table = t31.final_table(final, {})
    assert table.loc["hopper.ci", "model"] == "primary"
    assert table.loc["pendulum.ci", "model"] == "literal"


def _gated(runs, arms, accept=(0.2, 0.6)):
    """Give the runs of `arms` the gate's columns: acceptance rising from accept[0] to
    accept[1] over their 10 epochs, 100 candidates an epoch, nothing skipped."""
    for (arm, _, _), run in runs.items():
        if arm in arms:
            cand = np.full(10, 100.0)
            run.table |= {
                "sim_candidates": cand,
                "sim_accepted": cand * np.linspace(*accept, 10),
                "sim_kept": cand * np.linspace(*accept, 10),
                "sim_skipped": np.zeros(10),
                "selection_kl": np.full(10, 0.1),
            }
    return runs


def test_the_acceptance_rise_and_the_gate_tables(tmp_path):
    from thesis_rl.core.stats import Estimate
    from thesis_rl.repro.chapters import confidence_gates as gates

    runs = _gated(_grid(), ("dyna_ci",))
    rise = {"dyna_ci": Estimate(0.3, 0.2, 0.4, 3, "t")}
    table = gates.acceptance_table(runs, {"dyna_ci": "±1σ"}, rise, epochs=10)
    assert table.loc[0, "mean acceptance"] == pytest.approx(0.4)
    assert table.loc[0, "epochs skipped"] == 0 and table.loc[0, "seeds"] == 3
    g = ch3.Grids(tmp_path, runs, tmp_path / "grid", {})
    c = gates.acceptance_claim(rise, g)
    assert c.id == "ch3.s3_3_2.acceptance_rises" and c.ours is rise["dyna_ci"]
    assert gates.acceptance_claim({"dyna_ci": None}, g) is None
    grid = {k if k[0] != "dyna_ci" else ("res_ci_drop",) + k[1:]: r for k, r in runs.items()}
    grid = _gated(grid, ("res_ci_drop",))
    rows, effects = gates.gate_tables(grid)
    assert [r["env"] for r in rows] == ["Pendulum", "Hopper", "Swimmer"]
    assert {r["gate"] for r in rows} == {"±1σ, drop"}
    assert effects[0]["over PPO (%)"].startswith("+10.00") and effects[0]["seeds"].startswith(
        "3 of"
    )
    assert gates.gate_tables({}) == ([], [])


def test_the_findings_quote_table31_as_recorded(tmp_path):
    import pandas as pd

    from thesis_rl.repro.chapters import confidence_table31 as t31

    runs = _grid()
    g = ch3.Grids(tmp_path, runs, tmp_path / "grid", {})
    stored31 = ch3.stored_table31_claims(ch3.table31_estimates(runs), g)
    acc = pd.DataFrame({"gate": ["±1σ (§3.3.1)"], "mean acceptance": [0.25]})
    out = t31.findings(
        list(stored31.values()),
        {},
        abl_grid={},
        abl_est=None,
        conv_1m={},
        ratio={},
        stored31=stored31,
        stored_random=None,
        acc_table=acc,
        ref_runs={},
        rho={},
        gate_name="±1σ (§3.3.1)",
    )
    assert out["f_hopper_ci"].startswith("+10.0") and out["f_hopper_ci_kind"].endswith("n = 3")
    assert out["f_hopper_t"] == "+17.54 %" and out["f_abl_t"] == "+14.94 %"
    assert out["f_old_acc"] == "25%" and out["f_abl_kind"] == "—"


def test_the_deciding_table_marks_a_cell_not_finished_until_its_seeds_are_in(monkeypatch):
    from thesis_rl.repro import settings
    from thesis_rl.repro.chapters import confidence_table31 as t31

    monkeypatch.setitem(settings.DECIDING_SEEDS, "Hopper-v5", (0, 1, 2))
    assert t31.deciding_table({}, {}) is None
    table = t31.deciding_table(
        {
            ("primary", "dyna", "Hopper-v5"): np.array([1.0, 2.0]),
            ("literal", "dyna", "Hopper-v5"): np.array([-1.0, 0.0, 1.0]),
        },
        {},
    )
    rows = table.reset_index().set_index("model")
    assert rows.loc["primary", "verdict"] == "not finished"
    assert rows.loc["primary", "seeds"] == "2 of 3"
    assert (
        rows.loc["literal", "verdict"] != "not finished"
        and rows.loc["literal", "thesis"] == "+17.54"
    )


def test_the_shrinkage_findings_read_where_the_curves_cross_a_half():
    from thesis_rl.repro.chapters import confidence_gates as gates

    lam = np.linspace(0, 1, 11)
    curve = {
        "lambda": lam,
        "acceptance": lam,  # half the predictions pass at lambda 0.5
        "skipped_share": 1 - lam,  # half the epochs kept at lambda 0.5
        "onestep_error": 1 + lam,  # the error grows with shrinkage
        "copy_error": np.full(11, 1.2),
        "real_pass": np.full(11, 0.05),
        "gaussian_pass": np.full(11, 0.015),
    }
    shrunk = SimpleNamespace(
        meta={"replayed": {"Hopper-v5": {"sim_skipped": [1, 1, 0, 0]}}, "config": {"skip": 2}}
    )
    out = gates.shrinkage_findings({"Hopper-v5": curve}, shrunk)
    assert out["shr_hopper_lam"] == "0.50" and out["shr_hopper_err"] == "1.50"
    assert out["shr_hopper_keepx"] == "1.2" and out["shr_hopper_rule"] == "0%"
    assert out["shr_pendulum_lam"] == "n/a" and out["shr_worse"] == "worse than"


def test_the_calibration_checks_and_the_model_step_claim(tmp_path):
    from thesis_rl.core.stats import Estimate
    from thesis_rl.repro.chapters import confidence_gates as gates

    g = ch3.Grids(tmp_path, {}, tmp_path / "grid", {})
    rho = {"dyna": Estimate(0.3, 0.2, 0.4, 3, "t"), "dyna_delta": Estimate(0.1, 0.0, 0.2, 3)}
    checks = gates.calibration_claims(rho, g)
    assert [c.id for c in checks] == [
        "ch3.mc_dropout_calibration.dyna",
        "ch3.mc_dropout_calibration.dyna_delta",
    ]
    assert all(c.kind == "check" and c.unit == "ρ" for c in checks)
    assert gates.model_steps_claim(None, g) is None
    c = gates.model_steps_claim(Estimate(1.0, -2.0, 4.0, 3, "t"), g)
    assert c.id == "ch3.s3_3_2.more_steps_not_better" and c.kind == "shape"


def test_the_pass_rates_are_nan_until_their_arms_have_finished():
    from thesis_rl.repro.chapters import confidence_gates as gates

    rates = gates.pass_rates({})
    assert rates["gauss"] == pytest.approx(0.6827**11, rel=1e-3)  # 11 independent dimensions
    assert all(np.isnan(v) for k, v in rates.items() if k != "gauss")


def test_the_million_step_convergence_waits_for_every_seed_and_says_when_the_gate_kept_nothing():
    m1 = "Hopper-v5/1M"
    grid = {}
    for s in range(3):
        for arm in ("ppo", "dyna_res", "dyna_ci_res"):
            run = _run(100.0 + 10.0 * (arm != "ppo"), s)
            run.table["sim_kept"] = np.zeros(10)  # the gate kept nothing
            grid[(arm, m1, s)] = run
    gaps, note, v = ch3.convergence_1m(grid)
    assert set(gaps) == {"dyna_res", "dyna_ci_res"} and "PPO bit for bit" in note
    assert v == {"finished": "ppo 3 of 3, dyna_res 3 of 3, dyna_ci_res 3 of 3", "kept": 0.0,
                 "seeds": 3}  # fmt: skip
    grid[("dyna_ci_res", m1, 0)].table["sim_kept"] = np.ones(10)
    del grid[("ppo", m1, 2)]  # one seed short: no reading yet
    gaps, note, v = ch3.convergence_1m(grid)
    assert (
        gaps == {} and note == "" and v["kept"] == 10.0 and v["finished"].startswith("ppo 2 of 3")
    )
