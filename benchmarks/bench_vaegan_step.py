"""Where a CarRacing VAE/GAN update's time goes, against the VAE's update in the same process.

One update of each model of §4.3.1 (Table 4.1: 3 x 64 x 64 frames, minibatch 100, z = 16) on
the same random frames, one thread:

- ``vae``: the VAE's update (``vae_step``), the peer;
- ``vaegan_algorithm2``: Algorithm 2 as printed (feature reconstruction, one backward pass for
  encoder and decoder);
- ``vaegan_balanced``: the balanced VAE/GAN of the Chapter 4 encoders
  (:data:`thesis_rl.repro.settings.BALANCED_VAEGAN`: its pixel and decoder GAN terms need a
  backward pass of their own for the encoder and for the decoder).

For the VAE/GANs the update is split into its phases (the ``mark`` hook of ``vaegan_step``):
the forward passes, the discriminator's gradient, the encoder's and decoder's gradients, and the
three Adam steps. Each repeat times ``--steps`` updates of every model in turn, alternating the
order, so that a change of load on the shared machine hits all alike; the summary (median over
repeats of seconds per update, the ratio to the VAE's, the phase shares) goes to
``benchmarks/results/vaegan_step.json`` with the load average before and after.

    python benchmarks/bench_vaegan_step.py [--quick] [--repeats R] [--steps S]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from pathlib import Path

import torch

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from thesis_rl.core.results import atomic_write_text, package_versions  # noqa: E402
from thesis_rl.representation.generative import build, vae_step, vaegan_step  # noqa: E402
from thesis_rl.representation.latent import carracing_model_config  # noqa: E402
from thesis_rl.repro.settings import BALANCED_VAEGAN  # noqa: E402

MODELS = {
    "vae": ("vae", {}),
    "vaegan_algorithm2": ("vaegan", {}),
    "vaegan_balanced": ("vaegan", BALANCED_VAEGAN),
}
PHASES = ("forward", "discriminator_grad", "encoder_decoder_grad", "steps")


def time_updates(name: str, steps: int, x: torch.Tensor) -> tuple[float, dict[str, float]]:
    """Seconds per update of model ``name`` over ``steps`` updates (after one warm-up), and the
    seconds per update of each phase (VAE/GANs only)."""
    model, extra = MODELS[name]
    m = build(carracing_model_config(model, 1000, **extra))
    spent = dict.fromkeys(PHASES, 0.0)
    clock = [0.0]

    def mark(phase: str) -> None:
        now = time.perf_counter()
        spent[phase] += now - clock[0]
        clock[0] = now

    step = vae_step if model == "vae" else vaegan_step
    step(m, x)  # warm-up: the first call allocates
    spent = dict.fromkeys(PHASES, 0.0)
    t0 = time.perf_counter()
    for _ in range(steps):
        clock[0] = time.perf_counter()
        if model == "vae":
            step(m, x)
        else:
            step(m, x, mark)
    per_update = (time.perf_counter() - t0) / steps
    return per_update, ({k: v / steps for k, v in spent.items()} if model != "vae" else {})


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--quick", action="store_true", help="2 repeats of 3 updates")
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--steps", type=int, default=10)
    args = p.parse_args(argv)
    repeats, steps = (2, 3) if args.quick else (args.repeats, args.steps)
    if repeats < 1 or steps < 1:
        p.error("--repeats and --steps must be at least 1")
    torch.set_num_threads(1)
    torch.manual_seed(0)
    x = torch.rand(100, 3, 64, 64)
    load_before = os.getloadavg()
    seconds: dict[str, list[float]] = {k: [] for k in MODELS}
    phases: dict[str, list[dict[str, float]]] = {k: [] for k in MODELS}
    names = list(MODELS)
    for r in range(repeats):
        for name in names if r % 2 == 0 else names[::-1]:
            s, ph = time_updates(name, steps, x)
            seconds[name].append(s)
            phases[name].append(ph)
    vae = statistics.median(seconds["vae"])
    rows = {}
    for name in MODELS:
        med = statistics.median(seconds[name])
        row = {"s_per_update": med, "ratio_to_vae": med / vae, "repeats": seconds[name]}
        if phases[name][0]:
            total = {k: statistics.median(ph[k] for ph in phases[name]) for k in PHASES}
            row["phase_s"] = total
            row["phase_share"] = {k: v / sum(total.values()) for k, v in total.items()}
        rows[name] = row
    summary = {
        "what": "seconds per update on one thread, minibatch 100 of 3 x 64 x 64 frames",
        "steps": steps,
        "repeats": repeats,
        "models": rows,
        "balanced_vaegan": BALANCED_VAEGAN,
        "loadavg_before": load_before,
        "loadavg_after": os.getloadavg(),
        "versions": package_versions(),
    }
    name = "vaegan_step_quick.json" if args.quick else "vaegan_step.json"
    out = ROOT / "benchmarks" / "results" / name
    atomic_write_text(out, json.dumps(summary, indent=1))
    print(f"{'model':<20} {'s/update':>9} {'x VAE':>6}  phases (share)")
    for name, row in rows.items():
        share = row.get("phase_share", {})
        text = "  ".join(f"{k} {v:.0%}" for k, v in share.items())
        print(f"{name:<20} {row['s_per_update']:>9.3f} {row['ratio_to_vae']:>6.2f}  {text}")
    print(f"load average before/after: {load_before} / {summary['loadavg_after']}  -> {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
