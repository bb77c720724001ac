"""Batched arithmetic for K networks stacked along a leading dimension, equal to the K
single-network operations bit for bit.

A population of runs (:class:`thesis_rl.rl.ppo.Population`, :mod:`thesis_rl.rl.model_population`)
keeps each run's parameters in a row of one (K, P) buffer and computes all runs at once. Each
operation here picks, per operand layout, a batched form that gives exactly the looped
single-run operation's bits (:func:`exact`), and falls back to the loop where none does.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import torch


def views(flat: torch.Tensor, shapes: dict[str, torch.Size]) -> dict[str, torch.Tensor]:
    """Named views ``(K, *shape)`` into the rows (K, P) of a flat buffer, in parameter order."""
    out, offset = {}, 0
    for name, shape in shapes.items():
        n = math.prod(shape)
        out[name] = flat[:, offset : offset + n].view(flat.shape[0], *shape)
        offset += n
    return out


CHOICE: dict[tuple, tuple[int, ...]] = {}
"""For each batched operation and operand layout: which batched form of each of its outputs
gives the looped single-run operation's bits (its index), or -1 for none (:func:`exact`)."""

TRIALS = 16


def exact(name: str, forms: tuple[Callable, ...], looped: Callable, *operands: torch.Tensor):
    """The first of the batched ``forms`` that equals ``looped(*operands)`` (K single-run calls,
    stacked) bit for bit, applied to ``operands``; ``looped`` itself where none does.

    PyTorch picks a matrix kernel by shape (a BLAS GEMM, a GEMV for one row or column, its own
    loop for tiny products), and two kernels may sum in different orders. So for each operand
    layout (shapes and strides) each form is first compared with the loop on ``TRIALS``
    random operands of that layout, and the choice is kept. A kernel is a fixed function of the
    layout; two kernels that sum in different orders disagree on most random inputs, so sixteen
    agreements leave a chance of about 2^-16 or less that a mismatch goes unseen (and the tests
    compare whole runs). The trials' operands are fresh tensors, aligned as the allocator
    aligns them, while a run's lie at any offset of its buffers; that a kernel's bits do not
    depend on the alignment is MKL's reproducible mode
    (:func:`thesis_rl.core.seeding.reproducible_blas`, which importing the library sets).
    """
    return exact_many(name, (forms,), lambda *ops: (looped(*ops),), *operands)[0]


def exact_many(
    name: str, form_sets: tuple[tuple[Callable, ...], ...], looped: Callable, *operands
) -> tuple[torch.Tensor, ...]:
    """:func:`exact` for an operation with several outputs (a layer's gradients): ``looped``
    returns all of them, ``form_sets`` holds each output's batched forms, and one set of trials
    (one looped call each) chooses them all."""
    key = (name, *(t.shape for t in operands), *(t.stride() for t in operands))
    choice = CHOICE.get(key)
    if choice is None:
        gen = torch.Generator().manual_seed(len(CHOICE))
        trials = []
        for _ in range(TRIALS):
            trial = []
            for t in operands:
                r = torch.empty_strided(t.shape, t.stride())
                r.copy_(torch.randn(t.shape, generator=gen))
                trial.append(r)
            trials.append((trial, looped(*trial)))
        picks = []
        for j, forms in enumerate(form_sets):
            ok = [
                i for i, f in enumerate(forms) if all(torch.equal(f(*x), y[j]) for x, y in trials)
            ]
            picks.append(ok[0] if ok else -1)
        choice = CHOICE[key] = tuple(picks)
    if min(choice) < 0:
        slow = looped(*operands)
        return tuple(slow[j] if c < 0 else form_sets[j][c](*operands) for j, c in enumerate(choice))
    return tuple(form_sets[j][c](*operands) for j, c in enumerate(choice))


def linear(x, w, b):
    """``addmm(b, x, wᵀ)`` of each run: x (K, B, in), w (K, out, in), b (K, out)."""
    return exact(
        "linear",
        (
            lambda x, w, b: torch.baddbmm(b.unsqueeze(1), x, w.transpose(1, 2)),
            lambda x, w, b: torch.baddbmm(b.unsqueeze(2), w, x.transpose(1, 2)).transpose(1, 2),
        ),
        lambda x, w, b: torch.stack([torch.addmm(b[k], x[k], w[k].t()) for k in range(len(x))]),
        x,
        w,
        b,
    )


def matmul(a, b, transpose_a: bool = False):
    """``a @ b`` (or ``aᵀ @ b``) of each run."""
    if transpose_a:
        return exact(
            "matmul_tn",
            (
                lambda a, b: torch.bmm(a.transpose(1, 2), b),
                lambda a, b: torch.einsum("kbo,kbi->koi", a, b),
            ),
            lambda a, b: torch.stack([torch.mm(a[k].t(), b[k]) for k in range(len(a))]),
            a,
            b,
        )
    return exact(
        "matmul",
        (torch.bmm,),
        lambda a, b: torch.stack([torch.mm(a[k], b[k]) for k in range(len(a))]),
        a,
        b,
    )


def sum_dim(x, dim: int):
    """``x[k].sum(dim)`` of each run (``dim`` of the single run's tensor)."""
    return exact(
        f"sum{dim}",
        (lambda x: torch.sum(x, dim + 1 if dim >= 0 else dim),),
        lambda x: torch.stack([torch.sum(x[k], dim) for k in range(len(x))]),
        x,
    )


def standardise(a):
    """Each run's ``(a - a.mean()) / (a.std() + 1e-8)``: a (K, B)."""
    return exact(
        "standardise",
        (lambda a: (a - a.mean(1, keepdim=True)) / (a.std(1, keepdim=True) + 1e-8),),
        lambda a: torch.stack([(r - r.mean()) / (r.std() + 1e-8) for r in a]),
        a,
    )
