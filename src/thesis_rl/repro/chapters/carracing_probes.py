"""Chapter 4.2's readings of the codes (``book/04b_carracing.md``): the probes' table of what each
code reads (:func:`probe_tables`), the numbers the prose quotes of them (:func:`probe_values`),
and the table of the grid's encoders seed by seed (:func:`encoder_rows`,
:func:`encoder_table`).

``probes`` maps each code's name to one ``latent_probes.probe_all`` result per rollout split
(``label -> {score: value}``), ``quality`` each map's name to one ``latent_probes.map_quality``
result per split."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

PROBE_ROWS = {
    ("curve", "knn_balanced_accuracy"): "curve, k-NN",
    ("curve", "linear_balanced_accuracy"): "curve, linear",
    ("on_road", "knn_balanced_accuracy"): "on road, k-NN",
    ("speed", "knn_r2"): "speed R², k-NN",
    ("speed", "linear_r2"): "speed R², linear",
    ("speed_pair", "knn_r2"): "speed R², 2 frames, k-NN",
    ("speed_pair", "linear_r2"): "speed R², 2 frames, lin.",
    ("speed_stack4", "knn_r2"): "speed R², 4 frames, k-NN",
    ("speed_stack4", "linear_r2"): "speed R², 4 frames, lin.",
    ("heading_error", "knn_r2"): "heading R², k-NN",
    ("curvature_ahead", "knn_r2"): "curvature R², k-NN",
    ("curvature_ahead", "linear_r2"): "curvature R², linear",
}
"""(label, score) -> the probe table's row"""
SHORT = {
    "random encoder": "untrained",
    "pixel thumbnail": "thumbnail",
    "ground-truth state": "state",
}
"""the controls' short names in the probe table"""
CONTROLS = {"rand": "random encoder", "thumb": "pixel thumbnail", "state": "ground-truth state"}
"""the prose's keys of the three controls"""
STACKS = ("speed_pair", "speed_stack4")
"""the labels read from two and from four consecutive codes side by side"""


def per_seed(probes: Mapping[str, Sequence[Mapping]], name: str, lab: str, key: str) -> np.ndarray:
    """One probe score of one code, per rollout split."""
    return np.array([p[lab][key] for p in probes[name]])


def mean_of(probes, name: str, lab: str, key: str) -> float:
    """The mean over rollout splits of one probe score of one code (NaN where none is finite)."""
    x = per_seed(probes, name, lab, key)
    return float(np.nanmean(x)) if np.isfinite(x).any() else float("nan")


def split_cell(x: np.ndarray, n_boot: int) -> str:
    """Mean ± half-width of the 95 % CI over rollout splits ("n/a" where none is finite)."""
    from thesis_rl.core import stats

    x = x[np.isfinite(x)]
    if not len(x):
        return "n/a"
    e = stats.ci(x, n_boot=n_boot)
    return f"{e.value:.2f} ± {(e.high - e.low) / 2:.2f}"


def probe_tables(probes, quality, n_boot: int, split_seeds: int):
    """What each code reads, one column per code (:data:`PROBE_ROWS`), and the maps' separation
    of curve vs straight, with the values the prose quotes: which representation reads each
    label best (``best_readers``), the same without the state (``best_from_frames``) and a
    sentence (``readers_text``). Returns ``(probe_table, map_table, values)``."""
    import pandas as pd

    from thesis_rl.repro import report

    probe_table = pd.DataFrame(
        {
            SHORT.get(name, name): {
                row: split_cell(per_seed(probes, name, lab, key), n_boot)
                for (lab, key), row in PROBE_ROWS.items()
            }
            for name in probes
        }
    )
    probe_table.index.name = f"mean ± 95 % CI ({split_seeds} splits)"
    mean_scores = {
        SHORT.get(name, name): {
            row: float(np.nanmean(per_seed(probes, name, lab, key)))
            if np.isfinite(per_seed(probes, name, lab, key)).any()
            else np.nan
            for (lab, key), row in PROBE_ROWS.items()
        }
        for name in probes
    }
    from_frames = report.best_readers({k: v for k, v in mean_scores.items() if k != "state"})
    state_best = all(  # the state reads every label at least as well
        not np.isfinite(s) or all(not v[row] > s for v in mean_scores.values())
        for row, s in mean_scores["state"].items()
    )
    values = {
        "best_readers": report.best_readers(mean_scores),
        "best_from_frames": from_frames,
        "readers_text": (
            "The ground-truth state reads every label best; of what a frame gives, "
            f"label by label (seed 0): {from_frames}"
            if state_best
            else f"Label by label (seed 0): {report.best_readers(mean_scores)}"
        )
        + ".",
    }
    map_table = pd.DataFrame(
        {
            name: {
                "silhouette (curve vs straight)": f"{q[0]['silhouette']:.3f}" if q else "n/a",
                "map k-NN balanced accuracy": split_cell(
                    np.array([x["knn_balanced_accuracy"] for x in q]), n_boot
                ),
            }
            for name, q in quality.items()
        }
    ).T
    return probe_table, map_table, values


