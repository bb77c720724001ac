"""Learned environment models for Dyna-PPO: the MC-dropout VAE transition model, the reward and
termination models, and the gates that accept or reject a simulated transition (thesis
§3.2.2-§3.2.4, Figs 3.1 and 3.7, Algorithm 1 lines 11 and 18-25).

State-transition model (§3.2.3). "An Encoder-Decoder architecture, in particular, a Variational
Autoencoder": the encoder maps (s, a) to the mean μ and standard deviation σ of a Gaussian over a
code z ∈ R^{d_s} (one (μ, σ) per state dimension), z = μ + σ ε (reparameterisation), and the decoder
predicts the *next state* from z. The decoder has dropout (p = 0.5, Table 3.2) that stays on at
inference (Fig. 3.1), so I = 20 passes (Table 3.2) give a mean prediction ŝ_{t+1} (Alg. 1 l. 21)
and a per-dimension spread: MC-dropout (Gal & Ghahramani 2016). The loss is the squared prediction
error plus ``KL(q(z|s, a) || N(0, I))`` (§3.3.1).

Choices the thesis leaves open, ours (each is a field of :class:`ModelConfig`):

- inputs and targets are standardised with running statistics of all real data seen so far
  (networks train badly on raw MuJoCo scales; running, not per-epoch, statistics keep the meaning of
  a warm-started network's inputs stable from epoch to epoch);
- the decoder predicts s' (the thesis) or Δs = s' - s (PETS, MBPO), ``target`` =
  ``"next_state"`` or ``"delta"``: a reading the chapter measures;
- at inference z = μ (``z_at_inference="mean"``), so the MC spread is the dropout (epistemic) part
  that §3.2.2 is about, not the code's sampling noise; ``"sample"`` draws z for every pass;
- one hidden layer of 100 units (Table 3.2 "hidden size") in the encoder and two in the decoder,
  each decoder layer followed by dropout, as Gal & Ghahramani's "dropout before every weight layer".

MC-dropout is batched: B inputs and I passes are one (I·B)-row forward pass with explicit Bernoulli
masks (:func:`TransitionVAE.decode` takes them), so the batched result equals I separate passes with
the same masks (tested).

Reward and termination models (§3.2.3): plain feed-forward ReLU networks of 4 and 2 layers. Their
input is the transition (s, a, ŝ') -- §3.2.3, "given the simulated state transition, the reward
model predicts a reward based on the transition" -- rather than Alg. 1 l. 22's r(s_t, a_t);
``reward_inputs="state_action"`` gives the pseudo-code's reading.

References: Kingma & Welling 2013 (VAE); Gal & Ghahramani 2016 (MC-dropout); Chua et al. 2018
(PETS); Janner et al. 2019 (MBPO).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np
import torch
from torch import nn
from torch.nn import functional as F

from thesis_rl.core.validation import check_field_types

TARGETS = ("next_state", "delta")
Z_MODES = ("mean", "sample")
REWARD_INPUTS = ("transition", "state_action")


# ============================================================================ configuration
@dataclasses.dataclass(frozen=True)
class ModelConfig:
    """Hyperparameters of the three models; Table 3.2 where the thesis gives a value, else ours."""

    hidden_size: int = 100
    """Hidden width of every model (Table 3.2 "hidden size ... same for all models")."""
    dropout_rate: float = 0.5
    """Dropout p of the decoder, on at training and inference (Table 3.2, §3.2.2)."""
    mc_iterations: int = 20
    """I, the number of stochastic passes per prediction (Table 3.2; Alg. 1 l. 18)."""
    minibatch_size: int = 128
    """Minibatch size for model training (Table 3.2)."""
    learning_rate: float = 1e-3
    """Adam learning rate of the three models (ours: the thesis gives only the policy's)."""
    fit_passes: int = 5
    """Passes over the epoch's real data per model fit (ours)."""
    kl_weight: float = 1.0
    """Weight of ``KL(q(z|s,a) || N(0, I))`` in the transition loss (§3.3.1 adds it unweighted)."""
    target: str = "next_state"
    """What the decoder predicts: "next_state" (§3.2.3) or "delta" (Δs, PETS/MBPO)."""
    z_at_inference: str = "mean"
    """The code used at inference: the posterior "mean" (ours) or a "sample" per pass."""
    reward_inputs: str = "transition"
    """Reward/termination inputs: "transition" (s, a, s') as §3.2.3, or "state_action".

    "state_action" is as Alg. 1 l. 22.
    """
    ensemble_size: int = 5
    """Members of the ensemble-disagreement model (beyond the thesis; PETS/MBPO use 5-7)."""
    replay_size: int = 0
    """Real transitions the models are fitted on: 0 = the epoch's own (Algorithm 1 l. 13 as we
    first read it); N = the most recent N collected so far (§3.2.4 speaks of stored data). The
    fit's cost does not grow with N: it takes ``fit_passes`` passes' worth of minibatch steps
    over the epoch's amount of data, each minibatch drawn from the whole window."""
    early_stopping: bool = False
    """Hold out 10 % of the window and stop fitting after the first pass whose held-out
    transition loss does not improve (``fit_passes`` is then the most passes; ours)."""

    def __post_init__(self) -> None:
        check_field_types(self)  # a wrong type is a ValueError naming the field
        for name in (
            "hidden_size",
            "mc_iterations",
            "minibatch_size",
            "fit_passes",
            "ensemble_size",
        ):
            v = getattr(self, name)
            if v < 1:
                raise ValueError(f"ModelConfig.{name} must be a positive integer (>= 1), got {v!r}")
        if not 0.0 <= self.dropout_rate < 1.0:
            raise ValueError(
                f"ModelConfig.dropout_rate must lie in [0, 1), got {self.dropout_rate!r}"
            )
        if not self.learning_rate > 0:
            raise ValueError(f"ModelConfig.learning_rate must be > 0, got {self.learning_rate!r}")
        if not self.kl_weight >= 0:
            raise ValueError(f"ModelConfig.kl_weight must be >= 0, got {self.kl_weight!r}")
        if self.replay_size < 0:
            raise ValueError(f"ModelConfig.replay_size must be >= 0, got {self.replay_size!r}")
        for name, allowed in (
            ("target", TARGETS),
            ("z_at_inference", Z_MODES),
            ("reward_inputs", REWARD_INPUTS),
        ):
            if getattr(self, name) not in allowed:
                raise ValueError(
                    f"ModelConfig.{name} must be one of {allowed}, got {getattr(self, name)!r}"
                )


# ============================================================================ normalisation
class RunningNorm:
    """Mean and standard deviation of all rows seen so far (Chan et al.'s parallel update)."""

    def __init__(self, dim: int):
        self.n, self.mean, self.m2 = 0, np.zeros(dim), np.zeros(dim)

    def update(self, x: np.ndarray) -> None:
        x = np.asarray(x, dtype=np.float64).reshape(-1, self.mean.shape[0])
        n_b, mean_b = x.shape[0], x.mean(0)
        delta, n = mean_b - self.mean, self.n + n_b
        self.m2 += ((x - mean_b) ** 2).sum(0) + delta**2 * self.n * n_b / max(n, 1)
        self.mean += delta * n_b / max(n, 1)
        self.n = n

    @property
    def std(self) -> np.ndarray:
        return np.sqrt(self.m2 / max(self.n, 1)) + 1e-6

    def torch(self) -> tuple[torch.Tensor, torch.Tensor]:
        return torch.as_tensor(self.mean, dtype=torch.float32), torch.as_tensor(
            self.std, dtype=torch.float32
        )


# ============================================================================ networks
def relu_mlp(n_in: int, hidden: int, n_out: int, layers: int) -> nn.Sequential:
    """``layers`` Linear layers with ReLU between them (§3.2.3: reward 4 layers, termination 2)."""
    sizes = [n_in] + [hidden] * (layers - 1) + [n_out]
    mods: list[nn.Module] = []
    for i in range(layers):
        mods.append(nn.Linear(sizes[i], sizes[i + 1]))
        if i < layers - 1:
            mods.append(nn.ReLU())
    return nn.Sequential(*mods)


class TransitionVAE(nn.Module):
    """``q(z | s, a) = N(μ, diag σ²)``, z ∈ R^{d_s}; decoder z -> s' (or Δs) with dropout.

    Figs 3.1 and 3.7.
    """

    def __init__(self, obs_dim: int, act_dim: int, hidden: int, dropout_rate: float):
        super().__init__()
        self.obs_dim, self.dropout_rate = obs_dim, dropout_rate
        self.enc = nn.Linear(obs_dim + act_dim, hidden)
        self.enc_mu = nn.Linear(hidden, obs_dim)
        self.enc_log_sigma = nn.Linear(hidden, obs_dim)
        self.dec1 = nn.Linear(obs_dim, hidden)
        self.dec2 = nn.Linear(hidden, hidden)
        self.dec_out = nn.Linear(hidden, obs_dim)

    def encode(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        h = F.relu(self.enc(x))  # (B, H)
        return self.enc_mu(h), self.enc_log_sigma(h).clamp(-8.0, 4.0)  # (B, d_s) each

    def masks(
        self, n: int, generator: torch.Generator | None = None
    ) -> tuple[torch.Tensor, torch.Tensor] | None:
        """Inverted-dropout masks for the two decoder layers, (n, H) each: 0 or 1/(1-p)."""
        if self.dropout_rate == 0.0:
            return None
        keep = 1.0 - self.dropout_rate
        h = self.dec1.out_features
        draw = torch.rand((2, n, h), generator=generator) < keep
        return draw[0].float() / keep, draw[1].float() / keep

    def decode(
        self, z: torch.Tensor, masks: tuple[torch.Tensor, torch.Tensor] | None
    ) -> torch.Tensor:
        """Decoder pass with explicit dropout masks (``None``: no dropout); (N, d_s) -> (N, d_s)."""
        h = F.relu(self.dec1(z))
        if masks is not None:
            h = h * masks[0]
        h = F.relu(self.dec2(h))
        if masks is not None:
            h = h * masks[1]
        return self.dec_out(h)

    def loss(
        self,
        x: torch.Tensor,
        target: torch.Tensor,
        kl_weight: float,
        generator: torch.Generator | None = None,
    ) -> torch.Tensor:
        """Row-mean squared prediction error + KL (§3.3.1): one fresh dropout mask per row."""
        mu, log_sigma = self.encode(x)
        z = mu + log_sigma.exp() * torch.randn(mu.shape, generator=generator)
        pred = self.decode(z, self.masks(x.shape[0], generator))
        kl = 0.5 * (mu.square() + (2 * log_sigma).exp() - 1.0 - 2 * log_sigma).sum(
            -1
        )  # KL(q || N(0, I)), (B,)
        return (pred - target).square().sum(-1).mean() + kl_weight * kl.mean()

    @torch.no_grad()
    def mc_predict(
        self,
        x: torch.Tensor,
        iterations: int,
        z_mode: str = "mean",
        generator: torch.Generator | None = None,
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """MC-dropout: I passes as one (I·B)-row forward; mean and std over them, (B, d_s) each."""
        b = x.shape[0]
        mu, log_sigma = self.encode(
            x
        )  # (B, d_s): the encoder has no dropout, so one pass serves all I
        z = mu.repeat(iterations, 1)  # (I·B, d_s), pass i holds rows i·B .. i·B + B - 1
        if z_mode == "sample":
            z = z + log_sigma.exp().repeat(iterations, 1) * torch.randn(
                z.shape, generator=generator
            )
        out = self.decode(z, self.masks(iterations * b, generator)).view(
            iterations, b, -1
        )  # (I, B, d_s)
        return out.mean(0), out.std(0, unbiased=False)


# ============================================================================ the models together
@dataclasses.dataclass
class FitData:
    """One fit's training data (:meth:`EnvModel.fit_data`): normalised inputs ``x`` (n, d_s +
    d_a) and ``xr`` (the reward models'), targets ``y``, ``r``, ``done``; the trained ``rows``
    and the ``held``-out ones (or None), each member's resample ``boot``; ``new_rows``, the
    epoch's own rows; ``mb``, the minibatch size; ``steps_per_pass``."""

    x: torch.Tensor
    xr: torch.Tensor
    y: torch.Tensor
    r: torch.Tensor
    done: torch.Tensor
    rows: torch.Tensor
    held: torch.Tensor | None
    boot: list[torch.Tensor]
    new_rows: int
    mb: int
    steps_per_pass: int


class EnvModel:
    """The three models of §3.2.3 on one environment, with normalisation and fitting.

    ``ensemble`` > 1 keeps that many transition models without dropout at inference, each fitted
    on a bootstrap resample of the data; their disagreement replaces the MC-dropout spread.
    """

    def __init__(self, obs_dim: int, act_dim: int, cfg: ModelConfig, seed: int, ensemble: int = 1):
        self.cfg, self.obs_dim, self.act_dim = cfg, obs_dim, act_dim
        self.gen = torch.Generator().manual_seed(10_007 + seed)
        self.rng = np.random.default_rng(20_011 + seed)
        torch.manual_seed(30_011 + seed)  # initial weights, reproducibly
        self.transitions = [
            TransitionVAE(obs_dim, act_dim, cfg.hidden_size, cfg.dropout_rate)
            for _ in range(ensemble)
        ]
        r_in = 2 * obs_dim + act_dim if cfg.reward_inputs == "transition" else obs_dim + act_dim
        self.reward = relu_mlp(r_in, cfg.hidden_size, 1, layers=4)
        self.termination = relu_mlp(r_in, cfg.hidden_size, 1, layers=2)
        params = [
            p for m in (*self.transitions, self.reward, self.termination) for p in m.parameters()
        ]
        # one flat Adam for the three models (the same optimiser as PPO's: few whole-buffer
        # operations)
        from thesis_rl.core.optim import FlatAdam

        self.opt = FlatAdam(params, cfg.learning_rate, eps=1e-8)
        self.obs_norm, self.target_norm, self.reward_norm = (
            RunningNorm(obs_dim),
            RunningNorm(obs_dim),
            RunningNorm(1),
        )
        self.fitted = False
        self.window: dict[str, np.ndarray] | None = None  # the replay window (replay_size > 0)

    # ---------------------------------------------------------------- inputs
    def _x(self, obs: torch.Tensor, act: torch.Tensor) -> torch.Tensor:
        mean, std = self.obs_norm.torch()
        return torch.cat([(obs - mean) / std, act], -1)  # actions are already scaled to [-1, 1]

    def _xr(self, obs: torch.Tensor, act: torch.Tensor, next_obs: torch.Tensor) -> torch.Tensor:
        mean, std = self.obs_norm.torch()
        x = self._x(obs, act)
        return (
            torch.cat([x, (next_obs - mean) / std], -1)
            if self.cfg.reward_inputs == "transition"
            else x
        )

    def _target(self, obs: np.ndarray, next_obs: np.ndarray) -> np.ndarray:
        return next_obs - obs if self.cfg.target == "delta" else next_obs

    # ---------------------------------------------------------------- fitting
    def fit(
        self,
        obs: np.ndarray,
        act: np.ndarray,
        rewards: np.ndarray,
        next_obs: np.ndarray,
        terminated: np.ndarray,
    ) -> dict[str, float]:
        """``cfg.fit_passes`` passes of minibatch Adam on the given real transitions (Alg. 1 l. 13).

        Rows whose next state is unknown carry NaN in ``next_obs``; they train only the termination
        model when ``reward_inputs="state_action"``, and are dropped otherwise.
        """
        data = self.fit_data(obs, act, rewards, next_obs, terminated)
        losses, best = [], math.inf
        for _ in range(self.cfg.fit_passes):
            perm = data.rows[torch.randperm(len(data.rows), generator=self.gen)]
            for start in range(0, data.steps_per_pass * data.mb, data.mb):
                idx = perm[start : start + data.mb]
                if not len(idx):
                    break
                loss = self.loss(data, idx)
                self.opt.zero_grad()
                loss.backward()
                self.opt.step()
                losses.append(float(loss.detach()))
            if data.held is not None:
                val = self.held_out_loss(data)
                if val >= best:
                    break
                best = val
        return self.fitted_after(data, losses, best)

    def fit_data(self, obs, act, rewards, next_obs, terminated) -> FitData:
        """What :meth:`fit` trains on (normalised tensors, held-out split, resamples), with the
        normalisers, the replay window and the NumPy generator moved as a fit moves them."""
        ok = ~np.isnan(next_obs).any(1)
        obs, act, rewards, next_obs, terminated = (
            obs[ok],
            act[ok],
            rewards[ok],
            next_obs[ok],
            terminated[ok],
        )
        self.obs_norm.update(obs)
        self.target_norm.update(self._target(obs, next_obs))
        self.reward_norm.update(rewards[:, None])
        new_rows = len(obs)
        if self.cfg.replay_size:
            new = {"obs": obs, "act": act, "rew": rewards, "next": next_obs, "term": terminated}
            old = self.window or {k: v[:0] for k, v in new.items()}
            self.window = {
                k: np.concatenate([old[k], new[k]])[-self.cfg.replay_size :] for k in new
            }
            w = self.window
            obs, act, rewards, next_obs, terminated = (
                w["obs"],
                w["act"],
                w["rew"],
                w["next"],
                w["term"],
            )
        f32 = lambda a: torch.as_tensor(np.asarray(a), dtype=torch.float32)  # noqa: E731
        o, a, no = f32(obs), f32(act), f32(next_obs)
        x, xr = self._x(o, a), self._xr(o, a, no)
        t_mean, t_std = self.target_norm.torch()
        y = (f32(self._target(obs, next_obs)) - t_mean) / t_std  # (n, d_s)
        r_mean, r_std = self.reward_norm.torch()
        r = (f32(rewards)[:, None] - r_mean) / r_std  # (n, 1)
        done = f32(terminated)[:, None]  # (n, 1)
        n, mb = x.shape[0], self.cfg.minibatch_size
        rows = torch.arange(n)
        held = None
        if self.cfg.early_stopping and n >= 20:
            order = torch.as_tensor(self.rng.permutation(n))
            held, rows = order[: n // 10], order[n // 10 :]
        boot = [
            torch.as_tensor(self.rng.integers(0, n, n))
            if len(self.transitions) > 1
            else torch.arange(n)
            for _ in self.transitions
        ]  # bootstrap resamples for ensemble members
        steps = math.ceil(min(new_rows, len(rows)) / mb)
        return FitData(x, xr, y, r, done, rows, held, boot, new_rows, mb, steps)

    def loss(self, data: FitData, idx: torch.Tensor) -> torch.Tensor:
        """The summed loss of the three models on the minibatch ``idx`` of ``data``."""
        x, y, xr = data.x, data.y, data.xr
        loss = sum(
            m.loss(x[b[idx]], y[b[idx]], self.cfg.kl_weight, self.gen)
            for m, b in zip(self.transitions, data.boot)
        )
        loss = loss + F.mse_loss(self.reward(xr[idx]), data.r[idx])
        return loss + F.binary_cross_entropy_with_logits(self.termination(xr[idx]), data.done[idx])

    @torch.no_grad()
    def held_out_loss(self, data: FitData) -> float:
        """The transition loss on ``data``'s held-out rows, with common noise so that passes
        compare fairly."""
        g = torch.Generator().manual_seed(0)
        held = data.held
        return float(
            sum(m.loss(data.x[held], data.y[held], self.cfg.kl_weight, g) for m in self.transitions)
        )

    def fitted_after(self, data: FitData, losses: list[float], best: float) -> dict[str, float]:
        """Mark the model fitted; :meth:`fit`'s summary of a fit's ``losses``."""
        self.fitted = True
        tail = max(1, min(data.new_rows, len(data.rows)) // data.mb)
        out = {"model_loss": float(np.mean(losses[-tail:]))}
        if data.held is not None:
            out["held_out_loss"] = best
        return out

    # ---------------------------------------------------------------- prediction
    @torch.no_grad()
    def predict(
        self, obs: torch.Tensor, act: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
        """ŝ' (MC mean) and its per-dimension spread, in raw units; r̂ and P(terminal); (B, ·) each.

        One model: MC-dropout over ``mc_iterations`` passes. An ensemble: the members' predictions
        without dropout, mean and standard deviation across members.
        """
        x = self._x(obs, act)
        if len(self.transitions) == 1:
            mean, std = self.transitions[0].mc_predict(
                x, self.cfg.mc_iterations, self.cfg.z_at_inference, self.gen
            )
        else:
            preds = torch.stack(
                [m.decode(m.encode(x)[0], None) for m in self.transitions]
            )  # (E, B, d_s)
            mean, std = preds.mean(0), preds.std(0, unbiased=False)
        t_mean, t_std = self.target_norm.torch()
        next_obs = mean * t_std + t_mean
        if self.cfg.target == "delta":
            next_obs = next_obs + obs
        xr = self._xr(obs, act, next_obs)
        r_mean, r_std = self.reward_norm.torch()
        reward = (self.reward(xr) * r_std + r_mean).squeeze(-1)
        p_term = torch.sigmoid(self.termination(xr)).squeeze(-1)
        return next_obs, std * t_std, reward, p_term


# ============================================================================ the gates


# ============================================================================ checkpoints
def model_state(model: EnvModel) -> dict[str, Any]:
    """Everything of an :class:`~thesis_rl.rl.dynamics.EnvModel` that its next fit or prediction
    depends on: the
    networks, the flat Adam state, the three normalisers, both RNGs and whether it is fitted."""
    norms = ("obs_norm", "target_norm", "reward_norm")
    return {
        "transitions": [m.state_dict() for m in model.transitions],
        "reward": model.reward.state_dict(),
        "termination": model.termination.state_dict(),
        "opt": model.opt.state_dict(),
        "norms": {
            k: {
                "n": int(getattr(model, k).n),
                "mean": torch.from_numpy(getattr(model, k).mean.copy()),
                "m2": torch.from_numpy(getattr(model, k).m2.copy()),
            }
            for k in norms
        },
        "gen": model.gen.get_state(),
        "rng": model.rng.bit_generator.state,
        "fitted": bool(model.fitted),
        "window": None
        if model.window is None
        else {k: torch.from_numpy(np.ascontiguousarray(v)) for k, v in model.window.items()},
    }


def load_model_state(model: EnvModel, state: dict[str, Any]) -> None:
    """Restore :func:`model_state` into ``model``, an :class:`EnvModel` of the same shapes."""
    if len(state["transitions"]) != len(model.transitions):
        raise ValueError(
            f"checkpoint has {len(state['transitions'])} transition models, this model "
            f"{len(model.transitions)}"
        )
    for m, sd in zip(model.transitions, state["transitions"]):
        m.load_state_dict(sd)
    model.reward.load_state_dict(state["reward"])
    model.termination.load_state_dict(state["termination"])
    model.opt.load_state_dict(state["opt"])
    for k, v in state["norms"].items():
        norm = getattr(model, k)
        norm.n, norm.mean, norm.m2 = int(v["n"]), v["mean"].numpy().copy(), v["m2"].numpy().copy()
    model.gen.set_state(state["gen"])
    model.rng.bit_generator.state = state["rng"]
    model.fitted = bool(state["fitted"])
    window = state.get("window")
    model.window = None if window is None else {k: v.numpy().copy() for k, v in window.items()}
