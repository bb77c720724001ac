"""Everything around the PPO update, checked: the rollout rules, and Stable-Baselines3 given our
random numbers.

``tests/test_ppo.py`` checks the update on a synthetic batch. Here the rollout is checked too:
on a hand-made environment (always run), and against SB3 on real rollouts of Pendulum-v1
(time-limit truncations) and Hopper-v5 (terminations), by swapping halves and by training
both in lockstep (``benchmarks/sb3_lockstep.py``; skipped where the benchmark-only
stable-baselines3 is absent, as in ``make test``).
"""

from __future__ import annotations

import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch

from thesis_rl.rl import ppo

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))


class _Countdown(gym.Env):
    """obs = [steps into the episode]; episodes alternate: truncated after 3 steps, terminated after
    2.

    A reset returns obs = [100 + k] for the k-th reset, so a bootstrap from the wrong (reset) state
    shows.
    """

    observation_space = gym.spaces.Box(-np.inf, np.inf, (1,), np.float32)
    action_space = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)

    def __init__(self):
        self.resets, self.t, self.received = 0, 0, []

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.resets += 1
        self.t = 0
        return np.array([100.0 + self.resets], np.float32), {}

    def step(self, action):
        self.received.append(np.array(action, np.float32))
        self.t += 1
        odd = (
            self.resets % 2 == 1
        )  # odd episodes are truncated at 3 steps, even ones terminate at 2
        term = (not odd) and self.t == 2
        trunc = odd and self.t == 3
        return np.array([float(self.t)], np.float32), 1.0, term, trunc, {}


def test_collect_clips_for_env_stores_unclipped_and_bootstraps_time_limits_from_final_state():
    torch.manual_seed(0)
    env = _Countdown()
    agent = ppo.ActorCritic(
        1, 1, 8, init_log_std=1.5
    )  # σ ≈ 4.5 on bounds ±1: most samples are out of bounds
    obs, _ = env.reset(seed=0)
    episodes = {"end_step": [], "return": [], "length": []}
    batch = ppo.collect(
        ppo.Rollout(env, obs), agent, 7, torch.Generator().manual_seed(0), episodes, 0
    )
    sent = np.stack(env.received)
    stored = batch.actions.numpy()
    assert np.abs(stored).max() > 1.0  # the stored actions are the unclipped samples ...
    np.testing.assert_array_equal(sent, np.clip(stored, -1, 1))  # ... and the env got them clipped
    with torch.no_grad():  # log π_old is the density of the stored (unclipped) action
        torch.testing.assert_close(
            batch.log_probs,
            ppo.gaussian_log_prob(batch.actions, agent.actor(batch.obs), agent.log_std),
        )
    # rows: episode 1 truncated at step 3 (rows 0-2), episode 2 terminated at step 2 (rows 3-4),
    # episode 3 cut (rows 5-6)
    assert batch.terminated.tolist() == [False, False, False, False, True, False, False]
    assert batch.ends.tolist() == [False, False, True, False, True, False, True]
    np.testing.assert_array_equal(batch.obs[:, 0].numpy(), [101, 1, 2, 102, 1, 103, 1])
    with (
        torch.no_grad()
    ):  # the truncated row bootstraps from its final state [3], not from the reset state [102]
        assert batch.next_values[2].item() == pytest.approx(
            agent.value(torch.tensor([[3.0]])).item()
        )
        assert batch.next_values[6].item() == pytest.approx(
            agent.value(torch.tensor([[2.0]])).item()
        )  # horizon cut
    assert episodes["return"] == [3.0, 2.0] and episodes["end_step"] == [3, 5]


# ----------------------------------------------------------------- against SB3, same random numbers
SMALL = dict(
    horizon=512, update_epochs=2
)  # Table 3.2 otherwise (minibatch 16, λ 0.98, ...), to keep the test short


def _register_short_hopper() -> str:
    """Hopper-v5 with a 20-step time limit: time-limit truncations and terminations in one
    rollout."""
    if "thesis-rl/HopperShort-v5" not in gym.envs.registry:
        gym.register(
            "thesis-rl/HopperShort-v5",
            entry_point="gymnasium.envs.mujoco.hopper_v5:HopperEnv",
            max_episode_steps=20,
        )
    return "thesis-rl/HopperShort-v5"


@pytest.mark.parametrize("env_id", ["Pendulum-v1", "Hopper-v5", "short-hopper"])
def test_swapped_halves_equal_sb3_on_real_rollouts(env_id):
    pytest.importorskip("stable_baselines3")  # benchmark-only dependency; skipped where absent
    import sb3_lockstep as L

    if env_id == "short-hopper":
        env_id = _register_short_hopper()
    cfg = ppo.PPOConfig(env_id=env_id, total_steps=512, **SMALL)
    a = L.sb3_rollout_our_update(
        cfg, seed=1
    )  # SB3's rollout, labelled and learned from by our code
    b = L.our_rollout_sb3_update(
        cfg, seed=1
    )  # our rollout, written into SB3's buffer and learned from by SB3
    for r in (a, b):
        assert (
            r["episodes_in_rollout"] >= 2
        )  # Pendulum: time-limit truncations; Hopper: terminations
        if "Short" in env_id:
            assert r["truncations"] >= 2 and r["terminations"] >= 2, r
        assert r["advantage_max_abs_diff"] <= 2e-6 * r["advantage_scale"] + 1e-5, r
        assert r["param_max_abs_diff_after_update"] < 1e-5, r
        assert r["log_prob_max_abs_diff"] < 1e-5 and r["value_max_abs_diff"] < 1e-5, r


def test_lockstep_training_equals_sb3():
    pytest.importorskip("stable_baselines3")
    import sb3_lockstep as L

    cfg = ppo.PPOConfig(env_id="Pendulum-v1", total_steps=3 * 512, **SMALL)
    r = L.lockstep(cfg, seed=2, updates=3)
    assert [e[0] for e in r["episodes"]] == [e[1] for e in r["episodes"]]
    np.testing.assert_allclose(r["ours_mean_return"], r["sb3_mean_return"], rtol=1e-4)
    assert max(r["action_max_abs_diff"]) < 1e-3 and max(r["param_max_abs_diff"]) < 1e-4, r


def test_lockstep_detects_a_different_rollout_rule(monkeypatch):
    """The comparison has teeth: bootstrapping time limits from the reset state (a classic bug) is
    caught."""
    pytest.importorskip("stable_baselines3")
    import sb3_lockstep as L

    real_label = ppo.label_batch

    def reset_state_bootstrap(
        agent, obs, actions, rewards, next_obs, terminated, ends, simulated=False
    ):
        next_obs = np.array(next_obs)
        cut = np.flatnonzero(np.asarray(ends) & ~np.asarray(terminated))[
            :-1
        ]  # time-limit rows, not the horizon
        next_obs[cut] = np.asarray(obs)[
            np.minimum(cut + 1, len(obs) - 1)
        ]  # V(reset state) instead of V(s_T)
        return real_label(agent, obs, actions, rewards, next_obs, terminated, ends, simulated)

    monkeypatch.setattr(ppo.rollout, "label_batch", reset_state_bootstrap)
    cfg = ppo.PPOConfig(env_id="Pendulum-v1", total_steps=512, **SMALL)
    r = L.our_rollout_sb3_update(cfg, seed=1)
    assert r["advantage_max_abs_diff"] > 1e-3 * r["advantage_scale"], r
