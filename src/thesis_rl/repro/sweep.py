"""Grids of experiments x seeds, run as separate processes, resumable.

A *task* is one run: an experiment (a function ``fn(params, seed, out) -> None`` that
writes the run file ``out`` through :mod:`thesis_rl.core.results`), its parameters and a seed.
:func:`run_sweep` skips every task whose run file already exists and loads cleanly, so a
grid killed half-way (the end of a session kills every process) is finished by running the
same command again. Each task runs in its own process with one torch thread, one
process per core by default, so two cores run two seeds side by side.

Experiments are named by ``"module:function"`` so that a worker process can import them::

    tasks = [Task("thesis_rl.repro.dyna_grid:run_experiment", seed=s,
                  params={"env_id": "Hopper-v5"}, out=f"data/dyna_ppo/hopper_s{s}.json")
             for s in range(5)]
    run_sweep(tasks, workers=2)

The same grid runs on a Ray cluster with ``run_sweep(tasks, backend="ray", address=ADDR)``
(``pip install -e ".[ray]"``): one Ray task per run, each asking for one CPU, with the same
skip-finished rule and the same numbers as the local backend for the same seeds. Without an
address a local Ray instance with ``workers`` CPUs is started (and stopped afterwards). On a
multi-node cluster every node needs this package installed and the run files' folder mounted
at the same path (the workers write the run files themselves).
"""

from __future__ import annotations

import dataclasses
import importlib
import os
import sys
import time
import traceback
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Any

from thesis_rl.core.results import (
    RunFileError,
    check_artefacts,
    checkpoint_of,
    load_run,
    run_name,
    run_stem,
    stored_path,
)

MAX_TASKS = 10_000
"""The most runs one call plans: more is a typing slip (``--seeds 0-50000000``), refused before
anything is planned."""


@dataclasses.dataclass(frozen=True)
class Task:
    """One run of a grid."""

    experiment: str
    """``"module:function"``; the function is called as ``fn(params, seed, out)``"""
    seed: int
    """the run's seed"""
    params: Mapping[str, Any]
    """JSON-able keyword parameters of the experiment"""
    out: str | os.PathLike
    """the run file the experiment writes (it and the files it names mark the task done)"""
    expected_mb: float = 1.0
    """about how much disk the run needs (run file, checkpoint, model), checked before it
    starts"""

    @property
    def name(self) -> str:
        return run_name(self.out)


def resolve(experiment: str) -> Callable[..., Any]:
    """Import ``"module:function"``; a bad name raises ``ValueError`` saying what was wrong."""
    module, sep, func = experiment.partition(":")
    if not sep or not module or not func:
        raise ValueError(f"experiment {experiment!r} must be 'module:function'")
    try:
        mod = importlib.import_module(module)
    except ImportError as exc:
        raise ValueError(
            f"experiment {experiment!r}: cannot import module {module!r} ({exc})"
        ) from exc
    fn = getattr(mod, func, None)
    if not callable(fn):
        raise ValueError(f"experiment {experiment!r}: module {module!r} has no function {func!r}")
    return fn


def is_done(task: Task) -> bool:
    """True if the task's run file exists and validates, and every file it names (a model's
    weights, with their checksum) is there and matches: a corrupt run file, or one whose weights
    are gone, counts as not done."""
    try:
        check_artefacts(load_run(task.out))
    except RunFileError:
        return False
    return True


def checkpoints(task: Task) -> list[Path]:
    """Where a task's run checkpoints: ``<stem>.json.ckpt`` (PPO, Dyna-PPO, dSprites) or
    ``<stem>.ckpt`` (a CarRacing model)."""
    return [checkpoint_of(task.out), Path(run_stem(task.out) + ".ckpt")]


def remove_finished_checkpoints(task: Task) -> list[Path]:
    """Delete the checkpoints of a task that is done (a run killed between writing its run file
    and removing its checkpoint, or a population member finished before its population was
    resumed with fewer members); returns what it removed."""
    return _remove_checkpoints(task) if is_done(task) else []


