"""Exact resume: a training run SIGKILLed at a random moment and resumed in a fresh process gives
the numbers of a run never interrupted, bit for bit on the CPU, for

- (a) a dSprites VAE and (b) a dSprites VAE/GAN (``generative.train`` on generated dSprites and
  ``save_trained``, as the dSprites runner calls them),
- (c) a CarRacing-config VAE/GAN on a ``FrameDataset`` of two tiny shards
  (``latent_runs.train_model``),
- (d) the changing-maze runs (``nonstationary.train``):

the loss history, the weights and the optimiser states (``torch.equal``), or the maze's arrays;
wall-clock time excepted. The run file of a resumed run lists the steps it resumed at.

This file is also the driver of the killed runs: ``python test_exact_resume_models.py KIND OUT
ROLLOUTS`` trains KIND into the folder OUT, checkpointing after every step (every (agent, run)
for the maze) and printing ``{"progress": n}`` after each checkpoint, and writes what the test
compares to ``OUT/outcome.pt``.
"""

from __future__ import annotations

import json
import os
import random
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import torch

from thesis_rl.core import results
from thesis_rl.representation import generative as gen
from thesis_rl.representation.generative import training as gen_training
from thesis_rl.rl import nonstationary as ns

STEPS = {"vae": 12, "vaegan": 8, "carracing": 8}
"""parameter updates of each generative run (batch 4, one history row per step)"""
MAZE_CFG = ns.NonstationaryConfig(total_steps=200, change_at=100, runs=5)
MAZE_AGENTS = ("dyna_q", "dyna_q_plus", "entropy_dyna_q")
SLOW = 0.02
"""seconds the killed runs sleep before each step, so that a fast machine does not finish before
the kill lands (the numbers do not depend on it)"""


# ----------------------------------------------------------------------------- the runs
def checkpoint_path(kind: str, out: Path) -> Path:
    if kind == "maze":
        return out / "maze.ckpt"
    if kind == "carracing":
        return out / "model.ckpt"  # latent_runs.train_model: <out>.ckpt
    return out / "model_s0.json.ckpt"  # as the dSprites runner names it: <run file>.ckpt


def run_file(kind: str, out: Path) -> Path:
    return out / ("model.json" if kind == "carracing" else "model_s0.json")


def progress_of(state: dict) -> int | None:
    """Steps (generative) or finished (agent, run) pairs (maze) a checkpoint holds (None for a
    stored model's weights file)."""
    if "runs" in state:
        return sum(len(v) for v in state["runs"].values())
    return state.get("step")


def make_rollouts(folder: Path, n: int = 2, decisions: int = 5) -> Path:
    """``n`` tiny rollout shards of random frames (``decisions`` + 1 frames each)."""
    from thesis_rl.representation import carracing as cr

    rng = np.random.default_rng(7)
    folder.mkdir(parents=True, exist_ok=True)
    for i in range(n):
        t = decisions
        data = {
            "frames": rng.integers(0, 256, (t + 1, 64, 64, 3), dtype=np.uint8),
            "actions": rng.uniform(-1, 1, (t, 3)).astype(np.float32),
            "rewards": rng.normal(size=t).astype(np.float32),
            "terminated": np.zeros(t, bool),
            "truncated": np.zeros(t, bool),
            **{k: rng.normal(size=t + 1).astype(np.float32) for k in cr.STATE_NAMES},
        }
        cr.save_shard(cr.shard_path(folder, i), data, {"index": i})
    return folder


def _generative_outcome(res: gen.TrainResult) -> dict:
    m = res.model
    return {
        "history": res.history,
        "nets": {
            k: {n: t.clone() for n, t in net.state_dict().items()}
            for k, net in m.networks().items()
        },
        "opts": {k: o.state_dict() for k, o in m.optimisers.items()},
        "resumed_at": list(res.resumed_at),
    }


