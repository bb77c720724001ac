"""Chapter 3's stored grid (§3.3): its arms, sweep tasks and run files, and Table 3.1's statistics.

The algorithm is :mod:`thesis_rl.rl.dyna_ppo`; this module only names the runs the chapter reads
(``data/dyna_ppo/<arm>__<env>_paper_s<seed>.json.gz``), builds them as :mod:`thesis_rl.repro.sweep`
tasks and computes Table 3.1's improvement ratio, the acceptance rates and Fig. 3.5's episode grid.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from thesis_rl.core.results import checkpoint_of, find_runs
from thesis_rl.repro.experiments import parse_run_file, tasks
from thesis_rl.repro.experiments import run_file as _named
from thesis_rl.repro.report import by_seed
from thesis_rl.repro.settings import (
    ARMS,
    GRID_SEEDS,
    GRID_STEPS,
    HOPPER_EXTRA_ARMS,
    TABLE31_ARMS,
    TABLE31_ENVS,
)
from thesis_rl.rl.dyna_ppo import make_config, train, train_population

STORE = Path("data") / "dyna_ppo"
DECIDING_STORE = Path("data") / "ch3_grid"
"""Where ``thesis-rl run ch3_grid --scale paper --out-dir data`` stores the deciding grid."""
MODEL_ARMS = {"literal": ("dyna", "dyna_ci"), "primary": ("dyna_res", "dyna_ci_res")}
"""Table 3.1's two model arms (simulations, + confidence interval) for each reading of the
transition model: the literal reading (s' predicted, this epoch's data) and the primary one
(:data:`~thesis_rl.repro.settings.PRIMARY_MODEL`)."""


def run_file(store: str | Path, arm: str, env_id: str, seed: int, scale: str = "paper") -> Path:
    """The stored run of (``arm``, ``env_id``, ``seed``).

    See :func:`thesis_rl.repro.experiments.run_file`.
    """
    return _named(store, f"{arm}__{env_id}", scale, seed)


def run_experiment(params: dict[str, Any], seed: int, out: str | Path) -> None:
    """One run of the grid (the :mod:`thesis_rl.repro.sweep` experiment signature): ``params`` are
    :func:`thesis_rl.rl.dyna_ppo.make_config` keywords plus ``variant`` and ``scale``; the run file
    goes to ``out``, its checkpoint to ``<stem>.json.ckpt``."""
    cfg, scale, cmd = _config(params, [seed], out)
    ckpt = checkpoint_of(out)
    train(cfg, seed, run_path=out, checkpoint_path=ckpt, progress=False, scale=scale, command=cmd)
    ckpt.unlink(missing_ok=True)  # the run file now holds everything


def run_population(params: dict[str, Any], seeds: list[int], outs: list[str | Path]) -> None:
    """:func:`run_experiment` for several seeds of one arm in one process
    (:func:`thesis_rl.rl.dyna_ppo.train_population`); the same run files and checkpoints."""
    cfg, scale, _ = _config(params, seeds, outs[0])
    ckpts = [checkpoint_of(o) for o in outs]
    cmds = [_config(params, [s], o)[2] for s, o in zip(seeds, outs)]
    train_population(
        cfg,
        seeds,
        run_paths=outs,
        checkpoint_paths=ckpts,
        progress=False,
        scale=scale,
        commands=cmds,
    )
    for ckpt in ckpts:
        ckpt.unlink(missing_ok=True)


def _config(params: dict[str, Any], seeds: list[int], out: str | Path):
    params = dict(params)
    scale = params.pop("scale", "paper")
    variant = params.pop("variant", None)
    grid = params.pop("experiment", None) or "dyna_ppo"  # the registry's experiment of the run
    cmd = (
        f"thesis-rl run {grid} --variant {variant} --scale {scale} "
        f"--seeds {','.join(map(str, seeds))} --out-dir {Path(out).parent.parent}"
    )
    return make_config(**params), scale, cmd


def grid_tasks(store: str | Path | None = None, *, scale: str = "paper"):
    """The stored grid (``thesis-rl run dyna_ppo --scale paper --out-dir data``) as
    :class:`thesis_rl.repro.sweep.Task` s, most important first: Table 3.1's arms seed by seed
    (5 seeds), then Hopper's gate readings, the Δs model and the sweep arm by arm (3 seeds)."""
    from thesis_rl.core.results import project_root

    store = Path(store) if store is not None else project_root() / STORE
    todo = tasks("dyna_ppo", scale, folder=store)

    def priority(t):
        arm, env_id = t.params["variant"].split("__")
        if arm in HOPPER_EXTRA_ARMS:  # arm by arm, so that an interrupted grid leaves whole arms
            return (1, HOPPER_EXTRA_ARMS.index(arm), t.seed, 0, 0)
        return (0, t.seed, TABLE31_ENVS.index(env_id), TABLE31_ARMS.index(arm), 0)

    return sorted(todo, key=priority)


