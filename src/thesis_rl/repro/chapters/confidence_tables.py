"""Chapter 3's display tables and the numbers its prose quotes (``book/03_confidence.md``): the
configuration of Table 3.2, the live runs, the measured cost of an epoch, which gated arms are
PPO, and the values the page glues into its sentences. Each function reads what the page has
loaded and returns a table or a ``name -> value`` dict for ``glue``; none records a claim."""

from __future__ import annotations

import json
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

HOPPER = "Hopper-v5"
BENCH = Path("benchmarks") / "results" / "dyna_ppo.json"
"""the stored result of ``benchmarks/bench_dyna_ppo.py``, relative to the project's root"""
EPOCH_STEPS = ("collect 2048 real steps", "fit the models", "simulate + gate", "policy update")
"""the parts of an epoch that :func:`epoch_cost` times"""


def reference_values(reference, steps: int) -> dict[str, Any]:
    """The gate reference's numbers for the prose: the random-policy steps behind it
    (``ref_steps``) and, per env of ``reference`` (the page's table of pass rates), its real
    states' ±1σ pass rate as ``ref_<task>``."""
    values: dict[str, Any] = {"ref_steps": steps}
    for env_id in reference.index:
        share = f"{reference.loc[env_id, '±1σ centred']:.0%}"
        values[f"ref_{env_id.split('-')[0].lower()}"] = share
    return values


def table32(cfg):
    """Table 3.2 as the code has it: the PPO, model and Dyna fields of a ``DynaPPOConfig``, each
    with its value and documentation (``configdoc.field_table``)."""
    import pandas as pd

    from thesis_rl.core import configdoc

    ppo_fields = (
        "horizon",
        "minibatch_size",
        "learning_rate",
        "gamma",
        "hidden_size",
        "gae_lambda",
        "clip_eps",
    )
    model_fields = ("minibatch_size", "hidden_size", "dropout_rate", "mc_iterations")
    dyna_fields = ("model_steps", "gate", "gate_k", "max_rejections", "parallel_rollouts")
    return pd.concat(
        [
            configdoc.field_table(cfg.ppo, ppo_fields),
            configdoc.field_table(cfg.model, model_fields).rename(index=lambda i: "model." + i),
            configdoc.field_table(cfg, dyna_fields),
        ]
    )


def live_table(live: Mapping[tuple[str, int], Any]):
    """One row per live run (``(arm, seed) -> result``): its epochs, last epoch's reward sum,
    the simulated steps it used, the gate's mean acceptance and its wall time."""
    import pandas as pd

    from thesis_rl.repro import dyna_grid

    return pd.DataFrame(
        [
            {
                "arm": arm,
                "seed": seed,
                "epochs": len(r.curve["update"]),
                "final epoch reward sum": r.curve["real_reward_sum"][-1],
                "simulated steps used": int(r.curve["sim_kept"].sum()),
                "gate acceptance": np.nanmean(dyna_grid.acceptance(r.curve))
                if arm != "ppo"
                else np.nan,
                "wall time (s)": r.wall_time_s,
            }
            for (arm, seed), r in live.items()
        ]
    ).round(3)


def load_bench(root: Path) -> dict[str, Any]:
    """The stored benchmark of one PPO and one Dyna-PPO epoch (:data:`BENCH` under ``root``)."""
    return json.loads((root / BENCH).read_text())


def epoch_cost(bench: Mapping[str, Any]):
    """The median seconds of each part of a Hopper epoch (:data:`EPOCH_STEPS`), PPO's and
    Dyna-PPO's with the gate, and a sentence with their ratio and the batched MC-dropout's
    speed-up. Returns ``(table, sentence)``."""
    import pandas as pd

    med = bench["median_seconds"]
    ppo = (med["ppo_collect"], 0.0, 0.0, med["ppo_update"])
    dyna = (med["dyna_collect"], med["dyna_fit"], med["dyna_sim"], med["dyna_update"])
    cost = pd.DataFrame(
        {"PPO": dict(zip(EPOCH_STEPS, ppo)), "Dyna-PPO + gate": dict(zip(EPOCH_STEPS, dyna))}
    )
    cost.loc["epoch"] = cost.sum()
    mc = bench["mc_dropout"]
    text = (
        f"Dyna-PPO epoch / PPO epoch = {bench['ratio_dyna_over_ppo']:.2f} "
        f"(median of {bench['epochs'] - 1} epochs, load average "
        f"{bench['load_avg_at_start'][0]:.1f} on {bench['cpu_count']} cores); "
        "MC-dropout, one (I·B)-row pass vs a loop of I passes: "
        f"{mc['B=1']['ratio']:.1f}x for B = 1, "
        f"{mc['B=256']['ratio']:.2f}x for B = 256"
    )
    return cost.round(3).rename_axis("median seconds"), text


def primary_cost_text(prim: Mapping[str, Any]) -> str:
    """The primary model's epoch time over PPO's at epoch 10, at the last epoch, and the median
    from epoch 10 on (the ``primary`` part of the benchmark)."""
    return (
        f"primary-model epoch / PPO epoch: {prim['ratio_at_epoch_10']:.2f} at "
        f"epoch 10, {prim['ratio_at_last_epoch']:.2f} at epoch "
        f"{prim['epochs']}, median {prim['median_ratio_after_epoch_10']:.2f} "
        "from epoch 10 on"
    )


