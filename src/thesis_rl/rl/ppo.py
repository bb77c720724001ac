"""Proximal Policy Optimization for continuous control (thesis §2.1.7, §3.3.1, Table 3.2).

PPO (Schulman et al. 2017) is the model-free learner of Chapter 3 (Dyna-PPO) and
Chapter 4 (PPO on latent codes). It is an actor-critic policy-gradient method
(§2.1.6) that maximises the clipped surrogate objective of Eq. 2.12,

    L^CLIP(θ) = Ê[ min(r_t(θ) Â_t, clip(r_t(θ), 1-ε, 1+ε) Â_t) ],
    r_t(θ) = π_θ(a_t|s_t) / π_θold(a_t|s_t),

with advantages Â_t from generalised advantage estimation, GAE(λ)
(Schulman et al. 2016), a squared-error value loss and an optional entropy bonus,
optimised by Adam over minibatches of one horizon of experience.

The policy (§3.3.1): "μ_p, σ_p = P_θ(s) ... a ~ N(μ_p, σ_p²)". Here μ_p is the
output of a tanh MLP of the state and σ_p = exp(log σ) is a *learned,
state-independent* parameter vector (one per action dimension), which is part of
θ. The thesis's notation allows either reading; we take the state-independent one
because it is what the original PPO paper uses for MuJoCo (Schulman et al. 2017,
§6.1), on whose values Table 3.2 says its own are based, and because the peer
implementation we check against (Stable-Baselines3) does the same by default.

The seam for Chapter 3 (Dyna-PPO): one update consumes a :class:`Batch`, a flat
list of transitions made of trajectory *segments*. Each row says whether its
next state is terminal (``terminated``: no bootstrap) and whether it is the last
row of its segment (``ends``: a termination, a time-limit truncation, or the cut
at the end of a horizon, where GAE bootstraps from ``next_values``). Simulated
transitions from a model are just more segments, concatenated with
:func:`concat_batches`; they carry their own log-probabilities and values
(:func:`label_batch` computes them with the current policy) and a ``simulated``
flag. :func:`train` takes an ``extra_transitions`` hook that returns such a batch
after every real rollout.

Step by step. :class:`Runner` is one run: :meth:`Runner.collect` gathers one horizon of
real experience into a :class:`Batch` (continuing the episode held by its :class:`Rollout`),
:meth:`Runner.update` does one PPO update on it (plus the hook's simulated transitions);
:func:`train` is a loop over the two with a progress bar, checkpoints and a run file.

Exact resume. A checkpoint (:meth:`Runner.state_dict`) holds everything the next update
depends on, so a run killed and resumed gives the numbers of the uninterrupted run, bit for
bit on CPU (all but wall-clock times). Where each part comes from:

- the actor-critic's weights and the :class:`FlatAdam` moments and step count;
- every RNG: the torch ``Generator`` of the policy noise and minibatch order, the NumPy
  ``Generator`` passed to the hook, and the global torch, NumPy and Python RNGs;
- the curve and episodes so far, the update and step counters, and the hook's own state
  (``state_dict()``, e.g. Dyna-PPO's models and logs);
- the environment. MuJoCo, Pendulum and Box2D (CarRacing) environments cannot be pickled,
  but they are deterministic given their reset and actions. So the :class:`Rollout` records,
  for the episode in progress, how it was reset (the seed of the first episode, or the
  bit-generator state of ``env.unwrapped.np_random`` just before each later, seedless,
  reset) and the clipped actions stepped since. On resume a fresh environment is reset the
  same way and the actions are replayed; the replayed observation must equal the
  checkpointed one (``np.array_equal``) and the episode's return and length must match, or
  resuming stops with an error (:meth:`Rollout.restore`) instead of silently continuing
  another run. The current observation is thus the replayed one, not a stored copy.

A checkpoint is written between updates; :func:`train` records the updates at which a run
was resumed in its run file (``resumed_at``, with ``exact_resume``).

Per-step overhead. With minibatch 16 (Table 3.2), one horizon of 2048 steps and
10 epochs is 1280 tiny gradient steps; their cost is the number of tensor
operations, not arithmetic. We keep that count low: one gather per epoch (then
minibatches are views), the Gaussian log-density written out instead of a
``torch.distributions`` object, all parameters and gradients in one flat buffer
so that zeroing, gradient clipping and Adam are a handful of operations rather
than a loop over 13 tensors (:class:`FlatAdam`), rollout values and
log-probabilities computed in one batched pass after the rollout, and no
per-minibatch ``.item()`` logging.

References: Schulman et al. 2015 (TRPO), 2016 (GAE), 2017 (PPO);
Raffin et al. 2021 (Stable-Baselines3); Huang et al. 2022 (the 37 PPO details).
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import random
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from thesis_rl.core.optim import FlatAdam
from thesis_rl.core.validation import check_field_types

LOG_SQRT_2PI = 0.5 * math.log(2 * math.pi)


# ============================================================================ configuration
@dataclasses.dataclass(frozen=True)
class PPOConfig:
    """PPO hyperparameters. Defaults are Table 3.2 where the thesis gives a value; the rest are
    ours."""

    env_id: str = "Hopper-v5"
    """Gymnasium environment with a Box action space (§3.3.2 uses Pendulum, Hopper, Swimmer)."""
    total_steps: int = 1_000_000
    """Environment steps of training (ours: the thesis gives no budget; 1M is PPO's MuJoCo
    budget)."""
    horizon: int = 2048
    """Horizon T: steps collected before each policy update (Table 3.2; Algorithm 1 line 6)."""
    minibatch_size: int = 16
    """Minibatch size for policy training (Table 3.2)."""
    learning_rate: float = 3e-4
    """Adam learning rate for actor and critic (Table 3.2)."""
    gamma: float = 0.99
    """Discount γ (Table 3.2)."""
    hidden_size: int = 100
    """Width of both hidden layers of actor and critic (Table 3.2 "hidden size"; two layers is
    ours, as PPO)."""
    gae_lambda: float = 0.98
    """GAE λ (Table 3.2)."""
    clip_eps: float = 0.2
    """Clip ε of L^CLIP, Eq. 2.12 (Table 3.2)."""
    update_epochs: int = 10
    """Passes over each batch per update (ours: Schulman et al. 2017, Table 3, MuJoCo)."""
    value_coef: float = 0.5
    """Weight of the value loss in the joint loss (ours: SB3's default; one Adam for actor and
    critic)."""
    entropy_coef: float = 0.0
    """Weight of the entropy bonus (ours: 0 as in Schulman et al. 2017 for MuJoCo)."""
    max_grad_norm: float = 0.5
    """Global gradient-norm clip; 0 disables it (ours: SB3's default)."""
    normalize_advantages: bool = True
    """Standardise Â within each minibatch (ours: as SB3 and the PPO reference code)."""
    adam_eps: float = 1e-5
    """Adam ε (ours: SB3's and the PPO reference code's value)."""
    init_log_std: float = 0.0
    """Initial log σ of the Gaussian policy (ours: σ = 1, as SB3)."""
    checkpoint_every: int = 10
    """Save a checkpoint every this many updates when a checkpoint path is given (ours)."""

    def __post_init__(self) -> None:
        check_field_types(self)  # first: a wrong type is a ValueError naming the field
        for name in (
            "total_steps",
            "horizon",
            "minibatch_size",
            "hidden_size",
            "update_epochs",
            "checkpoint_every",
        ):
            v = getattr(self, name)
            if not isinstance(v, (int, np.integer)) or isinstance(v, bool) or v < 1:
                raise ValueError(f"PPOConfig.{name} must be a positive integer, got {v!r}")
        if not self.clip_eps > 0:
            raise ValueError(
                "PPOConfig.clip_eps must be > 0 (Eq. 2.12 clips r_t to [1-ε, 1+ε]), "
                f"got {self.clip_eps}"
            )
        for name in ("gamma", "gae_lambda"):
            v = getattr(self, name)
            if not 0.0 <= v <= 1.0:
                raise ValueError(f"PPOConfig.{name} must lie in [0, 1], got {v}")
        if self.horizon < self.minibatch_size:
            raise ValueError(
                f"PPOConfig.horizon ({self.horizon}) must be >= minibatch_size "
                f"({self.minibatch_size})"
            )
        if self.total_steps < self.horizon:
            raise ValueError(
                f"PPOConfig.total_steps ({self.total_steps}) must be >= horizon ({self.horizon})"
            )
        if not self.learning_rate > 0:
            raise ValueError(f"PPOConfig.learning_rate must be > 0, got {self.learning_rate}")
        for name in ("value_coef", "entropy_coef", "max_grad_norm", "adam_eps"):
            if getattr(self, name) < 0:
                raise ValueError(f"PPOConfig.{name} must be >= 0, got {getattr(self, name)}")


# ============================================================================ environments
def make_env(env_id: str):
    """``gymnasium.make(env_id)``, refusing unknown ids and non-Box (e.g. discrete) action
    spaces."""
    import gymnasium as gym

    if env_id not in gym.envs.registry:
        near = difflib.get_close_matches(env_id, list(gym.envs.registry), n=3)
        hint = f"; did you mean {', '.join(near)}?" if near else ""
        raise ValueError(f"unknown gymnasium environment id {env_id!r}{hint}")
    return check_env(gym.make(env_id), env_id)


def check_env(env, name: str):
    """``env`` itself if its action space is a Box and its observation space a flat Box; else
    close it and raise."""
    import gymnasium as gym

    if not isinstance(env.action_space, gym.spaces.Box):
        env.close()
        raise ValueError(
            f"{name} has action space {env.action_space}; this PPO samples Gaussian actions and "
            "needs a continuous Box action space (e.g. Pendulum-v1, Hopper-v5, Swimmer-v5)"
        )
    if (
        not isinstance(env.observation_space, gym.spaces.Box)
        or len(env.observation_space.shape) != 1
    ):
        env.close()
        raise ValueError(
            f"{name} has observation space {env.observation_space}; a flat Box is needed"
        )
    return env


# ============================================================================ networks
def mlp(n_in: int, hidden: int, n_out: int, out_gain: float) -> nn.Sequential:
    """Two tanh hidden layers, orthogonal init (gain √2 hidden, ``out_gain`` output, zero
    biases)."""
    layers = [
        nn.Linear(n_in, hidden),
        nn.Tanh(),
        nn.Linear(hidden, hidden),
        nn.Tanh(),
        nn.Linear(hidden, n_out),
    ]
    for layer, gain in zip(layers[::2], (math.sqrt(2), math.sqrt(2), out_gain)):
        nn.init.orthogonal_(layer.weight, gain)  # init as SB3 / the PPO reference code
        nn.init.zeros_(layer.bias)
    return nn.Sequential(*layers)


class ActorCritic(nn.Module):
    """Policy P_θ(s) -> (μ_p, σ_p) with state-independent σ_p (§3.3.1), and a separate value
    network V(s)."""

    def __init__(self, obs_dim: int, act_dim: int, hidden: int, init_log_std: float = 0.0):
        super().__init__()
        self.actor = mlp(obs_dim, hidden, act_dim, out_gain=0.01)  # small output: initial μ ≈ 0
        self.critic = mlp(obs_dim, hidden, 1, out_gain=1.0)
        self.log_std = nn.Parameter(torch.full((act_dim,), float(init_log_std)))

    def value(self, obs: torch.Tensor) -> torch.Tensor:
        return self.critic(obs).squeeze(-1)  # (B,)


def gaussian_log_prob(
    actions: torch.Tensor, mean: torch.Tensor, log_std: torch.Tensor
) -> torch.Tensor:
    """log N(a; μ, diag σ²) summed over action dimensions: (B, d_a), (B, d_a), (d_a,) -> (B,)."""
    z = (actions - mean) * torch.exp(-log_std)
    return -(0.5 * z.square() + log_std + LOG_SQRT_2PI).sum(-1)


def gaussian_entropy(log_std: torch.Tensor) -> torch.Tensor:
    """Entropy of N(μ, diag σ²): Σ_i (log σ_i + ½ log 2πe); independent of the state here."""
    return (log_std + 0.5 + LOG_SQRT_2PI).sum()


# ============================================================================ the equations
def clip_objective(ratio: torch.Tensor, advantages: torch.Tensor, clip_eps: float) -> torch.Tensor:
    """Per-sample L^CLIP of Eq. 2.12: min(r Â, clip(r, 1-ε, 1+ε) Â). Maximise its mean."""
    return torch.minimum(ratio * advantages, ratio.clamp(1 - clip_eps, 1 + clip_eps) * advantages)


def gae(
    rewards: np.ndarray,
    values: np.ndarray,
    next_values: np.ndarray,
    terminated: np.ndarray,
    ends: np.ndarray,
    gamma: float,
    lam: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Generalised advantage estimation over concatenated trajectory segments; returns
    (Â, V-targets).

    All inputs are 1-D of length N. For each row t::

        δ_t = r_t + γ (1 - terminated_t) V(s_{t+1}) - V(s_t)
        Â_t = δ_t + γ λ (1 - ends_t) Â_{t+1}

    ``terminated_t``: s_{t+1} is terminal, its value is 0 (no bootstrap).
    ``ends_t``: row t is the last of its segment (terminated, truncated by a time limit, or cut
    at the horizon); the recursion stops there and a truncated row still bootstraps from
    ``next_values_t``. Value targets are Â_t + V(s_t) (Schulman et al. 2016, Eq. 16).
    """
    r, v, nv = (np.asarray(x, dtype=np.float64) for x in (rewards, values, next_values))
    term, end = np.asarray(terminated, dtype=bool), np.asarray(ends, dtype=bool)
    n = r.shape[0]
    if not all(x.shape == (n,) for x in (v, nv, term, end)):
        raise ValueError(
            f"gae inputs must all have shape ({n},), got {[x.shape for x in (r, v, nv, term, end)]}"
        )
    if n and not end[-1]:
        raise ValueError(
            "the last row must end its segment (ends[-1] = True): GAE cannot look past the batch"
        )
    if np.any(term & ~end):
        raise ValueError(
            "a terminated row must also end its segment (ends = True wherever terminated)"
        )
    delta = r + gamma * (~term) * nv - v
    carry = gamma * lam * (~end)
    adv = np.empty(n)
    last = 0.0
    for t in range(n - 1, -1, -1):
        last = delta[t] + carry[t] * last
        adv[t] = last
    return adv, adv + v


# ============================================================================ the batch (Dyna seam)
@dataclasses.dataclass
class Batch:
    """N transitions, real and/or simulated, as trajectory segments (see the module docstring)."""

    obs: torch.Tensor  # (N, d_s)
    actions: torch.Tensor  # (N, d_a), the unclipped Gaussian sample
    log_probs: torch.Tensor  # (N,) log π_old(a|s)
    values: torch.Tensor  # (N,) V_old(s)
    rewards: torch.Tensor  # (N,)
    next_values: torch.Tensor  # (N,) V_old(s'), used unless terminated
    terminated: torch.Tensor  # (N,) bool
    ends: torch.Tensor  # (N,) bool, last row of its segment
    simulated: torch.Tensor  # (N,) bool
    next_obs: (
        torch.Tensor
    )  # (N, d_s) s', the observation the step returned (what a model learns from)

    def __len__(self) -> int:
        return self.obs.shape[0]

    def advantages(self, gamma: float, lam: float) -> tuple[torch.Tensor, torch.Tensor]:
        """GAE(λ) advantages and value targets for every row, segment by segment."""
        adv, ret = gae(
            self.rewards.numpy(),
            self.values.numpy(),
            self.next_values.numpy(),
            self.terminated.numpy(),
            self.ends.numpy(),
            gamma,
            lam,
        )
        return torch.as_tensor(adv, dtype=torch.float32), torch.as_tensor(ret, dtype=torch.float32)


@torch.no_grad()
def label_batch(
    agent: ActorCritic, obs, actions, rewards, next_obs, terminated, ends, simulated: bool = False
) -> Batch:
    """A :class:`Batch` from raw transitions, with log π(a|s), V(s), V(s') from the current
    ``agent``.

    This is how real rollouts are labelled and how Chapter 3 labels model-simulated ones.
    """
    f32 = lambda x: torch.as_tensor(np.asarray(x), dtype=torch.float32)  # noqa: E731
    obs, actions, next_obs = f32(obs), f32(actions), f32(next_obs)
    n = obs.shape[0]
    if actions.ndim != 2 or actions.shape[0] != n or next_obs.shape != obs.shape:
        raise ValueError(
            f"label_batch: obs {tuple(obs.shape)}, actions {tuple(actions.shape)} and "
            f"next_obs {tuple(next_obs.shape)} must be (N, d_s), (N, d_a), (N, d_s)"
        )
    term = torch.as_tensor(np.asarray(terminated), dtype=torch.bool)
    end = torch.as_tensor(np.asarray(ends), dtype=torch.bool)
    return Batch(
        obs=obs,
        actions=actions,
        log_probs=gaussian_log_prob(actions, agent.actor(obs), agent.log_std),
        values=agent.value(obs),
        rewards=f32(rewards).reshape(n),
        next_values=agent.value(next_obs),
        terminated=term.reshape(n),
        ends=end.reshape(n),
        simulated=torch.full((n,), bool(simulated)),
        next_obs=next_obs,
    )


def concat_batches(*batches: Batch) -> Batch:
    """Concatenate batches (e.g. real + simulated); each must end with a complete segment."""
    batches = tuple(b for b in batches if b is not None and len(b))
    for b in batches:
        if not bool(b.ends[-1]):
            raise ValueError(
                "every batch passed to concat_batches must end its last segment (ends[-1] = True)"
            )
    return Batch(
        *(torch.cat([getattr(b, f.name) for b in batches]) for f in dataclasses.fields(Batch))
    )


# ============================================================================ update step
def ppo_loss(
    agent: ActorCritic, obs, actions, old_log_probs, advantages, returns, cfg: PPOConfig
) -> torch.Tensor:
    """-L^CLIP (Eq. 2.12) + c_v · value MSE - c_H · entropy on one minibatch (the definition,
    via autograd).

    :func:`ppo_step` computes the same loss's gradient by hand, for speed; the tests check they
    agree.
    """
    advantages = _normalised(advantages, cfg)
    log_probs = gaussian_log_prob(actions, agent.actor(obs), agent.log_std)  # (B,)
    ratio = torch.exp(log_probs - old_log_probs)  # r_t(θ), (B,)
    policy_loss = -clip_objective(ratio, advantages, cfg.clip_eps).mean()
    value_loss = (returns - agent.value(obs)).square().mean()
    return (
        policy_loss
        + cfg.value_coef * value_loss
        - cfg.entropy_coef * gaussian_entropy(agent.log_std)
    )


def _normalised(advantages: torch.Tensor, cfg: PPOConfig) -> torch.Tensor:
    if cfg.normalize_advantages and advantages.shape[0] > 1:
        return (advantages - advantages.mean()) / (advantages.std() + 1e-8)
    return advantages


def mlp_forward(
    net: nn.Sequential, x: torch.Tensor
) -> tuple[torch.Tensor, tuple[torch.Tensor, torch.Tensor]]:
    """Output of a :func:`mlp` and its two hidden activations (kept for :func:`mlp_backward`)."""
    l1, _, l2, _, l3 = net
    h1 = torch.tanh(torch.addmm(l1.bias, x, l1.weight.t()))  # (B, H)
    h2 = torch.tanh(torch.addmm(l2.bias, h1, l2.weight.t()))  # (B, H)
    return torch.addmm(l3.bias, h2, l3.weight.t()), (h1, h2)  # (B, n_out)


def mlp_backward(
    net: nn.Sequential,
    x: torch.Tensor,
    hidden: tuple[torch.Tensor, torch.Tensor],
    d_out: torch.Tensor,
) -> None:
    """Backpropagate dL/d(output) ``d_out`` (B, n_out) through a :func:`mlp`; overwrite each
    ``.grad``."""
    l1, _, l2, _, l3 = net
    h1, h2 = hidden
    d2 = torch.mm(d_out, l3.weight).mul_(1 - h2.square())  # dL/d(pre-activation 2) = (δ W) · tanh'
    d1 = torch.mm(d2, l2.weight).mul_(1 - h1.square())  # (B, H)
    for layer, d, h_in in ((l3, d_out, h2), (l2, d2, h1), (l1, d1, x)):
        torch.mm(d.t(), h_in, out=layer.weight.grad)  # (out, in)
        torch.sum(d, 0, out=layer.bias.grad)


@torch.no_grad()
def ppo_step(
    agent: ActorCritic,
    opt: FlatAdam,
    obs,
    actions,
    old_log_probs,
    advantages,
    returns,
    cfg: PPOConfig,
) -> None:
    """One Adam step on :func:`ppo_loss` for one minibatch, with the gradient written out by hand.

    For B rows, with m_i = 1 where the unclipped term of Eq. 2.12 is the minimum::

        dL/d log π_i = -Â_i m_i r_i / B;  d log π/dμ = z/σ;  d log π/d log σ = z² - 1  (z = (a-μ)/σ)
        dL/dV_i = -2 c_v (R_i - V_i) / B;  dL/d log σ gets -c_H from the entropy bonus.
    """
    adv = _normalised(advantages, cfg)
    mean, actor_hidden = mlp_forward(agent.actor, obs)  # (B, d_a)
    value, critic_hidden = mlp_forward(agent.critic, obs)  # (B, 1)
    inv_std = torch.exp(-agent.log_std)  # (d_a,)
    z = (actions - mean) * inv_std  # (B, d_a)
    log_probs = -(0.5 * z.square() + agent.log_std + LOG_SQRT_2PI).sum(-1)  # (B,)
    ratio = torch.exp(log_probs - old_log_probs)  # (B,)
    unclipped = ratio * adv <= ratio.clamp(1 - cfg.clip_eps, 1 + cfg.clip_eps) * adv  # m_i
    n = obs.shape[0]
    d_log_prob = (adv * ratio * unclipped).mul_(-1.0 / n)  # (B,)
    torch.sum(d_log_prob[:, None] * (z.square() - 1), 0, out=agent.log_std.grad).sub_(
        cfg.entropy_coef
    )
    mlp_backward(agent.actor, obs, actor_hidden, d_log_prob[:, None] * z * inv_std)
    mlp_backward(
        agent.critic, obs, critic_hidden, (value - returns[:, None]).mul_(2 * cfg.value_coef / n)
    )
    opt.step()


def ppo_update(
    agent: ActorCritic, opt: FlatAdam, batch: Batch, cfg: PPOConfig, gen: torch.Generator
) -> dict[str, float]:
    """``cfg.update_epochs`` passes of minibatch Adam steps on ``batch``; returns post-update
    diagnostics."""
    adv, ret = batch.advantages(cfg.gamma, cfg.gae_lambda)  # (N,), (N,)
    d_s, d_a = batch.obs.shape[1], batch.actions.shape[1]
    data = torch.cat(
        [batch.obs, batch.actions, batch.log_probs[:, None], adv[:, None], ret[:, None]], 1
    )
    n, mb = len(batch), cfg.minibatch_size
    for _ in range(cfg.update_epochs):
        shuffled = data[
            torch.randperm(n, generator=gen)
        ]  # one gather per epoch; minibatches are views
        for start in range(0, n, mb):
            rows = shuffled[start : start + mb]  # (B, d_s + d_a + 3)
            ppo_step(
                agent,
                opt,
                rows[:, :d_s],
                rows[:, d_s : d_s + d_a],
                rows[:, -3],
                rows[:, -2],
                rows[:, -1],
                cfg,
            )
    with torch.no_grad():  # diagnostics on the whole batch, once
        log_ratio = (
            gaussian_log_prob(batch.actions, agent.actor(batch.obs), agent.log_std)
            - batch.log_probs
        )
        ratio = log_ratio.exp()
        return {
            "approx_kl": float(((ratio - 1) - log_ratio).mean()),  # k3 estimator of KL(old || new)
            "clip_fraction": float(((ratio - 1).abs() > cfg.clip_eps).float().mean()),
            "value_loss": float((ret - agent.value(batch.obs)).square().mean()),
            "policy_std": float(agent.log_std.exp().mean()),
        }


# ============================================================================ rollout
@dataclasses.dataclass
class Rollout:
    """The environment side of a run between two updates: the env, its current observation, and
    the episode in progress.

    ``ep_return`` and ``ep_length`` accumulate the episode in progress (a finished one goes to
    the run's ``episodes`` table and they restart at 0). The other fields make that episode
    reproducible in another process (see "Exact resume" in the module docstring): how it was
    reset, either ``env.reset(seed=reset_seed)`` or a seedless ``env.reset()`` with
    ``env.unwrapped.np_random`` in the bit-generator state ``reset_rng_state`` just before,
    and ``actions``, the (clipped) actions stepped since, one (d_a,) array each.
    :meth:`state_dict` stores them; :meth:`restore` rebuilds the episode in a new env.

    ``Rollout(env, obs)`` wraps an env that the caller has reset itself (enough for
    :func:`collect`, not for a checkpoint); :meth:`start` resets it with a seed and records it.
    """

    env: Any
    obs: np.ndarray
    ep_return: float = 0.0
    ep_length: int = 0
    reset_seed: int | None = None
    reset_rng_state: dict | None = None
    actions: list[np.ndarray] = dataclasses.field(default_factory=list)

    @classmethod
    def start(cls, env, seed: int) -> Rollout:
        """Reset ``env`` with ``seed`` (and seed its action space) and begin recording."""
        obs, _ = env.reset(seed=int(seed))
        env.action_space.seed(int(seed))
        return cls(env, obs, reset_seed=int(seed))

    def reset(self) -> np.ndarray:
        """Start the next episode with a seedless ``env.reset()``; returns its first observation."""
        self.reset_seed, self.reset_rng_state = None, _np_random_state(self.env)
        self.actions = []
        self.ep_return, self.ep_length = 0.0, 0
        obs, _ = self.env.reset()
        return obs

    def state_dict(self) -> dict[str, Any]:
        """The episode in progress as tensors, numbers and dicts (for a checkpoint)."""
        if self.reset_seed is None and self.reset_rng_state is None:
            raise ValueError(
                "this Rollout does not know how its episode was reset (the env's np_random is "
                "unavailable, or it was made with Rollout(env, obs)); start it with Rollout.start "
                "to checkpoint it"
            )
        d_a = self.env.action_space.shape
        actions = np.stack(self.actions) if self.actions else np.zeros((0, *d_a), np.float32)
        return {
            "obs": torch.from_numpy(np.array(self.obs, copy=True)),
            "ep_return": float(self.ep_return),
            "ep_length": int(self.ep_length),
            "reset_seed": self.reset_seed,
            "reset_rng_state": self.reset_rng_state,
            "actions": torch.from_numpy(np.ascontiguousarray(actions)),
            "action_space_rng_state": self.env.action_space.np_random.bit_generator.state,
        }

    @classmethod
    def restore(cls, env, state: dict[str, Any]) -> Rollout:
        """The episode of ``state`` (:meth:`state_dict`) rebuilt in ``env``, a fresh env of the
        same id.

        Resets ``env`` as the episode was reset, steps it with the recorded actions, and checks
        that this reproduces the stored observation and the episode's return and length exactly;
        if not (the env is not deterministic given its seed and actions, or it is another env), a
        ``RuntimeError`` says so instead of resuming a different run.
        """
        if state["reset_seed"] is not None:
            obs, _ = env.reset(seed=int(state["reset_seed"]))
        else:
            _set_np_random_state(env, state["reset_rng_state"])
            obs, _ = env.reset()
        env.action_space.np_random.bit_generator.state = state["action_space_rng_state"]
        out = cls(
            env, obs, reset_seed=state["reset_seed"], reset_rng_state=state["reset_rng_state"]
        )
        actions = state["actions"].numpy()
        for i, a in enumerate(actions):
            a = a.copy()
            o, r, term, trunc, _ = env.step(a)
            out.actions.append(a)
            out.ep_return += float(r)
            out.ep_length += 1
            out.obs = o
            if term or trunc:
                raise RuntimeError(
                    f"exact resume failed: the replayed episode ended after {i + 1} of the "
                    f"{len(actions)} recorded actions; the environment is not deterministic given "
                    "its reset and actions, or it is not the checkpoint's environment"
                )
        want = state["obs"].numpy()
        same_obs = np.array_equal(np.asarray(out.obs), want)
        if not same_obs or (out.ep_return, out.ep_length) != (
            state["ep_return"],
            state["ep_length"],
        ):
            raise RuntimeError(
                f"exact resume failed: replaying the {len(actions)} recorded actions of the "
                "episode in progress gave "
                + ("another observation" if not same_obs else "the same observation")
                + f", return {out.ep_return!r} and length {out.ep_length} where the checkpoint "
                f"has return {state['ep_return']!r} and length {state['ep_length']}; the "
                "environment is not deterministic given its reset and actions, or it is not the "
                "checkpoint's environment"
            )
        return out


def _np_random_state(env) -> dict | None:
    """The bit-generator state of ``env.unwrapped.np_random`` (the RNG of its resets), or None."""
    try:
        return env.unwrapped.np_random.bit_generator.state
    except AttributeError:
        return None


def _set_np_random_state(env, state: dict) -> None:
    bits = getattr(np.random, state["bit_generator"])()
    bits.state = state
    env.unwrapped.np_random = np.random.Generator(bits)


def collect(
    rollout: Rollout,
    agent: ActorCritic,
    horizon: int,
    gen: torch.Generator,
    episodes: dict,
    step0: int,
) -> Batch:
    """Run the Gaussian policy for ``horizon`` steps, continuing the episode of ``rollout``.

    Finished episodes are appended to ``episodes`` (end step, return, length) and the next one
    starts with a seedless reset (:meth:`Rollout.reset`). Actions are clipped to the action
    bounds for the environment (and recorded so, in ``rollout.actions``) but stored unclipped in
    the batch (their log-density is what the ratio needs). Returns the labelled batch.
    """
    env = rollout.env
    d_s, d_a = env.observation_space.shape[0], env.action_space.shape[0]
    low, high = env.action_space.low, env.action_space.high
    obs = np.empty((horizon, d_s), np.float32)
    next_obs = np.empty((horizon, d_s), np.float32)
    actions = np.empty((horizon, d_a), np.float32)
    rewards = np.empty(horizon, np.float32)
    terminated, ends = np.zeros(horizon, bool), np.zeros(horizon, bool)
    with torch.no_grad():
        noise = (
            torch.randn((horizon, d_a), generator=gen) * agent.log_std.exp()
        ).numpy()  # (T, d_a)
    for t in range(horizon):
        obs[t] = rollout.obs
        with torch.no_grad():
            mean = mlp_forward(agent.actor, torch.from_numpy(obs[t : t + 1]))[0][0].numpy()
        actions[t] = mean + noise[t]  # (d_a,)
        sent = np.clip(actions[t], low, high)
        rollout.actions.append(sent)
        o, r, term, trunc, _ = env.step(sent)
        rewards[t], next_obs[t], terminated[t], ends[t] = r, o, term, term or trunc
        rollout.ep_return += float(r)
        rollout.ep_length += 1
        if term or trunc:
            episodes["end_step"].append(step0 + t + 1)
            episodes["return"].append(rollout.ep_return)
            episodes["length"].append(rollout.ep_length)
            o = rollout.reset()
        rollout.obs = o
    ends[-1] = True  # the horizon cuts the current segment; GAE bootstraps from V(s_T)
    return label_batch(agent, obs, actions, rewards, next_obs, terminated, ends)


# ============================================================================ training
CURVE_COLUMNS = (
    "update",
    "env_steps",
    "episodes",
    "mean_return",
    "wall_time_s",
    "simulated_steps",
    "approx_kl",
    "clip_fraction",
    "value_loss",
    "policy_std",
)
"""The per-update learning curve of a run (one row per update)."""

CHECKPOINT_FORMAT = "thesis-rl-ppo-checkpoint-2"
"""Marks a checkpoint that resumes exactly (one with a :class:`Rollout`); older ones lack it."""


@dataclasses.dataclass
class PPOResult:
    """Per-update learning curve, per-episode returns, the trained agent, and how the run went.

    ``resumed_at``: the updates after which the run was resumed from a checkpoint (empty if it
    ran in one go); ``exact_resume``: whether every resume was exact (false only for a run
    resumed from a checkpoint written before exact resume).
    """

    config: PPOConfig
    seed: int
    curve: dict[str, np.ndarray]  # one row per update: env_steps, episodes, mean_return, ...
    episodes: dict[str, np.ndarray]  # one row per finished episode: end_step, return, length
    agent: ActorCritic
    wall_time_s: float
    resumed_at: list[int] = dataclasses.field(default_factory=list)
    exact_resume: bool = True


ExtraTransitions = Callable[[ActorCritic, Batch, np.random.Generator], "Batch | None"]


class Runner:
    """One PPO run, one update at a time: :meth:`collect` a horizon, then :meth:`update` on it.

    Builds the environment (``gymnasium.make(cfg.env_id)``, or ``env_fn()``), seeds every RNG
    from ``seed``, and creates the agent and its :class:`FlatAdam`; :func:`train` is a loop of
    ``runner.update(runner.collect())`` with a progress bar, checkpoints and the run file. The
    state between two updates is :meth:`state_dict` (a checkpoint) and :meth:`load_state_dict`
    continues from one exactly (module docstring, "Exact resume").

    ``extra_transitions(agent, real_batch, rng)`` (the Dyna seam) is called by :meth:`update`
    on each real batch; the batch it returns, if any, joins the update. A hook with state (e.g.
    :class:`thesis_rl.rl.dyna_ppo.DynaHook`) resumes exactly if it has ``state_dict()`` and
    ``load_state_dict(state)``; its state is saved inside the runner's.

    Attributes: ``agent``, ``opt``, ``gen`` (torch, the policy noise and minibatch order),
    ``rng`` (NumPy, passed to the hook), ``rollout`` (:class:`Rollout`), ``curve`` and
    ``episodes`` (lists so far), ``updates`` and ``steps`` done, ``resumed_at``.
    """

    def __init__(
        self,
        cfg: PPOConfig,
        seed: int = 0,
        *,
        env_fn: Callable[[], object] | None = None,
        extra_transitions: ExtraTransitions | None = None,
    ):
        from thesis_rl.core.seeding import seed_everything

        torch.set_num_threads(1)  # single-threaded torch for repeatability
        env = make_env(cfg.env_id) if env_fn is None else check_env(env_fn(), cfg.env_id)
        self.cfg, self.seed, self.extra_transitions = cfg, seed, extra_transitions
        self.rng = seed_everything(seed)
        self.gen = torch.Generator().manual_seed(seed)
        self.agent = ActorCritic(
            env.observation_space.shape[0],
            env.action_space.shape[0],
            cfg.hidden_size,
            cfg.init_log_std,
        )
        self.opt = FlatAdam(
            self.agent.parameters(),
            cfg.learning_rate,
            cfg.adam_eps,
            max_grad_norm=cfg.max_grad_norm,
        )
        self.curve: dict[str, list] = {k: [] for k in CURVE_COLUMNS}
        self.episodes: dict[str, list] = {"end_step": [], "return": [], "length": []}
        self.updates, self.steps = 0, 0
        self.resumed_at: list[int] = []
        self.exact_resume = True
        self.rollout = Rollout.start(env, seed)
        self._episodes_before: int | None = None  # set by collect(), consumed by update()
        self._t0 = time.perf_counter()

    @property
    def n_updates(self) -> int:
        """Updates of the whole run: ``cfg.total_steps // cfg.horizon``."""
        return self.cfg.total_steps // self.cfg.horizon

    @property
    def done(self) -> bool:
        return self.updates >= self.n_updates

    @property
    def wall_time_s(self) -> float:
        """Seconds of training so far, the killed processes' included."""
        return time.perf_counter() - self._t0

    def collect(self) -> Batch:
        """One horizon of real experience from the current policy (Algorithm 1 l. 6-10)."""
        if self._episodes_before is not None:
            raise RuntimeError("collect() was called twice; update() on the first batch first")
        self._episodes_before = len(self.episodes["return"])
        batch = collect(
            self.rollout, self.agent, self.cfg.horizon, self.gen, self.episodes, self.steps
        )
        self.steps += self.cfg.horizon
        return batch

    def update(self, batch: Batch) -> dict[str, Any]:
        """One PPO update on ``batch`` (the last :meth:`collect`'s) and the hook's transitions.

        Appends the update's row to ``curve`` and returns it. ``simulated_steps`` counts the
        rows of the update's batch flagged ``simulated``.
        """
        if self._episodes_before is None:
            raise RuntimeError("update() needs the batch of a collect() first")
        if self.extra_transitions is not None:
            extra = self.extra_transitions(self.agent, batch, self.rng)
            if extra is not None and len(extra):
                batch = concat_batches(batch, extra)
        stats = ppo_update(self.agent, self.opt, batch, self.cfg, self.gen)
        new = self.episodes["return"][self._episodes_before :]
        self._episodes_before = None
        self.updates += 1
        row = {
            "update": self.updates,
            "env_steps": self.steps,
            "episodes": len(self.episodes["return"]),
            "mean_return": float(np.mean(new)) if new else float("nan"),
            "wall_time_s": self.wall_time_s,
            "simulated_steps": int(batch.simulated.sum()),
            **stats,
        }
        for k, v in row.items():
            self.curve[k].append(v)
        return row

    def close(self) -> None:
        self.rollout.env.close()

    def result(self) -> PPOResult:
        return PPOResult(
            self.cfg,
            self.seed,
            {k: np.asarray(v) for k, v in self.curve.items()},
            {k: np.asarray(v) for k, v in self.episodes.items()},
            self.agent,
            self.wall_time_s,
            list(self.resumed_at),
            self.exact_resume,
        )

    # ---------------------------------------------------------------- checkpoints
    def state_dict(self) -> dict[str, Any]:
        """Everything the next update depends on, as tensors, numbers, strings and containers.

        Networks and optimiser, every RNG (the torch generator, the NumPy generator, the global
        torch, NumPy and Python RNGs), the episode in progress (:meth:`Rollout.state_dict`), the
        curve and episodes so far with their counters, and the hook's state.
        """
        if self._episodes_before is not None:
            raise RuntimeError("a checkpoint is taken between updates, not after a collect()")
        hook = self.extra_transitions
        py_version, py_state, py_gauss = random.getstate()
        np_global = np.random.get_state(legacy=False)
        return {
            "format": CHECKPOINT_FORMAT,
            "config": dataclasses.asdict(self.cfg),
            "seed": self.seed,
            "agent": self.agent.state_dict(),
            "opt": self.opt.state_dict(),
            "gen": self.gen.get_state(),
            "rng": self.rng.bit_generator.state,
            "torch_rng": torch.get_rng_state(),
            "python_rng": [py_version, list(py_state), py_gauss],
            "numpy_global_rng": {
                **np_global,
                "state": {**np_global["state"], "key": np_global["state"]["key"].tolist()},
            },
            "curve": self.curve,
            "episodes": self.episodes,
            "update": self.updates,
            "steps": self.steps,
            "elapsed": self.wall_time_s,
            "rollout": self.rollout.state_dict(),
            "resumed_at": list(self.resumed_at),
            "exact_resume": self.exact_resume,
            "hook": hook.state_dict() if hasattr(hook, "state_dict") else None,
        }

    def load_state_dict(self, state: dict[str, Any], source: str | Path = "checkpoint") -> None:
        """Continue from ``state`` (:meth:`state_dict`), exactly; ``source`` names it in errors.

        The config may differ in ``total_steps`` only (a run may be extended); the seed must be
        the same. The episode in progress is replayed (:meth:`Rollout.restore`). A checkpoint
        written before exact resume (no episode in it) continues with a fresh, seeded reset, as
        those runs did, and the run is marked ``exact_resume = False``.
        """
        cfg = self.cfg
        same = {**state["config"], "total_steps": cfg.total_steps} == dataclasses.asdict(cfg)
        if not same or state["seed"] != self.seed:
            raise ValueError(
                f"{source}: checkpoint is for another config or seed; delete it or pass another "
                "path"
            )
        hook = self.extra_transitions
        if hasattr(hook, "load_state_dict"):
            if state.get("hook") is None:
                raise ValueError(
                    f"{source}: checkpoint has no state of the extra_transitions hook (it was "
                    "written by a run without one); delete it or pass another path"
                )
            hook.load_state_dict(state["hook"])
        self.agent.load_state_dict(state["agent"])
        self.opt.load_state_dict(state["opt"])
        self.gen.set_state(state["gen"])
        self.rng.bit_generator.state = state["rng"]
        self.curve, self.episodes = state["curve"], state["episodes"]
        self.updates, self.steps = int(state["update"]), int(state["steps"])
        self.resumed_at = [*state.get("resumed_at", []), self.updates]
        env = self.rollout.env
        if state.get("format") == CHECKPOINT_FORMAT:
            self.rollout = Rollout.restore(env, state["rollout"])
            self.exact_resume = bool(state["exact_resume"])
            # the global RNGs last: nothing above may draw from them after they are set
            torch.set_rng_state(state["torch_rng"])
            np_global = state["numpy_global_rng"]
            key = np.asarray(np_global["state"]["key"], dtype=np.uint32)
            np.random.set_state({**np_global, "state": {**np_global["state"], "key": key}})
            version, py_state, gauss = state["python_rng"]
            random.setstate((version, tuple(py_state), gauss))
        else:  # before exact resume: a fresh episode, seeded by the update
            self.rollout = Rollout.start(env, self.seed + 7919 * self.updates)
            self.exact_resume = False
        self._t0 = time.perf_counter() - float(state["elapsed"])


def train(
    cfg: PPOConfig,
    seed: int = 0,
    *,
    extra_transitions: ExtraTransitions | None = None,
    run_path: str | Path | None = None,
    checkpoint_path: str | Path | None = None,
    progress: bool | None = None,
    scale: str | None = None,
    env_fn: Callable[[], object] | None = None,
) -> PPOResult:
    """Train PPO on ``cfg.env_id`` for ``cfg.total_steps`` environment steps (a :class:`Runner`
    loop).

    ``env_fn`` (optional): a function of no arguments that builds the environment instead of
    ``gymnasium.make(cfg.env_id)`` (e.g. CarRacing seen through frozen latent codes,
    :func:`thesis_rl.representation.latent.make_latent_env`); ``cfg.env_id`` then only names it.

    ``extra_transitions(agent, real_batch, rng)`` (optional, the Dyna seam) may return a
    :class:`Batch` of simulated transitions to add to each update. ``run_path`` writes the
    curve with :func:`thesis_rl.core.results.save_run`; its meta has ``resumed_at`` (the updates
    after which the run was resumed, [] if none) and ``exact_resume``. ``checkpoint_path`` saves
    every ``cfg.checkpoint_every`` updates (and after the last) and resumes from an existing
    checkpoint, exactly: a resumed run gives the numbers of an uninterrupted one (all but the
    wall-clock times). ``progress``: a tqdm bar (default: only on a terminal and not at smoke
    scale). Single-threaded torch for repeatability.
    """
    from tqdm import tqdm

    from thesis_rl.core.results import load_checkpoint, save_checkpoint, save_run
    from thesis_rl.core.scale import get_scale

    scale = get_scale(scale)
    runner = Runner(cfg, seed, env_fn=env_fn, extra_transitions=extra_transitions)
    ckpt = load_checkpoint(checkpoint_path) if checkpoint_path else None
    if ckpt is not None:
        runner.load_state_dict(ckpt, source=checkpoint_path)
    show = progress if progress is not None else (sys.stderr.isatty() and scale != "smoke")
    bar = tqdm(
        total=runner.n_updates * cfg.horizon,
        initial=runner.steps,
        disable=not show,
        unit="step",
        desc=cfg.env_id,
    )
    while not runner.done:
        row = runner.update(runner.collect())
        bar.update(cfg.horizon)
        bar.set_postfix(ret=f"{row['mean_return']:.1f}")
        if checkpoint_path and (
            runner.updates % cfg.checkpoint_every == 0 or runner.updates == runner.n_updates
        ):
            save_checkpoint(checkpoint_path, runner.state_dict())
    bar.close()
    runner.close()
    result = runner.result()
    if run_path is not None:
        save_run(
            run_path,
            result.curve,
            config=cfg,
            seed=seed,
            scale=scale,
            wall_time_s=result.wall_time_s,
            extra={
                "episodes": result.episodes,
                "resumed_at": result.resumed_at,
                "exact_resume": result.exact_resume,
            },
        )
    return result


def final_return(episodes: dict[str, np.ndarray], last: int = 10) -> float:
    """Mean return of the last ``last`` finished episodes (the 'final return' of a run)."""
    r = np.asarray(episodes["return"], dtype=float)
    if r.size == 0:
        raise ValueError("no finished episode: train longer than one episode to get a final return")
    return float(r[-last:].mean())


def returns_per_window(
    episodes: dict[str, np.ndarray], window: int, total_steps: int
) -> np.ndarray:
    """Mean return of the episodes ending in each consecutive window of ``window`` env steps.

    Puts runs that log per episode (e.g. SB3's Monitor) and ours on one grid; NaN where no
    episode ended in a window. Window k covers env steps (k·window, (k+1)·window].
    """
    if window < 1 or total_steps < window:
        raise ValueError(
            f"need 1 <= window <= total_steps, got window={window}, total_steps={total_steps}"
        )
    end = np.asarray(episodes["end_step"], dtype=np.int64)
    ret = np.asarray(episodes["return"], dtype=float)
    k = (end - 1) // window  # (E,) window index of each episode's last step
    n = total_steps // window
    keep = k < n
    sums = np.bincount(k[keep], weights=ret[keep], minlength=n)
    counts = np.bincount(k[keep], minlength=n)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(counts > 0, sums / np.maximum(counts, 1), np.nan)


def random_policy_returns(
    env_id: str, seeds: tuple[int, ...] = (0,), episodes: int = 10
) -> np.ndarray:
    """Returns of ``episodes`` episodes per seed of the uniformly random policy: the floor a
    learner must beat."""
    env = make_env(env_id)
    out = []
    for seed in seeds:
        env.reset(seed=seed)
        env.action_space.seed(seed)
        for _ in range(episodes):
            env.reset()
            total, done = 0.0, False
            while not done:
                _, r, term, trunc, _ = env.step(env.action_space.sample())
                total, done = total + float(r), term or trunc
            out.append(total)
    env.close()
    return np.asarray(out)
