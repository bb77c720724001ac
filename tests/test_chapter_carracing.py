"""Chapter 4.2's plumbing (repro.chapters.carracing*) on small stand-ins: the encoder grid reads
one number per encoder, its intervals and checks name the right models, the probes' tables read
each code's splits, the three-seed table scores the last episodes, and the summary counts the
verdicts it quotes."""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import matplotlib
import numpy as np
import pandas as pd
import pytest

from thesis_rl.core.results import Run
from thesis_rl.core.stats import Estimate
from thesis_rl.repro import claims
from thesis_rl.repro.chapters import carracing as ch4b
from thesis_rl.repro.chapters import carracing_checks as ch4b_checks
from thesis_rl.repro.chapters import carracing_claims as ch4b_claims
from thesis_rl.repro.chapters import carracing_figures as ch4b_fig
from thesis_rl.repro.chapters import carracing_grid as ch4b_grid
from thesis_rl.repro.chapters import carracing_ppo as ch4b_ppo
from thesis_rl.repro.chapters import carracing_probes as ch4b_probes

matplotlib.use("Agg")
ROOT = Path(__file__).resolve().parents[1]
KINDS = {"vae": "vae", "vaegan": "vaegan_balanced", "vae_pixel": "vae_pixel"}
NAMES = {"vae": "VAE", "vaegan": "VAE/GAN", "vae_pixel": "pixel VAE"}


def _encoder_grid(edge=(0.6, 0.7, 0.65), stored=True):
    """Three encoders of each kind; the VAE/GAN's edges steeper by 0.2, the pixel VAE's alike."""
    stems, rows, reads = {}, {}, {}
    for m, kind in KINDS.items():
        stems[kind] = {s: f"data/ch4_encoders/{kind}_paper_s{s}" for s in range(3)}
        for s in range(3):
            gain = 0.2 if m in ("vaegan", "vae_pixel") else 0.0
            rows[(kind, s)] = {
                "MSE ÷ mean frame's": 0.1 * (1 + 0.05 * s),
                "edge fidelity": edge[s] + gain,
                "speckle ×": 1.2 + 0.1 * s,
                "KL (nats)": 20.0 + s,
            }
            reads[(kind, s)] = {
                "curve, 10-NN": 0.7 + 0.01 * s,
                "over thumbnail": 0.05 + 0.01 * s,
                "forward ÷ copy, k=1": 0.5 + 0.05 * s,
            }
    return ch4b_grid.EncoderGrid(stems, rows, reads, KINDS, NAMES, stored=stored)


def test_the_encoder_grid_reads_one_number_per_encoder_and_its_checks():
    eg = _encoder_grid()
    assert eg.values("vaegan", "edge fidelity").tolist() == pytest.approx([0.8, 0.9, 0.85])
    assert eg.n("vae") == 3 and eg.files("vae")[0] == "data/ch4_encoders/vae_paper_s0.json.gz"
    assert _encoder_grid(stored=False).files("vae") == []
    no_curve = Estimate(0.0, 0.0, 0.0, 0)
    r = ch4b_grid.readings(eg, 1, 0.25, no_curve, pixel_on_grid=True)
    assert r["edge"].value == pytest.approx(0.2) and r["edge"].low > 0
    assert r["edge_pixel"].value == pytest.approx(0.0, abs=1e-12)  # as sharp as the control
    assert r["equiv"].value == pytest.approx(0.25)  # identical pixel errors: the whole margin
    assert r["forward"].value == pytest.approx(0.45)  # 1 - the mean ratio
    assert r["speckle"]["vae"].value == pytest.approx(
        np.mean(np.log(2 / np.array([1.2, 1.3, 1.4])))
    )
    t = ch4b_grid.texts(eg, r, "3 encoders", 3)
    assert t["sharp_mechanism_text"].startswith("So the edges come from the loss weights")
    assert t["steeper_text"].startswith("Its edges are the steeper ones")
    assert t["kl_grid_text"].startswith("VAE 20/21/22")
    checks = ch4b_grid.code_checks(eg, r, "3 encoders", 5, kind="check", scale="paper")
    assert [c.id for c in checks][:2] == ["ch4.check.no_speckle.vae", "ch4.check.no_speckle.vaegan"]
    assert checks[-1].id == "ch4.check.codes_beat_thumbnail.vae_pixel" and checks[-1].ours.low > 0
    r = ch4b_grid.readings(eg, 1, 0.25, no_curve, pixel_on_grid=False)
    assert r["edge_pixel"] is None
    assert "has 3 of 3 encoders stored" in ch4b_grid.texts(eg, r, "", 3)["edge_pixel_grid_text"]


