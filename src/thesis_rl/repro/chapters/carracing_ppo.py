"""Chapter 4.2's downstream task (``book/04b_carracing.md``, §4.3.2, Fig. 4.9): the arms' names
and colours, Fig. 4.9's axes (:func:`plot_fig49`), which stored runs were resumed
(:func:`resumed_values`), and the three-seed runs' table and the numbers the prose quotes of
them (:func:`three_seed_table`).

``arm_runs`` maps each arm to its stored runs, ``{seed: run}``
(``latent_runs.load_arm_runs``)."""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

ARM_NAMES = {
    "vae": "VAE",
    "vaegan": "VAE/GAN",
    "vae_pixel": "pixel-weighted VAE",
    "random": "random encoder",
    "state": "ground-truth state",
    "blind": "blind agent",
}
"""arm -> its name on the page"""
ARM_COLORS = {  # the thesis's colours: VAE blue, VAE/GAN red
    "vae": "tab:blue",
    "vaegan": "tab:red",
    "vae_pixel": "tab:purple",
    "random": "tab:gray",
    "state": "black",
    "blind": "tab:olive",
}
"""arm -> its colour in Fig. 4.9"""
CONTROLS = ("random", "state", "blind")
"""the controls, drawn dashed"""


def plot_fig49(curves: Iterable[tuple[str, Sequence[Any], str, bool]], smooth: int):
    """Fig. 4.9's axes: for each ``(label, runs, arm, dotted)``, the mean return per episode
    over the runs, each run's returns first smoothed by a trailing mean of ``smooth`` episodes,
    with a 95 % band; the thesis's arms solid, the controls dashed, ``dotted`` ones dotted."""
    import matplotlib.pyplot as plt

    from thesis_rl.core import plotting
    from thesis_rl.repro import latent_runs

    fig, ax = plt.subplots(figsize=(8.5, 4.6))
    curves = list(curves)
    if not curves:
        ax.text(0.5, 0.5, "no run of this grid is stored yet", ha="center", transform=ax.transAxes)
    for label, runs, arm, dotted in curves:
        y = latent_runs.moving_average(  # (runs, episodes)
            latent_runs.episode_returns(runs), smooth
        )
        plotting.plot_mean_band(
            ax,
            np.arange(1, y.shape[1] + 1),
            y,
            label=label,
            color=ARM_COLORS[arm],
            linestyle=":" if dotted else "--" if arm in CONTROLS else "-",
        )
    ax.set(
        xlabel="episode (125 decisions = 1,000 frames)",
        ylabel=f"return (trailing mean of {smooth} episodes)",
    )
    if curves:
        ax.legend(loc="upper left", fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return fig


def plot_runs(
    runs: Mapping[str, Mapping[int, Any]], names: Mapping[str, str], smooth: int, unit: str = "run"
):
    """:func:`plot_fig49` of a grid's stored runs (``name -> {seed: run}``, the names of
    ``latent_runs.grid_arm``), each labelled with its name and count (of ``unit``), a
    Beta-policy reading dotted; a name with no run is left out."""
    from thesis_rl.repro import latent_runs

    return plot_fig49(
        (
            (
                f"{names[n]} ({len(r)} {unit}{'s' * (len(r) > 1)})",
                list(r.values()),
                latent_runs.grid_arm(n)[0],
                n.endswith("_beta"),
            )
            for n, r in runs.items()
            if r
        ),
        smooth,
    )


def resumed_values(ppo_dir: Path) -> tuple[dict[str, list], dict[str, str]]:
    """Which stored runs under ``ppo_dir`` were interrupted and resumed, and after which updates
    (``latent_runs.resume_points``), with the prose's words for them. Returns
    ``(resumed, values)``, ``resumed`` the run file -> updates of each resumed run."""
    from thesis_rl.repro import latent_runs
    from thesis_rl.repro.experiments import parse_run_file

    resumed = {k: v for k, v in latent_runs.resume_points(ppo_dir).items() if v}
    arm_seed = [parse_run_file(k) for k in resumed]  # (arm, scale, seed) of each
    after = sorted({tuple(v) for v in resumed.values()})
    values = {
        "ppo_resumed_runs": " and ".join(ARM_NAMES[a] for a, _, _ in arm_seed)
        + " runs of seed "
        + ", ".join(sorted({str(s) for _, _, s in arm_seed}))
        if resumed
        else "none of the runs",
        "ppo_resumed_after": " and ".join(map(str, after[0]))
        if len(after) == 1
        else "; ".join(f"{k}: {v}" for k, v in resumed.items()),
    }
    return resumed, values


def finals(arm_runs, a: str, seeds: Iterable[int], last: int) -> np.ndarray:
    """Each seed's mean return over its last ``last`` episodes."""
    from thesis_rl.repro import latent_runs

    return latent_runs.final_returns([arm_runs[a][s] for s in seeds], last)


def all_episodes(arm_runs, a: str, seeds: Iterable[int]) -> np.ndarray:
    """Each seed's mean return over all its episodes."""
    from thesis_rl.repro import report

    return report.seed_means(arm_runs[a], "return", seeds=seeds, skip_nan=False)


def three_seed_table(
    arm_runs, last: int, n_boot: int, decisions: int, readings: Mapping[str, Any], missing
):
    """The three-seed runs, one row per arm: seeds, episodes, the mean return of the last
    ``last`` episodes with its interval and per seed, the IQM over seeds, the mean over all
    episodes and the wall time; and the values the prose quotes: each of ``readings`` (name ->
    interval, ``None`` where not run) in words, each arm's final return, the paired seeds of
    VAE/GAN and VAE, and the runs ``missing``. Returns ``(table, values)``."""
    import pandas as pd

    from thesis_rl.core import stats
    from thesis_rl.repro import report, settings

    rows = {}
    for a, runs in arm_runs.items():
        if not runs:
            rows[ARM_NAMES[a]] = {"seeds": 0}
            continue
        f = finals(arm_runs, a, sorted(runs), last)
        episodes = min(len(r.table["return"]) for r in runs.values())
        wall = np.mean([r.meta["wall_time_s"] for r in runs.values()])
        rows[ARM_NAMES[a]] = {
            "seeds": len(runs),
            "episodes per run": int(episodes),
            f"last {last} episodes, mean [95 % CI]": str(stats.ci(f, n_boot=n_boot)),
            "per seed": ", ".join(f"{x:.0f}" for x in f),
            "IQM of seeds": float(stats.iqm(f)),
            "all episodes, mean": float(all_episodes(arm_runs, a, sorted(runs)).mean()),
            "wall time per run (min)": float(wall / 60),
        }
    table = pd.DataFrame.from_dict(rows, orient="index").round(1).astype(object)
    table = table.fillna("not stored")
    table.index.name = f"{decisions:,} decisions per run"
    values: dict[str, Any] = {
        f"{k}_text": report.interval_text(e, ".1f", missing="not run") for k, e in readings.items()
    }
    for a in settings.LATENT_ARMS:
        values[f"ppo_final_{a}"] = (
            float(finals(arm_runs, a, sorted(arm_runs[a]), last).mean())
            if arm_runs[a]
            else float("nan")
        )
    values["ppo_pair_n"] = len(report.paired_seeds(arm_runs["vaegan"], arm_runs["vae"]))
    values["ppo_last"] = int(last)
    values["ppo_decisions"] = int(decisions)
    values["ppo_missing"] = ", ".join(missing) if missing else "none"
    return table, values


def missing_runs(arm_runs, arms, seeds, store) -> list[str]:
    """The three-seed runs not stored, as "<arm> seed <s>"; raises ``FileNotFoundError``,
    naming the command, where the VAE's or the VAE/GAN's are all missing."""
    missing = [f"{a} seed {s}" for a in arms for s in seeds if s not in arm_runs[a]]
    if not (arm_runs["vae"] and arm_runs["vaegan"]):
        raise FileNotFoundError(
            f"{store}: no finished VAE and VAE/GAN runs; train them with "
            "`thesis-rl run carracing_ppo --scale book --out-dir data` (four "
            "arms, seeds 0-2)"
        )
    return missing


def grid_controls_text(diffs, names: Mapping[str, str]) -> str:
    """The earlier grid's controls in one sentence: each difference with the untrained encoder
    or the state in ``diffs`` (``fig49_grid.differences``), read by the verdict's interval (t
    over encoders), with its state."""
    from thesis_rl.repro import fig49_grid

    col = fig49_grid.INTERVALS["t_encoders"]
    found = [
        f"{label} {row[col]} ({row['state']})"
        for label, row in diffs.iterrows()
        if row[col] and any(names[c] in label for c in ("random", "state"))
    ]
    if not found:
        return "The grid has no control runs stored."
    return f"On the grid (t over encoders): {'; '.join(found)}."


def three_seed_runs(scale: str, cfg: Mapping[str, Any], seeds: Sequence[int], store: Path, enc):
    """The three-seed Fig. 4.9 runs, ``arm -> {seed: run}``, and the folder they are read from:
    at the smoke scale every arm of ``cfg`` (arm -> ``LatentRLConfig``) trained here for a few
    decisions, on the codes of the page's encoders ``enc`` (under ``enc.tmp``); else the runs
    stored in ``store``."""
    from thesis_rl.repro import latent_runs

    if scale == "smoke":
        store = enc.tmp / "ppo"
        for a in cfg:
            for s in seeds:
                latent_runs.run_arm(
                    a, s, cfg[a], out=store, stems=enc.stems, scale=scale, progress=False
                )
    runs = latent_runs.load_arm_runs(store, list(cfg), seeds, scale=scale, cfg=cfg)
    return runs, store
