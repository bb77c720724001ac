"""Chapter 4.1 (``book/04a_dsprites.md``): disentanglement on dSprites, read from its stored models
and metric scores.

The page trains (at ``smoke``) or loads (at ``book``) the models and shows them; what it reads
and tabulates is gathered here: the models' provenance, whether their discriminators play, how
much of the image each code keeps, the metric scores and their tables, the paired comparisons
(:func:`paired`, :func:`ranking`), the known result on the longer models, the scores at
disentanglement_lib's sizes and on the first, undertrained models. Its claims are in
:mod:`thesis_rl.repro.chapters.dsprites_claims`."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

METRIC_COLS = {
    "higgins_accuracy": "Higgins (acc.)",
    "factorvae": "FactorVAE",
    "mig": "MIG",
    "dci_disentanglement": "DCI D",
}
"""score column -> the metric's name in the page's tables"""
SANITY = ("ground truth", "random projection", "noise", "constant")
"""the sanity encoders, whose answers are known, in the tables' order"""
PIXEL_READING = "VAE/GAN + pixel term"
"""the name of Algorithm 2's second reading, with a pixel reconstruction term"""
LONGER = {"vae_beta1_paper_s0": "VAE, 5 passes", "vae_beta4_paper_s0": "β-VAE, 5 passes"}
"""the 37,000-update models of the known result (``thesis-rl run dsprites --scale paper``)"""
PLAIN, BETA = LONGER.values()


def values(frame, rep: str, col: str) -> np.ndarray:
    """One representation's scores in ``col``, one per metric seed."""
    return frame.loc[frame.representation == rep, col].to_numpy()


def cell(x) -> str:
    """A table cell: the mean of ``x`` with its 95 % interval (``stats.ci``)."""
    from thesis_rl.core import stats
    from thesis_rl.repro.report import interval_text

    return interval_text(stats.ci(x), ".3f")


def paired(scores, col: str, a: str, b: str):
    """``a`` − ``b`` in metric ``col``, paired by metric seed (95 % CI)."""
    from thesis_rl.core import stats

    wide = scores.pivot(index="seed", columns="representation", values=col)
    return stats.ci_diff(wide[a].to_numpy(), wide[b].to_numpy(), paired=True)


def ranking(e) -> str:
    """What a VAE − VAE/GAN interval says: which is better, or no clear difference."""
    if e.low > 0:
        return "VAE better"
    return "VAE/GAN better" if e.high < 0 else "no clear difference"


def provenance(models, names: Mapping[str, str], model_runs, n_images: int, ranked: str):
    """Each model's budget and configuration (one column per model once transposed), with its
    command and train time where it was loaded from a run file (``model_runs``; ``None`` where
    the page trained it), and the values the prose quotes: ``model_resumes``, ``vae_steps``,
    ``vaegan_steps`` (of the ``ranked`` VAE/GAN) and ``train_minutes``. Returns
    ``(table, values)``."""
    import pandas as pd

    from thesis_rl.repro import report

    table = pd.DataFrame(
        {
            names[n]: report.training_budget(
                models[n].cfg, n_images, "passes over dSprites", beta=True
            )
            for n in names
        }
    ).T
    if model_runs is not None:
        meta = {n: model_runs[n].meta for n in names}
        table["command"] = [meta[n]["command"] for n in names]
        table["train time (s)"] = [round(meta[n]["wall_time_s"]) for n in names]
        resumes = "; ".join(f"{names[n]}: {report.resume_note(meta[n])}" for n in names)
    else:
        resumes = "trained in this notebook, not interrupted"
    return table, {
        "model_resumes": resumes,
        "vae_steps": int(models["vae_beta1"].cfg.total_steps),
        "vaegan_steps": int(models[ranked].cfg.total_steps),
        "train_minutes": float(table["train time (s)"].sum() / 60)
        if model_runs is not None
        else 0.0,
    }


TRIAL_MARKS = {"carracing_balance": "carried", "pixel20_gan30_noise1_nopause ◀": "chosen"}
"""the balance trials the prose quotes: CarRacing's balance carried over, and the one chosen"""


