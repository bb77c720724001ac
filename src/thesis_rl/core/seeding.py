"""Seeding: one call makes a CPU run repeatable.

``seed_everything(seed, env)`` seeds Python's ``random``, NumPy's legacy
global state, torch (if installed), and -- when given -- a gymnasium
environment's reset and action-space RNGs. It returns a fresh
``numpy.random.Generator`` that library code should thread through
explicitly instead of touching global state. ``limit_threads(n)`` sets the thread
count that CPU runs are repeatable for, and keeps parallel processes from spinning
against each other's BLAS threads. Importing this module fixes the code path of torch's
matrix library for the process (:func:`reproducible_blas`), so that a run's numbers do not
depend on where in memory its tensors lie.
"""

from __future__ import annotations

import os
import random
from typing import Any

import numpy as np

MKL_BRANCH = "AVX2"
"""The code path (``MKL_CBWR``) torch's MKL takes in every process of this library, unless
the environment names another (:func:`reproducible_blas`)."""


def reproducible_blas() -> None:
    """Put torch's MKL in conditional numerical reproducibility mode (``MKL_CBWR``,
    :data:`MKL_BRANCH`) unless the environment sets a mode already.

    Without it MKL picks its kernels by CPU and, on AVX-512 CPUs, by the memory alignment of
    the operands: on an AMD EPYC (AVX-512), ``addmm`` of a (43, 16) and a (16, 1)
    operand (torch 2.13) gave other bits for 208 of the 256 combinations of the two
    operands' offsets modulo 16 floats (64 bytes), and with ``MKL_CBWR=AVX2`` for none. A run's
    parameters are views at fixed offsets of one flat buffer, but a population's runs are
    rows of a (K, P) stack (:class:`thesis_rl.core.optim.StackedAdam`), each at another
    offset, so the same product of the same numbers differed between a run and its
    population (a reward model's output, a PPO policy mean), and
    ``thesis_rl.rl.ppo.Population`` and ``thesis_rl.rl.model_population`` were no longer
    their separate runs bit for bit (the same tests had passed without it on an AVX2-only
    CPU). The mode is MKL's AVX2 path, which Intel documents as giving the same bits on every
    CPU that has AVX2.

    MKL reads ``MKL_CBWR`` once, at its first call in the process (not at ``import torch``),
    so this runs when this module is first imported, which importing any part of
    ``thesis_rl`` does (the package's ``__init__`` imports it). A process that multiplied
    torch matrices before importing the library keeps MKL's default mode.
    """
    os.environ.setdefault("MKL_CBWR", MKL_BRANCH)


reproducible_blas()


def seed_everything(
    seed: int, env: Any | None = None, *, deterministic_torch: bool = True
) -> np.random.Generator:
    """Seed every RNG a run can touch; return a ``np.random.Generator`` for the caller.

    ``seed`` is a non-negative integer. ``env`` is an optional gymnasium env (or
    vector env): it is reset with ``seed`` and its action and observation spaces
    are seeded, so ``env.action_space.sample()`` repeats. ``deterministic_torch``
    also asks torch for deterministic kernels (CPU runs are then bit-identical
    for the same seed and thread count).
    """
    if not isinstance(seed, (int, np.integer)) or isinstance(seed, bool) or seed < 0:
        raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
    seed = int(seed)
    random.seed(seed)
    np.random.seed(seed % 2**32)
    try:
        import torch
    except ImportError:  # torch is optional for the tabular chapters
        pass
    else:
        torch.manual_seed(seed)
        if deterministic_torch:
            torch.use_deterministic_algorithms(True, warn_only=True)
    if env is not None:
        env.reset(seed=seed)
        if hasattr(env, "action_space"):
            env.action_space.seed(seed)
        if hasattr(env, "observation_space"):
            env.observation_space.seed(seed)
    return np.random.default_rng(seed)


def limit_threads(n: int = 1) -> None:
    """Run this process's BLAS and OpenMP libraries (numpy's, via threadpoolctl) and torch on ``n``
    threads.

    One frame at a time gains nothing from threads, and processes that each start one BLAS
    thread per core spin against one another: on this book's 2-core machine, two CarRacing
    agents running side by side took about 28 ms per decision each (9 ms alone) until each
    was limited to one thread (9-11 ms each). An idle OpenBLAS thread also spins: NumPy's
    frame downsampling (one matrix product a decision) cost 2.2 ms of CPU a frame with two
    BLAS threads and 0.5 ms with one, with the same bits. Every run of ``thesis-rl run``
    (:func:`thesis_rl.repro.sweep.run_task`), CarRacing's rollout workers and the command-line
    runs of :mod:`thesis_rl.representation.latent` call this
    (``thesis_rl.representation.carracing.limit_threads`` is this function); a notebook that runs
    one agent at a time need not.
    """
    if n < 1:
        raise ValueError(f"threads must be >= 1, got {n}")
    import torch
    from threadpoolctl import threadpool_limits

    threadpool_limits(n)
    torch.set_num_threads(n)
