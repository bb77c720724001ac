"""dSprites and VAE throughput on this machine.

1. Sampling: generated dSprites images per second (``DSprites.sample``, vectorised over a
   batch of 1,000), against the same renderer called one image at a time (the ratio is
   what vectorisation buys).
2. Training: VAE and VAE/GAN images per second (minibatch 100, Table 4.1; 64 x 64 binary
   images rendered on the fly), with one torch thread and with two (both cores), for the
   library's training step and for the *reference* step kept below: the step as first
   written (contiguous NCHW activations; the VAE/GAN runs the decoder twice and the
   discriminator six times per update and takes three backward passes; all in float32). The
   ratios new / reference are what the rewrite (channels-last, one pass per network,
   bfloat16 autocast) buys; the library's step in float32 shows the share of bfloat16.
   CPU seconds per image are recorded too: on a shared machine they move less than wall time.

Each figure is the median of interleaved repeats. The summary goes to
``benchmarks/results/dsprites.json`` and is printed. The machine is shared: say under which
load the numbers were taken (the load average is recorded).

    python benchmarks/bench_dsprites.py [--quick]
"""

from __future__ import annotations

import json
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np
import torch

ROOT = Path(__file__).resolve().parents[1]
# runs as a plain script (no install needed): thesis_rl is imported from src/, put on the path
# first, so the imports below follow code (hence their noqa for E402)
sys.path.insert(0, str(ROOT / "src"))

from thesis_rl.core.results import atomic_write_text, package_versions  # noqa: E402
from thesis_rl.representation.data import DSprites  # noqa: E402
from thesis_rl.representation.data.dsprites import render  # noqa: E402
from thesis_rl.representation.generative import (  # noqa: E402
    GenerativeConfig,
    Model,
    build,
    discriminator_loss,
    feature_matching_loss,
    kl_divergence,
    reconstruction_loss,
    reparameterise,
    vae_step,
    vaegan_step,
)


def sampling(n: int, rng: np.random.Generator, one_by_one: bool) -> float:
    data = DSprites()
    f = data.sample_factors(n, rng)
    t0 = time.perf_counter()
    if one_by_one:
        for row in f:
            render(row[None])
    else:
        data.images(f)
    return n / (time.perf_counter() - t0)


# ----------------------------------------------------------------------------- the reference steps
def reference_vae_step(m: Model, x: torch.Tensor) -> dict[str, float]:
    """The beta-VAE update as first written (same math as ``vae_step``)."""
    mu, logvar = m.encoder(x)
    logits = m.decoder(reparameterise(mu, logvar))
    rec, kl = (
        reconstruction_loss(logits, x, m.cfg.likelihood).mean(),
        kl_divergence(mu, logvar).mean(),
    )
    loss = rec + m.cfg.beta * kl
    for opt in m.optimisers.values():
        opt.zero_grad(set_to_none=True)
    loss.backward()
    for opt in m.optimisers.values():
        opt.step()
    return {"loss": loss.item()}


def reference_vaegan_step(m: Model, x: torch.Tensor) -> dict[str, float]:
    """The VAE/GAN update as first written: separate passes per batch, three backward passes."""
    cfg, dis = m.cfg, m.discriminator
    mu, logvar = m.encoder(x)
    kl = kl_divergence(mu, logvar).mean()
    logits_rec = m.decoder(reparameterise(mu, logvar))
    logits_gen = m.decoder(torch.randn_like(mu))
    x_rec, x_gen = torch.sigmoid(logits_rec), torch.sigmoid(logits_gen)
    d_real, _ = dis(x)
    d_loss = discriminator_loss(d_real, [dis(x_rec.detach())[0], dis(x_gen.detach())[0]])
    m.optimisers["discriminator"].zero_grad(set_to_none=True)
    d_loss.backward()
    with torch.no_grad():
        f_real = dis(x)[1]
    f_rec, f_gen = dis(x_rec)[1], dis(x_gen)[1]
    feat_rec = 0.5 * (f_rec - f_real).pow(2).sum(1).mean()
    fm = feature_matching_loss(f_real, f_gen)
    enc_loss, dec_loss = cfg.beta * kl + feat_rec, cfg.feature_weight * feat_rec + fm
    enc_p, dec_p = list(m.encoder.parameters()), list(m.decoder.parameters())
    g_enc = torch.autograd.grad(enc_loss, enc_p, retain_graph=True)
    g_dec = torch.autograd.grad(dec_loss, dec_p)
    for p, g in zip(enc_p + dec_p, g_enc + g_dec):
        p.grad = g
    for opt in m.optimisers.values():
        opt.step()
    return {"loss": (enc_loss + dec_loss).item()}


