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

    def arm_complete(self, arm: str, env_id: str) -> bool:
        """Whether every planned seed of ``arm`` on ``env_id`` has finished in the grid that
        decides (:data:`thesis_rl.repro.settings.DECIDING_SEEDS`)."""
        from thesis_rl.repro import settings
        from thesis_rl.repro.report import by_seed

        return len(by_seed(self.grid, arm, env_id)) == len(settings.DECIDING_SEEDS[env_id])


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


# ------------------------------------------------------------------------- the model in the grid
GRID_CHECK_MEASURE = (
    "1 - one-step error of the model / copy-state's, on each epoch's "
    "fresh real transitions before fitting, epochs after the fifth, mean "
    "per seed of the ungated arm; 95 % CI (t below 30 runs) over seeds "
    "(the grid that decides)"
)


def grid_validity(grid) -> tuple[dict, dict]:
    """The model check measured by every run of the grid that decides, on its ungated arms:
    ``(valid, beats)``, ``(task, model) ->`` the error table of
    :func:`thesis_rl.repro.dyna_grid.validity` and ``(env, model) ->`` the per-seed margins over
    copying the state."""
    from thesis_rl.repro import dyna_grid, settings
    from thesis_rl.repro.report import by_seed

    valid, beats = {}, {}
    for env_id in settings.TABLE31_ENVS:
        for model, (arm, _) in dyna_grid.MODEL_ARMS.items():
            if by_seed(grid, arm, env_id):
                table, x = dyna_grid.validity(grid, arm, env_id)
                valid[(env_id.split("-")[0], model)] = table
                beats[(env_id, model)] = x
    return valid, beats


def versus_linear(grid, valid: Mapping[tuple, Any]):
    """The primary model against the predictors that need no learning, at 1, 5 and 10 steps:
    ``(vs_linear, table)``, ``(task, k) ->`` the interval over seeds of its error over the linear
    fit's, and the table (None before a model arm has finished), the literal model beside it."""
    import pandas as pd

    from thesis_rl.core import stats
    from thesis_rl.repro import dyna_grid, settings
    from thesis_rl.repro.report import interval_text

    vs_linear, rows = {}, {}
    for env_id in settings.TABLE31_ENVS:
        task = env_id.split("-")[0]
        if (task, "primary") not in valid:
            continue
        for k in (1, 5, 10):
            x = dyna_grid.error_ratios(grid, "dyna_res", env_id, k=k)
            vs_linear[(task, k)] = e = stats.ci(x)
            row = valid[(task, "primary")].loc[f"{k}-step"].round(3)
            rows[(task, f"{k}-step")] = {
                "primary": row["model"],
                "primary / linear": interval_text(e, ".2f"),
                **row[["linear", "copy", "mean"]],
            }
            if (task, "literal") in valid:
                literal = valid[(task, "literal")].loc[f"{k}-step", "model"]
                rows[(task, f"{k}-step")]["literal"] = round(literal, 3)
    table = pd.DataFrame(rows).T.rename_axis(["task", "error (σ)"]) if rows else None
    return vs_linear, table


def grid_check_claims(beats: Mapping[tuple, Any], g: Grids) -> list:
    """The grid's model checks, one per (environment, model) whose ungated arm has finished: the
    model beats copying the state at one step, over seeds."""
    from thesis_rl.core import stats
    from thesis_rl.repro import claims, dyna_grid

    out = []
    for (env_id, model), x in beats.items():
        task = env_id.split("-")[0]
        arm = dyna_grid.MODEL_ARMS[model][0]
        if not g.arm_complete(arm, env_id):
            continue
        out.append(
            claims.Claim(
                id=f"ch3.check.grid_model_beats_copy.{task.lower()}.{model}",
                source="§3.2.3 (validity check)",
                kind="check",
                statement=f"in the grid that decides, the {model} transition "
                "model predicts better than copying the state",
                measure=GRID_CHECK_MEASURE,
                ours=stats.ci(x),
                scale="paper",
                runs=g.grid_files((arm,), env_id),
                section="does-the-model-work-inside-the-grid",
            )
        )
    return out


def copy_ratios(valid: Mapping[tuple, Any]) -> dict[tuple, float]:
    """``(task, model) ->`` the one-step error of the model over copy-state's, in the grid."""
    return {k: t.loc["1-step", "model"] / t.loc["1-step", "copy"] for k, t in valid.items()}


