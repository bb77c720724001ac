"""Chapter 4.2 (``book/04b_carracing.md``): the CarRacing representations, read from the stored
encoders, rollouts and runs.

The page codes the held-out frames and measures the reconstructions itself; what it tabulates
from them is gathered here: the encoders' provenance (:func:`provenance`), whether the VAE/GAN's
discriminator steps (:func:`discriminator_activity`), the balance trials
(:func:`balance_trials`) and the reconstruction table (:func:`recon_table`). Its claims are in
:mod:`thesis_rl.repro.chapters.carracing_claims`."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np


def provenance(models, names: Mapping[str, str], meta, train_frames: int, rollouts):
    """The figures' encoders (training seed 0 of each kind): budget, configuration, passes over
    the ``train_frames`` training frames and train time, one row per model, with the values the
    prose quotes (the held-out rollouts and frames, updates, passes, commands and resumes).
    Returns ``(table, values)``."""
    import pandas as pd

    from thesis_rl.repro import report

    table = pd.DataFrame(
        {
            names[m]: {
                **report.training_budget(
                    models[m].cfg, train_frames, "passes over the training frames"
                ),
                "train time (min)": round(meta[m]["wall_time_s"] / 60, 1),
            }
            for m in names
        }
    ).T
    passes = table["passes over the training frames"]
    values = {
        "n_heldout": len(rollouts),
        "n_frames": int(sum(len(r["frames"]) for r in rollouts)),
        "vae_updates": int(models["vae"].cfg.total_steps),
        "vaegan_updates": int(models["vaegan"].cfg.total_steps),
        "vae_passes": float(passes.loc["VAE"]),
        "vaegan_passes": float(passes.loc["VAE/GAN"]),
        "model_commands": "; ".join(meta[m]["command"] for m in names),
        "model_resumes": "; ".join(f"{names[m]}: {report.resume_note(meta[m])}" for m in names),
    }
    return table, values


ACCURACIES = {"acc_real": "real", "acc_rec": "reconstructed", "acc_gen": "sampled"}
"""the discriminator's logged accuracies, by the frames it judged"""


def discriminator_activity(vaegan_runs: Mapping[str, Any]):
    """The VAE/GAN's discriminator during training, per stored run (``name -> run``): left, the
    share of steps in which it stepped; right, its accuracy on real, reconstructed and sampled
    frames where logged (trailing means over 5 logged rows). Returns ``(figure, table)``, the
    table the share after the first tenth of training with its 95 % CI over logged rows."""
    import matplotlib.pyplot as plt
    import pandas as pd

    from thesis_rl.core import stats
    from thesis_rl.representation import generative as gen
    from thesis_rl.repro import latent_runs, report

    fig, axes = plt.subplots(1, 2, figsize=(10, 3.2), facecolor="white")
    activity = {}  # run -> discriminator's share of steps after warm-up
    for i, (name, run) in enumerate(vaegan_runs.items()):
        h, color = run.table, f"C{i}"
        share = gen.update_shares(h)["dis"]
        steps = np.asarray(h["step"])
        late = steps >= 0.1 * steps[-1]  # after the first tenth: warm-up
        activity[name] = stats.ci(share[late]) if late.sum() > 1 else None
        axes[0].plot(steps, latent_runs.moving_average(share, 5), color=color, label=name)
        for (key, what), line in zip(ACCURACIES.items(), ("-", "--", ":")):
            if key in h:
                axes[1].plot(
                    steps,
                    latent_runs.moving_average(np.asarray(h[key]), 5),
                    color=color,
                    linestyle=line,
                    label=f"{name}, {what}",
                )
    axes[0].set(
        xlabel="update",
        ylabel="share of steps",
        title="the discriminator stepped",
        ylim=(-0.05, 1.05),
    )
    axes[1].set(
        xlabel="update", ylabel="accuracy", title="the discriminator's accuracy", ylim=(-0.05, 1.05)
    )
    for ax in axes:
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=6)
    if not axes[1].get_lines():  # runs stored before the accuracies were logged
        axes[1].text(
            0.5,
            0.5,
            "not logged for these runs",
            ha="center",
            va="center",
            transform=axes[1].transAxes,
            color="0.4",
        )
    fig.tight_layout()
    table = pd.DataFrame(
        {
            "discriminator stepped (share of steps after warm-up)": {
                k: report.interval_text(v, ".2f") if v else "n/a" for k, v in activity.items()
            }
        }
    )
    return fig, table


