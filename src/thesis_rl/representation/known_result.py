"""The known result that the dSprites chapter reproduces before it judges the thesis (§4.4):
under Locatello et al.'s (2019) recipe a beta-VAE's MIG lies above a VAE's, and at least 0.1.

:func:`mig_trace` scores a model's MIG as it trains (the ``evaluate`` hook of
:func:`thesis_rl.representation.generative.train`), so a run records MIG against steps;
:func:`known_result_check` is the sanity check on the final scores of several training seeds."""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence

import numpy as np

from thesis_rl.representation.disentanglement import mig
from thesis_rl.representation.generative.model import Model, encode

MIG_FLOOR = 0.1
"""The MIG a beta-VAE must reach for the known result to count as recovered (Locatello et al.
2019, Fig. 7: the beta-VAE's median MIG on dSprites lies above 0.1 for beta >= 4, the VAE's
near 0.05)."""


def mig_trace(
    dataset, samples: int = 10_000, bins: int = 20, seed: int = 2019
) -> Callable[[Model], dict[str, float]]:
    """An ``evaluate`` hook: the MIG of a model's mean codes (and its gap per factor, as
    ``mig_<factor>``) on ``samples`` images of uniformly drawn factors, drawn once here by a
    generator of their own (``seed``), so every evaluation of every model scores the same images
    and the training's generators are left alone."""
    if samples < 2 or bins < 2:
        raise ValueError(f"samples and bins must be >= 2, got {samples} and {bins}")
    factors = dataset.sample_factors(samples, np.random.default_rng(seed))
    images = dataset.images(factors).astype(np.uint8)  # binary pixels: a quarter of float32
    names = getattr(dataset, "factor_names", tuple(f"f{k}" for k in range(factors.shape[1])))

    def score(model: Model) -> dict[str, float]:
        value, gaps = mig(encode(model.encoder, images), factors, bins)
        return {"mig": value, **{f"mig_{n}": float(g) for n, g in zip(names, gaps)}}

    score.config = {"samples": samples, "bins": bins, "seed": seed}  # type: ignore[attr-defined]
    return score


def known_result_check(
    final_mig: Mapping[str, Sequence[float]],
    beta_vae: str = "beta16",
    vae: str = "vae",
    floor: float = MIG_FLOOR,
) -> dict:
    """Is the known result recovered? ``final_mig`` maps a model to its final MIG over training
    seeds. Passes when the beta-VAE's mean MIG is at least ``floor`` and its Student-t interval
    of the difference to the VAE's (Welch, 95 %) lies above 0; ``reason`` says which part fails,
    or that a model has too few seeds to judge (fewer than 2 each)."""
    from thesis_rl.core.stats import ci_diff

    b = np.asarray(final_mig.get(beta_vae, ()), float)
    v = np.asarray(final_mig.get(vae, ()), float)
    out: dict = {"beta_vae": beta_vae, "vae": vae, "floor": floor, "n": [len(b), len(v)]}
    if len(b) == 0:
        return {**out, "passed": False, "reason": f"no {beta_vae} run has finished"}
    out["beta_vae_mean"] = float(b.mean())
    if b.mean() < floor:
        return {**out, "passed": False, "reason": f"{beta_vae} MIG {b.mean():.3f} < {floor}"}
    if len(b) < 2 or len(v) < 2:
        return {**out, "passed": False, "reason": "fewer than 2 training seeds of a model"}
    diff = ci_diff(b, v)
    out["difference"] = {
        "value": diff.value,
        "low": diff.low,
        "high": diff.high,
        "kind": diff.method,
    }
    passed = diff.low > 0
    reason = "passed" if passed else f"{beta_vae} - {vae} interval reaches 0"
    return {**out, "passed": bool(passed), "reason": reason}