def train_one(kind: str, out: Path, rollouts: Path | None, checkpoints: bool = True) -> dict:
    """Train ``kind`` into ``out`` on one torch thread, checkpointing after every step (or never);
    return what the test compares (the history, weights and optimiser states, or the maze's
    arrays)."""
    out.mkdir(parents=True, exist_ok=True)
    ckpt = checkpoint_path(kind, out) if checkpoints else None
    if kind == "maze":
        res = ns.train(MAZE_CFG, MAZE_AGENTS, checkpoint_path=ckpt, progress=False)
        return {
            "cum_reward": res.cum_reward,
            "step_size": res.step_size,
            "resumed_at": list(res.resumed_at),
        }
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        if kind == "carracing":
            from thesis_rl.repro import latent_runs

            res = latent_runs.train_model(
                "vaegan",
                rollouts,
                STEPS[kind],
                out / "model",
                holdout=0,
                scale="smoke",
                command="test",
                progress=False,
                checkpoint_every=1 if checkpoints else 10**9,  # it always saves at the end
                minibatch_size=4,
                log_every=1,
            )
            return _generative_outcome(res)
        from thesis_rl.representation.data import DSprites

        cfg = gen.GenerativeConfig(
            model=kind, total_steps=STEPS[kind], minibatch_size=4, log_every=1
        )
        res = gen.train(cfg, DSprites(), seed=0, checkpoint_path=ckpt, checkpoint_every=1)
        gen.save_trained(res, out / "model_s0", seed=0, scale="smoke", command="test")
        return _generative_outcome(res)
    finally:
        torch.set_num_threads(threads)


def _instrument(slow: float) -> None:
    """The driver's hooks: sleep ``slow`` s before every step (generative) or (agent, run) (maze)
    and print the progress after every checkpoint is on disk."""

    def slowed(fn):
        def wrapper(*a, **k):
            time.sleep(slow)
            return fn(*a, **k)

        return wrapper

    save = results.save_checkpoint

    def save_and_report(path, state):
        out = save(path, state)
        if (n := progress_of(state)) is not None:
            print(json.dumps({"progress": n}), flush=True)
        return out

    # the names train() calls live in the training module
    tr = gen_training
    tr.vae_step, tr.vaegan_step, ns.run = map(slowed, (tr.vae_step, tr.vaegan_step, ns.run))
    results.save_checkpoint = tr.save_checkpoint = save_and_report


# ----------------------------------------------------------------------------- the checks
def assert_same(a, b, where: str = "") -> None:
    """Bitwise equality of nested dicts / lists of tensors, arrays and numbers."""
    if isinstance(a, dict):
        assert isinstance(b, dict) and a.keys() == b.keys(), (where, sorted(a), sorted(b))
        for k in a:
            assert_same(a[k], b[k], f"{where}/{k}")
    elif isinstance(a, (list, tuple)):
        assert isinstance(b, (list, tuple)) and len(a) == len(b), (where, len(a), len(b))
        for i, (x, y) in enumerate(zip(a, b)):
            assert_same(x, y, f"{where}[{i}]")
    elif isinstance(a, torch.Tensor):
        assert isinstance(b, torch.Tensor) and torch.equal(a, b), f"{where}: tensors differ"
    elif isinstance(a, np.ndarray):
        np.testing.assert_array_equal(a, b, err_msg=where, strict=True)
    else:
        assert a == b, (where, a, b)


def _start(kind: str, out: Path, rollouts: Path | None, log: Path) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, __file__, kind, str(out), str(rollouts or "-")],
        stdout=subprocess.PIPE,
        stderr=log.open("a"),
        text=True,
        env={**os.environ, "OMP_NUM_THREADS": "1"},
    )


