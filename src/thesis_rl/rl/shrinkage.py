"""Why the ±1σ gate keeps nothing from a model that works: acceptance against one-step error.

§3.2.4 and §3.3.1 keep a simulated next state ŝ' only if every dimension lies in μ ± σ, the
mean and standard deviation of the epoch's real states (Algorithm 1 l. 11 and l. 23); a
rejected transition is simulated again, and after R rejections in a row the epoch's model
steps are skipped, until N transitions are kept. A model that predicts states spread like the
real ones passes about as often as the real states do, which is rare in many dimensions
(0.683^d for independent Gaussian dimensions, :func:`thesis_rl.rl.gates.gaussian_all_dims`).
A model that regresses toward μ passes far more often.

This module measures that trade-off on one model and the real transitions it predicts. Its
predictions are shrunk toward the epoch's mean, ŝ_λ = (1 - λ) ŝ + λ μ (λ = 0: the model,
λ = 1: the mean state), and for each λ it gives

- the one-step error in σ units, the measure of the validity check's ``err1_*`` columns
  (:mod:`thesis_rl.rl.model_check`): the RMS over dimensions of (ŝ_λ - s') / σ, averaged;
- the centred ±1σ gate's acceptance rate (:func:`thesis_rl.rl.gates.centred_gate`);
- the share of epochs that §3.3.1's rule would skip, by Monte Carlo, in two ways.
  :func:`replayed_skips` replays candidates: from each of S real states of the epoch the
  policy draws R actions and the model predicts them; a state is *stuck* if all R candidates
  fail, as R re-simulations in a row from it would. A chain keeps N transitions, moving to a
  random real state after each acceptance, and is skipped if it meets a stuck state
  (closed form 1 - (1 - f)^N for a stuck share f). :func:`skipped_share` draws every candidate
  independently at the epoch's acceptance rate (closed form :func:`skip_probability`); it
  ignores that re-simulations start from the same state, and so errs toward keeping.
  Both assume one chain, as ``DynaPPOConfig.parallel_rollouts = 1``.

:class:`ShrinkageProbe` takes the measurement inside a Dyna-PPO run without changing it: it
wraps a :class:`thesis_rl.rl.dyna_ppo.DynaHook` and, each epoch before the hook fits the model
on the epoch's data, predicts the epoch's real transitions (held out, as the validity check
does), restoring the model's dropout generator afterwards.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import torch

from thesis_rl.rl import gates
from thesis_rl.rl.simulation import scale_actions

LAMBDAS = tuple(round(x, 2) for x in np.linspace(0.0, 1.0, 21))
"""λ = 0, 0.05, ..., 1: the shrinkage of the model's predictions toward the epoch's mean."""


# ============================================================================ pure functions
def shrink(pred: np.ndarray, mu: np.ndarray, lam: float) -> np.ndarray:
    """ŝ_λ = (1 - λ) ŝ + λ μ: predictions (B, d_s) pulled toward the epoch's mean μ (d_s,)."""
    if not 0.0 <= lam <= 1.0:
        raise ValueError(f"the shrinkage λ must lie in [0, 1], got {lam!r}")
    return (1.0 - lam) * np.asarray(pred, np.float64) + lam * np.asarray(mu, np.float64)


def onestep_error(pred: np.ndarray, next_obs: np.ndarray, sigma: np.ndarray) -> float:
    """Mean over rows of RMS_d (ŝ' - s') / σ_d: the validity check's one-step error
    (:mod:`thesis_rl.rl.model_check`, the ``err1_*`` columns)."""
    err = (np.asarray(pred, np.float64) - next_obs) / sigma  # (B, d_s)
    return float(np.sqrt((err**2).mean(-1)).mean())


def skip_probability(rate: float, n_keep: int = 128, max_rejections: int = 10) -> float:
    """P(an epoch is skipped) under §3.3.1's rule when every candidate passes independently with
    probability ``rate``: each of the N kept transitions must come before R rejections in a
    row, so P(kept in full) = (1 - (1 - rate)^R)^N."""
    if not 0.0 <= rate <= 1.0:
        raise ValueError(f"an acceptance rate must lie in [0, 1], got {rate!r}")
    return float(1.0 - (1.0 - (1.0 - rate) ** max_rejections) ** n_keep)


