"""Statistics for claims: confidence intervals, the interquartile mean and detectable effects.

Following ``REPRODUCTION.md``: every "our number" comes with a 95 % CI across independent
runs/seeds, :func:`ci` and :func:`ci_diff`: the Student-t interval of the (paired) differences
below 30 runs (a percentile bootstrap over 3-5 values is far too narrow, and at 10 runs it
covers about 91 % where it claims 95 %), the BCa bootstrap (``scipy.stats.bootstrap``) from 30.
:func:`interval_kind` names an estimate's interval in words. With few seeds
the IQM (Agarwal et al. 2021) is reported beside the mean. :func:`detectable_effect` is the
smallest effect a comparison of n paired runs can detect (80 % power, α = 0.05).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np


def iqm(x: np.ndarray, axis: int | None = None) -> np.ndarray | float:
    """Interquartile mean: the mean of the middle 50 % of values (Agarwal et al. 2021)."""
    x = np.asarray(x, dtype=float)
    if axis is None:
        x = np.sort(x.reshape(-1))
        n = x.size
        lo, hi = int(np.floor(0.25 * n)), int(np.ceil(0.75 * n))
        return float(x[lo:hi].mean()) if hi > lo else float(x.mean())
    return np.apply_along_axis(iqm, axis, x)


@dataclass(frozen=True)
class Estimate:
    """A point estimate with a 95 % (by default) confidence interval."""

    value: float
    low: float
    high: float
    n: int
    method: str = ""
    """how the interval was computed ("t", "bootstrap"; "" where not recorded)"""

    def __str__(self) -> str:
        return f"{self.value:.4g} [{self.low:.4g}, {self.high:.4g}] (n={self.n})"


def bootstrap_ci(
    samples: np.ndarray,
    statistic: Callable[[np.ndarray], float] = np.mean,
    *,
    n_boot: int = 10_000,
    confidence: float = 0.95,
    seed: int = 0,
) -> Estimate:
    """Percentile-bootstrap CI of ``statistic`` over the first axis of ``samples``
    (one row per run)."""
    x = np.asarray(samples, dtype=float)
    if x.ndim == 0 or x.shape[0] < 1:
        raise ValueError("bootstrap_ci needs at least one sample")
    if not 0 < confidence < 1:
        raise ValueError(f"confidence must be in (0, 1), got {confidence}")
    n = x.shape[0]
    point = float(statistic(x))
    if n == 1:
        return Estimate(point, point, point, 1)
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, n, size=(n_boot, n))
    if statistic is np.mean and x.ndim == 1:  # vectorised fast path
        boots = x[idx].mean(axis=1)
    else:
        boots = np.array([statistic(x[i]) for i in idx])
    a = (1 - confidence) / 2
    lo, hi = np.quantile(boots, [a, 1 - a])
    return Estimate(point, float(lo), float(hi), n)


def bootstrap_diff(
    a: np.ndarray,
    b: np.ndarray,
    statistic: Callable[[np.ndarray], float] = np.mean,
    *,
    paired: bool = False,
    n_boot: int = 10_000,
    confidence: float = 0.95,
    seed: int = 0,
) -> Estimate:
    """CI of ``statistic(a) - statistic(b)``; resamples the two groups independently unless
    ``paired``."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if paired:
        if a.shape != b.shape:
            raise ValueError(f"paired samples need equal shapes, got {a.shape} and {b.shape}")
        return bootstrap_ci(a - b, statistic, n_boot=n_boot, confidence=confidence, seed=seed)
    rng = np.random.default_rng(seed)
    ia = rng.integers(0, len(a), size=(n_boot, len(a)))
    ib = rng.integers(0, len(b), size=(n_boot, len(b)))
    if statistic is np.mean:
        boots = a[ia].mean(axis=1) - b[ib].mean(axis=1)
    else:
        boots = np.array([statistic(a[i]) - statistic(b[j]) for i, j in zip(ia, ib)])
    q = (1 - confidence) / 2
    lo, hi = np.quantile(boots, [q, 1 - q])
    return Estimate(float(statistic(a) - statistic(b)), float(lo), float(hi), min(len(a), len(b)))


def t_interval(samples: np.ndarray, *, confidence: float = 0.95) -> Estimate:
    """Student-t CI of the mean of ``samples`` (1-D): the check beside a bootstrap when runs are
    few.

    With three seeds a percentile bootstrap can only resample ten distinct means, and its
    interval is too narrow (it ignores that the spread itself is estimated from three
    values); the t-interval allows for that, and is much wider."""
    from scipy.stats import t

    x = np.asarray(samples, dtype=float).reshape(-1)
    if x.size < 2:
        raise ValueError(f"t_interval needs at least two samples, got {x.size}")
    if not 0 < confidence < 1:
        raise ValueError(f"confidence must be in (0, 1), got {confidence}")
    half = float(t.ppf((1 + confidence) / 2, x.size - 1) * x.std(ddof=1) / np.sqrt(x.size))
    m = float(x.mean())
    return Estimate(m, m - half, m + half, int(x.size))


