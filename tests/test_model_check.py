"""The model-validity check of Chapter 3 (thesis_rl.rl.model_check) and the primary model."""

import numpy as np
import pytest
import torch

from thesis_rl.repro.settings import PRIMARY_MODEL
from thesis_rl.rl.dynamics import EnvModel, ModelConfig
from thesis_rl.rl.model_check import COLUMNS, ModelCheck


def linear_system(n: int, seed: int = 0, d_s: int = 4, d_a: int = 2):
    """s' = R s + 0.3 B a with a rotation R (the same system for every seed; the seed draws the
    states and actions): segments of 50 steps."""
    from scipy.linalg import expm

    fixed = np.random.default_rng(1234)
    m = fixed.normal(size=(d_s, d_s))
    rot = expm(0.3 * (m - m.T) / 2)  # orthogonal: the state neither grows nor decays
    b_mat = fixed.normal(size=(d_s, d_a))
    rng = np.random.default_rng(seed)
    obs = np.empty((n, d_s))
    act = rng.uniform(-1, 1, (n, d_a))
    nxt = np.empty((n, d_s))
    s = rng.normal(size=d_s)
    for t in range(n):
        if t % 50 == 0:
            s = rng.normal(size=d_s)
        obs[t] = s
        s = rot @ s + 0.3 * b_mat @ act[t]
        nxt[t] = s
    ends = np.zeros(n, bool)
    ends[49::50] = True
    ends[-1] = True
    return obs, act, nxt, ends


def test_the_linear_baseline_is_exact_on_a_linear_system_and_copy_is_not():
    obs, act, nxt, ends = linear_system(2000)
    check = ModelCheck(4, 2, ridge=1e-9)
    sigma = obs.std(0)
    first = check.measure(obs, act, nxt, ends, sigma)
    assert set(first) == set(COLUMNS)
    assert np.isnan(first["err1_mean"]) and np.isnan(first["err1_model"])  # nothing fitted yet
    check.update(obs, act, nxt)
    o2, a2, n2, e2 = linear_system(1000, seed=0)
    out = check.measure(o2, a2, n2, e2, sigma)
    assert out["err1_linear"] < 1e-4 < out["err1_copy"]
    assert out["err1_copy"] < out["err5_copy"]  # the state moves away from where it was
    assert out["err10_linear"] < 1e-3  # exact dynamics stay exact over 10 steps


def residual(cfg: ModelConfig) -> ModelConfig:
    import dataclasses

    return dataclasses.replace(cfg, **PRIMARY_MODEL)


def one_step_ratio(cfg: ModelConfig, epochs: int = 4) -> float:
    """The model's one-step error over copy-state's on the last of ``epochs`` fresh batches."""
    model = EnvModel(4, 2, cfg, seed=0)
    check = ModelCheck(4, 2)
    sigma = None
    for epoch in range(epochs):
        obs, act, nxt, ends = linear_system(1000, seed=epoch)
        sigma = obs.std(0) if sigma is None else sigma
        out = check.measure(obs, act, nxt, ends, sigma, model=model, seed=epoch)
        model.fit(obs, act, np.zeros(len(obs)), nxt, np.zeros(len(obs), bool))
        check.update(obs, act, nxt)
    return out["err1_model"] / out["err1_copy"]


def test_the_primary_model_beats_copying_the_state_on_a_linear_system():
    primary = one_step_ratio(residual(ModelConfig(mc_iterations=4)))
    assert primary < 0.5, primary
    # the literal s' model is not asked to (on Hopper it does worse than copying, as here)
    literal = one_step_ratio(ModelConfig(mc_iterations=4))
    assert literal > primary


def test_measuring_leaves_the_models_random_streams_alone():
    obs, act, nxt, ends = linear_system(500)
    model = EnvModel(4, 2, ModelConfig(mc_iterations=4, fit_passes=1), seed=0)
    model.fit(obs, act, np.zeros(500), nxt, np.zeros(500, bool))
    before = model.gen.get_state().clone()
    rng_before = model.rng.bit_generator.state
    ModelCheck(4, 2).measure(obs, act, nxt, ends, obs.std(0), model=model)
    assert torch.equal(model.gen.get_state(), before)
    assert model.rng.bit_generator.state == rng_before


def test_the_replay_window_keeps_the_most_recent_transitions_and_checkpoints():
    from thesis_rl.rl.dynamics import load_model_state, model_state

    cfg = ModelConfig(mc_iterations=4, fit_passes=1, replay_size=700)
    model = EnvModel(4, 2, cfg, seed=0)
    for seed in range(2):
        obs, act, nxt, _ = linear_system(500, seed=seed)
        model.fit(obs, act, np.zeros(500), nxt, np.zeros(500, bool))
    assert len(model.window["obs"]) == 700
    assert np.array_equal(model.window["obs"][-500:], obs)
    twin = EnvModel(4, 2, cfg, seed=0)
    load_model_state(twin, model_state(model))
    assert np.array_equal(twin.window["next"], model.window["next"])
    with pytest.raises(ValueError, match="replay_size"):
        ModelConfig(replay_size=-1)
