"""Chapter 3 (``book/03_confidence.md``), continued from :mod:`.confidence`: Table 3.1 on the grid
that decides, the claims it records in place of the stored grid's, and what Swimmer would
need."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from thesis_rl.repro.chapters.confidence import LABEL, THESIS_31, Grids

GATE_READINGS = {
    "res_ci_drop": "Algorithm 1's rule: drop a rejected transition",
    "res_variance": "§3.1: reject when the MC-dropout spread is beyond",
}
"""the thesis's other readings of its gate, read beside Table 3.1 on Hopper"""
DECIDING_MEASURE = (
    "Table 3.1's (1/E) Σ_e (R^M_e − R^B_e)/|R^B_e| in %, R = sum of "
    "the epoch's real rewards, over all epochs; seeds paired; 95 % "
    "CI (t below 30 runs) over seeds (the grid that decides)"
)


def improvements(grid) -> dict[tuple[str, str, str], np.ndarray]:
    """``(model, Table 3.1 column, env) ->`` the per-seed improvement over PPO (%) on the grid
    that decides, where at least two seeds have finished."""
    from thesis_rl.repro import dyna_grid, settings

    out = {}
    for env_id in settings.TABLE31_ENVS:
        for model, arms in dyna_grid.MODEL_ARMS.items():
            for column, arm in zip(("dyna", "dyna_ci"), arms):
                x = dyna_grid.paired_improvements(grid, env_id, arm)
                x = x[np.isfinite(x)]
                if len(x) >= 2:
                    out[(model, column, env_id)] = x
    return out


def complete(grid_imp: Mapping[tuple, np.ndarray], key: tuple[str, str, str]) -> bool:
    """Whether every planned seed of ``key`` (model, column, env) has its improvement."""
    from thesis_rl.repro import settings

    return len(grid_imp.get(key, ())) == len(settings.DECIDING_SEEDS[key[2]])


def is_ppo(same: Mapping[tuple, Mapping[str, Any]], env_id: str, arm: str) -> bool:
    """Whether every seed of ``arm`` on ``env_id`` is PPO's run (``same``: (env, arm) ->
    :func:`thesis_rl.repro.dyna_grid.same_as_base`)."""
    s = same.get((env_id, arm))
    return bool(s) and s["kept"] == 0 and s["identical"] == s["seeds"]


def final_claims(stored31, grid_imp, mech, same, g: Grids) -> list:
    """Table 3.1's claims as recorded: where an environment's primary arms have finished on the
    grid that decides, from them (the literal model, the gate's other readings on Hopper and the
    stored grid beside them), else the stored grid's (``stored31``: id -> claim). ``mech`` holds
    the pass rates that say why an arm is PPO; ``same`` which arms are."""
    from thesis_rl.core import stats
    from thesis_rl.repro import claims, dyna_grid, settings
    from thesis_rl.repro.report import by_seed

    identical = (
        "the ±1σ gate kept no simulated transition in any seed: this arm is "
        "PPO, seed for seed (real Hopper states pass the gate "
        f"{mech['real']:.1%} of the time, the model's predictions "
        f"{mech['primary']:.1%}, the literal model's {mech['literal']:.0%})"
    )
    n_gates = len(settings.DECIDING_SEEDS["Hopper-v5/gates"])
    final = []
    for (column, env_id), value in THESIS_31.items():
        task = env_id.split("-")[0].lower()
        key = f"ch3.table3_1.{task}.{'model' if column == 'dyna' else 'ci'}"
        old = stored31.get(key)
        if not complete(grid_imp, ("primary", column, env_id)):
            if old is not None:
                final.append(old)
            continue
        i = ("dyna", "dyna_ci").index(column)
        arms = ("ppo",) + tuple(a[i] for a in dyna_grid.MODEL_ARMS.values())
        others = []
        if complete(grid_imp, ("literal", column, env_id)):
            others.append(
                claims.Reading(
                    name="literal model (deciding grid)",
                    ours=stats.ci(grid_imp[("literal", column, env_id)]),
                    measure="s' predicted, this epoch's data, as in Table 3.2",
                )
            )
        for arm, name in GATE_READINGS.items():
            if column != "dyna_ci" or len(by_seed(g.grid, arm, env_id)) != n_gates:
                continue
            x = dyna_grid.paired_improvements(g.grid, env_id, arm)
            others.append(
                claims.Reading(
                    name=f"{name} (primary model, {n_gates} seeds)",
                    ours=stats.ci(x[np.isfinite(x)]),
                )
            )
        if old is not None:
            others.append(
                claims.Reading(
                    name=f"stored grid ({old.ours.n} seeds, literal model)",
                    ours=old.ours,
                    measure=old.measure,
                )
            )
            others += [
                dataclasses.replace(r, name=f"stored grid: {r.name}") for r in old.other_readings
            ]
        final.append(
            claims.Claim(
                id=key,
                source="§3.3.2, Table 3.1",
                kind="magnitude",
                statement=f"'{LABEL[column]}' improves on PPO by {value:+.2f} % on "
                f"{env_id.split('-')[0]}",
                measure=DECIDING_MEASURE,
                ours=stats.ci(grid_imp[("primary", column, env_id)]),
                thesis_value=value,
                direction=1 if value > 0 else -1,
                scale="paper",
                unit="%",
                reading="primary model (settings.PRIMARY_MODEL), R = epoch reward sum, "
                "sign-safe ratio",
                checks=(f"ch3.check.grid_model_beats_copy.{task}.primary",),
                other_readings=tuple(others),
                runs=g.grid_files(arms, env_id),
                section="the-grid-that-decides",
                identical=identical
                if column == "dyna_ci" and is_ppo(same, env_id, "dyna_ci_res")
                else "",
            )
        )
    return final


