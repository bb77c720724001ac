"""The discriminator check can fail: a discriminator that is always right, one that is frozen
(it never learns, so it stays at chance), and one that never steps all fail it; one in the game
passes."""

from __future__ import annotations

import dataclasses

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


def test_a_discriminator_that_carries_too_little_of_the_gradient_fails():
    from thesis_rl.repro.balance import SHARE_FLOOR

    h = _history(0.8, 0.7, 0.9)
    assert not discriminator_check(h)["share_recorded"]  # runs stored before it was logged
    h["d_grad_share"] = np.full(len(h["step"]), 0.5)
    ok = discriminator_check(h)
    assert ok["passed"] and ok["share_recorded"] and ok["grad_share"] == 0.5
    h["d_grad_share"] = np.full(len(h["step"]), SHARE_FLOOR / 2)  # in the game, but negligible
    weak = discriminator_check(h)
    assert not weak["passed"] and weak["margin"] < 0 and "gradient" in weak["reason"]


def test_the_gradient_share_is_measured_without_changing_the_step():
    import torch

    from thesis_rl.representation import generative as gen

    cfg = gen.GenerativeConfig(
        model="vaegan", channels=3, minibatch_size=8, total_steps=2, bf16=False,
        likelihood="gaussian", latent_dim=4, pixel_weight=20.0, adversarial_weight=30.0,
    )  # fmt: skip
    x = torch.from_numpy(np.random.default_rng(0).random((8, 3, 64, 64)).astype(np.float32))
    out = {}
    for measured in (False, True):
        torch.manual_seed(0)
        m = gen.build(cfg)
        torch.manual_seed(1)
        logs = gen.vaegan_step(m, x, grad_share=measured)
        out[measured] = (logs, [p.detach().clone() for p in m.decoder.parameters()])
    assert "d_grad_share" not in out[False][0]
    assert 0.0 < out[True][0]["d_grad_share"] < 1.0
    assert all(torch.equal(a, b) for a, b in zip(out[False][1], out[True][1]))
    # without a pixel term, everything the decoder learns comes through the discriminator
    torch.manual_seed(0)
    plain = gen.build(dataclasses.replace(cfg, pixel_weight=0.0, adversarial_weight=0.0))
    assert gen.vaegan_step(plain, x, grad_share=True)["d_grad_share"] == 1.0
