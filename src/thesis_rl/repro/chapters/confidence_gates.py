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
