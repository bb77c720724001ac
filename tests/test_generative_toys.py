"""The background chapter's toys: the VAE's ELBO improves, the GAN reaches both modes, squared error
blurs."""

import dataclasses

import numpy as np
import pytest
import torch

from thesis_rl.representation import generative_toys as toys

torch.set_num_threads(1)


def test_digits_are_in_the_unit_interval():
    x, y = toys.load_digits_unit()
    assert x.shape == (1797, 64) and x.dtype == np.float32 and 0 <= x.min() and x.max() <= 1
    assert set(np.unique(y)) == set(range(10))


def test_vae_elbo_improves_and_is_seeded():
    cfg = toys.DigitsVAEConfig(epochs=4)
    model, hist, split = toys.train_digits_vae(cfg, seed=0)
    assert hist["elbo_test"][-1] > hist["elbo_test"][0] + 5  # nats per image, held-out
    assert len(split["x_train"]) + len(split["x_test"]) == 1797
    assert toys.digits_latent_means(model, split["x_test"][:5]).shape == (5, 2)
    assert toys.digits_decode(model, np.zeros((3, 2))).shape == (3, 8, 8)
    _, again, _ = toys.train_digits_vae(cfg, seed=0)
    assert again == hist
    _, other, _ = toys.train_digits_vae(cfg, seed=1)
    assert other != hist


def test_mode_coverage_on_known_samples():
    means = toys.mixture_means(4, 2.0)
    assert np.allclose(means[0], [2, 0]) and np.allclose(np.linalg.norm(means, axis=1), 2)
    at_two = np.repeat(means[:2], 50, axis=0)
    c = toys.mode_coverage(at_two, means, std=0.05)
    assert (
        c["modes_reached"] == 2
        and c["quality"] == 1.0
        and np.allclose(c["share"], [0.5, 0.5, 0, 0])
    )
    assert toys.mode_coverage(np.zeros((10, 2)), means, std=0.05)["quality"] == 0.0


def test_gan_samples_reach_both_modes_of_a_two_mode_mixture():
    cfg = toys.MixtureGANConfig(
        modes=2,
        radius=1.0,
        std=0.2,
        total_steps=300,
        minibatch_size=128,
        hidden_size=64,
        snapshots=(0, 300),
    )
    _, hist, snaps = toys.train_mixture_gan(cfg, seed=0)
    start = toys.mode_coverage(snaps[0], toys.mixture_means(2, 1.0), cfg.std)
    end = toys.mode_coverage(snaps[300], toys.mixture_means(2, 1.0), cfg.std)
    assert end["modes_reached"] == 2 and end["share"].min() > 0.25, end
    assert end["quality"] > start["quality"]
    _, hist2, snaps2 = toys.train_mixture_gan(cfg, seed=0)
    assert hist2 == hist and np.array_equal(snaps2[300], snaps[300])


def test_squared_error_predicts_the_mean_and_the_adversarial_loss_a_branch():
    nets = toys.train_bimodal_predictors(
        toys.BimodalConfig(total_steps=600, minibatch_size=128), seed=0
    )
    x = np.linspace(-1, 1, 200, dtype=np.float32)[:, None]
    d_mse, d_adv = (
        toys.branch_distance(nets[k], x).mean() for k in ("squared error", "adversarial")
    )
    assert d_mse > 0.7  # near 0, the mean of +-g(x), about 1 from either branch
    assert d_adv < 0.3


def test_bimodal_data_and_branch_distance():
    x, y = toys.sample_bimodal(1000, np.random.default_rng(0))
    assert np.allclose(np.abs(y), toys.bimodal_branch(x), atol=1e-6)
    assert 0.4 < (y > 0).mean() < 0.6
    zero = torch.nn.Linear(1, 1)
    with torch.no_grad():
        zero.weight.zero_(), zero.bias.zero_()
    np.testing.assert_allclose(
        toys.branch_distance(zero, x), toys.bimodal_branch(x[:, 0]), rtol=1e-6
    )


@pytest.mark.parametrize(
    "cfg_type, kwargs, match",
    [
        (toys.DigitsVAEConfig, dict(latent_dim=0), "latent_dim"),
        (toys.DigitsVAEConfig, dict(test_fraction=1.0), "test_fraction"),
        (toys.MixtureGANConfig, dict(std=0.0), "std"),
        (toys.BimodalConfig, dict(total_steps=0), "total_steps"),
    ],
)
def test_bad_configs_raise_valueerror(cfg_type, kwargs, match):
    with pytest.raises(ValueError, match=match):
        cfg_type(**kwargs)


def test_configs_are_frozen():
    with pytest.raises(dataclasses.FrozenInstanceError):
        toys.MixtureGANConfig().total_steps = 1  # type: ignore[misc]
