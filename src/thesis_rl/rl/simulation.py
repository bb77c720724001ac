"""Simulation with the learned models (§3.2.4, §3.3.1, Algorithm 1 l. 15-26): gated model
rollouts that become PPO segments, and the k-step error of open-loop model rollouts.

:func:`simulate` starts rollouts from real states of the epoch, acts with the current policy,
steps the models (the MC-dropout mean, the reward and termination models) and keeps a
simulated next state only if the gate accepts it (re-simulating a rejected one, skipping the
epoch after R rejections in a row). The result is a :class:`thesis_rl.rl.ppo.Batch` of
simulated segments, labelled with the current policy's log-probabilities and values.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
import torch

from thesis_rl.rl import ppo
from thesis_rl.rl.dynamics import EnvModel


# ============================================================================ helpers
def scale_actions(actions: np.ndarray, low: np.ndarray, high: np.ndarray) -> np.ndarray:
    """Clip to the action bounds (what the environment executes) and map to [-1, 1] for the
    models."""
    a = np.clip(actions, low, high)
    return 2.0 * (a - low) / (high - low) - 1.0


def spearman(x: np.ndarray, y: np.ndarray) -> float:
    from scipy.stats import spearmanr

    if len(x) < 3 or np.ptp(x) == 0 or np.ptp(y) == 0:
        return float("nan")
    return float(spearmanr(x, y).statistic)


def matched_random(verdict: np.ndarray, slots: int, rng: np.random.Generator) -> np.ndarray:
    """The matched random control of a gate's ``verdict`` (P,) on one round of candidates: as
    many candidates kept as the gate keeps, drawn uniformly from the round's first ``slots``
    without looking at them. Matched on the count *kept*, so it keeps simulations exactly when
    the gate does (a random gate matched on an acceptance rate instead falls under the skip
    rule and keeps nothing)."""
    out = np.zeros_like(verdict, dtype=bool)
    n = int(verdict.sum())
    if n:
        out[rng.choice(slots, size=n, replace=False)] = True
    return out


@dataclasses.dataclass
class SimResult:
    batch: ppo.Batch | None
    candidates: int
    accepted: int
    """candidates the gate accepted"""
    skipped: bool
    discarded: int = 0
    """accepted candidates that did not reach the batch (the epoch was skipped, or N was full)"""


REJECTION_RULES = ("resimulate", "drop")
"""What a rejection does (``DynaPPOConfig.rejection``): "resimulate" (§3.3.1's text: simulate
the transition again from the same state, skip the epoch after R rejections in a row, until N
transitions are kept) or "drop" (Algorithm 1 l. 15-26: N candidates per epoch, a rejected one is
dropped and the rollout goes on from its state; never skips)."""


# ============================================================================ simulation
def simulate(
    agent: ppo.ActorCritic,
    model: EnvModel,
    starts: np.ndarray,
    cfg: Any,  # a DynaPPOConfig: model_steps (N), parallel_rollouts, max_rejections (R)
    accept_fn,
    low: np.ndarray,
    high: np.ndarray,
    rng: np.random.Generator,
) -> SimResult:
    """Generate ``cfg.model_steps`` accepted simulated transitions (§3.2.4), or skip (after R
    rejections).

    ``accept_fn(next_obs, spread) -> (P,) bool`` is the gate. With ``cfg.gate_matched`` the
    run is the gate's matched random control (:func:`matched_random`): the gate still decides,
    round by round, how many candidates are kept and when the epoch is skipped, but which ones
    are kept is drawn at random. Segments end at a predicted
    termination (no bootstrap) or, for the rollouts still running when N is reached, with a cut
    that bootstraps from V(ŝ'), exactly as a horizon cut of a real rollout.
    """
    n_target, n_par = cfg.model_steps, cfg.parallel_rollouts
    drop = getattr(cfg, "rejection", "resimulate") == "drop"
    matched = bool(getattr(cfg, "gate_matched", False))
    gen = model.gen
    state = torch.as_tensor(
        starts[rng.integers(0, len(starts), n_par)], dtype=torch.float32
    )  # (P, d_s)
    open_rows: list[list[tuple]] = [[] for _ in range(n_par)]  # the running segment of each slot
    segments: list[list[tuple]] = []
    fails = np.zeros(n_par, dtype=np.int64)
    kept = candidates = accepted_total = 0
    std = agent.log_std.detach().exp()
    while (candidates if drop else kept) < n_target:
        with torch.no_grad():
            mean = ppo.mlp_forward(agent.actor, state)[0]
            act = mean + std * torch.randn(
                mean.shape, generator=gen
            )  # (P, d_a), the unclipped sample
        a_model = torch.as_tensor(scale_actions(act.numpy(), low, high), dtype=torch.float32)
        next_obs, spread, reward, p_term = model.predict(state, a_model)
        verdict = np.asarray(accept_fn(next_obs.numpy(), spread.numpy()), dtype=bool)  # (P,)
        slots = min(n_par, n_target - candidates) if drop else n_par
        verdict[slots:] = False  # drop: N candidates in all, the last round may use fewer slots
        candidates += slots
        accept = matched_random(verdict, slots, rng) if matched else verdict
        idx = np.flatnonzero(accept)[: n_target - kept]  # never keep more than N
        accepted_total += int(accept.sum())
        fails[verdict] = 0  # the gate's verdicts decide the skip, matched or not
        fails[~verdict] += 1
        if not drop and (fails >= cfg.max_rejections).any():
            return SimResult(
                None, candidates, accepted_total, skipped=True, discarded=accepted_total
            )
        term = (p_term > 0.5).numpy()
        for i in idx:
            open_rows[i].append(
                (
                    state[i].numpy(),
                    act[i].numpy(),
                    float(reward[i]),
                    next_obs[i].numpy(),
                    bool(term[i]),
                )
            )
        kept += len(idx)
        state = state.clone()
        state[idx] = next_obs[idx]
        for i in idx:
            if term[
                i
            ]:  # a predicted terminal state ends the rollout; restart from a random real state
                segments.append(open_rows[i])
                open_rows[i] = []
                state[i] = torch.as_tensor(
                    starts[rng.integers(0, len(starts))], dtype=torch.float32
                )
    segments.extend(rows for rows in open_rows if rows)
    if not segments:  # Algorithm 1's rule: every candidate may be rejected
        return SimResult(None, candidates, accepted_total, skipped=False)
    obs, acts, rews, nxt, terms, ends = [], [], [], [], [], []
    for rows in segments:
        for j, (s, a, r, s2, t) in enumerate(rows):
            obs.append(s), acts.append(a), rews.append(r), nxt.append(s2), terms.append(t)
            ends.append(t or j == len(rows) - 1)
    batch = ppo.label_batch(
        agent,
        np.stack(obs),
        np.stack(acts),
        np.asarray(rews),
        np.stack(nxt),
        np.asarray(terms),
        np.asarray(ends),
        simulated=True,
    )
    return SimResult(
        batch, candidates, accepted_total, skipped=False, discarded=accepted_total - kept
    )


# ============================================================================ selection bias
def selection_kl(q: np.ndarray) -> np.ndarray:
    """KL(accepted actions ‖ π_old) per state, from ``q`` (S, M): for M actions drawn from π_old
    at each of S states, each action's probability of being accepted.

    Re-drawing after a rejection makes the kept actions a sample of π_old conditioned on
    acceptance, p(a) = π(a) q(a) / p̄ with p̄ = E_π[q]; so KL(p ‖ π) = E_p[log q(a) / p̄], which is
    0 when the gate does not depend on the action and grows as it prefers some actions. States
    where nothing is accepted have no kept action (NaN).
    """
    q = np.asarray(q, dtype=float)
    p_bar = q.mean(axis=1, keepdims=True)
    with np.errstate(divide="ignore", invalid="ignore"):
        w = q / q.sum(axis=1, keepdims=True)  # the kept actions' weights
        terms = np.where(q > 0, w * np.log(q / p_bar), 0.0)
    out = terms.sum(axis=1)
    out[p_bar[:, 0] == 0] = np.nan
    return out


@torch.no_grad()
def acceptance_by_action(
    agent: ppo.ActorCritic,
    model: EnvModel,
    states: np.ndarray,
    accept_fn,
    low,
    high,
    *,
    actions: int = 16,
    repeats: int = 8,
    seed: int = 0,
) -> np.ndarray:
    """(S, M) acceptance probability of M policy actions at each state, estimated over
    ``repeats`` stochastic predictions each, for :func:`selection_kl`. Uses its own generator
    and restores the model's, so measuring does not change the run."""
    saved = model.gen.get_state()
    try:
        gen = torch.Generator().manual_seed(seed)
        s = torch.as_tensor(states, dtype=torch.float32)
        n, d_a = len(s), agent.log_std.shape[0]
        mean = ppo.mlp_forward(agent.actor, s)[0]  # (S, d_a)
        act = mean[:, None] + agent.log_std.exp() * torch.randn((n, actions, d_a), generator=gen)
        flat_s = s[:, None].expand(n, actions, s.shape[1]).reshape(-1, s.shape[1])
        a_model = torch.as_tensor(
            scale_actions(act.reshape(-1, d_a).numpy(), low, high), dtype=torch.float32
        )
        hits = np.zeros(n * actions)
        model.gen.manual_seed(seed + 1)
        for _ in range(repeats):
            nxt, spread, _, _ = model.predict(flat_s, a_model)
            hits += np.asarray(accept_fn(nxt.numpy(), spread.numpy()), dtype=float)
        return (hits / repeats).reshape(n, actions)
    finally:
        model.gen.set_state(saved)


def k_step_errors(
    model: EnvModel,
    batch: ppo.Batch,
    low,
    high,
    sigma: np.ndarray,
    k_max: int = 10,
    n_starts: int = 64,
    rng: np.random.Generator | None = None,
) -> np.ndarray:
    """Compounding error of open-loop model rollouts along real action sequences: RMS over
    dimensions of (ŝ_{t+k} - s_{t+k}) / σ, averaged over up to ``n_starts`` real start points;
    returns (k_max,)."""
    ends = batch.ends.numpy()
    n = len(ends)
    # starts t such that rows t .. t+k_max-1 lie in one segment (no end before the last one)
    csum = np.concatenate([[0], np.cumsum(ends[:-1] if n else [])])
    valid = [t for t in range(n - k_max + 1) if csum[t + k_max - 1] - csum[t] == 0]
    if not valid:
        return np.full(k_max, np.nan)
    rng = rng or np.random.default_rng(0)
    ts = rng.choice(valid, size=min(n_starts, len(valid)), replace=False)
    obs, acts, nxt = batch.obs.numpy(), batch.actions.numpy(), batch.next_obs.numpy()
    state = torch.as_tensor(obs[ts])
    err = np.empty(k_max)
    for k in range(k_max):
        a = torch.as_tensor(scale_actions(acts[ts + k], low, high), dtype=torch.float32)
        state, _, _, _ = model.predict(state, a)
        err[k] = float(np.sqrt((((state.numpy() - nxt[ts + k]) / sigma) ** 2).mean(-1)).mean())
    return err
