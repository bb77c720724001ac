"""Chapter 3 (``book/03_confidence.md``): confidence-based model integration, read from its two
stored grids.

The page runs Dyna-PPO live and shows it; what it reads from the stored grids
(:mod:`thesis_rl.repro.dyna_grid`: the stored grid of ``thesis-rl run dyna_ppo`` and the grid
that decides of ``thesis-rl run ch3_grid``) is gathered here: the grids and their run files
(:class:`Grids`), what is stored of them, Table 3.1 and its claims, and the model checks."""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

HOPPER = "Hopper-v5"
LABEL = {"dyna": "Model simulations", "dyna_ci": "+Confidence interval"}
"""Table 3.1's names of its two columns, by the stored grid's arm"""
THESIS_31 = {
    ("dyna", "Pendulum-v1"): 2.89,
    ("dyna", HOPPER): 17.54,
    ("dyna", "Swimmer-v5"): -4.44,
    ("dyna_ci", "Pendulum-v1"): 12.28,
    ("dyna_ci", HOPPER): 31.84,
    ("dyna_ci", "Swimmer-v5"): 2.42,
}
"""Table 3.1: the improvement over PPO (%), by (column, environment)"""
MEASURE_31 = (
    "Table 3.1's (1/E) Σ_e (R^M_e − R^B_e)/|R^B_e| in %, R = sum of the "
    "epoch's real rewards, over all epochs; seeds paired; 95 % CI (t below "
    "30 runs) over seeds (stored grid)"
)
CHECK_MEASURE = (
    "1 - one-step error of the model / copy-state's, on each epoch's "
    "fresh real transitions before fitting, epochs after the fifth, one "
    "seed; the interval is over epochs of one run (not independent runs)"
)


@dataclasses.dataclass
class Grids:
    """The chapter's two grids: ``runs``, the stored grid in ``store``, and ``grid``, the grid
    that decides in ``grid_store``, each ``(arm, env_id, seed) -> Run`` of its finished runs."""

    store: Path
    runs: Mapping[tuple[str, str, int], Any]
    grid_store: Path
    grid: Mapping[tuple[str, str, int], Any]

    def files(self, arms: Iterable[str], env_id: str) -> list[Path]:
        """The stored grid's run files of ``arms`` on ``env_id`` (provenance)."""
        from thesis_rl.repro import dyna_grid

        arms = tuple(arms)
        return [
            dyna_grid.run_file(self.store, a, e, s)
            for (a, e, s) in sorted(self.runs)
            if a in arms and e == env_id
        ]

    def grid_files(self, arms: Iterable[str], env_id: str) -> list[Path]:
        """The deciding grid's run files of ``arms`` on ``env_id`` (a 1M-step run's env is
        ``"<env>/1M"``, its variant ``<arm>__<env>__1M``)."""
        from thesis_rl.repro.experiments import run_file

        arms = tuple(arms)
        return [
            run_file(self.grid_store, f"{a}__{e.replace('/', '__')}", "paper", s)
            for (a, e, s) in sorted(self.grid)
            if a in arms and e == env_id
        ]


def stored_status(g: Grids):
    """What of the stored grid is stored: ``(table, planned, missing, cpu_hours)``, the table one
    row per arm and environment (seeds, epochs, mean wall time), ``planned`` the run names the
    grid plans and ``missing`` those not stored yet, sorted."""
    import pandas as pd

    from thesis_rl.core.results import run_name
    from thesis_rl.repro import dyna_grid
    from thesis_rl.repro.report import by_seed

    planned = {t.name for t in dyna_grid.grid_tasks(g.store)}
    have = {run_name(dyna_grid.run_file(g.store, a, e, s)) for (a, e, s) in g.runs}
    table = pd.DataFrame(
        [
            {
                "arm": a,
                "env": e,
                "seeds": len(group),
                "epochs": len(next(iter(group.values())).table["update"]),
                "mean wall time (s)": np.mean([r.meta["wall_time_s"] for r in group.values()]),
            }
            for a, e in sorted({(a, e) for (a, e, s) in g.runs})
            for group in [by_seed(g.runs, a, e)]
        ]
    )
    hours = sum(r.cpu_share_s for r in g.runs.values()) / 3600
    return table, planned, sorted(planned - have), hours


def deciding_progress(tasks) -> Any:
    """The grid that decides, finished runs over planned ones per arm (rows) and environment
    (columns), from its sweep ``tasks``."""
    import pandas as pd

    from thesis_rl.repro.sweep import is_done

    done: dict[tuple[str, str], tuple[int, int]] = {}
    for t in tasks:
        arm, env = t.params["variant"].split("__", 1)
        n_done, n_all = done.get((arm, env), (0, 0))
        done[(arm, env)] = (n_done + is_done(t), n_all + 1)
    return (
        pd.Series({k: f"{a}/{b}" for k, (a, b) in done.items()})
        .unstack(fill_value="")
        .rename_axis("finished runs / planned")
    )