def load_grid(store: str | Path | None = None) -> dict[tuple[str, str, int], Any]:
    """Every stored run file of the grid, keyed by (arm, env_id, seed); missing runs are absent."""
    from thesis_rl.core.results import load_run, project_root

    store = Path(store) if store is not None else project_root() / STORE
    runs = {}
    for path in find_runs(store, "*__*_s*"):
        variant, _, seed = parse_run_file(path)
        arm, env_id = variant.split("__")
        runs[(arm, env_id, seed)] = load_run(path)
    return runs


def load_deciding(store: str | Path | None = None) -> dict[tuple[str, str, int], Any]:
    """Every finished run file of the deciding grid (:data:`DECIDING_STORE`), keyed by
    (arm, env_id, seed) like :func:`load_grid`; a convergence run (``<arm>__<env>__1M``) has
    ``env_id`` ``"<env>/1M"``. Unfinished runs (a checkpoint, no run file) are absent."""
    from thesis_rl.core.results import load_run, project_root

    store = Path(store) if store is not None else project_root() / DECIDING_STORE
    runs = {}
    for path in find_runs(store, "*__*_s*"):
        variant, _, seed = parse_run_file(path)
        arm, env_id, *part = variant.split("__")
        runs[(arm, env_id + "".join(f"/{x}" for x in part), seed)] = load_run(path)
    return runs


# ============================================================================ Table 3.1
def improvement_ratio(r_model: np.ndarray, r_base: np.ndarray, *, sign_safe: bool = False) -> float:
    """Table 3.1's (1/E) Σ_e (R^M_e - R^B_e) / R^B_e, in %, over the epochs where both are defined.

    ``sign_safe`` divides by ``|R^B_e|`` instead: with negative rewards (Pendulum) the literal ratio
    flips sign, so that a *better* agent (less negative R^M) gives a *negative* improvement.
    """
    rm, rb = np.asarray(r_model, float), np.asarray(r_base, float)
    if rm.shape != rb.shape:
        raise ValueError(f"the two runs have different numbers of epochs: {rm.shape} vs {rb.shape}")
    ok = np.isfinite(rm) & np.isfinite(rb) & (rb != 0)
    if not ok.any():
        return float("nan")
    denom = np.abs(rb[ok]) if sign_safe else rb[ok]
    return float(100.0 * np.mean((rm[ok] - rb[ok]) / denom))


R_READINGS = {"epoch reward sum": "real_reward_sum", "episode return": "mean_return"}
"""Two readings of Table 3.1's "R is a cumulative reward in an epoch": the sum of the rewards of the
epoch's T real steps, or the mean return of the episodes that ended in the epoch (the run-file
column)."""


def seeds_of(runs: dict, arm: str, env_id: str) -> list[int]:
    return sorted(s for (a, e, s) in runs if a == arm and e == env_id)


def paired_improvements(
    runs: dict,
    env_id: str,
    arm: str,
    base: str = "ppo",
    *,
    reading: str = "epoch reward sum",
    sign_safe: bool = True,
    epochs: int | None = None,
) -> np.ndarray:
    """Table 3.1's ratio (%) of ``arm`` over ``base`` for every seed both have, over their first
    ``epochs`` epochs (default: all the shorter run has); one value per seed, seeds paired."""
    col = R_READINGS[reading]
    out = []
    for seed in sorted(set(seeds_of(runs, arm, env_id)) & set(seeds_of(runs, base, env_id))):
        rm, rb = runs[(arm, env_id, seed)].table[col], runs[(base, env_id, seed)].table[col]
        n = min(len(rm), len(rb), epochs or len(rm))
        out.append(improvement_ratio(rm[:n], rb[:n], sign_safe=sign_safe))
    return np.asarray(out)