def skipped_share(
    rates: Sequence[float] | np.ndarray,
    n_keep: int = 128,
    max_rejections: int = 10,
    draws: int = 200,
    rng: np.random.Generator | None = None,
) -> np.ndarray:
    """Monte Carlo of §3.3.1's rule for each acceptance rate in ``rates``: ``draws`` chains of
    Bernoulli(rate) candidates, each re-simulated after a rejection, skipped after
    ``max_rejections`` rejections in a row, done once ``n_keep`` are kept; returns the share of
    chains skipped, one per rate. The rates share their random numbers (a chain's candidate j
    passes iff u_j < rate), so the result falls monotonically as the rate grows."""
    rates = np.asarray(rates, np.float64).reshape(-1)
    if ((rates < 0) | (rates > 1)).any() or not np.isfinite(rates).all():
        raise ValueError(f"acceptance rates must lie in [0, 1], got {rates}")
    rng = rng if rng is not None else np.random.default_rng(0)
    length = (n_keep + 1) * max_rejections  # enough: a chain that is not skipped ends by then
    u = rng.random((draws, length))
    out = np.empty(len(rates))
    for i, rate in enumerate(rates):
        passed = u < rate  # (D, length)
        kept = np.cumsum(passed, -1)
        failed = np.cumsum(~passed, -1)
        # candidate j ends a run of R rejections iff the R candidates up to j all failed
        before = np.pad(failed, ((0, 0), (max_rejections, 0)))[:, :length]
        run_end = failed - before >= max_rejections
        first_run = np.where(run_end.any(-1), run_end.argmax(-1), length)
        full = kept >= n_keep
        first_full = np.where(full.any(-1), full.argmax(-1), length)
        out[i] = np.mean(first_run < first_full)
    return out


def replayed_skips(
    stuck: np.ndarray, n_keep: int = 128, draws: int = 200, rng: np.random.Generator | None = None
) -> float:
    """Monte Carlo of §3.3.1's rule by replaying candidates: ``stuck`` (S,) marks the real
    states from which R re-simulations in a row were all rejected. Each of ``draws`` chains
    visits ``n_keep`` states drawn at random (it moves to another real state after each
    acceptance) and is skipped if one of them is stuck; returns the share skipped."""
    stuck = np.asarray(stuck, bool).reshape(-1)
    if not len(stuck):
        raise ValueError("replayed_skips needs at least one state")
    rng = rng if rng is not None else np.random.default_rng(0)
    visits = rng.integers(0, len(stuck), (draws, n_keep))
    return float(stuck[visits].any(-1).mean())


def gate_curve(
    pred: np.ndarray,
    next_obs: np.ndarray,
    mu: np.ndarray,
    sigma: np.ndarray,
    lambdas: Sequence[float] = LAMBDAS,
) -> dict[str, np.ndarray]:
    """For each λ: the one-step error (σ units) and the ±1σ acceptance of ŝ_λ
    (:func:`shrink`) on one epoch's real transitions; ``{"error": (L,), "acceptance": (L,)}``."""
    err, acc = [], []
    for lam in lambdas:
        s = shrink(pred, mu, float(lam))
        err.append(onestep_error(s, next_obs, sigma))
        acc.append(float(gates.centred_gate(s, mu, sigma, 1.0).mean()))
    return {"error": np.asarray(err), "acceptance": np.asarray(acc)}


def model_predictions(model, obs: np.ndarray, act: np.ndarray) -> np.ndarray:
    """The MC-dropout mean ŝ' (Alg. 1 l. 21) of a fitted
    :class:`~thesis_rl.rl.dynamics.EnvModel` for real states and model-scaled actions, with the
    model's dropout generator restored afterwards, so that measuring leaves its run unchanged."""
    state = model.gen.get_state()
    try:
        o = torch.as_tensor(np.asarray(obs), dtype=torch.float32)
        a = torch.as_tensor(np.asarray(act), dtype=torch.float32)
        return model.predict(o, a)[0].numpy().astype(np.float64)
    finally:
        model.gen.set_state(state)