def balance_trials(histories, trials_path: Path):
    """Whether the discriminator plays: the share of logged updates in which Algorithm 2's
    stored VAE/GAN stepped it (``stored_dis_share``), the balance trials against the four
    targets (``thesis_rl.repro.balance``), the trials that pass them all
    (``ds_trials_passing``) and, for the two of :data:`TRIAL_MARKS`, how often D stepped, how
    often it was right, and the pixel error over the VAE's. Returns ``(table, values)``."""
    from thesis_rl.representation import generative as gen
    from thesis_rl.repro import balance, settings

    stored_gan = histories["vaegan"]
    values = {
        "stored_dis_share": float(np.mean(gen.update_shares(stored_gan)["dis"]))
        if "update_dis" in stored_gan
        else float("nan")
    }
    table = balance.trial_table(balance.load_trials(trials_path), settings.DSPRITES_BALANCED_VAEGAN)
    passing = list(table.index[table["passes"]]) if len(table) else []
    values["ds_trials_passing"] = ", ".join(passing) or "none"
    columns = {"active": "D stepped", "acc": "D accuracy", "mse": "MSE ÷ VAE's"}
    for row, mark in TRIAL_MARKS.items():
        for key, col in columns.items():
            values[f"ds_{mark}_{key}"] = (
                float(table.loc[row, col]) if row in table.index else float("nan")
            )
    return table.round(2), values


def played(models, histories, names: Mapping[str, str], check: np.ndarray):
    """The page's VAE/GANs over their whole training against the balance's targets, scored on
    the images ``check`` with the page's VAE as the reference, and a sentence on the balanced
    one (or on its absence). Returns ``(table, sentence)``."""
    from thesis_rl.repro import balance

    rows = {balance.REFERENCE: balance.reconstruction_scores(models["vae_beta1"], check)}
    for n in ("vaegan", "vaegan_balanced"):
        if n in models:
            rows[names[n]] = {
                **balance.reconstruction_scores(models[n], check),
                **balance.gan_activity(histories[n]),
            }
    table = balance.trial_table(rows)
    table.index.name = "model (second half of its training)"
    if "vaegan_balanced" in models:
        b = table.loc[names["vaegan_balanced"]]
        mse = b["MSE ÷ VAE's"]
        status = (
            f"Trained for {models['vaegan_balanced'].cfg.total_steps:,} "
            f"updates, its discriminator stepped in {b['D stepped']:.0%} of "
            f"the steps of the second half and was right {b['D accuracy']:.0%}"
            f" of the time, at a pixel error {mse:.2f} times this page's VAE's "
            f"and a speckle {b['speckle ×']:.2f} times "
            f"the images' own: it {'meets' if b['passes'] else 'misses'} the "
            "four targets (table below). It is the VAE/GAN this page ranks; "
            "Algorithm 2 as printed is a second reading."
        )
    else:
        status = (
            "No such model is stored yet: the VAE/GAN ranked below is "
            "Algorithm 2 as printed, with the discriminator that barely steps."
        )
    return table.round(2), status


def code_table(
    codes, collapse, shapes, names: Mapping[str, str], baseline_mse: float, prune: float
):
    """How much of the image each code keeps, one row per model: the spread of its posterior
    means, its active latents (standard deviation at least ``prune``), its pixel error beside
    the mean image's (``baseline_mse``), the collapse check (``gen.collapse_stats``) and the
    shape check (``dis.shape_recovery``)."""
    import pandas as pd

    from thesis_rl.representation.data.dsprites import SHAPE_NAMES

    return pd.DataFrame(
        {
            names[n]: {
                "mean std of mu": float(z.std(0).mean()),
                "active latents": int((z.std(0) >= prune).sum()),
                "pixel MSE": collapse[n]["mse"],
                "mean-image MSE": baseline_mse,
                "spread": collapse[n]["spread"],
                "MSE / mean-image MSE": collapse[n]["mse_ratio"],
                "shape accuracy": shapes[n]["accuracy"],
                **{f"shape acc., {k}": v for k, v in zip(SHAPE_NAMES, shapes[n]["per_shape"])},
                "shape margin": shapes[n]["margin"],
            }
            for n, z in codes.items()
        }
    ).T


def code_values(spread, collapse, names: Mapping[str, str], vae: str, bvae: str, vaegan: str):
    """The numbers of :func:`code_table` the prose quotes, and ``collapse_text``: which models
    fail the collapse check (spread at most 0.3, or an error ratio of 0.8 or more)."""
    quoted = {
        "vaegan_std": (vaegan, "mean std of mu"),
        "vae_std": (vae, "mean std of mu"),
        "vaegan_spread": (vaegan, "spread"),
        "vaegan_ratio": (vaegan, "MSE / mean-image MSE"),
        "vae_margin": (vae, "shape margin"),
        "bvae_margin": (bvae, "shape margin"),
        "vaegan_margin": (vaegan, "shape margin"),
        "vae_shape_acc": (vae, "shape accuracy"),
        "vaegan_shape_acc": (vaegan, "shape accuracy"),
    }
    out: dict[str, Any] = {k: float(spread.loc[r, c]) for k, (r, c) in quoted.items()}
    collapsed = [
        names[n]
        for n in collapse
        if collapse[n]["spread"] <= 0.3 or collapse[n]["mse_ratio"] >= 0.8
    ]
    out["collapse_text"] = (
        "every model passes the collapse check"
        if not collapsed
        else f"{', '.join(collapsed)} fail{'s' if len(collapsed) == 1 else ''} the collapse check"
    )
    return out