def _probes(levels):
    """name -> two splits of probe results, each score at the name's level."""
    out = {}
    for name, level in levels.items():
        split = {
            lab: {key: level for _, key in ch4b_probes.PROBE_ROWS}
            for lab, _ in ch4b_probes.PROBE_ROWS
        }
        out[name] = [split, {lab: dict(v) for lab, v in split.items()}]
    return out


def test_the_probe_tables_read_each_codes_splits_and_name_the_best_reader():
    probes = _probes(
        {"VAE": 0.6, "VAE/GAN": 0.7, "random encoder": 0.55, "pixel thumbnail": 0.65,
         "ground-truth state": 0.9}
    )  # fmt: skip
    assert ch4b_probes.per_seed(probes, "VAE", "curve", "knn_r2").tolist() == [0.6, 0.6]
    assert ch4b_probes.split_cell(np.array([np.nan]), 100) == "n/a"
    quality = {"VAE": [{"silhouette": 0.1, "knn_balanced_accuracy": 0.6}] * 2, "VAE/GAN": []}
    table, maps, v = ch4b_probes.probe_tables(probes, quality, 100, 2)
    assert list(table.columns) == ["VAE", "VAE/GAN", "untrained", "thumbnail", "state"]
    assert table.loc["curve, k-NN", "state"].startswith("0.90")
    assert v["readers_text"].startswith("The ground-truth state reads every label best")
    assert maps.loc["VAE/GAN", "silhouette (curve vs straight)"] == "n/a"
    beats = {"VAE": Estimate(-0.05, -0.1, -0.01, 3), "VAE/GAN": Estimate(0.05, 0.01, 0.1, 3)}
    readings = {
        "curve_diff": Estimate(0.1, 0.05, 0.15, 2),
        "beats_thumbnail": beats,
        "map_diff": None,
    }
    out = ch4b_probes.probe_values(probes, quality, {"vae": "VAE", "vaegan": "VAE/GAN"}, readings)
    assert out["curve_knn_state"] == pytest.approx(0.9) and out["map_diff_text"].startswith("not")
    assert out["thumb_text"].startswith("The VAE's codes read the curve worse than the thumbnail")
    assert out["thumb_text"].endswith(".") and out["pair_text"] == ""


def test_the_encoder_table_counts_the_plateaus():
    rows = {
        ("vae", 0): dict.fromkeys(ch4b_probes.SHOWN, 0.12345) | {"plateau": "reached"},
        ("vaegan_balanced", 0): dict.fromkeys(ch4b_probes.SHOWN, 1.0) | {"plateau": "not reached"},
    }
    table, v = ch4b_probes.encoder_table(rows, 60_000)
    assert v == {"encoder_updates": "60,000", "encoders_plateau": "1 of 2"}
    assert table.iloc[0]["edge"] == 0.123 and table.iloc[1]["plateau"] == "no"


def _arm_runs():
    def run(level, seed):
        ret = level + np.random.default_rng(seed).normal(0, 1, 120)
        return Run(meta={"wall_time_s": 600.0}, table={"return": ret})

    return {
        "vae": {s: run(100.0, s) for s in range(3)},
        "vaegan": {s: run(150.0, s) for s in range(3)},
        "random": {},
        "state": {s: run(300.0, s) for s in range(2)},
    }


