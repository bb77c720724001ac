"""The runs of §4.3 (Fig. 4.9): PPO on each arm's codes, the CarRacing models, and their readers.

The pieces (encoders, the latent environment,
:class:`~thesis_rl.representation.latent.LatentRLConfig`) are
:mod:`thesis_rl.representation.latent`; this module trains and stores runs and models and reads
them back for the chapter. A stored run's config is read by :func:`config_from_dict`, which also
reads the flat configs of the runs stored before the config composed PPO's
(:data:`FLAT_FIELDS`, :func:`from_flat`), so those runs count as the same configuration.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from thesis_rl.core.results import portable_command
from thesis_rl.representation import generative as gen
from thesis_rl.representation.carracing import CarRacingConfig
from thesis_rl.representation.latent import (
    ARMS,
    MODEL_STEMS,
    TABLE41_PPO,
    TABLE41_SOURCES,
    FrameDataset,
    LatentRLConfig,
    arm_encoder,
    carracing_model_config,
    make_latent_env,
)

# ============================================================================ stored configs
FLAT_FIELDS: dict[str, str] = {
    "decisions": "ppo.total_steps",
    "learning_rate": "ppo.learning_rate",
    "gamma": "ppo.gamma",
    "horizon": "ppo.horizon",
    "minibatch_size": "ppo.minibatch_size",
    "clip_eps": "ppo.clip_eps",
    "gae_lambda": "ppo.gae_lambda",
    "hidden_size": "ppo.hidden_size",
    "update_epochs": "ppo.update_epochs",
    "checkpoint_every": "ppo.checkpoint_every",
    "action_repeat": "env.action_repeat",
    "max_episode_steps": "env.max_episode_steps",
}
"""flat field -> composed field of the
:class:`~thesis_rl.representation.latent.LatentRLConfig` before it composed PPOConfig and
CarRacingConfig (the twelve Fig. 4.9 runs in ``data/carracing_ppo/`` store that form); the fields
``arm``, ``stack``, ``latent_dim`` and ``calibration_decisions`` kept their names"""


def from_flat(flat: Mapping[str, Any]) -> LatentRLConfig:
    """The composed :class:`~thesis_rl.representation.latent.LatentRLConfig` of a flat one
    (:data:`FLAT_FIELDS`).

    The flat config built its PPOConfig and CarRacingConfig from these fields and left every
    other field at its default, so the composed form starts from
    :data:`~thesis_rl.representation.latent.TABLE41_PPO` and ``CarRacingConfig()``: a run stored
    flat counts as the same configuration as one of its composed form. A name that is neither a
    flat field nor an own field is a ``ValueError`` naming it."""
    from thesis_rl.core.scale import replace_fields

    own = {"arm", "stack", "latent_dim", "calibration_decisions"}
    unknown = sorted(set(flat) - own - set(FLAT_FIELDS))
    if unknown:
        raise ValueError(
            f"not a flat LatentRLConfig: unknown field(s) {unknown}; flat fields are "
            f"{sorted(own | set(FLAT_FIELDS))}"
        )
    return replace_fields(LatentRLConfig(), {FLAT_FIELDS.get(k, k): v for k, v in flat.items()})


def config_from_dict(saved: Mapping[str, Any]) -> LatentRLConfig:
    """The :class:`~thesis_rl.representation.latent.LatentRLConfig` saved as ``saved`` (a run
    file's ``meta["config"]``): the composed form (``dataclasses.asdict``), or the flat one of the
    runs stored before composition (:func:`from_flat`). An unknown field is a ``ValueError``."""
    if "ppo" not in saved and "env" not in saved:
        return from_flat(saved)
    own = {k: v for k, v in saved.items() if k not in ("ppo", "env")}
    try:
        return LatentRLConfig(
            **own,
            ppo=dataclasses.replace(TABLE41_PPO, **saved.get("ppo", {})),
            env=dataclasses.replace(CarRacingConfig(), **saved.get("env", {})),
        )
    except TypeError as exc:  # a field the classes do not have
        raise ValueError(f"not a saved LatentRLConfig: {exc}") from exc


def stored_config(run: Any, path: str | os.PathLike | None = None) -> LatentRLConfig:
    """The :class:`~thesis_rl.representation.latent.LatentRLConfig` a run file was trained with
    (:func:`config_from_dict` of its ``meta["config"]``). One that is neither composed nor flat is
    a :class:`thesis_rl.core.results.RunFileError` naming the file."""
    from thesis_rl.core.results import RunFileError

    try:
        return config_from_dict(run.meta.get("config") or {})
    except ValueError as exc:
        raise RunFileError(f"{path or run.path}: not a LatentRLConfig run ({exc})") from exc


def hyperparameter_table(cfg: LatentRLConfig, fields: Sequence[str]):
    """A ``pandas.DataFrame`` of (field, value, description) for ``cfg``'s ``fields`` (dotted
    names for the nested ones), as :func:`thesis_rl.core.configdoc.field_table`: the description
    is :data:`~thesis_rl.representation.latent.TABLE41_SOURCES` for the PPO and environment
    fields (the CarRacing chapter's Table 4.1), the field's docstring for the others."""
    import pandas as pd

    from thesis_rl.core.configdoc import field_docs

    own = field_docs(LatentRLConfig)
    rows = {}
    for name in fields:
        head, _, rest = name.partition(".")
        if name in TABLE41_SOURCES:
            rows[name] = (getattr(getattr(cfg, head), rest), TABLE41_SOURCES[name])
        elif not rest and name in own:
            rows[name] = (getattr(cfg, name), own[name])
        else:
            raise ValueError(
                f"LatentRLConfig has no documented field {name!r}; fields: "
                f"{sorted(own) + sorted(TABLE41_SOURCES)}"
            )
    return pd.DataFrame(
        {
            "field": list(rows),
            "value": [v for v, _ in rows.values()],
            "description": [d for _, d in rows.values()],
        }
    ).set_index("field")


def run_path(out: str | os.PathLike, arm: str, seed: int, scale: str) -> Path:
    """The run file of one (arm, seed) at ``scale`` in ``out`` (the one stored, of either
    suffix, :func:`thesis_rl.core.runfiles.stored_path`):
    :func:`thesis_rl.repro.experiments.run_file`, ``<out>/<arm>_<scale>_s<seed>.json.gz``."""
    from thesis_rl.core.results import stored_path
    from thesis_rl.repro.experiments import run_file

    return stored_path(run_file(out, arm, scale, seed))  # a plain .json stored earlier, too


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
    name: str | None = None,
):
    """Train PPO on the codes of ``arm`` with ``seed``; store and return the run (a
    ``results.Run``). ``name`` replaces ``arm`` in the run file's name (another reading of one
    arm, e.g. ``vae_beta``, beside the arm's own runs).

    ``cfg`` defaults to :class:`~thesis_rl.representation.latent.LatentRLConfig` scaled to the
    active profile; its ``ppo`` counts decisions (8 frames each). The run file
    ``<out>/<arm>_<scale>_s<seed>.json`` (:func:`thesis_rl.core.results.save_run`) has one row per
    finished episode (``end_step`` in decisions, ``return``, ``length`` in decisions) and the
    per-update curve under ``meta["curve"]``. A finished run with the same configuration
    (:func:`stored_config`: a flat config of the runs stored before composition counts as its
    composed form, :func:`from_flat`) is loaded, not rerun; one with another configuration is an
    error (delete it or choose another ``out``). An interrupted run resumes from
    ``<stem>.json.ckpt``, exactly (:func:`thesis_rl.rl.ppo.train`): it gives the numbers of a run
    never interrupted, and its run file lists the updates after which it resumed under
    ``meta["resumed_at"]`` (with ``meta["exact_resume"]``; see :func:`resume_points`).
    """
    from thesis_rl.core.results import RunFileError, checkpoint_of, load_run, run_exists, save_run
    from thesis_rl.core.scale import get_scale
    from thesis_rl.repro.settings import setting
    from thesis_rl.rl.ppo import train

    scale = get_scale(scale)
    cfg = setting(f"carracing_ppo/{arm}", scale) if cfg is None else cfg
    if cfg.arm != arm:
        raise ValueError(f"cfg.arm is {cfg.arm!r} but arm is {arm!r}")
    path = run_path(out, name or arm, seed, scale)
    ckpt = checkpoint_of(path)
    if run_exists(path):
        run = load_run(path, required_columns=("end_step", "return", "length"))
        if stored_config(run, path) != cfg or run.meta.get("seed") != seed:
            raise RunFileError(
                f"{path}: a finished run of another configuration or seed; delete it or pass "
                "another out"
            )
        return run
    calibration = dict(calibration_rollouts=cfg.calibration_rollouts, state=cfg.state)
    encoder = arm_encoder(
        arm, seed, stems, cfg.latent_dim, cfg.calibration_decisions, cfg.standardise, **calibration
    )
    result = train(
        cfg.ppo_for_arm(),
        seed,
        env_fn=lambda: make_latent_env(encoder, cfg.env, cfg.stack),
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
    with another (runs of different budgets are not averaged together). A stored config is read
    with :func:`stored_config`, so the flat configs of the runs stored before
    :class:`~thesis_rl.representation.latent.LatentRLConfig` composed PPO's compare as their
    composed form.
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
            if cfg is not None and arm in cfg and stored_config(run, path) != cfg[arm]:
                diff = _differences(cfg[arm], stored_config(run, path))
                raise RunFileError(
                    f"{path}: trained with another configuration (expected, found): {diff}"
                )
            found[arm][seed] = run
    return found


# ============================================================================ the grid that decides
def grid_arm(name: str) -> tuple[str, str]:
    """The arm and PPO policy of a name of the Fig. 4.9 grid (``vae``, ``vae_beta``, ...)."""
    arm, beta = (name[: -len("_beta")], True) if name.endswith("_beta") else (name, False)
    if arm not in ARMS:
        raise ValueError(f"unknown grid arm {name!r}; arms are {ARMS}, or <arm>_beta")
    return arm, "beta" if beta else "gaussian"


def load_grid(
    out: str | os.PathLike, seeds: Mapping[str, Sequence[int]], scale: str = "paper"
) -> dict[str, dict[int, Any]]:
    """The finished runs of the Fig. 4.9 grid (``thesis-rl run ch4_fig49``) in ``out``:
    ``{name: {seed: Run}}`` for the names and seeds of ``seeds``
    (:data:`thesis_rl.repro.settings.FIG49_SEEDS`). As :func:`load_arm_runs`, a run not there
    is left out, and one that holds another arm, seed or policy than its name says is a
    :class:`thesis_rl.core.results.RunFileError`; every run must have standardised its codes
    alike (``standardise = "all"``; the blind agent's constant input has nothing to scale)."""
    from thesis_rl.core.results import RunFileError, load_run

    found: dict[str, dict[int, Any]] = {}
    for name, name_seeds in seeds.items():
        arm, policy = grid_arm(name)
        found[name] = {}
        for seed in name_seeds:
            path = run_path(out, name, seed, scale)
            if not path.exists():
                continue
            run = load_run(path, required_columns=("end_step", "return", "length"))
            cfg = stored_config(run, path)
            alike = "all" if arm != "blind" else cfg.standardise  # a constant: nothing to scale
            got = (cfg.arm, cfg.ppo.policy, cfg.standardise, run.meta.get("seed"))
            if got != (arm, policy, alike, seed):
                raise RunFileError(
                    f"{path}: holds (arm, policy, standardise, seed) {got}, expected "
                    f"{(arm, policy, alike, seed)}"
                )
            found[name][seed] = run
    return found


def encoder_groups(runs: Mapping[int, Any], last: int) -> list[np.ndarray]:
    """The final returns (:func:`final_returns`) of one grid arm's runs, one group per encoder
    they read (the model each run file names, ``meta["models"]``), in seed order; a run that
    read no trained encoder (a control's) is a group of its own."""
    groups: dict[str, list[Any]] = {}
    for seed, run in sorted(runs.items()):
        models = run.meta.get("models") or {}
        key = str(next(iter(models.values()))) if models else f"run {seed}"
        groups.setdefault(key, []).append(run)
    return [final_returns(g, last) for g in groups.values()]


def grid_arm_intervals(groups: Sequence[np.ndarray], n_boot: int = 10_000) -> dict[str, Any]:
    """One grid arm's mean final return three ways, from its ``groups``
    (:func:`encoder_groups`): ``t_encoders``, the t-interval over encoder means (the verdict's:
    three encoders are too few for a bootstrap); ``hierarchical``, encoders then runs
    resampled; ``t_runs``, every run counted as independent. None where there are too few
    groups (fewer than 2) or runs."""
    from thesis_rl.core import stats

    runs = np.concatenate(groups) if len(groups) else np.array([])
    nested = len(groups) > 1
    return {
        "t_encoders": stats.t_over_groups(list(groups)) if nested else None,
        "hierarchical": stats.hierarchical_bootstrap(list(groups), n_boot=n_boot)
        if nested
        else None,
        "t_runs": stats.t_interval(runs) if runs.size > 1 else None,
    }


def grid_difference(
    groups_a: Sequence[np.ndarray], groups_b: Sequence[np.ndarray], n_boot: int = 10_000
) -> dict[str, Any] | None:
    """Arm a minus arm b in mean final return, the same three ways as
    :func:`grid_arm_intervals` (Welch's t for the two t-intervals); None unless each arm has at
    least 2 groups."""
    from thesis_rl.core import stats

    if min(len(groups_a), len(groups_b)) < 2:
        return None
    means = [np.array([g.mean() for g in gs]) for gs in (groups_a, groups_b)]
    runs = [np.concatenate(gs) for gs in (groups_a, groups_b)]
    return {
        "t_encoders": stats.welch_t_diff(*means),
        "hierarchical": stats.hierarchical_bootstrap_diff(
            list(groups_a), list(groups_b), n_boot=n_boot
        ),
        "t_runs": stats.welch_t_diff(*runs),
    }


def encoder_summary(
    stem: str | os.PathLike, rollouts: Sequence[Mapping[str, Any]], stride: int
) -> dict[str, Any]:
    """What the closing report of a trained CarRacing encoder (``<stem>.pt``, ``<stem>.json``)
    gives: on every ``stride``-th frame of ``rollouts`` (held-out, with ``"frames"`` (T, 64, 64,
    3) uint8) the reconstruction measures of
    :func:`thesis_rl.representation.image_quality.summary`; the active latent dimensions over
    all their frames (KL above ``latent_probes.ACTIVE_KL``) and the total KL; from its
    training history, the discriminator's share of steps after the first tenth (a VAE/GAN;
    NaN for a VAE) and :func:`thesis_rl.representation.generative.plateau` (None where the
    history cannot say)."""
    from thesis_rl.core.results import load_run
    from thesis_rl.representation import image_quality as iq
    from thesis_rl.representation import latent_probes as lp
    from thesis_rl.representation.carracing import to_model_input

    model = gen.load_trained(stem)
    h = load_run(f"{stem}.json.gz").table
    x = to_model_input(np.concatenate([r["frames"][::stride] for r in rollouts]))
    rec = gen.decode(model.decoder, gen.encode(model.encoder, x))
    out: dict[str, Any] = iq.summary(x.transpose(0, 2, 3, 1), rec.transpose(0, 2, 3, 1))
    kl = lp.kl_per_dimension(model.encoder, np.concatenate([r["frames"] for r in rollouts]))
    out.update(active_dims=int((kl > lp.ACTIVE_KL).sum()), total_kl=float(kl.sum()))
    steps = np.asarray(h["step"], dtype=float)
    late = steps >= 0.1 * steps[-1]
    has_dis = "dis_updates" in h or "update_dis" in h
    out["dis_share"] = float(gen.update_shares(h)["dis"][late].mean()) if has_dis else np.nan
    try:
        out["plateau"] = gen.plateau(h)
    except (KeyError, ValueError):  # no held-out column, or too few rows (a smoke run)
        out["plateau"] = None
    out["updates"] = int(steps[-1]) + 1
    return out


def _differences(expected: LatentRLConfig, found: LatentRLConfig) -> dict[str, tuple]:
    """{dotted field: (expected, found)} where two configs differ."""
    out = {}
    for f in dataclasses.fields(expected):
        a, b = getattr(expected, f.name), getattr(found, f.name)
        if dataclasses.is_dataclass(a):
            out.update(
                {
                    f"{f.name}.{g.name}": (getattr(a, g.name), getattr(b, g.name))
                    for g in dataclasses.fields(a)
                    if getattr(a, g.name) != getattr(b, g.name)
                }
            )
        elif a != b:
            out[f.name] = (a, b)
    return out


RESUMES_FILE = "resumes.json"
"""provenance of stored runs written before exact resume, next to them in their folder: which
updates each was resumed after (:func:`resume_points`)"""
HELDOUT_STRIDE = 25
"""every 25th frame of the held-out rollouts (about 500 of 100 rollouts' 12,600) scores a
CarRacing model's training history"""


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

    from thesis_rl.core.results import RunFileError, find_runs, load_run, run_stem

    out = Path(out)
    labels: dict[str, Any] = {}
    if (out / RESUMES_FILE).is_file():
        try:
            labels = json.loads((out / RESUMES_FILE).read_text(encoding="utf-8"))["runs"]
        except (json.JSONDecodeError, KeyError, TypeError) as exc:
            raise RunFileError(f"{out / RESUMES_FILE}: not a resume record ({exc})") from exc
    found: dict[str, list[int]] = {}
    for path in find_runs(out, "*_s*"):
        meta = load_run(path).meta
        stem, plain = Path(run_stem(path)).name, Path(run_stem(path)).name + ".json"
        if "resumed_at" in meta:
            found[stem] = [int(u) for u in meta["resumed_at"]]
        elif plain in labels:  # the record names the files as they were stored, uncompressed
            found[stem] = [int(u) for u in labels[plain]["resumed_at"]]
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
    total_steps: int,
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
    """Train ``model`` for ``total_steps`` updates on the training frames of ``rollouts``; store
    it at ``out`` (``.pt`` + ``.json.gz``). ``overrides`` replaces fields of the Table 4.1
    configuration (:func:`~thesis_rl.representation.latent.carracing_model_config`).

    Resumable, exactly (:func:`thesis_rl.representation.generative.train`): ``<out>.ckpt`` is
    saved every ``checkpoint_every`` steps and picked up by a rerun of the same command, which
    then gives the weights and history of a run never interrupted; ``<out>.json.gz`` lists the
    steps at which training resumed under ``meta["resumed_at"]``. A checkpoint of other frames
    (e.g. after more rollouts were collected into ``rollouts``) is refused. With ``holdout``
    rollouts, every ``HELDOUT_STRIDE``-th of their frames scores each history row (its
    held-out reconstruction error, which
    :func:`thesis_rl.representation.generative.plateau` reads).
    """
    from thesis_rl.representation import carracing as cr

    data = FrameDataset(rollouts, holdout=holdout, train=True, max_rollouts=max_rollouts)
    cfg = carracing_model_config(model, total_steps, **overrides)
    heldout = None
    if holdout:
        frames = FrameDataset(rollouts, holdout=holdout, train=False, max_rollouts=max_rollouts)
        heldout = cr.to_model_input(frames.frames[::HELDOUT_STRIDE])
    Path(out).parent.mkdir(parents=True, exist_ok=True)
    return gen.train(
        cfg,
        data,
        seed=seed,
        run_path=f"{out}.json.gz",
        checkpoint_path=f"{out}.ckpt",
        checkpoint_every=checkpoint_every,
        progress=progress,
        scale=scale,
        command=command or portable_command(),
        heldout=heldout,
    )
