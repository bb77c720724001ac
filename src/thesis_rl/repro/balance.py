"""The VAE/GAN's balance trials (``tools/vaegan_trials.py``) as a table, with the four targets
a reading must meet before long runs are spent on it (§4.3.1; the same targets on CarRacing and
on dSprites):

- its reconstructions carry at most :data:`SPECKLE_LIMIT` times the frames' own speckle (what
  a 3 × 3 median filter removes);
- its pixel error is at most :data:`MSE_LIMIT` times the VAE's trained the same way;
- its discriminator steps in at least :data:`ACTIVE_SHARE` of the steps of the second half;
- it is neither always right nor always wrong: its mean accuracy lies in :data:`ACC_RANGE`.
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np
import pandas as pd

SPECKLE_LIMIT = 2.0
"""At most twice the frames' own speckle (ours)."""
MSE_LIMIT = 1.5
"""At most 1.5 times the VAE's pixel error (ours)."""
ACTIVE_SHARE = 0.5
"""The discriminator steps in at least half the steps (ours)."""
ACC_RANGE = (0.05, 0.95)
"""Its mean accuracy on real, reconstructed and sampled images (ours)."""

REFERENCE = "vae_reference"
"""The row of the VAE trained the same way, which the MSE target is read against."""


def load_trials(path: str | os.PathLike) -> dict[str, dict[str, Any]]:
    """The rows of a trials file, by reading name; ``{}`` where there is no file yet."""
    from pathlib import Path

    p = Path(path)
    return json.loads(p.read_text())["rows"] if p.exists() else {}


def trial_table(
    rows: Mapping[str, Mapping[str, Any]], chosen: Mapping[str, Any] | None = None
) -> pd.DataFrame:
    """One row per VAE/GAN reading of ``rows`` (:func:`load_trials`; the VAE reference left
    out): its MSE over the VAE's, speckle, edge fidelity, the discriminator's share of steps
    and mean accuracy, and whether it meets all four targets. The reading whose overrides are
    ``chosen`` is marked ◀."""
    vae_mse = rows.get(REFERENCE, {}).get("mse_ratio", np.nan)
    table = {}
    for name, r in rows.items():
        if name == REFERENCE:
            continue
        acc = float(np.mean([r["acc_real"], r["acc_rec"], r["acc_gen"]]))
        row = {
            "MSE ÷ VAE's": r["mse_ratio"] / vae_mse,
            "speckle ×": r["speckle_ratio"],
            "edge fidelity": r["edge_fidelity"],
            "D stepped": r["dis_share"],
            "D accuracy": acc,
        }
        row["passes"] = bool(
            row["speckle ×"] <= SPECKLE_LIMIT
            and row["MSE ÷ VAE's"] <= MSE_LIMIT
            and row["D stepped"] >= ACTIVE_SHARE
            and ACC_RANGE[0] <= acc <= ACC_RANGE[1]
        )
        mark = " ◀" if chosen is not None and dict(r["overrides"]) == dict(chosen) else ""
        table[name + mark] = row
    out = pd.DataFrame.from_dict(table, orient="index")
    out.index.name = "reading (changes from Algorithm 2)"
    return out


