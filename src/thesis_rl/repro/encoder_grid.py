"""The grid's trained CarRacing encoders, read one by one (§4.3.1, Figs. 4.4-4.6; §5.2, Fig. 5.5).

Chapter 4's claims compare kinds of encoder: the VAE, the balanced VAE/GAN and the pixel-weighted
VAE of ``thesis-rl run ch4_encoders`` (three training seeds each). A number measured on one trained
model of each kind compares two networks, not two kinds; its interval over held-out rollouts covers
the test data and not the training run. So every such claim takes one number per trained encoder
and an interval over encoders (Student t, Welch's for a difference of kinds). This module holds the
per-encoder readings that are not reconstruction measures (those are
:func:`thesis_rl.repro.latent_runs.encoder_summary`'s): the curve-ahead probes of Figs. 4.5-4.6 and
the forward model's error of Fig. 5.5, and the interval of an equivalence margin.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from thesis_rl.core import stats
from thesis_rl.core.runfiles import run_stem, stored_path
from thesis_rl.repro.experiments import run_file
from thesis_rl.repro.settings import ENCODER_MODELS, ENCODER_SEEDS

KIND_NAME = {"vae": "VAE", "vaegan_balanced": "VAE/GAN", "vae_pixel": "pixel VAE"}
"""how the page names each encoder kind of the grid"""


def stored_encoders(
    store: str | os.PathLike,
    scale: str = "paper",
    kinds: Sequence[str] = ENCODER_MODELS,
    seeds: Sequence[int] = ENCODER_SEEDS,
) -> dict[str, dict[int, Path]]:
    """{kind: {seed: stem}} of the trained encoders stored under ``store``: those whose weights
    (``<stem>.pt``) and run file (``<stem>.json.gz``) are both there. Kinds with none are left
    out."""
    out: dict[str, dict[int, Path]] = {}
    for kind in kinds:
        for s in seeds:
            f = run_file(store, kind, scale, s)
            stem = Path(run_stem(f))
            if stored_path(f).exists() and Path(f"{stem}.pt").exists():
                out.setdefault(kind, {})[s] = stem
    return out


def complete(
    found: Mapping[str, Mapping[int, Any]], kinds: Sequence[str], seeds: Sequence[int]
) -> bool:
    """Whether every kind of ``kinds`` has every seed of ``seeds`` in ``found``."""
    return all(set(seeds) <= set(found.get(k, {})) for k in kinds)


def curve_scores(
    z: np.ndarray, labels: Mapping[str, np.ndarray], split_seeds: int, k: int = 10
) -> dict[str, float]:
    """Curve ahead vs straight read from codes ``z`` (N, d) by a k-NN and a linear probe
    (:func:`thesis_rl.representation.latent_probes.probe`), each balanced accuracy averaged over
    ``split_seeds`` 70/30 splits of the rollouts; NaN where a split's training rollouts hold one
    class only (a smoke run)."""
    from thesis_rl.representation import latent_probes as lp

    if split_seeds < 1:
        raise ValueError(f"split_seeds must be at least 1, got {split_seeds}")
    rows = []
    for s in range(split_seeds):
        try:
            p = lp.probe(z, labels["curve"], labels["rollout"], kind="binary", k=k, seed=s)
        except ValueError as exc:
            if "only one class" not in str(exc):
                raise
            p = {"knn_balanced_accuracy": np.nan, "linear_balanced_accuracy": np.nan}
        rows.append((p["knn_balanced_accuracy"], p["linear_balanced_accuracy"]))
    knn, linear = np.asarray(rows, dtype=float).T
    return {"knn": float(np.mean(knn)), "linear": float(np.mean(linear))}


def thumbnail_margin(code: Mapping[str, float], thumb: Mapping[str, float]) -> float:
    """How much better a code reads the curve than the pixel thumbnail: the smaller of the k-NN
    and the linear probe's margins (both :func:`curve_scores`), so a code beats the pixels only
    if it does on both."""
    return float(min(code["knn"] - thumb["knn"], code["linear"] - thumb["linear"]))


def forward_ratio(
    codes: Sequence[np.ndarray],
    actions: Sequence[np.ndarray],
    train: Sequence[int],
    test: Sequence[int],
    cfg: Any,
    *,
    horizon: int,
    context: int,
    horizons: Sequence[int] | None = None,
    seed: int = 0,
) -> float:
    """Fig. 5.5's reading of one encoder: a forward model
    (:func:`thesis_rl.representation.latent_forward.train_forward_model`) trained on the codes of
    rollouts ``train``, and its open-loop error ``horizon`` steps ahead over copy-last's on the
    rollouts ``test`` long enough to test (the ratio of the two mean errors; below 1: better than
    copying). ``horizons`` (default: ``horizon`` alone) sets which starts and rollouts are tested,
    as :func:`~thesis_rl.representation.latent_forward.prediction_errors` does: pass Fig. 5.5's
    horizons to score the same windows as its table."""
    from thesis_rl.representation import latent_forward as lf

    hs = tuple(horizons) if horizons else (horizon,)
    if horizon not in hs:
        raise ValueError(f"horizon {horizon} is not among horizons {hs}")
    model, _ = lf.train_forward_model(
        [codes[i] for i in train], [actions[i] for i in train], cfg, seed=seed
    )
    need = context + max(hs)
    per = [
        lf.prediction_errors(model, [codes[i]], [actions[i]], horizons=hs, context=context)
        for i in test
        if len(actions[i]) >= need
    ]
    if not per:
        raise ValueError(f"no test rollout has {need} decisions, the least this horizon needs")
    mse = np.array([[p[f"model_k{horizon}"], p[f"copy_k{horizon}"]] for p in per])
    return float(mse[:, 0].mean() / mse[:, 1].mean())


def equivalence_margin(log_ratio: stats.Estimate, margin: float) -> stats.Estimate:
    """``margin - |r - 1|`` for a ratio r whose logarithm has the interval ``log_ratio``: the
    image of that interval (positive: the two quantities lie within ``margin`` of each other).

    The map is not monotone, so its low end comes from the interval's end farther from r = 1 and
    its high end from the nearer one, or from r = 1 itself where the interval holds it."""
    if not margin > 0:
        raise ValueError(f"margin must be positive, got {margin}")

    def dev(x: float) -> float:
        return abs(float(np.exp(x)) - 1.0)

    ends = (dev(log_ratio.low), dev(log_ratio.high))
    nearest = 0.0 if log_ratio.low <= 0 <= log_ratio.high else min(ends)
    return stats.Estimate(
        margin - dev(log_ratio.value),
        margin - max(ends),
        margin - nearest,
        log_ratio.n,
        log_ratio.method,
    )