def _remove_checkpoints(task: Task) -> list[Path]:
    removed = [p for p in checkpoints(task) if p.is_file()]
    for p in removed:
        p.unlink(missing_ok=True)
    return removed


class TaskBusy(RuntimeError):
    """Another process holds the task's lock: it is running that task now."""


def lock_path(out: str | os.PathLike) -> Path:
    """The lock file of the run that writes ``out``: in ``<temp dir>/thesis-rl-locks/``, named
    by a hash of ``out``'s absolute path, so that run folders hold only runs. It serialises the
    processes of one machine (on a cluster, the Ray backend gives each run to one worker)."""
    import hashlib
    import tempfile

    key = hashlib.sha256(str(Path(out).resolve()).encode("utf-8")).hexdigest()[:32]
    folder = Path(tempfile.gettempdir()) / "thesis-rl-locks"
    folder.mkdir(parents=True, exist_ok=True)
    return folder / f"{key}.lock"


def _outs(task: Task) -> list[Path]:
    """Every run file a task writes (a population's group task writes several)."""
    return [Path(o) for o in task.params.get("outs", [task.out])]


def run_task(task: Task, wait: bool = False) -> str:
    """Run one task in this process (one torch thread, one BLAS thread) and return its
    run-file path.

    The task holds a lock on each of its run files while it runs (``filelock``), so two
    processes never do the same run: a second one raises :class:`TaskBusy` at once, or with
    ``wait`` waits for the first and then finds the task done."""
    from filelock import FileLock, Timeout

    from thesis_rl.core.seeding import limit_threads

    locks = [FileLock(lock_path(o)) for o in _outs(task)]
    held = []
    try:
        for lock in locks:
            try:
                lock.acquire(timeout=-1 if wait else 0)
            except Timeout:
                raise TaskBusy(
                    f"{task.out}: another process is running this run now; skipped "
                    "(--wait waits for it)"
                ) from None
            held.append(lock)
        if all(is_done(dataclasses.replace(task, out=o)) for o in _outs(task)):
            return str(task.out)  # finished by the process we waited for
        limit_threads(1)
        resolve(task.experiment)(dict(task.params), int(task.seed), Path(task.out))
        if not is_done(task):
            raise RuntimeError(
                f"{task.experiment} finished without writing a valid run file {task.out}"
            )
        return str(task.out)
    finally:
        for lock in reversed(held):
            lock.release()


def _run_task_safe(task: Task, wait: bool = False) -> tuple[str, str | None]:
    try:
        return run_task(task, wait), None
    except TaskBusy as exc:
        return str(task.out), f"BUSY {exc}"
    except Exception:  # reported by the parent; one failed run must not stop the grid
        return str(task.out), traceback.format_exc()


def seed_major(tasks: Sequence[Task]) -> list[Task]:
    """``tasks`` in the order a grid is best cut short in: every variant's first seed, then
    every variant's second, and so on (the variants in their given order), so that the runs
    finished at any moment are balanced across the arms."""
    rank: dict[tuple, int] = {}
    keyed = []
    for i, t in enumerate(tasks):
        variant = (t.params.get("experiment"), t.params.get("variant"))
        keyed.append((rank.get(variant, 0), i, t))
        rank[variant] = rank.get(variant, 0) + 1
    return [t for _, _, t in sorted(keyed, key=lambda k: k[:2])]


def check_writable(tasks: Sequence[Task]) -> None:
    """Create every task's output folder and write a probe file there, so that an unwritable
    ``--out-dir`` fails before any run starts, not at the save after hours of work."""
    for folder in sorted({Path(t.out).parent for t in tasks}):
        try:
            folder.mkdir(parents=True, exist_ok=True)
            probe = folder / f".write-test-{os.getpid()}"
            probe.write_bytes(b"")
            probe.unlink()
        except OSError as exc:
            raise OSError(
                f"cannot write run files to {folder} ({exc.strerror or exc}); "
                "choose another --out-dir (nothing was run)"
            ) from exc


