"""The controls of Fig. 4.9 that read no frame: the driving state (its signs and scales), the
blind agent, and the env they get, which draws no frame and is otherwise the same env."""

from __future__ import annotations

import numpy as np
import pytest

from thesis_rl.representation import carracing as cr
from thesis_rl.representation import latent as L
from thesis_rl.representation.carracing.driving import (
    DRIVING_SCALES,
    LOOKAHEADS,
    driving_state,
    scaled_driving_state,
)

ENV = cr.CarRacingConfig(max_episode_steps=400, action_repeat=1)


def _drive(steer: float, seed: int = 3) -> dict[str, float]:
    """Straight ahead for 60 frames, then ``steer`` for 15 frames, coasting."""
    env = cr.make_env(cr.CarRacingConfig(frames=False, action_repeat=1))
    env.reset(seed=seed)
    for t in range(75):
        env.step(np.array([steer if t >= 60 else 0.0, 0.3 if t < 60 else 0.0, 0.0], np.float32))
    return driving_state(env)


def test_a_car_steered_left_is_left_of_the_centre_line_and_turning_left():
    left, right = _drive(-0.3), _drive(0.3)  # CarRacing steers left with a negative command
    for key in ("lateral_offset", "heading_error", "angular_velocity", "steering", "speed_across"):
        assert left[key] > 0 > right[key], key
    assert left["speed_along"] > 10 and right["speed_along"] > 10  # still driving along the road
    assert abs(left["lateral_offset"]) < 40 / 6  # on the road (within its half width)


def test_the_driving_state_at_the_start_and_its_scaled_vector():
    env = cr.make_env(cr.CarRacingConfig(frames=False))
    env.reset(seed=0)
    s = driving_state(env)
    assert list(s) == list(DRIVING_SCALES) and len(LOOKAHEADS) == 5
    assert abs(s["lateral_offset"]) < 0.01 and abs(s["heading_error"]) < 0.01  # on the line
    assert s["wheels_on_road"] == 4 and abs(s["speed_along"]) < 1
    v = scaled_driving_state(env)
    assert v.dtype == np.float32 and v.shape == (12,)
    np.testing.assert_allclose(v, [s[k] / c for k, c in DRIVING_SCALES.items()], rtol=1e-6)
    with pytest.raises(RuntimeError, match="reset"):
        driving_state(cr.make_env(cr.CarRacingConfig(frames=False)))


def test_arms_that_read_no_frame_get_an_env_that_draws_none_and_the_same_rewards():
    actions = np.random.default_rng(0).uniform(-1, 1, (12, 3)).astype(np.float32)
    actions[:, 1:] = np.abs(actions[:, 1:])
    out = {}
    for name, enc in (("state", L.DrivingStateEncoder()), ("blind", L.BlindEncoder(16))):
        env = L.make_latent_env(enc, cr.CarRacingConfig(max_episode_steps=96))
        assert env.env.unwrapped is not None and not getattr(enc, "reads_frames", True)
        obs, info = env.reset(seed=5)
        rewards, frames = [], [info["frame"]]
        for a in actions:
            obs, r, term, trunc, info = env.step(a)
            rewards.append(r)
            frames.append(info["frame"])
            if term or trunc:
                break
        assert not np.any(np.asarray(frames)), f"{name}: a frame was drawn"
        out[name] = (rewards, obs)
    assert out["state"][0] == out["blind"][0]  # the same physics and rewards
    assert out["state"][1].shape == (4 * 12,) and not np.any(out["blind"][1])
    # the pixel arms' env still draws its frames, and gets the same rewards
    drawn = L.make_latent_env(L.random_encoder(0, 16), cr.CarRacingConfig(max_episode_steps=96))
    drawn.reset(seed=5)
    got = [drawn.step(a)[1] for a in actions[: len(out["state"][0])]]
    assert got == out["state"][0]


def test_arm_encoder_builds_every_control():
    assert isinstance(L.arm_encoder("state", 0, state="driving"), L.DrivingStateEncoder)
    assert isinstance(L.arm_encoder("state", 0), L.StateEncoder)  # the stored runs' state
    blind = L.arm_encoder("blind", 0, latent_dim=16)
    assert blind.dim == 16 and not blind.encode(None, None).any()
    with pytest.raises(ValueError, match="state must be"):
        L.arm_encoder("state", 0, state="pixels")
    with pytest.raises(ValueError, match="calibration_rollouts"):
        L.LatentRLConfig(calibration_rollouts=0)
    with pytest.raises(ValueError, match="state must be"):
        L.LatentRLConfig(state="wheels")
