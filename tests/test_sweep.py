"""thesis_rl.repro.sweep: resumable grids.

Skip finished, redo corrupt, report failures, refuse bad names.
"""

import gzip
import json
import os
import sys
from pathlib import Path

import numpy as np
import pytest

from thesis_rl.core.results import compressed, load_run
from thesis_rl.repro import experiments
from thesis_rl.repro.sweep import Task, is_done, resolve, run_sweep

COUNT = "sweep_fixtures:count"


def _grid(tmp_path, seeds=(0, 1, 2), **params):
    log = tmp_path / "log.txt"
    return [
        Task(COUNT, s, {"log": str(log), **params}, tmp_path / "runs" / f"s{s}.json.gz")
        for s in seeds
    ], log


def _runs(log: Path) -> list[int]:
    return [int(x) for x in log.read_text().split()] if log.exists() else []


def test_finished_runs_are_skipped_on_rerun(tmp_path):
    tasks, log = _grid(tmp_path)
    first = run_sweep(tasks, workers=1, progress=False)
    assert sorted(first.finished) == sorted(str(t.out) for t in tasks) and not first.failed
    assert all(is_done(t) for t in tasks)
    second = run_sweep(tasks, workers=1, progress=False)
    assert second.finished == [] and sorted(second.done_before) == sorted(str(t.out) for t in tasks)
    assert sorted(_runs(log)) == [0, 1, 2]  # nothing ran twice


def test_a_corrupt_run_file_is_run_again(tmp_path):
    tasks, log = _grid(tmp_path)
    run_sweep(tasks, workers=1, progress=False)
    bad = Path(tasks[1].out)
    bad.write_bytes(bad.read_bytes()[:40])  # truncated, as by a crash in a non-atomic writer
    assert not is_done(tasks[1])
    report = run_sweep(tasks, workers=1, progress=False)
    assert report.finished == [str(bad)] and len(report.done_before) == 2
    assert load_run(bad).table["x"].tolist() == [1, 2]
    doc = json.loads(gzip.decompress(Path(tasks[2].out).read_bytes()))
    doc["table"]["x"][0] = 99  # an edited file fails its checksum: also redone
    Path(tasks[2].out).write_bytes(compressed(json.dumps(doc)))
    assert run_sweep(tasks, workers=1, progress=False).finished == [str(tasks[2].out)]
    assert sorted(_runs(log)) == [0, 1, 1, 2, 2]


def test_a_corrupt_run_file_is_reported_and_kept_aside(tmp_path, capsys):
    tasks, log = _grid(tmp_path)
    run_sweep(tasks, workers=1, progress=False)
    bad = Path(tasks[0].out)
    broken = bad.read_bytes()[:40]
    bad.write_bytes(broken)
    report = run_sweep(tasks, workers=1, progress=False)
    aside = bad.with_name(bad.name + ".corrupt")
    assert report.set_aside == {str(bad): str(aside)}
    assert aside.read_bytes() == broken  # the evidence is kept, not overwritten
    assert is_done(tasks[0]) and "corrupt run file moved to" in capsys.readouterr().err
    bad.write_bytes(broken)  # a second corrupt file does not overwrite the first one aside
    run_sweep(tasks, workers=1, progress=False)
    assert aside.exists() and bad.with_name(bad.name + ".corrupt.1").read_bytes() == broken


def test_an_unwritable_output_folder_fails_before_any_run(tmp_path):
    tasks, log = _grid(tmp_path)
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    tasks = [
        Task(t.experiment, t.seed, t.params, blocker / "sub" / Path(t.out).name) for t in tasks
    ]
    with pytest.raises(OSError, match="cannot write run files to .*nothing was run"):
        run_sweep(tasks, workers=1, progress=False)
    assert _runs(log) == []  # no task started


def test_a_failing_task_is_reported_while_the_others_finish(tmp_path):
    workers = 1  # the same in worker processes: see test_parallel_workers_...
    tasks, log = _grid(tmp_path, seeds=(0, 1, 2, 3), fail=[1])
    report = run_sweep(tasks, workers=workers, progress=False)
    failed = str(tasks[1].out)
    assert list(report.failed) == [failed]
    assert "seed 1 fails on purpose" in report.failed[failed]  # the worker's traceback comes back
    assert sorted(report.finished) == sorted(str(t.out) for t in tasks if t.seed != 1)
    assert not Path(failed).exists()
    with pytest.raises(RuntimeError, match=r"1 task\(s\) failed"):
        report.raise_for_failures()
    fixed = [Task(t.experiment, t.seed, {**t.params, "fail": []}, t.out) for t in tasks]
    again = run_sweep(fixed, workers=workers, progress=False)  # the rerun does only the failed one
    assert again.finished == [failed] and len(again.done_before) == 3


