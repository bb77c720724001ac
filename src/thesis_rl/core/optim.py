"""Adam on one flat parameter buffer (:class:`FlatAdam`), shared by PPO and the Chapter 3 models."""

from __future__ import annotations

import math

import torch


class FlatAdam:
    """Adam (Kingma & Ba 2015) with global-norm gradient clipping on one flat parameter buffer.

    The parameters' ``.data`` and ``.grad`` are re-pointed to views of two flat tensors, so
    autograd accumulates straight into the flat gradient and zeroing, clipping and the Adam
    update are a few whole-buffer operations. Numerically it is ``torch.optim.Adam`` plus
    ``clip_grad_norm_`` (tested); it exists because with minibatch 16 the per-tensor loops of
    those two dominated the update step.
    """

    def __init__(
        self,
        params,
        lr: float,
        eps: float,
        betas: tuple[float, float] = (0.9, 0.999),
        max_grad_norm: float = 0.0,
    ):
        self.params = [p for p in params if p.requires_grad]
        sizes = [p.numel() for p in self.params]
        self.flat = torch.cat([p.detach().reshape(-1) for p in self.params])
        self.grad = torch.zeros_like(self.flat)
        offset = 0
        for p, n in zip(self.params, sizes):
            p.data = self.flat[offset : offset + n].view_as(p)
            p.grad = self.grad[offset : offset + n].view_as(p)
            offset += n
        self.lr, self.eps, self.betas, self.max_grad_norm = lr, eps, betas, max_grad_norm
        self.m, self.v, self.t = torch.zeros_like(self.flat), torch.zeros_like(self.flat), 0

    def zero_grad(self) -> None:
        self.grad.zero_()  # for autograd use; ppo_step overwrites every gradient instead

    @torch.no_grad()
    def step(self) -> None:
        self.t += 1
        adam_step(self.flat, self.grad, self.m, self.v, self.t, self)

    def repoint(self, flat: torch.Tensor, grad: torch.Tensor, m: torch.Tensor, v: torch.Tensor):
        """Move the buffers to ``flat``, ``grad``, ``m``, ``v`` (rows of a stack, for example),
        copying their values there and re-pointing every parameter's ``.data`` and ``.grad``."""
        for new, old in ((flat, self.flat), (grad, self.grad), (m, self.m), (v, self.v)):
            new.copy_(old)
        self.flat, self.grad, self.m, self.v = flat, grad, m, v
        offset = 0
        for p in self.params:
            n = p.numel()
            p.data = flat[offset : offset + n].view_as(p)
            p.grad = grad[offset : offset + n].view_as(p)
            offset += n

    def state_dict(self) -> dict:
        return {"m": self.m.clone(), "v": self.v.clone(), "t": self.t}

    def load_state_dict(self, state: dict) -> None:
        self.m.copy_(state["m"]), self.v.copy_(state["v"])
        self.t = int(state["t"])


@torch.no_grad()
def adam_step(flat, grad, m, v, t: int, hp: FlatAdam) -> None:
    """One Adam step at step count ``t`` with ``hp``'s hyperparameters, in place.

    The buffers are one run's (shape (P,)) or rows of several runs (shape (K, P)); each row's
    gradient is clipped by its own norm. The arithmetic is the same either way, element by
    element, so a row of a stack takes exactly the step its own :class:`FlatAdam` would.
    """
    g = grad
    if hp.max_grad_norm > 0:  # clip_grad_norm_: scale by max_norm / (norm + 1e-6) if larger
        norm = torch.linalg.vector_norm(g, dim=-1, keepdim=True) if g.ndim > 1 else None
        norm = torch.linalg.vector_norm(g) if norm is None else norm  # a row's norm is the same
        g.mul_(torch.clamp(hp.max_grad_norm / (norm + 1e-6), max=1.0))
    b1, b2 = hp.betas
    m.lerp_(g, 1 - b1)
    v.mul_(b2).addcmul_(g, g, value=1 - b2)
    denom = (v.sqrt() / math.sqrt(1 - b2**t)).add_(hp.eps)
    flat.addcdiv_(m, denom, value=-hp.lr / (1 - b1**t))


class StackedAdam:
    """K :class:`FlatAdam` s of the same shape whose buffers are the rows of one (K, P) stack.

    Each optimiser (and the parameters it owns) keeps working on its own, through views of its
    row; :meth:`step` steps any subset of rows at once. Rows with the same step count take one
    whole-stack step (:func:`adam_step`); a row left out keeps its parameters, moments and step
    count, as a run that takes no step would.
    """

    def __init__(self, opts):
        self.opts = list(opts)
        first = self.opts[0]
        for o in self.opts[1:]:
            if o.flat.shape != first.flat.shape or (o.lr, o.eps, o.betas, o.max_grad_norm) != (
                first.lr,
                first.eps,
                first.betas,
                first.max_grad_norm,
            ):
                raise ValueError("StackedAdam needs optimisers of one shape and one setting")
        k, p = len(self.opts), first.flat.numel()
        self.flat, self.grad = torch.empty(k, p), torch.zeros(k, p)
        self.m, self.v = torch.zeros(k, p), torch.zeros(k, p)
        for i, o in enumerate(self.opts):
            o.repoint(self.flat[i], self.grad[i], self.m[i], self.v[i])

    def __len__(self) -> int:
        return len(self.opts)

    @torch.no_grad()
    def step(self, rows=None, flat=None, grad=None) -> None:
        """An Adam step for ``rows`` (default: all). ``flat`` and ``grad``, if given, are the
        gathered rows' parameters and gradients (shape (len(rows), P)); the new parameters are
        written back to the stack and to ``flat``."""
        rows = list(range(len(self.opts))) if rows is None else list(rows)
        every = rows == list(range(len(self.opts))) and flat is None
        src_flat, src_grad = (self.flat, self.grad) if flat is None else (flat, grad)
        by_t: dict[int, list[int]] = {}
        for j, r in enumerate(rows):
            by_t.setdefault(self.opts[r].t, []).append(j)
        for t, js in by_t.items():
            if every and len(js) == len(rows):
                adam_step(self.flat, self.grad, self.m, self.v, t + 1, self.opts[0])
            else:
                ix = torch.tensor([rows[j] for j in js])
                px = ix if flat is None else torch.tensor(js)
                f, g, m, v = src_flat[px], src_grad[px], self.m[ix], self.v[ix]
                adam_step(f, g, m, v, t + 1, self.opts[0])
                self.flat[ix], self.m[ix], self.v[ix] = f, m, v
                if flat is not None:
                    flat[px] = f
            for j in js:
                self.opts[rows[j]].t = t + 1


def gradient_share(total: list[torch.Tensor], part: list[torch.Tensor] | None) -> float:
    """How much of a gradient ``total`` (one tensor per parameter) does not come from the term
    whose gradient is ``part``: ``|total - part| / (|total - part| + |part|)``, L2 norms over
    all the parameters as one vector. 1 where there is no such term (``part`` None), 0 for a zero
    gradient. Chapter 4 reads it as the share of a VAE/GAN decoder's gradient that comes through
    the discriminator rather than the pixel term."""

    def norm(grads) -> float:
        return float(torch.sqrt(sum(g.double().pow(2).sum() for g in grads)))

    rest = norm(total if part is None else [g - p for g, p in zip(total, part)])
    own = 0.0 if part is None else norm(part)
    return rest / (rest + own) if rest + own else 0.0
