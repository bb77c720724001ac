"""Chapter 3 (``book/03_confidence.md``), continued from :mod:`.confidence`: the gate's readings
and their controls on Hopper, read from the two stored grids."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from thesis_rl.repro.chapters.confidence import HOPPER, Grids

RANDOM_STATEMENT = (
    "the confidence gate helps because it rejects untrustworthy "
    "simulations (implied by §3.2.4, §3.3.3)"
)
RANDOM_MEASURE = (
    "Table 3.1 ratio (sign-safe, epoch reward sum) of a gate reading over "
    "its random control, Hopper; 95 % CI (t below 30 runs) over paired "
    "seeds"
)


def readings_table(runs, readings: Mapping[str, str], epochs: int):
    """Every gate reading of the stored grid on Hopper over its first ``epochs`` epochs: seeds,
    the Table 3.1 ratio over PPO and over ungated Dyna-PPO (paired seeds), and the measured
    seconds per epoch of fitting the model and of simulating; ``readings`` maps each arm to its
    name."""
    import pandas as pd

    from thesis_rl.core import stats
    from thesis_rl.repro import dyna_grid, report
    from thesis_rl.repro.report import by_seed

    def seconds_per_epoch(group, column):
        if not group:
            return np.nan
        return np.mean(report.seed_means(group, column, first=epochs, skip_nan=False))

    rows = []
    for arm, label in readings.items():
        vs_ppo = dyna_grid.paired_improvements(runs, HOPPER, arm, base="ppo", epochs=epochs)
        vs_dyna = (
            dyna_grid.paired_improvements(runs, HOPPER, arm, base="dyna", epochs=epochs)
            if arm != "dyna"
            else np.array([])
        )
        group = by_seed(runs, arm, HOPPER)
        rows.append(
            {
                "agent": label,
                "seeds": len(vs_ppo),
                "vs PPO (%)": str(stats.ci(vs_ppo)) if len(vs_ppo) else "—",
                "vs Dyna-PPO (%)": str(stats.ci(vs_dyna)) if len(vs_dyna) else "—",
                "fit s/epoch": seconds_per_epoch(group, "t_fit_s"),
                "simulate s/epoch": seconds_per_epoch(group, "t_sim_s"),
            }
        )
    return pd.DataFrame(rows).set_index("agent")


def random_control_claim(
    keep_effect: Mapping[tuple, Any], matched: Mapping[str, str], stored_random, g: Grids
):
    """The control the thesis lacks: the gate against a random gate that keeps as much. On the
    grid that decides once Algorithm 1's rule has its count-matched control (``keep_effect``:
    (arm, baseline) -> effect; ``matched``: reading -> its control), with the data-calibrated
    box and the stored grid beside it; else on the stored grid's rate-matched random gate
    (``stored_random``); None with neither."""
    from thesis_rl.repro import claims

    drop_key = ("res_ci_drop", matched["res_ci_drop"])
    cal_key = ("res_calibrated", matched["res_calibrated"])
    found = None
    if drop_key in keep_effect:  # the matched controls of the grid that decides
        others = (
            [
                claims.Reading(
                    "data-calibrated box over its count-matched control", keep_effect[cal_key]
                )
            ]
            if cal_key in keep_effect
            else []
        )
        if stored_random is not None:
            others.append(
                claims.Reading(
                    "stored grid: ±1σ, literal model, over the rate-matched "
                    f"random gate ({stored_random.n} seeds, 48 epochs)",
                    stored_random,
                )
            )
        found = dict(
            ours=keep_effect[drop_key],
            other_readings=tuple(others),
            reading="Algorithm 1's rule (drop a rejected transition) on the "
            "primary model, over its control matched on the count kept",
            runs=g.grid_files(drop_key, HOPPER),
            checks=("ch3.check.grid_model_beats_copy.hopper.primary",),
            note="the ±1σ gate that re-simulates keeps nothing with the "
            "primary model on Hopper, so no control can be matched to it",
        )
    elif stored_random is not None:
        found = dict(
            ours=stored_random,
            measure=RANDOM_MEASURE + " (stored grid, first 48 epochs, rate-matched random gate)",
            runs=g.files(("dyna_ci", "random"), HOPPER),
            checks=("ch3.check.model_beats_copy.hopper.literal",),
        )
    if found is None:
        return None
    return claims.Claim(
        **{
            "id": "ch3.gate_beats_matched_random",
            "source": "§3.2.4 (a control the thesis lacks)",
            "kind": "ordering",
            "statement": RANDOM_STATEMENT,
            "measure": RANDOM_MEASURE,
            "scale": "paper",
            "unit": "%",
            "section": "gate-readings-and-controls-hopper",
            **found,
        }
    )


STORED_GATES = {
    "dyna_ci": "±1σ (§3.3.1)",
    "ci_k2": "±2σ",
    "ci_k3": "±3σ",
    "literal": "−σ < ŝ < σ (Alg. 1 l. 23)",
    "uncertainty": "MC-dropout spread",
    "ensemble": "ensemble disagreement",
    "random": "matched random",
}
"""the stored grid's gated arms on Hopper, by arm, with their names"""