def balance_trials(trials: Path):
    """The short trials of the VAE/GAN's balance (``tools/vaegan_trials.py``) against the four
    targets (``thesis_rl.repro.balance``), the row of ``settings.BALANCED_VAEGAN`` marked ◀, and
    the values the prose quotes: the VAE reference's speckle, the readings that pass, and the
    chosen one's speckle, pixel error, share of steps and accuracy. Returns
    ``(table, values)``."""
    from thesis_rl.repro import balance, settings

    rows = balance.load_trials(trials)
    table = balance.trial_table(rows, settings.BALANCED_VAEGAN)
    chosen = table[table.index.str.endswith("◀")]
    passing = list(table.index[table["passes"]]) if len(table) else []
    values: dict[str, Any] = {
        "trial_vae_speckle": rows.get(balance.REFERENCE, {}).get("speckle_ratio", np.nan),
        "trial_passing": ", ".join(passing) if passing else "none",
    }
    columns = {"speckle": "speckle ×", "mse": "MSE ÷ VAE's", "active": "D stepped"}
    for key, col in (columns | {"acc": "D accuracy"}).items():
        values[f"trial_chosen_{key}"] = float(chosen[col].iloc[0]) if len(chosen) else float("nan")
    return table.round(2), values


def milli(e):
    """An estimate in units of 10⁻³."""
    from thesis_rl.core import stats

    return stats.Estimate(1e3 * e.value, 1e3 * e.low, 1e3 * e.high, e.n)


def pm(e, fmt: str) -> str:
    """An estimate as value ± half the width of its 95 % CI."""
    return f"{e.value:{fmt}} ± {(e.high - e.low) / 2:{fmt}}"


def recon_table(m: Mapping[str, Mapping[str, Any]], scores: Mapping[str, Any], n_rollouts: int):
    """The reconstructions of training seed 0 of each kind: edge fidelity, speckle ratio, flat
    noise, pixel error and Laplacian ratio as value ± half its 95 % CI, one column per model,
    beside the frames scored against themselves. ``m`` maps each measure (``edge``,
    ``speckle``, ``flat_noise``, ``mse``, ``sharp``) to its estimate per model; ``scores`` are
    the per-rollout score tables (the VAE's gives the frames' own flat noise)."""
    import pandas as pd

    table = pd.DataFrame(
        {
            k: {
                "edge fidelity": pm(m["edge"][k], ".3f"),
                "speckle ratio": pm(m["speckle"][k], ".2f"),
                "flat noise (10⁻³)": pm(milli(m["flat_noise"][k]), ".2f"),
                "pixel MSE (10⁻³)": pm(milli(m["mse"][k]), ".2f"),
                "Laplacian ratio": pm(m["sharp"][k], ".2f"),
            }
            for k in scores
        }
    )
    flat_self = 1e3 * scores["VAE"]["flat_orig"].mean()  # the frames scored against themselves
    table["frame itself"] = ["1", "1", f"{flat_self:.3f}", "0", "1"]
    table.index.name = f"mean ± 95 % CI, {n_rollouts} rollouts"
    return table