def _than_thumbnail(e) -> str:
    if e.low > 0:
        return "better than the thumbnail"
    if e.high < 0:
        return "worse than the thumbnail"
    return "neither better nor worse (the interval holds 0)"


def probe_values(probes, quality, models: Mapping[str, str], readings: Mapping[str, Any]):
    """The numbers the prose quotes of the probes, for the models (``key -> name``) and the
    controls (:data:`CONTROLS`): curve k-NN accuracy, speed R² from one code and the best from
    two or four, curvature R²; the curve difference (``readings["curve_diff"]``), each model's
    margin over the thumbnail (``readings["beats_thumbnail"]``) in words, the silhouettes and
    the maps' difference (``readings["map_diff"]``, ``None`` with one class only)."""
    from thesis_rl.repro import report

    out: dict[str, Any] = {}
    for k, name in {**models, **CONTROLS}.items():
        out[f"curve_knn_{k}"] = mean_of(probes, name, "curve", "knn_balanced_accuracy")
        out[f"speed_r2_{k}"] = mean_of(probes, name, "speed", "knn_r2")
        for lab in STACKS:
            out[f"{lab}_{k}"] = max(
                mean_of(probes, name, lab, key) for key in ("knn_r2", "linear_r2")
            )
        out[f"curvature_r2_{k}"] = mean_of(probes, name, "curvature_ahead", "knn_r2")
    out |= report.estimate_fields("curve_diff", readings["curve_diff"])
    beats = readings["beats_thumbnail"]
    for k, name in models.items():
        out[f"beats_thumb_{k}"] = report.interval_text(beats[name], ".3f")
    words = "; ".join(
        f"the {n}'s codes read the curve {_than_thumbnail(e)}" for n, e in beats.items()
    )
    passed = any(e.low > 0 for e in beats.values())
    out["thumb_text"] = (
        words[0].upper()
        + words[1:]
        + (
            "."
            if passed
            else ": what this probe finds in the trained codes, 192 raw pixels already show."
        )
    )
    best_stack = max(  # the best R² from 2 or 4 frames of a code not the state
        mean_of(probes, n, lab, key)
        for n in probes
        if n != "ground-truth state"
        for lab in STACKS
        for key in ("knn_r2", "linear_r2")
    )
    out["pair_text"] = (
        "No code of two or four frames reads the speed (R² at most "
        f"{best_stack:.2f}): this label does not separate the codes from "
        "the pixels."
        if best_stack < 0.2
        else ""
    )
    sil = {k: (q[0]["silhouette"] if q else float("nan")) for k, q in quality.items()}
    out["sil_vae"], out["sil_vaegan"] = float(sil["VAE"]), float(sil["VAE/GAN"])
    map_diff = readings["map_diff"]
    out["map_diff_text"] = (
        "not measured (one class only)"
        if map_diff is None
        else report.interval_text(map_diff, ".3f")
    )
    return out


SHOWN = {  # encoder_rows' measures, by the table's short names
    "MSE ÷ mean frame's": "MSE ÷ frame",
    "edge fidelity": "edge",
    "speckle ×": "speckle ×",
    "flat noise (×1e-3)": "flat (10⁻³)",
    "active dims": "active",
    "KL (nats)": "KL (nats)",
    "D stepped": "D stepped",
    "fall, last quarter": "fall, last ¼",
    "plateau": "plateau",
}
"""the encoder table's columns: :func:`encoder_rows`' measures by their short names"""


def encoder_rows(enc_grid: Mapping[str, Mapping[int, Any]], rollouts, stride: int):
    """Every stored encoder of the grid (``kind -> seed -> stem``) scored on the held-out
    ``rollouts`` (every ``stride``-th frame, ``latent_runs.encoder_summary``), with its training
    history. Returns ``(rows, histories)``, both keyed ``(kind, seed)``."""
    from thesis_rl.core.results import load_run
    from thesis_rl.repro import latent_runs

    rows, hist = {}, {}
    for model, seeds in enc_grid.items():
        for s, stem in seeds.items():
            r = latent_runs.encoder_summary(stem, rollouts, stride)
            p = r["plateau"]
            hist[(model, s)] = load_run(f"{stem}.json.gz").table
            rows[(model, s)] = {
                "updates": r["updates"],
                "MSE ÷ mean frame's": r["mse_ratio"],
                "edge fidelity": r["edge_fidelity"],
                "speckle ×": r["speckle_ratio"],
                "flat noise (×1e-3)": 1e3 * r["flat_noise"],
                "active dims": r["active_dims"],
                "KL (nats)": r["total_kl"],
                "D stepped": r["dis_share"],
                "fall, last quarter": p["fall"] if p else np.nan,
                "plateau": ("reached" if p["reached"] else "not reached") if p else "n/a",
            }
    return rows, hist


