"""Tests of thesis_rl.rl.ppo: exact checks of the equations, the Dyna seam, and tiny real runs."""

from __future__ import annotations

import copy
import dataclasses

import numpy as np
import pytest
import torch

from thesis_rl.core.results import load_run
from thesis_rl.rl import ppo

TINY = ppo.PPOConfig(
    env_id="Pendulum-v1", total_steps=512, horizon=256, minibatch_size=64, update_epochs=2
)


# ----------------------------------------------------------------------------- GAE
def test_gae_hand_computed_with_terminal_truncation_and_horizon_cut():
    # rows 0-1: an episode that terminates; rows 2-3: one truncated by a time limit (bootstraps
    # from V(s') = 7); row 4: cut by the horizon (bootstraps from V(s') = 3).
    r = np.array([1.0, 2.0, 3.0, 4.0, 5.0])
    v = np.array([0.5, 1.0, 1.5, 2.0, 2.5])
    nv = np.array([1.0, 9.0, 2.0, 7.0, 3.0])  # 9.0 must be ignored: s' is terminal
    term = np.array([0, 1, 0, 0, 0], bool)
    ends = np.array([0, 1, 0, 1, 1], bool)
    adv, ret = ppo.gae(r, v, nv, term, ends, gamma=0.9, lam=0.5)
    # δ = [1.4, 1.0, 3.3, 8.3, 5.2]; Â_t = δ_t + 0.45 Â_{t+1} inside a segment
    np.testing.assert_allclose(adv, [1.4 + 0.45 * 1.0, 1.0, 3.3 + 0.45 * 8.3, 8.3, 5.2])
    np.testing.assert_allclose(ret, adv + v)


def test_gae_limits_lambda_one_is_monte_carlo_and_lambda_zero_is_td():
    rng = np.random.default_rng(0)
    r, v, nv = rng.normal(size=(3, 6))
    nv[:-1] = v[1:]  # inside a trajectory V(s_{t+1}) is the next row's V(s)
    term = np.array([0, 0, 0, 0, 0, 1], bool)
    ends = term.copy()
    adv, _ = ppo.gae(r, v, nv, term, ends, gamma=1.0, lam=1.0)
    np.testing.assert_allclose(adv, np.cumsum(r[::-1])[::-1] - v)  # G_t - V(s_t)
    adv0, _ = ppo.gae(r, v, nv, term, ends, gamma=0.9, lam=0.0)
    np.testing.assert_allclose(adv0, r + 0.9 * nv * ~term - v)


def test_gae_rejects_open_segments():
    z = np.zeros(3)
    with pytest.raises(ValueError, match="last row"):
        ppo.gae(z, z, z, np.zeros(3, bool), np.zeros(3, bool), 0.99, 0.95)
    with pytest.raises(ValueError, match="terminated row"):
        ppo.gae(z, z, z, np.array([1, 0, 0], bool), np.array([0, 0, 1], bool), 0.99, 0.95)


# ----------------------------------------------------------------------------- L^CLIP, the Gaussian
@pytest.mark.parametrize(
    "ratio, adv, value, grad",
    [
        (0.5, 1.0, 0.5, 1.0),
        (1.0, 1.0, 1.0, 1.0),
        (1.5, 1.0, 1.2, 0.0),  # A > 0: clipped above 1+ε
        (0.5, -1.0, -0.8, 0.0),
        (1.0, -1.0, -1.0, -1.0),
        (1.5, -1.0, -1.5, -1.0),
    ],  # A < 0: clipped below 1-ε
)
def test_clip_objective_values_and_gradients(ratio, adv, value, grad):
    r = torch.tensor([ratio], requires_grad=True)
    out = ppo.clip_objective(r, torch.tensor([adv]), 0.2)
    out.sum().backward()
    assert out.item() == pytest.approx(value)
    assert r.grad.item() == pytest.approx(grad)


def test_gaussian_log_prob_and_entropy_match_torch_distributions():
    g = torch.Generator().manual_seed(0)
    mean, a = torch.randn(8, 3, generator=g), torch.randn(8, 3, generator=g) * 2
    log_std = torch.tensor([-1.0, 0.0, 0.7])
    ref = torch.distributions.Normal(mean, log_std.exp())
    torch.testing.assert_close(ppo.gaussian_log_prob(a, mean, log_std), ref.log_prob(a).sum(-1))
    torch.testing.assert_close(ppo.gaussian_entropy(log_std), ref.entropy().sum(-1)[0])


