"""K runs' Chapter 3 models fitted together: one batched minibatch step for K
:class:`~thesis_rl.rl.dynamics.EnvModel` s, each run equal to its own
:meth:`~thesis_rl.rl.dynamics.EnvModel.fit` bit for bit.

Dyna-PPO (Algorithm 1 l. 13) fits its transition, reward and termination models on every
epoch's real transitions: about 80 minibatch steps of 128 rows each, for three small networks.
For K runs stacked along a leading dimension (as :class:`thesis_rl.rl.ppo.Population` stacks
PPO's networks) one batched product does K runs' work. That saves the calls' overhead, not
their arithmetic, which at 128 rows is most of a step: at K = 10 the batched fit runs about 1.3
to 1.5 times as fast as ten fits one by one (``benchmarks/bench_population.py``).

Every run keeps what is its own: its data, normalisers, held-out split, generators (so its
minibatch order, latent noise and dropout masks are its separate run's draws) and its
optimiser's moments and step count (:class:`~thesis_rl.core.optim.StackedAdam`). The
arithmetic is shared: the forward pass runs on the stacked parameters, each matrix product and
its gradients through :func:`thesis_rl.core.stacked.exact`, each loss reduced per run on its own
slice, so each run's gradients are its own fit's. Runs whose data differ in size are masked:
at each minibatch index the runs whose minibatch has the same size step together, and a run
that has run out of minibatches, or stopped early, takes no step.

:class:`FitRequest` is how a hook asks for a fit (:meth:`thesis_rl.rl.dyna_ppo.DynaHook.steps`):
alone it is served by the model's own fit, in a population by :meth:`FitRequest.serve_together`.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Any

import numpy as np
import torch
from torch.nn import functional as F

from thesis_rl.core.optim import StackedAdam
from thesis_rl.core.stacked import exact_many, linear, views
from thesis_rl.rl.dynamics import EnvModel, FitData


# ============================================================================ a linear layer
def _single_grads(x, w, b, g):
    """Autograd's gradients of ``F.linear`` for each run's slice: (dx, dw, db), stacked."""
    out = []
    with torch.enable_grad():  # called inside a backward pass, where grad mode is off
        for k in range(len(x)):
            xk, wk, bk = (t[k].detach().requires_grad_(True) for t in (x, w, b))
            out.append(torch.autograd.grad(F.linear(xk, wk, bk), (xk, wk, bk), g[k]))
    return [torch.stack(c) for c in zip(*out)]


_GRAD_FORMS = (
    (lambda g, x, w, b: torch.bmm(g, w),),  # dx
    (  # dw
        lambda g, x, w, b: torch.bmm(g.transpose(1, 2), x),
        lambda g, x, w, b: torch.bmm(x.transpose(1, 2), g).transpose(1, 2),
        lambda g, x, w, b: torch.einsum("kbo,kbi->koi", g, x),
    ),
    (lambda g, x, w, b: g.sum(1),),  # db
)


def _grads(g, x, w, b, need_dx: bool = True):
    """(dx, dw, db) of each run's ``F.linear``: batched forms chosen against autograd of the
    single run's layer (:func:`thesis_rl.core.stacked.exact_many`). With ``need_dx`` false (a
    first layer, whose input needs no gradient) dx is not computed and comes back as None."""
    skip = 0 if need_dx else 1
    out = exact_many(
        "linear_grads" if need_dx else "linear_grads_wb",
        _GRAD_FORMS[skip:],
        lambda g, x, w, b: _single_grads(x, w, b, g)[skip:],
        g,
        x,
        w,
        b,
    )
    return out if need_dx else (None, *out)


class _Linear(torch.autograd.Function):
    """``F.linear`` of each run, x (K, B, in), w (K, out, in), b (K, out), whose forward and
    gradients are the single run's bits (:func:`thesis_rl.core.stacked.exact` against autograd
    of one run's layer)."""

    @staticmethod
    def forward(ctx, x, w, b):
        ctx.save_for_backward(x, w, b)
        return linear(x, w, b)

    @staticmethod
    def backward(ctx, g):
        x, w, b = ctx.saved_tensors
        return _grads(g.contiguous(), x, w, b, need_dx=ctx.needs_input_grad[0])


