"""Crash safety: a checkpointing run killed with SIGKILL resumes on rerun, its run file is valid,
and no partial or temporary file is left behind. Plus: a stale temporary file of a dead writer is
removed. (That the resumed run's numbers are the uninterrupted run's: test_exact_resume.py.)"""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from thesis_rl.core.results import atomic_write_text, load_checkpoint, load_run

DRIVER = Path(__file__).with_name("crash_driver.py")
sys.path.insert(0, str(DRIVER.parent))
import crash_driver  # noqa: E402


def _start(kind, out):
    return subprocess.Popen(
        [sys.executable, str(DRIVER), kind, str(out)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "OMP_NUM_THREADS": "1"},
    )


@pytest.mark.parametrize("kind", ["ppo", "dsprites"])
def test_sigkill_mid_run_then_rerun_resumes(tmp_path, kind):
    out = tmp_path / f"{kind}_s0.json"
    ckpt = Path(f"{out}.ckpt")
    proc = _start(kind, out)
    deadline = time.monotonic() + 240
    while not ckpt.exists():  # wait for the first checkpoint, then kill without warning
        assert proc.poll() is None, (
            f"the run ended before its first checkpoint: {proc.communicate()}"
        )
        assert time.monotonic() < deadline, "no checkpoint within 240 s"
        time.sleep(0.02)
    time.sleep(
        0.1
    )  # let it go on a little, so the kill lands in the middle of training (or of a write)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert proc.returncode == -signal.SIGKILL
    assert not out.exists(), "the run finished before the kill; the test did not test a crash"
    state = load_checkpoint(ckpt)  # the checkpoint on disk is whole (written atomically)
    done = state["update"] if kind == "ppo" else state["step"]
    total = crash_driver.N_UPDATES[kind]
    assert 0 < done < total

    rerun = _start(kind, out)
    stdout, stderr = rerun.communicate(timeout=300)
    assert rerun.returncode == 0, stderr
    assert (
        json.loads(stdout.strip().splitlines()[-1])["updates"] == total - done
    )  # resumed, not restarted
    run = load_run(out)  # valid: format, checksum, column lengths
    if kind == "ppo":
        assert run.table["update"].tolist() == list(range(1, total + 1))
        # the rows before the crash are the killed process's own (its wall-clock times), kept
        assert run.table["wall_time_s"][:done].tolist() == state["curve"]["wall_time_s"]
        assert run.meta["resumed_at"] == [done] and run.meta["exact_resume"] is True
    else:
        assert run.table["step"].tolist() == [float(s) for s in range(total)]
        assert Path(f"{str(out)[:-5]}.pt").exists()
    leftovers = sorted(p.name for p in tmp_path.iterdir() if p.name.endswith((".tmp", ".ckpt")))
    assert leftovers == [], (
        leftovers
    )  # no checkpoint (the run file holds the result) and no temporary file


def test_a_dead_writers_temporary_file_is_removed_on_the_next_write(tmp_path):
    target = tmp_path / "run.json"
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()  # a pid that no longer runs, as after a SIGKILL in the middle of a write
    stale = tmp_path / f".run.json.{dead.pid}.abc123.tmp"
    stale.write_text('{"half a fi')
    alive = tmp_path / f".run.json.{os.getppid()}.def456.tmp"  # a live writer's file is left alone
    alive.write_text("in progress")
    other = tmp_path / f".other.json.{dead.pid}.x.tmp"  # another target's file too
    other.write_text("x")
    atomic_write_text(target, "{}")
    assert target.read_text() == "{}"
    assert not stale.exists() and alive.exists() and other.exists()
