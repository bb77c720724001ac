"""Chapter 3's figures (``book/03_confidence.md``), drawn from the live runs and the two stored
grids: each function returns a matplotlib figure that the page glues into its caption, so that
the page keeps one call per figure and a reader who wants to change a figure finds it here.

- :func:`gate_intervals`: Fig. 3.2, state histograms against the ±kσ intervals;
- :func:`primary_cost`: the primary model's epoch time over PPO's (``make bench``);
- :func:`model_check`: the live model check, one-step error against copy and linear;
- :func:`shrinkage`: the ±1σ gate against the model's one-step error (``ch3_shrinkage``);
- :func:`learning_curves`: Fig. 3.5, of either grid (:data:`STORED_STYLE`,
  :data:`DECIDING_STYLE`), and :func:`million_steps`, its 1M-step runs on Hopper;
- :func:`acceptance`: what the stored grid's gates accepted per epoch;
- :func:`calibration`: MC-dropout's spread against the error, and the k-step error."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

HOPPER = "Hopper-v5"
ENV_COLORS = {HOPPER: "C0", "Pendulum-v1": "C1", "Swimmer-v5": "C2"}
STORED_STYLE = {  # arm -> (label, colour, line)
    "ppo": ("PPO (no model steps)", "0.35", "-"),
    "dyna": ("Dyna-PPO, N = 128", "C0", "-"),
    "dyna_ci": ("Dyna-PPO + ±1σ gate", "C4", "-"),
}
"""Fig. 3.5's arms in the stored grid (the literal model): label, colour and line style"""
DECIDING_STYLE = {
    "ppo": ("PPO", "0.35", "-"),
    "dyna_res": ("Dyna-PPO", "C0", "-"),
    "dyna_ci_res": ("Dyna-PPO + ±1σ gate", "C4", "-"),
    "dyna": ("literal model", "C0", "--"),
    "dyna_ci": ("literal model + gate", "C4", "--"),
}
"""Fig. 3.5's arms in the grid that decides: the primary model solid, the literal dashed"""


def _plt():
    import matplotlib.pyplot as plt

    return plt


def gate_intervals(obs: np.ndarray, dims: Sequence[int] = (0, 1, 5, 8)):
    """Fig. 3.2: the histograms of the state dimensions ``dims`` of ``obs`` (random-policy
    Hopper states), with the ±1σ, ±2σ and ±3σ intervals centred on the empirical mean."""
    mu, sd = obs.mean(0), obs.std(0)
    fig, axes = _plt().subplots(1, len(dims), figsize=(11, 2.6), facecolor="white")
    for ax, dim in zip(axes, dims):
        ax.hist(obs[:, dim], bins=40, color="0.6")
        for k, c in ((1, "C3"), (2, "C1"), (3, "C2")):
            lo, hi = mu[dim] - k * sd[dim], mu[dim] + k * sd[dim]
            ax.axvspan(lo, hi, color=c, alpha=0.12, lw=0)
        ax.set_title(f"Hopper state dim {dim}")
        ax.set_xlabel("value")
    axes[0].set_ylabel("count")
    fig.tight_layout()
    return fig


def primary_cost(prim: Mapping[str, Any]):
    """The primary model's epoch time over the interleaved PPO epoch, epoch by epoch, from the
    ``primary`` part of ``benchmarks/results/dyna_ppo.json``, against the target of 1.5."""
    fig, ax = _plt().subplots(figsize=(6, 2.6), constrained_layout=True)
    ax.plot(np.arange(1, prim["epochs"] + 1), prim["ratio_per_epoch"], "o-")
    ax.axhline(1.5, color="0.5", ls="--", lw=1, label="target 1.5")
    ax.set(xlabel="epoch", ylabel="epoch time / PPO's", ylim=(0, None))
    ax.legend(frameon=False)
    return fig


