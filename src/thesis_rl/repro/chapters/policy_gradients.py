"""Chapter 2.4 (``book/02b_policy_gradients.md``): our PPO checked against Stable-Baselines3.

The page trains PPO live and shows it; what it reads from the stored benchmarks
(``benchmarks/bench_ppo.py``, ``benchmarks/bench_ppo_paired.py``) is computed here: the
throughput and learning tables, the same-random-numbers comparison, the paired-seed protocols,
the implementation checks recorded as claims (none is a thesis claim: §2.4 makes none) and the
numbers the page's findings quote."""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

BENCH = Path("benchmarks") / "results" / "ppo.json"
"""the stored summary of ``benchmarks/bench_ppo.py`` (throughput, step cost, learning)"""
PAIRED = Path("benchmarks") / "results" / "ppo_paired.json"
"""the stored summary of ``benchmarks/bench_ppo_paired.py`` (lockstep, paired seeds)"""
BENCH_RUNS = Path("data") / "ppo" / "bench"
"""the benchmark's run files, ``<ours|sb3>_<env>_s<seed>.json``"""
PROTOCOLS = {
    "training": "training: last 10 episodes",
    "training_last_10_updates": "training: last 10 updates",
    "evaluation": "evaluation: mean action, 10 episodes",
}
"""the paired runs' three scores, by key, with their names"""
OURS, SB3 = "ours (95 % CI)", "SB3 (95 % CI)"
DIFF = "ours - SB3 (95 % CI, paired)"
DIFF10 = "ours - SB3, episodes of the last 10 updates (95 % CI, paired)"
LEARN_COLUMNS = ["env_steps_each", OURS, SB3, DIFF, DIFF10]
"""the columns of the learning table the page shows"""
SOURCE = "§2.4, Checking against Stable-Baselines3 (not a thesis claim)"


def short(env_id: str) -> str:
    """A claim id's name of an environment: ``"Hopper-v5"`` -> ``"hopper"``."""
    return env_id.split("-")[0].lower()


# ----------------------------------------------------------------------------- the stored files
def load_bench(root: str | Path) -> dict[str, Any]:
    """The benchmark summary under the checkout ``root``; a clear error naming the command that
    makes it where it is missing or lacks a part."""
    path = Path(root) / BENCH
    rerun = "run `python benchmarks/bench_ppo.py --jobs 2`"
    if not path.exists():
        raise FileNotFoundError(f"{path} is missing: {rerun} to create it")
    bench = json.loads(path.read_text())
    if not {"throughput", "step_cost", "learning"} <= set(bench):
        raise ValueError(f"{path} lacks the throughput, step_cost or learning part: {rerun}")
    return bench


def load_paired(root: str | Path) -> dict[str, Any]:
    """The paired-seed summary under the checkout ``root``, with its lockstep part; a clear
    error naming the command that makes it otherwise."""
    path = Path(root) / PAIRED
    if not path.exists():
        raise FileNotFoundError(f"{path} is missing: run `python benchmarks/bench_ppo_paired.py`")
    paired = json.loads(path.read_text())
    if not paired.get("lockstep"):
        raise ValueError(
            f"{path} lacks the lockstep part: run "
            "`python benchmarks/bench_ppo_paired.py --part lockstep`"
        )
    return paired


# ----------------------------------------------------------------------------- the tables
def throughput(bench: Mapping[str, Any]):
    """``(thr, view)``: the throughput rows by environment, and the columns the page shows."""
    import pandas as pd

    thr = pd.DataFrame(bench["throughput"]).set_index("env_id")
    view = (
        thr[["ours_steps_per_s", "sb3_steps_per_s", "ratio_median", "repeats", "steps_per_repeat"]]
        .round(2)
        .rename(
            columns={
                "ours_steps_per_s": "ours (steps/s)",
                "sb3_steps_per_s": "SB3",
                "ratio_median": "ratio (median)",
                "steps_per_repeat": "steps/repeat",
            }
        )
    )
    return thr, view


def measured_with(bench: Mapping[str, Any]) -> str:
    """The line that says what the benchmark ran on."""
    versions = {k: bench["versions"].get(k) for k in ("torch", "stable-baselines3", "gymnasium")}
    return (
        f"measured with {versions} | {bench['cpu_count']} CPUs, load average at start "
        f"{bench['load_avg_at_start'][0]:.2f}"
    )


