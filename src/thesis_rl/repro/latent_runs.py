"""The runs of §4.3 (Fig. 4.9): PPO on each arm's codes, the CarRacing models, and their readers.

The pieces (encoders, the latent environment,
:class:`~thesis_rl.representation.latent.LatentRLConfig`) are
:mod:`thesis_rl.representation.latent`; this module trains and stores runs and models and reads
them back for the chapter.
"""

from __future__ import annotations

import dataclasses
import os
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from thesis_rl.representation import generative as gen
from thesis_rl.representation.latent import (
    ARMS,
    MODEL_STEMS,
    FrameDataset,
    LatentRLConfig,
    arm_encoder,
    carracing_model_config,
    make_latent_env,
)


def run_path(out: str | os.PathLike, arm: str, seed: int, scale: str) -> Path:
    """The run file of one (arm, seed) at ``scale`` in ``out``:
    :func:`thesis_rl.repro.experiments.run_file`, ``<out>/<arm>_<scale>_s<seed>.json``."""
    from thesis_rl.repro.experiments import run_file

    return run_file(out, arm, scale, seed)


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
    """Train PPO on the codes of ``arm`` with ``seed``; store and return the run (a
    ``results.Run``).

    ``cfg`` defaults to :class:`~thesis_rl.representation.latent.LatentRLConfig` scaled to the
    active profile. The run file
    ``<out>/<arm>_<scale>_s<seed>.json`` (:func:`thesis_rl.core.results.save_run`) has one row per
    finished episode (``end_step`` in decisions, ``return``, ``length`` in decisions) and the
    per-update curve under ``meta["curve"]``. A finished run with the same configuration is
    loaded, not rerun; one with another configuration is an error (delete it or choose another
    ``out``). An interrupted run resumes from ``<run file>.ckpt``, exactly
    (:func:`thesis_rl.rl.ppo.train`): it gives the numbers of a run never interrupted, and its
    run file lists the updates after which it resumed under ``meta["resumed_at"]`` (with
    ``meta["exact_resume"]``; see :func:`resume_points`).
    """
    from thesis_rl.core.results import RunFileError, load_run, save_run
    from thesis_rl.core.scale import get_scale
    from thesis_rl.repro.settings import setting
    from thesis_rl.rl.ppo import train

    scale = get_scale(scale)
    cfg = setting(f"carracing_ppo/{arm}", scale) if cfg is None else cfg
    if cfg.arm != arm:
        raise ValueError(f"cfg.arm is {cfg.arm!r} but arm is {arm!r}")
    path = run_path(out, arm, seed, scale)
    ckpt = Path(f"{path}.ckpt")
    if path.exists():
        run = load_run(path, required_columns=("end_step", "return", "length"))
        if run.meta.get("config") != dataclasses.asdict(cfg) or run.meta.get("seed") != seed:
            raise RunFileError(
                f"{path}: a finished run of another configuration or seed; delete it or pass "
                "another out"
            )
        return run
    encoder = arm_encoder(arm, seed, stems, cfg.latent_dim, cfg.calibration_decisions)
    result = train(
        cfg.ppo_config(),
        seed,
        env_fn=lambda: make_latent_env(encoder, cfg.env_config(), cfg.stack),
        checkpoint_path=ckpt,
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
            "resumed_at": result.resumed_at,
            "exact_resume": result.exact_resume,
        },
    )
    return load_run(path)


def load_arm_runs(
    out: str | os.PathLike,
    arms: Sequence[str] = ARMS,
    seeds: Sequence[int] = (0, 1, 2),
    *,
    scale: str = "book",
    cfg: Mapping[str, LatentRLConfig] | None = None,
) -> dict[str, dict[int, Any]]:
    """The finished runs of Fig. 4.9 at ``scale`` in ``out``: ``{arm: {seed: Run}}`` for each
    ``<arm>_<scale>_s<seed>.json`` there.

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
            path = run_path(out, arm, seed, scale)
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


RESUMES_FILE = "resumes.json"
"""provenance of stored runs written before exact resume, next to them in their folder: which
updates each was resumed after (:func:`resume_points`)"""


def resume_points(out: str | os.PathLike) -> dict[str, list[int]]:
    """The updates after which each stored run in ``out`` was resumed from its checkpoint:
    ``{run file stem: [update, ...]}``, ``[]`` for a run trained in one go.

    A run file's own ``meta["resumed_at"]`` (written by :func:`run_arm` since resumes are
    exact) comes first. Runs stored before that do not have it; for them ``<out>/resumes.json``
    (:data:`RESUMES_FILE`) says it, as ``{"runs": {file name: {"resumed_at": [...],
    "exact_resume": false}}}``: such a resume restarted the interrupted episode from a fresh,
    seeded reset, so the run drew other tracks from there on. A run that neither names is left
    out (unknown). A corrupt run file is a :class:`thesis_rl.core.results.RunFileError`.
    """
    import json

    from thesis_rl.core.results import RunFileError, load_run

    out = Path(out)
    labels: dict[str, Any] = {}
    if (out / RESUMES_FILE).is_file():
        try:
            labels = json.loads((out / RESUMES_FILE).read_text(encoding="utf-8"))["runs"]
        except (json.JSONDecodeError, KeyError, TypeError) as exc:
            raise RunFileError(f"{out / RESUMES_FILE}: not a resume record ({exc})") from exc
    found: dict[str, list[int]] = {}
    for path in sorted(out.glob("*_s*.json")):
        meta = load_run(path).meta
        if "resumed_at" in meta:
            found[path.stem] = [int(u) for u in meta["resumed_at"]]
        elif path.name in labels:
            found[path.stem] = [int(u) for u in labels[path.name]["resumed_at"]]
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
    """Trailing mean over the last axis: entry i is the mean of entries max(0, i - window + 1)
    .. i."""
    x = np.asarray(x, dtype=float)
    if window < 1:
        raise ValueError(f"window must be >= 1, got {window}")
    c = np.cumsum(x, axis=-1)
    out = c.copy()
    out[..., window:] = c[..., window:] - c[..., :-window]
    return out / np.minimum(np.arange(1, x.shape[-1] + 1), window)


def final_returns(runs: Sequence[Any], last: int) -> np.ndarray:
    """Mean return of each run's last ``last`` finished episodes: (runs,) (ours, the score of
    Fig. 4.9's end)."""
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
    checkpoint_every: int = 100,
    **overrides: Any,
) -> gen.TrainResult:
    """Train ``model`` on the training frames of ``rollouts``; store it at ``out`` (``.pt`` +
    ``.json``). ``overrides`` replaces fields of the Table 4.1 configuration
    (:func:`~thesis_rl.representation.latent.carracing_model_config`).

    Resumable, exactly (:func:`thesis_rl.representation.generative.train`): ``<out>.ckpt`` is
    saved every ``checkpoint_every`` steps and picked up by a rerun of the same command, which
    then gives the weights and history of a run never interrupted; ``<out>.json`` lists the
    steps at which training resumed under ``meta["resumed_at"]``. A checkpoint of other frames
    (e.g. after more rollouts were collected into ``rollouts``) is refused.
    """
    data = FrameDataset(rollouts, holdout=holdout, train=True, max_rollouts=max_rollouts)
    cfg = carracing_model_config(model, steps, **overrides)
    Path(out).parent.mkdir(parents=True, exist_ok=True)
    return gen.train(
        cfg,
        data,
        seed=seed,
        run_path=f"{out}.json",
        checkpoint_path=f"{out}.ckpt",
        checkpoint_every=checkpoint_every,
        progress=progress,
        scale=scale,
        command=command or " ".join(sys.argv),
    )
