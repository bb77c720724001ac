"""The confidence gates of Chapter 3 (§3.2.4, §3.3.1, Alg. 1 l. 23) and their registry.

A gate decides which simulated next states Dyna-PPO keeps. Each is one entry of :data:`GATES`:
a name, a short label, its documentation and a function ``accept(ctx, next_obs, spread)``;
``DynaPPOConfig.gate``, the grid's arms and the chapter look gates up here by name, so adding
a gate is one entry.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable

import numpy as np


def centred_gate(next_obs: np.ndarray, mu: np.ndarray, sigma: np.ndarray, k: float) -> np.ndarray:
    """§3.2.4: accept iff each dimension is in the epoch's real-state μ ± kσ; (B, d_s) -> (B,)."""
    if not k > 0:
        raise ValueError(f"gate width k must be > 0, got {k!r}")
    return (np.abs(np.asarray(next_obs) - mu) < k * sigma).all(-1)


def literal_gate(next_obs: np.ndarray, sigma: np.ndarray) -> np.ndarray:
    """Alg. 1 l. 23 as printed: accept iff -σ < ŝ' < σ in every dimension (not centred on μ)."""
    x = np.asarray(next_obs)
    return ((-sigma < x) & (x < sigma)).all(-1)


def uncertainty_score(spread: np.ndarray, state_sigma: np.ndarray) -> np.ndarray:
    """The model's spread in units of each dimension's real-state σ, averaged; (B, d_s) -> (B,).

    Dividing by σ makes dimensions of different units comparable without per-task tuning (§3.4).
    """
    return (np.asarray(spread) / state_sigma).mean(-1)


def uncertainty_gate(score: np.ndarray, threshold: float) -> np.ndarray:
    """Accept iff the model's own uncertainty is at most ``threshold``.

    Beyond the thesis (§3.4's future work).
    """
    return np.asarray(score) <= threshold


def variance_gate(
    next_obs: np.ndarray, spread: np.ndarray, mu: np.ndarray, sigma: np.ndarray, k: float
) -> np.ndarray:
    """§3.1's reading: reject "if the prediction variance is beyond the confidence interval".
    Accept iff in every dimension the prediction's band ŝ ± spread (the MC-dropout standard
    deviation) lies within μ ± kσ, i.e. ``abs(ŝ - μ) + spread <= kσ``."""
    return np.all(np.abs(next_obs - mu) + spread <= k * sigma, axis=-1)


def calibrated_k(states: np.ndarray, mu: np.ndarray, sigma: np.ndarray, share: float) -> float:
    """The k at which ``share`` of ``states`` lie inside the centred box μ ± kσ in every
    dimension: the ``share`` quantile of ``max_d abs(s_d - μ_d) / σ_d`` (beyond the thesis: an
    interval that real states pass)."""
    if not 0 < share < 1:
        raise ValueError(f"share must lie in (0, 1), got {share}")
    worst = np.max(np.abs(np.asarray(states) - mu) / sigma, axis=-1)
    return float(np.quantile(worst, share))


# ============================================================================ the gate registry
@dataclasses.dataclass(frozen=True)
class GateContext:
    """What a gate may look at in one epoch, besides the candidate states themselves."""

    mu: np.ndarray
    """(d_s,) mean of the epoch's real states (Alg. 1 l. 11)"""
    sigma: np.ndarray
    """(d_s,) standard deviation of the epoch's real states (Alg. 1 l. 11)"""
    k: float = 1.0
    """the width of a ±kσ interval (``DynaPPOConfig.gate_k``)"""
    threshold: float = float("nan")
    """the uncertainty gates' limit: a quantile of the model's spread on held-out real data"""
    accept_rate: float = float("nan")
    """the matched random gate's keep probability (the ±1σ gate's rate on one-step predictions)"""
    rng: np.random.Generator | None = None
    """the run's generator (the random gate draws from it)"""
    k_calibrated: float = float("nan")
    """the data-calibrated gate's k (:func:`calibrated_k` on the epoch's real next states)"""


GateFn = Callable[[GateContext, np.ndarray, np.ndarray], np.ndarray]


