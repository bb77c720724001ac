"""dSprites and VAE throughput on this machine (issue 5).

1. Sampling: generated dSprites images per second (``DSprites.sample``, vectorised over a
   batch of 1,000), against the same renderer called one image at a time (the ratio is
   what vectorisation buys).
2. Training: VAE and VAE/GAN images per second (minibatch 100, Table 4.1; 64 x 64 binary
   images rendered on the fly), with one torch thread and with two (both cores).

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
sys.path.insert(0, str(ROOT / "src"))

from thesis_rl.data import DSprites  # noqa: E402
from thesis_rl.data.dsprites import render  # noqa: E402
from thesis_rl.generative import GenerativeConfig, build, vae_step, vaegan_step  # noqa: E402
from thesis_rl.results import atomic_write_text, package_versions  # noqa: E402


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


def training(model: str, threads: int, steps: int) -> float:
    torch.set_num_threads(threads)
    torch.manual_seed(0)
    cfg = GenerativeConfig(model=model)
    m = build(cfg)
    data, rng = DSprites(), np.random.default_rng(0)
    step = vaegan_step if model == "vaegan" else vae_step
    step(m, torch.from_numpy(data.sample(cfg.batch_size, rng)[0]))  # warm-up
    t0 = time.perf_counter()
    for _ in range(steps):
        step(m, torch.from_numpy(data.sample(cfg.batch_size, rng)[0]))
    return steps * cfg.batch_size / (time.perf_counter() - t0)


def main() -> None:
    quick = "--quick" in sys.argv
    repeats, steps = (2, 3) if quick else (3, 10)
    rng = np.random.default_rng(0)
    load_before = os.getloadavg()
    res: dict[str, list[float]] = {}
    for _ in range(repeats):  # interleaved, so a change of load hits every variant alike
        res.setdefault("sampling_batched", []).append(sampling(1000, rng, one_by_one=False))
        res.setdefault("sampling_one_by_one", []).append(sampling(200, rng, one_by_one=True))
        for model in ("vae", "vaegan"):
            for threads in (1, 2):
                res.setdefault(f"{model}_train_{threads}thread", []).append(training(model, threads, steps))
    med = {k: statistics.median(v) for k, v in res.items()}
    summary = {
        "images_per_s": med,
        "ratios": {"sampling_batched_over_one_by_one": med["sampling_batched"] / med["sampling_one_by_one"],
                   "vae_2threads_over_1": med["vae_train_2thread"] / med["vae_train_1thread"],
                   "vaegan_2threads_over_1": med["vaegan_train_2thread"] / med["vaegan_train_1thread"],
                   "vae_over_vaegan_1thread": med["vae_train_1thread"] / med["vaegan_train_1thread"]},
        "repeats": repeats, "train_steps_per_repeat": steps, "cpu_count": os.cpu_count(),
        "loadavg_before": load_before, "loadavg_after": os.getloadavg(), "versions": package_versions(),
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