def test_the_three_seed_table_scores_the_last_episodes(monkeypatch):
    monkeypatch.setattr(
        "thesis_rl.repro.settings.LATENT_ARMS", ("vae", "vaegan", "random", "state")
    )
    arm_runs = _arm_runs()
    f = ch4b_ppo.finals(arm_runs, "vaegan", [0, 1, 2], last=100)
    assert f.shape == (3,) and f.mean() == pytest.approx(150.0, abs=0.5)
    readings = {"ppo_diff": Estimate(50.0, 40.0, 60.0, 3), "vae_random": None}
    table, v = ch4b_ppo.three_seed_table(arm_runs, 100, 200, 100_000, readings, ["random seed 0"])
    assert table.loc["random encoder", "episodes per run"] == "not stored"
    assert table.loc["VAE/GAN", "seeds"] == 3 and table.index.name == "100,000 decisions per run"
    assert v["vae_random_text"] == "not run" and v["ppo_pair_n"] == 3
    assert np.isnan(v["ppo_final_random"]) and v["ppo_missing"] == "random seed 0"
    fig = ch4b_ppo.plot_fig49([], smooth=10)  # nothing stored: the axes say so
    assert fig.axes[0].texts[0].get_text() == "no run of this grid is stored yet"
    fig = ch4b_ppo.plot_fig49([("VAE (3)", list(arm_runs["vae"].values()), "vae", False)], 10)
    assert fig.axes[0].get_lines()[0].get_color() == "tab:blue"


def test_the_provenance_and_the_reconstruction_table():
    cfg = SimpleNamespace(total_steps=60_000, minibatch_size=100, learning_rate=1e-4, latent_dim=16)
    models = {m: SimpleNamespace(cfg=cfg) for m in ("vae", "vaegan")}
    meta = {m: {"wall_time_s": 3600.0, "command": f"train {m}", "resumed_at": []} for m in models}
    rollouts = [{"frames": np.zeros((10, 2))}] * 3
    table, v = ch4b.provenance(
        models, {"vae": "VAE", "vaegan": "VAE/GAN"}, meta, 3_000_000, rollouts
    )
    assert table.loc["VAE", "passes over the training frames"] == 2.0
    assert v["n_frames"] == 30 and v["model_commands"] == "train vae; train vaegan"
    e = Estimate(0.002, 0.001, 0.003, 5)
    assert ch4b.pm(ch4b.milli(e), ".1f") == "2.0 ± 1.0"
    scores = {k: pd.DataFrame({"flat_orig": [0.001, 0.003]}) for k in ("VAE", "VAE/GAN")}
    m = {key: {k: e for k in scores} for key in ("edge", "speckle", "flat_noise", "mse", "sharp")}
    recon = ch4b.recon_table(m, scores, 2)
    assert recon.loc["pixel MSE (10⁻³)", "VAE"] == "2.00 ± 1.00"
    assert recon.loc["flat noise (10⁻³)", "frame itself"] == "2.000"
    trials, v = ch4b.balance_trials(ROOT / "data/carracing_models/balance_trials.json")
    assert trials.index.str.endswith("◀").sum() == 1 and v["trial_passing"]
    assert np.isfinite(v["trial_chosen_speckle"])


def test_the_discriminator_activity_reads_the_logged_counts():
    h = {"step": np.arange(0, 1000, 100), "dis_updates": np.arange(1, 11) * 50.0,
         "dec_updates": np.arange(1, 11) * 100.0, "acc_real": np.full(10, 0.8)}  # fmt: skip
    fig, table = ch4b.discriminator_activity({"balanced": Run(meta={}, table=h)})
    (share,) = table.iloc[:, 0]
    assert share.startswith("0.50")  # half the steps after the warm-up
    assert len(fig.axes[1].get_lines()) == 1  # the one logged accuracy


def _claim(cid, value, low, high, kind="ordering"):
    return claims.Claim(
        id=cid, statement="s", source="§0", kind=kind, measure="m",
        ours=Estimate(value, low, high, 10), scale="paper",
    )  # fmt: skip