T_BELOW = 30
"""Below this many runs the book's intervals of a mean are Student-t intervals, from it BCa
bootstraps (``REPRODUCTION.md``)."""

INTERVAL_WORDS = {
    "t": "Student-t",
    "welch": "Welch's t",
    "bca": "BCa bootstrap",
    "bootstrap": "percentile bootstrap",
    "constant": "no spread",
    "t over groups": "Student-t over groups",
    "hierarchical bootstrap": "hierarchical bootstrap",
}
""":attr:`Estimate.method` in words, as the book says which interval a number carries."""


def interval_kind(e: Estimate) -> str:
    """The kind of ``e``'s interval in words ("Student-t", "BCa bootstrap", ...); "" where the
    estimate does not record it."""
    return INTERVAL_WORDS.get(e.method, e.method)


def bca_ci(
    samples: np.ndarray,
    statistic: Callable[[np.ndarray], float] = np.mean,
    *,
    n_boot: int = 10_000,
    confidence: float = 0.95,
    seed: int = 0,
) -> Estimate:
    """The bias-corrected and accelerated bootstrap CI of ``statistic`` over the first axis of
    ``samples`` (``scipy.stats.bootstrap``, ``method="BCa"``), for 30 runs and more. Samples
    without spread give the point itself (``method="constant"``): no interval of noise can be
    drawn from identical values."""
    x = np.asarray(samples, dtype=float)
    if x.ndim == 0 or x.shape[0] < 2:
        raise ValueError("bca_ci needs at least two samples")
    _check_confidence(confidence)
    point = float(statistic(x))
    if np.ptp(x, axis=0).max() == 0:
        return Estimate(point, point, point, int(x.shape[0]), "constant")
    if statistic is np.mean and x.ndim == 1:
        data, stat, vectorized = x, (lambda v, axis=-1: np.mean(v, axis=axis)), True
    else:  # resample the runs by index, so that a statistic sees whole rows of ``samples``
        data, stat, vectorized = np.arange(x.shape[0]), (lambda i: statistic(x[i])), False
    return _scipy_bca(
        (data,),
        stat,
        point,
        int(x.shape[0]),
        vectorized=vectorized,
        fallback=lambda: bootstrap_ci(
            x, statistic, n_boot=n_boot, confidence=confidence, seed=seed
        ),
        n_boot=n_boot,
        confidence=confidence,
        seed=seed,
    )


def _scipy_bca(
    data: tuple,
    stat: Callable,
    point: float,
    n: int,
    *,
    vectorized: bool,
    fallback: Callable[[], Estimate],
    n_boot: int,
    confidence: float,
    seed: int,
) -> Estimate:
    """``scipy.stats.bootstrap(data, stat, method="BCa")`` as an :class:`Estimate` around
    ``point`` (its bounds widened to include it); where the jackknife is degenerate (infinite
    bounds), the percentile interval of ``fallback()`` instead."""
    from scipy.stats import bootstrap

    res = bootstrap(
        data,
        stat,
        n_resamples=n_boot,
        confidence_level=confidence,
        method="BCa",
        vectorized=vectorized,
        axis=0,
        random_state=np.random.default_rng(seed),
    )
    lo, hi = float(res.confidence_interval.low), float(res.confidence_interval.high)
    if not (np.isfinite(lo) and np.isfinite(hi)):
        return dataclasses.replace(fallback(), method="bootstrap")
    return Estimate(point, min(lo, point), max(hi, point), n, "bca")


def ci(
    samples: np.ndarray,
    statistic: Callable[[np.ndarray], float] = np.mean,
    *,
    n_boot: int = 10_000,
    confidence: float = 0.95,
    seed: int = 0,
) -> Estimate:
    """The book's confidence interval of ``statistic`` over runs (the first axis of ``samples``).

    For the mean of fewer than :data:`T_BELOW` runs, the Student-t interval (a percentile
    bootstrap over 3-5 values is far too narrow: with 3 runs it spans only the observed
    extremes; at 10 it covers about 91 %); from :data:`T_BELOW` runs, the BCa bootstrap of
    :func:`bca_ci`. Another statistic gets the percentile bootstrap of :func:`bootstrap_ci`
    below :data:`T_BELOW` runs and BCa from it. ``Estimate.method`` says which.
    """
    x = np.asarray(samples, dtype=float)
    n = x.shape[0] if x.ndim else 0
    if statistic is np.mean and x.ndim == 1 and 2 <= n < T_BELOW:
        e = t_interval(x, confidence=confidence)
        return dataclasses.replace(e, method="t")
    if n >= T_BELOW:
        return bca_ci(x, statistic, n_boot=n_boot, confidence=confidence, seed=seed)
    e = bootstrap_ci(x, statistic, n_boot=n_boot, confidence=confidence, seed=seed)
    return dataclasses.replace(e, method="bootstrap")


