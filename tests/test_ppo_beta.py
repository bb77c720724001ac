"""Tests of PPO's Beta policy (``PPOConfig.policy = "beta"``, Chapter 4's other reading of
Table 4.1): its density and sampler, its update, and a run that stays in bounds and resumes."""

from __future__ import annotations

import copy
import dataclasses

import numpy as np
import pytest
import torch

from thesis_rl.rl import ppo
from thesis_rl.rl.dyna_ppo import DynaPPOConfig
from thesis_rl.rl.ppo.core import policy_entropy, policy_std, sample_beta

BETA = ppo.PPOConfig(
    env_id="Pendulum-v1",
    total_steps=512,
    horizon=256,
    minibatch_size=64,
    update_epochs=2,
    policy="beta",
)


def test_beta_log_prob_and_entropy_match_torch_distributions():
    g = torch.Generator().manual_seed(0)
    out = torch.randn(8, 6, generator=g)
    alpha, beta = ppo.beta_parameters(out)
    assert alpha.shape == beta.shape == (8, 3) and bool((alpha > 1).all() and (beta > 1).all())
    x = torch.rand(8, 3, generator=g) * 0.98 + 0.01
    ref = torch.distributions.Beta(alpha, beta)
    torch.testing.assert_close(ppo.beta_log_prob(x, alpha, beta), ref.log_prob(x).sum(-1))
    agent = ppo.ActorCritic(4, 3, 16, policy="beta")
    obs = torch.randn(8, 4, generator=g)
    want = torch.distributions.Beta(*ppo.beta_parameters(agent.actor(obs))).entropy()
    torch.testing.assert_close(policy_entropy(agent, obs), want.sum(-1).mean())


def test_beta_sampler_follows_its_generator_and_its_mean():
    alpha, beta = torch.full((20_000,), 3.0), torch.full((20_000,), 2.0)
    a = sample_beta(alpha, beta, torch.Generator().manual_seed(1))
    b = sample_beta(alpha, beta, torch.Generator().manual_seed(1))
    c = sample_beta(alpha, beta, torch.Generator().manual_seed(2))
    assert torch.equal(a, b) and not torch.equal(a, c)
    assert 0 < float(a.min()) and float(a.max()) < 1
    assert abs(float(a.mean()) - 0.6) < 0.01  # E[Beta(3, 2)] = 3/5
    assert abs(float(a.std()) - 0.2) < 0.01  # sqrt(αβ / ((α+β)² (α+β+1))) = 0.2


def test_beta_agent_has_two_outputs_per_action_and_no_log_std():
    agent = ppo.ActorCritic(3, 2, 8, policy="beta")
    assert agent.actor(torch.zeros(1, 3)).shape == (1, 4) and agent.log_std is None
    # the tiny output init starts every dimension at α = β = softplus(0) + 1, mean 1/2
    std = policy_std(agent, torch.zeros(5, 3))
    assert std == pytest.approx(float(np.sqrt(1 / (4 * (2 * (np.log(2) + 1) + 1)))), rel=1e-2)
    with pytest.raises(ValueError, match="policy must be one of"):
        ppo.ActorCritic(3, 2, 8, policy="cauchy")
    with pytest.raises(ValueError, match="PPOConfig.policy"):
        dataclasses.replace(BETA, policy="cauchy")


def test_beta_step_descends_its_loss():
    torch.manual_seed(0)
    agent = ppo.ActorCritic(5, 2, 32, policy="beta")
    opt = ppo.FlatAdam(agent.parameters(), lr=1e-3, eps=1e-5)
    obs, act = torch.randn(64, 5), torch.rand(64, 2) * 0.9 + 0.05
    adv, ret = torch.randn(64), torch.randn(64)
    with torch.no_grad():
        old = ppo.beta_log_prob(act, *ppo.beta_parameters(agent.actor(obs)))
    cfg = dataclasses.replace(BETA, entropy_coef=0.01)
    before = ppo.ppo_loss(agent, obs, act, old, adv, ret, cfg).item()
    ref = copy.deepcopy(agent)
    for _ in range(20):
        ppo.ppo_step(agent, opt, obs, act, old, adv, ret, cfg)
    assert ppo.ppo_loss(agent, obs, act, old, adv, ret, cfg).item() < before
    changed = [not torch.equal(p, q) for p, q in zip(agent.parameters(), ref.parameters())]
    assert all(changed)  # every network's weights moved


def test_beta_run_stays_in_bounds_repeats_and_resumes(tmp_path):
    runner = ppo.Runner(BETA, seed=0)
    batch = runner.collect()
    sent = np.stack(runner.rollout.actions[-50:])
    runner.close()
    x = batch.actions.numpy()
    assert x.min() > 0 and x.max() < 1  # the stored action is the Beta sample on [0, 1]
    assert np.abs(sent).max() <= 2.0 and sent.std() > 0.2  # Pendulum's torque is in [-2, 2]
    np.testing.assert_allclose(sent, -2 + 4 * x[-50:], rtol=1e-5, atol=1e-5)
    ckpt = tmp_path / "ckpt.pt"
    cfg = dataclasses.replace(BETA, checkpoint_every=1)
    long = dataclasses.replace(cfg, total_steps=768)
    full = ppo.train(long, seed=0, scale="smoke")
    again = ppo.train(long, seed=0, scale="smoke")
    ppo.train(cfg, seed=0, checkpoint_path=ckpt, scale="smoke")  # "interrupted" after 2
    resumed = ppo.train(long, seed=0, checkpoint_path=ckpt, scale="smoke")
    for k in ("mean_return", "approx_kl", "value_loss", "policy_std"):
        np.testing.assert_array_equal(again.curve[k], full.curve[k])
        np.testing.assert_array_equal(resumed.curve[k], full.curve[k])
    assert resumed.resumed_at == [2] and np.isfinite(full.curve["approx_kl"]).all()


def test_the_runners_that_act_with_a_gaussian_refuse_the_beta_policy():
    with pytest.raises(ValueError, match="Gaussian policy only"):
        ppo.Population(BETA, [0, 1])
    with pytest.raises(ValueError, match="model_steps = 0"):
        DynaPPOConfig(ppo=BETA, model_steps=100)
    assert DynaPPOConfig(ppo=BETA, model_steps=0).ppo.policy == "beta"  # plain PPO is fine


def test_a_checkpoint_from_before_the_policy_field_resumes_as_gaussian(tmp_path):
    ckpt = tmp_path / "ckpt.pt"
    cfg = dataclasses.replace(BETA, policy="gaussian", checkpoint_every=1)
    ppo.train(cfg, seed=0, checkpoint_path=ckpt, scale="smoke")
    state = torch.load(ckpt, weights_only=False)
    del state["config"]["policy"]
    runner = ppo.Runner(dataclasses.replace(cfg, total_steps=768), seed=0)
    runner.load_state_dict(state)  # no "another config" error
    assert runner.updates == 2
    runner.close()
    state["config"]["policy"] = "beta"
    runner = ppo.Runner(dataclasses.replace(cfg, total_steps=768), seed=0)
    with pytest.raises(ValueError, match="another config"):
        runner.load_state_dict(state)
    runner.close()