def test_both_orderings_hold_only_when_each_does_and_the_summary_counts_verdicts():
    both = ch4b_claims.both_hold(Estimate(2.0, 1.0, 3.0, 5), Estimate(10.0, 2.0, 18.0, 3))
    assert (both.value, both.low, both.high, both.n) == (1.25, 0.25, 2.25, 3)
    assert ch4b_claims.both_hold(Estimate(2.0, 1.0, 3.0, 5), Estimate(-1.0, -3.0, 1.0, 3)).low < 0
    checks = [_claim("ch4.check.trained_beats_random.vae", 1.0, -2.0, 4.0, kind="check")]
    records = [
        _claim("ch4.fig4_9.vaegan_beats_vae", 5.0, -10.0, 20.0),
        _claim("ch4.fig4_5.vaegan_clusters", 0.1, 0.05, 0.15),
    ]
    quoted = {"higgins_diff": Estimate(0.1, 0.0, 0.2, 5), "mismatch": both,
              "fig49_diff": records[0].ours, "fig49_words": "w", "on_grid": True}  # fmt: skip
    values, table = ch4b_claims.summary(checks, records, ("vae", "vaegan"), quoted)
    assert values["verdict_trained_beats_random_vae"].startswith("fails (")
    assert values["verdict_trained_beats_random_vaegan"].startswith("not measured")
    assert values["answer_text"].startswith("Of the 2 claims on this page, 1 is inconclusive")
    assert values["untrained_text"].startswith("At this budget an untrained encoder")
    assert list(table.index) == ["check.trained_beats_random.vae", "fig4_9.vaegan_beats_vae",
                                 "fig4_5.vaegan_clusters"]  # fmt: skip


def test_a_fig49_difference_reads_the_first_complete_grid_else_the_three_seed_runs():
    e = Estimate(5.0, -1.0, 11.0, 6)
    grid = {
        arm: {0: Run(meta={}, table={}, path=f"data/ch4_drive/{arm}_paper_s0.json.gz")}
        for arm in ("vaegan", "vae")
    }
    grids = [("the grid at the plateau's budget", grid, {("vaegan", "vae"): e}, 500_000)]
    got, files, words = ch4b_checks.fig49_reading(grids, "3 encoders", "vaegan", "vae", None, [])
    assert got is e and len(files) == 2 and words.startswith("the grid at the plateau's budget")
    three = Estimate(1.0, -2.0, 4.0, 3)
    got, files, words = ch4b_checks.fig49_reading(grids, "steps", "vae", "random", three, ["f"])
    assert (
        got is three
        and files == ["f"]
        and words == ("paired over 3 seeds (same tracks per seed, t), steps")
    )
    checks = ch4b_checks.trained_beats_random(
        {"vae": (three, ["f"], "w"), "vaegan": (None, [], "")}, {"vae": "VAE"}, {}, 100,
        "book", stored=False, kind="check",
    )  # fmt: skip
    (c,) = checks
    assert c.id == "ch4.check.trained_beats_random.vae" and not c.runs and c.scale == "book"
    fig49 = {"diff": e, "diff_all": three, "words": "w", "files": ["f"], "stored": True,
             "scale": "paper", "on_grid": True}  # fmt: skip
    claim = ch4b_checks.fig49_claim(fig49, {("vaegan", "vae_pixel"): three}, 100)
    assert claim.ours is e and len(claim.other_readings) == 2
    assert set(ch4b_checks.TASK_CHECKS) <= set(claim.checks)


def test_the_discriminator_and_task_checks():
    h = {"step": np.arange(1000), "d_acc_real": np.full(1000, 0.8)}
    claim, v = ch4b_checks.discriminator_check({("vae", 0): h}, [], kind="check")
    assert claim is None and v["d_check_text"] == "no balanced VAE/GAN of the grid is stored"
    plateau = Estimate(0.01, 0.005, 0.015, 3)
    runs = [Run(meta={}, table={}, path=f"s{i}") for i in range(3)]
    drive_task = {"plateau": None, "state_runs": [], "beats_blind": None}
    (c,) = ch4b_checks.task_checks(drive_task, (plateau, runs), {}, 100, kind="check")
    assert c.id == "ch4.check.state_plateau" and c.section == "ch4-carracing-task"
    assert list(c.runs) == ["s0", "s1", "s2"] and "earlier grid" in c.note
    drive_task = {"plateau": plateau, "state_runs": runs, "beats_blind": Estimate(600, 500, 700, 5)}
    drive = {"state": {0: runs[0]}, "blind": {0: runs[1]}}
    ids = [c.id for c in ch4b_checks.task_checks(drive_task, (None, []), drive, 100, kind="check")]
    assert ids == list(ch4b_checks.TASK_CHECKS)