def epoch_summary(
    tables: Sequence[Mapping[str, Any]], columns: Sequence[str], skip: int = 5
) -> dict[str, float]:
    """Mean over runs of each run's mean of ``columns`` over the epochs after the first
    ``skip`` (NaN rows left out): how the chapter reads a Dyna-PPO run file's per-epoch
    columns (``err1_model``, ``pilot_accept_k1``, ``sim_skipped``, ...)."""
    out = {}
    for col in columns:
        per_run = [np.nanmean(np.asarray(t[col], np.float64)[skip:]) for t in tables]
        out[col] = float(np.mean(per_run)) if per_run else float("nan")
    return out


# ============================================================================ inside a run
class ShrinkageProbe:
    """A :class:`~thesis_rl.rl.dyna_ppo.DynaHook` that also measures :func:`gate_curve`.

    Each epoch in which the hook's model is already fitted, before the hook fits it on the
    epoch's data, the model predicts the epoch's real transitions with their real actions;
    μ and σ are the epoch's real states' (Alg. 1 l. 11). From ``states`` real states it also
    predicts R = ``hook.cfg.max_rejections`` candidates each, with actions drawn from the
    current policy by a generator of its own (for :func:`replayed_skips`). Then the hook runs
    its epoch as usual: the run is the hook's own run, bit for bit. ``epochs`` holds one dict
    per measured epoch: ``epoch``; ``error``, ``acceptance`` and ``stuck`` (the share of the
    states whose R candidates all fail), one per λ; ``stuck_states``, those states' flags
    (L, S); ``copy_error`` (ŝ' = s); ``real_pass`` (the real states' ±1σ pass rate)."""

    def __init__(self, hook, lambdas: Sequence[float] = LAMBDAS, states: int = 256):
        self.hook, self.lambdas = hook, tuple(float(x) for x in lambdas)
        self.states = states
        self.epochs: list[dict[str, Any]] = []

    def __call__(self, agent, real, rng):
        from thesis_rl.rl.ppo import serve_alone

        return serve_alone(self.steps(agent, real, rng))

    def steps(self, agent, real, rng):
        """The hook's epoch (``DynaHook.steps``), measured first."""
        model = self.hook.model
        if model is not None and model.fitted:
            self.epochs.append(self.measure(model, real, self.hook.epoch + 1, agent))
        return (yield from self.hook.steps(agent, real, rng))

    def measure(self, model, real, epoch: int, agent=None) -> dict[str, Any]:
        """One epoch's row (see the class); without ``agent`` no candidates (``stuck`` NaN)."""
        obs = real.obs.numpy().astype(np.float64)
        mu, sigma = obs.mean(0), obs.std(0) + 1e-12  # Alg. 1 l. 11, as the hook's
        nxt = real.next_obs.numpy().astype(np.float64)
        act = scale_actions(real.actions.numpy(), self.hook.low, self.hook.high)
        known = ~np.isnan(nxt).any(1)
        pred = model_predictions(model, obs, act)
        row = {
            "epoch": epoch,
            **gate_curve(pred[known], nxt[known], mu, sigma, self.lambdas),
            "copy_error": onestep_error(obs[known], nxt[known], sigma),
            "real_pass": float(gates.centred_gate(obs, mu, sigma, 1.0).mean()),
        }
        row["stuck"] = np.full(len(self.lambdas), np.nan)
        if agent is not None:
            flags = self._stuck(model, agent, obs, mu, sigma, epoch)  # (L, S)
            row["stuck"], row["stuck_states"] = flags.mean(-1), flags
        return row

    def _stuck(self, model, agent, obs, mu, sigma, epoch) -> np.ndarray:
        from thesis_rl.rl.ppo import mlp_forward

        reps = self.hook.cfg.max_rejections
        gen = torch.Generator().manual_seed(epoch)  # its own: the run's streams are untouched
        pick = torch.randint(0, len(obs), (self.states,), generator=gen)
        o = torch.as_tensor(obs[pick.numpy()], dtype=torch.float32)  # (S, d_s)
        with torch.no_grad():
            mean = mlp_forward(agent.actor, o)[0]  # (S, d_a)
            noise = torch.randn((self.states, reps, mean.shape[1]), generator=gen)
            a = mean[:, None] + agent.log_std.exp() * noise  # (S, R, d_a), as simulate's
        a = scale_actions(a.reshape(-1, mean.shape[1]).numpy(), self.hook.low, self.hook.high)
        pred = model_predictions(model, o.repeat_interleave(reps, 0).numpy(), a)  # (S·R, d_s)
        out = []
        for lam in self.lambdas:
            ok = gates.centred_gate(shrink(pred, mu, lam), mu, sigma, 1.0)
            out.append(~ok.reshape(self.states, reps).any(-1))  # all R candidates rejected
        return np.asarray(out)


