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
from collections.abc import Mapping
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