def test_the_code_claims_read_the_grid_with_seed_0_beside_it():
    eg = _encoder_grid()
    no_curve = Estimate(0.0, 0.0, 0.0, 0)
    gr = ch4b_grid.readings(eg, 1, 0.25, no_curve, pixel_on_grid=True)
    e = Estimate(0.1, 0.0, 0.2, 20)
    seed0 = dict.fromkeys(("equiv", "edge", "edge_pixel", "edge_alg2", "sharp", "curve"), e)
    seed0 |= {"map": None, "forward": Estimate(0.4, 0.3, 0.5, 20)}
    words = {"enc_words": "3 encoders", "steps": "s", "n_r": 100, "split_seeds": 5,
             "n_test": 30, "equiv_margin": 0.25}  # fmt: skip
    equal, sharp, clusters, forward = ch4b_grid.code_claims(eg, gr, seed0, words, "paper")
    assert equal.ours is gr["equiv"] and sharp.ours is gr["edge_pixel"]
    assert "ch4.check.no_speckle.vae_pixel" in sharp.checks and len(sharp.other_readings) == 4
    assert len(clusters.other_readings) == 2  # against the pixel VAE, seed 0 (no map reading)
    assert forward.other_readings[0].ours.value == pytest.approx(0.6)  # 1 - 0.4
    assert {f.split("/")[-1].rsplit("_paper", 1)[0] for f in sharp.runs} == {
        "vaegan_balanced", "vae_pixel"
    }  # fmt: skip


def _budget_run(level: float, n: int = 900, seed: int = 0) -> Run:
    """A run whose return rises to ``level`` over its first third and stays there."""
    end = np.arange(1, n + 1) * 125.0
    ret = level * np.minimum(1.0, np.arange(n) / (n / 3))
    ret = ret + np.random.default_rng(seed).normal(0, 1, n)
    return Run(meta={}, table={"end_step": end, "return": ret}, path=f"b{seed}")


def test_the_task_values_read_the_plateau_and_the_budget_runs(monkeypatch):
    budget = {"state_driving": _budget_run(700.0), "state_driving_beta": _budget_run(650.0, seed=1)}
    plateau, v = ch4b_checks.task_values([_budget_run(700.0, seed=s) for s in range(3)], budget)
    assert plateau.low > 0 and v["state_rises"].count("%") == 3
    assert v["beta_text"].startswith("The Beta policy, then, can learn the task: from the driving")
    assert ch4b_checks.task_values([], {})[0] is None
    assert ch4b_checks.task_values([], {})[1]["beta_text"] == ""
    drive = {"state": {}, "blind": {}}
    monkeypatch.setattr("thesis_rl.repro.fig49_grid.status_text", lambda *a: "0 of 42 runs")
    d = ch4b_checks.drive_values(drive, budget, {})
    assert "the driving state levels off at about" in d["drive_budget_text"]
    assert d["drive_status"] == "0 of 42 runs"
    assert "are not stored" in ch4b_checks.drive_values(drive, {}, {})["drive_budget_text"]
    fig = ch4b_fig.budget_curves(budget)
    assert [t.get_text() for t in fig.axes[0].get_legend().get_texts()] == list(budget)