# ----------------------------------------------------------------------------- the update step
class _NoStep:
    def step(self):
        pass


@pytest.mark.parametrize("entropy_coef, normalize", [(0.0, True), (0.01, True), (0.0, False)])
def test_hand_written_gradient_equals_autograd(entropy_coef, normalize):
    torch.manual_seed(0)
    cfg = dataclasses.replace(TINY, entropy_coef=entropy_coef, normalize_advantages=normalize)
    agent = ppo.ActorCritic(5, 2, 100)
    with torch.no_grad():
        agent.log_std.copy_(torch.tensor([-0.5, 0.3]))
        for p in agent.parameters():  # break the tiny-output init so every gradient is non-trivial
            p.add_(0.1 * torch.randn_like(p))
    obs, act = torch.randn(16, 5), torch.randn(16, 2)
    adv, ret = torch.randn(16), torch.randn(16)
    with torch.no_grad():  # old log-probs near the current ones: some ratios clipped, some not
        old = ppo.gaussian_log_prob(act, agent.actor(obs), agent.log_std) + 0.3 * torch.randn(16)
    ref = copy.deepcopy(agent)
    ppo.ppo_loss(ref, obs, act, old, adv, ret, cfg).backward()
    for p in agent.parameters():
        p.grad = torch.full_like(p, float("nan"))  # every gradient must be overwritten
    ppo.ppo_step(agent, _NoStep(), obs, act, old, adv, ret, cfg)
    for (name, p), q in zip(agent.named_parameters(), ref.parameters()):
        torch.testing.assert_close(p.grad, q.grad, rtol=1e-4, atol=1e-6, msg=name)


def test_flat_adam_equals_torch_adam_with_grad_clipping():
    torch.manual_seed(0)
    a = ppo.ActorCritic(3, 1, 16)
    b = copy.deepcopy(a)
    flat = ppo.FlatAdam(a.parameters(), lr=1e-2, eps=1e-5, max_grad_norm=0.5)
    ref = torch.optim.Adam(b.parameters(), lr=1e-2, eps=1e-5)
    for _ in range(5):
        x = torch.randn(32, 3)
        flat.zero_grad()
        (a.critic(x).square().mean() + a.actor(x).sum()).backward()
        flat.step()
        ref.zero_grad()
        (b.critic(x).square().mean() + b.actor(x).sum()).backward()
        torch.nn.utils.clip_grad_norm_(b.parameters(), 0.5)
        ref.step()
    for p, q in zip(a.parameters(), b.parameters()):
        torch.testing.assert_close(p, q, rtol=1e-5, atol=1e-6)


# ----------------------------------------------------------------------------- the Dyna seam
def _segment(agent, n, d_s, d_a, *, terminated_last, seed, simulated):
    g = np.random.default_rng(seed)
    term, ends = np.zeros(n, bool), np.zeros(n, bool)
    term[-1], ends[-1] = terminated_last, True
    return ppo.label_batch(
        agent,
        g.normal(size=(n, d_s)),
        g.normal(size=(n, d_a)),
        g.normal(size=n),
        g.normal(size=(n, d_s)),
        term,
        ends,
        simulated=simulated,
    )


def test_simulated_segments_keep_their_own_boundaries():
    torch.manual_seed(0)
    agent = ppo.ActorCritic(3, 1, 8)
    real = _segment(
        agent, 6, 3, 1, terminated_last=False, seed=1, simulated=False
    )  # cut by horizon
    sim_a = _segment(
        agent, 4, 3, 1, terminated_last=True, seed=2, simulated=True
    )  # model says terminal
    sim_b = _segment(
        agent, 3, 3, 1, terminated_last=False, seed=3, simulated=True
    )  # model rollout truncated
    both = ppo.concat_batches(real, sim_a, sim_b)
    assert len(both) == 13 and both.simulated.tolist() == [False] * 6 + [True] * 7
    adv, ret = both.advantages(0.99, 0.98)
    parts = [b.advantages(0.99, 0.98) for b in (real, sim_a, sim_b)]
    torch.testing.assert_close(adv, torch.cat([p[0] for p in parts]))  # no leakage across segments
    torch.testing.assert_close(ret, torch.cat([p[1] for p in parts]))
    # the simulated rows carry log-probs and values of the policy that labelled them
    with torch.no_grad():
        lp = ppo.gaussian_log_prob(sim_a.actions, agent.actor(sim_a.obs), agent.log_std)
    torch.testing.assert_close(sim_a.log_probs, lp)
    torch.testing.assert_close(sim_a.values, agent.value(sim_a.obs).detach())
    # truncated simulated segment bootstraps from V(s'), terminated one does not
    assert adv[9].item() == pytest.approx(
        sim_a.rewards[-1].item() - sim_a.values[-1].item(), abs=1e-5
    )
    assert adv[12].item() == pytest.approx(
        (sim_b.rewards[-1] + 0.99 * sim_b.next_values[-1] - sim_b.values[-1]).item(), abs=1e-5
    )


