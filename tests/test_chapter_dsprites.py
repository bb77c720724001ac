"""Chapter 4.1's plumbing (repro.chapters.dsprites and dsprites_claims) on small stand-in score
tables: comparisons pair metric seeds, the known result needs both a gain and a MIG of 0.1, the
findings and claims read the ranked VAE/GAN, and missing scores are named."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest

from thesis_rl.core.results import Run
from thesis_rl.core.stats import Estimate
from thesis_rl.repro.chapters import dsprites as ch4a
from thesis_rl.repro.chapters import dsprites_claims as ch4a_claims

VAE, BVAE, VAEGAN, ALG2 = "VAE (β = 1)", "β-VAE (β = 4)", "VAE/GAN, balanced", "VAE/GAN, Alg. 2"
LEVELS = {  # representation -> its mean score in every metric
    VAE: 0.5, BVAE: 0.6, VAEGAN: 0.4, ALG2: 0.45, "ground truth": 0.9, "random projection": 0.3,
    "noise": 0.2, "constant": 0.2, "vae_beta1_paper_s0": 0.05, "vae_beta4_paper_s0": 0.15,
}  # fmt: skip


def _scores(n_seeds: int = 4) -> pd.DataFrame:
    rng = np.random.default_rng(0)
    rows = []
    for rep, level in LEVELS.items():
        for seed in range(n_seeds):
            noise = rng.normal(0, 0.005, len(ch4a.METRIC_COLS))
            rows.append(
                {"representation": rep, "seed": seed}
                | {col: level + e for col, e in zip(ch4a.METRIC_COLS, noise)}
            )
    return pd.DataFrame(rows)


def _curves(n_seeds: int = 4) -> pd.DataFrame:
    rows = [
        {"representation": rep, "seed": s, "epoch": ep, "eval_ce": 1.6 - ep * LEVELS[rep]}
        for rep in (VAE, VAEGAN, ALG2)
        for s in range(n_seeds)
        for ep in (0, 1)
    ]
    return pd.DataFrame(rows)


def _comparison(scores, other=(ALG2,)):
    diffs = {lab: ch4a.paired(scores, col, VAE, VAEGAN) for col, lab in ch4a.METRIC_COLS.items()}
    reading = {
        f"{lab}, vs {name}": ch4a.paired(scores, col, VAE, name)
        for name in other
        for col, lab in ch4a.METRIC_COLS.items()
    }
    ce = ch4a.paired(  # the final cross-entropy, VAE/GAN - VAE
        _curves().query("epoch == 1"), "eval_ce", VAEGAN, VAE
    )
    return ch4a_claims.Comparison(
        scores, _curves(), VAE, BVAE, VAEGAN, ALG2, diffs, reading, ce, other
    )


def test_the_comparisons_pair_metric_seeds_and_say_which_is_better():
    scores = _scores()
    e = ch4a.paired(scores, "mig", VAE, VAEGAN)
    assert e.value == pytest.approx(0.1, abs=0.01) and e.n == 4
    assert ch4a.ranking(e) == "VAE better"
    assert ch4a.ranking(ch4a.paired(scores, "mig", VAEGAN, VAE)) == "VAE/GAN better"
    table = ch4a.metric_table(scores, [VAE, *ch4a.SANITY])
    assert table.loc["ground truth", "MIG"].startswith("0.9") and "4 seeds" in table.index.name
    agree = ch4a.agreement({"MIG": e}, VAEGAN)
    assert agree.loc["MIG", "ranking"] == "VAE better"


def test_the_known_result_needs_a_gain_and_a_mig_of_a_tenth():
    longer, gain, table = ch4a.longer_models(_scores(), "book")
    assert set(longer.representation) == {ch4a.PLAIN, ch4a.BETA}
    assert gain.value == pytest.approx(0.1, abs=0.01) and list(table.index) == [
        ch4a.PLAIN,
        ch4a.BETA,
    ]
    check = ch4a_claims.known_result(longer, gain)
    assert check.value == pytest.approx(0.05, abs=0.01)  # min(0.1 gain, 0.15 - 0.1)
    weak = _scores()
    weak.loc[weak.representation == "vae_beta4_paper_s0", "mig"] = 0.08  # above the VAE, < 0.1
    longer, gain, _ = ch4a.longer_models(weak, "book")
    assert gain.low > 0 and ch4a_claims.known_result(longer, gain).high < 0
    assert ch4a.longer_models(_scores(), "smoke")[1] is None
    assert ch4a_claims.known_result(longer, None) is None


def test_missing_scores_are_named_and_each_representation_counts_once():
    names = {"vae_beta1": VAE, "vaegan_balanced": VAEGAN}
    scores = _scores().replace({VAE: "vae_beta1"})
    scores = pd.concat([scores, scores.iloc[:1]])  # a representation scored twice
    s, c = ch4a.named_scores(scores, _curves(), names)
    assert (s.representation == VAE).sum() == 4
    with pytest.raises(FileNotFoundError, match="dsprites_metrics"):
        ch4a.named_scores(_scores(), _curves(), {"vaegan_pixel": "VAE/GAN + pixel term"})


def test_the_code_table_and_the_collapse_check():
    codes = {"a": np.random.default_rng(0).normal(0, 1, (50, 10)), "b": np.zeros((50, 10))}
    collapse = {
        "a": {"mse": 0.01, "spread": 0.9, "mse_ratio": 0.2},
        "b": {"mse": 0.05, "spread": 0.0, "mse_ratio": 1.0},
    }
    shapes = {n: {"accuracy": 0.9, "per_shape": [0.9] * 3, "margin": 0.5} for n in codes}
    names = {"a": "A", "b": "B"}
    table = ch4a.code_table(codes, collapse, shapes, names, 0.06, 0.05)
    assert table.loc["A", "active latents"] == 10 and table.loc["B", "active latents"] == 0
    v = ch4a.code_values(table, collapse, names, "A", "A", "B")
    assert v["collapse_text"] == "B fails the collapse check" and v["vaegan_std"] == 0


def test_the_dlib_sizes_say_whether_they_were_scored():
    assert ch4a.dlib_sizes(None, {}, VAE, VAEGAN, 0.1)[1] == "not scored at this scale"
    assert ch4a.dlib_sizes([], {}, VAE, VAEGAN, 0.1)[1] == ch4a.DLIB_MISSING
    names = {"vae_beta1": VAE, "vaegan": VAEGAN}
    scores = _scores(2).replace({VAE: "vae_beta1_book_s0", VAEGAN: "vaegan_book_s0"})
    table, text = ch4a.dlib_sizes([Run(meta={}, table=scores)], names, VAE, VAEGAN, 0.123)
    assert "(here +0.123 at the page's sizes)" in text and "over 2 metric seeds" in text
    assert "Higgins accuracy +0.10" in text and table.loc[VAE, "MIG"].startswith("0.50")


def test_the_provenance_counts_passes_and_notes_where_models_were_trained():
    cfg = SimpleNamespace(
        total_steps=7373, minibatch_size=100, learning_rate=5e-4, beta=1.0, latent_dim=10
    )
    models = {"vae_beta1": SimpleNamespace(cfg=cfg), "vaegan": SimpleNamespace(cfg=cfg)}
    names = {"vae_beta1": VAE, "vaegan": ALG2}
    table, v = ch4a.provenance(models, names, None, 737_280, "vaegan")
    assert table.loc[VAE, "passes over dSprites"] == 1.0 and "command" not in table
    assert v["model_resumes"].startswith("trained in this notebook") and v["train_minutes"] == 0
    runs = {
        n: Run(meta={"command": "c", "wall_time_s": 120.0, "resumed_at": []}, table={})
        for n in names
    }
    table, v = ch4a.provenance(models, names, runs, 737_280, "vaegan")
    assert v["train_minutes"] == 4.0 and v["model_resumes"].count("not interrupted") == 2


def test_the_findings_and_claims_read_the_ranked_vaegan_and_algorithm_2_beside_it():
    c = _comparison(_scores())
    assert c.verdicts["Higgins (acc.)"] == "VAE better" and c.disagree == []
    v = ch4a_claims.findings_values(c, "vaegan_balanced", 4, pd.DataFrame())
    assert v["higgins_says"] == "VAE better" and v["n_disagree"] == 0
    assert v["ranked_vaegan"].startswith("the balanced one")
    assert v["printed_text"].startswith("Against Algorithm 2 as printed")
    assert v["before_after_text"] == "(not compared at smoke scale)"
    a = ch4a_claims.answer_values(c, None)
    assert (
        a["check_word"] == "is not measured"
        and "not measured at this scale" in a["answer_text"].data
    )
    failed = ch4a_claims.answer_values(c, Estimate(-0.05, -0.1, 0.0, 4, "t"))
    assert failed["check_word"] == "fails" and "model check failed" in failed["answer_text"].data
    measure = ch4a_claims.fig411_measure(
        SimpleNamespace(higgins_epochs=5, higgins_pairs=8), 4, 10, 20, VAEGAN
    )
    ce, acc, mismatch = ch4a_claims.fig411_claims(c, measure, {"section": "s", "runs": []}, "book")
    assert ce.id == "ch4.fig4_11.vae_lower_metric_error" and ce.ours is c.ce_diff
    assert acc.ours is c.diffs["Higgins (acc.)"] and len(acc.other_readings) == 1
    assert mismatch.ours.value == 0 and "L = 8" in acc.measure
    alone = _comparison(_scores(), other=())
    assert ch4a_claims.fig411_claims(alone, measure, {}, "book")[0].other_readings == ()