def healthy_values(runs, horizon: int) -> dict[str, float]:
    """How much of PPO's mean epoch reward sum on Hopper the healthy bonus (+1 a step, at most
    ``horizon`` an epoch) can be: ``healthy_share`` and ``hopper_epoch_sum`` (NaN without
    stored PPO runs)."""
    from thesis_rl.repro import report

    hopper_ppo = report.by_seed(runs, "ppo", HOPPER)
    if not hopper_ppo:
        return {"healthy_share": float("nan"), "hopper_epoch_sum": float("nan")}
    sums = report.seed_means(hopper_ppo, "real_reward_sum", skip_nan=False)
    epoch_sum = float(np.mean(sums))
    return {"healthy_share": min(1.0, horizon / epoch_sum), "hopper_epoch_sum": epoch_sum}


def same_as_ppo(grid, envs: Iterable[str], arms: Sequence[str]):
    """For every gated arm of ``arms`` with finished runs under each env key of ``envs``: the
    simulated transitions it kept and how many of its seeds equal PPO's
    (``dyna_grid.same_as_base``). Returns ``(same, table)``, ``same`` keyed ``(env, arm)``."""
    import pandas as pd

    from thesis_rl.repro import dyna_grid, report

    same = {}
    for env_id in envs:
        for arm in arms:
            if report.by_seed(grid, arm, env_id):
                same[(env_id, arm)] = dyna_grid.same_as_base(grid, env_id, arm)
    table = (
        pd.DataFrame.from_dict(same, orient="index")
        .drop(columns="paired")
        .rename(columns={"kept": "simulations kept", "identical": "seeds equal to PPO"})
        .rename_axis(["env", "arm"])
        .round(3)
    )
    return same, table


def skip_values(same: Mapping[tuple[str, str], Mapping[str, Any]], m1: str) -> dict[str, str]:
    """What the ±1σ gate on the primary model did, for the prose: the transitions it kept and
    the share of epochs it skipped on Hopper, its seeds equal to PPO there and in the 1M-step
    runs (``m1``), and on Pendulum and Swimmer."""
    ci_res = same.get((HOPPER, "dyna_ci_res"), {})
    m1_same = same.get((m1, "dyna_ci_res"), {"identical": 0, "seeds": 0})
    return {
        "ppo_hopper_kept": f"{ci_res.get('kept', float('nan')):,}",
        "ppo_hopper_skipped": f"{ci_res.get('skipped', float('nan')):.0%}",
        "ppo_hopper_same": f"{ci_res.get('identical', 0)} of {ci_res.get('seeds', 0)}",
        "ppo_1m_same": "{identical} of {seeds}".format(**m1_same),
        "ppo_env_same": "; ".join(
            f"{e.split('-')[0]} {same[(e, 'dyna_ci_res')]['identical']} of "
            f"{same[(e, 'dyna_ci_res')]['seeds']}"
            for e in ("Pendulum-v1", "Swimmer-v5")
            if (e, "dyna_ci_res") in same
        ),
    }


def mechanism_values(mech: Mapping[str, float], valid: Mapping[tuple, Any]) -> dict[str, str]:
    """The ±1σ gate's pass rates (``confidence_gates.pass_rates``) as ``mech_<name>``, how many
    times the real states' rate the literal model passes, and the literal model's one-step
    error against copy's on Hopper once its arm has finished."""
    values = {f"mech_{name}": f"{v:.1%}" for name, v in mech.items()}
    values["mech_times"] = f"{mech['literal'] / mech['real']:.0f}"
    if ("Hopper", "literal") in valid:
        one = valid[("Hopper", "literal")].loc["1-step"]
        values["mech_lit_err"] = f"{one['model']:.2f}"
        values["mech_lit_copy"] = f"{one['copy']:.2f}"
    return values


def bias_values(gate_rows: Sequence[Mapping[str, Any]], cfg) -> dict[str, str]:
    """The range of the gates' selection KL (``confidence_gates.gate_tables``' rows), and the
    share of an epoch's samples simulated ones can be under ``cfg`` (a ``DynaPPOConfig``)."""
    kl = [r["selection KL"] for r in gate_rows]
    return {
        "selection_bias": f"{np.nanmin(kl):.2f} to {np.nanmax(kl):.2f} nats per state"
        if np.isfinite(kl).any()
        else "not measured yet",
        "sim_share": f"{cfg.model_steps} of an epoch's {cfg.model_steps + cfg.ppo.horizon:,}",
    }


def keep_values(keep_effect: Mapping[tuple[str, str], Any], pairs) -> dict[str, str]:
    """The gate readings that keep simulations, over no gate and over their matched controls:
    ``keep_<arm>_over_<baseline>`` (the interval) and ``..._kind`` (its kind and seeds), for
    every pair of ``pairs``; "not stored yet" where a pair has not finished."""
    from thesis_rl.core import stats
    from thesis_rl.repro.report import interval_text

    values = {}
    for (a, base), e in keep_effect.items():
        name = f"keep_{a}_over_{base}"
        values[name] = interval_text(e, "+.1f", unit=" %")
        values[name + "_kind"] = f"{stats.interval_kind(e)}, {e.n} seeds"
    for a, base in pairs:
        if (a, base) not in keep_effect:
            values[f"keep_{a}_over_{base}"] = "not stored yet"
            values[f"keep_{a}_over_{base}_kind"] = "—"
    return values