def acceptance_table(runs, gates: Mapping[str, str], acc_est: Mapping[str, Any], epochs: int):
    """Per gate of the stored grid on Hopper, over its first ``epochs`` epochs: seeds, mean
    acceptance (accepted / candidates), epochs skipped, and ``acc_est``'s late − early rise."""
    import pandas as pd

    from thesis_rl.repro import dyna_grid, report
    from thesis_rl.repro.report import by_seed

    rows = []
    for arm, label in gates.items():
        group = by_seed(runs, arm, HOPPER)
        if not group:
            continue
        acceptance = report.seed_means(group, dyna_grid.acceptance, first=epochs)
        skipped = report.seed_means(group, "sim_skipped", first=epochs, skip_nan=False)
        rows.append(
            {
                "gate": label,
                "seeds": len(group),
                "mean acceptance": np.mean(acceptance),
                "epochs skipped": np.mean(skipped),
                "late − early acceptance": str(acc_est[arm]) if acc_est[arm] else "—",
            }
        )
    return pd.DataFrame(rows)


def acceptance_claim(acc_est: Mapping[str, Any], g: Grids):
    """§3.3.2's explanation of convergence as a claim: the ±1σ gate's acceptance rises over
    training (late − early, over seeds); None where the stored grid has no estimate."""
    from thesis_rl.repro import claims

    if not acc_est.get("dyna_ci"):
        return None
    return claims.Claim(
        id="ch3.s3_3_2.acceptance_rises",
        source="§3.3.2",
        kind="shape",
        statement=(
            "'as the model quality improves, it becomes less frequent that "
            "the generated simulation falls outside of the confidence interval'"
        ),
        measure=(
            "±1σ gate's acceptance rate (accepted / candidates), mean over "
            "the last third minus the first third of the first 48 epochs, "
            "Hopper; 95 % CI (t below 30 runs) over seeds"
        ),
        ours=acc_est["dyna_ci"],
        scale="paper",
        runs=g.files(("dyna_ci",), HOPPER),
        section="what-does-the-gate-do-acceptance-over-training",
        checks=("ch3.check.model_beats_copy.hopper.literal",),
        unit="fraction",
    )


GATE_ARMS = {
    "dyna_ci": ("±1σ · literal", "dyna"),
    "dyna_ci_res": ("±1σ", "dyna_res"),
    "res_ci_drop": ("±1σ, drop", "dyna_res"),
    "res_variance": ("spread", "dyna_res"),
    "res_calibrated": ("calibrated", "dyna_res"),
    "res_random": ("random, rate-matched", "dyna_res"),
    "res_ci_drop_matched": ("random, matched to drop", "dyna_res"),
    "res_calibrated_matched": ("random, matched to calibrated", "dyna_res"),
}
"""the grid that decides' gated arms: arm -> (name, the ungated arm of its model)"""
MATCHED = {"res_ci_drop": "res_ci_drop_matched", "res_calibrated": "res_calibrated_matched"}
"""a gate reading -> its random control, matched on the count of transitions it keeps"""


