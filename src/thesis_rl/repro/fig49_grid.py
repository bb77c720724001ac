"""Reading a Fig. 4.9 grid (§4.3.2): PPO seeds on the codes of several trained encoders of each
kind, and controls, stored as ``<arm>_<scale>_s<seed>.json.gz`` in one folder
(``thesis-rl run ch4_fig49`` and ``thesis-rl run ch4_drive``).

A grid arm's runs on one encoder share that encoder's quality, so they are not independent
draws of "a VAE": the verdict's interval is the t-interval over encoder-level means (Welch's
for a difference), :func:`thesis_rl.repro.latent_runs.grid_arm_intervals`. An arm with runs
missing is *partial*, and no verdict is drawn from it: :func:`differences` hands on only the
comparisons whose two arms are complete.

The task check (:mod:`thesis_rl.repro.task_check`) is read on the grid too, by
:func:`task_readings`: the ground-truth state arm against the blind agent, and the state arm's
plateau, each once its arms are complete."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

INTERVALS = {
    "t_encoders": "t over encoders (the verdict's)",
    "hierarchical": "hierarchical bootstrap",
    "t_runs": "t over runs",
}
"""the three intervals a grid table shows, by key of
:func:`~thesis_rl.repro.latent_runs.grid_arm_intervals`, with their column names"""


def complete(grid: Mapping[str, Mapping[int, Any]], seeds: Mapping[str, Sequence[int]], name: str):
    """Whether every seed of arm ``name`` in ``seeds`` is stored in ``grid``."""
    return name in grid and len(grid[name]) == len(seeds[name])


def groups(grid: Mapping[str, Mapping[int, Any]], name: str, last: int) -> list:
    """The final returns (the mean of the last ``last`` episodes) of arm ``name``'s stored runs,
    one group per encoder read (a control: one group per run)."""
    from thesis_rl.repro.latent_runs import encoder_groups

    return encoder_groups(grid.get(name, {}), last)


def arm_table(grid, seeds, names: Mapping[str, str], last: int, n_boot: int):
    """One row per arm of ``seeds``: runs stored of those wanted, encoders read, and the mean
    final return with each interval of :data:`INTERVALS` (``n/a`` below two groups)."""
    import pandas as pd

    from thesis_rl.repro.latent_runs import grid_arm_intervals
    from thesis_rl.repro.report import interval_text

    rows = {}
    for name, want in seeds.items():
        g = groups(grid, name, last)
        ci = grid_arm_intervals(g, n_boot)
        rows[names.get(name, name)] = {
            "runs stored": f"{len(grid.get(name, {}))} of {len(want)}",
            "encoders read": len(g) if g else "none",
            **{col: interval_text(ci[key], ".1f", missing="n/a") for key, col in INTERVALS.items()},
        }
    table = pd.DataFrame.from_dict(rows, orient="index").astype(object).fillna("not stored")
    table.index.name = f"last {last} episodes"
    return table


def differences(
    grid, seeds, pairs: Sequence[tuple[str, str]], names: Mapping[str, str], last: int, n_boot: int
):
    """Arm a minus arm b for each ``(a, b)`` of ``pairs``: ``(table, done)``. The table has a
    row per pair, its state (``complete``, ``partial``, or too few encoders for an interval),
    each interval of :data:`INTERVALS`, and the smallest difference the verdict's interval would
    detect with 80 % power (:func:`thesis_rl.core.stats.detectable_of`); ``done`` maps the pairs
    whose two arms are complete to the verdict's estimate (t over encoders)."""
    import pandas as pd

    from thesis_rl.core.stats import detectable_of
    from thesis_rl.repro.latent_runs import grid_difference
    from thesis_rl.repro.report import interval_text

    rows, done = {}, {}
    for a, b in pairs:
        d = grid_difference(groups(grid, a, last), groups(grid, b, last), n_boot)
        finished = d is not None and complete(grid, seeds, a) and complete(grid, seeds, b)
        row = {
            "state": "fewer than 2 encoders stored"
            if d is None
            else "complete"
            if finished
            else "partial"
        }
        if d is not None:
            row.update({col: interval_text(d[key], ".1f") for key, col in INTERVALS.items()})
            row["detectable (80 % power)"] = f"±{detectable_of(d['t_encoders']):.1f}"
        if finished:
            done[a, b] = d["t_encoders"]
        rows[f"{names.get(a, a)} − {names.get(b, b)}"] = row
    return pd.DataFrame.from_dict(rows, orient="index").fillna(""), done


def task_readings(grid, seeds, last: int) -> dict[str, Any]:
    """The task check on a grid with ``state`` and ``blind`` arms: ``beats_blind``, state minus
    blind in final return (:func:`thesis_rl.repro.task_check.beats_blind`), and ``plateau``,
    the state arm's plateau margin (:func:`thesis_rl.repro.task_check.plateau_margin`), each
    None until its arms are complete; ``state_runs``, the state arm's stored runs."""
    from thesis_rl.repro.latent_runs import final_returns
    from thesis_rl.repro.task_check import beats_blind, plateau_margin

    state = [r for _, r in sorted(grid.get("state", {}).items())]
    both = all(complete(grid, seeds, a) for a in ("state", "blind") if a in seeds)
    blind = [r for _, r in sorted(grid.get("blind", {}).items())]
    return {
        "beats_blind": beats_blind(final_returns(state, last), final_returns(blind, last))
        if both and "blind" in seeds
        else None,
        "plateau": plateau_margin(state) if complete(grid, seeds, "state") else None,
        "state_runs": state,
    }