def model_check(check_runs: Mapping[tuple[str, str], Any], envs: Sequence[str]):
    """The live model check: per env of ``envs``, the one-step error of the literal and the
    primary model on each epoch's fresh transitions, against copying the state and the linear
    fit; ``check_runs`` maps ``(env_id, model)`` to a Dyna-PPO result."""
    fig, axes = _plt().subplots(1, len(envs), figsize=(10, 3), sharey=False)
    for ax, env_id in zip(axes, envs):
        for m, style in (("literal", "-"), ("primary", "--")):
            c = check_runs[(env_id, m)].curve
            ax.plot(c["update"], c["err1_model"], style, label=f"{m} model")
        c = check_runs[(env_id, "primary")].curve
        for name in ("copy", "linear"):
            ax.plot(c["update"], c[f"err1_{name}"], ":", label=name)
        ax.set(title=env_id.split("-")[0], xlabel="epoch", ylabel="one-step error (σ)")
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    return fig


SHRINK_MARKED = ("err1_model", "pilot_accept_k1", "sim_skipped")
"""the grid's per-epoch columns the shrinkage figure marks"""
SHRINK_MARKS = {"dyna_ci": ("X", "literal model"), "dyna_ci_res": ("o", "primary")}
"""gated arm -> (marker, name) in the shrinkage figure"""


def shrinkage_curves(shrunk) -> dict[str, Any]:
    """env -> the λ curve (a DataFrame, one row per λ) of the stored ``ch3_shrinkage`` run
    ``shrunk`` (``{}`` when it is not stored)."""
    if shrunk is None:
        return {}
    import pandas as pd

    df = pd.DataFrame(shrunk.table)
    return {env: c.reset_index() for env, c in df.groupby("env")}


def shrinkage_marks(grid) -> dict[tuple[str, str], dict[str, float]]:
    """(env, gated arm) -> the grid's means of :data:`SHRINK_MARKED` over its seeds, epochs
    after the fifth (``shrinkage.epoch_summary``), for the arms of :data:`SHRINK_MARKS`."""
    from thesis_rl.repro.report import by_seed
    from thesis_rl.rl import shrinkage as shr

    marks = {}
    for env_id in (HOPPER, "Pendulum-v1", "Swimmer-v5"):
        for arm in SHRINK_MARKS:
            tables = [r.table for r in by_seed(grid, arm, env_id).values()]
            if tables:
                marks[(env_id, arm)] = shr.epoch_summary(tables, SHRINK_MARKED)
    return marks


def shrinkage(curves: Mapping[str, Any], marks: Mapping[tuple[str, str], Mapping]):
    """The ±1σ gate against the model's one-step error: per task, the λ curve's acceptance
    (left) and the share of epochs §3.3.1's rule skips (right; dashed, independent
    candidates), with the grid's models marked (:func:`shrinkage_marks`), the real states'
    pass rate and 0.683^d at error 0, and copying the state's error dotted."""
    from matplotlib.lines import Line2D

    panels = {"acceptance": "pilot_accept_k1", "skipped_share": "sim_skipped"}
    fig, axes = _plt().subplots(1, 2, figsize=(11, 3.8), facecolor="white")
    for env_id, color in ENV_COLORS.items():
        c = curves.get(env_id)
        for ax, (col, marked) in zip(axes, panels.items()):
            if c is not None:
                ax.plot(c["onestep_error"], 100 * c[col], color=color, label=env_id)
                ax.axvline(c["copy_error"][0], color=color, ls=":", lw=1)
            for arm, (marker, _) in SHRINK_MARKS.items():
                m = marks.get((env_id, arm))
                if m:
                    ax.plot(m["err1_model"], 100 * m[marked], marker, color=color, mec="k", ms=8)
        if c is not None:
            axes[1].plot(
                c["onestep_error"], 100 * c["skipped_share_iid"], color=color, ls="--", lw=1
            )
            axes[0].plot(0, 100 * c["real_pass"][0], "*", color=color, ms=11)
            axes[0].plot(0, 100 * c["gaussian_pass"][0], "_", color=color, ms=14, mew=2)
    keys = [
        Line2D([], [], color="0.4", marker=m, ls="", mec="k", label=t)
        for m, t in SHRINK_MARKS.values()
    ]
    keys += [
        Line2D([], [], color="0.4", marker="*", ls="", ms=11, label="real states (error 0)"),
        Line2D([], [], color="0.4", marker="_", ls="", ms=14, mew=2, label="$0.683^d$"),
        Line2D([], [], color="0.4", ls=":", label="copy's error"),
        Line2D([], [], color="0.4", ls="--", lw=1, label="independent candidates"),
    ]
    axes[0].set(xlabel="one-step error (σ)", ylabel="±1σ acceptance (%)")
    axes[1].set(xlabel="one-step error (σ)", ylabel="epochs skipped (%)")
    if curves:
        axes[0].legend(fontsize=7)
    axes[1].legend(handles=keys, fontsize=7)
    fig.tight_layout()
    return fig


