"""Exact resume: a run SIGKILLed at a random point and resumed from its checkpoint in a fresh
process gives the uninterrupted run's numbers bit for bit (all but wall-clock times), and says so.

Each case trains the same small run twice: once uninterrupted in this process (with its own
checkpoint, to compare the final state too), and once in a subprocess (this file run as a script)
that is killed without warning some time after its first checkpoint and then rerun in a fresh
subprocess, which resumes. The run files must agree in every column and meta field except the
wall-clock ones, the resumed run file must list where it resumed (``resumed_at``), and the final
checkpoints must hold the same networks, optimiser moments, RNG states, episode in progress and
(Dyna-PPO) model state.

    python tests/test_exact_resume.py CASE OUT_DIR      # the subprocess: one run of CASE in OUT_DIR
"""

from __future__ import annotations

import dataclasses
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import torch

from thesis_rl.core import results

WALL_CLOCK = {"wall_time_s", "t_fit_s", "t_sim_s", "created_unix", "command", "elapsed"}
"""fields that differ between two runs of the same numbers: times and the command line"""

# ----------------------------------------------------------------------------- the runs
PPO_CASES = {
    "ppo_pendulum": dict(env_id="Pendulum-v1", total_steps=256 * 24, horizon=256),
    "ppo_hopper": dict(env_id="Hopper-v5", total_steps=256 * 12, horizon=256),
}
DYNA = dict(
    env_id="Pendulum-v1",
    total_steps=1024 * 2,
    horizon=256,
    minibatch_size=64,
    update_epochs=2,
    model_steps=64,
    model_fit_passes=1,
    model_mc_iterations=4,
    diagnostics_every=2,
    checkpoint_every=1,
)
LATENT = {
    "arm": "state",
    "ppo.total_steps": 16 * 6,  # decisions
    "ppo.horizon": 16,
    "ppo.minibatch_size": 8,
    "ppo.update_epochs": 1,
    "env.max_episode_steps": 80,  # 10 decisions an episode: episodes end inside horizons
    "ppo.hidden_size": 8,
    "ppo.checkpoint_every": 1,
}


def _ppo_config(case: str):
    from thesis_rl.rl import ppo

    return ppo.PPOConfig(**PPO_CASES[case], minibatch_size=64, update_epochs=2, checkpoint_every=1)


def run_case(case: str, out: Path) -> tuple[Path, Path]:
    """Train ``case`` in ``out`` with checkpoints every update; return (run file, checkpoint).

    Reruns resume from the checkpoint."""
    out.mkdir(parents=True, exist_ok=True)
    if case in PPO_CASES:
        from thesis_rl.rl import ppo

        run, ckpt = out / "run.json.gz", out / "run.ckpt"
        ppo.train(_ppo_config(case), 0, run_path=run, checkpoint_path=ckpt, scale="smoke")
    elif case == "dyna":
        from thesis_rl.rl import dyna_ppo

        run, ckpt = out / "run.json.gz", out / "run.ckpt"
        cfg = dyna_ppo.make_config(**DYNA)
        dyna_ppo.train(cfg, 0, run_path=run, checkpoint_path=ckpt, scale="smoke", command="test")
    elif case == "latent":
        from thesis_rl.representation import latent as L
        from thesis_rl.repro import latent_runs

        run = latent_runs.run_path(out, LATENT["arm"], 0, "smoke")
        ckpt = results.checkpoint_of(run)
        from thesis_rl.core.scale import replace_fields

        cfg = replace_fields(L.LatentRLConfig(), LATENT)
        latent_runs.run_arm(LATENT["arm"], 0, cfg, out=out, scale="smoke", command="test")
    else:
        raise ValueError(f"unknown case {case!r}")
    return run, ckpt