def test_concat_rejects_open_segment():
    torch.manual_seed(0)
    agent = ppo.ActorCritic(3, 1, 8)
    b = _segment(agent, 4, 3, 1, terminated_last=False, seed=0, simulated=True)
    b.ends[-1] = False
    with pytest.raises(ValueError, match="ends"):
        ppo.concat_batches(b)


def test_train_adds_simulated_transitions_through_the_hook():
    calls = []

    def simulate(agent, real, rng):
        calls.append(len(real))
        n = 32  # a fake "model": perturbed real states, one truncated segment
        obs = real.obs[:n].numpy() + rng.normal(scale=0.01, size=(n, 3))
        with torch.no_grad():
            act = agent.actor(torch.as_tensor(obs, dtype=torch.float32)).numpy()
        ends = np.zeros(n, bool)
        ends[-1] = True
        return ppo.label_batch(
            agent,
            obs,
            act,
            real.rewards[:n].numpy(),
            real.obs[1 : n + 1].numpy(),
            np.zeros(n, bool),
            ends,
            simulated=True,
        )

    res = ppo.train(TINY, seed=0, extra_transitions=simulate, scale="smoke")
    assert calls == [256, 256]
    assert res.curve["simulated_steps"].tolist() == [32, 32]
    assert res.curve["env_steps"].tolist() == [256, 512]  # simulated steps are not env steps


# ----------------------------------------------------------------------------- runs
def test_same_seed_same_curve_other_seed_other_curve():
    a = ppo.train(TINY, seed=3, scale="smoke")
    b = ppo.train(TINY, seed=3, scale="smoke")
    c = ppo.train(TINY, seed=4, scale="smoke")
    for k in ("mean_return", "approx_kl", "value_loss", "policy_std"):
        np.testing.assert_array_equal(a.curve[k], b.curve[k])
    np.testing.assert_array_equal(a.episodes["return"], b.episodes["return"])
    assert not np.array_equal(a.curve["value_loss"], c.curve["value_loss"])


def test_smoke_run_beats_random_policy_on_pendulum():
    # Not Table 3.2: a short-horizon, short-discount setting that learns within seconds (ours,
    # for the test); the Table 3.2 defaults need ~10^5 steps on Pendulum (see the chapter).
    cfg = ppo.PPOConfig(
        env_id="Pendulum-v1",
        total_steps=30_720,
        horizon=1024,
        minibatch_size=64,
        gamma=0.9,
        gae_lambda=0.95,
        learning_rate=1e-3,
        init_log_std=-0.5,
    )
    trained = np.mean(
        [ppo.final_return(ppo.train(cfg, seed=s, scale="smoke").episodes) for s in (0, 1)]
    )
    random = ppo.random_policy_returns("Pendulum-v1", (0, 1), episodes=10).mean()
    assert trained > random + 200, (trained, random)  # seeds 0, 1: about -850 vs -1230


