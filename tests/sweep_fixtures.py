"""Tiny experiments for the sweep tests (imported by name in worker processes)."""

import os
from pathlib import Path

from thesis_rl.core.results import run_stem, save_run


def count(params, seed, out):
    """Write a run file and append one line to ``params['log']`` (so a test can count real runs)."""
    with open(params["log"], "a") as fh:
        fh.write(f"{seed}\n")
    if seed in params.get("fail", ()):
        raise RuntimeError(f"seed {seed} fails on purpose")
    save_run(
        out,
        {"x": [seed, seed * 2], "pid": [os.getpid()] * 2},
        config=dict(params),
        seed=seed,
        scale="smoke",
        command="sweep_fixtures.count",
    )


def writes_nothing(params, seed, out):
    """Finishes without writing its run file (a bug the sweep must report, not count as done)."""
    Path(params["log"]).touch()


def threads(params, seed, out):
    """Write a run file holding the torch and BLAS thread counts the run was given."""
    import torch
    from threadpoolctl import threadpool_info

    blas = [i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas"]
    save_run(
        out,
        {"torch": [torch.get_num_threads()], "blas": [max(blas, default=1)]},
        config=dict(params),
        seed=seed,
        scale="smoke",
        command="sweep_fixtures.threads",
    )


def slow(params, seed, out):
    """:func:`count`, after touching ``params['started']`` and sleeping ``params['sleep']`` s
    (a run that a second process can find in progress)."""
    import time

    Path(params["started"]).touch()
    time.sleep(float(params["sleep"]))
    count(params, seed, out)


def with_weights(params, seed, out):
    """:func:`count`, plus a model's weights ``<stem>.pt`` that the run file names, with their
    checksum (as a trained encoder's run file does)."""
    from thesis_rl.core.results import file_sha256

    with open(params["log"], "a") as fh:
        fh.write(f"{seed}\n")
    weights = Path(f"{run_stem(out)}.pt")
    weights.write_bytes(bytes([seed]) * 64)
    save_run(
        out,
        {"x": [seed]},
        config=dict(params),
        seed=seed,
        scale="smoke",
        command="sweep_fixtures.with_weights",
        extra={"weights": weights.name, "weights_sha256": file_sha256(weights)},
    )