def acceptance(table) -> np.ndarray:
    """Per-epoch acceptance rate of the gate, accepted / candidate simulated transitions (NaN if
    none), from a run file's table or a result's curve."""
    cand, acc = np.asarray(table["sim_candidates"], float), np.asarray(table["sim_accepted"], float)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(cand > 0, acc / np.maximum(cand, 1), np.nan)


def early_late_gaps(
    runs: dict, env_id: str, arm: str, base: str = "ppo", *, epochs: int | None = None
) -> np.ndarray:
    """§3.3.2's convergence, per paired seed: the absolute Table 3.1 ratio of ``arm`` over
    ``base`` in the first third of the epochs minus the absolute ratio in the last third
    (sign-safe, %), over the first ``epochs`` epochs; > 0 where the gap shrinks."""
    out = []
    for seed in sorted(set(seeds_of(runs, arm, env_id)) & set(seeds_of(runs, base, env_id))):
        rm = runs[(arm, env_id, seed)].table["real_reward_sum"]
        rb = runs[(base, env_id, seed)].table["real_reward_sum"]
        n = min(len(rm), len(rb), epochs or len(rm))
        third = n // 3
        early = improvement_ratio(rm[:third], rb[:third], sign_safe=True)
        late = improvement_ratio(rm[n - third : n], rb[n - third : n], sign_safe=True)
        out.append(abs(early) - abs(late))
    return np.asarray(out)


def gate_summary(runs: dict, arm: str, env_id: str) -> dict[str, float]:
    """How a gated arm's gate filtered, over all its seeds and epochs.

    Keys: ``accepted``, the acceptance pooled over candidates (``sim_accepted`` /
    ``sim_candidates``); ``kept``, the share kept for training once skipped epochs are thrown
    away (``sim_kept``); ``epoch p10/p50/p90``, points of the per-epoch acceptance; ``skipped``,
    the share of epochs skipped; ``partial``, the share of epochs with an acceptance between 5
    and 95 %; ``selection KL``, the selection bias (mean ``selection_kl``, nats per state, over
    the epochs where it was measured; NaN when never); ``seeds``."""
    tables = [r.table for r in by_seed(runs, arm, env_id).values()]
    if not tables:
        raise KeyError(f"no runs of {arm!r} on {env_id!r}")

    def pooled(col):
        return np.concatenate([np.asarray(t[col], float) for t in tables])

    cand, acc, kept = pooled("sim_candidates"), pooled("sim_accepted"), pooled("sim_kept")
    rate = np.concatenate([acceptance(t) for t in tables])
    rate = rate[np.isfinite(rate)]
    kl = pooled("selection_kl")
    q10, q50, q90 = np.quantile(rate, [0.1, 0.5, 0.9]) if len(rate) else (np.nan,) * 3
    return {
        "seeds": len(tables),
        "accepted": float(acc.sum() / cand.sum()) if cand.sum() else np.nan,
        "kept": float(kept.sum() / cand.sum()) if cand.sum() else np.nan,
        "epoch p10": float(q10),
        "epoch p50": float(q50),
        "epoch p90": float(q90),
        "skipped": float(np.nanmean(pooled("sim_skipped"))),
        "partial": float(np.mean((rate > 0.05) & (rate < 0.95))) if len(rate) else np.nan,
        "selection KL": float(np.nanmean(kl)) if np.isfinite(kl).any() else np.nan,
    }


def same_as_base(runs: dict, env_id: str, arm: str, base: str = "ppo") -> dict[str, Any]:
    """Whether a gated arm is its ``base`` by construction: a gate that skips every epoch's
    simulations leaves each epoch pure PPO, so its run is PPO's, seed for seed.

    Keys: ``seeds``; ``kept``, the simulated transitions kept for training, summed over seeds
    and epochs (``sim_kept``); ``skipped``, the share of epochs skipped (``sim_skipped``);
    ``identical``, how many seeds have the epoch reward sums of ``base``'s run of the same seed,
    bit for bit; ``paired``, how many seeds ``base`` has of them."""
    group = by_seed(runs, arm, env_id)
    if not group:
        raise KeyError(f"no runs of {arm!r} on {env_id!r}")
    paired = [s for s in group if (base, env_id, s) in runs]
    same = sum(
        np.array_equal(
            group[s].table["real_reward_sum"], runs[(base, env_id, s)].table["real_reward_sum"]
        )
        for s in paired
    )
    return {
        "seeds": len(group),
        "kept": int(sum(np.sum(r.table["sim_kept"]) for r in group.values())),
        "skipped": float(np.mean(np.concatenate([r.table["sim_skipped"] for r in group.values()]))),
        "identical": int(same),
        "paired": len(paired),
    }


