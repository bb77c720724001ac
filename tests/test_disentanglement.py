"""Disentanglement metrics: closed forms, sanity encoders (ground truth high, constant/noise at
chance), determinism."""

import numpy as np
import pytest
import torch

from thesis_rl.representation.data import FACTOR_SIZES, DSprites
from thesis_rl.representation.disentanglement import (
    MetricConfig,
    constant_encoder,
    evaluate,
    evaluate_seeds,
    fixed_factor_batches,
    fixed_factor_pairs,
    ground_truth_encoder,
    higgins_inputs,
    mig,
    mutual_information,
    noise_encoder,
    random_projection,
)

torch.set_num_threads(1)
CFG = MetricConfig(
    higgins_pairs=8,
    higgins_train=200,
    higgins_eval=100,
    higgins_epochs=60,
    factorvae_batch=32,
    factorvae_train=100,
    factorvae_eval=60,
    n_samples=1500,
    dci_trees=10,
    seeds=1,
)


@pytest.fixture(scope="module")
def sanity():
    reps = {
        "ground truth": ground_truth_encoder(FACTOR_SIZES),
        "constant": constant_encoder(10),
        "noise": noise_encoder(10, seed=0),
    }
    return evaluate(reps, CFG, seed=0, sizes=FACTOR_SIZES)


def test_mutual_information_closed_form():
    a = np.repeat(np.arange(4), 25)
    assert mutual_information(a, a) == pytest.approx(np.log(4))
    assert mutual_information(a, np.zeros_like(a)) == pytest.approx(0.0)
    assert mutual_information(a, a % 2) == pytest.approx(np.log(2))


def test_fixed_factor_sampling_keeps_the_chosen_factor():
    rng = np.random.default_rng(0)
    f1, f2, y = fixed_factor_pairs(rng, 50, 4, FACTOR_SIZES)
    assert f1.shape == f2.shape == (200, 5) and y.shape == (50,)
    same = f1 == f2
    assert same[np.arange(200), np.repeat(y, 4)].all()
    f, yv = fixed_factor_batches(rng, 30, 16, FACTOR_SIZES)
    batches = f.reshape(30, 16, 5)
    assert all((batches[v, :, yv[v]] == batches[v, 0, yv[v]]).all() for v in range(30))


def test_higgins_inputs_average_abs_differences():
    z1, z2 = np.array([[0.0, 1.0], [2.0, 0.0]]), np.array([[1.0, 1.0], [0.0, 1.0]])
    np.testing.assert_allclose(higgins_inputs(z1, z2, pairs=2), [[1.5, 0.5]])
    with pytest.raises(ValueError, match="n_points"):
        higgins_inputs(z1, z2, pairs=3)


def test_ground_truth_scores_high(sanity):
    r = sanity["ground truth"]
    assert r["higgins"]["eval_accuracy"] >= 0.95
    assert r["factorvae"] >= 0.95
    assert (
        r["mig"] >= 0.8
    )  # the 20-bin histogram limits x, y (32 values) and orientation (40) below 1
    assert (r["mig_per_factor"][:2] >= 0.95).all()  # shape and scale fit in 20 bins: MIG ~ 1
    assert r["dci_disentanglement"] >= 0.9
    assert r["higgins"]["eval_ce"][-1] < r["higgins"]["eval_ce"][0]


@pytest.mark.parametrize("name", ["constant", "noise"])
def test_uninformative_encoders_score_at_chance(sanity, name):
    r = sanity[name]
    assert r["higgins"]["eval_accuracy"] <= 0.35  # chance is 1/5
    assert r["factorvae"] <= 0.35
    assert r["mig"] <= 0.02
    assert r["dci_disentanglement"] <= 0.05


def test_mig_of_a_perfect_code_is_one():
    f = (
        np.stack(np.meshgrid(np.arange(3), np.arange(6), indexing="ij"), -1)
        .reshape(-1, 2)
        .repeat(5, 0)
    )
    value, gaps = mig(f.astype(float), f, bins=20)
    assert value == pytest.approx(1.0)


def test_seeded_evaluation_is_identical_and_uses_images():
    cfg = MetricConfig(
        higgins_pairs=2,
        higgins_train=20,
        higgins_eval=10,
        higgins_epochs=3,
        factorvae_batch=4,
        factorvae_train=10,
        factorvae_eval=10,
        n_samples=40,
        dci_trees=2,
        seeds=1,
    )
    reps = {"ground truth": ground_truth_encoder(FACTOR_SIZES)}
    img = {"random projection": random_projection(10)}
    a = evaluate_seeds(reps, cfg, FACTOR_SIZES, DSprites(), img, seeds=range(2))
    b = evaluate_seeds(reps, cfg, FACTOR_SIZES, DSprites(), img, seeds=range(2))
    assert a == b
    assert a[0]["representation"] == ["ground truth", "random projection"] * 2
    assert len(a[1]["epoch"]) == 2 * 2 * 3


@pytest.mark.parametrize(
    "kwargs",
    [dict(higgins_pairs=0), dict(seeds=0), dict(higgins_learning_rate=0.0), dict(n_samples=5)],
)
def test_bad_metric_config_raises_valueerror(kwargs):
    with pytest.raises(ValueError, match="MetricConfig"):
        MetricConfig(**kwargs)


def test_shape_recovery_scores_identity_blob_and_one_shape():
    from thesis_rl.representation.disentanglement import shape_recovery

    ds = DSprites()
    f = ds.sample_factors(300, np.random.default_rng(0))
    perfect = shape_recovery(lambda x: x, f, ds)
    assert perfect["accuracy"] == 1.0 and perfect["margin"] == pytest.approx(1.0)
    mean_image = shape_recovery(lambda x: np.repeat(x.mean(0, keepdims=True), len(x), 0), f, ds)
    assert mean_image["margin"] < 0.1 and mean_image["accuracy"] < 0.6

    def always_ellipse(x):  # draws the right sprite, but always as an ellipse
        g = f.copy()
        g[:, 0] = 1
        return ds.images(g)

    one = shape_recovery(always_ellipse, f, ds)
    assert one["per_shape"][1] == 1.0 and one["per_shape"][0] == 0.0 and one["per_shape"][2] == 0.0
    assert np.asarray(one["confusion"]).sum() == len(f) and one["margin"] < 0.3
    with pytest.raises(ValueError, match="reconstruct returned shape"):
        shape_recovery(lambda x: x[:, :, :32], f, ds)


def test_factorvae_prunes_on_the_standard_deviation_so_a_scaled_code_scores_the_same():
    from thesis_rl.representation.disentanglement import factorvae_score

    rng = np.random.default_rng(0)
    n_votes, batch, d = 200, 16, 3
    y = rng.integers(0, d, n_votes)  # the factor each vote fixed
    z = rng.standard_normal((n_votes, batch, d))
    z[np.arange(n_votes), :, y] = 0.0  # the fixed factor's latent does not vary in its batch
    z_global = rng.standard_normal((1000, d))
    full = factorvae_score(z, y, z_global, n_train=100, prune=0.05)
    assert full == 1.0
    # scaled by 0.1 the code has variance 0.01 (< 0.05) but standard deviation 0.1 (>= 0.05)
    assert factorvae_score(0.1 * z, y, 0.1 * z_global, n_train=100, prune=0.05) == full
    # below 0.05 in standard deviation every latent is pruned: chance
    assert factorvae_score(0.01 * z, y, 0.01 * z_global, n_train=100, prune=0.05) < 0.5
