"""The dSprites known-result runs (``thesis-rl run dsprites_locatello``) as the chapter reads
them: each model's MIG against steps, from its finished run file or, while it trains, from the
progress record it keeps beside it (``<stem>.progress.json.gz``), marked unfinished."""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path

import numpy as np

from thesis_rl.representation.known_result import MIG_FLOOR
from thesis_rl.repro.settings import names, setting

FIRST_RUN_HOURS = 6.0
"""the first beta = 16 run's budget on this CPU, fixed before it ran: at most about 6 hours on
one core, stopping at the last evaluation before the next would pass it; seeds and beta = 4
follow only if its :func:`projection` reaches ``MIG_FLOOR``"""


@dataclasses.dataclass(frozen=True)
class Trace:
    """One model's MIG against steps."""

    name: str
    seed: int
    steps: np.ndarray
    mig: np.ndarray
    total_steps: int
    finished: bool
    wall_time_s: float | None
    path: str

    @property
    def done_steps(self) -> int:
        return int(self.steps[-1]) if len(self.steps) else 0

    @property
    def seconds_per_step(self) -> float | None:
        """Seconds of one core per update so far (None where not recorded)."""
        if not self.wall_time_s or not self.done_steps:
            return None
        return self.wall_time_s / self.done_steps

    @property
    def stopped(self) -> bool:
        """Whether an unfinished run has spent its budget (:data:`FIRST_RUN_HOURS`): its next
        evaluation, at its pace so far, would pass it."""
        pace, steps = self.seconds_per_step, self.steps
        if self.finished or pace is None or len(steps) < 2:
            return False
        every = float(steps[-1] - steps[-2])
        return self.wall_time_s + pace * every > FIRST_RUN_HOURS * 3600

    @property
    def state(self) -> str:
        """ "finished", "stopped at its budget" or "training"."""
        if self.finished:
            return "finished"
        return "stopped at its budget" if self.stopped else "training"


def load_traces(folder: str | os.PathLike, scale: str = "paper") -> list[Trace]:
    """Every stored trace in ``folder``, finished or not, for the models of
    :data:`~thesis_rl.repro.settings.SETTINGS` ``dsprites_locatello/*``, each seed whose run
    file or progress record is there."""
    from thesis_rl.core.results import find_runs, load_run, run_exists, run_stem
    from thesis_rl.repro.experiments import parse_run_file, run_file

    out = []
    for name in names("dsprites_locatello"):
        total = setting(f"dsprites_locatello/{name}", scale).total_steps
        found = find_runs(folder, f"{name}_{scale}_s*")  # run files and progress records
        stems = {Path(run_stem(f)).name.removesuffix(".progress") for f in found}
        for seed in sorted(parse_run_file(f"{s}.json.gz")[2] for s in stems):
            path = run_file(folder, name, scale, seed)
            progress = f"{run_stem(path)}.progress.json.gz"
            if run_exists(path):
                run = load_run(path)
                ev = run.meta["evaluations"]
                steps, mig, finished = ev["step"], ev["mig"], True
                wall = run.meta.get("wall_time_s")
            elif run_exists(progress):
                run = load_run(progress, required_columns=("step", "mig"))
                steps, mig, finished = run.table["step"], run.table["mig"], False
                clock = np.asarray(run.table.get("wall_time_s", [np.nan]), float)
                wall = float(clock[-1]) if np.isfinite(clock[-1]) else None
            else:
                continue
            out.append(
                Trace(
                    name,
                    seed,
                    np.asarray(steps, float),
                    np.asarray(mig, float),
                    total,
                    finished,
                    wall,
                    str(run.path),
                )
            )
    return out


PROJECT_LAST = 5
"""how many of a trace's latest evaluations its projection is fitted to"""


def projection(trace: Trace, last: int = PROJECT_LAST, confidence: float = 0.95):
    """Where ``trace`` is headed: the MIG at its ``total_steps`` on the least-squares line
    through its last ``last`` evaluations, with the t-interval of that fitted value
    (:class:`thesis_rl.core.stats.Estimate`, ``n`` the points fitted); None with fewer points. A
    curve that levels off falls short of its line, so this reads where a run could get at
    most, at its current rate of climb."""
    from scipy import stats as st

    from thesis_rl.core.stats import Estimate

    x, y = trace.steps[-last:], trace.mig[-last:]
    if len(x) < last or last < 3:
        return None
    coef, cov = np.polyfit(x, y, 1, cov="unscaled")
    resid = y - np.polyval(coef, x)
    sigma2 = float(resid @ resid) / (len(x) - 2)
    at = np.array([trace.total_steps, 1.0])
    value = float(at @ coef)
    half = float(st.t.ppf(0.5 + confidence / 2, len(x) - 2) * np.sqrt(sigma2 * at @ cov @ at))
    return Estimate(value, value - half, value + half, len(x), "t")


def trace_text(traces: list[Trace]) -> str:
    """Where each traced model stands, in sentences: its MIG at its last evaluation, how far it
    has trained, whether it is still training or stopped at its budget, and what finishing
    would cost at its own pace."""
    if not traces:
        return "No run of Locatello et al.'s recipe is stored yet."
    parts = []
    for t in traces:
        head = f"{t.name} (seed {t.seed}) reached a MIG of {t.mig[-1]:.3f} at"
        if t.finished:
            parts.append(f"{head} the end of its {t.total_steps:,} updates.")
            continue
        left = t.total_steps - t.done_steps
        pace = t.seconds_per_step
        cost = (
            f", about {left * pace / 3600:.1f} more CPU-hours at its pace here, "
            f"{pace:.3f} s an update"
            if pace
            else ""
        )
        p = projection(t)
        course = (
            f" A straight line through its last {p.n} evaluations reaches "
            f"{p.value:.3f} [{p.low:.3f}, {p.high:.3f}] at {t.total_steps:,} updates: "
            + (
                f"on course for {MIG_FLOOR} if it keeps climbing at its present rate."
                if p.value >= MIG_FLOOR
                else f"short of {MIG_FLOOR} even if it keeps climbing at its present rate."
            )
            if p is not None
            else ""
        )
        now = (
            f"it stopped there, at its budget of {FIRST_RUN_HOURS:.0f} hours on one core "
            f"({t.wall_time_s / 3600:.1f} hours spent; {left:,} updates short of the recipe's "
            f"{t.total_steps:,}{cost})"
            if t.stopped
            else f"it is still training ({left:,} updates to go{cost})"
        )
        parts.append(f"{head} {t.done_steps:,} of its {t.total_steps:,} updates; {now}.{course}")
    unfinished = [t for t in traces if not t.finished]
    verdict = (
        " Until the runs finish, with at least two seeds of the beta-VAE and of the VAE, the "
        "known result is not judged on them."
        + (
            " By the rule fixed before the run, a projection short of "
            f"{MIG_FLOOR} means no further seeds and no beta = 4 on this CPU."
            if any(
                t.stopped and (p := projection(t)) is not None and p.value < MIG_FLOOR
                for t in traces
            )
            else ""
        )
        if unfinished or len(traces) < 4
        else ""
    )
    return " ".join(parts) + verdict