def ci_diff(
    a: np.ndarray,
    b: np.ndarray,
    statistic: Callable[[np.ndarray], float] = np.mean,
    *,
    paired: bool = False,
    n_boot: int = 10_000,
    confidence: float = 0.95,
    seed: int = 0,
) -> Estimate:
    """The book's interval of ``statistic(a) - statistic(b)``: for means of fewer than
    :data:`T_BELOW` runs the Student-t interval of the paired differences (``paired``) or
    Welch's interval (unpaired); from :data:`T_BELOW` runs the BCa bootstrap (of the paired
    differences, or of the two groups resampled on their own); another statistic below
    :data:`T_BELOW` runs, :func:`bootstrap_diff`."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if a.ndim == 1 and b.ndim == 1 and min(len(a), len(b)) >= T_BELOW:
        if paired:
            if a.shape != b.shape:
                raise ValueError(f"paired samples need equal shapes, got {a.shape} and {b.shape}")
            return bca_ci(a - b, statistic, n_boot=n_boot, confidence=confidence, seed=seed)
        return _bca_diff(a, b, statistic, n_boot=n_boot, confidence=confidence, seed=seed)
    if statistic is np.mean and a.ndim == 1 and b.ndim == 1 and min(len(a), len(b)) < T_BELOW:
        if paired:
            if a.shape != b.shape:
                raise ValueError(f"paired samples need equal shapes, got {a.shape} and {b.shape}")
            if len(a) >= 2:
                return dataclasses.replace(t_interval(a - b, confidence=confidence), method="t")
        elif min(len(a), len(b)) >= 2:
            return welch_t_diff(a, b, confidence=confidence)
    e = bootstrap_diff(
        a, b, statistic, paired=paired, n_boot=n_boot, confidence=confidence, seed=seed
    )
    return dataclasses.replace(e, method="bootstrap")


def _bca_diff(a, b, statistic, *, n_boot: int, confidence: float, seed: int) -> Estimate:
    """BCa bootstrap of ``statistic(a) - statistic(b)``, the groups resampled independently."""
    point = float(statistic(a) - statistic(b))
    n = int(min(len(a), len(b)))
    if np.ptp(a) == 0 and np.ptp(b) == 0:
        return Estimate(point, point, point, n, "constant")
    return _scipy_bca(
        (a, b),
        lambda x, y: statistic(x) - statistic(y),
        point,
        n,
        vectorized=False,
        fallback=lambda: bootstrap_diff(
            a, b, statistic, n_boot=n_boot, confidence=confidence, seed=seed
        ),
        n_boot=n_boot,
        confidence=confidence,
        seed=seed,
    )


def detectable_effect(sd: float, n: int, *, alpha: float = 0.05, power: float = 0.8) -> float:
    """The smallest mean difference that a two-sided one-sample (paired) t-test on ``n`` runs
    with standard deviation ``sd`` detects with probability ``power`` at level ``alpha``.

    Solved on the noncentral t distribution (``scipy.stats.nct``), not a normal
    approximation, so it is right for few runs: with 5 runs it is about 1.8 sd, with 10 about
    1.0 sd.
    """
    from scipy.optimize import brentq
    from scipy.stats import nct
    from scipy.stats import t as student

    if n < 2:
        raise ValueError(f"a detectable effect needs at least 2 runs, got {n}")
    if not (0 < alpha < 1 and 0 < power < 1):
        raise ValueError(f"alpha and power must lie in (0, 1), got {alpha}, {power}")
    df = n - 1
    crit = student.ppf(1 - alpha / 2, df)

    def shortfall(d: float) -> float:
        nc = d * np.sqrt(n)
        upper, lower = nct.sf(crit, df, nc), nct.cdf(-crit, df, nc)
        upper = (1.0 if nc > crit else 0.0) if np.isnan(upper) else upper  # far tails of nct
        return upper + (0.0 if np.isnan(lower) else lower) - power

    hi = 1.0
    while shortfall(hi) < 0:  # widen the bracket until the power is reached
        hi *= 2
    return float(brentq(shortfall, 1e-9, hi) * sd)


def detectable_of(e: Estimate) -> float | None:
    """The smallest effect (from 0, in ``e``'s units) that the runs behind ``e`` detect with
    80 % power at α = 0.05 (:func:`detectable_effect`), with the spread read back from the
    width of its interval: sd = half-width · √n / c, where c is the t quantile (n - 1 degrees
    of freedom) for a Student-t interval and 1.96 otherwise. An approximation for intervals
    that are neither (a Welch interval counts as t on the smaller arm). ``None`` below 2
    runs."""
    from scipy.stats import norm, t

    if e.n < 2:
        return None
    half = (e.high - e.low) / 2
    if half <= 0:
        return 0.0
    crit = t.ppf(0.975, e.n - 1) if e.method.startswith("t") else norm.ppf(0.975)
    return detectable_effect(half * math.sqrt(e.n) / crit, e.n)


def _groups(groups: list, name: str) -> list[np.ndarray]:
    gs = [np.asarray(g, dtype=float).reshape(-1) for g in groups]
    if not gs or any(g.size == 0 for g in gs):
        raise ValueError(f"{name} needs at least one group, none of them empty")
    return gs


def _nested_means(gs: list[np.ndarray], n_boot: int, rng: np.random.Generator) -> np.ndarray:
    """``n_boot`` means of group means, resampling the groups, then each drawn group's runs."""
    k = len(gs)
    pick = rng.integers(0, k, size=(n_boot, k))
    boots = np.empty(n_boot)
    for b in range(n_boot):
        means = [gs[i][rng.integers(0, gs[i].size, gs[i].size)].mean() for i in pick[b]]
        boots[b] = np.mean(means)
    return boots


def _check_confidence(confidence: float) -> float:
    if not 0 < confidence < 1:
        raise ValueError(f"confidence must be in (0, 1), got {confidence}")
    return (1 - confidence) / 2


def hierarchical_bootstrap(
    groups: list,
    *,
    n_boot: int = 10_000,
    confidence: float = 0.95,
    seed: int = 0,
) -> Estimate:
    """Percentile CI of the mean of runs nested in groups (e.g. PPO seeds on each of several
    trained encoders), resampled at both levels: the groups with replacement, then the runs
    of each drawn group with replacement.

    A run-level bootstrap treats every run as independent and is too narrow when the groups
    differ (runs on the same encoder share its quality); this one is not. The point estimate is
    the mean of the group means, so each group weighs the same. ``groups`` is a list of 1-D
    arrays, one per group."""
    gs = _groups(groups, "hierarchical_bootstrap")
    a = _check_confidence(confidence)
    point = float(np.mean([g.mean() for g in gs]))
    boots = _nested_means(gs, n_boot, np.random.default_rng(seed))
    lo, hi = np.quantile(boots, [a, 1 - a])
    return Estimate(point, float(lo), float(hi), sum(g.size for g in gs), "hierarchical bootstrap")


def hierarchical_bootstrap_diff(
    groups_a: list,
    groups_b: list,
    *,
    n_boot: int = 10_000,
    confidence: float = 0.95,
    seed: int = 0,
) -> Estimate:
    """:func:`hierarchical_bootstrap` of the difference of two independent arms' means (arm a
    minus arm b), each arm resampled at both of its levels on its own. Its ``n`` is the smaller
    arm's number of runs."""
    ga = _groups(groups_a, "hierarchical_bootstrap_diff")
    gb = _groups(groups_b, "hierarchical_bootstrap_diff")
    a = _check_confidence(confidence)
    rng = np.random.default_rng(seed)
    boots = _nested_means(ga, n_boot, rng) - _nested_means(gb, n_boot, rng)
    point = float(np.mean([g.mean() for g in ga]) - np.mean([g.mean() for g in gb]))
    lo, hi = np.quantile(boots, [a, 1 - a])
    n = min(sum(g.size for g in ga), sum(g.size for g in gb))
    return Estimate(point, float(lo), float(hi), n, "hierarchical bootstrap")


def welch_t_diff(a: np.ndarray, b: np.ndarray, *, confidence: float = 0.95) -> Estimate:
    """Welch's t-interval of mean(a) - mean(b) over runs, every run counted as independent:
    the plain interval to give beside a nested one."""
    from scipy.stats import ttest_ind

    a, b = np.asarray(a, dtype=float).reshape(-1), np.asarray(b, dtype=float).reshape(-1)
    if min(a.size, b.size) < 2:
        raise ValueError(f"welch_t_diff needs two runs per arm, got {a.size} and {b.size}")
    _check_confidence(confidence)
    res = ttest_ind(a, b, equal_var=False).confidence_interval(confidence)
    m = float(a.mean() - b.mean())
    return Estimate(m, float(res.low), float(res.high), int(min(a.size, b.size)), "welch")


def t_over_groups(groups: list, *, confidence: float = 0.95) -> Estimate:
    """Student-t CI over the group means (one value per group, e.g. per trained encoder): the
    interval of the mean of groups when the groups are the independent units. Its ``n`` is the
    number of groups."""
    means = np.asarray([np.mean(np.asarray(g, dtype=float)) for g in groups])
    return dataclasses.replace(t_interval(means, confidence=confidence), method="t over groups")