def final_table(final: Sequence[Any], recorded_checks: Mapping[str, Any]):
    """Table 3.1 as recorded, one row per claim: ours, the thesis's, the model it reads and the
    verdict (with the checks recorded so far)."""
    import pandas as pd

    from thesis_rl.repro import claims
    from thesis_rl.repro.report import interval_text

    return pd.DataFrame(
        [
            {
                "claim": c.id.removeprefix("ch3.table3_1."),
                "ours (%)": interval_text(c.ours, "+.2f"),
                "thesis (%)": c.thesis_value,
                "model": "primary" if "decides" in c.measure else "literal",
                "verdict": claims.verdict(c, recorded_checks),
            }
            for c in final
        ]
    ).set_index("claim")


def cpu_hours(g: Grids, arm: str, env_id: str) -> float:
    """Mean CPU-hours of one run of ``arm`` on ``env_id`` (its share of its process,
    ``Run.cpu_share_s``), from the grid that decides, else the stored grid."""
    from thesis_rl.repro.report import by_seed

    group = by_seed(g.grid, arm, env_id) or by_seed(g.runs, arm, env_id)
    return float(np.mean([r.cpu_share_s / 3600 for r in group.values()]))


def swimmer_need(final: Sequence[Any], g: Grids) -> str:
    """What Swimmer's Table 3.1 cells would need to be decided, in Markdown: per undecided cell,
    the runs per arm (:func:`thesis_rl.repro.claims.runs_needed`) and the CPU-hours with their
    PPO runs."""
    from thesis_rl.repro import claims, dyna_grid
    from thesis_rl.repro.report import interval_text

    need = []
    for c in final:
        if ".swimmer." not in c.id or claims.runs_needed(c) is None:
            continue
        i = 0 if c.id.endswith(".model") else 1
        column = ("dyna", "dyna_ci")[i]
        primary = "decides" in c.measure  # from the grid that decides
        arm = dyna_grid.MODEL_ARMS["primary"][i] if primary else column
        n = claims.runs_needed(c)
        hours = n * sum(cpu_hours(g, a, "Swimmer-v5") for a in ("ppo", arm))
        need.append(
            f"'{LABEL[column]}' {interval_text(c.ours, '+.2f')} % "
            f"(n = {c.ours.n}) against the thesis's {c.thesis_value:+.2f} % "
            "would need "
            f"{claims.runs_needed_text(c)} per arm, about {hours:,.0f} "
            "CPU-hours with its PPO runs (each run's share of a core, as the "
            "stored runs took it)"
        )
    if not need:
        return "Swimmer's numbers decide its Table 3.1 cells already."
    return (
        "**Swimmer cannot be settled at any affordable count.** Its "
        "per-seed improvements spread so widely that, if the effect and "
        "the spread stayed as measured, " + "; ".join(need) + ". Its 5 "
        "seeds show the spread; they do not decide."
    )