def _kill_midway(proc: subprocess.Popen, out: Path, ckpt: Path, beyond: int, rng, log) -> int:
    """Let ``proc`` checkpoint twice beyond ``beyond`` (the resumed step), then SIGKILL it at a
    random moment of the next two step times (it may be writing a checkpoint); return the
    progress of the checkpoint it left."""
    watchdog = threading.Timer(120, proc.kill)
    watchdog.start()
    try:
        before = None
        while True:
            line = proc.stdout.readline()
            assert line, f"the run ended before it was killed: {log.read_text()[-3000:]}"
            now, n = time.monotonic(), json.loads(line)["progress"]
            if n > beyond + 1 and before is not None:
                break
            before = now
        time.sleep(rng.uniform(0, 2 * (now - before)))
        proc.send_signal(signal.SIGKILL)
        proc.communicate()
    finally:
        watchdog.cancel()
    assert proc.returncode == -signal.SIGKILL
    assert not (out / "outcome.pt").exists(), "the run finished before the kill"
    return progress_of(results.load_checkpoint(ckpt))  # written atomically: never half a file


@pytest.mark.parametrize("kind, kills", [("vae", 2), ("vaegan", 1), ("carracing", 1), ("maze", 1)])
def test_a_killed_and_resumed_run_is_bitwise_the_uninterrupted_one(tmp_path, kind, kills):
    seed = random.randrange(2**32)
    print(f"kill-time seed {seed}")  # shown if the test fails
    rng = random.Random(seed)
    rollouts = make_rollouts(tmp_path / "rollouts") if kind == "carracing" else None
    reference = train_one(kind, tmp_path / "ref", rollouts, checkpoints=False)
    assert reference["resumed_at"] == []

    out, log, resumed_at = tmp_path / "killed", tmp_path / "stderr.log", []
    out.mkdir()
    ckpt = checkpoint_path(kind, out)
    for _ in range(kills):  # each resumed process checkpoints at least twice before its kill
        proc = _start(kind, out, rollouts, log)
        beyond = resumed_at[-1] if resumed_at else 0
        resumed_at.append(_kill_midway(proc, out, ckpt, beyond, rng, log))
    total = STEPS.get(kind, len(MAZE_AGENTS) * MAZE_CFG.runs)
    assert 0 < resumed_at[0] and resumed_at[-1] < total, resumed_at
    proc = _start(kind, out, rollouts, log)
    proc.communicate(timeout=300)
    assert proc.returncode == 0, log.read_text()[-3000:]
    resumed = torch.load(out / "outcome.pt", weights_only=False)

    assert resumed["resumed_at"] == resumed_at
    del reference["resumed_at"], resumed["resumed_at"]
    assert_same(reference, resumed)
    if kind != "maze":  # the run file (save_trained) records the resumes
        ref_meta = results.load_run(run_file(kind, tmp_path / "ref")).meta
        meta = results.load_run(run_file(kind, out)).meta
        assert ref_meta["resumed_at"] == [] and meta["resumed_at"] == resumed_at
        assert ref_meta["exact_resume"] is True and meta["exact_resume"] is True


def test_a_carracing_checkpoint_is_not_resumed_on_other_frames(tmp_path):
    """More rollouts collected into the folder change the frames: the checkpoint is refused, not
    resumed on data it was not trained on. The same frames (here: the first two shards) resume."""
    from thesis_rl.repro import latent_runs

    rollouts = make_rollouts(tmp_path / "rollouts")
    kw = dict(
        holdout=0, scale="smoke", command="test", progress=False, minibatch_size=4, log_every=1
    )
    latent_runs.train_model("vae", rollouts, 1, tmp_path / "m", **kw)
    make_rollouts(rollouts, n=3)  # the same two shards and a third
    with pytest.raises(ValueError, match="other data"):
        latent_runs.train_model("vae", rollouts, 2, tmp_path / "m", **kw)
    again = latent_runs.train_model("vae", rollouts, 2, tmp_path / "m", max_rollouts=2, **kw)
    assert again.resumed_at == [1]


if __name__ == "__main__":  # the driver of the killed runs (see the module docstring)
    _kind, _out, _rollouts = sys.argv[1:4]
    _instrument(SLOW)
    _outcome = train_one(_kind, Path(_out), None if _rollouts == "-" else Path(_rollouts))
    torch.save(_outcome, Path(_out) / "outcome.pt")