def run_files(grid, names: Sequence[str]) -> list:
    """The run files of the stored runs of arms ``names``, and of the trained encoders they
    read (``data/ch4_encoders/<stem>.json.gz``), for a claim's provenance."""
    from pathlib import Path

    runs = [r for n in names for r in grid.get(n, {}).values()]
    encoders = sorted(
        {Path(str(m)).name for r in runs for m in (r.meta.get("models") or {}).values()}
    )
    return [r.path for r in runs] + [f"data/ch4_encoders/{m}.json.gz" for m in encoders]


def status_text(grid, seeds, names: Mapping[str, str] | None = None) -> str:
    """How much of a grid is stored, in words: the runs stored of those wanted, arm by arm (by
    ``names``), and the CPU time the stored runs took (their ``wall_time_s``, one process a
    core)."""
    import numpy as np

    names = names or {}
    want = sum(len(s) for s in seeds.values())
    runs = [r for arm in seeds for r in grid.get(arm, {}).values()]
    hours = sum(float(r.meta.get("wall_time_s") or np.nan) for r in runs) / 3600
    arms = ", ".join(
        f"{names.get(arm, arm)} {len(grid.get(arm, {}))} of {len(s)}" for arm, s in seeds.items()
    )
    took = f", which took {hours:.1f} CPU-hours" if runs and np.isfinite(hours) else ""
    return f"{len(runs)} of {want} runs stored ({arms}){took}"


def task_text(task: Mapping[str, Any], grid, seeds) -> str:
    """The task check of :func:`task_readings` in a sentence: each half's interval and whether
    it passes, or which runs it still waits for."""
    from thesis_rl.repro.report import interval_text
    from thesis_rl.repro.task_check import PLATEAU_RISE

    def stored(arm):
        return f"{len(grid.get(arm, {}))} of {len(seeds.get(arm, ()))}"

    def passes(e):
        if e.low > 0:
            return "passes"
        return "fails" if e.high < 0 else "not shown: the interval covers 0"

    parts = []
    e = task["beats_blind"]
    parts.append(
        f"the driving state minus the blind agent in final return is {interval_text(e, '.1f')} "
        f"(Welch t over runs; {passes(e)})"
        if e is not None
        else f"state against blind waits for its runs (state {stored('state')}, blind "
        f"{stored('blind')} stored)"
    )
    e = task["plateau"]
    if e is None:
        parts.append("the plateau check waits for every state run")
    else:
        rise = f"{100 * (PLATEAU_RISE - e.value):.1f} % of its level"
        parts.append(
            f"the plateau margin, 2 % minus the state arm's rise over its last tenth, is "
            f"{interval_text(e, '.3f')} ({passes(e)}), a rise of {rise}"
        )
    text = "; ".join(parts)
    return text[0].upper() + text[1:] + "."


COLLAPSE_SHARE = 0.5
"""a run has collapsed when its final mean return has lost more than this share of what it
gained from its first episodes to its best trailing mean ..."""
COLLAPSE_GAIN = 100.0
"""... where that gain was at least this much return (a tenth of the track's 1,000 points, so
that noise about a flat curve does not count)"""


def collapse_rows(grid, names: Mapping[str, str], window: int = 100) -> dict[str, dict]:
    """Per arm with stored runs: where its runs start (mean of their first ``window``
    episodes), their best trailing mean over ``window`` episodes, where they end (the last
    ``window``), how many of them collapsed (:data:`COLLAPSE_SHARE`, :data:`COLLAPSE_GAIN`),
    the largest approx-KL of an update (PPO's step size when it breaks down), and the policy's
    standard deviation over the last tenth of the updates (NaN where no run logged it): a
    narrower policy moves further in KL for the same step in its mean."""
    import numpy as np

    rows = {}
    for name, runs in grid.items():
        if not runs:
            continue
        start, best, end, fell, kl, spread = [], [], [], 0, [], []
        for run in runs.values():
            ret = np.asarray(run.table["return"], float)
            trail = np.convolve(ret, np.ones(window) / window, mode="valid")
            s, b, e = ret[:window].mean(), trail.max(), ret[-window:].mean()
            start.append(s), best.append(b), end.append(e)
            fell += bool(b - s >= COLLAPSE_GAIN and e < b - COLLAPSE_SHARE * (b - s))
            kl.append(float(np.nanmax(run.meta["curve"]["approx_kl"])))
            std = np.asarray(run.meta["curve"].get("policy_std", []), float)
            if len(std):
                spread.append(float(np.nanmean(std[-max(1, len(std) // 10) :])))
        rows[names.get(name, name)] = {
            "runs": len(runs),
            "first episodes": float(np.mean(start)),
            "best trailing mean": float(np.mean(best)),
            "last episodes": float(np.mean(end)),
            "collapsed": f"{fell} of {len(runs)}",
            "largest approx-KL": float(np.max(kl)),
            "policy std at the end": float(np.mean(spread)) if spread else float("nan"),
        }
    return rows


def collapse_text(table) -> str:
    """The collapses of :func:`collapse_rows` (as a table, one row per arm) in sentences."""
    if not len(table):
        return "No run of this grid is stored yet."
    import math

    def spread(row) -> str:
        std = row.get("policy std at the end", float("nan"))
        return "" if math.isnan(std) else f"; the policy's standard deviation at the end {std:.2f}"

    parts = [
        f"the {name} ({row['runs']} run{'s' * (row['runs'] > 1)}) climbed from "
        f"{row['first episodes']:.0f} to a best trailing mean of {row['best trailing mean']:.0f} "
        f"and ended at {row['last episodes']:.0f} ({row['collapsed']} collapsed; the largest "
        f"approx-KL of an update {row['largest approx-KL']:.2g}{spread(row)})"
        for name, row in table.iterrows()
    ]
    return "So far, " + "; ".join(parts) + "."
