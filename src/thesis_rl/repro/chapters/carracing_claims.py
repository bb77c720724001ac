"""Chapter 4.2's claims across pages and its summary (``book/04b_carracing.md``): §4.4's mismatch
between the dSprites metric and the CarRacing task, held as two orderings at once
(:func:`both_hold`, :func:`cross_page_claim`), and the verdicts and sentences of "What we found"
(:func:`summary`)."""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any


def in_half_widths(e):
    """An interval divided by its own half-width: unit-free, same signs."""
    from thesis_rl.core import stats

    h = (e.high - e.low) / 2 or 1.0
    return stats.Estimate(e.value / h, e.low / h, e.high / h, e.n)


def both_hold(e1, e2):
    """The smaller of two effects, each in its own half-widths.

    Its lower end is positive only when both lower ends are
    (an intersection-union test)."""
    from thesis_rl.core import stats

    x, y = in_half_widths(e1), in_half_widths(e2)
    return stats.Estimate(
        min(x.value, y.value),
        min(x.low, y.low),
        min(x.high, y.high),
        min(e1.n, e2.n),
        "min of two intervals",
    )


def dsprites_scores(metric_store: Path):
    """The dSprites metric scores of the stored models, read as the dSprites page reads them
    (``dsprites.metric_runs``), each representation and seed once, and the VAE/GAN that page
    ranks. Returns ``(runs, scores, ranked VAE/GAN)``."""
    from thesis_rl.repro import balance, report
    from thesis_rl.repro.chapters import dsprites

    runs = dsprites.metric_runs(metric_store)
    scores = report.concat_tables(runs).drop_duplicates(["representation", "seed"])
    return runs, scores, balance.ranked_vaegan(scores["representation"])


def metric_diff(scores, vaegan: str, col: str):
    """VAE − ``vaegan`` on dSprites in metric ``col``, paired by metric seed."""
    from thesis_rl.core import stats

    wide = scores.pivot(index="seed", columns="representation", values=col)
    return stats.ci_diff(wide["vae_beta1"].to_numpy(), wide[vaegan].to_numpy(), paired=True)


def cross_page_claim(
    metric_runs: Sequence[Any],
    metric_scores,
    ds_vaegan: str,
    fig49: dict[str, Any],
    final_episodes: int,
    checks: Iterable[str],
):
    """§4.4's "disparity between the downstream task performance and the disentanglement": the
    dSprites Higgins ordering (VAE over VAE/GAN) and Fig. 4.9's (VAE/GAN over VAE) at once, as
    :func:`both_hold`. ``fig49`` holds Fig. 4.9's reading: its ``diff`` and ``diff_all`` (all
    episodes), ``words``, ``files`` and ``scale``, and ``stored`` (whether runs are cited).
    Returns ``(claim, higgins_diff, mismatch)``."""
    from thesis_rl.repro import claims

    higgins_diff = metric_diff(metric_scores, ds_vaegan, "higgins_accuracy")
    mig_diff = metric_diff(metric_scores, ds_vaegan, "mig")
    mismatch = both_hold(higgins_diff, fig49["diff"])
    n_metric = metric_scores["seed"].nunique()
    dsprites_files = [r.path for r in metric_runs] + sorted(
        {f"{stem}.json.gz" for r in metric_runs for stem in r.meta["models"]}
    )
    scale = min(
        [fig49["scale"]] + [r.meta["scale"] for r in metric_runs],
        key=("smoke", "book", "paper").index,
    )
    claim = claims.Claim(
        id="ch4.s4_4.metric_task_mismatch",
        source="§4.4 (with §4.3.2, Figs. 4.9 and 4.11)",
        kind="ordering",
        statement=(
            "our results depicted some disparity between the downstream task "
            "performance and the disentanglement"
        ),
        measure=(
            "both orderings at once: dSprites Higgins metric accuracy, VAE "
            f"minus VAE/GAN ({ds_vaegan}), paired over {n_metric} metric "
            "seeds (as "
            "ch4.fig4_11.vae_higher_metric_accuracy), and Fig. 4.9's return "
            f"of the last {final_episodes} episodes, VAE/GAN minus VAE, "
            f"{fig49['words']} (as ch4.fig4_9.vaegan_beats_vae); "
            "each interval divided by its own half-width, ours the smaller "
            "of the two ([min low, min high]): > 0 only if both orderings "
            "hold, < 0 if either is reversed"
        ),
        ours=mismatch,
        scale=scale,
        unit="CI half-widths",
        runs=(dsprites_files + list(fig49["files"])) if fig49["stored"] else [],
        section="ch4-carracing-s44",
        checks=tuple(checks),
        other_readings=(
            claims.Reading(
                name="MIG instead of the Higgins metric",
                ours=both_hold(mig_diff, fig49["diff"]),
                measure="dSprites MIG, VAE minus VAE/GAN, with Fig. 4.9",
            ),
            claims.Reading(
                name="return over all episodes",
                ours=both_hold(higgins_diff, fig49["diff_all"]),
                measure="Higgins accuracy with the mean return of all episodes",
            ),
        ),
        note=(
            "the two orderings share no runs; their uncertainties are not "
            "combined, the rule asks each to hold on its own"
        ),
    )
    return claim, higgins_diff, mismatch