def learning_curves(
    runs,
    envs: Sequence[str],
    style: Mapping[str, tuple[str, str, str]],
    legend_size: int = 7,
    count: str = "{label} ({n})",
):
    """Fig. 3.5: per env of ``envs``, the mean episode return of each arm of ``style``
    (``arm -> (label, colour, line)``) against the collected episodes, mean over seeds with a
    95 % band (``dyna_grid.on_episode_grid``); an arm with fewer than two seeds is left out.
    Its legend names each arm by ``count``, filled with its label and number of seeds."""
    from thesis_rl.core import plotting
    from thesis_rl.repro import dyna_grid
    from thesis_rl.repro.report import by_seed

    fig, axes = _plt().subplots(1, len(envs), figsize=(12, 3.4), facecolor="white")
    for ax, env_id in zip(axes, envs):
        for arm, (label, color, line) in style.items():
            rs = list(by_seed(runs, arm, env_id).values())
            if len(rs) < 2:
                continue
            episodes, ys = dyna_grid.on_episode_grid(rs)
            plotting.plot_mean_band(
                ax,
                episodes,
                ys,
                label=count.format(label=label, n=len(rs)),
                color=color,
                linestyle=line,
            )
        ax.set(title=env_id, xlabel="collected episodes")
    axes[0].set_ylabel("mean episode return")
    for ax in axes:
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=legend_size)
    fig.tight_layout()
    return fig


