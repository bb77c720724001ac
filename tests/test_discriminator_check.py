"""The discriminator check can fail: a discriminator that is always right, one that is frozen
(it never learns, so it stays at chance), and one that never steps all fail it; one in the game
passes."""

from __future__ import annotations

import numpy as np
import pytest

from thesis_rl.repro.balance import D_BAND, discriminator_check


def _history(real, rec, gen, stepped=1.0, n=50):
    steps = np.arange(n) * 10.0
    return {
        "step": steps,
        "acc_real": np.full(n, real),
        "acc_rec": np.full(n, rec),
        "acc_gen": np.full(n, gen),
        "dis_updates": stepped * (steps + 1),
        "dec_updates": steps + 1,
    }


def test_a_discriminator_in_the_game_passes_and_broken_ones_fail():
    ok = discriminator_check(_history(0.8, 0.7, 0.9))
    assert ok["passed"] and ok["balanced"] == 0.8 and np.isclose(ok["margin"], 0.15)
    right = discriminator_check(_history(1.0, 1.0, 1.0))  # always right
    assert not right["passed"] and right["margin"] < 0 and "outside" in right["reason"]
    chance = discriminator_check(_history(0.5, 0.5, 0.5))  # frozen at chance
    assert not chance["passed"] and "outside" in chance["reason"]
    idle = discriminator_check(_history(0.8, 0.7, 0.9, stepped=0.1))  # hardly steps
    assert not idle["passed"] and idle["margin"] == -1.0 and "stepped" in idle["reason"]
    assert D_BAND == (0.55, 0.95)
    with pytest.raises(ValueError, match="acc_real"):
        discriminator_check({"step": [0.0, 1.0]})


def test_only_the_late_part_of_training_counts():
    h = _history(0.8, 0.7, 0.9)
    h["acc_real"][-5:] = h["acc_rec"][-5:] = h["acc_gen"][-5:] = 1.0  # right at the end
    assert not discriminator_check(h, late=0.05)["passed"]
    assert discriminator_check(h, late=0.9)["passed"]


def test_a_frozen_discriminator_in_a_real_run_fails():
    import torch

    from thesis_rl.representation import generative as gen

    torch.manual_seed(0)
    cfg = gen.GenerativeConfig(
        model="vaegan",
        channels=3,
        minibatch_size=8,
        total_steps=40,
        log_every=2,
        margin=0.0,
        bf16=False,
        likelihood="gaussian",
        latent_dim=4,
    )
    frames = np.random.default_rng(0).random((64, 3, 64, 64)).astype(np.float32)
    m = gen.build(cfg)
    m.optimisers["discriminator"].step = lambda *a, **k: None  # frozen: it never learns
    history = {}
    rng = np.random.default_rng(1)
    for step in range(cfg.total_steps):
        logs = gen.vaegan_step(m, torch.from_numpy(frames[rng.integers(0, 64, 8)]))
        row = {
            "step": float(step),
            **logs,
            "dis_updates": float(step + 1),
            "dec_updates": float(step + 1),
        }
        for k, v in row.items():
            history.setdefault(k, []).append(v)
    check = discriminator_check(history)
    assert not check["passed"] and "outside" in check["reason"], check