def test_run_file_and_checkpoint_resume(tmp_path):
    run_path, ckpt = tmp_path / "run.json", tmp_path / "ckpt.pt"
    cfg = dataclasses.replace(TINY, checkpoint_every=1)
    full = ppo.train(dataclasses.replace(cfg, total_steps=768), seed=0, scale="smoke")
    part = ppo.train(
        cfg, seed=0, checkpoint_path=ckpt, scale="smoke"
    )  # "interrupted" after 2 updates
    resumed = ppo.train(
        dataclasses.replace(cfg, total_steps=768),
        seed=0,
        checkpoint_path=ckpt,
        run_path=run_path,
        scale="smoke",
    )
    assert resumed.curve["update"].tolist() == [1, 2, 3]
    np.testing.assert_array_equal(resumed.curve["value_loss"][:2], part.curve["value_loss"])
    # the resume is exact: the extended run is the uninterrupted one, episode in progress included
    for k in ("episodes", "mean_return", "approx_kl", "value_loss", "policy_std"):
        np.testing.assert_array_equal(resumed.curve[k], full.curve[k])
    for k in ("end_step", "return", "length"):
        np.testing.assert_array_equal(resumed.episodes[k], full.episodes[k])
    assert resumed.resumed_at == [2] and resumed.exact_resume and full.resumed_at == []
    run = load_run(
        run_path, required_columns=("env_steps", "episodes", "mean_return", "wall_time_s")
    )
    assert run.table["env_steps"].tolist() == [256, 512, 768]
    assert run.meta["seed"] == 0 and run.meta["config"]["env_id"] == "Pendulum-v1"
    assert run.meta["resumed_at"] == [2] and run.meta["exact_resume"] is True
    with pytest.raises(ValueError, match="another config"):
        ppo.train(
            dataclasses.replace(cfg, learning_rate=1e-3),
            seed=0,
            checkpoint_path=ckpt,
            scale="smoke",
        )


def test_runner_step_by_step_is_train():
    runner = ppo.Runner(TINY, seed=5)
    rows = []
    while not runner.done:
        batch = runner.collect()
        assert len(batch) == TINY.horizon and not batch.simulated.any()
        rows.append(runner.update(batch))
    runner.close()
    res, ref = runner.result(), ppo.train(TINY, seed=5, scale="smoke")
    assert [r["update"] for r in rows] == [1, 2] and runner.steps == 512
    for k in ("env_steps", "episodes", "mean_return", "approx_kl", "value_loss", "policy_std"):
        np.testing.assert_array_equal(res.curve[k], ref.curve[k])
    np.testing.assert_array_equal(res.episodes["return"], ref.episodes["return"])
    with pytest.raises(RuntimeError, match="collect"):
        runner.update(batch)  # one update per collect
    runner = ppo.Runner(TINY, seed=5)
    runner.collect()
    with pytest.raises(RuntimeError, match="between updates"):
        runner.state_dict()  # the batch of a collect() is not in a checkpoint
    runner.close()


# ----------------------------------------------------------------------------- errors for people
@pytest.mark.parametrize(
    "field, value, match",
    [
        ("clip_eps", 0.0, "clip_eps"),
        ("clip_eps", -0.1, "clip_eps"),
        ("gamma", 1.01, "gamma"),
        ("gamma", -0.1, "gamma"),
        ("gae_lambda", 1.5, "gae_lambda"),
        ("gae_lambda", -1e-3, "gae_lambda"),
        ("minibatch_size", 4096, "horizon"),
        ("learning_rate", -3e-4, "learning_rate"),
        ("horizon", 0, "horizon"),
        ("update_epochs", 1.5, "update_epochs"),
    ],
)
def test_invalid_config_raises(field, value, match):
    with pytest.raises(ValueError, match=match):
        ppo.PPOConfig(**{field: value})


def test_defaults_are_table_3_2():
    c = ppo.PPOConfig()
    assert (
        c.horizon,
        c.minibatch_size,
        c.learning_rate,
        c.gamma,
        c.hidden_size,
        c.gae_lambda,
        c.clip_eps,
    ) == (2048, 16, 3e-4, 0.99, 100, 0.98, 0.2)


@pytest.mark.parametrize(
    "env_id, match", [("Hoper-v5", "unknown.*Hopper-v5"), ("CartPole-v1", "Box action")]
)
def test_bad_environment_raises(env_id, match):
    with pytest.raises(ValueError, match=match):
        ppo.make_env(env_id)
    with pytest.raises(ValueError, match=match):
        ppo.train(dataclasses.replace(TINY, env_id=env_id), scale="smoke")


def test_returns_per_window_matches_the_training_curve():
    res = ppo.train(TINY, seed=1, scale="smoke")
    binned = ppo.returns_per_window(res.episodes, TINY.horizon, TINY.total_steps)
    np.testing.assert_allclose(binned, res.curve["mean_return"])
    eps = {"end_step": np.array([3, 4, 9]), "return": np.array([1.0, 3.0, 5.0])}
    np.testing.assert_allclose(ppo.returns_per_window(eps, 4, 12), [2.0, np.nan, 5.0])
    with pytest.raises(ValueError):
        ppo.returns_per_window(eps, 0, 12)