def learning(bench: Mapping[str, Any]):
    """The learning rows by environment: each side's mean final return with the book's interval
    (Student-t below 30 runs) and ours - SB3 paired by seed, for the last 10 episodes and for the
    episodes of the last 10 updates, as numbers and as the texts of :data:`LEARN_COLUMNS`."""
    import pandas as pd

    from thesis_rl.core import stats

    learn = pd.DataFrame(bench["learning"]).set_index("env_id")
    scores = {
        "diff": ("ours_final", "sb3_final"),
        "diff_last10_updates": ("ours_last10_updates", "sb3_last10_updates"),
    }
    for col, (a, b) in scores.items():
        est = [stats.ci_diff(x, y, paired=True) for x, y in zip(learn[a], learn[b])]
        learn[col] = [(e.value, e.low, e.high) for e in est]
    learn["diff_low"] = [d[1] for d in learn["diff"]]
    learn["diff_high"] = [d[2] for d in learn["diff"]]
    learn["diff"] = [d[0] for d in learn["diff"]]
    for who in ("ours", "sb3"):
        learn[f"{who}_ci"] = [(e.low, e.high) for e in map(stats.ci, learn[f"{who}_final"])]

    def mean_ci(m, lo, hi):
        return f"{m:.1f} [{lo:.1f}, {hi:.1f}]"

    learn[OURS] = [mean_ci(m, *ci) for m, ci in zip(learn.ours_mean, learn.ours_ci)]
    learn[SB3] = [mean_ci(m, *ci) for m, ci in zip(learn.sb3_mean, learn.sb3_ci)]
    learn[DIFF] = [mean_ci(*d) for d in zip(learn["diff"], learn.diff_low, learn.diff_high)]
    learn[DIFF10] = [mean_ci(*d) for d in learn.diff_last10_updates]
    return learn


def peer_curves(row: Any, runs_dir: str | Path) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """One environment's row of :func:`learning` as the peer figure draws it: for ``"ours"`` and
    ``"sb3"``, the update ends (environment steps) and the mean return of the training episodes
    ending in each window of 2048 steps, one row per benchmark seed."""
    from thesis_rl.core.results import load_run
    from thesis_rl.rl import ppo

    out = {}
    for impl in ("ours", "sb3"):
        curves = []
        for seed in row["seeds"]:
            run = load_run(Path(runs_dir) / f"{impl}_{row.name}_s{seed}.json")
            eps = run.meta["episodes"] if impl == "ours" else run.table
            curves.append(ppo.returns_per_window(eps, 2048, int(row["env_steps_each"])))
        out[impl] = (2048 * np.arange(1, len(curves[0]) + 1), np.stack(curves))
    return out


def swap_table(paired: Mapping[str, Any]):
    """The same-random-numbers comparison: per environment and swap of halves, the largest
    differences of log-probability, value, advantage (over its scale) and, after one update,
    parameter."""
    import pandas as pd

    return pd.DataFrame(
        [
            {
                "env": r["env_id"],
                "halves": h.replace("_", " "),
                "episodes in rollout": v["episodes_in_rollout"],
                "max |Δ log π|": v["log_prob_max_abs_diff"],
                "max |Δ V|": v["value_max_abs_diff"],
                "max |Δ Â| / max |Â|": v["advantage_max_abs_diff"] / v["advantage_scale"],
                "max |Δ θ| after the update": v["param_max_abs_diff_after_update"],
            }
            for r in paired["lockstep"]
            for h, v in r["swap"].items()
        ]
    ).set_index(["env", "halves"])


def lockstep(paired: Mapping[str, Any]):
    """``(table, curves)`` of the two implementations trained side by side: per environment, the
    updates, each side's mean return per update and how many updates agree to 1e-4; and, for the
    figure, ``(env, update, relative return difference, largest parameter difference)``."""
    import pandas as pd

    rows, curves = [], []
    for r in paired["lockstep"]:
        L = {k: np.asarray(v) for k, v in r["lockstep"].items()}
        ret_ours, ret_sb3 = L["ours_mean_return"], L["sb3_mean_return"]
        rel = np.abs(ret_ours - ret_sb3) / np.abs(ret_sb3)
        curves.append((r["env_id"], L["update"], rel, L["param_max_abs_diff"]))
        n_agree = int(np.argmax(np.append(rel, np.inf) > 1e-4))  # updates before one differs
        rows.append(
            {
                "env": r["env_id"],
                "updates": int(L["update"][-1]),
                "ours mean return per update": np.round(ret_ours, 2).tolist(),
                "SB3 mean return per update": np.round(ret_sb3, 2).tolist(),
                "updates agreeing to 1e-4": n_agree,
            }
        )
    return pd.DataFrame(rows).set_index("env"), curves


