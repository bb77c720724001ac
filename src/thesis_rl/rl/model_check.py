"""Does the transition model work? Its error against three baselines, on fresh real data.

A verdict about Dyna-PPO rests on its model being better than trivial predictors
(``REPRODUCTION.md``, "Validity checks"). Each epoch, *before* the model is fitted on it, the
epoch's new real transitions are held-out data for everything fitted so far. On them
:class:`ModelCheck` measures the 1-, 5- and 10-step error, in units of each state dimension's
standard deviation σ (the RMS over dimensions of (ŝ - s) / σ, averaged over start points), of

- the model (open-loop along the real action sequence);
- **copy**: ŝ_{t+k} = s_t, the state does not move;
- **mean**: ŝ = the mean next state of all real data so far;
- **linear**: ŝ_{t+1} = s_t + [s_t, a_t, 1] W, a ridge least-squares Δs fit on all real data so
  far (iterated for k steps).

A model worth planning with beats copy and mean at one step and keeps ahead over k steps. The
check draws nothing from the run's random streams: its start points come from its own
generator and the model's dropout generator is restored after its passes, so measuring it does
not change the run.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import torch

STEPS = (1, 5, 10)
"""The horizons k of the k-step errors."""
BASELINES = ("copy", "mean", "linear")
COLUMNS = tuple(f"err{k}_{name}" for k in STEPS for name in ("model", *BASELINES))
"""The per-epoch columns :meth:`ModelCheck.measure` fills (NaN where not measurable yet)."""


class ModelCheck:
    """The baselines' state (sums over all real data seen so far) and the measurement."""

    def __init__(self, obs_dim: int, act_dim: int, ridge: float = 1e-3, n_starts: int = 64):
        self.obs_dim, self.act_dim, self.ridge, self.n_starts = obs_dim, act_dim, ridge, n_starts
        p = obs_dim + act_dim + 1
        self.n = 0
        self.next_sum = np.zeros(obs_dim)
        self.xtx, self.xty = np.zeros((p, p)), np.zeros((p, obs_dim))

    # ---------------------------------------------------------------- baselines
    def _features(self, obs: np.ndarray, act: np.ndarray) -> np.ndarray:
        return np.concatenate([obs, act, np.ones((len(obs), 1))], 1)

    def update(self, obs: np.ndarray, act: np.ndarray, next_obs: np.ndarray) -> None:
        """Add real transitions (actions scaled as the model's) to the baselines' data."""
        obs, act, next_obs = (np.asarray(x, np.float64) for x in (obs, act, next_obs))
        x = self._features(obs, act)
        self.n += len(obs)
        self.next_sum += next_obs.sum(0)
        self.xtx += x.T @ x
        self.xty += x.T @ (next_obs - obs)

    def _linear_weights(self) -> np.ndarray:
        scale = np.trace(self.xtx) / len(self.xtx)
        return np.linalg.solve(self.xtx + self.ridge * scale * np.eye(len(self.xtx)), self.xty)

    def predictors(self, model=None) -> dict[str, Callable]:
        """name -> step(obs (B, d_s), act (B, d_a)) -> ŝ' (B, d_s), for what can predict yet."""
        out: dict[str, Callable] = {"copy": lambda o, a: o}
        if self.n:
            mean = self.next_sum / self.n
            out["mean"] = lambda o, a: np.broadcast_to(mean, o.shape)
            w = self._linear_weights()
            out["linear"] = lambda o, a: o + self._features(o, a) @ w
        if model is not None and model.fitted:

            def step(o, a):
                t = torch.as_tensor(o, dtype=torch.float32)
                u = torch.as_tensor(a, dtype=torch.float32)
                return model.predict(t, u)[0].numpy().astype(np.float64)

            out["model"] = step
        return out

    # ---------------------------------------------------------------- the measurement
    def measure(
        self, obs, act, next_obs, ends, sigma: np.ndarray, *, model=None, seed: int = 0
    ) -> dict[str, float]:
        """The columns :data:`COLUMNS` on one batch of real transitions (rows in time order;
        ``ends`` marks the last row of each segment; actions scaled as the model's)."""
        obs, act, next_obs = (np.asarray(x, np.float64) for x in (obs, act, next_obs))
        ends = np.asarray(ends, bool)
        out = dict.fromkeys(COLUMNS, float("nan"))
        state = model.gen.get_state() if model is not None else None
        try:
            for name, step in self.predictors(model).items():
                for k in STEPS:
                    out[f"err{k}_{name}"] = _k_step(
                        step,
                        obs,
                        act,
                        next_obs,
                        ends,
                        sigma,
                        k,
                        self.n_starts if k > 1 else None,
                        seed,
                    )
        finally:
            if state is not None:
                model.gen.set_state(state)  # the run's simulation sees the dropout it would have
        return out

    # ---------------------------------------------------------------- checkpoints
    def state_dict(self) -> dict:
        """Tensors and numbers only (checkpoints load with ``weights_only``)."""
        arrays = {k: torch.from_numpy(getattr(self, k).copy()) for k in ("next_sum", "xtx", "xty")}
        return {"n": self.n, **arrays}

    def load_state_dict(self, state: dict) -> None:
        self.n = int(state["n"])
        for k in ("next_sum", "xtx", "xty"):
            setattr(self, k, np.asarray(state[k], np.float64))


def _k_step(step, obs, act, next_obs, ends, sigma, k, n_starts, seed) -> float:
    """Mean over start points t of RMS_d (ŝ_{t+k} - s_{t+k}) / σ_d, rolling ``step`` along the
    real actions a_t .. a_{t+k-1} inside one segment; every row for k = 1, else up to
    ``n_starts`` starts drawn with a generator of its own."""
    n = len(obs)
    if k == 1:
        starts = np.arange(n)
    else:
        csum = np.concatenate([[0], np.cumsum(ends[:-1])]) if n else np.zeros(1)
        valid = np.array([t for t in range(n - k + 1) if csum[t + k - 1] - csum[t] == 0])
        if valid.size == 0:
            return float("nan")
        gen = np.random.default_rng(seed)
        starts = gen.choice(valid, size=min(n_starts, valid.size), replace=False)
    s = obs[starts]
    for j in range(k):
        s = step(s, act[starts + j])
    err = (np.asarray(s) - next_obs[starts + k - 1]) / sigma
    return float(np.sqrt((err**2).mean(-1)).mean())
