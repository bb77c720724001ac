"""The ±1σ gate's mechanism (thesis_rl.rl.shrinkage): shrinkage toward μ, error, acceptance,
skipped epochs, and a probe that leaves its Dyna-PPO run unchanged."""

import types

import numpy as np
import pytest
import torch

from thesis_rl.rl import gates, shrinkage
from thesis_rl.rl.model_check import ModelCheck


def transitions(n=3000, d=5, seed=0):
    """Gaussian states, next states that move a little, actions in [-1, 1]."""
    rng = np.random.default_rng(seed)
    obs = rng.normal(size=(n, d)) * np.arange(1, d + 1)
    nxt = obs + 0.3 * rng.normal(size=(n, d))
    act = rng.uniform(-1, 1, (n, 2))
    return obs, act, nxt


class CopyModel:
    """A "model" that returns its input: ŝ' = s."""

    fitted = True

    def __init__(self):
        self.gen = torch.Generator().manual_seed(0)

    def predict(self, obs, act):
        torch.rand(1, generator=self.gen)  # moves its generator, as MC dropout does
        z = torch.zeros(len(obs))
        return obs.clone(), torch.zeros_like(obs), z, z


def test_shrink_runs_from_the_model_to_the_mean():
    obs, _, _ = transitions(10)
    mu = obs.mean(0)
    assert np.array_equal(shrinkage.shrink(obs, mu, 0.0), obs)
    assert np.allclose(shrinkage.shrink(obs, mu, 1.0), mu)
    assert np.allclose(shrinkage.shrink(obs, mu, 0.5), (obs + mu) / 2)
    with pytest.raises(ValueError, match="λ"):
        shrinkage.shrink(obs, mu, 1.5)


def test_the_error_is_the_validity_checks_one_step_error():
    obs, act, nxt = transitions()
    sigma = obs.std(0)
    ends = np.zeros(len(obs), bool)
    ends[-1] = True
    check = ModelCheck(obs.shape[1], act.shape[1]).measure(obs, act, nxt, ends, sigma)
    assert shrinkage.onestep_error(obs, nxt, sigma) == pytest.approx(check["err1_copy"], 1e-12)


def test_at_lambda_1_every_prediction_passes_and_the_error_is_the_mean_predictors():
    obs, _, nxt = transitions()
    mu, sigma = obs.mean(0), obs.std(0)
    pred = nxt + np.random.default_rng(1).normal(size=nxt.shape)  # any model
    curve = shrinkage.gate_curve(pred, nxt, mu, sigma, (0.0, 0.5, 1.0))
    assert curve["acceptance"][-1] == 1.0
    mean_error = shrinkage.onestep_error(np.broadcast_to(mu, nxt.shape), nxt, sigma)
    assert curve["error"][-1] == pytest.approx(mean_error)
    assert curve["error"][0] == pytest.approx(shrinkage.onestep_error(pred, nxt, sigma))
    assert curve["acceptance"][0] < curve["acceptance"][1] < 1.0  # shrinking lets more through


def test_a_model_that_returns_its_input_has_copys_error_and_the_real_pass_rate():
    obs, act, nxt = transitions()
    sigma = obs.std(0) + 1e-12
    model = CopyModel()
    hook = types.SimpleNamespace(model=model, epoch=3, low=-np.ones(2), high=np.ones(2))
    real = types.SimpleNamespace(
        obs=torch.as_tensor(obs), next_obs=torch.as_tensor(nxt), actions=torch.as_tensor(act)
    )
    before = model.gen.get_state()
    row = shrinkage.ShrinkageProbe(hook, (0.0, 1.0)).measure(model, real, 4)
    assert torch.equal(model.gen.get_state(), before)  # the run's dropout stream is untouched
    assert row["error"][0] == pytest.approx(row["copy_error"])
    assert row["copy_error"] == pytest.approx(shrinkage.onestep_error(obs, nxt, sigma))
    # a copy of the state passes exactly as often as the real states themselves
    assert row["acceptance"][0] == pytest.approx(row["real_pass"])
    # Gaussian states, 5 dimensions: near 0.683^5
    assert row["real_pass"] == pytest.approx(gates.gaussian_all_dims(1.0, 5), abs=0.03)


@pytest.mark.parametrize("rate", [0.0, 0.2, 0.3, 0.4, 0.6, 1.0])
def test_the_monte_carlo_skip_rule_matches_its_closed_form(rate):
    est = shrinkage.skipped_share([rate], draws=3000, rng=np.random.default_rng(0))[0]
    exact = shrinkage.skip_probability(rate)
    assert abs(est - exact) <= 4 * np.sqrt(exact * (1 - exact) / 3000) + 1e-9
    if rate in (0.0, 1.0):
        assert est == exact == (1.0 if rate == 0.0 else 0.0)


