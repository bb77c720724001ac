"""Is Fig. 4.9's learner healthy? The health check's runs (``thesis-rl run ch4_health``) read as
one table: per reading, how far each PPO update moved the policy (approx-KL, clip fraction),
against the scale of the inputs it saw.

PPO's clipped objective keeps an update near the policy that collected the data only while the
ratio r = pi_new / pi_old stays inside [1 - eps, 1 + eps]; with Table 4.1's eps = 0.1, a clip
fraction above about a half means most of the batch was pushed past the clip within the update's
10 epochs, and the objective no longer says where the policy went. A step of gradient descent on
the first layer moves its pre-activations by an amount that grows with the square of the inputs'
scale, so inputs several times larger than an arm's neighbours make its updates several times
larger at the same learning rate. The readings of :data:`~thesis_rl.repro.recipes.HEALTH_READINGS`
change one suspect at a time."""

from __future__ import annotations

import os
from typing import Any

import numpy as np

from thesis_rl.repro.recipes import HEALTH_READINGS

HEALTH_COLUMNS = ("approx_kl", "clip_fraction", "obs_rms", "obs_max", "value_loss")
"""the per-update curve columns the table summarises"""
CLIP_HEALTHY = 0.3
"""a clip fraction at most this (averaged over the updates) counts as healthy (ours: public PPO
runs on CarRacing and MuJoCo report 0.1 to 0.3 at eps = 0.1 to 0.2)"""


def load_health(folder: str | os.PathLike, scale: str = "paper") -> dict[str, Any]:
    """The stored health runs in ``folder`` by reading name (those not stored are left out)."""
    from thesis_rl.core.results import load_run, run_exists
    from thesis_rl.repro.latent_runs import run_path

    out = {}
    for name, _, _ in HEALTH_READINGS:
        path = run_path(folder, name, 0, scale)
        if run_exists(path):
            out[name] = load_run(path, required_columns=("end_step", "return", "length"))
    return out


def health_table(runs: dict[str, Any]):
    """One row per stored reading: its arm and what it changes, the updates run, each
    :data:`HEALTH_COLUMNS` averaged over the updates (``obs_max``: the largest), and whether the
    clip fraction is healthy (:data:`CLIP_HEALTHY`). A curve from before the input scale was
    recorded shows NaN there."""
    import pandas as pd

    readings = {name: (arm, change) for name, arm, change in HEALTH_READINGS}
    rows = {}
    for name, run in runs.items():
        arm, change = readings[name]
        curve = run.meta["curve"]
        n = len(curve["update"])
        stats = {}
        for col in HEALTH_COLUMNS:
            values = np.asarray(curve.get(col, [np.nan] * n), float)
            stats[col] = float(values.max() if col == "obs_max" else values.mean())
        rows[name] = {
            "arm": arm,
            "changes": ", ".join(f"{k} = {v}" for k, v in change.items()) or "nothing",
            "updates": n,
            **stats,
            "healthy": bool(stats["clip_fraction"] <= CLIP_HEALTHY),
        }
    table = pd.DataFrame.from_dict(rows, orient="index")
    table.index.name = "reading"
    return table