def protocol_table(paired: Mapping[str, Any]):
    """``(table, checks)``: the paired seeds scored by each of :data:`PROTOCOLS` (each side's
    interval, ours - SB3 paired by seed, on how many seeds ours is better), and, per environment,
    the largest difference between a stored run cut at the step and the new run."""
    import pandas as pd

    from thesis_rl.core import stats
    from thesis_rl.repro.report import interval_text

    rows = []
    for r in paired["rows"]:
        for key, name in PROTOCOLS.items():
            p = r[key]
            base = {"env": r["env_id"], "env steps": r["env_steps"], "protocol": name}
            if "diff" not in p:
                rows.append({**base, "seeds": 0})
                continue
            d = stats.ci_diff(p["ours"], p["sb3"], paired=True)
            rows.append(
                {
                    **base,
                    "seeds": len(p["seeds"]),
                    OURS: interval_text(stats.ci(p["ours"]), ".1f"),
                    SB3: interval_text(stats.ci(p["sb3"]), ".1f"),
                    DIFF: interval_text(d, ".1f"),
                    "ours better on": f"{p['ours_better']} of {len(p['seeds'])}",
                    "CI includes 0": d.low <= 0 <= d.high,
                }
            )
    checks = [r["training"]["stored_vs_new_max_abs_diff"] for r in paired["rows"]]
    return pd.DataFrame(rows).set_index(["env", "protocol"]), checks


# ----------------------------------------------------------------------------- the checks
def statistics(thr, learn, paired: Mapping[str, Any]) -> dict[str, dict]:
    """The checks' estimates: ``speed_ratio`` (env -> the median over interleaved repeats of
    SB3's wall time over ours, bootstrap interval), ``return_diff`` (env -> ours - SB3 in final
    return, paired by seed) and ``paired_diff`` ((env, protocol) -> the same on the paired
    seeds, where there are two or more)."""
    from thesis_rl.core import stats

    paired_diff = {}
    for r in paired["rows"]:
        for key in PROTOCOLS:
            p = r[key]
            if len(p.get("seeds", [])) >= 2 and "diff" in p:
                paired_diff[r["env_id"], key] = stats.ci_diff(p["ours"], p["sb3"], paired=True)
    return {
        "speed_ratio": {
            env: stats.ci(np.asarray(row["ratios"]), np.median) for env, row in thr.iterrows()
        },
        "return_diff": {
            env: stats.ci_diff(row.ours_final, row.sb3_final, paired=True)
            for env, row in learn.iterrows()
        },
        "paired_diff": paired_diff,
    }


def _side(d) -> str:
    """Whether interval ``d`` includes 0, in the notes' words."""
    return "includes" if d.low <= 0 <= d.high else "excludes"


def checks(thr, learn, paired, st, runs_dir: str | Path) -> list:
    """The implementation checks as claims of kind "check" (:class:`thesis_rl.repro.claims.Claim`):
    throughput at least 2x SB3's, final return non-inferior within 10 % of SB3's, one update
    from the same random numbers ending at the same parameters, and the paired protocols
    non-inferior. ``st`` is :func:`statistics`' result."""
    from thesis_rl.core import stats
    from thesis_rl.repro import claims

    records = [
        claims.Claim(
            id=f"ch2.ppo.peer_sb3.throughput_{short(env)}",
            source=SOURCE,
            statement=(
                "implementation check: our PPO runs at least 2x SB3's env "
                "steps/s (updates included) at Table 3.2"
            ),
            kind="check",
            null=2.0,
            unit="x",
            measure="median over interleaved repeats of SB3 wall time / ours, "
            "one thread; bootstrap CI of the median",
            ours=st["speed_ratio"][env],
            scale="book",
            note="timed on a shared 2-core machine under load from other processes",
        )
        for env in thr.index
    ]
    for env, row in learn.iterrows():
        margin = 0.1 * abs(row.sb3_mean)  # the non-inferiority margin (ours)
        d = st["return_diff"][env]
        records.append(
            claims.Claim(
                id=f"ch2.ppo.peer_sb3.return_{short(env)}",
                source=SOURCE,
                statement=(
                    "implementation check (non-inferiority): final return of our "
                    "PPO - SB3's > -10 % of |SB3's| at "
                    f"{int(row.env_steps_each):,} steps each"
                ),
                kind="check",
                unit="return",
                null=-margin,
                measure=(
                    "ours - SB3, mean of the last 10 training episodes per run, "
                    f"seeds {row.seeds}, paired 95 % CI (t below 30 runs)"
                ),
                ours=d,
                scale="book",
                runs=[
                    Path(runs_dir) / f"{impl}_{env}_s{seed}.json"
                    for impl in ("ours", "sb3")
                    for seed in row.seeds
                ],
                note=(
                    f"null = -{margin:.1f}: 'reproduced' = non-inferior, "
                    "'inconclusive' = the CI includes the margin, "
                    "'not reproduced' = our mean lower by more than the margin; "
                    f"the 95 % CI of ours - SB3 {_side(d)} 0 "
                    f"({len(row.seeds)} seeds)"
                ),
            )
        )
    for r in paired["lockstep"]:
        worst = max(v["param_max_abs_diff_after_update"] for v in r["swap"].values())
        records.append(
            claims.Claim(
                id=f"ch2.ppo.peer_sb3.same_streams_{short(r['env_id'])}",
                source="implementation check (not a thesis claim)",
                statement=(
                    "implementation check: given SB3's rollout, or SB3 given "
                    "ours, one full Table 3.2 update of our PPO and of SB3's "
                    "ends at the same parameters (max |Δθ| < 1e-5)"
                ),
                kind="check",
                unit="max |Δθ|",
                null=1e-5,
                direction=-1,
                measure=(
                    "largest parameter difference after one update of 10 epochs "
                    "x 128 minibatches of 16, both swaps, seed 0, same weights, "
                    "action noise and minibatch order (deterministic: no CI)"
                ),
                ours=stats.Estimate(worst, worst, worst, 1),
                scale="book",
            )
        )
    for r in paired["rows"]:
        for key, name in PROTOCOLS.items():
            if (r["env_id"], key) not in st["paired_diff"]:
                continue
            p, d = r[key], st["paired_diff"][r["env_id"], key]
            margin = 0.1 * abs(p["sb3_mean"])
            records.append(
                claims.Claim(
                    id=f"ch2.ppo.peer_sb3.paired_{short(r['env_id'])}_{key}",
                    source="implementation check (not a thesis claim)",
                    statement=(
                        "implementation check (non-inferiority): ours - SB3 > "
                        f"-10 % of |SB3's| ({name}) at {r['env_steps']:,} steps each"
                    ),
                    kind="check",
                    unit="return",
                    null=-margin,
                    measure=f"ours - SB3 ({name}), seeds {p['seeds']}, "
                    "paired 95 % CI (t below 30 runs)",
                    ours=d,
                    scale="book",
                    note=f"null = -{margin:.1f}; the 95 % CI of ours - SB3 {_side(d)} 0",
                )
            )
    return records