def grid_model_findings(valid, vs_linear) -> tuple[dict[str, Any], dict[str, str]]:
    """The numbers the model-in-the-grid prose quotes: ``(values, markdown)``."""
    from thesis_rl.core import stats
    from thesis_rl.repro.report import interval_text

    ratio = copy_ratios(valid)
    markdown = {
        "grid_ratio": "; ".join(
            f"{task} {model} {r:.2f}" for (task, model), r in sorted(ratio.items())
        )
        or "no model arm has finished yet"
    }
    values = {
        f"lin_{task.lower()}_{k}": interval_text(e, ".2f") for (task, k), e in vs_linear.items()
    }
    if ("Hopper", "primary") in valid:
        hop, e = valid[("Hopper", "primary")], vs_linear[("Hopper", 1)]
        values["lin_hopper_model"] = f"{hop.loc['1-step', 'model']:.3f}"
        values["lin_hopper_linear"] = f"{hop.loc['1-step', 'linear']:.3f}"
        values["lin_hopper_word"] = "no better than" if e.high >= 1 else "better than"
        values["lin_kind"] = f"{stats.interval_kind(e)}, {e.n} seeds"
    return values, markdown


# ----------------------------------------------------------------------------- Fig. 3.6
THESIS_36 = 14.94
"""Fig. 3.6: the gate over no gate on Hopper (%)"""
ABL_STATEMENT = (
    "the ±σ gate improves on Dyna-PPO without it by 14.94 % averaged over epochs (Hopper, 5 runs)"
)
ABL_MEASURE = (
    "(1/E) Σ_e (R^gate_e − R^nogate_e)/|R^nogate_e| in %, R = epoch "
    "reward sum; paired seeds; 95 % CI (t below 30 runs)"
)


def ablation_claim(
    abl_grid: Mapping[str, Any],
    abl_est,
    keep_effect: Mapping[tuple, Any],
    labels: Mapping[str, str],
    matched: Mapping[str, str],
    n_gates: int,
    gated_is_ppo: bool,
    g: Grids,
):
    """Fig. 3.6's claim: on the grid that decides (the primary model, the literal one and the
    stored grid beside it, with the gate's readings that keep simulations over no gate) once its
    primary arms have finished, else on the stored grid; None with neither. ``abl_grid`` maps a
    model to the gate over no gate, ``abl_est`` is the stored grid's, ``keep_effect`` maps
    (arm, baseline) to the readings' effects, ``labels`` names the gate arms and ``matched``
    maps each reading to its random control; ``gated_is_ppo``: the primary gated arm kept no
    simulation (it is PPO, seed for seed)."""
    from thesis_rl.repro import claims, dyna_grid

    common = dict(
        id="ch3.fig3_6.hopper_ablation",
        source="§3.3.3, Fig. 3.6",
        kind="magnitude",
        statement=ABL_STATEMENT,
        thesis_value=THESIS_36,
        scale="paper",
        unit="%",
        section="the-ablation-fig-3-6",
    )
    if "primary" in abl_grid:
        others = [
            claims.Reading(name=f"{m} model (grid that decides)", ours=e)
            for m, e in abl_grid.items()
            if m != "primary"
        ]
        if abl_est is not None:
            others.append(
                claims.Reading(name=f"stored grid ({abl_est.n} seeds, literal model)", ours=abl_est)
            )
        others += [
            claims.Reading(
                name=f"{labels[a]} over no gate (primary model, {n_gates} seeds)", ours=e
            )
            for (a, base), e in keep_effect.items()
            if a in matched and base == "dyna_res"
        ]
        return claims.Claim(
            **common,
            measure=ABL_MEASURE + " (the grid that decides)",
            ours=abl_grid["primary"],
            note="the ±1σ gate on the primary model keeps no simulation on "
            "Hopper: its arm is PPO, seed for seed, so this reading measures "
            "PPO against Dyna-PPO; the readings that keep simulations are "
            "the other readings"
            if gated_is_ppo
            else "",
            reading="primary model (settings.PRIMARY_MODEL)",
            other_readings=tuple(others),
            runs=g.grid_files(dyna_grid.MODEL_ARMS["primary"], HOPPER),
            checks=("ch3.check.grid_model_beats_copy.hopper.primary",),
        )
    if abl_est is not None:
        return claims.Claim(
            **common,
            measure=ABL_MEASURE + " (stored grid)",
            ours=abl_est,
            runs=g.files(("dyna", "dyna_ci"), HOPPER),
            checks=("ch3.check.model_beats_copy.hopper.literal",),
        )
    return None


