"""Seeding: one call makes a CPU run repeatable.

``seed_everything(seed, env)`` seeds Python's ``random``, NumPy's legacy
global state, torch (if installed), and -- when given -- a gymnasium
environment's reset and action-space RNGs. It returns a fresh
``numpy.random.Generator`` that library code should thread through
explicitly instead of touching global state.
"""

from __future__ import annotations

import random
from typing import Any

import numpy as np


def seed_everything(seed: int, env: Any | None = None, *, deterministic_torch: bool = True) -> np.random.Generator:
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
