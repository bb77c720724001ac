"""Stored runs as per-seed arrays and tables (thesis_rl.repro.report)."""

import numpy as np
import pandas as pd
import pytest

from thesis_rl.core import results
from thesis_rl.core.stats import Estimate
from thesis_rl.repro import report


def _run(table, meta=None):
    return results.Run(
        meta=meta or {}, table={k: np.asarray(v) for k, v in table.items()}, path=None
    )


@pytest.fixture
def grid():
    return {
        ("gate", "Task-v0", 2): _run({"r": [1.0, 2.0, 3.0], "n": [2, 4, 6]}),
        ("gate", "Task-v0", 0): _run({"r": [0.0, np.nan, 4.0, 8.0], "n": [1, 1, 1, 1]}),
        ("gate", "Other-v0", 1): _run({"r": [9.0], "n": [1]}),
        ("base", "Task-v0", 0): _run({"r": [5.0, 5.0], "n": [1, 1]}),
        ("base", "Task-v0", 1): _run({"r": [6.0, 6.0], "n": [1, 1]}),
    }


def test_by_seed_selects_one_variant_with_seeds_ascending(grid):
    g = report.by_seed(grid, "gate", "Task-v0")
    assert list(g) == [0, 2]
    assert g[2] is grid[("gate", "Task-v0", 2)]
    assert report.by_seed(grid, "gate", "Missing-v0") == {}
    # a partial key selects nothing: the remaining element is not a seed
    assert report.by_seed(grid, "gate") == {}


def test_paired_seeds_is_the_sorted_intersection(grid):
    g, b = report.by_seed(grid, "gate", "Task-v0"), report.by_seed(grid, "base", "Task-v0")
    assert report.paired_seeds(g, b) == [0]
    assert report.paired_seeds(b) == [0, 1]
    with pytest.raises(ValueError, match="at least one"):
        report.paired_seeds()


def test_seed_columns_cut_each_run_and_keep_the_seed_order(grid):
    g = report.by_seed(grid, "gate", "Task-v0")
    cols = report.seed_columns(g, "r", first=3)
    np.testing.assert_array_equal(cols[0], [0.0, np.nan, 4.0])
    np.testing.assert_array_equal(cols[1], [1.0, 2.0, 3.0])
    cols = report.seed_columns(g, "r", seeds=[2, 0])
    assert [len(c) for c in cols] == [3, 4]
    with pytest.raises(KeyError, match=r"seeds \[5\]"):
        report.seed_columns(g, "r", seeds=[5])
    with pytest.raises(KeyError, match="no column 'x'"):
        report.seed_columns(g, "x")
    with pytest.raises(ValueError, match="first"):
        report.seed_columns(g, "r", first=0)


def test_a_column_can_be_a_function_of_the_table(grid):
    g = report.by_seed(grid, "gate", "Task-v0")
    ratio = report.seed_columns(g, lambda t: t["r"] / t["n"])
    np.testing.assert_allclose(ratio[1], [0.5, 0.5, 0.5])


def test_stack_column_cuts_to_the_shortest_run(grid):
    g = report.by_seed(grid, "gate", "Task-v0")
    x = report.stack_column(g, "r")
    assert x.shape == (2, 3)
    np.testing.assert_array_equal(x[1], [1.0, 2.0, 3.0])
    assert report.stack_column(g, "r", first=2).shape == (2, 2)
    assert report.stack_column({}, "r").shape == (0, 0)


def test_seed_means_skip_nan_or_keep_it(grid):
    g = report.by_seed(grid, "gate", "Task-v0")
    np.testing.assert_allclose(report.seed_means(g, "r"), [4.0, 2.0])
    kept = report.seed_means(g, "r", skip_nan=False)
    assert np.isnan(kept[0]) and kept[1] == 2.0
    np.testing.assert_allclose(report.seed_means(g, "r", first=1), [0.0, 1.0])
    # the same numbers as the loop it replaces
    loop = np.array([np.nanmean(g[s].table["r"][:3]) for s in (0, 2)])
    np.testing.assert_array_equal(report.seed_means(g, "r", first=3), loop)


def test_meta_records_pool_the_seeds_in_order():
    g = {
        1: _run({"r": [0]}, {"diag": {"cal": [{"e": 3}]}}),
        0: _run({"r": [0]}, {"diag": {"cal": [{"e": 1}, {"e": 2}]}}),
    }
    assert [c["e"] for c in report.meta_records(g, "diag", "cal")] == [1, 2, 3]
    with pytest.raises(KeyError, match=r"seed 0: meta\['diag'\] has no 'k'"):
        report.meta_records(g, "diag", "k")


def test_concat_tables_stacks_rows_in_run_order():
    runs = [_run({"a": [1, 2], "b": [3, 4]}), _run({"a": [5], "b": [6]})]
    frame = report.concat_tables(runs)
    pd.testing.assert_frame_equal(frame, pd.DataFrame({"a": [1, 2, 5], "b": [3, 4, 6]}))
    with pytest.raises(ValueError, match="at least one"):
        report.concat_tables([])


def test_interval_text_formats_all_three_numbers():
    e = Estimate(1.234, -0.25, 2.5, 5)
    assert report.interval_text(e) == "1.234 [-0.250, 2.500]"
    assert report.interval_text(e, "+.1f", unit=" %", show_n=True) == "+1.2 % [-0.2, +2.5] (n = 5)"
    assert report.interval_text(None) == "not stored yet"
    assert report.interval_text(None, missing="—") == "—"