def gate_tables(grid) -> tuple[list[dict], list[dict]]:
    """What each gated arm of the grid that decides does, per environment: ``(rows, effects)``,
    the rows :func:`thesis_rl.repro.dyna_grid.gate_summary` with the per-epoch acceptance's 10,
    50 and 90 % points, and the effects the Table 3.1 ratio over PPO, over no gate and over its
    matched control (paired seeds, with how many of the planned seeds have finished)."""
    from thesis_rl.core import stats
    from thesis_rl.repro import dyna_grid, settings
    from thesis_rl.repro.report import by_seed, interval_text

    part = {a: "Hopper-v5/gates" for a in settings.DECIDING_GATE_ARMS}
    part |= {a: "Hopper-v5/matched" for a in MATCHED.values()}
    rows, effects = [], []
    for env_id in settings.TABLE31_ENVS:
        for arm, (label, ungated) in GATE_ARMS.items():
            group = by_seed(grid, arm, env_id)
            if not group:
                continue
            planned = len(settings.DECIDING_SEEDS[part.get(arm, env_id)])
            key = {"env": env_id.split("-")[0], "gate": label}
            summary = dyna_grid.gate_summary(grid, arm, env_id)
            q = [summary.pop(f"epoch p{k}") for k in (10, 50, 90)]
            rows.append(key | summary | {"per epoch": " / ".join(f"{v:.2f}" for v in q)})
            effect = key | {"seeds": f"{len(group)} of {planned}"}
            bases = {
                "over PPO": "ppo",
                "over no gate": ungated,
                "over its control": MATCHED.get(arm),
            }
            for name, base in bases.items():
                x = dyna_grid.paired_improvements(grid, env_id, arm, base=base)
                x = x[np.isfinite(x)]
                effect[f"{name} (%)"] = interval_text(stats.ci(x), "+.2f") if len(x) > 1 else "—"
            effects.append(effect)
    return rows, effects


def shrinkage_findings(curves: Mapping[str, Any], shrunk) -> dict[str, str]:
    """What the shrinkage sweep's prose quotes, per task (``shr_<task>_<key>``): the shrinkage
    at which the ±1σ gate accepts half the model's predictions and its one-step error there, the
    error with none (against copying the state), the pass rates at none, the share of epochs
    skipped, and where half the epochs are kept; ``shr_worse`` says whether keeping half is
    always worse than copying. ``curves``: env -> the sweep's curve; ``shrunk``: the stored
    replay run (its ``meta["replayed"]`` and ``meta["config"]["skip"]``)."""
    from thesis_rl.rl import shrinkage

    def error_at(c, lam):
        return np.interp(lam, c["lambda"], c["onestep_error"])

    out: dict[str, str] = {}
    worse = []  # per task: keeps half its epochs only when worse than copy
    keys = ("lam", "err", "copy", "err0", "acc0", "real", "gauss", "skip0", "rule", "keep", "keepx")
    for env_id in ("Hopper-v5", "Pendulum-v1", "Swimmer-v5"):
        task, c = env_id.split("-")[0].lower(), curves.get(env_id)
        v = dict.fromkeys(keys, "n/a")
        if c is not None:
            lam = shrinkage.crossing(c["lambda"], c["acceptance"], 0.5)
            keep = shrinkage.crossing(c["lambda"], c["skipped_share"], 0.5)
            rule = shrunk.meta["replayed"][env_id]["sim_skipped"]
            v = {
                "lam": f"{lam:.2f}",
                "err": f"{error_at(c, lam):.2f}",
                "copy": f"{c['copy_error'][0]:.2f}",
                "err0": f"{c['onestep_error'][0]:.2f}",
                "acc0": f"{c['acceptance'][0]:.1%}",
                "real": f"{c['real_pass'][0]:.1%}",
                "gauss": f"{c['gaussian_pass'][0]:.1%}",
                "skip0": f"{c['skipped_share'][0]:.0%}",
                "rule": f"{np.mean(rule[shrunk.meta['config']['skip'] :]):.0%}",
                "keep": f"{error_at(c, keep):.2f}",
                "keepx": f"{error_at(c, keep) / c['copy_error'][0]:.1f}",
            }
            worse.append(error_at(c, keep) > c["copy_error"][0])
        out |= {f"shr_{task}_{k}": x for k, x in v.items()}
    out["shr_worse"] = "worse than" if worse and all(worse) else "not always worse than"
    return out