def verdict_table(records: Sequence[Any]):
    """One row per recorded check: its id, estimate and verdict."""
    import pandas as pd

    from thesis_rl.repro import claims

    return pd.DataFrame(
        [
            {"claim": c.id, "ours (95 % CI)": str(c.ours), "verdict": claims.verdict_label(c)}
            for c in records
        ]
    )


# ----------------------------------------------------------------------------- the findings
def findings(records, st, learn, lock, paired) -> tuple[dict[str, Any], dict[str, str]]:
    """The numbers the page's findings quote: ``(values, markdown)``, each name -> what the page
    glues (``markdown``: the ones that render as Markdown)."""
    from thesis_rl.repro import claims
    from thesis_rl.repro.report import interval_text

    def text(e, spec=".0f"):  # "value [low, high] (Student-t, n = 10)"
        return interval_text(e, spec, show_kind=True, show_n=True)

    values: dict[str, Any] = {}
    for env in st["speed_ratio"]:
        e = short(env)
        values[f"speed_{e}"] = text(st["speed_ratio"][env], ".2f")
        values[f"bench_{e}"] = text(st["return_diff"][env])
        values[f"lock_{e}"] = int(lock.loc[env, "updates agreeing to 1e-4"])
        values[f"lock_of_{e}"] = int(lock.loc[env, "updates"])
        for key in ("training_last_10_updates", "evaluation"):
            values[f"{key}_{e}"] = text(st["paired_diff"].get((env, key)))
    values["bench_steps_hopper"] = int(learn.loc["Hopper-v5", "env_steps_each"])
    values["n_bench"] = len(learn.loc["Hopper-v5", "seeds"])
    values["n_paired"] = min(e.n for e in st["paired_diff"].values())
    values["paired_steps_hopper"] = next(
        int(r["env_steps"]) for r in paired["rows"] if r["env_id"] == "Hopper-v5"
    )
    values["speed_min"] = min(e.value for e in st["speed_ratio"].values())
    # the return comparisons whose interval excludes 0, and the runs that would decide the
    # non-inferiority checks still open
    diff_claims = [c for c in records if c.unit == "return"]
    gaps = [c for c in diff_claims if not c.ours.low <= 0 <= c.ours.high]
    values["n_gaps"] = len(gaps)
    values["n_diffs"] = len(diff_claims)
    open_checks = [c for c in diff_claims if claims.verdict(c) == claims.INCONCLUSIVE]
    values["n_open"] = len(open_checks)
    bench_hop = next(c for c in records if c.id.endswith("return_hopper"))
    values["bench_runs"] = claims.runs_needed_text(bench_hop) or "no more runs"
    paired_runs = [
        claims.runs_needed(c) for c in open_checks if "paired" in c.id and claims.runs_needed(c)
    ]
    values["paired_runs"] = min(paired_runs) if paired_runs else 0
    swap_worst = max(c.ours.value for c in records if "same_streams" in c.id)
    markdown = {
        "swap_worst": f"{swap_worst:.0e}",
        "gaps": ", ".join(f"`{c.id}`" for c in gaps) or "none",
    }
    return values, markdown
