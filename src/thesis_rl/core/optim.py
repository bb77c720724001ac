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
        g = self.grad
        if self.max_grad_norm > 0:  # clip_grad_norm_: scale by max_norm / (norm + 1e-6) if larger
            g.mul_(torch.clamp(self.max_grad_norm / (torch.linalg.vector_norm(g) + 1e-6), max=1.0))
        b1, b2 = self.betas
        self.t += 1
        self.m.lerp_(g, 1 - b1)
        self.v.mul_(b2).addcmul_(g, g, value=1 - b2)
        denom = (self.v.sqrt() / math.sqrt(1 - b2**self.t)).add_(self.eps)
        self.flat.addcdiv_(self.m, denom, value=-self.lr / (1 - b1**self.t))

    def state_dict(self) -> dict:
        return {"m": self.m.clone(), "v": self.v.clone(), "t": self.t}

    def load_state_dict(self, state: dict) -> None:
        self.m.copy_(state["m"]), self.v.copy_(state["v"])
        self.t = int(state["t"])