def test_the_skip_rule_counts_rejections_in_a_row_not_in_all():
    # one candidate in two passes: 128 kept need about 256 candidates and 128 rejections,
    # but ten in a row are rare (1 - (1 - 0.5^10)^128, about 12 %)
    share = shrinkage.skipped_share([0.5], draws=2000, rng=np.random.default_rng(1))[0]
    assert 0.08 < share < 0.16
    # R = 1: any rejection skips, so only an unbroken run of N passes survives
    assert shrinkage.skip_probability(0.9, n_keep=5, max_rejections=1) == pytest.approx(1 - 0.9**5)
    rates = np.linspace(0, 1, 11)
    shares = shrinkage.skipped_share(rates, draws=200)
    assert np.all(np.diff(shares) <= 0)  # common random numbers: monotone in the rate


@pytest.mark.parametrize("stuck", [0.0, 0.002, 0.01, 0.03, 1.0])
def test_replayed_skips_match_their_closed_form(stuck):
    # S states, a share f of them stuck: a chain of N visits survives with (1 - f)^N
    flags = np.zeros(500, bool)
    flags[: round(stuck * 500)] = True
    est = shrinkage.replayed_skips(flags, n_keep=128, draws=4000, rng=np.random.default_rng(2))
    exact = 1 - (1 - flags.mean()) ** 128
    assert abs(est - exact) <= 4 * np.sqrt(exact * (1 - exact) / 4000) + 1e-9


def test_lambda_curve_averages_the_epochs_after_the_first_ones():
    rows = [
        {
            "epoch": e,
            "error": np.array([0.1, 0.9]) * e,
            "acceptance": np.array([0.0, 1.0]),
            "copy_error": 0.3,
            "real_pass": 0.0,
            "stuck": np.array([1.0, 0.0]),
            "stuck_states": np.array([[True, True], [False, False]]),
        }
        for e in (2, 6, 7)
    ]
    curve = shrinkage.lambda_curve(rows, (0.0, 1.0), skip=5, draws=10)
    assert np.allclose(curve["onestep_error"], [0.65, 5.85])  # epochs 6 and 7 only
    assert np.allclose(curve["skipped_share"], [1.0, 0.0])
    assert np.allclose(curve["skipped_share_iid"], [1.0, 0.0])
    assert np.allclose(curve["stuck_share"], [1.0, 0.0])
    assert np.allclose(curve["real_skipped"], 1.0) and np.all(curve["epochs"] == 2)
    with pytest.raises(ValueError, match="no measured epoch"):
        shrinkage.lambda_curve(rows, (0.0, 1.0), skip=7)


def test_crossing_and_epoch_summary():
    assert shrinkage.crossing([0, 0.5, 1], [0.1, 0.4, 0.9], 0.5) == pytest.approx(0.6)
    assert shrinkage.crossing([0, 0.5, 1], [1.0, 0.4, 0.1], 0.5) == pytest.approx(5 / 12)
    assert np.isnan(shrinkage.crossing([0, 1], [0.1, 0.2], 0.5))
    tables = [{"x": [np.nan, 9, 1, 3]}, {"x": [0, 0, 2, 2]}]
    assert shrinkage.epoch_summary(tables, ["x"], skip=2) == {"x": 2.0}


def test_the_probe_leaves_its_dyna_ppo_run_unchanged():
    from thesis_rl.repro.settings import ARMS, setting
    from thesis_rl.rl import dyna_ppo, ppo

    torch.set_num_threads(1)
    live = {**setting("dyna_ppo/live", "smoke"), "total_steps": 768}  # 3 epochs
    cfg = dyna_ppo.make_config(**{**ARMS[setting("ch3_shrinkage", "smoke")["arm"]], **live})
    plain = dyna_ppo.train(cfg, 0, progress=False, scale="smoke")
    probe = shrinkage.ShrinkageProbe(dyna_ppo.make_hook(cfg, 0))
    ppo.train(cfg.ppo, 0, extra_transitions=probe, progress=False, scale="smoke")
    log = probe.hook.log
    for col in ("real_reward_sum", "onestep_error", "pilot_accept_k1", "err1_model"):
        assert np.array_equal(np.asarray(log[col]), plain.curve[col], equal_nan=True), col
    assert [e["epoch"] for e in probe.epochs] == [2, 3]  # from the first fitted model on
    flags = probe.epochs[0]["stuck_states"]  # (L, S): all R policy candidates rejected
    assert flags.shape == (len(shrinkage.LAMBDAS), 256) and not flags[-1].any()  # λ = 1
    # at λ = 0 the probe's error is the hook's own held-out one-step error, mask for mask
    lam0 = [e["error"][0] for e in probe.epochs]
    assert np.allclose(lam0, np.asarray(log["onestep_error"][1:]), rtol=1e-6)