def model_check_claims(check_runs: Mapping[tuple[str, str], Any], scale: str) -> list:
    """The live model check as claims of kind "check", one per (environment, model): the
    transition model beats copying the state at one step on fresh real transitions."""
    from thesis_rl.core import stats
    from thesis_rl.repro import claims, dyna_grid

    return [
        claims.Claim(
            id=f"ch3.check.model_beats_copy.{env_id.split('-')[0].lower()}.{m}",
            source="§3.2.3 (validity check)",
            kind="check",
            statement=f"the {m} transition model predicts better than copying the state",
            measure=CHECK_MEASURE,
            ours=stats.ci(dyna_grid.beats_copy(r.curve)),
            scale=scale,
            section="does-the-model-work",
        )
        for (env_id, m), r in check_runs.items()
    ]


# ----------------------------------------------------------------------------- Table 3.1
def table31_estimates(runs) -> dict[tuple, Any]:
    """Table 3.1's improvement over PPO on the stored grid, every reading:
    ``(column, env, R reading, sign-safe) -> interval over paired seeds``."""
    from thesis_rl.core import stats
    from thesis_rl.repro import dyna_grid

    est = {}
    for arm, env_id in THESIS_31:
        for reading in dyna_grid.R_READINGS:
            for safe in (True, False):
                x = dyna_grid.paired_improvements(
                    runs, env_id, arm, reading=reading, sign_safe=safe
                )
                x = x[np.isfinite(x)]
                if len(x):
                    est[(arm, env_id, reading, safe)] = stats.ci(x)
    return est


def detectable(runs, arm: str, env_id: str) -> float:
    """The smallest effect the stored grid's paired seeds of ``arm`` detect on ``env_id`` (80 %
    power, α = 0.05), from the spread of the per-seed improvements; NaN below two seeds."""
    from thesis_rl.core import stats
    from thesis_rl.repro import dyna_grid

    x = dyna_grid.paired_improvements(runs, env_id, arm)
    x = x[np.isfinite(x)]
    if len(x) < 2:
        return np.nan
    return stats.detectable_effect(float(x.std(ddof=1)), len(x))


def table31(est: Mapping[tuple, Any], runs):
    """Table 3.1 against ours: the thesis's number, the smallest effect the seeds detect, and
    each reading of :func:`table31_estimates` (``no runs`` where none is stored)."""
    import pandas as pd

    from thesis_rl.repro import dyna_grid
    from thesis_rl.repro.report import interval_text

    def cell(e):
        return interval_text(e, "+.2f") + f" (n={e.n})" if e else "no runs"

    table = pd.DataFrame(
        {
            (reading, "sign-safe" if safe else "literal"): {
                f"{LABEL[arm]} · {env_id}": cell(est.get((arm, env_id, reading, safe)))
                for (arm, env_id) in THESIS_31
            }
            for reading in dyna_grid.R_READINGS
            for safe in (True, False)
        }
    )
    table.insert(0, ("thesis", "(%)"), [f"{THESIS_31[k]:+.2f}" for k in THESIS_31])
    table.insert(
        1,
        ("detectable (%)", "80 % power"),
        [f"±{detectable(runs, *k):.1f}" for k in THESIS_31],
    )
    return table


def stored_table31_claims(est: Mapping[tuple, Any], g: Grids) -> dict[str, Any]:
    """Table 3.1's claims on the stored grid (the literal model), by id: the epoch reward sum
    with the sign-safe ratio, every other reading beside it. They are recorded after the grid
    that decides has been read, which may take their place."""
    from thesis_rl.repro import claims, dyna_grid

    records = []
    for (arm, env_id), value in THESIS_31.items():
        e = est.get((arm, env_id, "epoch reward sum", True))
        if e is None:
            continue
        task = env_id.split("-")[0]
        others = tuple(
            claims.Reading(
                name=f"R = {rd}, {'sign-safe' if safe else 'literal'} ratio",
                ours=est[(arm, env_id, rd, safe)],
            )
            for rd in dyna_grid.R_READINGS
            for safe in (True, False)
            if (rd, safe) != ("epoch reward sum", True) and (arm, env_id, rd, safe) in est
        )
        records.append(
            claims.Claim(
                id=f"ch3.table3_1.{task.lower()}.{'model' if arm == 'dyna' else 'ci'}",
                source="§3.3.2, Table 3.1",
                kind="magnitude",
                statement=f"'{LABEL[arm]}' improves on PPO by {value:+.2f} % on {task}",
                measure=MEASURE_31,
                ours=e,
                thesis_value=value,
                direction=1 if value > 0 else -1,
                scale="paper",
                runs=g.files(("ppo", arm), env_id),
                section="table-3-1",
                unit="%",
                reading="R = epoch reward sum, ratio over |R^B| (sign-safe)",
                checks=(f"ch3.check.model_beats_copy.{task.lower()}.literal",),
                other_readings=others,
            )
        )
    return {c.id: c for c in records}