IN_WORDS = {  # each claim of the page, as the summary names it
    "ch4.fig4_4.equal_reconstruction": "equal reconstructions (Fig. 4.4)",
    "ch4.s4_3_1.adversarial_sharper": "sharper through the adversary (§4.3.1)",
    "ch4.fig4_5.vaegan_clusters": "clearer clusters (Figs. 4.5-4.6)",
    "ch5.fig5_5.forward_model_predicts": "the forward model (Fig. 5.5)",
    "ch4.fig4_9.vaegan_beats_vae": "PPO on VAE/GAN codes (Fig. 4.9)",
    "ch4.s4_4.metric_task_mismatch": "metric against task (§4.4)",
}
"""each claim of Chapter 4.2, as its summary names it"""


def _how(verdict: str, several: bool) -> str:
    from thesis_rl.repro import claims

    how = {  # verdict -> (one claim, several)
        claims.REPRODUCED: ("reproduces", "reproduce"),
        claims.SMALLER: ("comes out smaller", "come out smaller"),
        claims.NOT_REPRODUCED: ("does not reproduce", "do not reproduce"),
        claims.INCONCLUSIVE: ("is inconclusive", "are inconclusive"),
        claims.CHECK_FAILED: (
            "cannot be judged, as a check it rests on fails",
            "cannot be judged, as a check they rest on fails",
        ),
    }
    return how[verdict][several]


def summary(check_records: Sequence[Any], records: Sequence[Any], alg2: Iterable[str], quoted):
    """The verdicts and sentences of the page's "What we found", and its table of claims.

    ``quoted`` holds the intervals the text quotes (``higgins_diff``, ``mismatch``,
    ``fig49_diff``), Fig. 4.9's ``fig49_words`` and ``on_grid`` (whether Fig. 4.9 reads a
    grid). Returns ``(values, table)``: ``verdict_<name>`` per claim (a check's as "passes" or
    "fails (...)"), ``answer_text``, ``untrained_text`` and the Fig. 4.9 sentences."""
    import pandas as pd

    from thesis_rl.repro import claims, report

    itxt = report.interval_text
    recorded = claims.checks_of(check_records)
    values: dict[str, Any] = {}
    for c in [*check_records, *records]:
        key, v = c.id.split(".")[-1], claims.verdict(c, recorded)
        if c.kind == "check":  # ch4.check.<name>.<model>: passes or fails
            key = "_".join(c.id.split(".")[2:])
            v = "passes" if v == claims.REPRODUCED else f"fails ({v})"
        values[f"verdict_{key}"] = v
    by_verdict: dict[str, list[str]] = {}
    for c in records:
        by_verdict.setdefault(claims.verdict(c, recorded), []).append(IN_WORDS[c.id])
    values["answer_text"] = (
        f"Of the {len(records)} claims on this page, "
        + "; ".join(
            f"{len(names)} {_how(v, len(names) > 1)} ({', '.join(names)})"
            for v, names in by_verdict.items()
        )
        + "."
    )
    vs_random = [
        c.ours for c in check_records if c.id.startswith("ch4.check.trained_beats_random.")
    ]
    values["untrained_text"] = (
        ""
        if not vs_random
        else (
            "At this budget an untrained encoder does as well as either trained "
            "one: neither difference excludes zero."
            if all(e.low <= 0 <= e.high for e in vs_random)
            else "Against the untrained encoder: "
            + ", ".join(f"{itxt(e, '.1f')}" for e in vs_random)
            + " (VAE, VAE/GAN)."
        )
    )
    for m in alg2:
        if f"ch4.check.trained_beats_random.{m}" not in recorded:
            values[f"verdict_trained_beats_random_{m}"] = (
                "not measured (no runs of the untrained encoder)"
            )
    for k in ("higgins_diff", "mismatch"):
        values[f"{k}_text"] = itxt(quoted[k], ".3f")
    values["fig49_diff_text"] = itxt(quoted["fig49_diff"], ".1f")
    values["fig49_source"] = quoted["fig49_words"]
    ppo_claim = next(c for c in records if c.id.startswith("ch4.fig4_9."))
    smallest = claims.detectable(ppo_claim)
    values["fig49_detectable"] = "n/a" if smallest is None else f"{smallest:.0f}"
    on_grid = quoted["on_grid"]
    values["fig49_caveat"] = (
        (
            "Every arm's codes are standardised alike, and the interval covers "
            "encoders trained again as well as PPO seeds."
        )
        if on_grid
        else (
            "Two caveats hold whatever the verdict: the untrained encoder's "
            "codes are standardised and the trained ones are not, and with one "
            "encoder of each kind the comparison is also one network against "
            "another."
        )
    )
    settle = claims.runs_needed_text(ppo_claim)
    excludes_zero = not ppo_claim.ours.low <= 0 <= ppo_claim.ours.high
    values["ppo_settle_text"] = (
        "If the difference and the spread between seeds stayed as measured, "
        f"{settle} per arm would decide it"
        + (" (counted as encoders, each with its PPO seeds)." if on_grid else ".")
        if settle
        else ("The interval excludes zero." if excludes_zero else "")
    )
    every = [*check_records, *records]
    table = pd.DataFrame(
        {
            "claim": [c.id.removeprefix("ch4.") for c in every],
            "ours [95 % CI]": [report.interval_text(c.ours, ".3g") for c in every],
            "scale": [c.scale for c in every],
            "verdict (provisional)": [claims.verdict(c, recorded) for c in every],
        }
    ).set_index("claim")
    return values, table