def test_the_figures_of_the_codes_draw_what_they_are_given():
    imgs = np.random.default_rng(0).uniform(0, 1, (16, 64, 64, 3))
    mosaic = ch4b_fig.tile_4x4(imgs)
    assert mosaic.shape == (256, 256, 3) and np.array_equal(mosaic[64:128, :64], imgs[4])
    enc_hist = {("vae", 0): {"step": [0, 1], "heldout_mse": [0.1, 0.05]}, ("vae", 1): {"step": [0]}}
    (line,) = ch4b_fig.encoder_curves(enc_hist).axes[0].get_lines()  # the unscored one left out
    assert line.get_color() == "tab:blue"
    rollouts = [{"frames": np.zeros((3, 2))}, {"frames": np.zeros((2, 2))}]
    labels = {"rollout": np.array([0, 0, 0, 1, 1]), "curve": np.array([0, 1, 0, 0, 1]),
              "speed": np.array([10.0, 20, 30, 40, 50])}  # fmt: skip
    assert ch4b_fig.map_captions(rollouts, labels, np.array([1, 4])) == [
        "rollout 0, decision 1: curve, speed 20",
        "rollout 1, decision 1: curve, speed 50",
    ]
    strip = {k: [np.zeros((64, 64, 3))] * 3 for k in ("truth", "predicted", "encoded")}
    fig = ch4b_fig.fig_55(strip)
    assert len(fig.axes) == 9 and fig.axes[2].get_title() == "t+3"
    x = np.array([[1.0, 2.0], [1.0, 2.0]])
    ratio = {(n, k): Estimate(0.5, 0.4, 0.6, 2) for n in ("VAE", "VAE/GAN") for k in (1, 2)}
    cfg = SimpleNamespace(total_steps=10, minibatch_size=4, seq_len=8)
    table, v = ch4b_fig.forward_table({("VAE", 1): x}, ratio, (1, 2), cfg)
    assert table.loc[0, "copy-last MSE"] == 2.0 and v["fw_kmax"] == 2 and "fw_vae_k2_hi" in v
    assert v["fw_vaegan_kmax"] == 0.5  # the longest horizon's ratio, alone
    frames = np.random.default_rng(0).integers(0, 255, (5, 96, 96, 3), dtype=np.uint8)
    rollouts = [{"frames": frames[:3]}, {"frames": frames[3:]}]
    html = ch4b_fig.vaegan_map_html(np.zeros((2, 2)), frames[[1, 4]], rollouts, labels,
                                    np.array([1, 4]), max_points=10)  # fmt: skip
    assert 'id="carracing-vaegan-map' in html and "rollout 1, decision 1: curve" in html


def test_the_missing_three_seed_runs_are_named_and_none_of_a_trained_arm_stops_the_page():
    arm_runs = _arm_runs()
    arms = ("vae", "vaegan", "random", "state")
    assert ch4b_ppo.missing_runs(arm_runs, arms, (0, 1, 2), "store") == [
        "random seed 0", "random seed 1", "random seed 2", "state seed 2"
    ]  # fmt: skip
    with pytest.raises(FileNotFoundError, match="thesis-rl run carracing_ppo"):
        ch4b_ppo.missing_runs({**arm_runs, "vae": {}}, arms, (0,), "store")
    fig = ch4b_ppo.plot_runs(arm_runs, ch4b_ppo.ARM_NAMES, 10, unit="seed")
    legend = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert legend == ["VAE (3 seeds)", "VAE/GAN (3 seeds)", "ground-truth state (2 seeds)"]


def test_the_grids_controls_and_readings_are_tabulated_and_said():
    from thesis_rl.repro import fig49_grid

    col = fig49_grid.INTERVALS["t_encoders"]
    names = {"random": "random encoder", "state": "ground-truth state"}
    diffs = pd.DataFrame({col: ["5 [1, 9]", None, "2 [-1, 5]"], "state": ["complete"] * 3},
                         index=["VAE − random encoder", "VAE/GAN − VAE",
                                "ground-truth state − VAE/GAN"])  # fmt: skip
    assert ch4b_ppo.grid_controls_text(diffs, names) == (
        "On the grid (t over encoders): VAE − random encoder 5 [1, 9] (complete); "
        "ground-truth state − VAE/GAN 2 [-1, 5] (complete)."
    )
    assert ch4b_ppo.grid_controls_text(diffs.iloc[1:2], names).startswith("The grid has no")
    table = ch4b_probes.grid_table({("vae", 0): {"a": 0.12345}, ("vae", 1): {"b": 1.0}})
    assert list(table.index) == ["VAE s0", "VAE s1"] and table.loc["VAE s0", "b"] == "–"
    assert table.loc["VAE s0", "a"] == 0.123