def check_space(tasks: Sequence[Task]) -> None:
    """``OSError`` before any work if a task's folder lacks the disk its runs need (their
    ``expected_mb`` added up per folder), so that a full disk fails here and not at the save."""
    import shutil

    need: dict[Path, float] = {}
    for t in tasks:
        folder = Path(t.out).parent
        need[folder] = need.get(folder, 0.0) + float(t.expected_mb)
    for folder, mb in sorted(need.items()):
        free = shutil.disk_usage(folder).free / 2**20
        if free < mb:
            raise OSError(
                f"not enough disk for the runs in {folder}: {free:,.0f} MB free, they need "
                f"about {mb:,.0f} MB; free some space or choose another --out-dir "
                "(nothing was run)"
            )


def set_aside_corrupt(task: Task) -> Path | None:
    """Move a task's existing but unreadable run file to ``<name>.corrupt`` (``.corrupt.1``, ... if
    taken) so that the rerun does not overwrite the evidence; returns the new path, or ``None``.

    A run file that validates but whose weights are missing stays where it is: the rerun
    trains the model again (from its checkpoint, if any) and writes both."""
    path = stored_path(task.out)
    if not path.exists():
        return None
    try:
        load_run(path)
        return None
    except RunFileError:
        pass
    aside = path.with_name(path.name + ".corrupt")
    n = 0
    while aside.exists():
        n += 1
        aside = path.with_name(f"{path.name}.corrupt.{n}")
    path.rename(aside)
    return aside


@dataclasses.dataclass
class SweepReport:
    done_before: list[str]
    finished: list[str]
    failed: dict[str, str]
    set_aside: dict[str, str] = dataclasses.field(default_factory=dict)
    """corrupt run files found before the sweep: run file -> where it was moved"""
    busy: list[str] = dataclasses.field(default_factory=list)
    """runs skipped because another process was running them"""

    def raise_for_failures(self) -> None:
        if self.failed:
            first = next(iter(self.failed.values()))
            raise RuntimeError(
                f"{len(self.failed)} task(s) failed: {sorted(self.failed)}\n"
                f"first traceback:\n{first}"
            )


BACKENDS = ("local", "ray")


def _record(report: SweepReport, out: str, err: str | None) -> None:
    if err and err.startswith("BUSY "):
        report.busy.append(out)
        print(err.removeprefix("BUSY "), file=sys.stderr)
    elif err:
        report.failed[out] = err
    else:
        report.finished.append(out)


def run_sweep(
    tasks: Sequence[Task],
    *,
    workers: int | None = None,
    progress: bool = True,
    backend: str = "local",
    address: str | None = None,
    wait: bool = False,
) -> SweepReport:
    """Run every task that is not done yet, ``workers`` processes at a time (default: all cores).

    Tasks already done are skipped. The output folders are checked to be writable first, and an
    existing run file that does not validate is reported and moved to ``<name>.corrupt`` before its
    task reruns. A failing task is reported and the others go on.
    ``backend="ray"`` runs them as Ray tasks, on the cluster at ``address`` if given (e.g.
    ``"auto"`` or ``"ray://head:10001"``), else on a local Ray instance with ``workers`` CPUs.
    The free disk is checked against the runs' needs first (:func:`check_space`); the
    checkpoints of finished runs are removed; a run that another process is doing is skipped
    (reported in ``busy``), or waited for with ``wait``.
    """
    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
    if address is not None and backend != "ray":
        raise ValueError("address is only used by backend='ray'")
    if workers is not None and (
        not isinstance(workers, int) or isinstance(workers, bool) or workers < 1
    ):
        raise ValueError(f"workers must be a positive integer, got {workers!r}")
    if len(tasks) > MAX_TASKS:
        raise ValueError(f"{len(tasks):,} runs in one call; at most {MAX_TASKS:,}")
    for t in tasks:
        resolve(t.experiment)  # fail fast on a bad name, before any work starts
    names = [str(t.out) for t in tasks]
    if len(set(names)) != len(names):
        raise ValueError("two tasks write the same run file")
    check_writable(tasks)
    done = [is_done(t) for t in tasks]  # once: it reads every run file and hashes its weights
    todo = [t for t, d in zip(tasks, done) if not d]
    for t in (t for t, d in zip(tasks, done) if d):
        for p in _remove_checkpoints(t):
            print(f"{p}: checkpoint of a finished run removed", file=sys.stderr)
    check_space(todo)
    report = SweepReport(
        done_before=[str(t.out) for t, d in zip(tasks, done) if d], finished=[], failed={}
    )
    for t in todo:
        aside = set_aside_corrupt(t)
        if aside is not None:
            report.set_aside[str(t.out)] = str(aside)
            print(
                f"{t.out}: corrupt run file moved to {aside.name}; running it again",
                file=sys.stderr,
            )
    if not todo:
        return report
    workers = max(1, min(workers or os.cpu_count() or 1, len(todo)))
    from tqdm import tqdm  # plain bar: tqdm.auto warns in notebooks without ipywidgets

    bar = tqdm(total=len(todo), desc="runs", disable=not progress, file=sys.stderr)
    if backend == "ray":
        _run_ray(todo, workers, address, report, bar, wait)
    elif workers == 1:
        for t in todo:
            _record(report, *_run_task_safe(t, wait))
            bar.update()
    else:
        with local_pool(workers) as pool:
            futures = [pool.submit(_run_task_safe, t, wait) for t in todo]
            for fut in as_completed(futures):
                out, err = fut.result()
                _record(report, out, err)
                bar.update()
                bar.set_postfix_str(run_name(out))
    bar.close()
    return report


