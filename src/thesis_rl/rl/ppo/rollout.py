"""Real experience: :class:`Rollout` (an environment, its episode in progress and how to
replay it exactly) and :func:`collect` (one horizon of the Gaussian policy into a ``Batch``)."""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
import torch

from thesis_rl.rl.ppo.core import (
    ActorCritic,
    Batch,
    beta_parameters,
    label_batch,
    mlp_forward,
    sample_beta,
)


# ============================================================================ rollout
@dataclasses.dataclass
class Rollout:
    """The environment side of a run between two updates: the env, its current observation, and
    the episode in progress.

    ``ep_return`` and ``ep_length`` accumulate the episode in progress (a finished one goes to
    the run's ``episodes`` table and they restart at 0). The other fields make that episode
    reproducible in another process (see "Exact resume" in the module docstring): how it was
    reset, either ``env.reset(seed=reset_seed)`` or a seedless ``env.reset()`` with
    ``env.unwrapped.np_random`` in the bit-generator state ``reset_rng_state`` just before,
    and ``actions``, the (clipped) actions stepped since, one (d_a,) array each.
    :meth:`state_dict` stores them; :meth:`restore` rebuilds the episode in a new env.

    ``Rollout(env, obs)`` wraps an env that the caller has reset itself (enough for
    :func:`collect`, not for a checkpoint); :meth:`start` resets it with a seed and records it.
    """

    env: Any
    obs: np.ndarray
    ep_return: float = 0.0
    ep_length: int = 0
    reset_seed: int | None = None
    reset_rng_state: dict | None = None
    actions: list[np.ndarray] = dataclasses.field(default_factory=list)

    @classmethod
    def start(cls, env, seed: int) -> Rollout:
        """Reset ``env`` with ``seed`` (and seed its action space) and begin recording."""
        obs, _ = env.reset(seed=int(seed))
        env.action_space.seed(int(seed))
        return cls(env, obs, reset_seed=int(seed))

    def reset(self) -> np.ndarray:
        """Start the next episode with a seedless ``env.reset()``; returns its first observation."""
        self.reset_seed, self.reset_rng_state = None, _np_random_state(self.env)
        self.actions = []
        self.ep_return, self.ep_length = 0.0, 0
        obs, _ = self.env.reset()
        return obs

    def step(self, action: np.ndarray, episodes: dict, end_step: int):
        """Step the env with ``action`` clipped to the action bounds (and recorded so), add the
        reward to the episode in progress, and when the episode ends, append it to ``episodes``
        (ending at step ``end_step``) and reset. Returns (reward, next observation as the env
        gave it, terminated, ended); ``obs`` becomes the observation the policy sees next."""
        space = self.env.action_space
        sent = np.clip(action, space.low, space.high)
        self.actions.append(sent)
        o, r, term, trunc, _ = self.env.step(sent)
        next_obs = o
        self.ep_return += float(r)
        self.ep_length += 1
        if term or trunc:
            episodes["end_step"].append(end_step)
            episodes["return"].append(self.ep_return)
            episodes["length"].append(self.ep_length)
            o = self.reset()
        self.obs = o
        return r, next_obs, term, term or trunc

    def state_dict(self) -> dict[str, Any]:
        """The episode in progress as tensors, numbers and dicts (for a checkpoint)."""
        if self.reset_seed is None and self.reset_rng_state is None:
            raise ValueError(
                "this Rollout does not know how its episode was reset (the env's np_random is "
                "unavailable, or it was made with Rollout(env, obs)); start it with Rollout.start "
                "to checkpoint it"
            )
        d_a = self.env.action_space.shape
        actions = np.stack(self.actions) if self.actions else np.zeros((0, *d_a), np.float32)
        return {
            "obs": torch.from_numpy(np.array(self.obs, copy=True)),
            "ep_return": float(self.ep_return),
            "ep_length": int(self.ep_length),
            "reset_seed": self.reset_seed,
            "reset_rng_state": self.reset_rng_state,
            "actions": torch.from_numpy(np.ascontiguousarray(actions)),
            "action_space_rng_state": self.env.action_space.np_random.bit_generator.state,
        }

    @classmethod
    def restore(cls, env, state: dict[str, Any]) -> Rollout:
        """The episode of ``state`` (:meth:`state_dict`) rebuilt in ``env``, a fresh env of the
        same id.

        Resets ``env`` as the episode was reset, steps it with the recorded actions, and checks
        that this reproduces the stored observation and the episode's return and length exactly;
        if not (the env is not deterministic given its seed and actions, or it is another env), a
        ``RuntimeError`` says so instead of resuming a different run.
        """
        if state["reset_seed"] is not None:
            obs, _ = env.reset(seed=int(state["reset_seed"]))
        else:
            _set_np_random_state(env, state["reset_rng_state"])
            obs, _ = env.reset()
        env.action_space.np_random.bit_generator.state = state["action_space_rng_state"]
        out = cls(
            env, obs, reset_seed=state["reset_seed"], reset_rng_state=state["reset_rng_state"]
        )
        actions = state["actions"].numpy()
        for i, a in enumerate(actions):
            a = a.copy()
            o, r, term, trunc, _ = env.step(a)
            out.actions.append(a)
            out.ep_return += float(r)
            out.ep_length += 1
            out.obs = o
            if term or trunc:
                raise RuntimeError(
                    f"exact resume failed: the replayed episode ended after {i + 1} of the "
                    f"{len(actions)} recorded actions; the environment is not deterministic given "
                    "its reset and actions, or it is not the checkpoint's environment"
                )
        want = state["obs"].numpy()
        same_obs = np.array_equal(np.asarray(out.obs), want)
        if not same_obs or (out.ep_return, out.ep_length) != (
            state["ep_return"],
            state["ep_length"],
        ):
            raise RuntimeError(
                f"exact resume failed: replaying the {len(actions)} recorded actions of the "
                "episode in progress gave "
                + ("another observation" if not same_obs else "the same observation")
                + f", return {out.ep_return!r} and length {out.ep_length} where the checkpoint "
                f"has return {state['ep_return']!r} and length {state['ep_length']}; the "
                "environment is not deterministic given its reset and actions, or it is not the "
                "checkpoint's environment"
            )
        return out


