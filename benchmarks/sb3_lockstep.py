"""Our PPO and Stable-Baselines3's PPO driven by the same random numbers: swapping halves.

PPO's learning curve is a function of its random streams: the initial weights, the action
noise of each rollout, the minibatch order of each epoch and the environment's resets. If two
implementations are given the same streams, any difference between them is a difference in
the algorithm. Here SB3 is given ours:

- *weights*: SB3's initial policy is copied into our :class:`~thesis_rl.rl.ppo.ActorCritic`;
- *action noise*: SB3's policy samples ``a = μ(s) + ε_t`` with the ε our ``collect`` draws;
- *minibatch order*: SB3's buffer uses the permutations our ``ppo_update`` draws;
- *resets*: both environments are first reset with the same seed, later resets unseeded.

and each half of an update is checked on the other implementation's data:

- :func:`sb3_rollout_our_update`: SB3 collects a rollout; our code labels it (log π, V, GAE)
  and updates on it; compared with SB3's labels and SB3's ``train()``;
- :func:`our_rollout_sb3_update`: our ``collect`` produces a batch; the same trajectory, as the
  environment recorded it, is written into SB3's rollout buffer by SB3's rules (its own V and
  log π, time-limit bootstrap folded into the reward, ``episode_starts``) and SB3's ``train()``
  updates on it; compared with our labels, GAE and update;
- :func:`lockstep`: both train for several updates from the same streams; the rollouts
  (observations, actions, episode returns) and the parameters are compared after every update.

Used by ``tests/test_ppo_sb3.py`` and ``benchmarks/bench_ppo_paired.py``. Needs the ``bench``
extra (stable-baselines3).
"""

from __future__ import annotations

import contextlib
import sys
from pathlib import Path
from unittest import mock

import numpy as np
import torch

ROOT = Path(__file__).resolve().parents[1]
# runs as a plain script (no install needed): thesis_rl is imported from src/, put on the path
# first, so the imports below follow code (hence their noqa for E402)
sys.path.insert(0, str(ROOT / "src"))

from thesis_rl.rl import ppo  # noqa: E402

NAMES = {
    "actor.0": "mlp_extractor.policy_net.0",
    "actor.2": "mlp_extractor.policy_net.2",
    "actor.4": "action_net",
    "critic.0": "mlp_extractor.value_net.0",
    "critic.2": "mlp_extractor.value_net.2",
    "critic.4": "value_net",
}


def sb3_model(cfg: ppo.PPOConfig, seed: int):
    """SB3 PPO configured as ``cfg`` (see ``bench_ppo.sb3_model``), with a silent logger."""
    from stable_baselines3.common.logger import configure

    sys.path.insert(0, str(ROOT / "benchmarks"))
    from bench_ppo import sb3_model as make

    model, env = make(cfg, seed)
    model.set_logger(configure(None, []))
    return model, env


def our_agent_from_sb3(model, cfg: ppo.PPOConfig) -> ppo.ActorCritic:
    """Our ActorCritic with SB3's current policy weights."""
    sd = model.policy.state_dict()
    d_s, d_a = model.observation_space.shape[0], model.action_space.shape[0]
    agent = ppo.ActorCritic(d_s, d_a, cfg.hidden_size, cfg.init_log_std)
    agent.load_state_dict(
        {
            "log_std": sd["log_std"],
            **{f"{o}.{w}": sd[f"{s}.{w}"] for o, s in NAMES.items() for w in ("weight", "bias")},
        }
    )
    return agent


def max_param_diff(agent: ppo.ActorCritic, model) -> float:
    """Largest absolute difference between our parameters and SB3's."""
    sd = model.policy.state_dict()
    ours = agent.state_dict()
    diffs = [(ours["log_std"] - sd["log_std"]).abs().max()]
    diffs += [
        (ours[f"{o}.{w}"] - sd[f"{s}.{w}"]).abs().max()
        for o, s in NAMES.items()
        for w in ("weight", "bias")
    ]
    return float(max(diffs))


@contextlib.contextmanager
def sb3_permutations(perms: list[torch.Tensor]):
    """Make SB3's ``RolloutBuffer.get`` use ``perms`` (one per epoch, in order) as its minibatch
    order."""
    it = iter(perms)
    with mock.patch(
        "stable_baselines3.common.buffers.np.random.permutation", lambda n: next(it).numpy()
    ):
        yield


def _copy(gen: torch.Generator) -> torch.Generator:
    """A generator in ``gen``'s state: what it will draw can be seen without advancing ``gen``."""
    g = torch.Generator().manual_seed(0)
    g.set_state(gen.get_state())
    return g


def our_permutations(gen: torch.Generator, n: int, epochs: int) -> list[torch.Tensor]:
    """The permutations ``ppo_update`` will draw from ``gen`` (drawn from a copy; ``gen`` is not
    advanced)."""
    g = _copy(gen)
    return [torch.randperm(n, generator=g) for _ in range(epochs)]


