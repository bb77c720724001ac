"""The runs of §4.3 (Fig. 4.9): PPO on each arm's codes, the stored CarRacing models, and their readers.

The pieces (encoders, the latent environment, :class:`~thesis_rl.representation.latent.LatentRLConfig`)
are :mod:`thesis_rl.representation.latent`; this module trains and stores runs and models and reads
them back for the chapter.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import shlex
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from thesis_rl.representation import carracing as cr
from thesis_rl.representation import generative as gen
from thesis_rl.representation.latent import (
    ARMS,
    LATENT_RL_BUDGETS,
    MODEL_STEMS,
    FrameDataset,
    LatentRLConfig,
    arm_encoder,
    carracing_model_config,
    make_latent_env,
)


def run_path(out: str | os.PathLike, arm: str, seed: int) -> Path:
    """The run file of one (arm, seed) in ``out``: ``<out>/<arm>_seed<seed>.json``."""
    return Path(out) / f"{arm}_seed{seed}.json"


def run_arm(
    arm: str,
    seed: int,
    cfg: LatentRLConfig | None = None,
    *,
    out: str | os.PathLike = "runs/carracing_ppo",
    stems: Mapping[str, str | os.PathLike] = MODEL_STEMS,
    scale: str | None = None,
    progress: bool | None = None,
    command: str | None = None,
):
    """Train PPO on the codes of ``arm`` with ``seed``; store and return the run (a ``results.Run``).

    ``cfg`` defaults to :class:`LatentRLConfig` scaled to the active profile. The run file
    ``<out>/<arm>_seed<seed>.json`` (:func:`thesis_rl.core.results.save_run`) has one row per finished
    episode (``end_step`` in decisions, ``return``, ``length`` in decisions) and the per-update
    curve under ``meta["curve"]``. A finished run with the same configuration is loaded, not
    rerun; one with another configuration is an error (delete it or choose another ``out``). An
    interrupted run resumes from ``<out>/<arm>_seed<seed>.ckpt``.
    """
    from thesis_rl.core.results import RunFileError, load_run, save_run
    from thesis_rl.core.scale import get_scale, scaled
    from thesis_rl.rl.ppo import train

    scale = get_scale(scale)
    cfg = scaled(LatentRLConfig(arm=arm), LATENT_RL_BUDGETS, scale) if cfg is None else cfg
    if cfg.arm != arm:
        raise ValueError(f"cfg.arm is {cfg.arm!r} but arm is {arm!r}")
    path = run_path(out, arm, seed)
    if path.exists():
        run = load_run(path, required_columns=("end_step", "return", "length"))
        if run.meta.get("config") != dataclasses.asdict(cfg) or run.meta.get("seed") != seed:
            raise RunFileError(
                f"{path}: a finished run of another configuration or seed; delete it or pass another out"
            )
        return run
    encoder = arm_encoder(arm, seed, stems, cfg.latent_dim, cfg.calibration_decisions)
    result = train(
        cfg.ppo_config(),
        seed,
        env_fn=lambda: make_latent_env(encoder, cfg.env_config(), cfg.stack),
        checkpoint_path=path.with_suffix(".ckpt"),
        progress=progress,
        scale=scale,
    )
    models = {k: str(v) for k, v in stems.items() if k == arm}
    save_run(
        path,
        result.episodes,
        config=cfg,
        seed=seed,
        scale=scale,
        wall_time_s=result.wall_time_s,
        command=command,
        extra={
            "encoder": encoder.name,
            "models": models,
            "curve": result.curve,
            "unit": "decision (8 frames)",
        },
    )
    return load_run(path)


def load_arm_runs(
    out: str | os.PathLike,
    arms: Sequence[str] = ARMS,
    seeds: Sequence[int] = (0, 1, 2),
    *,
    cfg: Mapping[str, LatentRLConfig] | None = None,
) -> dict[str, dict[int, Any]]:
    """The finished runs of Fig. 4.9 in ``out``: ``{arm: {seed: Run}}`` for each ``<arm>_seed<seed>.json`` there.

    A run that is not there (not started, or not finished: an interrupted run has only its
    ``.ckpt``) is left out, so a caller can report it as missing. A file that is there but
    corrupt is a :class:`thesis_rl.core.results.RunFileError` naming it; so is one whose arm or seed
    is not its name's, or, where ``cfg`` gives an arm's expected configuration, one trained
    with another (runs of different budgets are not averaged together).
    """
    from thesis_rl.core.results import RunFileError, load_run

    unknown = [a for a in arms if a not in ARMS]
    if unknown:
        raise ValueError(f"unknown arm(s) {unknown}; arms are {ARMS}")
    found: dict[str, dict[int, Any]] = {a: {} for a in arms}
    for arm in arms:
        for seed in seeds:
            path = run_path(out, arm, seed)
            if not path.exists():
                continue
            run = load_run(path, required_columns=("end_step", "return", "length"))
            got = run.meta.get("config") or {}
            if got.get("arm") != arm or run.meta.get("seed") != seed:
                raise RunFileError(
                    f"{path}: holds arm {got.get('arm')!r}, seed {run.meta.get('seed')!r}"
                )
            if cfg is not None and arm in cfg and got != dataclasses.asdict(cfg[arm]):
                diff = {
                    k: (v, got.get(k))
                    for k, v in dataclasses.asdict(cfg[arm]).items()
                    if got.get(k) != v
                }
                raise RunFileError(
                    f"{path}: trained with another configuration (expected, found): {diff}"
                )
            found[arm][seed] = run
    return found


def episode_returns(runs: Sequence[Any], episodes: int | None = None) -> np.ndarray:
    """Returns per episode of several runs as one (runs, episodes) array, cut to the shortest run
    (or to ``episodes``, which must not exceed it): the y-values of Fig. 4.9 before averaging."""
    if not runs:
        raise ValueError("episode_returns needs at least one run")
    shortest = min(len(r.table["return"]) for r in runs)
    n = shortest if episodes is None else int(episodes)
    if not 1 <= n <= shortest:
        raise ValueError(
            f"episodes must be in [1, {shortest}] (the shortest run's episodes), got {episodes}"
        )
    return np.stack([np.asarray(r.table["return"][:n], dtype=float) for r in runs])


def moving_average(x: np.ndarray, window: int) -> np.ndarray:
    """Trailing mean over the last axis: entry i is the mean of entries max(0, i - window + 1) .. i."""
    x = np.asarray(x, dtype=float)
    if window < 1:
        raise ValueError(f"window must be >= 1, got {window}")
    c = np.cumsum(x, axis=-1)
    out = c.copy()
    out[..., window:] = c[..., window:] - c[..., :-window]
    return out / np.minimum(np.arange(1, x.shape[-1] + 1), window)


def final_returns(runs: Sequence[Any], last: int) -> np.ndarray:
    """Mean return of each run's last ``last`` finished episodes: (runs,) (ours, the score of Fig. 4.9's end)."""
    from thesis_rl.rl.ppo import final_return

    if last < 1:
        raise ValueError(f"last must be >= 1, got {last}")
    return np.array([final_return(r.table, last) for r in runs])


def train_model(
    model: str,
    rollouts: str | os.PathLike,
    steps: int,
    out: str | os.PathLike,
    *,
    seed: int = 0,
    holdout: int = 100,
    max_rollouts: int | None = None,
    scale: str = "book",
    command: str | None = None,
    progress: bool | None = None,
    **overrides: Any,
) -> gen.TrainResult:
    """Train ``model`` on the training frames of ``rollouts``; store it at ``out`` (``.pt`` + ``.json``).

    Resumable: ``<out>.ckpt`` is saved every 100 steps and picked up by a rerun of the same command.
    """
    data = FrameDataset(rollouts, holdout=holdout, train=True, max_rollouts=max_rollouts)
    cfg = carracing_model_config(model, steps, **overrides)
    Path(out).parent.mkdir(parents=True, exist_ok=True)
    res = gen.train(
        cfg, data, seed=seed, checkpoint=f"{out}.ckpt", checkpoint_every=100, progress=progress
    )
    gen.save_trained(res, out, seed=seed, scale=scale, command=command or " ".join(sys.argv))
    return res


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        prog="python -m thesis_rl.repro.latent_runs", description=__doc__.splitlines()[0]
    )
    sub = p.add_subparsers(dest="command", required=True)
    t = sub.add_parser(
        "train", help="train a VAE or VAE/GAN on rollout frames (resumes from <out>.ckpt)"
    )
    t.add_argument("--model", choices=gen.MODELS, required=True)
    t.add_argument(
        "--rollouts",
        required=True,
        help="folder of rollout shards (python -m thesis_rl.representation.carracing collect)",
    )
    t.add_argument(
        "--steps",
        type=int,
        required=True,
        help="parameter updates of batch 100 (one epoch is frames / 100; §4.3.1 trains 200 epochs)",
    )
    t.add_argument("--out", required=True, help="output stem: writes <out>.pt and <out>.json")
    t.add_argument("--seed", type=int, default=0)
    t.add_argument(
        "--holdout", type=int, default=100, help="last rollouts held out for figures and probes"
    )
    t.add_argument(
        "--max-rollouts", type=int, default=None, help="use only the first rollouts (default: all)"
    )
    t.add_argument("--threads", type=int, default=1, help="torch and BLAS threads")
    r = sub.add_parser(
        "ppo",
        help="train PPO on one arm's codes (skips a finished run, resumes an interrupted one)",
    )
    r.add_argument("--arm", choices=ARMS, required=True)
    r.add_argument("--seed", type=int, default=0)
    r.add_argument("--out", default="runs/carracing_ppo", help="folder for <arm>_seed<seed>.json")
    r.add_argument("--vae", default=MODEL_STEMS["vae"], help="stem of the stored VAE")
    r.add_argument("--vaegan", default=MODEL_STEMS["vaegan"], help="stem of the stored VAE/GAN")
    r.add_argument(
        "--scale", default=None, help="smoke | book | paper (default: $THESIS_RL_SCALE or book)"
    )
    r.add_argument(
        "--threads", type=int, default=1, help="torch and BLAS threads (one run per core: 1)"
    )
    a = p.parse_args(argv)
    cmd = "python -m thesis_rl.repro.latent_runs " + " ".join(
        shlex.quote(s) for s in (sys.argv[1:] if argv is None else argv)
    )
    try:
        cr.limit_threads(a.threads)  # BLAS threads of parallel runs would spin against each other
        if a.command == "train":
            res = train_model(
                a.model,
                a.rollouts,
                a.steps,
                a.out,
                seed=a.seed,
                holdout=a.holdout,
                max_rollouts=a.max_rollouts,
                command=cmd,
                progress=True,
            )
            print(f"stored {a.out}.pt and {a.out}.json after {res.wall_time_s:.0f} s")
        else:
            run = run_arm(
                a.arm,
                a.seed,
                out=a.out,
                stems={"vae": a.vae, "vaegan": a.vaegan},
                scale=a.scale,
                command=cmd,
            )
            ret = run.table["return"]
            print(
                f"{run.path}: {len(ret)} episodes, last-10 mean return "
                f"{float(np.mean(ret[-10:])) if len(ret) else float('nan'):.1f}"
            )
    except (ValueError, OSError) as exc:
        p.exit(2, f"error: {exc}\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