def gan_activity(history: Mapping[str, Any]) -> dict[str, float]:
    """A VAE/GAN's discriminator over the second half of its training ``history``: its share of
    steps (:func:`thesis_rl.representation.generative.update_shares`) and its mean accuracy on
    real, reconstructed and sampled images (NaN where the history did not log them), as the
    columns ``dis_share``, ``acc_real``, ``acc_rec`` and ``acc_gen`` of a trials row."""
    from thesis_rl.representation import generative as gen

    late = slice(len(history["step"]) // 2, None)
    out = {"dis_share": float(gen.update_shares(history)["dis"][late].mean())}
    for k in ("acc_real", "acc_rec", "acc_gen"):
        out[k] = float(np.mean(np.asarray(history[k], float)[late])) if k in history else np.nan
    return out


def reconstruction_scores(model: Any, images: np.ndarray) -> dict[str, float]:
    """The image columns of a trials row (``mse_ratio``, ``speckle_ratio``, ``edge_fidelity``;
    :func:`thesis_rl.representation.image_quality.summary`) of ``model``'s reconstructions of
    ``images`` (N, C, 64, 64) in [0, 1] from their posterior means. Grey images (C = 1) are
    read as three equal channels."""
    from thesis_rl.representation import generative as gen
    from thesis_rl.representation.image_quality import summary

    rec = gen.decode(model.decoder, gen.encode(model.encoder, images))
    rgb = [np.repeat(a.transpose(0, 2, 3, 1), 3 // a.shape[1], -1) for a in (images, rec)]
    scores = summary(*rgb)
    return {k: scores[k] for k in ("mse_ratio", "speckle_ratio", "edge_fidelity")}


def ranked_vaegan(representations: Iterable[str]) -> str:
    """Which of the scored dSprites VAE/GANs the verdicts rank: the first of
    :data:`thesis_rl.repro.settings.DSPRITES_RANKED_VAEGAN` among ``representations`` (the
    names in a metric score table). A :class:`ValueError` names them where neither is."""
    from thesis_rl.repro.settings import DSPRITES_RANKED_VAEGAN

    names = set(representations)
    for name in DSPRITES_RANKED_VAEGAN:
        if name in names:
            return name
    raise ValueError(
        f"no VAE/GAN among the scored representations {sorted(names)}; "
        f"expected one of {DSPRITES_RANKED_VAEGAN}"
    )


D_BAND = (0.55, 0.95)
"""The discriminator check's band (ours): over the last fifth of training, a discriminator in
the game tells real from fake frames (balanced accuracy) better than chance and worse than
always."""
LATE = 0.2
"""The share of training, by logged steps, that the discriminator check reads."""
SHARE_FLOOR = 0.1
"""The discriminator check's floor (ours): over the last fifth of training, at least a tenth of
the decoder's gradient comes through the discriminator (``d_grad_share``), or the decoder is a
pixel-weighted VAE's with a negligible adversary."""


def discriminator_check(
    history: Mapping[str, Any], band=D_BAND, late: float = LATE, floor: float = SHARE_FLOOR
) -> dict:
    """Is the VAE/GAN's discriminator in the game over the last ``late`` of its ``history``?

    Its balanced accuracy, the mean of its accuracy on real frames and on fake ones (half
    reconstructed, half sampled), each measured on the step's fresh batch before the step, must
    lie inside ``band``; and it must have stepped in at least :data:`ACTIVE_SHARE` of those
    steps (a frozen discriminator fails whatever its accuracy). ``margin``, positive when it
    passes, is the distance to the band's nearer edge (negative outside it, and -1 when the
    discriminator did not step enough); ``reason`` says why it fails.

    Where the history logs ``d_grad_share`` (runs trained since it was logged), its late mean
    (``grad_share``) must also reach ``floor``, and ``margin`` is the smaller of the two margins;
    elsewhere ``grad_share`` is NaN and ``share_recorded`` False: that half is not checked."""
    from thesis_rl.representation import generative as gen

    missing = [k for k in ("acc_real", "acc_rec", "acc_gen") if k not in history]
    if missing:
        raise ValueError(f"the history has no {missing} columns: not a VAE/GAN's that logs them")
    steps = np.asarray(history["step"], float)
    sel = steps >= steps[-1] - late * (steps[-1] - steps[0])
    acc = {
        k: float(np.mean(np.asarray(history[k], float)[sel]))
        for k in ("acc_real", "acc_rec", "acc_gen")
    }
    balanced = 0.5 * (acc["acc_real"] + 0.5 * (acc["acc_rec"] + acc["acc_gen"]))
    stepped = float(np.asarray(gen.update_shares(history)["dis"], float)[sel].mean())
    margin = min(balanced - band[0], band[1] - balanced)
    shares = np.asarray(history.get("d_grad_share", [np.nan] * len(steps)), float)[sel]
    recorded = bool(np.isfinite(shares).any())
    share = float(np.nanmean(shares)) if recorded else float("nan")
    out = {**acc, "balanced": balanced, "stepped": stepped, "grad_share": share}
    out["share_recorded"] = recorded
    if stepped < ACTIVE_SHARE:
        return {
            **out,
            "margin": -1.0,
            "passed": False,
            "reason": f"it stepped in {stepped:.0%} of the late steps",
        }
    reason = (
        "passed"
        if margin > 0
        else (f"balanced accuracy {balanced:.3f} outside [{band[0]}, {band[1]}]")
    )
    if recorded and share - floor < margin:  # the gradient share is the binding half
        margin = share - floor
        if margin <= 0:
            reason = f"its share of the decoder's gradient is below the {floor:.0%} floor"
    return {**out, "margin": float(margin), "passed": bool(margin > 0), "reason": reason}