def _mlp(p: dict, net: str, x: torch.Tensor, layers: int) -> torch.Tensor:
    """:func:`thesis_rl.rl.dynamics.relu_mlp` of each run."""
    for i in range(layers):
        x = _Linear.apply(x, p[f"{net}.{2 * i}.weight"], p[f"{net}.{2 * i}.bias"])
        if i < layers - 1:
            x = F.relu(x)
    return x


# ============================================================================ the fit
class ModelPopulation:
    """K :class:`~thesis_rl.rl.dynamics.EnvModel` s of one configuration (MC-dropout, one
    transition model each), their three models' parameters the rows of one
    :class:`~thesis_rl.core.optim.StackedAdam`. Each model keeps
    working on its own (its parameters are views of its row)."""

    def __init__(self, models: Sequence[EnvModel]):
        self.models = list(models)
        first = self.models[0]
        for m in self.models:
            if len(m.transitions) != 1:
                raise ValueError("models are fitted together only with one transition model")
            if (m.cfg, m.obs_dim, m.act_dim) != (first.cfg, first.obs_dim, first.act_dim):
                raise ValueError("models are fitted together only with one config and shape")
        self.opt = StackedAdam([m.opt for m in self.models])
        self.shapes = self.shapes_of(first)

    @staticmethod
    def shapes_of(model: EnvModel) -> dict[str, torch.Size]:
        """The named shapes of a model's three networks, in its optimiser's buffer order
        (``t.``: transition, ``r.``: reward, ``d.``: termination)."""
        return {
            f"{prefix}.{n}": q.shape
            for prefix, net in (
                ("t", model.transitions[0]),
                ("r", model.reward),
                ("d", model.termination),
            )
            for n, q in net.named_parameters()
        }

    def fit(self, data: Sequence[tuple[np.ndarray, ...]]) -> list[dict[str, float]]:
        """:meth:`~thesis_rl.rl.dynamics.EnvModel.fit` of each model on its own ``(obs, act,
        rewards, next_obs, terminated)``, in one batched loop."""
        models, cfg = self.models, self.models[0].cfg
        fits = [m.fit_data(*d) for m, d in zip(models, data)]
        losses: list[list[float]] = [[] for _ in models]
        best = [float("inf")] * len(models)
        going = list(range(len(models)))
        for _ in range(cfg.fit_passes):
            perms = {
                k: fits[k].rows[torch.randperm(len(fits[k].rows), generator=models[k].gen)]
                for k in going
            }
            for j in range(max(fits[k].steps_per_pass for k in going)):
                groups: dict[int, list[int]] = {}
                for k in going:
                    lo = j * fits[k].mb
                    size = len(perms[k][lo : lo + fits[k].mb])
                    if j < fits[k].steps_per_pass and size:
                        groups.setdefault(size, []).append(k)
                for ks in groups.values():
                    idx = [perms[k][j * fits[k].mb : (j + 1) * fits[k].mb] for k in ks]
                    for k, v in zip(ks, self._step(ks, [fits[k] for k in ks], idx)):
                        losses[k].append(v)
            for k in list(going):
                if fits[k].held is not None:
                    val = models[k].held_out_loss(fits[k])
                    if val >= best[k]:
                        going.remove(k)
                    else:
                        best[k] = val
            if not going:
                break
        return [m.fitted_after(d, lo, b) for m, d, lo, b in zip(models, fits, losses, best)]

    def _step(self, ks: list[int], fits: list[FitData], idx: list[torch.Tensor]) -> list[float]:
        """One minibatch step of the models ``ks`` (their minibatches of one size); their
        losses."""
        models = [self.models[k] for k in ks]
        cfg, every = models[0].cfg, ks == list(range(len(self.models)))
        noise, masks = [], []
        for m, i in zip(models, idx):  # each run's draws, in its own fit's order
            net = m.transitions[0]
            noise.append(torch.randn((len(i), m.obs_dim), generator=m.gen))
            masks.append(net.masks(len(i), m.gen))
        stack = lambda name, t: torch.stack([getattr(f, name)[i] for f, i in zip(fits, t)])  # noqa: E731
        x, y, xr = stack("x", idx), stack("y", idx), stack("xr", idx)
        r, done = stack("r", idx), stack("done", idx)
        flat = self.opt.flat if every else self.opt.flat[ks]
        p = {n: v.detach().requires_grad_(True) for n, v in views(flat, self.shapes).items()}
        h = F.relu(_Linear.apply(x, p["t.enc.weight"], p["t.enc.bias"]))
        mu = _Linear.apply(h, p["t.enc_mu.weight"], p["t.enc_mu.bias"])
        ls = _Linear.apply(h, p["t.enc_log_sigma.weight"], p["t.enc_log_sigma.bias"])
        ls = ls.clamp(-8.0, 4.0)
        z = mu + ls.exp() * torch.stack(noise)
        h = F.relu(_Linear.apply(z, p["t.dec1.weight"], p["t.dec1.bias"]))
        if masks[0] is not None:
            h = h * torch.stack([m[0] for m in masks])
        h = F.relu(_Linear.apply(h, p["t.dec2.weight"], p["t.dec2.bias"]))
        if masks[0] is not None:
            h = h * torch.stack([m[1] for m in masks])
        pred = _Linear.apply(h, p["t.dec_out.weight"], p["t.dec_out.bias"])
        inner = mu.square() + (2 * ls).exp() - 1.0 - 2 * ls
        err = (pred - y).square()
        reward = _mlp(p, "r", xr, 4)
        term = _mlp(p, "d", xr, 2)
        out = []
        for q in range(len(ks)):  # each run's loss on its own slice, as EnvModel.loss sums it
            kl = 0.5 * inner[q].sum(-1)
            loss = 0 + (err[q].sum(-1).mean() + cfg.kl_weight * kl.mean())
            loss = loss + F.mse_loss(reward[q], r[q])
            out.append(loss + F.binary_cross_entropy_with_logits(term[q], done[q]))
        grads = torch.autograd.grad(out, list(p.values()), [torch.ones(())] * len(out))
        grad = self.opt.grad if every else torch.empty(len(ks), self.opt.flat.shape[1])
        for view, g in zip(views(grad, self.shapes).values(), grads):
            view.copy_(g)
        if every:
            self.opt.step()
        else:
            self.opt.step(ks, flat, grad)
        return [float(v.detach()) for v in out]