@dataclasses.dataclass(frozen=True)
class Gate:
    """One gate: ``accept(ctx, next_obs (B, d_s), spread (B, d_s)) -> (B,) bool``."""

    name: str
    label: str
    """short label for tables and figures"""
    doc: str
    """what it implements, and where from"""
    accept: GateFn
    needs_reference: bool = False
    """needs ``ctx.threshold`` from a fitted model: no simulation before the first fit"""
    ensemble: bool = False
    """uses the disagreement of an ensemble of deterministic models instead of MC dropout"""


def _random_gate(ctx: GateContext, x: np.ndarray, spread: np.ndarray) -> np.ndarray:
    if ctx.rng is None:
        raise ValueError("the random gate needs ctx.rng")
    return ctx.rng.random(len(x)) < ctx.accept_rate


def _spread_gate(ctx: GateContext, x: np.ndarray, spread: np.ndarray) -> np.ndarray:
    return uncertainty_gate(uncertainty_score(spread, ctx.sigma), ctx.threshold)


GATES: dict[str, Gate] = {
    g.name: g
    for g in (
        Gate(
            "none",
            "no gate",
            "plain Dyna-PPO: every simulated state is kept",
            lambda ctx, x, s: np.ones(len(x), bool),
        ),
        Gate(
            "centred",
            "±kσ",
            "§3.2.4 / §3.3.1: every dimension within μ ± kσ of the "
            "epoch's real states (k = 1 is the thesis's ±σ interval)",
            lambda ctx, x, s: centred_gate(x, ctx.mu, ctx.sigma, ctx.k),
        ),
        Gate(
            "literal",
            "−σ < ŝ < σ",
            "Alg. 1 l. 23 as printed: -σ < ŝ' < σ, not centred on μ",
            lambda ctx, x, s: literal_gate(x, ctx.sigma),
        ),
        Gate(
            "uncertainty",
            "MC-dropout spread",
            "beyond the thesis (§3.4): the MC-dropout "
            "spread in units of σ, at most a quantile of the same score on held-out real data",
            _spread_gate,
            needs_reference=True,
        ),
        Gate(
            "ensemble",
            "ensemble spread",
            "the uncertainty rule on the disagreement of an "
            "ensemble of deterministic models (PETS / MBPO style)",
            _spread_gate,
            needs_reference=True,
            ensemble=True,
        ),
        Gate(
            "variance",
            "ŝ ± spread in ±kσ",
            "§3.1's reading: the prediction's MC-dropout band ŝ ± spread lies within μ ± kσ in "
            "every dimension (the spread, not only the mean, is judged)",
            lambda ctx, x, s: variance_gate(x, s, ctx.mu, ctx.sigma, ctx.k),
        ),
        Gate(
            "calibrated",
            "data-calibrated box",
            "beyond the thesis: the centred box with the k at which a fixed share "
            "(DynaPPOConfig.gate_share) of the epoch's real next states pass",
            lambda ctx, x, s: centred_gate(x, ctx.mu, ctx.sigma, ctx.k_calibrated),
        ),
        Gate(
            "random",
            "matched random",
            "a control: keep each candidate with the ±1σ gate's "
            "one-step acceptance rate, without looking at it",
            _random_gate,
        ),
    )
}
"""Every gate by name: ``DynaPPOConfig.gate``, the grid's arms and the chapter look them up here.
Adding a gate is one entry."""


def real_state_acceptance(obs: np.ndarray, k: float = 1.0) -> dict[str, float]:
    """How often the epoch's *real* states pass the gates: the reference a perfect model gets."""
    obs = np.asarray(obs, dtype=np.float64)
    mu, sigma = obs.mean(0), obs.std(0) + 1e-12
    return {
        "centred": float(centred_gate(obs, mu, sigma, k).mean()),
        "literal": float(literal_gate(obs, sigma).mean()),
    }


def gaussian_all_dims(k: float, dims: int) -> float:
    """P(all ``dims`` independent Gaussians lie in ±kσ) = erf(k/√2)^dims, e.g. 0.68^11 (Hopper)."""
    return math.erf(k / math.sqrt(2)) ** dims
