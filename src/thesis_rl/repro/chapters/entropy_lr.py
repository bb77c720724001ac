"""Chapter 5.1 (``book/05a_entropy_lr.md``): the entropy-adaptive learning rate, on the flipping
bandit and on the changing mazes.

The page runs :mod:`thesis_rl.rl.bandit` and :mod:`thesis_rl.rl.nonstationary` and shows them;
this module turns their results into what the page reports: the metric tables, the claims of
Figs. 5.2–5.3 and of the mazes (recorded with :func:`thesis_rl.repro.claims.record`), and the
numbers its findings quote."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

METRIC_UNITS = ("prob.", "iterations", "prob. x iterations")
"""the units of the bandit's metrics (a)-(c), in :data:`thesis_rl.rl.bandit.METRICS` order"""
MEASURE = "mean over runs, paired (common random numbers) 95 % CI (t below 30 runs), Q(A) curves; "
"""how every bandit claim is measured (the claim adds its metric and comparison)"""
REFS = {
    "dyna_q": "dyna_q",
    "dyna_q_alpha1": "dyna_q_step_size_1",
    "dyna_q_plus": "dyna_q_plus",
    "dyna_q_plus_alpha1": "dyna_q_plus_step_size_1",
}
"""the agents the entropy-adaptive Dyna-Q is compared with on the mazes: agent -> claim tag"""
WORDS = {0: "none", 1: "one", 2: "two", 3: "all three"}


def metric_table(estimates: Mapping[str, Mapping[str, Any]]):
    """One row per scheme, one column per metric: ``value [low, high]`` from
    :func:`thesis_rl.rl.bandit.estimates`' result for one quantity."""
    import pandas as pd

    return pd.DataFrame(
        {
            name: {m: f"{e.value:.4g} [{e.low:.4g}, {e.high:.4g}]" for m, e in row.items()}
            for name, row in estimates.items()
        }
    ).T


def bandit_claims(fig52, fig53, best: Mapping[str, str], static: str, scale: str) -> list:
    """Figs. 5.2–5.3's claims: the dynamic scheme against the static rate of Fig. 5.2
    (``fig52``, :func:`thesis_rl.rl.bandit.versus`' result) before and after the flip, and
    against the best static rate of each metric (``fig53``: metric -> estimate, ``best``: metric
    -> that rate's scheme)."""
    from thesis_rl.repro import claims
    from thesis_rl.rl import bandit

    records = [
        claims.Claim(
            id="ch5.fig5_2.dynamic_closer_before_flip",
            source="§5.1, Fig. 5.2",
            kind="ordering",
            statement="'the Dynamic scheme reaches closer to 0.8 in the first half'",
            measure=MEASURE + f"pre-flip gap (a) of {static} minus dynamic",
            ours=fig52["pre_flip_gap"],
            scale=scale,
            unit="prob.",
        ),
        claims.Claim(
            id="ch5.fig5_2.dynamic_faster_after_flip",
            source="§5.1, Fig. 5.2",
            kind="ordering",
            statement=(
                "'the Dynamic scheme also gets closer to 0.2 faster than the "
                "Static in the last half'"
            ),
            measure=MEASURE + f"half-way time (b) of {static} minus dynamic",
            ours=fig52["halfway_time"],
            scale=scale,
            unit="iterations",
        ),
    ]
    for m, unit in zip(bandit.METRICS, METRIC_UNITS):
        records.append(
            claims.Claim(
                id=f"ch5.fig5_3.dynamic_beats_best_static.{m}",
                source="§5.1, Fig. 5.3",
                kind="ordering",
                statement=(
                    "'the dynamic learning rate mechanism outperforms the static "
                    "approach of any tested learning rate'"
                ),
                measure=MEASURE + f"{m} of the best static rate ({best[m]}) minus dynamic",
                ours=fig53[m],
                scale=scale,
                unit=unit,
            )
        )
    return records


def verdict_table(records: Sequence[Any], ours: str):
    """One row per claim: its id, its estimate under the column name ``ours``, its verdict and
    the scale it was measured at."""
    import pandas as pd

    from thesis_rl.repro import claims

    return pd.DataFrame(
        [
            {"claim": c.id, ours: str(c.ours), "verdict": claims.verdict(c), "scale": c.scale}
            for c in records
        ]
    )


def maze_gains(mazes: Mapping[str, Any]) -> tuple[dict, dict]:
    """``(reward_after, gain)``: each maze's reward after the change per agent and run, and the
    entropy-adaptive Dyna-Q minus each agent of :data:`REFS`, paired by seed (run i of every
    agent uses seed i), 95 % CI over runs."""
    from thesis_rl.core import stats
    from thesis_rl.rl import nonstationary

    reward_after = {
        task: {a: res.reward_after_change(a) for a in nonstationary.AGENTS}
        for task, res in mazes.items()
    }
    gain = {
        (task, ref): stats.ci_diff(after["entropy_dyna_q"], after[ref], paired=True)
        for task, after in reward_after.items()
        for ref in REFS
    }
    return reward_after, gain