def million_steps(grid, arms: Sequence[str], env_key: str):
    """The grid's runs of ``arms`` under ``env_key`` (Hopper's 1M-step runs): the learning
    curves of :func:`learning_curves` on one axis, and a table of each arm's final return (the
    mean of the last tenth of its epochs, t-interval over seeds) and the simulated transitions
    it kept. Returns ``(figure, table)``."""
    import pandas as pd

    from thesis_rl.core import plotting, stats
    from thesis_rl.repro import dyna_grid
    from thesis_rl.repro.report import by_seed

    fig, ax = _plt().subplots(figsize=(7, 3.4), facecolor="white")
    final = {}
    for arm in arms:
        rs = list(by_seed(grid, arm, env_key).values())
        if len(rs) < 2:
            continue
        label, color, line = DECIDING_STYLE[arm]
        episodes, ys = dyna_grid.on_episode_grid(rs)
        plotting.plot_mean_band(
            ax, episodes, ys, label=f"{label} ({len(rs)})", color=color, linestyle=line
        )
        tail = [np.asarray(r.table["mean_return"]) for r in rs]
        final[label] = {
            "final return": str(stats.ci([np.nanmean(t[-len(t) // 10 :]) for t in tail])),
            "simulated transitions kept": int(
                sum(np.sum(r.table.get("sim_kept", [0])) for r in rs)
            ),
        }
    ax.set(title=f"{HOPPER}, 1M steps", xlabel="collected episodes", ylabel="mean episode return")
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=7)
    fig.tight_layout()
    return fig, pd.DataFrame(final).T


def acceptance(runs, gates: Mapping[str, str], epochs: int):
    """What the stored grid's gates accepted on Hopper: left, each gate of ``gates``
    (``arm -> name``) per epoch over its first ``epochs``; right, how often ±1σ passes the
    gated agent's one-step predictions and the real states themselves (95 % bands over
    seeds)."""
    from thesis_rl.core import plotting
    from thesis_rl.repro import dyna_grid, report
    from thesis_rl.repro.report import by_seed

    fig, axes = _plt().subplots(1, 2, figsize=(11, 3.4), facecolor="white")
    for arm, label in gates.items():
        group = by_seed(runs, arm, HOPPER)
        if len(group) >= 2:
            acc = report.stack_column(group, dyna_grid.acceptance, first=epochs)
            x = np.arange(1, acc.shape[1] + 1)
            acc = np.nan_to_num(acc, nan=0.0)
            plotting.plot_mean_band(axes[0], x, acc, label=label)
    ref_runs = by_seed(runs, "dyna_ci", HOPPER)
    if len(ref_runs) >= 2:
        pilot = report.stack_column(ref_runs, "pilot_accept_k1")
        real = report.stack_column(ref_runs, "ref_centred_k1")
        x = np.arange(1, pilot.shape[1] + 1)
        plotting.plot_mean_band(axes[1], x, pilot, label="model's one-step predictions")
        plotting.plot_mean_band(axes[1], x, real, label="real states (perfect model)", color="k")
    axes[0].set(
        title="gate acceptance of simulated candidates (Hopper)",
        xlabel="epoch",
        ylabel="accepted fraction",
        ylim=(0, 1.02),
    )
    axes[1].set_ylim(0, 1.02)
    axes[1].set(
        title="±1σ pass rate (Hopper, gated agent)",
        xlabel="epoch",
        ylabel="fraction passing ±1σ",
    )
    for ax in axes:
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=6, loc="lower left", framealpha=0.9)
    fig.tight_layout()
    return fig


CALIBRATED = (("dyna", "s' model (thesis)"), ("dyna_delta", "Δs model"))
"""the stored grid's arms whose MC-dropout calibration the chapter reads, with their names"""


def calibration(runs):
    """MC-dropout on Hopper, per model of :data:`CALIBRATED`: left, the actual one-step error
    against the spread, by deciles of the spread pooled over the stored runs; right, the
    error of open-loop rollouts along real actions against the number of steps k."""
    from thesis_rl.core import plotting
    from thesis_rl.repro import report
    from thesis_rl.repro.report import by_seed

    fig, axes = _plt().subplots(1, 2, figsize=(11, 3.4), facecolor="white")
    for arm, label in CALIBRATED:
        group = by_seed(runs, arm, HOPPER)
        if not group:
            continue
        calib = report.meta_records(group, "diagnostics", "calibration")
        sc = np.concatenate([np.asarray(c["score"]) for c in calib])
        er = np.concatenate([np.asarray(c["error"]) for c in calib])
        edges = np.quantile(sc, np.linspace(0, 1, 11))
        idx = np.clip(np.digitize(sc, edges[1:-1]), 0, 9)
        axes[0].plot(
            [sc[idx == b].mean() for b in range(10)],
            [er[idx == b].mean() for b in range(10)],
            "o-",
            label=label,
        )
        k_step = report.meta_records(group, "diagnostics", "k_step")
        ks = np.array([k["error"] for k in k_step])
        if len(ks):
            x = np.arange(1, ks.shape[1] + 1)
            plotting.plot_mean_band(axes[1], x, ks, label=label)
    axes[0].set(
        xlabel="MC-dropout spread (σ units)",
        ylabel="actual one-step error (σ units)",
        title="calibration (Hopper, deciles)",
    )
    axes[1].set(
        xlabel="k (model steps along real actions)",
        ylabel="error (σ units)",
        title="k-step compounding error",
    )
    for ax in axes:
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=8)
    fig.tight_layout()
    return fig