MISSING_SCORES = "run: thesis-rl run dsprites_metrics --scale book --out-dir data"


def metric_runs(metric_store: Path) -> list:
    """The stored metric runs of the page's models under ``metric_store`` (one run file per
    metric seed, ``thesis-rl run dsprites_metrics``); raises ``FileNotFoundError``, naming the
    command, where none is stored."""
    from thesis_rl.representation import disentanglement as dis
    from thesis_rl.repro import experiments

    runs = experiments.stored_runs(
        "dsprites_metrics",
        "book",
        metric_store,
        variants=experiments.DSPRITES_PAGE_METRICS,
        required_columns=dis.SCORE_COLUMNS,
    )
    if not runs:
        raise FileNotFoundError(f"no metric runs under {metric_store}; {MISSING_SCORES}")
    return runs


def stored_scores(metric_store: Path, names: Mapping[str, str], model_runs):
    """The stored metric scores of the page's models (one run file per metric seed,
    ``thesis-rl run dsprites_metrics``) and the Higgins classifier's curves from their meta,
    with the models' names, each representation and seed once. Raises ``FileNotFoundError``,
    naming the command, where a model has no scores. Returns ``(scores, curves, runs,
    command, evidence_scale)``, the last the smallest scale any of the runs was made at."""
    import pandas as pd

    from thesis_rl.repro import report

    runs = metric_runs(metric_store)
    scores = report.concat_tables(runs)
    curves = pd.concat([pd.DataFrame(r.meta["curves"]) for r in runs], ignore_index=True)
    command = "; ".join(dict.fromkeys(r.meta["command"] for r in runs))  # in order
    # the claims carry the scale their evidence was produced at
    stored = [r.meta["scale"] for r in runs] + [model_runs[n].meta["scale"] for n in names]
    evidence_scale = min(stored, key=("smoke", "book", "paper").index)
    return (*named_scores(scores, curves, names), runs, command, evidence_scale)


def named_scores(scores, curves, names: Mapping[str, str]):
    """``scores`` and ``curves`` with the models' names, each representation (and epoch) once
    per seed; raises ``FileNotFoundError`` where a model of ``names`` has no scores."""
    scores["representation"] = scores["representation"].replace(names)
    curves["representation"] = curves["representation"].replace(names)
    scores = scores.drop_duplicates(["representation", "seed"])
    curves = curves.drop_duplicates(["representation", "seed", "epoch"])
    missing = set(names.values()) - set(scores["representation"])
    if missing:
        raise FileNotFoundError(
            f"no metric scores of {sorted(missing)} in the metric store; {MISSING_SCORES}"
        )
    return scores, curves


def metric_table(scores, order: Sequence[str]):
    """Each metric's mean and 95 % interval over metric seeds, one row per representation of
    ``order``."""
    import pandas as pd

    table = pd.DataFrame(
        {
            label: {rep: cell(values(scores, rep, col)) for rep in order}
            for col, label in METRIC_COLS.items()
        }
    )
    table.index.name = f"mean [95 % CI] over {scores['seed'].nunique()} seeds"
    return table


def agreement(comparisons: Mapping[str, Any], vaegan: str):
    """Each VAE − VAE/GAN interval of ``comparisons`` and what it says (:func:`ranking`)."""
    import pandas as pd

    table = pd.DataFrame(
        {
            "VAE − VAE/GAN (95 % CI)": {k: str(e) for k, e in comparisons.items()},
            "ranking": {k: ranking(e) for k, e in comparisons.items()},
        }
    )
    table.index.name = f"VAE/GAN = {vaegan} unless named"
    return table


def longer_models(scores, scale: str):
    """The 5-pass models of :data:`LONGER`: their scores, β-VAE − VAE in MIG paired over metric
    seeds (``None`` at smoke scale or before they are scored) and their table. Returns
    ``(longer, beta_gain, table)``."""
    import pandas as pd

    from thesis_rl.core import stats

    longer = scores[scores.representation.isin(list(LONGER))].copy()
    longer["representation"] = longer["representation"].replace(LONGER)
    beta_gain = None
    if scale != "smoke" and not longer.empty:
        wide = longer.pivot(index="seed", columns="representation", values="mig")
        beta_gain = stats.ci_diff(wide[BETA].to_numpy(), wide[PLAIN].to_numpy(), paired=True)
    table = pd.DataFrame(
        {
            label: {rep: cell(values(longer, rep, col)) for rep in longer.representation.unique()}
            for col, label in METRIC_COLS.items()
        }
    )
    return longer, beta_gain, table


