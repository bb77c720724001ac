"""The per-encoder readings of the grid (repro.encoder_grid): each must be able to fail."""

import numpy as np
import pytest

from thesis_rl.core import stats
from thesis_rl.repro import encoder_grid as eg
from thesis_rl.repro.experiments import run_file


def _labels(n_rollouts=12, length=40, seed=0):
    rng = np.random.default_rng(seed)
    curve = rng.random(n_rollouts * length) < 0.4
    return {"curve": curve, "rollout": np.repeat(np.arange(n_rollouts), length)}


def test_equivalence_margin_is_the_image_of_the_interval():
    # ratio 1.1 [0.95, 1.3]: holds r = 1, so the margin's high end is the margin itself
    e = eg.equivalence_margin(stats.Estimate(np.log(1.1), np.log(0.95), np.log(1.3), 3), 0.25)
    assert e.value == pytest.approx(0.15)
    assert e.low == pytest.approx(-0.05)
    assert e.high == pytest.approx(0.25)
    # ratio 2 [1.8, 2.2]: far outside, the whole interval below zero
    far = eg.equivalence_margin(stats.Estimate(np.log(2), np.log(1.8), np.log(2.2), 3), 0.25)
    assert far.high == pytest.approx(0.25 - 0.8) and far.low == pytest.approx(0.25 - 1.2)
    with pytest.raises(ValueError, match="margin"):
        eg.equivalence_margin(e, 0.0)


def test_curve_scores_tell_a_code_that_holds_the_label_from_noise():
    lab = _labels()
    rng = np.random.default_rng(1)
    noise = rng.standard_normal((len(lab["curve"]), 4))
    holds = noise.copy()
    holds[:, 0] += 4.0 * lab["curve"]
    good, bad = eg.curve_scores(holds, lab, 3), eg.curve_scores(noise, lab, 3)
    assert good["knn"] > 0.9 and good["linear"] > 0.9
    assert abs(bad["knn"] - 0.5) < 0.15 and abs(bad["linear"] - 0.5) < 0.15
    # the thumbnail margin is the smaller of the two probes' margins
    assert eg.thumbnail_margin(good, bad) == pytest.approx(
        min(good["knn"] - bad["knn"], good["linear"] - bad["linear"])
    )
    assert eg.thumbnail_margin(bad, good) < 0


def test_curve_scores_of_one_class_are_nan_not_an_error():
    lab = _labels()
    lab["curve"] = np.zeros_like(lab["curve"])
    out = eg.curve_scores(np.ones((len(lab["curve"]), 2)), lab, 2)
    assert np.isnan(out["knn"]) and np.isnan(out["linear"])
    with pytest.raises(ValueError, match="split_seeds"):
        eg.curve_scores(np.ones((len(lab["curve"]), 2)), lab, 0)


def test_stored_encoders_needs_both_files(tmp_path):
    for kind, s in (("vae", 0), ("vae", 1), ("vae_pixel", 0)):
        f = run_file(tmp_path, kind, "paper", s)
        f.parent.mkdir(parents=True, exist_ok=True)
        f.write_bytes(b"")
        if (kind, s) != ("vae", 1):  # no weights: not stored
            (f.parent / f"{kind}_paper_s{s}.pt").write_bytes(b"")
    found = eg.stored_encoders(tmp_path)
    assert {k: sorted(v) for k, v in found.items()} == {"vae": [0], "vae_pixel": [0]}
    assert eg.complete(found, ("vae",), (0,))
    assert not eg.complete(found, ("vae", "vaegan_balanced"), (0,))


def test_forward_ratio_beats_copy_last_on_predictable_codes_only():
    from thesis_rl.representation.latent_forward import ForwardModelConfig

    rng = np.random.default_rng(0)
    cfg = ForwardModelConfig(hidden_size=16, seq_len=6, minibatch_size=16, total_steps=300)
    codes, actions = [], []
    for _ in range(10):
        a = rng.uniform(-1, 1, (30, 1)).astype(np.float32)
        z = np.concatenate([np.zeros((1, 2)), np.cumsum(np.hstack([a, -a]), 0)]).astype(np.float32)
        codes.append(z), actions.append(a)
    ratio = eg.forward_ratio(codes, actions, range(7), range(7, 10), cfg, horizon=1, context=3)
    assert ratio < 0.5  # the change is the action: a forward model reads it, copy-last cannot
    with pytest.raises(ValueError, match="decisions"):
        eg.forward_ratio(codes, actions, range(7), range(7, 10), cfg, horizon=40, context=3)


def test_forward_ratio_scores_the_windows_of_its_horizons():
    from thesis_rl.representation import latent_forward as lf
    from thesis_rl.representation.latent_forward import ForwardModelConfig

    rng = np.random.default_rng(2)
    cfg = ForwardModelConfig(hidden_size=8, seq_len=4, minibatch_size=8, total_steps=20)
    codes = [rng.standard_normal((21, 2)).astype(np.float32) for _ in range(6)]
    actions = [rng.uniform(-1, 1, (20, 1)).astype(np.float32) for _ in range(6)]
    got = eg.forward_ratio(
        codes, actions, range(4), range(4, 6), cfg, horizon=1, horizons=(1, 5), context=3
    )
    model, _ = lf.train_forward_model(codes[:4], actions[:4], cfg, seed=0)
    per = [
        lf.prediction_errors(model, [codes[i]], [actions[i]], horizons=(1, 5), context=3)
        for i in (4, 5)
    ]
    want = np.mean([p["model_k1"] for p in per]) / np.mean([p["copy_k1"] for p in per])
    assert got == pytest.approx(want)
    with pytest.raises(ValueError, match="not among"):
        eg.forward_ratio(
            codes, actions, range(4), range(4, 6), cfg, horizon=2, horizons=(1, 5), context=3
        )
