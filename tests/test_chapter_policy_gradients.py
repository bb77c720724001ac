"""Chapter 2.4's plumbing (repro.chapters.policy_gradients) on a small benchmark summary this
test writes: the stored files fail clearly, the paired differences and the non-inferiority
margins come out as computed by hand, and the lockstep count stops at the first update that
differs."""

from __future__ import annotations

import json

import numpy as np
import pytest

from thesis_rl.repro.chapters import policy_gradients as pg

OURS = [100.0, 110.0, 120.0, 130.0]
SB3 = [95.0, 105.0, 115.0, 125.0]  # ours - SB3 is 5 on every seed


def _bench():
    learning = {
        "env_id": "Hopper-v5",
        "seeds": [0, 1, 2, 3],
        "ours_final": OURS,
        "sb3_final": SB3,
        "ours_mean": float(np.mean(OURS)),
        "sb3_mean": float(np.mean(SB3)),
        "ours_last10_updates": OURS,
        "sb3_last10_updates": SB3,
        "env_steps_each": 4096,
    }
    return {
        "versions": {"torch": "x", "stable-baselines3": "y", "gymnasium": "z"},
        "cpu_count": 2,
        "load_avg_at_start": [0.5, 0.5, 0.5],
        "throughput": [
            {
                "env_id": "Hopper-v5",
                "steps_per_repeat": 2048,
                "repeats": 3,
                "ours_steps_per_s": 3000.0,
                "sb3_steps_per_s": 1000.0,
                "ratio_median": 3.0,
                "ratios": [2.9, 3.0, 3.1],
            }
        ],
        "step_cost": [{"variant": "autograd", "us_per_step": 300.0}],
        "learning": [learning],
    }


def _paired():
    side = {"ours": OURS, "sb3": SB3, "sb3_mean": float(np.mean(SB3)), "diff": 5.0}
    side.update(seeds=[0, 1, 2, 3], ours_better=4, stored_vs_new_max_abs_diff=0.0)
    swap = {
        "episodes_in_rollout": 3,
        "log_prob_max_abs_diff": 1e-7,
        "value_max_abs_diff": 2e-7,
        "advantage_max_abs_diff": 1e-4,
        "advantage_scale": 100.0,
        "param_max_abs_diff_after_update": 4e-7,
    }
    return {
        "rows": [
            {
                "env_id": "Hopper-v5",
                "env_steps": 4096,
                "training": side,
                "training_last_10_updates": side,
                "evaluation": {"seeds": []},  # not run yet
            }
        ],
        "lockstep": [
            {
                "env_id": "Hopper-v5",
                "swap": {"our_rollout_sb3_update": swap, "sb3_rollout_our_update": swap},
                "lockstep": {
                    "update": [1, 2, 3, 4],
                    "ours_mean_return": [10.0, 20.0, 30.0, 45.0],
                    "sb3_mean_return": [10.0, 20.0, 30.00001, 40.0],
                    "param_max_abs_diff": [1e-7, 1e-6, 1e-5, 1e-2],
                },
            }
        ],
    }


def _write(root, bench=None, paired=None):
    (root / "benchmarks" / "results").mkdir(parents=True, exist_ok=True)
    if bench is not None:
        (root / pg.BENCH).write_text(json.dumps(bench))
    if paired is not None:
        (root / pg.PAIRED).write_text(json.dumps(paired))


def test_missing_or_partial_summaries_name_the_command_that_makes_them(tmp_path):
    with pytest.raises(FileNotFoundError, match="bench_ppo.py"):
        pg.load_bench(tmp_path)
    _write(tmp_path, bench={"throughput": []}, paired={"rows": []})
    with pytest.raises(ValueError, match="lacks the throughput, step_cost or learning"):
        pg.load_bench(tmp_path)
    with pytest.raises(ValueError, match="--part lockstep"):
        pg.load_paired(tmp_path)


def test_the_tables_and_checks_follow_the_numbers(tmp_path):
    _write(tmp_path, _bench(), _paired())
    bench, paired = pg.load_bench(tmp_path), pg.load_paired(tmp_path)
    thr, view = pg.throughput(bench)
    assert list(view.columns)[:2] == ["ours (steps/s)", "SB3"]
    learn = pg.learning(bench)
    assert learn.loc["Hopper-v5", pg.DIFF] == "5.0 [5.0, 5.0]"  # paired: no spread at all
    st = pg.statistics(thr, learn, paired)
    assert ("Hopper-v5", "evaluation") not in st["paired_diff"]  # no seeds: no estimate
    records = pg.checks(thr, learn, paired, st, tmp_path / "runs")
    by_id = {c.id: c for c in records}
    ret = by_id["ch2.ppo.peer_sb3.return_hopper"]
    assert ret.null == pytest.approx(-0.1 * np.mean(SB3)) and ret.ours.value == pytest.approx(5)
    assert len(ret.runs) == 8 and "excludes 0" in ret.note
    assert by_id["ch2.ppo.peer_sb3.same_streams_hopper"].ours.value == 4e-7
    assert set(by_id) >= {
        "ch2.ppo.peer_sb3.throughput_hopper",
        "ch2.ppo.peer_sb3.paired_hopper_training",
        "ch2.ppo.peer_sb3.paired_hopper_training_last_10_updates",
    }
    prot, stored_vs_new = pg.protocol_table(paired)
    assert prot.loc[("Hopper-v5", "evaluation: mean action, 10 episodes"), "seeds"] == 0
    assert stored_vs_new == [0.0]
    lock, curves = pg.lockstep(paired)
    assert lock.loc["Hopper-v5", "updates agreeing to 1e-4"] == 3  # update 4 differs by 12 %
    assert len(curves) == 1 and curves[0][0] == "Hopper-v5"
    values, markdown = pg.findings(records, st, learn, lock, paired)
    assert values["lock_hopper"] == 3 and values["n_paired"] == 4
    assert values["n_gaps"] == 3  # every return comparison excludes 0 (the gap is 5 on each seed)
    assert markdown["swap_worst"] == "4e-07"
