"""Chapter 3's gate readings: Algorithm 1's rule, §3.1's variance reading, the data-calibrated
box, the discarded count and the selection bias of re-drawing actions."""

import dataclasses

import numpy as np
import pytest
import torch

from thesis_rl.rl import gates, ppo
from thesis_rl.rl.dyna_ppo import DynaPPOConfig, make_config
from thesis_rl.rl.dynamics import EnvModel, ModelConfig
from thesis_rl.rl.simulation import selection_kl, simulate


def test_the_calibrated_box_passes_its_share_of_held_out_real_states():
    rng = np.random.default_rng(0)
    cov = np.array([[1.0, 0.8, 0.0], [0.8, 1.0, 0.3], [0.0, 0.3, 2.0]])
    fit, held = (rng.multivariate_normal(np.zeros(3), cov, 20_000) for _ in range(2))
    mu, sigma = fit.mean(0), fit.std(0)
    k = gates.calibrated_k(fit, mu, sigma, 0.9)
    assert abs(gates.centred_gate(held, mu, sigma, k).mean() - 0.9) < 0.01
    # the thesis's ±1σ box on three dimensions passes far fewer
    assert gates.centred_gate(held, mu, sigma, 1.0).mean() < 0.5
    with pytest.raises(ValueError, match="share"):
        gates.calibrated_k(fit, mu, sigma, 1.0)


def test_the_variance_reading_judges_the_spread_too():
    mu, sigma = np.zeros(2), np.ones(2)
    mean = np.array([[0.5, 0.0], [0.5, 0.0]])
    spread = np.array([[0.1, 0.1], [0.8, 0.1]])
    assert gates.variance_gate(mean, spread, mu, sigma, 1.0).tolist() == [True, False]
    assert gates.centred_gate(mean, mu, sigma, 1.0).tolist() == [True, True]


def tiny(rejection="resimulate", max_rejections=3, steps=32):
    cfg = make_config(
        env_id="Pendulum-v1",
        total_steps=256,
        horizon=256,
        model_steps=steps,
        model_mc_iterations=2,
        max_rejections=max_rejections,
    )
    cfg = dataclasses.replace(cfg, rejection=rejection)
    torch.manual_seed(0)
    agent = ppo.ActorCritic(3, 1, 16)
    model = EnvModel(3, 1, ModelConfig(mc_iterations=2, fit_passes=1, hidden_size=16), seed=0)
    rng = np.random.default_rng(0)
    obs = rng.normal(size=(256, 3)).astype(np.float32)
    act = rng.uniform(-1, 1, (256, 1))
    model.fit(obs, act, rng.normal(size=256), obs + 0.1, np.zeros(256, bool))
    return cfg, agent, model, obs


def run(cfg, agent, model, obs, accept_fn):
    low, high = np.array([-2.0]), np.array([2.0])
    return simulate(agent, model, obs, cfg, accept_fn, low, high, np.random.default_rng(1))


def test_algorithm_1_drops_rejections_and_never_skips():
    cfg, agent, model, obs = tiny("drop", steps=32)
    res = run(cfg, agent, model, obs, lambda x, s: np.zeros(len(x), bool))
    assert (res.candidates, res.accepted, res.skipped, res.batch) == (32, 0, False, None)
    half = np.random.default_rng(2)
    res = run(cfg, agent, model, obs, lambda x, s: half.random(len(x)) < 0.5)
    assert res.candidates == 32 and not res.skipped
    assert len(res.batch) == res.accepted < 32 and res.discarded == 0


def test_the_texts_rule_resimulates_then_skips_and_discards_what_it_counted():
    cfg, agent, model, obs = tiny("resimulate", max_rejections=3, steps=10_000)
    coin = np.random.default_rng(3)
    res = run(cfg, agent, model, obs, lambda x, s: coin.random(len(x)) < 0.5)
    assert res.skipped and res.batch is None
    assert res.accepted > 0 and res.discarded == res.accepted  # all counted, all thrown away
    cfg, agent, model, obs = tiny("resimulate", steps=16)
    res = run(cfg, agent, model, obs, lambda x, s: np.ones(len(x), bool))
    assert len(res.batch) == res.accepted == res.candidates == 16 and res.discarded == 0


def test_selection_bias_is_zero_without_rejection_and_positive_when_the_gate_picks_actions():
    assert np.allclose(selection_kl(np.ones((4, 16))), 0.0)
    assert np.allclose(selection_kl(np.full((4, 16), 0.3)), 0.0)  # rejects, but not by action
    picky = np.tile((np.arange(16) < 4).astype(float), (4, 1))  # accepts 4 of 16 actions
    assert np.allclose(selection_kl(picky), np.log(4.0))  # -log P(accept) for a 0/1 gate
    assert np.isnan(selection_kl(np.zeros((1, 16)))).all()


def test_bad_rules_are_refused():
    with pytest.raises(ValueError, match="rejection"):
        DynaPPOConfig(rejection="maybe")
    with pytest.raises(ValueError, match="gate_share"):
        DynaPPOConfig(gate_share=1.5)


# ----------------------------------------------------------------------------- matched random
def test_the_matched_random_control_keeps_as_many_as_its_gate_within_the_rounds_slots():
    from thesis_rl.rl.simulation import matched_random

    rng = np.random.default_rng(0)
    verdict = np.array([True, False, True, False, False, True, False, False])
    picks = np.stack([matched_random(verdict, 6, rng) for _ in range(2000)])
    assert (picks.sum(1) == 3).all() and not picks[:, 6:].any()
    assert np.allclose(picks[:, :6].mean(0), 0.5, atol=0.05)  # uniform over the slots
    assert not matched_random(np.zeros(4, bool), 4, rng).any()


@pytest.mark.parametrize("rejection", ["drop", "resimulate"])
def test_the_matched_control_keeps_what_its_gate_keeps_but_not_the_same_ones(rejection):
    cfg, agent, model, obs = tiny(rejection=rejection, max_rejections=50, steps=64)
    cfg = dataclasses.replace(cfg, parallel_rollouts=8)
    # a gate that keeps about half, by content: the first coordinate above its median
    ungated = run(cfg, agent, model, obs, lambda x, s: np.ones(len(x), bool))
    t = float(np.median(ungated.batch.next_obs.numpy()[:, 0]))
    gate = lambda x, s: x[:, 0] > t  # noqa: E731
    plain = run(cfg, agent, model, obs, gate)
    matched = run(dataclasses.replace(cfg, gate_matched=True), agent, model, obs, gate)
    assert plain.batch is not None and matched.batch is not None
    if rejection == "drop":  # the same N candidates, and as many kept as the gate keeps
        assert matched.candidates == plain.candidates == cfg.model_steps
        assert 0 < len(matched.batch) < cfg.model_steps
    assert (plain.batch.next_obs.numpy()[:, 0] > t).all()
    # chance, not content, picks the kept states: some lie where the gate rejects
    assert (matched.batch.next_obs.numpy()[:, 0] <= t).any()


def test_matching_a_gate_that_does_not_select_is_refused():
    with pytest.raises(ValueError, match="no selection to match"):
        dataclasses.replace(make_config(env_id="Pendulum-v1"), gate="none", gate_matched=True)