# ============================================================================ a hook's request
class FitRequest:
    """A hook's request to fit ``model`` on ``data`` (the arguments of
    :meth:`~thesis_rl.rl.dynamics.EnvModel.fit`): :meth:`serve` alone, :meth:`serve_together`
    for several runs at once. ``seconds`` is the wall time of the fit that served it (a
    population's shared fit: the whole fit's)."""

    def __init__(self, model: EnvModel, data: tuple[np.ndarray, ...]):
        self.model, self.data, self.seconds = model, data, 0.0

    def serve(self) -> dict[str, float]:
        """The model's own fit."""
        t0 = time.perf_counter()
        out = self.model.fit(*self.data)
        self.seconds = time.perf_counter() - t0
        return out

    @staticmethod
    def serve_together(requests: Sequence[FitRequest]) -> list[dict[str, Any]]:
        """Each request's fit, the models that can share one batched fit together
        (:class:`ModelPopulation`), any other on its own."""
        out: list[Any] = [None] * len(requests)
        groups: dict[tuple, list[int]] = {}
        for i, q in enumerate(requests):
            m = q.model
            if len(m.transitions) == 1:
                groups.setdefault((m.cfg, m.obs_dim, m.act_dim), []).append(i)
            else:
                out[i] = q.serve()
        for ix in groups.values():
            if len(ix) == 1:
                out[ix[0]] = requests[ix[0]].serve()
                continue
            t0 = time.perf_counter()
            fits = _population([requests[i].model for i in ix]).fit([requests[i].data for i in ix])
            seconds = time.perf_counter() - t0
            for i, f in zip(ix, fits):
                out[i], requests[i].seconds = f, seconds
        return out


def _population(models: list[EnvModel]) -> ModelPopulation:
    """The :class:`ModelPopulation` of these models, built once: building one moves every
    model's buffers into its stack. Each model holds its population (``_fit_population``), so
    it lives as long as they do, and no longer."""
    pop = getattr(models[0], "_fit_population", None)
    same = (
        pop is not None
        and pop.models == models  # the same models (EnvModel compares by identity)
        # no other population has taken a model's buffers since
        and all(m.opt.flat.data_ptr() == pop.opt.flat[i].data_ptr() for i, m in enumerate(models))
    )
    if not same:
        pop = ModelPopulation(models)
        for m in models:
            m._fit_population = pop
    return pop