def _np_random_state(env) -> dict | None:
    """The bit-generator state of ``env.unwrapped.np_random`` (the RNG of its resets), or None."""
    try:
        return env.unwrapped.np_random.bit_generator.state
    except AttributeError:
        return None


def _set_np_random_state(env, state: dict) -> None:
    bits = getattr(np.random, state["bit_generator"])()
    bits.state = state
    env.unwrapped.np_random = np.random.Generator(bits)


def collect(
    rollout: Rollout,
    agent: ActorCritic,
    horizon: int,
    gen: torch.Generator,
    episodes: dict,
    step0: int,
) -> Batch:
    """Run the policy for ``horizon`` steps, continuing the episode of ``rollout``.

    Finished episodes are appended to ``episodes`` (end step, return, length) and the next one
    starts with a seedless reset (:meth:`Rollout.reset`). Actions are clipped to the action
    bounds for the environment (and recorded so, in ``rollout.actions``) but stored unclipped in
    the batch (their log-density is what the ratio needs). A Beta policy's sample x on [0, 1]
    is stored, and ``low + (high - low) x`` is stepped. Returns the labelled batch.
    """
    env = rollout.env
    d_s, d_a = env.observation_space.shape[0], env.action_space.shape[0]
    obs = np.empty((horizon, d_s), np.float32)
    next_obs = np.empty((horizon, d_s), np.float32)
    actions = np.empty((horizon, d_a), np.float32)
    rewards = np.empty(horizon, np.float32)
    terminated, ends = np.zeros(horizon, bool), np.zeros(horizon, bool)
    if agent.policy == "beta":
        low, high = env.action_space.low, env.action_space.high
        for t in range(horizon):
            obs[t] = rollout.obs
            with torch.no_grad():
                out = mlp_forward(agent.actor, torch.from_numpy(obs[t : t + 1]))[0]
                actions[t] = sample_beta(*beta_parameters(out), gen)[0].numpy()
            rewards[t], next_obs[t], terminated[t], ends[t] = rollout.step(
                low + (high - low) * actions[t], episodes, step0 + t + 1
            )
        ends[-1] = True
        return label_batch(agent, obs, actions, rewards, next_obs, terminated, ends)
    with torch.no_grad():
        noise = (
            torch.randn((horizon, d_a), generator=gen) * agent.log_std.exp()
        ).numpy()  # (T, d_a)
    for t in range(horizon):
        obs[t] = rollout.obs
        with torch.no_grad():
            mean = mlp_forward(agent.actor, torch.from_numpy(obs[t : t + 1]))[0][0].numpy()
        actions[t] = mean + noise[t]  # (d_a,)
        rewards[t], next_obs[t], terminated[t], ends[t] = rollout.step(
            actions[t], episodes, step0 + t + 1
        )
    ends[-1] = True  # the horizon cuts the current segment; GAE bootstraps from V(s_T)
    return label_batch(agent, obs, actions, rewards, next_obs, terminated, ends)