# ----------------------------------------------------------------------------- comparing
def _assert_same(a, b, where: str) -> None:
    """``a`` and ``b`` equal bit for bit (NaN equal to NaN), wall-clock fields left out."""
    if isinstance(a, dict):
        keys = set(a) - WALL_CLOCK
        assert keys == set(b) - WALL_CLOCK, (where, sorted(keys ^ (set(b) - WALL_CLOCK)))
        for k in sorted(keys):
            _assert_same(a[k], b[k], f"{where}/{k}")
    elif isinstance(a, (list, tuple)) and any(
        isinstance(x, (dict, list, tuple, torch.Tensor)) for x in a
    ):
        assert isinstance(b, (list, tuple)) and len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b)):
            _assert_same(x, y, f"{where}[{i}]")
    elif isinstance(a, torch.Tensor):
        assert isinstance(b, torch.Tensor) and a.dtype == b.dtype, where
        assert torch.equal(a, b) or (
            a.is_floating_point()
            and torch.equal(a.isnan(), b.isnan())
            and torch.equal(a.nan_to_num(), b.nan_to_num())
        ), where
    else:
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b), err_msg=where)


def _start(case: str, out: Path) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, __file__, case, str(out)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "OMP_NUM_THREADS": "1"},
    )


@pytest.mark.parametrize("case", ["ppo_pendulum", "ppo_hopper", "dyna", "latent"])
def test_killed_and_resumed_run_equals_the_uninterrupted_run(tmp_path, case):
    from thesis_rl.core.results import load_checkpoint, load_run

    # the interrupted run: killed at a random moment after its first checkpoint ...
    proc = _start(case, tmp_path / "killed")
    run, ckpt = (tmp_path / "killed" / p.name for p in run_case_paths(case))
    deadline = time.monotonic() + 120
    while not ckpt.exists():
        assert proc.poll() is None, f"ended before its first checkpoint: {proc.communicate()}"
        assert time.monotonic() < deadline, "no checkpoint within 120 s"
        time.sleep(0.01)
    first = load_checkpoint(ckpt)  # written atomically, so whole once it exists
    seconds = first["elapsed"] / first["update"]  # about one update's time
    delay = random.uniform(0.0, 3.0) * seconds
    time.sleep(delay)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert proc.returncode == -signal.SIGKILL
    assert not run.exists(), f"the run finished within {delay:.2f} s; nothing was interrupted"
    done = load_checkpoint(ckpt)["update"]

    # ... and resumed in a fresh process, while the uninterrupted run trains here
    rerun = _start(case, tmp_path / "killed")
    ref_run, ref_ckpt = run_case(case, tmp_path / "ref")
    stdout, stderr = rerun.communicate(timeout=300)
    assert rerun.returncode == 0, stderr
    got, want = load_run(run), load_run(ref_run)
    note = f"{case}: killed {delay:.2f} s after the first checkpoint, after update {done}"
    assert got.meta["resumed_at"] == [done] and got.meta["exact_resume"] is True, note
    assert want.meta["resumed_at"] == [] and want.meta["exact_resume"] is True
    _assert_same(got.table, want.table, f"{note}: table")
    meta = {k: v for k, v in got.meta.items() if k != "resumed_at"}
    _assert_same(meta, {k: v for k, v in want.meta.items() if k != "resumed_at"}, note)
    a, b = load_checkpoint(ckpt), load_checkpoint(ref_ckpt)
    # killed after its last checkpoint (before the run file): the rerun has no update left to
    # train, so the checkpoint on disk is still the killed process's own
    last = done == b["update"]
    assert a["resumed_at"] == ([] if last else [done]) and b["resumed_at"] == [], note
    a.pop("resumed_at"), b.pop("resumed_at")
    _assert_same(a, b, f"{note}: final checkpoint")


def run_case_paths(case: str) -> tuple[Path, Path]:
    """The names of the run file and checkpoint of ``case`` (in any folder)."""
    if case == "latent":
        arm = LATENT["arm"]
        return Path(f"{arm}_smoke_s0.json.gz"), Path(f"{arm}_smoke_s0.json.ckpt")
    return Path("run.json.gz"), Path("run.ckpt")


