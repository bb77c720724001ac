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
from collections.abc import Sequence
from typing import Any

import numpy as np

from thesis_rl.repro.recipes import HEALTH_READINGS

HEALTH_COLUMNS = ("approx_kl", "clip_fraction", "obs_rms", "obs_max", "value_loss")
"""the per-update curve columns the table summarises"""
CLIP_HEALTHY = 0.3
"""a clip fraction at most this (averaged over the updates) counts as healthy (ours: public PPO
runs on CarRacing and MuJoCo report 0.1 to 0.3 at eps = 0.1 to 0.2)"""


def load_readings(
    folder: str | os.PathLike, names: Sequence[str], scale: str = "paper"
) -> dict[str, Any]:
    """The stored seed-0 runs of the readings ``names`` in ``folder``, by name (a health or a
    budget reading of :mod:`thesis_rl.repro.recipes`); those not stored yet are left out."""
    from thesis_rl.core.results import load_run, run_exists
    from thesis_rl.repro.latent_runs import run_path

    out = {}
    for name in names:
        path = run_path(folder, name, 0, scale)
        if run_exists(path):
            out[name] = load_run(path, required_columns=("end_step", "return", "length"))
    return out


def load_health(folder: str | os.PathLike, scale: str = "paper") -> dict[str, Any]:
    """The stored health runs in ``folder`` by reading name (those not stored are left out)."""
    return load_readings(folder, [name for name, _, _ in HEALTH_READINGS], scale)


def health_table(runs: dict[str, Any]):
    """One row per stored reading (a run, or a list of runs whose updates are pooled): its arm
    and what it changes (readings of :data:`~thesis_rl.repro.recipes.HEALTH_READINGS`; another
    name, such as a grid arm's, shows its runs' arm), the updates run, each
    :data:`HEALTH_COLUMNS` averaged over the updates (``obs_max``: the largest), and whether the
    clip fraction is healthy (:data:`CLIP_HEALTHY`). A curve from before the input scale was
    recorded shows NaN there."""
    import pandas as pd

    readings = {name: (arm, change) for name, arm, change in HEALTH_READINGS}
    rows = {}
    for name, group in runs.items():
        group = group if isinstance(group, (list, tuple)) else [group]
        curves = [r.meta["curve"] for r in group]
        arm, change = readings.get(name, (_arm_of(group[0]), {}))
        n = sum(len(c["update"]) for c in curves)
        stats = {}
        for col in HEALTH_COLUMNS:
            values = np.concatenate(
                [np.asarray(c.get(col, [np.nan] * len(c["update"])), float) for c in curves]
            )
            stats[col] = float(values.max() if col == "obs_max" else values.mean())
        rows[name] = {
            "arm": arm,
            "changes": ", ".join(f"{k} = {v}" for k, v in change.items()) or "nothing",
            "runs": len(group),
            "updates": n,
            **stats,
            "healthy": bool(stats["clip_fraction"] <= CLIP_HEALTHY),
        }
    table = pd.DataFrame.from_dict(rows, orient="index")
    table.index.name = "reading"
    return table


def _arm_of(run: Any) -> str:
    return str((run.meta.get("config") or {}).get("arm", "?"))


def health_text(table) -> str:
    """What the health check found, in sentences built from :func:`health_table`'s numbers (a
    table without every reading of :data:`~thesis_rl.repro.recipes.HEALTH_READINGS` says which
    are missing)."""
    missing = [name for name, _, _ in HEALTH_READINGS if name not in table.index]
    if missing:
        return f"The health check's runs are not all stored yet (missing: {', '.join(missing)})."
    r = table.to_dict(orient="index")

    def clip(name: str) -> str:
        return f"{r[name]['clip_fraction']:.2f}"

    def rms(name: str) -> str:
        return f"{r[name]['obs_rms']:.2f}"

    lr_ratio = r["vae_lr3e-4"]["clip_fraction"] / r["vae"]["clip_fraction"]
    shrink = r["vae"]["obs_rms"] / r["vae_calib10"]["obs_rms"]
    calib_moves = abs(r["vae"]["clip_fraction"] - r["vae_calib10"]["clip_fraction"])
    calibration = (
        f"So the calibration on one rollout was a defect: meant to give codes of unit spread, "
        f"it gave the VAE's {shrink:.1f} times the spread of ten rollouts, and a grid that "
        f"decides must standardise over more (LatentRLConfig.calibration_rollouts; the "
        f"stored grid above did not). "
        if shrink > 1.25
        else "The calibration on one rollout gave codes of about the spread of ten. "
    )
    rate = (
        f"The rest of the over-stepping is Table 4.1's learning rate acting on inputs of unit "
        f"scale, not a defect: Table 4.1 stays the primary reading, and each arm's clip "
        f"fraction is reported beside its return (above {CLIP_HEALTHY} is flagged)."
        if lr_ratio < 0.75 and calib_moves < 0.1
        else "Neither suspect alone accounts for the clip fraction; the check is inconclusive."
    )
    return (
        f"Standardising the VAE's codes over ten tracks brings their root mean square from "
        f"{rms('vae')} to {rms('vae_calib10')} (the largest from {r['vae']['obs_max']:.0f} to "
        f"{r['vae_calib10']['obs_max']:.0f}), and moves its clip fraction only from "
        f"{clip('vae')} to {clip('vae_calib10')}; the VAE/GAN's goes from {clip('vaegan')} to "
        f"{clip('vaegan_calib10')}. Lowering the learning rate to 3e-4 takes the VAE's to "
        f"{clip('vae_lr3e-4')} ({lr_ratio:.2f} times; approx-KL {r['vae']['approx_kl']:.4f} to "
        f"{r['vae_lr3e-4']['approx_kl']:.4f}). Across arms the clip fraction follows the "
        f"inputs' scale: {clip('state')} on the probes' five state variables (RMS "
        f"{rms('state')}), {clip('state_driving')} on the driving state (RMS "
        f"{rms('state_driving')}), {clip('blind')} for the blind agent, whose input is constant. "
        + calibration
        + rate
    )