def encoder_table(rows: Mapping[tuple[str, int], Mapping[str, Any]], updates: int):
    """One row per stored encoder (:data:`SHOWN`), and the values the prose quotes: the
    encoders' updates and how many reached their plateau. Returns ``(table, values)``."""
    import pandas as pd

    from thesis_rl.repro import encoder_grid

    table = (
        pd.DataFrame.from_dict(
            {
                f"{encoder_grid.KIND_NAME[m]} s{s}": {
                    short: {"reached": "yes", "not reached": "no"}.get(row[k], row[k])
                    for k, short in SHOWN.items()
                }
                for (m, s), row in rows.items()
            },
            orient="index",
        )
        .astype(object)
        .fillna("")
    )
    table.index.name = "encoder"
    n_flat = sum(r["plateau"] == "reached" for r in rows.values())
    values = {"encoder_updates": f"{updates:,}", "encoders_plateau": f"{n_flat} of {len(rows)}"}
    return table.map(lambda v: round(v, 3) if isinstance(v, float) else v), values


FORWARD_KINDS = ("vae", "vaegan_balanced")
"""the kinds whose codes Fig. 5.5's forward model reads"""


def grid_readings(enc_grid, codes, rollouts, sub, sub_labels, split_seeds: int, fw: Mapping):
    """Every encoder of the grid (``kind -> seed -> stem``) read alike: the curve-ahead probes'
    balanced accuracy on its codes of the probes' frames ``sub`` (``encoder_grid.curve_scores``),
    its margin over the pixel thumbnail, and for :data:`FORWARD_KINDS` the forward model's
    one-step error over copy-last's. Training seed 0 reuses the page's ``codes`` and Fig. 5.5's
    own ratio; ``fw`` holds ``ratio`` (Fig. 5.5's, by (name, k)), ``k1``, ``actions``, ``train``
    and ``test`` (rollout indices), ``cfg``, ``horizons`` and ``context``. Returns
    ``{(kind, seed): readings}``."""
    from thesis_rl.representation import generative as gen
    from thesis_rl.representation import latent
    from thesis_rl.representation import latent_probes as lp
    from thesis_rl.repro import encoder_grid

    thumb_curve = encoder_grid.curve_scores(
        np.concatenate(codes["pixel thumbnail"])[sub], sub_labels, split_seeds
    )
    k1 = fw["k1"]
    out = {}  # (kind, seed) -> this encoder's readings
    for kind, seeds in enc_grid.items():
        for s, stem in seeds.items():
            name = encoder_grid.KIND_NAME[kind]
            z = (
                codes[name]
                if s == 0
                else lp.encode_rollouts(
                    latent.PixelEncoder(gen.load_trained(stem).encoder, name), rollouts
                )
            )
            curve = encoder_grid.curve_scores(np.concatenate(z)[sub], sub_labels, split_seeds)
            out[(kind, s)] = {
                "curve, 10-NN": curve["knn"],
                "curve, linear": curve["linear"],
                "over thumbnail": encoder_grid.thumbnail_margin(curve, thumb_curve),
                f"forward ÷ copy, k={k1}": np.nan
                if kind not in FORWARD_KINDS
                else fw["ratio"][(name, k1)].value
                if s == 0  # Fig. 5.5's own
                else encoder_grid.forward_ratio(
                    z,
                    fw["actions"],
                    fw["train"],
                    fw["test"],
                    fw["cfg"],
                    horizon=k1,
                    horizons=fw["horizons"],
                    context=fw["context"],
                ),
            }
    return out


def grid_table(grid_read):
    """The readings of :func:`grid_readings`, one row per encoder ("<kind> s<seed>"); a
    reading not measured shows as "–"."""
    import pandas as pd

    from thesis_rl.repro import encoder_grid

    rows = {f"{encoder_grid.KIND_NAME[k]} s{s}": row for (k, s), row in grid_read.items()}
    return pd.DataFrame.from_dict(rows, orient="index").round(3).astype(object).fillna("–")