def test_replay_that_does_not_reproduce_the_episode_is_an_error():
    from thesis_rl.rl import ppo

    env = ppo.make_env("Pendulum-v1")
    rollout = ppo.Rollout.start(env, 3)
    for a in ([0.5], [-1.0], [2.0]):
        o, r, *_ = env.step(np.asarray(a, np.float32))
        rollout.actions.append(np.asarray(a, np.float32))
        rollout.obs, rollout.ep_return = o, rollout.ep_return + float(r)
    rollout.ep_length = 3
    state = rollout.state_dict()
    ok = ppo.Rollout.restore(ppo.make_env("Pendulum-v1"), state)
    np.testing.assert_array_equal(ok.obs, rollout.obs)
    assert (ok.ep_return, ok.ep_length) == (rollout.ep_return, 3)
    bad = {**state, "obs": state["obs"] + 1e-6}
    with pytest.raises(RuntimeError, match="exact resume failed.*another observation"):
        ppo.Rollout.restore(ppo.make_env("Pendulum-v1"), bad)
    with pytest.raises(RuntimeError, match="exact resume failed.*length"):
        ppo.Rollout.restore(ppo.make_env("Pendulum-v1"), {**state, "ep_length": 4})
    with pytest.raises(ValueError, match="Rollout.start"):
        ppo.Rollout(env, rollout.obs).state_dict()  # reset by the caller: unknown how


def test_a_checkpoint_from_before_exact_resume_still_resumes_and_says_it_was_not_exact(tmp_path):
    from thesis_rl.core.results import load_checkpoint, load_run, save_checkpoint
    from thesis_rl.rl import ppo

    cfg = ppo.PPOConfig(
        env_id="Pendulum-v1", total_steps=768, horizon=256, minibatch_size=64, update_epochs=1
    )
    ckpt, run = tmp_path / "c.ckpt", tmp_path / "run.json"
    ppo.train(dataclasses.replace(cfg, total_steps=512), 0, checkpoint_path=ckpt, scale="smoke")
    old = load_checkpoint(ckpt)
    keep = ("config", "seed", "agent", "opt", "gen", "rng", "curve", "episodes", "update")
    save_checkpoint(ckpt, {k: old[k] for k in (*keep, "steps", "elapsed")})  # the old layout
    res = ppo.train(cfg, 0, checkpoint_path=ckpt, run_path=run, scale="smoke")
    assert res.resumed_at == [2] and res.exact_resume is False
    assert load_run(run).meta["resumed_at"] == [2] and load_run(run).meta["exact_resume"] is False


def test_a_dyna_run_extends_exactly_and_its_checkpoint_refuses_another_gate(tmp_path):
    from thesis_rl.rl import dyna_ppo

    small = {**DYNA, "update_epochs": 1, "model_steps": 16, "diagnostics_every": 1}
    make = lambda **kw: dyna_ppo.make_config(**{**small, **kw})  # noqa: E731
    ckpt = tmp_path / "d.ckpt"
    dyna_ppo.train(make(total_steps=512), 0, checkpoint_path=ckpt, scale="smoke")
    longer = dyna_ppo.train(make(total_steps=768), 0, checkpoint_path=ckpt, scale="smoke")
    full = dyna_ppo.train(make(total_steps=768), 0, scale="smoke")
    assert longer.resumed_at == [2] and longer.exact_resume and full.resumed_at == []
    _assert_same(longer.curve, full.curve, "curve")
    _assert_same(longer.episodes, full.episodes, "episodes")
    _assert_same(longer.diagnostics, full.diagnostics, "diagnostics")
    with pytest.raises(ValueError, match="hook has another configuration"):
        dyna_ppo.train(make(total_steps=1024, gate="random"), 0, checkpoint_path=ckpt)


if __name__ == "__main__":
    torch.set_num_threads(1)
    run_case(sys.argv[1], Path(sys.argv[2]))
