"""The entropy-adaptive learning rate on a two-armed bandit whose arms swap (thesis §5.1).

Thesis §5.1 ("Uncertainty-based Adaptive learning") proposes to set a
Q-learning agent's learning rate from the entropy of its own action
distribution, Eq. 5.1::

    lr = base_lr + (entropy of action probability - const) * uncertainty_weight

and tries it on two Bernoulli bandit machines A and B whose reward
probabilities 0.8 / 0.2 flip to 0.2 / 0.8 after 1,500 iterations (Fig. 5.1),
comparing a static rate with the dynamic one (Fig. 5.2) and static rates
0.001 ... 0.005 with the dynamic one (Fig. 5.3).

The thesis gives neither the policy nor the constants. Here:

- the policy is a softmax (Boltzmann) over the two action values with
  temperature ``temperature``, so "the entropy of action probability" is
  ``H(pi) = -sum_a pi(a) ln pi(a)`` in nats, between 0 and ln 2;
- ``base_lr`` is the middle of the thesis's static range (0.003), ``const`` is
  the middle of the entropy range (ln 2 / 2), and ``uncertainty_weight`` is
  chosen so that the dynamic rate spans exactly the tested static range
  [0.001, 0.005]: a fair "dynamic versus any tested static rate" comparison;
- the rate is clipped to [``learning_rate_min``, ``learning_rate_max``] = [0, 1] so that other
  constants (the sensitivity grid) keep it a valid step size.

Everything is vectorised with NumPy over schemes and runs: one call of
:func:`train` simulates ``K`` schemes x ``R`` runs at once. Runs use common
random numbers across schemes (run ``r`` of every scheme sees the same uniform
draws), so scheme differences can be bootstrapped paired over runs.

References: Nagata (2022) §5.1, Eq. 5.1, Figs 5.1-5.3; Sutton & Barto (2018)
§2.5 (tracking a non-stationary problem with a constant step size).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from thesis_rl.core.seeding import seed_everything
from thesis_rl.core.stats import Estimate, ci, ci_diff
from thesis_rl.core.validation import check_field_types

LN2 = math.log(2.0)


@dataclass(frozen=True)
class BanditConfig:
    """Two-armed flipping bandit and the Q-learning agents of §5.1."""

    reward_probs: tuple[float, float] = (0.8, 0.2)
    """Reward probability of machines A and B before the flip (§5.1, Fig. 5.1 left)."""
    flipped_probs: tuple[float, float] = (0.2, 0.8)
    """Reward probability of A and B from iteration ``flip_at`` on (§5.1, Fig. 5.1 right)."""
    flip_at: int = 1500
    """Iteration at which the probabilities flip (§5.1: "after ... 1,500 iterations")."""
    n_iterations: int = 3000
    """Horizon; the thesis flips at the middle ("the last half"), so 2 x 1,500 (Fig. 5.2)."""
    runs: int = 1000
    """Independent runs averaged (not given in the thesis; 1,000 at the paper scale)."""
    temperature: float = 0.2
    """Softmax temperature (not given; at Q = (0.8, 0.2) the better arm is then picked 95 % of the
    time)."""
    initial_q: float = 0.0
    """Initial action values Q(A) = Q(B) (not given; 0, so the curves rise from 0 as in
    Fig. 5.2)."""
    static_learning_rates: tuple[float, ...] = (0.001, 0.002, 0.003, 0.004, 0.005)
    """Static learning rates compared with the dynamic one (§5.1, Fig. 5.3)."""
    base_lr: float = 0.003
    """base_lr of Eq. 5.1 (not given; the middle of the static range of Fig. 5.3)."""
    const: float = LN2 / 2
    """const of Eq. 5.1 (not given; the middle of the 2-action entropy range [0, ln 2])."""
    uncertainty_weight: float = 0.002 / (LN2 / 2)
    """uncertainty_weight of Eq. 5.1 (not given; makes lr span [0.001, 0.005] as H spans
    [0, ln 2])."""
    learning_rate_min: float = 0.0
    """Lower clip of the dynamic rate (keeps it a valid step size)."""
    learning_rate_max: float = 1.0
    """Upper clip of the dynamic rate (a step size above 1 overshoots the target)."""
    window: int = 100
    """Iterations just before the flip averaged for metric (a), the pre-flip gap."""
    seed: int = 0
    """Seed of the common random numbers shared by all schemes."""

    def __post_init__(self) -> None:
        check_field_types(self)  # first: a wrong type is a ValueError naming the field
        for name in ("reward_probs", "flipped_probs"):
            p = getattr(self, name)
            if len(p) != 2 or not all(0.0 <= float(x) <= 1.0 for x in p):
                raise ValueError(f"{name} must be two probabilities in [0, 1], got {p!r}")
        if self.n_iterations < 2:
            raise ValueError(f"n_iterations must be >= 2, got {self.n_iterations}")
        if not 1 <= self.flip_at < self.n_iterations:
            raise ValueError(
                f"flip_at={self.flip_at} must lie inside the horizon "
                f"[1, n_iterations={self.n_iterations}); "
                "a flip at or beyond the horizon never happens"
            )
        if self.runs < 1:
            raise ValueError(f"runs must be >= 1, got {self.runs}")
        if not self.temperature > 0:
            raise ValueError(f"temperature must be > 0, got {self.temperature}")
        for lr in self.static_learning_rates:
            check_lr(lr, "static_learning_rates: each static learning rate")
        check_lr(self.base_lr, "base_lr")
        if self.uncertainty_weight < 0:
            raise ValueError(
                "uncertainty_weight must be >= 0 (Eq. 5.1: a positive constant), got "
                f"{self.uncertainty_weight}"
            )
        if not 0.0 <= self.learning_rate_min <= self.learning_rate_max <= 1.0:
            raise ValueError(
                "need 0 <= learning_rate_min <= learning_rate_max <= 1, got "
                f"learning_rate_min={self.learning_rate_min}, "
                f"learning_rate_max={self.learning_rate_max}"
            )
        if not 1 <= self.window <= self.flip_at:
            raise ValueError(f"window must be in [1, flip_at={self.flip_at}], got {self.window}")


def check_lr(lr: float, what: str = "learning rate") -> float:
    """Return ``lr`` if it is a valid step size in [0, 1], else raise ``ValueError``."""
    if not (0.0 <= lr <= 1.0) or math.isnan(lr):
        raise ValueError(f"{what} must be in [0, 1], got {lr!r}")
    return lr


@dataclass(frozen=True)
class Scheme:
    """One learning-rate scheme of Eq. 5.1; a static rate is ``uncertainty_weight = 0``."""

    name: str
    base_lr: float
    const: float = 0.0
    uncertainty_weight: float = 0.0

    def __post_init__(self) -> None:
        check_field_types(self)  # first: a wrong type is a ValueError naming the field
        check_lr(self.base_lr, f"{self.name}: base_lr")
        if self.uncertainty_weight < 0:
            raise ValueError(
                f"{self.name}: uncertainty_weight must be >= 0, got {self.uncertainty_weight}"
            )

    @property
    def is_static(self) -> bool:
        return self.uncertainty_weight == 0.0


def static(lr: float) -> Scheme:
    """A constant learning rate ``lr`` (the 'Static' curves of Figs 5.2-5.3)."""
    return Scheme(f"static {lr:g}", check_lr(lr))


def dynamic(cfg: BanditConfig, name: str = "dynamic") -> Scheme:
    """The Eq. 5.1 scheme with the config's base_lr, const and uncertainty_weight ('Dynamic')."""
    return Scheme(name, cfg.base_lr, cfg.const, cfg.uncertainty_weight)