# ------------------------------------------------------------------------------ §3.3.2, convergence
CONV_STATEMENT = "'As the training proceeds, all three converge to a similar performance'"
CONV_MEASURE = (
    "|improvement of the gated agent over PPO| in the first third of the "
    "epochs minus in the last third (sign-safe Table 3.1 ratio, %); 95 % "
    "CI (t below 30 runs) over paired seeds"
)


def convergence_1m(grid) -> tuple[dict, str, dict]:
    """§3.3.2 on the grid that decides: the primary arms run to 1M steps on Hopper. Once every
    arm has all its seeds, the ungated and the gated arm's ``|early gap| − |late gap|``
    (``dyna_grid.early_late_gaps``, a CI over seeds). Returns ``(gaps, note, values)``: the
    gaps by arm (empty until then); the note that the gated arm is PPO bit for bit where it
    kept no simulated transition; and the values the page quotes (``finished``, each arm's
    finished seeds in words; ``kept``, the simulated transitions the gated arm kept;
    ``seeds``, the seeds each arm needs)."""
    from thesis_rl.core import stats
    from thesis_rl.repro import dyna_grid, settings
    from thesis_rl.repro.report import by_seed

    m1 = "Hopper-v5/1M"
    n_seeds = len(settings.DECIDING_SEEDS["Hopper-v5/convergence"])
    done = {a: len(by_seed(grid, a, m1)) for a in settings.DECIDING_CONVERGENCE_ARMS}
    gaps = {}
    if all(n == n_seeds for n in done.values()):
        for arm in ("dyna_res", "dyna_ci_res"):
            gaps[arm] = stats.ci(dyna_grid.early_late_gaps(grid, m1, arm))
    kept = sum(
        float(np.sum(r.table["sim_kept"])) for r in by_seed(grid, "dyna_ci_res", m1).values()
    )
    note = (
        "the gated arm kept no simulated transition in 1M steps: it is PPO "
        "bit for bit, so its gap is 0 by construction"
        if gaps and kept == 0
        else ""
    )
    finished = ", ".join(f"{a} {n} of {n_seeds}" for a, n in done.items())
    return gaps, note, {"finished": finished, "kept": kept, "seeds": n_seeds}


def convergence_claims(conv, conv_1m, note_1m: str, g: Grids) -> list:
    """§3.3.2's convergence claims, one per environment of ``conv`` (env -> the gated agent's
    ``|early gap| − |late gap|`` on the stored grid); on Hopper, once the 1M-step runs of the grid
    that decides have finished (``conv_1m``: arm -> the same for that arm), the ungated primary
    arm reads it, with the gated one (``note_1m`` says why it is PPO) and the stored grid beside
    it."""
    from thesis_rl.repro import claims, settings

    out = []
    for env_id, e in conv.items():
        task = env_id.split("-")[0].lower()
        c = claims.Claim(
            id=f"ch3.fig3_5.{task}.converge",
            source="§3.3.2, Fig. 3.5",
            kind="shape",
            statement=CONV_STATEMENT,
            measure=CONV_MEASURE,
            ours=e,
            scale="paper",
            runs=g.files(("ppo", "dyna_ci"), env_id),
            section="do-the-agents-converge-3-3-2",
            checks=(f"ch3.check.model_beats_copy.{task}.literal",),
            unit="pp",
        )
        if env_id == HOPPER and conv_1m:
            c = dataclasses.replace(
                c,
                measure=CONV_MEASURE.replace("the gated agent", "Dyna-PPO")
                + " (the grid that decides, 1M steps)",
                ours=conv_1m["dyna_res"],
                reading="primary model, no gate, 1M steps",
                other_readings=(
                    claims.Reading(
                        "primary model + ±1σ gate, 1M steps", conv_1m["dyna_ci_res"], note=note_1m
                    ),
                    claims.Reading(f"stored grid ({e.n} seeds, 200k steps)", e),
                ),
                runs=g.grid_files(settings.DECIDING_CONVERGENCE_ARMS, f"{HOPPER}/1M"),
                checks=("ch3.check.grid_model_beats_copy.hopper.primary",),
            )
        out.append(c)
    return out