def recon_values(
    m: Mapping[str, Mapping[str, Any]],
    alg2_scores: Mapping[str, Any],
    alg2_names: Mapping[str, str],
    diffs: Mapping[str, Any],
) -> dict[str, Any]:
    """What the prose quotes of the reconstructions: the earlier pair in words (``alg2_text``),
    the pixel-weighted VAE against the VAE/GAN (``pixel_text``) and the three numbers of each
    estimate the text refers to. ``diffs`` holds ``edge_diff``, ``edge_diff_pixel`` (``None``
    where that VAE is not stored), ``edge_diff_alg2``, ``rel_mse`` and ``sharp_diff``."""
    from thesis_rl.repro import report

    edge, speckle, mse, sharp = m["edge"], m["speckle"], m["mse"], m["sharp"]
    alg2_edge = {k: v["edge"].mean() for k, v in alg2_scores.items()}
    alg2_speckle = {k: v["sp_rec"].mean() / v["sp_orig"].mean() for k, v in alg2_scores.items()}
    gan, vae = alg2_names["vaegan"], alg2_names["vae"]
    pixel = diffs["edge_diff_pixel"]
    out: dict[str, Any] = {
        "alg2_text": (
            f"the earlier pair, whose VAE/GAN follows Algorithm 2 with Larsen et "
            f"al.'s pausing rule: edge fidelity {alg2_edge[gan]:.3f} "
            f"(VAE/GAN) and {alg2_edge[vae]:.3f} (VAE), VAE/GAN − VAE "
            f"{report.interval_text(diffs['edge_diff_alg2'], '.3f')}, with speckle ratios "
            f"{alg2_speckle[gan]:.1f} and "
            f"{alg2_speckle[vae]:.2f}"
        ),
        "pixel_text": (
            f"The pixel-weighted VAE, the balanced VAE/GAN's weights without the "
            f"adversary, reconstructs with edge fidelity "
            f"{edge['pixel VAE'].value:.3f}, speckle ratio "
            f"{speckle['pixel VAE'].value:.2f} and pixel error "
            f"{mse['pixel VAE'].value / mse['VAE'].value:.2f} times the VAE's; "
            "VAE/GAN − pixel VAE in edge fidelity is "
            f"{report.interval_text(pixel, '.3f')}."
        )
        if pixel is not None
        else (
            "The pixel-weighted VAE is not stored yet, so the control of the "
            "adversary is missing from these seed-0 numbers."
        ),
    }
    quoted = {
        "mse_vae": mse["VAE"],
        "mse_vaegan": mse["VAE/GAN"],
        "sharp_vae": sharp["VAE"],
        "sharp_vaegan": sharp["VAE/GAN"],
        "rel_mse": diffs["rel_mse"],
        "sharp_diff": diffs["sharp_diff"],
        "edge_vae": edge["VAE"],
        "edge_vaegan": edge["VAE/GAN"],
        "edge_diff": diffs["edge_diff"],
        "speckle_vae": speckle["VAE"],
        "speckle_vaegan": speckle["VAE/GAN"],
    }
    for k, e in quoted.items():
        out |= report.estimate_fields(k, e)
    return out


@dataclasses.dataclass
class Encoders:
    """What the page reads its codes from: the held-out ``rollouts``, the earlier pair
    (``alg2``: page key -> model, with their ``stems``), the grid's encoders (``stems_grid``:
    ``kind -> seed -> stem``, under ``encoder_dir``), and training seed 0 of each kind the grid
    has (``names``: page key -> name, ``models``, their run files' ``meta``). ``train_frames``
    counts the frames the models trained on; ``tmp`` is the folder the smoke scale trains in
    (``None`` at the other scales)."""

    rollouts: list
    alg2: dict
    stems: dict
    encoder_dir: Path
    stems_grid: dict
    names: dict
    models: dict
    meta: dict
    train_frames: int
    tmp: Path | None = None

    def evidence_scale(self, scale: str) -> str:
        """The smallest of the page's ``scale`` and the figures' models' scales: the scale its
        evidence on those models has."""
        scales = [scale] + [self.meta[m]["scale"] for m in self.names]
        return min(scales, key=("smoke", "book", "paper").index)

    def vaegan_runs(self, name: str) -> dict:
        """The VAE/GAN runs whose discriminator the page reads: the earlier pair's (under
        ``name``), then each stored training seed of the grid's balanced VAE/GAN."""
        from thesis_rl.core.results import load_run

        runs = {name: load_run(f"{self.stems['vaegan']}.json")}
        for s, stem in self.stems_grid.get("vaegan_balanced", {}).items():  # where stored
            runs[f"balanced, seed {s}"] = load_run(f"{stem}.json.gz")
        return runs


def _train_here(frames: np.ndarray):
    """A trainer of the registry's ``carracing/<name>`` models on ``frames`` for the smoke
    scale's few updates, storing each as a run file: ``train(name, stem, seed) -> model``."""
    from thesis_rl.representation import carracing as cr
    from thesis_rl.representation import generative as gen
    from thesis_rl.repro.settings import setting

    class Frames:
        def sample(self, n, rng):
            picked = frames[rng.integers(0, len(frames), n)]
            return cr.to_model_input(picked), None

    def train(name, stem, seed=0):
        res = gen.train(setting(f"carracing/{name}"), Frames(), seed=seed)
        gen.save_trained(res, stem, seed=seed, scale="smoke", command="(trained in this notebook)")
        return res.model

    return train