def test_interval_text_names_the_interval_where_asked():
    t = Estimate(1.0, 0.5, 1.5, 5, "t")
    assert report.interval_text(t, ".1f", show_kind=True) == "1.0 [0.5, 1.5] (Student-t)"
    bca = Estimate(1.0, 0.5, 1.5, 30, "bca")
    assert (
        report.interval_text(bca, ".1f", show_kind=True, show_n=True)
        == "1.0 [0.5, 1.5] (BCa bootstrap, n = 30)"
    )
    # an estimate that does not record its interval gets no empty note
    assert report.interval_text(Estimate(1.0, 0.5, 1.5, 5), ".1f", show_kind=True) == (
        "1.0 [0.5, 1.5]"
    )


def test_estimate_fields_name_the_interval_ends():
    fields = report.estimate_fields("gap", Estimate(np.float64(1.0), 0.5, 2.0, 3))
    assert fields == {"gap": 1.0, "gap_lo": 0.5, "gap_hi": 2.0}
    assert all(type(v) is float for v in fields.values())


def test_resume_note_reads_the_run_files_record_of_its_resumes():
    from thesis_rl.repro.report import resume_note

    assert resume_note({}) == "not recorded (trained before exact resume)"
    assert resume_note({"resumed_at": [], "exact_resume": True}) == "not interrupted"
    assert resume_note({"resumed_at": [3700], "exact_resume": True}) == "resumed exactly at 3,700"
    assert resume_note({"resumed_at": [15, 20], "exact_resume": False}) == (
        "resumed not exactly at 15, 20"
    )


def test_the_balance_trial_table_marks_the_chosen_reading_and_applies_the_four_targets(tmp_path):
    import json

    from thesis_rl.repro import balance

    gan = dict(mse_ratio=0.3, speckle_ratio=1.5, edge_fidelity=0.9, dis_share=0.9)
    rows = {
        balance.REFERENCE: {"overrides": {"model": "vae"}, "mse_ratio": 0.25},
        "good": {"overrides": {"a": 1}, **gan, "acc_real": 0.8, "acc_rec": 0.7, "acc_gen": 0.9},
        "always right": {"overrides": {"a": 2}, **gan, "acc_real": 1, "acc_rec": 1, "acc_gen": 1},
        "speckled": {
            "overrides": {"a": 3},
            **{**gan, "speckle_ratio": 2.5},
            "acc_real": 0.8,
            "acc_rec": 0.7,
            "acc_gen": 0.9,
        },
    }
    path = tmp_path / "trials.json"
    path.write_text(json.dumps({"rows": rows}))
    assert balance.load_trials(tmp_path / "none.json") == {}
    table = balance.trial_table(balance.load_trials(path), chosen={"a": 1})
    assert list(table.index) == ["good ◀", "always right", "speckled"]
    assert table["passes"].tolist() == [True, False, False]
    assert table.loc["good ◀", "MSE ÷ VAE's"] == pytest.approx(1.2)


def test_the_ranked_dsprites_vaegan_is_the_balanced_one_where_it_is_scored():
    from thesis_rl.repro import balance

    assert balance.ranked_vaegan(["vae_beta1", "vaegan", "vaegan_balanced"]) == "vaegan_balanced"
    assert balance.ranked_vaegan(["vae_beta1", "vaegan", "noise"]) == "vaegan"
    with pytest.raises(ValueError, match="no VAE/GAN"):
        balance.ranked_vaegan(["vae_beta1", "vae_beta4"])


def test_gan_activity_reads_the_second_half_of_a_history():
    from thesis_rl.repro import balance

    # 4 rows logged every 10 steps; the discriminator stepped in 10, 0, 5 and 10 of them
    h = {
        "step": [9, 19, 29, 39],
        "dis_updates": [10, 10, 15, 25],
        "dec_updates": [10, 20, 30, 40],
        "acc_real": [1.0, 1.0, 0.6, 0.8],
        "acc_rec": [1.0, 1.0, 0.5, 0.7],
        "acc_gen": [1.0, 1.0, 1.0, 1.0],
    }
    out = balance.gan_activity(h)
    assert out["dis_share"] == pytest.approx(0.75)  # (0.5 + 1.0) / 2
    assert out["acc_real"] == pytest.approx(0.7) and out["acc_gen"] == 1.0
    old = {"step": [0, 50], "update_dis": [1.0, 0.0], "update_dec": [1.0, 1.0]}
    assert balance.gan_activity(old)["dis_share"] == 0.0 and np.isnan(
        balance.gan_activity(old)["acc_rec"]
    )


def test_a_training_budget_row_counts_the_passes_over_the_data():
    from types import SimpleNamespace

    from thesis_rl.repro.report import training_budget

    cfg = SimpleNamespace(total_steps=300, minibatch_size=64, learning_rate=1e-4, beta=4.0,
                          latent_dim=10)  # fmt: skip
    row = training_budget(cfg, 1_000, "passes", beta=True)
    assert list(row) == ["total_steps", "minibatch_size", "learning_rate", "beta", "latent",
                         "passes"]  # fmt: skip
    assert row["passes"] == 19.2 and "beta" not in training_budget(cfg, 1_000, "passes")