def findings(
    final,
    recorded,
    *,
    abl_grid,
    abl_est,
    conv_1m,
    ratio,
    stored31,
    stored_random,
    acc_table,
    ref_runs,
    rho,
    gate_name: str,
) -> dict[str, str]:
    """The numbers the chapter's findings quote, name -> text: Table 3.1 as recorded
    (``final``; a cell whose arm is PPO reads "exactly 0"), each with its interval's kind and its
    verdict (``recorded``: the checks), the thesis's numbers, Fig. 3.6 (``abl_grid``), the
    convergence at 1M steps (``conv_1m``), Swimmer's model over copying (``ratio``), and the
    stored grid's readings (``stored31``, ``abl_est``, ``stored_random``, the acceptance of the
    gate named ``gate_name`` in ``acc_table``, the pass rates of ``ref_runs``, ``rho``)."""
    from thesis_rl.core import stats
    from thesis_rl.repro import claims, dyna_grid, report
    from thesis_rl.repro.chapters.confidence import HOPPER, THESIS_36
    from thesis_rl.repro.report import interval_text

    out: dict[str, str] = {}

    def found(name, e, spec="+.1f", unit=" %"):
        out[name] = interval_text(e, spec, unit=unit)
        out[name + "_kind"] = f"{stats.interval_kind(e)}, n = {e.n}" if e else "—"

    by_id = {c.id: c for c in final}
    for env_id in dyna_grid.TABLE31_ENVS:
        task = env_id.split("-")[0].lower()
        for kind in ("model", "ci"):
            c = by_id.get(f"ch3.table3_1.{task}.{kind}")
            if c is not None and c.identical:  # the arm is PPO, seed for seed
                out[f"f_{task}_{kind}"] = "exactly 0"
                out[f"f_{task}_{kind}_kind"] = "equal to PPO by construction"
            else:
                found(f"f_{task}_{kind}", c and c.ours)
            out[f"f_{task}_{kind}_v"] = claims.verdict(c, recorded) if c else "not stored yet"
    out["f_hopper_t"] = f"{THESIS_31[('dyna', HOPPER)]:+.2f} %"
    out["f_swimmer_t"] = f"{THESIS_31[('dyna', 'Swimmer-v5')]:+.2f} %"
    out["f_hopper_ci_t"] = f"{THESIS_31[('dyna_ci', HOPPER)]:+.2f} %"
    found("f_abl", abl_grid.get("primary"))
    out["f_abl_t"] = f"{THESIS_36:+.2f} %"
    found("f_abl_literal", abl_grid.get("literal"))
    found("f_conv", conv_1m.get("dyna_res"), unit=" pp")
    out["f_swim_copy"] = f"{ratio.get(('Swimmer', 'primary'), np.nan):.2f}"
    # the first grid: the stored one, with the literal model
    found("f_old_hopper_ci", getattr(stored31.get("ch3.table3_1.hopper.ci"), "ours", None))
    found("f_old_abl", abl_est)
    found("f_old_random", stored_random)
    acc = acc_table.set_index("gate")["mean acceptance"] if len(acc_table) else {}
    out["f_old_acc"] = f"{acc.get(gate_name, np.nan):.0%}"
    passes = (
        [report.seed_means(ref_runs, c) for c in ("pilot_accept_k1", "ref_centred_k1")]
        if ref_runs
        else [[]] * 2
    )
    out["f_old_pass"] = f"{np.nanmean(passes[0]):.0%}"
    out["f_old_real"] = f"{np.nanmean(passes[1]):.1%}"
    found("f_old_rho", rho.get("dyna"), spec=".2f", unit="")
    return out


def deciding_table(grid_imp: Mapping[tuple, np.ndarray], recorded_checks: Mapping[str, Any]):
    """Table 3.1 on the grid that decides, one row per finished cell (environment, model,
    column): seeds finished of those planned, ours with its interval, the thesis's number, the
    smallest effect its seeds detect (80 % power) and the verdict (with the model check it rests
    on; "not finished" until every seed is in). None before any cell has two seeds."""
    import pandas as pd

    from thesis_rl.core import stats
    from thesis_rl.repro import claims, settings
    from thesis_rl.repro.report import interval_text

    rows = []
    for (model, column, env_id), x in grid_imp.items():
        e = stats.ci(x)
        task = env_id.split("-")[0].lower()
        check = f"ch3.check.grid_model_beats_copy.{task}.{model}"
        rows.append(
            {
                "env": env_id,
                "model": model,
                "column": LABEL[column],
                "seeds": f"{len(x)} of {len(settings.DECIDING_SEEDS[env_id])}",
                "ours (95 % CI)": interval_text(e, "+.2f"),
                "thesis": f"{THESIS_31[(column, env_id)]:+.2f}",
                "detectable": f"±{stats.detectable_effect(np.std(x, ddof=1), len(x)):.1f}",
                "verdict": claims.verdict_of(
                    e, THESIS_31[(column, env_id)], checks=(check,), recorded=recorded_checks
                )
                if complete(grid_imp, (model, column, env_id))
                else "not finished",
            }
        )
    return pd.DataFrame(rows).set_index(["env", "model", "column"]) if rows else None
