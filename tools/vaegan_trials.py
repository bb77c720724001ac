"""Short trials of the VAE/GAN's balance on CarRacing frames: which reading keeps all three
networks training and the reconstructions free of speckle?

Each reading trains the §4.3.1 VAE/GAN (Table 4.1's settings, seed 0) for ``--steps`` updates on
the first 90 of the stored held-out rollouts (``data/carracing/heldout/``; the trials never
touch the frames the encoders of ``ch4_encoders`` train on) and scores every 5th frame of the
other 10:

- pixel MSE over the mean frame's (below 1: the code carries the image);
- speckle ratio (what a 3 x 3 median filter removes, over the frames' own; the target is <= 2);
- edge fidelity (1 = the frames' own edges);
- the share of steps in which the discriminator stepped, and its accuracy on real,
  reconstructed and sampled frames, over the second half of training.

One row per reading goes to ``--out`` (JSON, written atomically, with the command, versions and
the commit of the last call; each row keeps the commit it was trained at); a reading already in
the file is skipped, so an interrupted call resumes.

    python tools/vaegan_trials.py [--steps 1000] [--dataset carracing|dsprites] [--only NAME ...]
        [--out data/carracing_models/balance_trials.json | data/dsprites/balance_trials.json]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

READINGS: dict[str, dict] = {
    "vae_reference": {"model": "vae"},
    "algorithm2": {},
    "gan1_noise0.1": {"adversarial_weight": 1.0, "instance_noise": 0.1},
    "pixel1": {"pixel_weight": 1.0},
    "pixel1_gan1_noise0.1": {"pixel_weight": 1.0, "adversarial_weight": 1.0, "instance_noise": 0.1},
    "pixel1_gan10": {"pixel_weight": 1.0, "adversarial_weight": 10.0},
    "pixel1_gan10_noise0.1": {
        "pixel_weight": 1.0,
        "adversarial_weight": 10.0,
        "instance_noise": 0.1,
    },
    "pixel1_gan10_noise0.2_nopause": {
        "pixel_weight": 1.0,
        "adversarial_weight": 10.0,
        "instance_noise": 0.2,
        "margin": 0.0,
    },
    "pixel4_gan10_noise0.1": {
        "pixel_weight": 4.0,
        "adversarial_weight": 10.0,
        "instance_noise": 0.1,
    },
    "pixel4_gan30_noise0.1_nopause": {
        "pixel_weight": 4.0,
        "adversarial_weight": 30.0,
        "instance_noise": 0.1,
        "margin": 0.0,
    },
    "pixel4_gan30_noise0.3_nopause": {
        "pixel_weight": 4.0,
        "adversarial_weight": 30.0,
        "instance_noise": 0.3,
        "margin": 0.0,
    },
    "pixel10_gan30_noise0.3_nopause": {
        "pixel_weight": 10.0,
        "adversarial_weight": 30.0,
        "instance_noise": 0.3,
        "margin": 0.0,
    },
    "pixel20_gan30_noise0.3_nopause": {
        "pixel_weight": 20.0,
        "adversarial_weight": 30.0,
        "instance_noise": 0.3,
        "margin": 0.0,
    },
    "pixel10_gan10_noise0.3_nopause": {
        "pixel_weight": 10.0,
        "adversarial_weight": 10.0,
        "instance_noise": 0.3,
        "margin": 0.0,
    },
    "pixel4_gan10_noise0.3_nopause": {
        "pixel_weight": 4.0,
        "adversarial_weight": 10.0,
        "instance_noise": 0.3,
        "margin": 0.0,
    },
    "pixel4_gan10_noise0.1_margin0.6": {
        "pixel_weight": 4.0,
        "adversarial_weight": 10.0,
        "instance_noise": 0.1,
        "margin": 0.6,
    },
}
"""reading name -> the GenerativeConfig fields it changes from Table 4.1's VAE/GAN (``model``
picks another of Table 4.1's models: the VAE reference is what the MSE and speckle targets are
read against)"""


DSPRITES_READINGS: dict[str, dict] = {
    "vae_reference": {"model": "vae"},
    "carracing_balance": {
        "pixel_weight": 20.0,
        "adversarial_weight": 30.0,
        "instance_noise": 0.3,
        "margin": 0.0,
    },
    "pixel20_gan30_noise0.6_nopause": {
        "pixel_weight": 20.0,
        "adversarial_weight": 30.0,
        "instance_noise": 0.6,
        "margin": 0.0,
    },
    "pixel4_gan30_noise0.6_nopause": {
        "pixel_weight": 4.0,
        "adversarial_weight": 30.0,
        "instance_noise": 0.6,
        "margin": 0.0,
    },
    "pixel20_gan30_noise1_nopause": {
        "pixel_weight": 20.0,
        "adversarial_weight": 30.0,
        "instance_noise": 1.0,
        "margin": 0.0,
    },
}
"""the same on dSprites (``--dataset dsprites``), from the §4.2 VAE/GAN of
``thesis_rl.repro.settings`` ("dsprites/vaegan"): with Bernoulli pixels the CarRacing balance
leaves the discriminator right almost always"""


def _gan_activity(model: str, h: dict) -> dict[str, float]:
    """:func:`thesis_rl.repro.balance.gan_activity` (NaN for a VAE)."""
    from thesis_rl.repro import balance

    if model == "vae":
        return dict.fromkeys(("dis_share", "acc_real", "acc_rec", "acc_gen"), float("nan"))
    return balance.gan_activity(h)


def trial_dsprites(overrides: dict, steps: int, score_images: int = 500) -> dict[str, float]:
    """One reading on generated dSprites (seed 0), scored on ``score_images`` images drawn with
    seed 1 (the model trains on draws from the whole set, as §4.2's does): the measures of the
    module docstring, the grey images read as three equal channels."""
    import dataclasses

    import torch

    from thesis_rl.representation import generative as gen
    from thesis_rl.representation.data import DSprites
    from thesis_rl.repro import balance
    from thesis_rl.repro.settings import setting

    torch.set_num_threads(1)
    overrides = dict(overrides)
    model = overrides.pop("model", "vaegan")
    base = setting("dsprites/vae_beta1" if model == "vae" else "dsprites/vaegan", "book")
    cfg = dataclasses.replace(base, total_steps=steps, log_every=25, **overrides)
    data = DSprites()
    t0 = time.perf_counter()
    res = gen.train(cfg, data, seed=0, progress=False)
    x = data.sample(score_images, np.random.default_rng(1))[0].astype(np.float32)
    return {
        "wall_time_s": time.perf_counter() - t0,
        **balance.reconstruction_scores(res.model, x),
        **_gan_activity(model, res.history),
    }


def trial(overrides: dict, steps: int, heldout: Path) -> dict[str, float]:
    """Train one reading and score it (the measures of the module docstring)."""
    import torch

    from thesis_rl.representation import generative as gen
    from thesis_rl.representation.carracing import to_model_input
    from thesis_rl.representation.latent import FrameDataset, carracing_model_config
    from thesis_rl.repro import balance

    torch.set_num_threads(1)
    train = FrameDataset(heldout, holdout=10, train=True)
    test = FrameDataset(heldout, holdout=10, train=False)
    overrides = dict(overrides)
    model = overrides.pop("model", "vaegan")
    cfg = carracing_model_config(model, steps, log_every=25, **overrides)
    t0 = time.perf_counter()
    res = gen.train(cfg, train, seed=0, progress=False)
    x = to_model_input(test.frames[::5])
    return {
        "wall_time_s": time.perf_counter() - t0,
        **balance.reconstruction_scores(res.model, x),
        **_gan_activity(model, res.history),
    }


def main(argv: list[str] | None = None) -> int:
    from thesis_rl.core.results import atomic_write_text, git_commit, package_versions

    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--steps", type=int, default=1000)
    p.add_argument("--dataset", choices=("carracing", "dsprites"), default="carracing")
    p.add_argument("--out", type=Path, default=None)
    p.add_argument("--only", nargs="*", default=None)
    p.add_argument("--score-images", type=int, default=500, help="dSprites: images scored")
    args = p.parse_args(argv)
    if args.steps < 2:
        p.error("--steps must be at least 2")
    readings = READINGS if args.dataset == "carracing" else DSPRITES_READINGS
    unknown = sorted(set(args.only or ()) - set(readings))
    if unknown:
        p.error(f"unknown readings {unknown}; {args.dataset} has {sorted(readings)}")
    if args.out is None:
        folder = "carracing_models" if args.dataset == "carracing" else "dsprites"
        args.out = ROOT / "data" / folder / "balance_trials.json"
    done = json.loads(args.out.read_text()) if args.out.exists() else {"rows": {}}
    for name in args.only or readings:
        if name in done["rows"]:
            continue
        if args.dataset == "carracing":
            row = trial(readings[name], args.steps, ROOT / "data/carracing/heldout")
        else:
            row = trial_dsprites(readings[name], args.steps, args.score_images)
        done["rows"][name] = {"overrides": readings[name], **row, "git_commit": git_commit()}
        done["meta"] = {
            "command": "python tools/vaegan_trials.py " + " ".join(sys.argv[1:]),
            "steps": args.steps,
            "seed": 0,
            "versions": package_versions(),
            "git_commit": git_commit(),
        }
        atomic_write_text(args.out, json.dumps(done, indent=1, sort_keys=True))
        print(name, json.dumps(row))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