NEEDED = ("vae", "vaegan_balanced")
"""the grid's kinds the page needs: seed 0 (the figures) and another (an interval)"""


def load_encoders(
    scale: str,
    store: Path,
    encoder_dir: Path,
    kinds: Mapping[str, str],
    names: Mapping[str, str],
    run_files: Mapping[str, Path],
    seeds,
) -> Encoders:
    """The page's encoders at ``scale``. At ``smoke``: three short rollouts and every model
    trained for a few updates in a temporary folder (the grid in miniature, ``seeds`` of each
    kind). Otherwise the stored ones: the held-out rollouts under ``store``, the earlier pair's
    ``run_files`` and the grid under ``encoder_dir``; raises ``FileNotFoundError``, naming the
    commands, where any is not stored. Only the kinds whose seed 0 is stored keep their
    ``names``."""
    import tempfile

    from thesis_rl.core.results import load_run, run_stem, stored_path
    from thesis_rl.representation import carracing as cr
    from thesis_rl.representation import generative as gen
    from thesis_rl.repro import encoder_grid, experiments

    tmp = None
    if scale == "smoke":
        tmp = Path(tempfile.mkdtemp(prefix="carracing_smoke_"))
        cr.collect(3, tmp / "rollouts", seed=0, workers=1, max_decisions=12, progress=False)
        rollouts = cr.load_rollouts(tmp / "rollouts")
        frames_all = np.concatenate([r["frames"] for r in rollouts])
        train_here = _train_here(frames_all)
        encoder_dir = tmp / "ch4_encoders"  # the grid in miniature
        for kind in {kinds[m] for m in names}:
            for s in seeds:
                f = experiments.run_file(encoder_dir, kind, "smoke", s)
                train_here(kind, run_stem(f), seed=s)
        alg2 = {m: train_here(m, tmp / m) for m in run_files}
        train_frames = len(frames_all)
        stems = {m: tmp / m for m in run_files}  # the three-seed PPO arms load these
    else:
        stems = {m: Path(run_stem(run_files[m])) for m in run_files}
        needed = (
            [store / "heldout"]
            + [Path(f"{stems[m]}{x}") for m in run_files for x in (".pt", ".json.gz")]
            + [experiments.run_file(encoder_dir, kinds[m], "paper", 0) for m in ("vae", "vaegan")]
        )
        missing = [str(f) for f in needed if not stored_path(f).exists()]
        if missing:
            raise FileNotFoundError(
                f"not stored yet: {', '.join(missing)}; collect the rollouts "
                "with `thesis-rl run carracing_rollouts --scale book`, train "
                "with `thesis-rl run carracing_models --scale book --out-dir "
                "data` and `thesis-rl run ch4_encoders --scale paper --out-dir "
                f"data`, and copy rollout shards 1900-1999 to {store}/heldout/"
            )
        alg2 = {m: gen.load_trained(stems[m]) for m in run_files}
        rollouts = cr.load_rollouts(store / "heldout")
        # the models' training frames: 2,000 rollouts minus the held-out ones, of about the
        # held-out rollouts' length
        mean_len = float(np.mean([len(r["frames"]) for r in rollouts]))
        train_frames = int(round((2000 - len(rollouts)) * mean_len))
    grid = encoder_grid.stored_encoders(
        encoder_dir, "smoke" if scale == "smoke" else "paper", seeds=seeds
    )
    if any(len(grid.get(k, {})) < 2 or 0 not in grid[k] for k in NEEDED):
        raise FileNotFoundError(
            f"{encoder_dir} needs seed 0 and another seed of the VAE and the "
            "VAE/GAN: thesis-rl run ch4_encoders --scale paper --out-dir data"
        )
    names = {m: name for m, name in names.items() if 0 in grid.get(kinds[m], {})}
    models = {m: gen.load_trained(grid[kinds[m]][0]) for m in names}
    meta = {m: load_run(f"{grid[kinds[m]][0]}.json.gz").meta for m in names}
    return Encoders(
        rollouts, alg2, stems, encoder_dir, grid, names, models, meta, train_frames, tmp
    )