def lambda_curve(
    epochs: Sequence[Mapping[str, Any]],
    lambdas: Sequence[float] = LAMBDAS,
    *,
    n_keep: int = 128,
    max_rejections: int = 10,
    draws: int = 200,
    skip: int = 5,
    seed: int = 0,
) -> dict[str, np.ndarray]:
    """The λ curve of a run's measured ``epochs`` (``ShrinkageProbe.epochs``) after the
    first ``skip`` epochs, means over epochs per λ: the one-step error, the acceptance, the
    skipped share by replaying candidates (``skipped_share``, :func:`replayed_skips`; NaN
    without candidates), by independent draws (``skipped_share_iid``, :func:`skipped_share`)
    and the share of stuck states (``stuck_share``); ``draws`` chains per epoch. The
    references, one value repeated on every row: the copy-state error, the real states' ±1σ
    pass rate and the skipped share of independent candidates at that rate."""
    rows = [e for e in epochs if e["epoch"] > skip]
    if not rows:
        raise ValueError(f"no measured epoch after the first {skip}; run more epochs")
    rng = np.random.default_rng(seed)
    acc = np.stack([e["acceptance"] for e in rows])  # (E, L)
    real = np.asarray([e["real_pass"] for e in rows])  # (E,)
    iid, real_skipped, replayed = [], [], []
    for e, a, r in zip(rows, acc, real):
        share = skipped_share(np.append(a, r), n_keep, max_rejections, draws, rng)
        iid.append(share[:-1])
        real_skipped.append(share[-1])
        flags = e.get("stuck_states")
        replayed.append(
            [replayed_skips(f, n_keep, draws, rng) for f in flags]
            if flags is not None
            else np.full(len(lambdas), np.nan)
        )
    n = len(lambdas)
    return {
        "lambda": np.asarray(lambdas, np.float64),
        "onestep_error": np.stack([e["error"] for e in rows]).mean(0),
        "acceptance": acc.mean(0),
        "skipped_share": np.mean(replayed, 0),
        "skipped_share_iid": np.mean(iid, 0),
        "stuck_share": np.stack([e["stuck"] for e in rows]).mean(0),
        "copy_error": np.full(n, np.mean([e["copy_error"] for e in rows])),
        "real_pass": np.full(n, real.mean()),
        "real_skipped": np.full(n, np.mean(real_skipped)),
        "epochs": np.full(n, len(rows)),
    }


def crossing(x: np.ndarray, y: np.ndarray, level: float) -> float:
    """The first x at which ``y`` reaches ``level``, interpolated linearly between the points
    (NaN if it never does): e.g. the λ at which the acceptance first passes 50 %."""
    x, y = np.asarray(x, np.float64), np.asarray(y, np.float64)
    up = y[0] < level
    hit = np.flatnonzero(y >= level) if up else np.flatnonzero(y <= level)
    if not len(hit):
        return float("nan")
    j = int(hit[0])
    if j == 0:
        return float(x[0])
    t = (level - y[j - 1]) / (y[j] - y[j - 1])
    return float(x[j - 1] + t * (x[j] - x[j - 1]))