def maze_table(mazes: Mapping[str, Any], reward_after: Mapping[str, Mapping[str, Any]]):
    """One row per maze and agent: its reward after the change (95 % CI) and its mean step
    size."""
    import pandas as pd

    from thesis_rl.core import stats
    from thesis_rl.rl import nonstationary

    return pd.DataFrame(
        [
            {
                "maze": task,
                "agent": nonstationary.AGENT_LABELS[a],
                "reward after the change (95 % CI)": str(stats.ci(reward_after[task][a])),
                "mean step size": f"{res.step_size[a].mean():.3f}",
            }
            for task, res in mazes.items()
            for a in nonstationary.AGENTS
        ]
    )


def maze_claims(mazes: Mapping[str, Any], gain: Mapping[tuple, Any], scale: str) -> list:
    """The mazes' claims: on each maze, the entropy-adaptive Dyna-Q gains reward after the change
    over each agent of :data:`REFS` (§5.1's proposed direction)."""
    from thesis_rl.repro import claims
    from thesis_rl.rl import nonstationary

    return [
        claims.Claim(
            id=f"ch5.mazes.{task}.entropy_lr_beats_{tag}",
            source="§5.1 (proposed direction); S&B §8.3",
            kind="ordering",
            statement=(
                "the entropy-based rate 'promote[s] faster learning when "
                "the learned behavior needs to adapt to the environmental "
                "changes'"
            ),
            measure=(
                "reward after the change, entropy-adaptive Dyna-Q minus "
                f"{nonstationary.AGENT_LABELS[ref]}, paired by seed; 95 % CI over runs "
                "(t below 30 runs, BCa from 30)"
            ),
            ours=gain[task, ref],
            scale=scale,
            unit="goals",
        )
        for task in mazes
        for ref, tag in REFS.items()
    ]


def findings(records, maze_records, res, dyn: str, cfg, sens, mazes) -> tuple[dict, dict]:
    """The numbers the page's findings quote: ``(values, markdown)``, name -> what the page glues
    (``markdown``: the ones that render as Markdown). ``records`` are :func:`bandit_claims`,
    ``maze_records`` :func:`maze_claims`, ``res`` the bandit's result with ``dyn`` the dynamic
    scheme's name, ``cfg`` its config, ``sens`` :func:`thesis_rl.rl.bandit.sensitivity`'s grid
    and ``mazes`` the mazes' results."""
    from thesis_rl.core import stats
    from thesis_rl.repro import claims
    from thesis_rl.repro.report import interval_text

    def text(e, spec=".3g"):  # "value [low, high] (Student-t, n = 5)"
        return interval_text(e, spec, show_kind=True, show_n=True)

    values: dict[str, Any] = {}
    markdown: dict[str, str] = {}
    for c, spec in zip(records, (".3g", ".0f", ".3g", ".0f", ".0f")):
        key = c.id.split(".", 2)[-1].replace("dynamic_", "")
        values[key.replace(".", "_")] = text(c.ours, spec)
    won = sum(claims.verdict(c) == claims.REPRODUCED for c in records[2:])
    lost = sum(claims.verdict(c) == claims.NOT_REPRODUCED for c in records[2:])
    markdown["bandit_answer"] = (
        "On the bandit the entropy-adaptive rate beats every tested static "
        "rate on all three metrics, as the thesis says"
        if won == 3
        else "On the bandit the entropy-adaptive rate does not beat every tested "
        "static rate: the best static rate for each metric of Fig. 5.3 is "
        f"better on {WORDS[lost]} of them, the dynamic rate on {WORDS[won]}"
    )
    dyn_lr = res.lr_mean[res.index(dyn)]  # (iterations,) mean over runs
    values["lr_at_flip"] = float(dyn_lr[cfg.flip_at - 1])
    values["lr_top"] = max(cfg.static_learning_rates)
    values["n_cells"] = int(sens["wins"].size)
    values["n_all3"] = int((sens["wins"] == 3).sum())
    strong = sens["wins"] >= 2
    peak = sens["lr_at_uniform"][strong].min() if strong.any() else 0.0
    markdown["grid_reason"] = (
        "No setting wins even two of them."
        if not strong.any()
        else f"The {int(strong.sum())} that win two or more let the rate rise to "
        f"{peak:.3g} or more at a uniform policy, "
        + (
            "so where the dynamic rate wins, it wins by learning faster than "
            "any tested static rate."
            if peak > max(cfg.static_learning_rates)
            else "inside the tested static range."
        )
    )
    for c in maze_records:  # key: maze_reference, e.g. blocking_dyna_q
        task, tag = c.id.split(".")[2], c.id.split("beats_")[1]
        markdown[f"{task}_{tag}"] = f"{text(c.ours, '.1f')}, {claims.verdict(c)}"
    verdicts = {c.id.split("mazes.")[1]: claims.verdict(c) for c in maze_records}
    small = [v for k, v in verdicts.items() if "size_1" not in k]
    large = [v for k, v in verdicts.items() if "size_1" in k]
    values["n_maze"] = len(small)
    values["wins_small"] = small.count(claims.REPRODUCED)
    values["wins_large"] = large.count(claims.REPRODUCED)
    values["losses_large"] = large.count(claims.NOT_REPRODUCED)
    for task, r in mazes.items():
        values[f"step_{task}"] = float(r.step_size["entropy_dyna_q"].mean())
    values["bandit_kind"] = stats.interval_kind(records[0].ours)
    values["maze_kind"] = stats.interval_kind(maze_records[0].ours)
    return values, markdown
