"""PPO's pieces (§2.1.7, Table 3.2): the config, the networks, Eq. 2.12 and GAE, the batch
and the update step. The package docstring (:mod:`thesis_rl.rl.ppo`) tells the whole story."""

from __future__ import annotations

import dataclasses
import difflib
import math

import numpy as np
import torch
from torch import nn

from thesis_rl.core.optim import FlatAdam
from thesis_rl.core.validation import check_field_types

LOG_SQRT_2PI = 0.5 * math.log(2 * math.pi)
POLICIES = ("gaussian", "beta")
"""The action distributions of :attr:`PPOConfig.policy`."""
BETA_EPS = 1e-6
"""A Beta sample is kept within [ε, 1 - ε], so that its log-density stays finite."""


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
    policy: str = "gaussian"
    """The action distribution: 'gaussian', N(μ(s), diag σ²) with a state-independent σ (§3.3.1),
    its sample clipped to the action bounds; or 'beta', a Beta(α(s), β(s)) per action dimension
    on [0, 1] (α, β = softplus + 1, so unimodal) mapped linearly onto the bounds, as public
    CarRacing PPO implementations do (ours: another reading of Table 4.1, which does not say)."""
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
        if self.policy not in POLICIES:
            raise ValueError(f"PPOConfig.policy must be one of {POLICIES}, got {self.policy!r}")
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
    network V(s).

    With ``policy="beta"`` the actor gives the pre-activations of α(s) and β(s) instead,
    (B, 2 d_a), and there is no ``log_std`` (it is None)."""

    def __init__(
        self,
        obs_dim: int,
        act_dim: int,
        hidden: int,
        init_log_std: float = 0.0,
        policy: str = "gaussian",
    ):
        super().__init__()
        if policy not in POLICIES:
            raise ValueError(f"policy must be one of {POLICIES}, got {policy!r}")
        self.policy = policy
        n_out = act_dim if policy == "gaussian" else 2 * act_dim
        self.actor = mlp(obs_dim, hidden, n_out, out_gain=0.01)  # small output: μ ≈ 0, α ≈ β
        self.critic = mlp(obs_dim, hidden, 1, out_gain=1.0)
        self.log_std = (
            nn.Parameter(torch.full((act_dim,), float(init_log_std)))
            if policy == "gaussian"
            else None
        )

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


def beta_parameters(out: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """α, β of the Beta policy from the actor's output (B, 2 d_a): softplus + 1 of each half."""
    ab = nn.functional.softplus(out) + 1.0
    d_a = out.shape[-1] // 2
    return ab[..., :d_a], ab[..., d_a:]


def beta_log_prob(actions: torch.Tensor, alpha: torch.Tensor, beta: torch.Tensor) -> torch.Tensor:
    """log Beta(x; α, β) summed over action dimensions: (B, d_a) each -> (B,)."""
    x = actions.clamp(BETA_EPS, 1 - BETA_EPS)
    log_norm = torch.lgamma(alpha) + torch.lgamma(beta) - torch.lgamma(alpha + beta)
    return ((alpha - 1) * torch.log(x) + (beta - 1) * torch.log1p(-x) - log_norm).sum(-1)


def sample_beta(alpha: torch.Tensor, beta: torch.Tensor, gen: torch.Generator) -> torch.Tensor:
    """A Beta(α, β) draw of the same shape, from ``gen`` (as the first coordinate of a
    Dirichlet(α, β) draw), kept within [ε, 1 - ε] (:data:`BETA_EPS`)."""
    pair = torch._sample_dirichlet(torch.stack([alpha, beta], -1), generator=gen)
    return pair[..., 0].clamp(BETA_EPS, 1 - BETA_EPS)


def policy_log_prob(agent: ActorCritic, obs: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
    """log π(a|s) of ``agent``'s policy, Gaussian or Beta: (B, d_s), (B, d_a) -> (B,). A Beta
    policy's actions are its samples on [0, 1], before they are mapped onto the bounds."""
    if agent.policy == "beta":
        return beta_log_prob(actions, *beta_parameters(agent.actor(obs)))
    return gaussian_log_prob(actions, agent.actor(obs), agent.log_std)


def policy_entropy(agent: ActorCritic, obs: torch.Tensor) -> torch.Tensor:
    """The policy's entropy, summed over action dimensions: the Gaussian's (state-independent),
    or the Beta's averaged over the rows of ``obs``."""
    if agent.policy == "beta":
        dist = torch.distributions.Beta(*beta_parameters(agent.actor(obs)))
        return dist.entropy().sum(-1).mean()
    return gaussian_entropy(agent.log_std)


@torch.no_grad()
def policy_std(agent: ActorCritic, obs: torch.Tensor) -> float:
    """The policy's mean standard deviation: the Gaussian's σ, or the Beta's on [0, 1] averaged
    over the rows of ``obs``."""
    if agent.policy == "beta":
        a, b = beta_parameters(agent.actor(obs))
        return float((a * b / ((a + b).square() * (a + b + 1))).sqrt().mean())
    return float(agent.log_std.exp().mean())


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
        log_probs=policy_log_prob(agent, obs, actions),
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
    log_probs = policy_log_prob(agent, obs, actions)  # (B,)
    ratio = torch.exp(log_probs - old_log_probs)  # r_t(θ), (B,)
    policy_loss = -clip_objective(ratio, advantages, cfg.clip_eps).mean()
    value_loss = (returns - agent.value(obs)).square().mean()
    loss = policy_loss + cfg.value_coef * value_loss
    return loss - cfg.entropy_coef * policy_entropy(agent, obs) if cfg.entropy_coef else loss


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

    A Beta policy's step takes :func:`ppo_loss`'s gradient by autograd.
    """
    if agent.policy == "beta":
        opt.zero_grad()
        with torch.enable_grad():
            ppo_loss(agent, obs, actions, old_log_probs, advantages, returns, cfg).backward()
        opt.step()
        return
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
    data, ret = update_rows(batch, cfg)
    d_s, d_a = batch.obs.shape[1], batch.actions.shape[1]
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
    return update_diagnostics(agent, batch, ret, cfg)


def update_rows(batch: Batch, cfg: PPOConfig) -> tuple[torch.Tensor, torch.Tensor]:
    """The rows an update shuffles, (N, d_s + d_a + 3): s, a, log π_old, Â, V-target; and the
    V-targets (N,)."""
    adv, ret = batch.advantages(cfg.gamma, cfg.gae_lambda)  # (N,), (N,)
    data = torch.cat(
        [batch.obs, batch.actions, batch.log_probs[:, None], adv[:, None], ret[:, None]], 1
    )
    return data, ret


@torch.no_grad()
def update_diagnostics(
    agent: ActorCritic, batch: Batch, ret: torch.Tensor, cfg: PPOConfig
) -> dict[str, float]:
    """After an update, on its whole batch: approximate KL, clip fraction, value loss, mean σ,
    and the scale of the inputs the policy saw (the root mean square and the largest magnitude
    of the batch's observations), which sets how far one gradient step moves the policy."""
    log_ratio = policy_log_prob(agent, batch.obs, batch.actions) - batch.log_probs
    ratio = log_ratio.exp()
    return {
        "approx_kl": float(((ratio - 1) - log_ratio).mean()),  # k3 estimator of KL(old || new)
        "clip_fraction": float(((ratio - 1).abs() > cfg.clip_eps).float().mean()),
        "value_loss": float((ret - agent.value(batch.obs)).square().mean()),
        "policy_std": policy_std(agent, batch.obs),
        "obs_rms": float(batch.obs.square().mean().sqrt()),
        "obs_max": float(batch.obs.abs().max()),
    }
