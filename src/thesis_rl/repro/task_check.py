"""Fig. 4.9's task check (ours): before the codes are compared, the learner must be seen to learn
the task from the ground truth. Two checks, each a claim of kind "check" that the Fig. 4.9
verdicts rest on:

- the ground-truth state arm clearly beats a blind agent (the same PPO on a constant input): the
  difference of their final returns lies above 0 (:func:`beats_blind`);
- the state arm's curve has reached its plateau at the budget used: it rises by less than
  :data:`PLATEAU_RISE` over the last tenth of training (:func:`plateau_margin`; an estimate of
  ``PLATEAU_RISE - rise`` over the arm's seeds, so that a positive interval passes).

A grid without a blind agent, or whose state arm still climbs, has its Fig. 4.9 verdicts read
*model check failed*."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

PLATEAU_RISE = 0.02
"""a curve whose fitted rise over the last tenth of training is below this fraction of its level
has reached its plateau (2 %, fixed before any grid run was read)"""
LAST_PART = 0.1
"""the share of training, by decisions, over which the rise is measured"""


def relative_rise(run: Any, part: float = LAST_PART) -> float:
    """How much ``run``'s episode returns rise over its last ``part`` of decisions: the least-
    squares line through (decision at the episode's end, return) over that part, its rise across
    the part divided by the magnitude of its value where the part starts (0.05 = 5 %). NaN with
    fewer than 3 episodes there."""
    end = np.asarray(run.table["end_step"], float)
    ret = np.asarray(run.table["return"], float)
    if not len(end):
        return float("nan")
    start = end.max() * (1 - part)
    sel = end >= start
    if sel.sum() < 3:
        return float("nan")
    slope, intercept = np.polyfit(end[sel], ret[sel], 1)
    level = abs(slope * start + intercept)
    return float(slope * (end.max() - start) / max(level, 1e-9))


def plateau_margin(runs: Sequence[Any], part: float = LAST_PART):
    """``PLATEAU_RISE`` minus each run's :func:`relative_rise`, as the book's interval over runs
    (:func:`thesis_rl.core.stats.ci`; Student-t below 30 runs); None without a run."""
    from thesis_rl.core.stats import ci

    margins = np.array([PLATEAU_RISE - relative_rise(r, part) for r in runs], float)
    margins = margins[np.isfinite(margins)]
    return ci(margins) if len(margins) else None


def beats_blind(state_finals: Sequence[float], blind_finals: Sequence[float]):
    """State minus blind in final return (Welch's t interval below 30 runs a side); None where
    either arm has no run."""
    from thesis_rl.core.stats import ci_diff

    if not len(state_finals) or not len(blind_finals):
        return None
    return ci_diff(np.asarray(state_finals, float), np.asarray(blind_finals, float))


def load_budget(folder, scale: str = "paper") -> dict[str, Any]:
    """The stored budget runs (``thesis-rl run ch4_budget``) in ``folder`` by name; those not
    stored yet are left out."""
    from thesis_rl.repro.ppo_health import load_readings
    from thesis_rl.repro.recipes import BUDGET_READINGS

    return load_readings(folder, [name for name, _, _ in BUDGET_READINGS], scale)


def plateau_decisions(run: Any, window: int = 400, within: float = 0.05) -> int | None:
    """The first decision from which ``run``'s trailing mean return over ``window`` episodes
    stays within ``within`` (5 %) of its level, the mean return over the last tenth of its
    episodes; None with fewer than ``2 window`` episodes. (400 episodes of 125 decisions are
    50,000 decisions: a trailing mean steady enough that its noise stays inside the band.)"""
    end = np.asarray(run.table["end_step"], float)
    ret = np.asarray(run.table["return"], float)
    if len(ret) < 2 * window:
        return None
    smooth = np.convolve(ret, np.ones(window) / window, mode="valid")  # (E - w + 1,)
    level = ret[-max(len(ret) // 10, 1) :].mean()
    outside = np.abs(smooth - level) > within * max(abs(level), 1e-9)
    last_out = np.flatnonzero(outside)
    first_in = 0 if not len(last_out) else min(last_out[-1] + 1, len(smooth) - 1)
    return int(end[first_in + window - 1])


def budget_text(runs: dict[str, Any], last: int = 100) -> str:
    """What the budget runs say, in sentences built from them: each run's final return, its
    rise over the last tenth, and where the driving state's curve levels off."""
    from thesis_rl.rl.ppo import final_return

    if "state_driving" not in runs:
        return "The budget runs are not stored yet (thesis-rl run ch4_budget --scale paper)."
    names = {
        "state_driving": "the driving state",
        "blind": "the blind agent",
        "state_driving_beta": "the driving state under the Beta policy",
    }
    parts = []
    for name, run in runs.items():
        decisions = int(np.asarray(run.table["end_step"]).max())
        parts.append(
            f"{names[name]} ends at a mean return of {final_return(run.table, last):.0f} over "
            f"its last {last} episodes, rising {relative_rise(run):+.1%} over the last tenth of "
            f"its {decisions:,} decisions"
        )
    level = plateau_decisions(runs["state_driving"])
    where = (
        f"; the driving state's trailing mean over 400 episodes comes within 5 % of its "
        f"level over the last tenth at about {level:,} decisions and stays there"
        if level is not None
        else ""
    )
    return "On one seed each, " + "; ".join(parts) + where + "."