def test_a_task_that_writes_no_run_file_fails(tmp_path):
    t = Task(
        "sweep_fixtures:writes_nothing", 0, {"log": str(tmp_path / "log")}, tmp_path / "r.json"
    )
    report = run_sweep([t], workers=1, progress=False)
    assert "without writing a valid run file" in report.failed[str(t.out)]


@pytest.mark.parametrize(
    "name, match",
    [
        ("thesis_rl.nope:run", "cannot import module 'thesis_rl.nope'"),
        ("thesis_rl.core.results:no_such_function", "has no function 'no_such_function'"),
        ("no_colon_here", "must be 'module:function'"),
        (":run", "must be 'module:function'"),
    ],
)
def test_a_bad_experiment_name_is_refused_before_any_work(tmp_path, name, match):
    tasks, log = _grid(tmp_path)
    with pytest.raises(ValueError, match=match):
        run_sweep(tasks + [Task(name, 0, {}, tmp_path / "bad.json")], workers=1, progress=False)
    assert not log.exists() and not (tmp_path / "runs").exists()  # nothing ran
    with pytest.raises(ValueError, match=match):
        resolve(name)


def test_bad_sweep_arguments(tmp_path):
    tasks, _ = _grid(tmp_path)
    with pytest.raises(ValueError, match="same run file"):
        run_sweep([tasks[0], Task(COUNT, 5, tasks[0].params, tasks[0].out)], progress=False)
    with pytest.raises(ValueError, match="backend must be one of"):
        run_sweep(tasks, backend="slurm", progress=False)
    with pytest.raises(ValueError, match="address is only used by backend='ray'"):
        run_sweep(tasks, address="auto", progress=False)
    with pytest.raises(ValueError, match="workers must be a positive integer"):
        run_sweep(tasks, workers=0, progress=False)


def test_parallel_workers_give_the_same_numbers_as_one_process(tmp_path):
    """Two processes at a time (spawned, one torch thread each) write the same tables as one
    process, and a task failing in a worker process is reported while the others finish."""
    a = experiments.tasks("dyna_maze", "smoke", (0, 1), tmp_path / "a", ["n5"])
    b = experiments.tasks("dyna_maze", "smoke", (0, 1), tmp_path / "b", ["n5"])
    (tmp_path / "f").mkdir()
    failing, _ = _grid(tmp_path / "f", seeds=(7,), fail=[7])
    assert not run_sweep(a, workers=1, progress=False).failed
    report = run_sweep(b + failing, workers=2, progress=False)
    assert sorted(report.finished) == sorted(str(t.out) for t in b)
    assert "seed 7 fails on purpose" in report.failed[str(failing[0].out)]
    for ta, tb in zip(a, b):
        ra, rb = load_run(ta.out), load_run(tb.out)
        assert ra.table.keys() == rb.table.keys()
        for k in ra.table:
            np.testing.assert_array_equal(ra.table[k], rb.table[k])
        assert ra.meta["seed"] == ta.seed and ra.meta["scale"] == "smoke"
        assert ra.meta["command"].startswith("thesis-rl run dyna_maze --scale smoke --seeds")
        assert (
            rb.meta["command"] == ra.meta["command"]
        )  # provenance names the command, not the worker


def test_a_local_worker_ends_when_its_sweep_process_is_killed(tmp_path):
    """Killing the process of a ``--workers N`` sweep (SIGKILL: no clean-up runs) must not
    leave its workers training on."""
    import signal
    import subprocess
    import textwrap
    import time

    script = tmp_path / "parent.py"
    script.write_text(
        textwrap.dedent(
            """
            import os, sys, time
            from thesis_rl.repro.sweep import local_pool

            if __name__ == "__main__":
                pool = local_pool(1)
                print(pool.submit(os.getpid).result(), flush=True)
                pool.submit(time.sleep, 120)
                time.sleep(120)
            """
        )
    )
    parent = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE, text=True)
    try:
        worker = int(parent.stdout.readline())
        os.kill(worker, 0)  # alive while its parent is
        parent.send_signal(signal.SIGKILL)
        parent.wait(10)
        deadline = time.monotonic() + 15
        while time.monotonic() < deadline:
            try:
                os.kill(worker, 0)
            except ProcessLookupError:
                break
            time.sleep(0.2)
        else:
            os.kill(worker, signal.SIGKILL)
            pytest.fail("the worker outlived its killed parent")
    finally:
        parent.kill()


def test_a_worker_runs_on_one_torch_and_one_blas_thread(tmp_path):
    """An idle OpenBLAS thread spins: a run gets one BLAS thread as well as one torch thread,
    whatever the machine's core count (the worker starts with the library defaults)."""
    task = Task("sweep_fixtures:threads", 0, {}, tmp_path / "threads.json")
    report = run_sweep([task], workers=1, progress=False)
    assert not report.failed
    table = load_run(task.out).table
    assert list(table["torch"]) == [1] and list(table["blas"]) == [1]