def training(
    model: str, threads: int, steps: int, reference: bool = False, fp32: bool = False
) -> float:
    """Training images per second of the library's step (or the reference step, on NCHW networks
    with the discriminator's features taken from its last block, as first written; or the library's
    step in float32, to show what bfloat16 adds)."""
    torch.set_num_threads(threads)
    torch.manual_seed(0)
    first = dict(channels_last=False, feature_layer=4, bf16=False) if reference else {}
    cfg = GenerativeConfig(model=model, **first, **(dict(bf16=False) if fp32 else {}))
    m = build(cfg)
    data, rng = DSprites(), np.random.default_rng(0)
    if reference:
        step = reference_vaegan_step if model == "vaegan" else reference_vae_step
    else:
        step = vaegan_step if model == "vaegan" else vae_step
    step(m, torch.from_numpy(data.sample(cfg.minibatch_size, rng)[0]))  # warm-up
    t0, c0 = time.perf_counter(), time.process_time()
    for _ in range(steps):
        step(m, torch.from_numpy(data.sample(cfg.minibatch_size, rng)[0]))
    key = (model, threads, "_reference" if reference else ("_fp32" if fp32 else ""))
    CPU_SECONDS[key] = CPU_SECONDS.get(key, []) + [
        (time.process_time() - c0) / (steps * cfg.minibatch_size)
    ]
    return steps * cfg.minibatch_size / (time.perf_counter() - t0)


CPU_SECONDS: dict[
    tuple, list[float]
] = {}  # CPU seconds per image (all threads), a load-robust companion
THREADS = (1, 2)


def main() -> None:
    global THREADS
    quick = "--quick" in sys.argv
    repeats, steps = (2, 3) if quick else (3, 10)
    THREADS = (
        (1,) if quick else (1, 2)
    )  # --quick: one thread only (two are slow on a shared machine)
    rng = np.random.default_rng(0)
    load_before = os.getloadavg()
    res: dict[str, list[float]] = {}
    for _ in range(repeats):  # interleaved, so a change of load hits every variant alike
        res.setdefault("sampling_batched", []).append(sampling(1000, rng, one_by_one=False))
        res.setdefault("sampling_one_by_one", []).append(sampling(200, rng, one_by_one=True))
        for model in ("vae", "vaegan"):
            for threads in THREADS:
                for tag, ref, fp32 in (
                    ("", False, False),
                    ("_reference", True, False),
                    ("_fp32", False, True),
                ):
                    if fp32 and threads != 1:
                        continue
                    res.setdefault(f"{model}{tag}_train_{threads}thread", []).append(
                        training(model, threads, steps, reference=ref, fp32=fp32)
                    )
    med = {k: statistics.median(v) for k, v in res.items()}
    ratios = {
        "sampling_batched_over_one_by_one": med["sampling_batched"] / med["sampling_one_by_one"]
    }
    for model in ("vae", "vaegan"):
        for t in THREADS:
            ratios[f"{model}_new_over_reference_{t}thread"] = (
                med[f"{model}_train_{t}thread"] / med[f"{model}_reference_train_{t}thread"]
            )
        ratios[f"{model}_bf16_over_fp32_1thread"] = (
            med[f"{model}_train_1thread"] / med[f"{model}_fp32_train_1thread"]
        )
        if 2 in THREADS:
            ratios[f"{model}_2threads_over_1"] = (
                med[f"{model}_train_2thread"] / med[f"{model}_train_1thread"]
            )
        ratios[f"{model}_best_new_over_best_reference"] = max(
            med[f"{model}_train_{t}thread"] for t in THREADS
        ) / max(med[f"{model}_reference_train_{t}thread"] for t in THREADS)
    per_cpu_s = {
        f"{m}{tag}_train_{t}thread": 1 / statistics.median(v)
        for (m, t, tag), v in CPU_SECONDS.items()
    }
    for model in ("vae", "vaegan"):
        ratios[f"{model}_new_over_reference_per_cpu_s_1thread"] = (
            per_cpu_s[f"{model}_train_1thread"] / per_cpu_s[f"{model}_reference_train_1thread"]
        )
    summary = {
        "images_per_s": med,
        "images_per_cpu_s": per_cpu_s,
        "ratios": ratios,
        "repeats": repeats,
        "train_steps_per_repeat": steps,
        "cpu_count": os.cpu_count(),
        "loadavg_before": load_before,
        "loadavg_after": os.getloadavg(),
        "versions": package_versions(),
    }
    out = ROOT / "benchmarks" / "results" / ("dsprites_quick.json" if quick else "dsprites.json")
    atomic_write_text(out, json.dumps(summary, indent=1))
    width = max(map(len, med))
    for k, v in med.items():
        print(f"{k:<{width}}  {v:10.0f} images/s")
    for k, v in summary["ratios"].items():
        print(f"{k:<{width}}  {v:10.2f}")
    print(f"load average before/after: {load_before} / {summary['loadavg_after']}  -> {out}")


if __name__ == "__main__":
    main()