@contextlib.contextmanager
def sb3_noise(model, noise: np.ndarray):
    """Make SB3's policy sample a_t = μ(s_t) + noise[t] (noise already scaled by σ) during a
    rollout."""
    pol = model.policy
    t = iter(range(len(noise)))

    def forward(obs, deterministic=False):
        dist = pol.get_distribution(obs)
        actions = dist.distribution.mean + torch.as_tensor(noise[next(t)], dtype=torch.float32)
        return actions, pol.predict_values(obs), dist.log_prob(actions)

    with mock.patch.object(pol, "forward", forward):
        yield


def _sb3_collect(model, callback) -> None:
    model.collect_rollouts(model.env, callback, model.rollout_buffer, n_rollout_steps=model.n_steps)


def _our_adam(agent: ppo.ActorCritic, cfg: ppo.PPOConfig) -> ppo.FlatAdam:
    return ppo.FlatAdam(
        agent.parameters(), cfg.learning_rate, cfg.adam_eps, max_grad_norm=cfg.max_grad_norm
    )


def _label_diffs(batch: ppo.Batch, adv, ret, buf) -> dict[str, float]:
    """Largest differences of our labels of ``batch`` (log π, V, GAE advantages ``adv`` and
    returns ``ret``) from those in SB3's rollout buffer ``buf``, and the advantages' scale."""
    return {
        "log_prob_max_abs_diff": float(np.abs(batch.log_probs.numpy() - buf.log_probs[:, 0]).max()),
        "value_max_abs_diff": float(np.abs(batch.values.numpy() - buf.values[:, 0]).max()),
        "advantage_max_abs_diff": float(np.abs(adv.numpy() - buf.advantages[:, 0]).max()),
        "return_max_abs_diff": float(np.abs(ret.numpy() - buf.returns[:, 0]).max()),
        "advantage_scale": float(np.abs(buf.advantages).max()),
    }


def _update_both(model, agent, opt, batch, cfg: ppo.PPOConfig, gen: torch.Generator) -> float:
    """SB3's ``train()`` on its buffer in our minibatch order, then our update of ``batch``; the
    largest parameter difference after them."""
    with sb3_permutations(our_permutations(gen, len(batch), cfg.update_epochs)):
        model.train()
    ppo.ppo_update(agent, opt, batch, cfg, gen)
    return max_param_diff(agent, model)


class _Recorder:
    """Gymnasium wrapper state: records (next_obs, reward, terminated, truncated) of every step."""

    def __init__(self):
        self.rows = []


def recording_env(make, env_id: str, rec: _Recorder):
    import gymnasium as gym

    class Recording(gym.Wrapper):
        def step(self, action):
            o, r, term, trunc, info = self.env.step(action)
            rec.rows.append((np.asarray(o, np.float32), float(r), bool(term), bool(trunc)))
            return o, r, term, trunc, info

    return Recording(make(env_id))


def sb3_rollout_our_update(cfg: ppo.PPOConfig, seed: int) -> dict[str, float]:
    """SB3 collects one rollout; our code labels it and updates on it; compared with SB3's labels
    and train()."""
    import gymnasium as gym
    from stable_baselines3.common.monitor import Monitor

    rec = _Recorder()
    make = gym.make
    with mock.patch.object(gym, "make", lambda env_id: recording_env(make, env_id, rec)):
        model, _ = sb3_model(cfg, seed)
    assert isinstance(model.env.envs[0], Monitor)
    total, callback = model._setup_learn(cfg.horizon, None)
    agent = our_agent_from_sb3(model, cfg)
    _sb3_collect(model, callback)
    buf = model.rollout_buffer
    next_obs = np.stack([r[0] for r in rec.rows])
    rewards = np.array([r[1] for r in rec.rows], np.float32)
    term = np.array([r[2] for r in rec.rows])
    trunc = np.array([r[3] for r in rec.rows])
    ends = term | trunc
    ends[-1] = True
    batch = ppo.label_batch(
        agent, buf.observations[:, 0], buf.actions[:, 0], rewards, next_obs, term, ends
    )
    adv, ret = batch.advantages(cfg.gamma, cfg.gae_lambda)
    out = {
        "episodes_in_rollout": int((term | trunc).sum()),
        "truncations": int(trunc.sum()),
        "terminations": int(term.sum()),
        **_label_diffs(batch, adv, ret, buf),
    }
    gen = torch.Generator().manual_seed(seed)
    out["param_max_abs_diff_after_update"] = _update_both(
        model, agent, _our_adam(agent, cfg), batch, cfg, gen
    )
    return out