DLIB_MISSING = (
    "not stored yet (run: thesis-rl run dsprites_metrics --scale book "
    "--variant dlib_sizes --out-dir data)"
)


def dlib_sizes(dlib_runs, names: Mapping[str, str], vae: str, vaegan: str, page_gap: float):
    """The scores at disentanglement_lib's sizes (``dlib_sizes`` runs; ``None`` where they are
    not scored at this scale): each model's mean and half the seeds' range, and a sentence with
    VAE − VAE/GAN (beside ``page_gap``, the page's Higgins difference) and β-VAE − VAE. Returns
    ``(table, sentence)``."""
    import pandas as pd

    from thesis_rl.repro import report

    if dlib_runs is None:
        return pd.DataFrame(), "not scored at this scale"
    if not dlib_runs:
        return pd.DataFrame(), DLIB_MISSING
    dlib = {f"{n}_book_s0": label for n, label in names.items()} | LONGER
    dl = report.concat_tables(dlib_runs)
    dl["representation"] = dl["representation"].replace(dlib)
    table = pd.DataFrame(
        {
            label: {
                rep: f"{x.mean():.3f} ± {(x.max() - x.min()) / 2:.3f}"
                for rep in dl.representation.unique()
                for x in [values(dl, rep, col)]
            }
            for col, label in METRIC_COLS.items()
        }
    )
    table.index.name = f"mean ± half-range, {dl.seed.nunique()} seeds"
    mean_of = dl.groupby("representation")[["higgins_accuracy", "mig"]].mean()
    gap = {k: mean_of.loc[vae, k] - mean_of.loc[vaegan, k] for k in ("higgins_accuracy", "mig")}
    beta = mean_of.loc[BETA, "mig"] - mean_of.loc[PLAIN, "mig"]
    text = (
        "VAE − VAE/GAN in Higgins accuracy "
        f"{gap['higgins_accuracy']:+.3f} "
        f"(here {page_gap:+.3f} at the page's sizes) "
        f"and in MIG {gap['mig']:+.3f}; β-VAE − VAE (5 passes) in MIG "
        f"{beta:+.3f}, over {dl.seed.nunique()} metric seeds"
    )
    return table, text


def first_models(previous: Path, scores, models, names: Mapping[str, str]):
    """The first, undertrained models' scores (kept in ``previous``) beside the stored ones':
    each metric's interval for both, and the updates each had. Returns ``(table, prev)``,
    ``prev`` the first models' scores (both empty where none are kept)."""
    import pandas as pd

    from thesis_rl.core.results import find_runs, load_run, run_exists
    from thesis_rl.representation import disentanglement as dis
    from thesis_rl.representation import generative as gen
    from thesis_rl.repro import report

    prev_runs = [
        load_run(p, required_columns=dis.SCORE_COLUMNS)
        for p in find_runs(previous, "metrics*_scores")
    ]
    if not prev_runs:
        return pd.DataFrame(), pd.DataFrame()
    prev = report.concat_tables(prev_runs)
    prev_names = {**names, "vaegan_pixel": PIXEL_READING}  # they include the pixel reading
    prev["representation"] = prev["representation"].replace(prev_names)
    prev = prev.drop_duplicates(["representation", "seed"])
    # their saved configs carry the old field names (steps, lr, ...)
    prev_steps = {
        label: gen.GenerativeConfig.from_dict(
            load_run(previous / f"{n}.json.gz").meta["config"]
        ).total_steps
        for n, label in prev_names.items()
        if run_exists(previous / f"{n}.json.gz")
    }
    when_frames = (("first models", prev), ("stored models", scores))
    table = pd.DataFrame(
        {
            (label, when): {
                rep: cell(values(frame, rep, col))
                for rep in [*names.values(), PIXEL_READING]
                if (frame.representation == rep).any()
            }
            for col, label in METRIC_COLS.items()
            for when, frame in when_frames
        }
    )
    table.insert(0, ("updates", "first models"), pd.Series(prev_steps))
    stored_steps = {names[n]: models[n].cfg.total_steps for n in names}
    table.insert(1, ("updates", "stored models"), pd.Series(stored_steps))
    return table, prev
