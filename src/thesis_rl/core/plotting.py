"""Plotting helpers shared by the chapters: learning curves as a mean with a band across runs."""

from __future__ import annotations

import numpy as np


def mean_band(runs: np.ndarray, band: str = "ci95") -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mean over axis 0 of ``runs`` (runs x points) and a band: ``ci95`` (normal approx. of the
    mean's 95 % CI), ``std`` (one standard deviation) or ``minmax``."""
    runs = np.asarray(runs, dtype=float)
    if runs.ndim != 2:
        raise ValueError(f"runs must be 2-D (runs x points), got shape {runs.shape}")
    mean = runs.mean(axis=0)
    if band == "ci95":
        half = (
            1.96 * runs.std(axis=0, ddof=1) / np.sqrt(runs.shape[0])
            if runs.shape[0] > 1
            else 0 * mean
        )
        return mean, mean - half, mean + half
    if band == "std":
        sd = runs.std(axis=0)
        return mean, mean - sd, mean + sd
    if band == "minmax":
        return mean, runs.min(axis=0), runs.max(axis=0)
    raise ValueError(f"band must be 'ci95', 'std' or 'minmax', got {band!r}")


def plot_mean_band(
    ax, x, runs, *, label: str, band: str = "ci95", color=None, alpha: float = 0.2, **kwargs
):
    """Plot the mean of ``runs`` against ``x`` with a shaded band; returns the line."""
    mean, lo, hi = mean_band(runs, band)
    (line,) = ax.plot(x, mean, label=label, color=color, **kwargs)
    ax.fill_between(x, lo, hi, color=line.get_color(), alpha=alpha, linewidth=0)
    return line