def _fill_sb3_buffer(model, obs: np.ndarray, actions: np.ndarray, rows: list) -> None:
    """Write a trajectory into SB3's rollout buffer by SB3's own rules (those of
    ``collect_rollouts``).

    ``rows`` are the environment's own records (next_obs, reward, terminated, truncated) of each
    step, so nothing of our bookkeeping (ends, next values) is used: SB3's policy gives V and
    log π, a time limit adds γ V(final state) to the reward, and ``episode_starts`` cut GAE.
    """
    pol, buf = model.policy, model.rollout_buffer
    buf.reset()
    with torch.no_grad():
        values, log_probs, _ = pol.evaluate_actions(torch.as_tensor(obs), torch.as_tensor(actions))
        next_v = (
            pol.predict_values(torch.as_tensor(np.stack([r[0] for r in rows]))).reshape(-1).numpy()
        )
    done = np.array([r[2] or r[3] for r in rows])
    rewards = np.array([r[1] for r in rows], np.float32) + model.gamma * next_v * np.array(
        [r[3] for r in rows]
    )
    starts = np.concatenate([[True], done[:-1]]).astype(np.float32)
    for t in range(len(rows)):
        buf.add(
            obs[t : t + 1],
            actions[t : t + 1],
            rewards[t : t + 1],
            starts[t : t + 1],
            values[t : t + 1].reshape(1, 1),
            log_probs[t : t + 1],
        )
    buf.compute_returns_and_advantage(
        last_values=torch.as_tensor(next_v[-1:]).reshape(1, 1), dones=done[-1:]
    )


def our_rollout_sb3_update(cfg: ppo.PPOConfig, seed: int) -> dict[str, float]:
    """Our collect produces a batch; SB3's rules label it and SB3's train() learns from it; compared
    with ours."""
    import gymnasium as gym

    model, _ = sb3_model(cfg, seed)
    agent = our_agent_from_sb3(model, cfg)
    rec = _Recorder()
    env = recording_env(gym.make, cfg.env_id, rec)
    obs, _ = env.reset(seed=seed)
    gen = torch.Generator().manual_seed(seed)
    episodes = {"end_step": [], "return": [], "length": []}
    batch = ppo.collect(ppo.Rollout(env, obs), agent, cfg.horizon, gen, episodes, 0)
    _fill_sb3_buffer(model, batch.obs.numpy(), batch.actions.numpy(), rec.rows)
    adv, ret = batch.advantages(cfg.gamma, cfg.gae_lambda)
    buf = model.rollout_buffer
    out = {
        "episodes_in_rollout": len(episodes["return"]),
        "truncations": int(sum(r[3] for r in rec.rows)),
        "terminations": int(sum(r[2] for r in rec.rows)),
        **_label_diffs(batch, adv, ret, buf),
    }
    out["param_max_abs_diff_after_update"] = _update_both(
        model, agent, _our_adam(agent, cfg), batch, cfg, gen
    )
    env.close()
    return out


def lockstep(cfg: ppo.PPOConfig, seed: int, updates: int) -> dict[str, list]:
    """Train ours and SB3 side by side from the same weights, noise, minibatch order and resets.

    Returns, per update: the largest difference in observations and actions of the rollout,
    both implementations' mean return of the episodes ending in it, and the largest parameter
    difference after the update.
    """
    model, monitor = sb3_model(cfg, seed)
    agent = our_agent_from_sb3(model, cfg)
    opt = _our_adam(agent, cfg)
    env = ppo.make_env(cfg.env_id)
    obs, _ = env.reset(seed=seed)  # SB3: DummyVecEnv's first reset uses the model's seed
    state = ppo.Rollout(env, obs)
    gen = torch.Generator().manual_seed(seed)
    episodes = {"end_step": [], "return": [], "length": []}
    total, callback = model._setup_learn(updates * cfg.horizon, None)
    out = {
        k: []
        for k in (
            "update",
            "obs_max_abs_diff",
            "action_max_abs_diff",
            "ours_mean_return",
            "sb3_mean_return",
            "episodes",
            "param_max_abs_diff",
        )
    }
    n_sb3 = 0
    for u in range(updates):
        with torch.no_grad():  # the ε that collect() is about to draw
            noise = (
                torch.randn((cfg.horizon, agent.log_std.numel()), generator=_copy(gen))
                * agent.log_std.exp()
            ).numpy()
        n_ep0 = len(episodes["return"])
        batch = ppo.collect(state, agent, cfg.horizon, gen, episodes, u * cfg.horizon)
        with sb3_noise(model, noise):
            _sb3_collect(model, callback)
        model.num_timesteps = (u + 1) * cfg.horizon
        model._update_current_progress_remaining(model.num_timesteps, total)
        buf = model.rollout_buffer
        sb3_returns = monitor.get_episode_rewards()[n_sb3:]
        n_sb3 = len(monitor.get_episode_rewards())
        ours_returns = episodes["return"][n_ep0:]
        out["update"].append(u + 1)
        out["obs_max_abs_diff"].append(
            float(np.abs(batch.obs.numpy() - buf.observations[:, 0]).max())
        )
        out["action_max_abs_diff"].append(
            float(np.abs(batch.actions.numpy() - buf.actions[:, 0]).max())
        )
        out["ours_mean_return"].append(
            float(np.mean(ours_returns)) if ours_returns else float("nan")
        )
        out["sb3_mean_return"].append(float(np.mean(sb3_returns)) if sb3_returns else float("nan"))
        out["episodes"].append((len(ours_returns), len(sb3_returns)))
        out["param_max_abs_diff"].append(_update_both(model, agent, opt, batch, cfg, gen))
    env.close()
    return out