def test_the_encoders_say_their_evidences_scale_and_read_the_vaegans_runs(tmp_path):
    from thesis_rl.core.results import save_run

    stem = tmp_path / "vaegan_book_s0"
    save_run(f"{stem}.json", {"step": [0]}, config={}, seed=0, scale="book")
    grid_stem = tmp_path / "vaegan_balanced_paper_s1"
    save_run(f"{grid_stem}.json.gz", {"step": [0]}, config={}, seed=1, scale="paper")
    enc = ch4b.Encoders(
        rollouts=[], alg2={}, stems={"vaegan": str(stem)}, encoder_dir=tmp_path,
        stems_grid={"vaegan_balanced": {1: str(grid_stem)}}, names={"vae": "VAE"},
        models={}, meta={"vae": {"scale": "book"}}, train_frames=0,
    )  # fmt: skip
    assert enc.evidence_scale("paper") == "book" and enc.evidence_scale("smoke") == "smoke"
    assert list(enc.vaegan_runs("VAE/GAN (Alg. 2)")) == ["VAE/GAN (Alg. 2)", "balanced, seed 1"]


def test_the_page_records_its_checks_before_its_claims_and_cites_no_model_at_smoke(
    tmp_path, monkeypatch
):
    from thesis_rl.repro import fig49_grid
    from thesis_rl.repro.chapters import carracing_record as ch4b_record

    monkeypatch.setenv(claims.ENV_VAR, str(tmp_path))
    eg = _encoder_grid()
    model = SimpleNamespace(cfg=SimpleNamespace(total_steps=5))
    enc = SimpleNamespace(
        alg2={"vae": model, "vaegan": model}, stems_grid=eg.stems, names=NAMES,
        rollouts=[{}, {}, {}], encoder_dir=tmp_path,
    )  # fmt: skip
    sizes = SimpleNamespace(recon_stride=1, split_seeds=2, final_episodes=100)
    arm_runs = _arm_runs()
    e = Estimate(50.0, 40.0, 60.0, 3)
    drive_diffs = pd.DataFrame({fig49_grid.INTERVALS["t_encoders"]: [None]},
                               index=["VAE/GAN − VAE"])  # fmt: skip
    state = [Run(meta={}, table={}, path=f"state_s{i}") for i in range(2)]  # the earlier grid's
    plateau = (Estimate(0.01, 0.005, 0.015, 2), state)
    ppo = ch4b_record.Fig49Evidence(
        arm_runs, e, e, {"vae_random": None, "vaegan_random": None},
        grids=[("the grid at the plateau's budget", {}, {}, 500_000),
               ("the earlier grid", {}, {}, 100_000)],
        drive_task={"plateau": None, "state_runs": [], "beats_blind": None},
        drive_diffs=drive_diffs, drive_names={}, collapse=pd.DataFrame(), plateau=plateau,
        decisions=100_000,
    )  # fmt: skip
    seed0 = dict.fromkeys(("equiv", "edge", "edge_pixel", "edge_alg2", "sharp", "curve"), e)
    seed0 |= {"map": None, "forward": Estimate(0.4, 0.3, 0.5, 20)}
    checks, records, texts, readings = ch4b_record.record_claims(
        enc, sizes, ppo, scale="smoke", evidence_scale="smoke",
        run_file={"vae": "a.json", "vaegan": "b.json"}, grid_seeds=(0, 1, 2), grid_kind=KINDS,
        enc_rows=eg.rows, enc_hist={}, grid_read=eg.reads, seed0=seed0, k1=1, n_test=30,
        equiv_margin=0.25, no_curve=Estimate(0.0, 0.0, 0.0, 0),
        dsprites_store=ROOT / "data" / "dsprites",
    )  # fmt: skip
    assert all(c.kind == "check" for c in checks) and checks[0].id.startswith("ch4.check.")
    assert records[-1].id == "ch4.s4_4.metric_task_mismatch"
    assert records[-2].id == "ch4.fig4_9.vaegan_beats_vae" and records[-2].ours is e
    # at smoke only the earlier grid's stored state runs are cited, by the plateau check
    assert [c.id for c in checks + records if c.runs] == ["ch4.check.state_plateau"]
    written = sorted(p.stem for p in tmp_path.glob("*.json"))
    assert written == sorted(c.id for c in checks + records)
    assert readings["fig49_diff"] is e and readings["on_grid"] is False
    assert "100,000 decisions per run" in readings["fig49_words"]
    assert texts["drive_found_text"].startswith("The grid at the plateau's budget")
    assert texts["d_check_text"] == "no balanced VAE/GAN of the grid is stored"