def test_update_equals_stable_baselines3_on_the_same_batch():
    """Independent reference: SB3's PPO.train() and our ppo_update, same weights and data,
    full-batch epochs."""
    sb3 = pytest.importorskip(
        "stable_baselines3"
    )  # benchmark-only dependency; skipped where absent
    import gymnasium as gym
    from stable_baselines3.common.logger import configure

    n, epochs = 64, 3
    cfg = ppo.PPOConfig(
        env_id="Pendulum-v1",
        horizon=n,
        minibatch_size=n,
        update_epochs=epochs,
        total_steps=n,
        hidden_size=32,
    )
    model = sb3.PPO(
        "MlpPolicy",
        gym.make("Pendulum-v1"),
        n_steps=n,
        batch_size=n,
        n_epochs=epochs,
        learning_rate=cfg.learning_rate,
        gamma=cfg.gamma,
        gae_lambda=cfg.gae_lambda,
        clip_range=cfg.clip_eps,
        ent_coef=0.0,
        vf_coef=cfg.value_coef,
        max_grad_norm=cfg.max_grad_norm,
        policy_kwargs=dict(net_arch=dict(pi=[32, 32], vf=[32, 32]), activation_fn=torch.nn.Tanh),
        device="cpu",
        seed=0,
    )
    model.set_logger(configure(None, []))
    pol = model.policy
    agent = ppo.ActorCritic(3, 1, 32)
    sd = pol.state_dict()
    names = {
        "actor.0": "mlp_extractor.policy_net.0",
        "actor.2": "mlp_extractor.policy_net.2",
        "actor.4": "action_net",
        "critic.0": "mlp_extractor.value_net.0",
        "critic.2": "mlp_extractor.value_net.2",
        "critic.4": "value_net",
    }
    agent.load_state_dict(
        {
            "log_std": sd["log_std"],
            **{f"{o}.{w}": sd[f"{s}.{w}"] for o, s in names.items() for w in ("weight", "bias")},
        }
    )
    g = np.random.default_rng(0)
    obs = g.normal(size=(n + 1, 3)).astype(np.float32)
    act = g.normal(size=(n, 1)).astype(np.float32)
    rew = g.normal(size=n).astype(np.float32)
    batch = ppo.label_batch(
        agent, obs[:-1], act, rew, obs[1:], np.zeros(n, bool), np.eye(1, n, n - 1, dtype=bool)[0]
    )
    buf = model.rollout_buffer
    buf.reset()
    for t in range(n):  # one segment, cut at the horizon: the same GAE on both sides
        buf.add(
            obs[t : t + 1],
            act[t : t + 1],
            rew[t : t + 1],
            np.zeros(1),
            batch.values[t : t + 1],
            batch.log_probs[t : t + 1],
        )
    buf.compute_returns_and_advantage(last_values=batch.next_values[-1:], dones=np.zeros(1))
    adv, ret = batch.advantages(cfg.gamma, cfg.gae_lambda)
    np.testing.assert_allclose(buf.advantages.reshape(-1), adv.numpy(), rtol=1e-5, atol=1e-5)
    before = {k: v.clone() for k, v in pol.state_dict().items()}
    model.train()
    assert (
        max((pol.state_dict()[k] - v).abs().max().item() for k, v in before.items()) > 1e-4
    )  # it did move
    opt = ppo.FlatAdam(
        agent.parameters(), cfg.learning_rate, cfg.adam_eps, max_grad_norm=cfg.max_grad_norm
    )
    ppo.ppo_update(agent, opt, batch, cfg, torch.Generator().manual_seed(0))
    after = pol.state_dict()
    for o, s in names.items():
        for w in ("weight", "bias"):
            torch.testing.assert_close(
                getattr(agent, o.split(".")[0])[int(o[-1])].state_dict()[w],
                after[f"{s}.{w}"],
                rtol=1e-4,
                atol=1e-5,
                msg=f"{o}.{w}",
            )
    torch.testing.assert_close(agent.log_std.detach(), after["log_std"], rtol=1e-4, atol=1e-5)
