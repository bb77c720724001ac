"""Where a decision of PPO on codes (Fig. 4.9) spends its time, and what a population runner
could at most save.

A population runner would run K PPO seeds of one arm in one process, batching what can be
batched: the encoder's forward pass (where the seeds read the same encoder) and the PPO networks.
The physics and the drawing of each env's frame cannot be batched: K envs step one after another
in Python. So the runner's ceiling is the whole decision over its unbatchable part:

    ceiling = t(decision with PPO) / (t(physics) + t(drawing)),

reached only if batching made the networks free. The script times, on the same seeds and actions
(the smoothed random policy), one decision of each of:

- ``physics``: ``make_env(CarRacingConfig(frames=False))``, Box2D and the action repeat of 8;
- ``frames``: ``make_env()``, the same plus the culled renderer's one 64 x 64 frame;
- ``codes``: ``make_latent_env`` on the grid's VAE (seed 0), the same plus the encoder and the
  stack of four codes;
- ``ppo``: :func:`thesis_rl.rl.ppo.train` of Table 4.1's PPO on those codes (two updates of a
  2,000-decision horizon), per decision: everything a run does.

It also times the 96 -> 64 resize of a frame, the library's against the einsum it replaced (the
same pixels; ``tests/test_carracing.py``). Like every ``thesis-rl run``, the script runs BLAS and
torch on one thread (:func:`thesis_rl.core.seeding.limit_threads`): with numpy's default threads
on a loaded 2-core machine that resize alone costs several milliseconds.

Each repeat times every part, rotating which goes first, so a change of load on the shared machine
hits all alike. The medians, the shares of ``ppo`` and the ceiling (with its per-repeat spread)
go to ``benchmarks/results/latent_split.json`` and are printed.

    python benchmarks/bench_latent_split.py [--repeats R] [--decisions D]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))  # runs as a plain script; hence the noqa for E402

from thesis_rl.core.results import atomic_write_text, package_versions  # noqa: E402
from thesis_rl.core.seeding import limit_threads  # noqa: E402
from thesis_rl.representation import carracing as cr  # noqa: E402
from thesis_rl.representation import latent  # noqa: E402
from thesis_rl.rl.ppo import train  # noqa: E402

ENCODER = ROOT / "data" / "ch4_encoders" / "vae_paper_s0"
PARTS = ("physics", "frames", "codes", "ppo")


def time_env(part: str, encoder, seed: int, decisions: int) -> float:
    """Seconds per decision of stepping one env part (reset excluded)."""
    if part == "physics":
        env = cr.make_env(cr.CarRacingConfig(frames=False))
    elif part == "frames":
        env = cr.make_env(cr.CarRacingConfig())
    else:
        env = latent.make_latent_env(encoder)
    env.reset(seed=seed)
    actions = cr.RandomPolicy().actions(decisions, np.random.default_rng(seed))
    done, t0 = 0, time.perf_counter()
    for a in actions:
        _, _, term, trunc, _ = env.step(a)
        done += 1
        if term or trunc:
            env.reset(seed=seed + done)
    return (time.perf_counter() - t0) / done


def time_ppo(encoder, seed: int, updates: int) -> float:
    """Seconds per decision of Table 4.1's PPO on the encoder's codes, updates included."""
    cfg = latent.LatentRLConfig(arm="vae")
    ppo = dataclasses.replace(cfg.ppo_for_arm(), total_steps=updates * cfg.ppo.horizon)
    with tempfile.TemporaryDirectory() as tmp:
        res = train(
            ppo,
            seed,
            env_fn=lambda: latent.make_latent_env(encoder, cfg.env, cfg.stack),
            checkpoint_path=Path(tmp) / "bench.ckpt",
            progress=False,
        )
    return res.wall_time_s / ppo.total_steps


def time_resize(frames: np.ndarray) -> dict[str, float]:
    """Milliseconds per frame of the 96 -> 64 resize, frame by frame as the env calls it: the
    library's :func:`~thesis_rl.representation.carracing.preprocess` against the one einsum it
    replaced (the same pixels, tested)."""
    from thesis_rl.representation.carracing.env import _area_matrix

    rows = cols = _area_matrix(96, 64)

    def einsum(f: np.ndarray) -> np.ndarray:
        x = f.astype(np.float32)
        x[-12:] = 0.0
        y = np.einsum("sh,...hwc,tw->...stc", rows, x, cols, optimize=True)
        return np.clip(np.rint(y), 0, 255).astype(np.uint8)

    out = {}
    for name, fn in (("einsum", einsum), ("preprocess", cr.preprocess)):
        t0 = time.perf_counter()
        for f in frames:
            fn(f)
        out[name] = 1e3 * (time.perf_counter() - t0) / len(frames)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--decisions", type=int, default=500)
    ap.add_argument("--updates", type=int, default=2)
    args = ap.parse_args()
    if not (ENCODER.with_suffix(".pt")).exists():
        raise SystemExit(f"{ENCODER}.pt is not stored: thesis-rl run ch4_encoders --scale paper")
    limit_threads(1)  # as the runs do
    encoder = latent.load_encoder(ENCODER)
    load_before = os.getloadavg()
    times: dict[str, list[float]] = {p: [] for p in PARTS}
    for r in range(args.repeats):
        for part in PARTS[r % 4 :] + PARTS[: r % 4]:  # rotate who goes first
            t = (
                time_ppo(encoder, 100 + r, args.updates)
                if part == "ppo"
                else time_env(part, encoder, 100 + r, args.decisions)
            )
            times[part].append(t)
    frames = np.random.default_rng(0).integers(0, 256, (300, 96, 96, 3), dtype=np.uint8)
    resize = [time_resize(frames) for _ in range(args.repeats)]
    ceilings = [p / f for p, f in zip(times["ppo"], times["frames"])]  # frames = physics + drawing
    med = {k: statistics.median(v) for k, v in times.items()}
    out = {
        "format": "thesis-rl-bench-latent-split",
        "versions": package_versions(),
        "cpu_count": os.cpu_count(),
        "load_avg_before": load_before,
        "load_avg_after": os.getloadavg(),
        "args": vars(args),
        "unit": "ms per decision (8 frames)",
        "ms_per_decision": {k: 1e3 * v for k, v in med.items()},
        "ms_per_decision_all": {k: [1e3 * x for x in v] for k, v in times.items()},
        "share_of_ppo": {
            "physics": med["physics"] / med["ppo"],
            "drawing": (med["frames"] - med["physics"]) / med["ppo"],
            "encoder_and_stack": (med["codes"] - med["frames"]) / med["ppo"],
            "policy_and_updates": (med["ppo"] - med["codes"]) / med["ppo"],
        },
        "resize_ms_per_frame": {
            k: statistics.median(r[k] for r in resize) for k in ("einsum", "preprocess")
        },
        "resize_speedup": statistics.median(r["einsum"] / r["preprocess"] for r in resize),
        "population_ceiling": {
            "median": statistics.median(ceilings),
            "min": min(ceilings),
            "max": max(ceilings),
            "all": ceilings,
        },
    }
    path = ROOT / "benchmarks" / "results" / "latent_split.json"
    atomic_write_text(path, json.dumps(out, indent=1))
    keys = ("ms_per_decision", "share_of_ppo", "resize_speedup", "population_ceiling")
    print(json.dumps({k: out[k] for k in keys}, indent=1))


if __name__ == "__main__":
    main()