def _die_with_parent(parent: int, every: float = 0.5) -> None:
    """Worker initializer of :func:`local_pool`: a daemon thread that ends the worker once its
    parent (the sweep's process, pid ``parent``) is gone, so that killing a sweep leaves no
    worker training on. What a run checkpointed is kept; it resumes from there."""
    import threading

    def watch() -> None:
        while True:
            time.sleep(every)
            if os.getppid() != parent:
                os._exit(1)

    threading.Thread(target=watch, daemon=True, name="die-with-parent").start()


def local_pool(workers: int) -> ProcessPoolExecutor:
    """The local backend's pool: ``workers`` spawned processes, each ending with its parent
    (``_die_with_parent``), as killing ``thesis-rl run --workers N`` should."""
    import multiprocessing as mp

    return ProcessPoolExecutor(
        max_workers=workers,
        mp_context=mp.get_context("spawn"),
        initializer=_die_with_parent,
        initargs=(os.getpid(),),
    )


def _run_ray(
    todo: Sequence[Task],
    workers: int,
    address: str | None,
    report: SweepReport,
    bar,
    wait: bool = False,
) -> None:
    """The Ray backend: one ``num_cpus=1`` Ray task per run, results collected as they finish."""
    from thesis_rl.core.optional import require

    ray = require("ray", "ray", feature="run_sweep(backend='ray') / thesis-rl sweep --backend ray")
    started = not ray.is_initialized()
    if started:
        kw: dict[str, Any] = {
            "include_dashboard": False,
            "log_to_driver": False,
            "configure_logging": False,
        }
        env = {k: v for k, v in os.environ.items() if k.startswith("THESIS_RL_")}
        if (
            address is None
        ):  # a private local instance: its workers inherit this process's environment
            kw["num_cpus"] = workers
        elif env:  # a cluster's workers get the library's settings (data paths, root) from here
            kw["runtime_env"] = {"env_vars": env}
        ray.init(address=address, **kw)
    try:
        remote = ray.remote(num_cpus=1, max_retries=0)(_run_task_safe)
        refs = {remote.remote(t, wait): t for t in todo}
        pending = list(refs)
        while pending:
            ready, pending = ray.wait(pending, num_returns=1)
            try:
                out, err = ray.get(ready[0])
            except Exception:  # the worker itself died (killed, out of memory): report it, go on
                out, err = str(refs[ready[0]].out), traceback.format_exc()
            _record(report, out, err)
            bar.update()
            bar.set_postfix_str(run_name(out))
    finally:
        if started:
            ray.shutdown()