def calibration_claims(rho: Mapping[str, Any], g: Grids) -> list:
    """The gate's premise as checks, one per model arm of ``rho`` (arm -> Spearman ρ of the
    MC-dropout spread against the actual one-step error, a mean per seed, on Hopper)."""
    from thesis_rl.repro import claims

    return [
        claims.Claim(
            id=f"ch3.mc_dropout_calibration.{arm}",
            source="§3.2.2 (premise of the gate)",
            kind="check",
            statement=(
                "MC-dropout's prediction variance measures the model's "
                "uncertainty (Gal & Ghahramani 2016)"
            ),
            measure=(
                "Spearman ρ between the MC-dropout spread and the actual one-step "
                "error on held-out real transitions, mean over epochs per seed; "
                "95 % CI (t below 30 runs) over seeds (Hopper)"
            ),
            ours=e,
            scale="paper",
            runs=g.files((arm,), HOPPER),
            section="does-mc-dropout-know-when-it-is-wrong",
            unit="ρ",
        )
        for arm, e in rho.items()
    ]


def model_steps_claim(more_steps, g: Grids):
    """§3.3.2's model-step sweep as a claim: the improvement over PPO with N = 128 minus with
    N = 256 (``more_steps``, paired over seeds); None before the sweep is stored."""
    from thesis_rl.repro import claims

    if more_steps is None:
        return None
    return claims.Claim(
        id="ch3.s3_3_2.more_steps_not_better",
        source="§3.3.2",
        kind="shape",
        statement="'adding further model simulations does not necessarily improve the performance'",
        measure=(
            "improvement over PPO (sign-safe, %) with N = 128 minus with N = "
            "256 (±1σ gate, Hopper, first 48 epochs); paired 95 % CI (t below "
            "30 runs) over seeds"
        ),
        ours=more_steps,
        scale="paper",
        runs=g.files(("ppo", "dyna_ci", "ci_n256"), HOPPER),
        section="the-model-step-sweep-3-3-2",
        checks=("ch3.check.model_beats_copy.hopper.literal",),
        unit="pp",
    )


def pass_rates(grid) -> dict[str, float]:
    """Why the ±1σ gate keeps nothing from a model that works: how often real Hopper states
    pass it (``real``; ``gauss``, independent Gaussian dimensions), how often the primary
    model's one-step predictions do (``primary``), and the literal model's pooled acceptance on
    each task (``literal``, ``literal_pendulum``, ``literal_swimmer``), on the grid that
    decides; NaN where an arm has not finished."""
    from thesis_rl.repro import dyna_grid, report
    from thesis_rl.repro.report import by_seed
    from thesis_rl.rl import gates

    def pass_rate(arm, env_id, column):
        group = by_seed(grid, arm, env_id)
        return float(np.mean(report.seed_means(group, column))) if group else float("nan")

    def accepted(arm, env_id):
        if not by_seed(grid, arm, env_id):
            return float("nan")
        return dyna_grid.gate_summary(grid, arm, env_id)["accepted"]

    return {
        "real": pass_rate("dyna_ci_res", HOPPER, "ref_centred_k1"),
        "gauss": gates.gaussian_all_dims(1.0, 11),
        "primary": pass_rate("dyna_ci_res", HOPPER, "pilot_accept_k1"),
        "literal": accepted("dyna_ci", HOPPER),
        "literal_pendulum": accepted("dyna_ci", "Pendulum-v1"),
        "literal_swimmer": accepted("dyna_ci", "Swimmer-v5"),
    }