def error_ratios(
    runs: dict, arm: str, env_id: str, baseline: str = "linear", k: int = 1, skip: int = 5
) -> np.ndarray:
    """Per seed of (``arm``, ``env_id``): the model's ``k``-step error over ``baseline``'s
    (``err<k>_model`` / ``err<k>_<baseline>``), averaged over the epochs after the first
    ``skip``; below 1 where the model predicts better."""
    out = []
    for r in by_seed(runs, arm, env_id).values():
        n = len(r.table["update"])
        ratio = np.asarray(r.table[f"err{k}_model"], float) / np.asarray(
            r.table[f"err{k}_{baseline}"], float
        )
        out.append(float(np.nanmean(ratio[min(skip, n // 2) :])))
    return np.asarray(out)


def validity(runs: dict, arm: str, env_id: str, skip: int = 5) -> tuple[Any, np.ndarray]:
    """The validity check inside a grid: :func:`model_check_table` averaged over the seeds of
    (``arm``, ``env_id``), and per seed the mean of :func:`beats_copy` (1 - model / copy-state
    one-step error, epochs after the first ``skip``)."""
    group = list(by_seed(runs, arm, env_id).values())
    if not group:
        raise KeyError(f"no runs of {arm!r} on {env_id!r}")
    tables = [model_check_table(r.table, skip) for r in group]
    mean = sum(tables[1:], tables[0]) / len(tables)
    return mean, np.asarray([float(np.mean(beats_copy(r.table, skip))) for r in group])


def on_episode_grid(runs: list, n_points: int = 60) -> tuple[np.ndarray, np.ndarray]:
    """Fig. 3.5's x-axis: each run's per-epoch mean episode return interpolated onto a common grid
    of collected episodes (up to the fewest any run collected); returns (grid, runs x points)."""
    ends = [float(r.table["episodes"][-1]) for r in runs]
    starts = [float(r.table["episodes"][0]) for r in runs]
    grid = np.linspace(max(starts), min(ends), n_points)
    ys = []
    for r in runs:
        ep, ret = r.table["episodes"].astype(float), r.table["mean_return"].astype(float)
        ok = np.isfinite(ret)
        ys.append(np.interp(grid, ep[ok], ret[ok]))
    return grid, np.asarray(ys)


# the grid's settings (from the registry) are part of this module's interface for the chapter
__all__ = [
    "ARMS",
    "GRID_SEEDS",
    "GRID_STEPS",
    "HOPPER_EXTRA_ARMS",
    "R_READINGS",
    "STORE",
    "TABLE31_ARMS",
    "TABLE31_ENVS",
    "acceptance",
    "beats_copy",
    "early_late_gaps",
    "error_ratios",
    "gate_summary",
    "grid_tasks",
    "improvement_ratio",
    "load_grid",
    "model_check_table",
    "on_episode_grid",
    "paired_improvements",
    "run_experiment",
    "run_file",
    "run_population",
    "same_as_base",
    "seeds_of",
    "validity",
]


def model_check_table(curve, skip: int = 5) -> Any:
    """The validity check of one run (:mod:`thesis_rl.rl.model_check`): the mean k-step error
    (σ units) of the model and of copy, mean and linear over the epochs after the first
    ``skip`` (fewer if the run is short), one row per k."""
    import pandas as pd

    from thesis_rl.rl.model_check import BASELINES, STEPS

    n = len(curve["update"])
    first = min(skip, n // 2)
    return pd.DataFrame(
        {
            name: {
                f"{k}-step": float(np.nanmean(np.asarray(curve[f"err{k}_{name}"])[first:]))
                for k in STEPS
            }
            for name in ("model", *BASELINES)
        }
    )


def beats_copy(curve, skip: int = 5) -> np.ndarray:
    """Per epoch after the first ``skip``: 1 - (model's one-step error / copy-state's); > 0
    where the model predicts better than "the state does not move"."""
    n = len(curve["update"])
    first = min(skip, n // 2)
    ratio = np.asarray(curve["err1_model"], float) / np.asarray(curve["err1_copy"], float)
    out = 1 - ratio[first:]
    return out[np.isfinite(out)]