def default_schemes(cfg: BanditConfig) -> list[Scheme]:
    """Fig. 5.3's line-up: every static rate of ``cfg.static_learning_rates``, then the dynamic
    scheme."""
    return [static(lr) for lr in cfg.static_learning_rates] + [dynamic(cfg)]


# --- the equations -----------------------------------------------------------------------------


def softmax(q: np.ndarray, temperature: float) -> np.ndarray:
    """Boltzmann policy pi(a) = exp(Q(a)/T) / sum_b exp(Q(b)/T) over the last axis."""
    z = q / temperature
    z = z - z.max(axis=-1, keepdims=True)  # overflow-safe
    e = np.exp(z)
    return e / e.sum(axis=-1, keepdims=True)


def entropy(probs: np.ndarray) -> np.ndarray:
    """Shannon entropy -sum p ln p (nats) over the last axis, with 0 ln 0 = 0; ln 2 for a fair
    coin."""
    p = np.asarray(probs, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        terms = np.where(p > 0, -p * np.log(np.where(p > 0, p, 1.0)), 0.0)
    return terms.sum(axis=-1)


def entropy_adaptive_lr(
    action_entropy: np.ndarray | float,
    base_lr: np.ndarray | float,
    const: np.ndarray | float,
    uncertainty_weight: np.ndarray | float,
    learning_rate_min: float = 0.0,
    learning_rate_max: float = 1.0,
) -> np.ndarray:
    """Eq. 5.1, ``lr = base_lr + (H(pi) - const) * uncertainty_weight``, clipped to
    [learning_rate_min, learning_rate_max]."""
    lr = np.asarray(base_lr) + (np.asarray(action_entropy) - np.asarray(const)) * np.asarray(
        uncertainty_weight
    )
    return np.clip(lr, learning_rate_min, learning_rate_max)


def reward_probabilities(cfg: BanditConfig, t: int) -> np.ndarray:
    """(2,) reward probabilities of A and B at iteration ``t`` (0-based): flipped from ``flip_at``
    on."""
    return np.asarray(cfg.flipped_probs if t >= cfg.flip_at else cfg.reward_probs, dtype=float)


# --- the experiment ----------------------------------------------------------------------------


@dataclass(frozen=True)
class BanditResult:
    """Trajectories of K schemes x R runs x T iterations (float32, values after each iteration's
    update)."""

    config: BanditConfig
    schemes: tuple[Scheme, ...]
    q_a: np.ndarray  # (K, R, T) value estimate Q(A)
    p_a: np.ndarray  # (K, R, T) probability of selecting A, softmax(Q)[A]
    lr_mean: np.ndarray  # (K, T) learning rate used at each iteration, mean over runs
    reward_mean: np.ndarray  # (K, T) reward at each iteration, mean over runs

    def index(self, name: str) -> int:
        names = [s.name for s in self.schemes]
        if name not in names:
            raise ValueError(f"no scheme named {name!r}; schemes are {names}")
        return names.index(name)


def train(
    cfg: BanditConfig, schemes: Sequence[Scheme] | None = None, *, runs: int | None = None
) -> BanditResult:
    """Simulate Q-learning with softmax action selection for every scheme, ``cfg.runs`` runs each.

    Per iteration and run: pi = softmax(Q / T); lr = Eq. 5.1 at H(pi) (constant if static);
    a ~ pi; r ~ Bernoulli(p_t(a)); Q(a) <- Q(a) + lr (r - Q(a)).
    """
    schemes = tuple(default_schemes(cfg) if schemes is None else schemes)
    if not schemes:
        raise ValueError("need at least one scheme")
    R = cfg.runs if runs is None else runs
    if R < 1:
        raise ValueError(f"runs must be >= 1, got {R}")
    K, T = len(schemes), cfg.n_iterations
    rng = seed_everything(cfg.seed)
    base = np.array([s.base_lr for s in schemes])[:, None]  # (K, 1)
    const = np.array([s.const for s in schemes])[:, None]
    weight = np.array([s.uncertainty_weight for s in schemes])[:, None]
    q = np.full((K, R, 2), cfg.initial_q)  # (K, R, 2)
    q_a = np.empty((K, R, T), dtype=np.float32)
    p_a = np.empty((K, R, T), dtype=np.float32)
    lr_mean = np.empty((K, T))
    reward_mean = np.empty((K, T))
    rows = np.arange(K)[:, None], np.arange(R)[None, :]
    for t in range(T):
        probs = reward_probabilities(cfg, t)
        pi = softmax(q, cfg.temperature)  # (K, R, 2)
        lr = entropy_adaptive_lr(
            entropy(pi), base, const, weight, cfg.learning_rate_min, cfg.learning_rate_max
        )  # (K, R)
        u_action, u_reward = rng.random(R), rng.random(R)  # common random numbers across schemes
        action = (u_action[None, :] >= pi[..., 0]).astype(np.intp)  # (K, R): 0 = A, 1 = B
        reward = (u_reward[None, :] < probs[action]).astype(float)  # (K, R)
        q_sel = q[rows[0], rows[1], action]
        q[rows[0], rows[1], action] = q_sel + lr * (reward - q_sel)
        q_a[:, :, t] = q[..., 0]
        p_a[:, :, t] = softmax(q, cfg.temperature)[..., 0]
        lr_mean[:, t] = lr.mean(axis=1)
        reward_mean[:, t] = reward.mean(axis=1)
    return BanditResult(cfg, schemes, q_a, p_a, lr_mean, reward_mean)


# --- the metrics (a)-(c) -----------------------------------------------------------------------


def pre_flip_gap(curves: np.ndarray, target: float, flip_at: int, window: int) -> np.ndarray:
    """(a) ``abs(target - mean of the curve over the window iterations before the flip)``, per
    run."""
    return np.abs(target - curves[..., flip_at - window : flip_at].mean(axis=-1))


def halfway_time(curves: np.ndarray, new_target: float, flip_at: int, window: int) -> np.ndarray:
    """(b) Iterations after the flip until the curve first gets halfway from where it was to the new
    target.

    "Where it was" is the run's own mean over the ``window`` iterations before the flip, so a
    scheme that learned less before the flip is not rewarded for having less ground to cover
    (a half-life of the adaptation). Runs that never cross are censored at ``T - flip_at``.
    """
    start = curves[..., flip_at - window : flip_at].mean(axis=-1, keepdims=True)  # (..., 1)
    level = 0.5 * (start + new_target)
    after = curves[..., flip_at:]
    crossed = (after - level) * np.sign(start - new_target) <= 0  # (..., T - flip_at)
    first = np.argmax(crossed, axis=-1) + 1  # iterations counted from the flip, 1-based
    return np.where(crossed.any(axis=-1), first, after.shape[-1]).astype(float)


def post_flip_area(curves: np.ndarray, new_target: float, flip_at: int) -> np.ndarray:
    """(c) Sum over iterations after the flip of ``abs(curve - new_target)``
    (probability x iterations), per run."""
    return np.abs(curves[..., flip_at:] - new_target).sum(axis=-1)


def metrics(result: BanditResult, quantity: str = "q_a") -> dict[str, np.ndarray]:
    """Metrics (a)-(c), each (K, R), for ``quantity`` 'q_a' (targets 0.8 -> 0.2) or 'p_a' (1 -> 0).

    For Q(A) the targets are the reward probabilities of A; for P(select A) they are the
    optimal policy's probabilities (1 before the flip, 0 after, as A then B is the better arm).
    """
    cfg = result.config
    if quantity == "q_a":
        curves, old, new = result.q_a, cfg.reward_probs[0], cfg.flipped_probs[0]
    elif quantity == "p_a":
        better_before = cfg.reward_probs[0] > cfg.reward_probs[1]
        better_after = cfg.flipped_probs[0] > cfg.flipped_probs[1]
        curves, old, new = result.p_a, float(better_before), float(better_after)
    else:
        raise ValueError(f"quantity must be 'q_a' or 'p_a', got {quantity!r}")
    return {
        "pre_flip_gap": pre_flip_gap(curves, old, cfg.flip_at, cfg.window),
        "halfway_time": halfway_time(curves, new, cfg.flip_at, cfg.window),
        "post_flip_area": post_flip_area(curves, new, cfg.flip_at),
    }


# --- scales, comparisons and the sensitivity grid ----------------------------------------------

METRICS = ("pre_flip_gap", "halfway_time", "post_flip_area")
"""Metrics (a)-(c); lower is better for all three."""


def estimates(result: BanditResult, quantity: str = "q_a") -> dict[str, dict[str, Estimate]]:
    """``{scheme: {metric: mean with its 95 % CI over runs (stats.ci)}}`` for metrics (a)-(c)."""
    m = metrics(result, quantity)
    return {s.name: {k: ci(m[k][i]) for k in METRICS} for i, s in enumerate(result.schemes)}


def versus(
    result: BanditResult, reference: str, challenger: str, quantity: str = "q_a"
) -> dict[str, Estimate]:
    """Paired (common random numbers) CI of ``reference - challenger`` per metric: > 0 = challenger
    better."""
    m = metrics(result, quantity)
    i, j = result.index(reference), result.index(challenger)
    return {k: ci_diff(m[k][i], m[k][j], paired=True) for k in METRICS}


def best_static(result: BanditResult, quantity: str = "q_a") -> dict[str, str]:
    """Name of the static scheme with the lowest mean, per metric (the one the dynamic must
    beat)."""
    m = metrics(result, quantity)
    static_idx = [i for i, s in enumerate(result.schemes) if s.is_static]
    if not static_idx:
        raise ValueError("the result has no static scheme to compare with")
    return {k: result.schemes[min(static_idx, key=lambda i: m[k][i].mean())].name for k in METRICS}


def sensitivity(
    cfg: BanditConfig,
    weights: Sequence[float],
    consts: Sequence[float],
    quantity: str = "q_a",
    runs: int | None = None,
) -> dict[str, np.ndarray]:
    """Dynamic schemes on a grid of (const, uncertainty_weight) against the static rates of ``cfg``.

    Returns arrays of shape (len(consts), len(weights)): ``wins`` (how many of metrics (a)-(c)
    the dynamic scheme wins against the best static rate, i.e. with a paired 95 % CI of
    best static - dynamic above 0), ``area_ratio`` (post-flip area, dynamic / best static) and
    ``lr_at_uniform`` / ``lr_at_peaky`` (the rate Eq. 5.1 gives at H = ln 2 and H = 0).
    """
    statics = [static(lr) for lr in cfg.static_learning_rates]
    base = train(cfg, statics, runs=runs)
    m_static = metrics(base, quantity)
    best = {k: int(np.argmin(m_static[k].mean(axis=1))) for k in METRICS}
    shape = (len(consts), len(weights))
    wins, ratio = np.zeros(shape, dtype=int), np.zeros(shape)
    lr_hi, lr_lo = np.zeros(shape), np.zeros(shape)
    for r, c in enumerate(
        consts
    ):  # one batched simulation per row keeps memory at K = len(weights)
        row = [Scheme(f"c={c:.3g} w={w:.3g}", cfg.base_lr, c, w) for w in weights]
        m = metrics(train(cfg, row, runs=runs), quantity)
        for j, w in enumerate(weights):
            for k in METRICS:
                diff = ci_diff(m_static[k][best[k]], m[k][j], paired=True)
                wins[r, j] += diff.low > 0
            ratio[r, j] = (
                m["post_flip_area"][j].mean()
                / m_static["post_flip_area"][best["post_flip_area"]].mean()
            )
            lr_hi[r, j] = entropy_adaptive_lr(
                LN2, cfg.base_lr, c, w, cfg.learning_rate_min, cfg.learning_rate_max
            )
            lr_lo[r, j] = entropy_adaptive_lr(
                0.0, cfg.base_lr, c, w, cfg.learning_rate_min, cfg.learning_rate_max
            )
    return {"wins": wins, "area_ratio": ratio, "lr_at_uniform": lr_hi, "lr_at_peaky": lr_lo}
