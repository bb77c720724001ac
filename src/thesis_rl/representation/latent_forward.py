"""A recurrent forward model in latent space, (z_t, a_t) -> z_{t+1} (thesis §5.2, Fig. 5.5).

§5.2 describes a preliminary forward prediction model: a recurrent network that reads a
sequence of latent vectors z_t, ..., z_{t+n} and predicts z_{t+n+1}; Fig. 5.5 judges it by
eye, decoding predicted and encoded codes side by side. We make the model explicit and give
it numbers:

- :class:`ForwardModel` -- a GRU over (z_t, a_t) whose head predicts the change
  z_{t+1} - z_t (ours: the thesis names an RNN and no more; feeding the action is ours too,
  since the next frame depends on it, ``use_actions=False`` drops it);
- :func:`train_forward_model` -- teacher-forced training on windows of rollout sequences;
- :func:`prediction_errors` -- one-step and k-step open-loop errors on held-out sequences,
  beside the *copy-last* baseline z_{t+k} = z_t, which any useful model must beat;
- :func:`prediction_strip` -- the three rows of Fig. 5.5 (true next frames, decoded predictions,
  decoded true codes).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import torch
from torch import nn

from thesis_rl.core.validation import check_field_types


@dataclass(frozen=True)
class ForwardModelConfig:
    """Training settings of the latent forward model (ours throughout: §5.2 gives none)."""

    hidden_size: int = 128
    """GRU hidden units (ours)"""
    seq_len: int = 16
    """transitions per training window (ours)"""
    minibatch_size: int = 32
    """windows per update (ours)"""
    learning_rate: float = 1e-3
    """Adam learning rate (ours)"""
    total_steps: int = 2000
    """parameter updates (ours)"""
    use_actions: bool = True
    """feed a_t with z_t (ours; §5.2's model reads only the codes)"""

    def __post_init__(self) -> None:
        check_field_types(self)
        for name in ("hidden_size", "seq_len", "minibatch_size", "total_steps"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")
        if not self.learning_rate > 0:
            raise ValueError(f"learning_rate must be > 0, got {self.learning_rate}")


class ForwardModel(nn.Module):
    """GRU over [z_t, a_t] (B, L, d + d_a) -> predicted z_{t+1} = z_t + head(h_t), (B, L, d)."""

    def __init__(
        self, latent_dim: int, action_dim: int, hidden_size: int = 128, use_actions: bool = True
    ):
        super().__init__()
        self.latent_dim, self.action_dim, self.use_actions = latent_dim, action_dim, use_actions
        self.gru = nn.GRU(
            latent_dim + (action_dim if use_actions else 0), hidden_size, batch_first=True
        )
        self.head = nn.Linear(hidden_size, latent_dim)

    def forward(self, z: torch.Tensor, a: torch.Tensor, h: torch.Tensor | None = None):
        """``z`` (B, L, d), ``a`` (B, L, d_a) -> (predictions of z_{t+1} (B, L, d), last hidden
        state)."""
        x = torch.cat([z, a], -1) if self.use_actions else z
        out, h = self.gru(x, h)  # (B, L, H)
        return z + self.head(out), h


def _check_sequences(codes: Sequence[np.ndarray], actions: Sequence[np.ndarray]) -> None:
    if len(codes) == 0 or len(codes) != len(actions):
        raise ValueError(
            f"need one action sequence per code sequence, got {len(codes)} and {len(actions)}"
        )
    d, da = np.asarray(codes[0]).shape[-1], np.asarray(actions[0]).shape[-1]
    for i, (z, a) in enumerate(zip(codes, actions)):
        z, a = np.asarray(z), np.asarray(a)
        if (
            z.ndim != 2
            or a.ndim != 2
            or z.shape[1] != d
            or a.shape[1] != da
            or len(z) != len(a) + 1
        ):
            raise ValueError(
                f"sequence {i}: codes must be (T+1, {d}) and actions (T, {da}), "
                f"got {z.shape}, {a.shape}"
            )


def _windows(codes, actions, length: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """All windows of ``length`` transitions: z (W, L, d), a (W, L, d_a), targets z_{t+1}
    (W, L, d)."""
    zs, as_, ys = [], [], []
    for z, a in zip(codes, actions):
        z, a = np.asarray(z, np.float32), np.asarray(a, np.float32)
        for s in range(0, len(a) - length + 1):
            zs.append(z[s : s + length])
            as_.append(a[s : s + length])
            ys.append(z[s + 1 : s + length + 1])
    if not zs:
        raise ValueError(f"no sequence has {length} transitions; use a shorter seq_len")
    return np.stack(zs), np.stack(as_), np.stack(ys)


def train_forward_model(
    codes: Sequence[np.ndarray],
    actions: Sequence[np.ndarray],
    cfg: ForwardModelConfig = ForwardModelConfig(),
    seed: int = 0,
) -> tuple[ForwardModel, dict[str, list[float]]]:
    """Fit :class:`ForwardModel` to rollouts: ``codes[i]`` (T_i+1, d), ``actions[i]`` (T_i, d_a).

    Teacher forcing on random windows of ``cfg.seq_len`` transitions, mean squared error of the
    predicted z_{t+1}. Returns the model (eval mode) and its loss history (every 50 steps).
    Deterministic given ``seed`` (a private torch generator; the global RNG is untouched).
    """
    _check_sequences(codes, actions)
    z, a, y = (torch.from_numpy(x) for x in _windows(codes, actions, cfg.seq_len))
    g = torch.Generator().manual_seed(int(seed))
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(int(seed))
        model = ForwardModel(z.shape[-1], a.shape[-1], cfg.hidden_size, cfg.use_actions)
    opt = torch.optim.Adam(model.parameters(), lr=cfg.learning_rate)
    history: dict[str, list[float]] = {"step": [], "loss": []}
    model.train()
    for step in range(cfg.total_steps):
        i = torch.randint(0, len(z), (cfg.minibatch_size,), generator=g)
        pred, _ = model(z[i], a[i])
        loss = (pred - y[i]).square().mean()
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        if step % 50 == 0 or step == cfg.total_steps - 1:
            history["step"].append(float(step))
            history["loss"].append(loss.item())
    return model.eval(), history


@torch.no_grad()
def rollout_open_loop(
    model: ForwardModel, z_context: np.ndarray, a_context: np.ndarray, a_future: np.ndarray
) -> np.ndarray:
    """Predict k codes ahead open loop: read the true codes of a context, then feed back
    predictions.

    ``z_context`` (B, c, d) and ``a_context`` (B, c - 1, d_a) are z_{t-c+1..t} and the actions
    between them; ``a_future`` (B, k, d_a) are a_t .. a_{t+k-1}. Returns predicted z_{t+1..t+k}
    (B, k, d). Without the leading B (one sequence), returns (k, d).
    """
    zc, ac, af = (
        torch.as_tensor(np.asarray(x, np.float32)) for x in (z_context, a_context, a_future)
    )
    single = zc.ndim == 2
    if single:
        zc, ac, af = zc[None], ac[None], af[None]
    if ac.shape[1] != zc.shape[1] - 1 or af.shape[0] != zc.shape[0]:
        raise ValueError(
            f"context codes {tuple(zc.shape)} need {zc.shape[1] - 1} context actions "
            f"and one future action sequence each; got {tuple(ac.shape)}, {tuple(af.shape)}"
        )
    h = None
    if zc.shape[1] > 1:
        _, h = model(zc[:, :-1], ac, h)  # warm the hidden state on the context's transitions
    z, out = zc[:, -1:], []
    for j in range(af.shape[1]):
        z, h = model(z, af[:, j : j + 1], h)  # (B, 1, d)
        out.append(z[:, 0])
    pred = torch.stack(out, 1).numpy()  # (B, k, d)
    return pred[0] if single else pred


@torch.no_grad()
def prediction_errors(
    model: ForwardModel,
    codes: Sequence[np.ndarray],
    actions: Sequence[np.ndarray],
    *,
    horizons: Sequence[int] = (1, 5, 10),
    context: int = 8,
) -> dict[str, float]:
    """Mean squared errors per code dimension of the model and of copy-last, on sequences not
    trained on.

    For each sequence and each start t with ``context`` true codes up to it (z_{t-context+1..t}) and
    ``max(horizons)`` steps after it, the model predicts z_{t+1..t+k} open loop
    (:func:`rollout_open_loop`) with the true actions; the error at horizon k is that of z_{t+k}
    (k = 1 is the one-step error). Copy-last predicts z_{t+k} = z_t. Keys: ``model_k<k>``,
    ``copy_k<k>``, ``ratio_k<k>`` (model / copy; below 1: the model predicts better than copying),
    ``n_k<k>`` (predictions scored).
    """
    _check_sequences(codes, actions)
    horizons = tuple(int(k) for k in horizons)
    kmax = max(horizons)
    if min(horizons) < 1 or context < 1:
        raise ValueError(f"horizons and context must be >= 1, got {horizons}, {context}")
    err = {k: [] for k in horizons}
    base = {k: [] for k in horizons}
    for z, a in zip(codes, actions):
        z, a = np.asarray(z, np.float32), np.asarray(a, np.float32)
        starts = np.arange(context - 1, len(a) - kmax + 1)  # t
        if not len(starts):
            continue
        zc = np.stack([z[t - context + 1 : t + 1] for t in starts])  # (B, c, d)
        ac = np.stack([a[t - context + 1 : t] for t in starts])  # (B, c-1, d_a)
        af = np.stack([a[t : t + kmax] for t in starts])  # (B, kmax, d_a)
        pred = rollout_open_loop(model, zc, ac, af)  # (B, kmax, d)
        for k in horizons:
            truth = z[starts + k]  # (B, d)
            err[k].append(np.mean((pred[:, k - 1] - truth) ** 2, axis=1))
            base[k].append(np.mean((z[starts] - truth) ** 2, axis=1))
    if not err[horizons[0]]:
        raise ValueError(f"no sequence is long enough for context {context} and horizon {kmax}")
    out: dict[str, float] = {}
    for k in horizons:
        e, c = np.concatenate(err[k]), np.concatenate(base[k])
        m, cm = float(e.mean()), float(c.mean())
        out.update(
            {
                f"model_k{k}": m,
                f"copy_k{k}": cm,
                f"ratio_k{k}": m / cm if cm > 0 else float("nan"),
                f"n_k{k}": float(len(e)),
            }
        )
    return out


def prediction_strip(
    model: ForwardModel,
    decoder,
    codes: np.ndarray,
    actions: np.ndarray,
    frames: np.ndarray,
    t: int,
    k: int = 8,
    context: int = 8,
) -> dict[str, np.ndarray]:
    """The three rows of Fig. 5.5 for one rollout, from step ``t``: (k, S, S, 3) uint8 images each.

    ``truth``: the frames of z_{t+1..t+k}; ``predicted``: the decoder's images of the model's
    open-loop predictions of those codes (:func:`rollout_open_loop`, ``context`` true codes up to
    z_t); ``encoded``: the decoder's images of the true codes. ``codes`` (T+1, d), ``actions``
    (T, d_a), ``frames`` (T+1, S, S, 3) of one rollout; ``decoder`` a
    :class:`thesis_rl.representation.generative.Decoder`.
    """
    from thesis_rl.representation.generative import decode

    codes, actions, frames = (
        np.asarray(codes, np.float32),
        np.asarray(actions, np.float32),
        np.asarray(frames),
    )
    _check_sequences([codes], [actions])
    if len(frames) != len(codes):
        raise ValueError(
            f"need one frame per code, got {len(frames)} frames and {len(codes)} codes"
        )
    if not (context - 1 <= t and t + k <= len(actions)):
        raise ValueError(
            f"t={t} needs {context} codes before it and {k} actions after it; the rollout has "
            f"{len(actions)} decisions"
        )
    pred = rollout_open_loop(
        model, codes[t - context + 1 : t + 1], actions[t - context + 1 : t], actions[t : t + k]
    )

    def images(z: np.ndarray) -> np.ndarray:
        x = decode(decoder, z)  # (k, C, 64, 64) in [0, 1]
        return np.clip(np.rint(x.transpose(0, 2, 3, 1) * 255), 0, 255).astype(np.uint8)

    return {
        "truth": frames[t + 1 : t + k + 1],
        "predicted": images(pred),
        "encoded": images(codes[t + 1 : t + k + 1]),
    }
