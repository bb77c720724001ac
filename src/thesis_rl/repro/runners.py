"""The run functions of :data:`thesis_rl.repro.experiments.REGISTRY`: one seed of one variant each.

Each is called as ``fn(params, seed, out)`` by :mod:`thesis_rl.repro.sweep` (in a worker process or
a Ray task): ``params`` are the variant's parameters plus ``variant`` and ``scale``; the function
reads its configuration from :data:`thesis_rl.repro.settings.SETTINGS` (any other config field in
``params`` overrides it) and writes the run file ``out``. Long runs checkpoint to
``<stem>.json.ckpt`` and resume from it exactly; the checkpoint is removed once the run file is
written.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from thesis_rl.core.results import checkpoint_of, run_stem
from thesis_rl.repro.settings import ENCODER_OF_ARM, setting


# ----------------------------------------------------------------------------- helpers
def _command(name: str, params: Mapping[str, Any], seed: int) -> str:
    """The command line that runs this seed: of the experiment that made the task (``params``'
    ``experiment``, which two experiments sharing a run function tell apart), else ``name``."""
    variant = f" --variant {params['variant']}" if "variant" in params else ""
    name = params.get("experiment", name)
    return f"thesis-rl run {name} --scale {params['scale']} --seeds {seed}{variant}"


def _overrides(cfg: Any, params: Mapping[str, Any]) -> dict[str, Any]:
    """The entries of ``params`` that name fields of ``cfg``, dotted names of a composed config's
    fields included (``"ppo.total_steps"``); applied after the scale's budget with
    :func:`_with_overrides`."""
    fields = {f.name for f in dataclasses.fields(cfg)}
    return {k: v for k, v in params.items() if k.partition(".")[0] in fields}


def _with_overrides(cfg: Any, params: Mapping[str, Any]) -> Any:
    """``cfg`` with the fields that ``params`` names replaced (:func:`_overrides`)."""
    from thesis_rl.core.scale import replace_fields

    return replace_fields(cfg, _overrides(cfg, params))


def _finish_checkpoint(out: Path) -> None:
    checkpoint_of(out).unlink(missing_ok=True)  # the run file now holds everything


def _stem(out: Path) -> str:
    return run_stem(out)


def _save(
    name: str,
    out: Path,
    table,
    cfg: Any,
    params: Mapping[str, Any],
    seed: int,
    t0: float,
    extra: Mapping[str, Any] | None = None,
) -> None:
    """The run file of one run of experiment ``name``, with its command and wall time."""
    from thesis_rl.core.results import save_run

    save_run(
        out,
        table,
        config=cfg,
        seed=seed,
        scale=params["scale"],
        wall_time_s=time.perf_counter() - t0,
        command=_command(name, params, seed),
        extra=extra,
    )


# ----------------------------------------------------------------------------- Chapter 2
def run_dyna_maze(params: Mapping[str, Any], seed: int, out: Path) -> None:
    """One tabular Dyna-Q run with ``planning_steps`` n on the Dyna maze (S&B Fig. 8.2, §2.2.1)."""
    from thesis_rl.rl import mdp

    t0 = time.perf_counter()
    cfg = mdp.DynaQConfig(planning_steps=int(params["planning_steps"]))
    res = mdp.dyna_q(mdp.DYNA_MAZE, cfg, seed)
    table = {
        "episode": list(range(1, len(res.steps) + 1)),
        "steps": res.steps,
        "return": res.returns,
    }
    _save("dyna_maze", out, table, cfg, params, seed, t0)


def run_ppo(params: Mapping[str, Any], seed: int, out: Path) -> None:
    """PPO with Table 3.2's hyperparameters on ``env_id`` (other ``PPOConfig`` fields in ``params``
    override the scale's budget); checkpoints to ``<stem>.json.ckpt`` and resumes from it
    exactly."""
    from thesis_rl.rl import ppo

    cfg = _ppo_config(params)
    ppo.train(
        cfg,
        seed,
        run_path=out,
        checkpoint_path=checkpoint_of(out),
        scale=params["scale"],
        command=_command("ppo", params, seed),
    )
    _finish_checkpoint(out)


def _ppo_config(params: Mapping[str, Any]):
    from thesis_rl.repro.settings import PPO_ENVS

    env = params["env_id"]
    # an environment beyond §3.3.2's three gets Hopper's budgets
    cfg = setting(f"ppo/{env if env in PPO_ENVS else 'Hopper-v5'}", params["scale"])
    return _with_overrides(dataclasses.replace(cfg, env_id=env), params)


def run_ppo_population(params: Mapping[str, Any], seeds: list[int], outs: list[Path]) -> None:
    """:func:`run_ppo` for several seeds in one process
    (:func:`thesis_rl.rl.ppo.train_population`); the same run files and checkpoints."""
    from thesis_rl.rl import ppo

    cfg = _ppo_config(params)
    ppo.train_population(
        cfg,
        seeds,
        run_paths=outs,
        checkpoint_paths=[checkpoint_of(o) for o in outs],
        scale=params["scale"],
        progress=False,
        commands=[_command("ppo", params, s) for s in seeds],
    )
    for out in outs:
        _finish_checkpoint(out)


def run_population(params: Mapping[str, Any], seed: int, out: Path) -> None:
    """A group task of :func:`thesis_rl.repro.experiments.populations`: its population function
    on its seeds; fails unless every run file was written."""
    from thesis_rl.repro.sweep import resolve

    outs = [Path(o) for o in params["outs"]]
    resolve(params["fn"])(params["params"], list(params["seeds"]), outs)
    missing = [str(o) for o in outs if not o.exists()]
    if missing:
        raise RuntimeError(f"{params['fn']} did not write {missing}")


# ----------------------------------------------------------------------------- Chapter 3
def run_dyna_ppo(params: Mapping[str, Any], seed: int, out: Path) -> None:
    """One Dyna-PPO run of Chapter 3's grid (:func:`thesis_rl.repro.dyna_grid.run_experiment`)."""
    from thesis_rl.repro import dyna_grid

    dyna_grid.run_experiment(params, seed, out)


def run_dyna_ppo_population(params: Mapping[str, Any], seeds: list[int], outs: list[Path]) -> None:
    """:func:`run_dyna_ppo` for several seeds in one process
    (:func:`thesis_rl.repro.dyna_grid.run_population`)."""
    from thesis_rl.repro import dyna_grid

    dyna_grid.run_population(params, seeds, outs)


def run_ch3_shrinkage(params: Mapping[str, Any], seed: int, out: Path) -> None:
    """The ±1σ gate's λ curve (:mod:`thesis_rl.rl.shrinkage`) on each of ``params["envs"]``:
    the grid's run of ``arm`` (the primary model with the ±1σ gate) replayed for ``seed`` with
    a :class:`~thesis_rl.rl.shrinkage.ShrinkageProbe`, at ``paper`` scale for the deciding
    grid's budget (:data:`~thesis_rl.repro.settings.DECIDING_STEPS`), else the chapter's live
    run's, as ``ch3_grid``; one row per (env, λ). The replayed runs' per-epoch columns go to the
    meta."""
    import numpy as np

    from thesis_rl.repro.settings import ARMS, DECIDING_STEPS
    from thesis_rl.rl import dyna_ppo, gates, ppo, shrinkage

    scale = params["scale"]
    s = setting("ch3_shrinkage", scale)
    live = {k: v for k, v in setting("dyna_ppo/live", scale).items() if k != "env_id"}
    t0 = time.perf_counter()
    table: dict[str, list] = {}
    replayed = {}
    for env_id in params["envs"]:
        budget = {"total_steps": DECIDING_STEPS[env_id]} if scale == "paper" else live
        cfg = dyna_ppo.make_config(**{**ARMS[s["arm"]], "env_id": env_id, **budget})
        probe = shrinkage.ShrinkageProbe(dyna_ppo.make_hook(cfg, seed))
        ppo.train(cfg.ppo, seed, extra_transitions=probe, progress=False, scale=scale)
        curve = shrinkage.lambda_curve(
            probe.epochs,
            probe.lambdas,
            n_keep=cfg.model_steps,
            max_rejections=cfg.max_rejections,
            draws=int(s["mc_draws"]),
            skip=int(s["skip"]),
            seed=seed,
        )
        obs_dim = probe.hook.check.obs_dim
        curve["gaussian_pass"] = np.full(len(probe.lambdas), gates.gaussian_all_dims(1.0, obs_dim))
        curve["dims"] = np.full(len(probe.lambdas), obs_dim)
        for k, v in {"env": [env_id] * len(probe.lambdas), **curve}.items():
            table.setdefault(k, []).extend(list(v))
        keep = ("real_reward_sum", "sim_skipped", "pilot_accept_k1", "err1_model", "onestep_error")
        replayed[env_id] = {k: list(map(float, probe.hook.log[k])) for k in keep}
    cfg_out = {**s, "envs": list(params["envs"]), "lambdas": list(shrinkage.LAMBDAS)}
    _save("ch3_shrinkage", out, table, cfg_out, params, seed, t0, extra={"replayed": replayed})


# ----------------------------------------------------------------------------- Chapter 4
def run_dsprites(params: Mapping[str, Any], seed: int, out: Path) -> None:
    """Train one generative model on generated dSprites (Eq. 4.1-4.4, Algorithm 2); ``out`` is
    ``<stem>.json.gz`` and the weights go to ``<stem>.pt``
    (:func:`thesis_rl.representation.generative.save_trained`)."""
    _train_dsprites(f"dsprites/{params['setting']}", "dsprites", params, seed, out)


def run_dsprites_locatello(params: Mapping[str, Any], seed: int, out: Path) -> None:
    """Train one model of the known-result check (Locatello et al.'s recipe,
    :data:`~thesis_rl.repro.recipes.LOCATELLO_DSPRITES`), recording its MIG against steps
    (:data:`~thesis_rl.repro.recipes.MIG_TRACE`, into the run file's ``meta.evaluations``). As
    it goes, ``<stem>.progress.json.gz`` holds the curve so far: a run file of its own, marked
    unfinished, which the chapter reads while the run is not done."""
    from thesis_rl.core.results import save_run
    from thesis_rl.representation.data import DSprites
    from thesis_rl.representation.known_result import mig_trace
    from thesis_rl.repro.settings import MIG_TRACE

    trace = {**MIG_TRACE, **params.get("trace", {})}
    cfg = _with_overrides(
        setting(f"dsprites_locatello/{params['setting']}", params["scale"]), params
    )
    progress = Path(f"{_stem(out)}.progress.json.gz")

    def store(evaluations: dict) -> None:
        save_run(
            progress,
            evaluations,
            config={"total_steps": cfg.total_steps, "trace": trace, "setting": params["setting"]},
            seed=seed,
            scale=params["scale"],
            command=_command("dsprites_locatello", params, seed),
            extra={"finished": False, "done_steps": int(evaluations["step"][-1])},
        )

    score = mig_trace(DSprites(), trace["samples"], trace["bins"], trace["seed"])
    params = {"checkpoint_every": 1000, **params}  # a checkpoint every ~80 s of a 300k-step run
    _train_dsprites(
        cfg,
        "dsprites_locatello",
        params,
        seed,
        out,
        evaluate=score,
        evaluate_every=trace["every"],
        on_evaluation=store,
    )
    for done in (progress, Path(f"{_stem(out)}.progress.json")):  # a plain one of older code
        done.unlink(missing_ok=True)  # the run file holds the whole curve now


def _train_dsprites(
    cfg: Any, name: str, params: Mapping[str, Any], seed: int, out: Path, **hooks: Any
) -> None:
    """Train the dSprites model of setting ``cfg`` (a name of SETTINGS, or the config itself)
    on one thread, checkpointing every ``params["checkpoint_every"]`` updates (100)."""
    import torch

    from thesis_rl.representation import generative as gen
    from thesis_rl.representation.data import DSprites

    if isinstance(cfg, str):
        cfg = _with_overrides(setting(cfg, params["scale"]), params)
    torch.set_num_threads(1)
    every = int(params.get("checkpoint_every", 100))
    gen.train(
        cfg,
        DSprites(),
        seed=seed,
        run_path=out,
        checkpoint_path=checkpoint_of(out),
        checkpoint_every=every,
        scale=params["scale"],
        command=_command(name, params, seed),
        **hooks,
    )
    _finish_checkpoint(out)


SCORED_DSPRITES = ("vae_beta1", "vae_beta4", "vaegan")
"""the variants of ``thesis-rl run dsprites`` whose stored ``book`` models
(``data/dsprites/<variant>_book_s0``) ``dsprites_metrics`` scores"""


def run_dsprites_metrics(params: Mapping[str, Any], seed: int, out: Path) -> None:
    """The four disentanglement metrics (§4.4) of the stored dSprites models and the sanity
    encoders for one metric seed: one row per representation, each model named by its variant
    (:data:`SCORED_DSPRITES`); the Higgins classifier's curves go to the run file's meta.
    ``params["models"]`` may name other model stems: a list (each then named by its file name)
    or a mapping from names to stems."""
    import torch

    from thesis_rl.core.results import project_root
    from thesis_rl.representation import disentanglement as dis
    from thesis_rl.representation.data import DSprites
    from thesis_rl.representation.generative import load_trained
    from thesis_rl.repro.experiments import run_file

    torch.set_num_threads(1)
    if isinstance(params.get("models"), Mapping):  # stems relative to the checkout, or absolute
        named = {str(k): str(s) for k, s in params["models"].items()}
    elif params.get("models"):
        named = {Path(s).name: str(s) for s in params["models"]}
    else:
        store = project_root() / "data" / "dsprites"
        named = {v: _stem(run_file(store, v, "book", 0)) for v in SCORED_DSPRITES}
    stems = list(named.values())
    cfg = _with_overrides(setting("dsprites/metrics", params["scale"]), params)
    data = DSprites()
    models = {name: load_trained(project_root() / s) for name, s in named.items()}
    reps, image_reps = dis.standard_representations(models, data.factor_sizes)
    t0 = time.perf_counter()
    scores, curves = dis.evaluate_seeds(
        reps, cfg, data.factor_sizes, data, image_reps, seeds=range(seed, seed + 1)
    )
    _save(
        "dsprites_metrics",
        out,
        scores,
        cfg,
        params,
        seed,
        t0,
        extra={"models": list(stems), "curves": curves},
    )


def run_carracing_rollouts(params: Mapping[str, Any], seed: int, out: Path) -> None:
    """Random-policy CarRacing rollouts (§4.3.1) into the folder ``<stem>/`` (one shard each,
    resumable); the run file holds the collection's statistics."""
    import json

    from thesis_rl.representation import carracing as cr

    sizes = setting("carracing/rollouts", params["scale"])
    t0 = time.perf_counter()
    summary = cr.collect(int(sizes["rollouts"]), _stem(out), seed=seed, workers=1, progress=False)
    stats = {k: v for k, v in summary.items() if isinstance(v, int | float)}
    _save(
        "carracing_rollouts",
        out,
        {k: [v] for k, v in stats.items()},
        sizes,
        params,
        seed,
        t0,
        extra={"shards": Path(_stem(out)).name, "summary": json.loads(json.dumps(summary))},
    )


def _rollouts_for(params: Mapping[str, Any], out: Path) -> tuple[Path, dict[str, Any]]:
    """The rollout folder a CarRacing model trains on: ``params["rollouts"]``, else the output of
    ``thesis-rl run carracing_rollouts`` beside this run; at smoke scale the stored held-out
    rollouts (two of them) so that the model trains in seconds without a collection."""
    from thesis_rl.core.results import project_root
    from thesis_rl.repro.experiments import run_file

    if params.get("rollouts"):
        return Path(params["rollouts"]), {
            k: params[k] for k in ("holdout", "max_rollouts") if k in params
        }
    if params["scale"] == "smoke":
        return project_root() / "data" / "carracing" / "heldout", dict(holdout=0, max_rollouts=2)
    sizes = setting("carracing/rollouts", params["scale"])
    store = out.parent.parent / "carracing_rollouts"
    folder = Path(_stem(run_file(store, "random_policy", params["scale"], 0)))
    book = Path(_stem(run_file(store, "random_policy", "book", 0)))
    if not folder.is_dir() and params["scale"] == "paper" and book.is_dir():
        folder = book  # the paper scale collects the same rollouts as the book scale
    return folder, dict(holdout=int(sizes["holdout"]))


def run_carracing_model(params: Mapping[str, Any], seed: int, out: Path) -> None:
    """Train §4.3.1's VAE or VAE/GAN on rollout frames; stores ``<stem>.pt`` and ``<stem>.json``."""
    from thesis_rl.representation.latent import carracing_model_config
    from thesis_rl.repro import latent_runs

    cfg = _with_overrides(setting(f"carracing/{params['setting']}", params["scale"]), params)
    table41 = dataclasses.asdict(carracing_model_config(cfg.model, cfg.total_steps))
    changed = {k: v for k, v in dataclasses.asdict(cfg).items() if table41[k] != v}
    rollouts, data_kw = _rollouts_for(params, out)
    latent_runs.train_model(
        cfg.model,
        rollouts,
        cfg.total_steps,
        _stem(out),
        seed=seed,
        scale=params["scale"],
        command=_command("carracing_models", params, seed),
        **data_kw,
        **changed,
    )
    Path(f"{_stem(out)}.ckpt").unlink(missing_ok=True)  # the model's checkpoint (train_model)


def _encoder_stem(store: Path, model: str, seed: int, scale: str) -> str:
    """The stem of the encoder that PPO seed ``seed`` reads: training seed ``seed`` mod the
    number of encoder seeds, at ``scale`` (its smoke and book runs: seed 0)."""
    from thesis_rl.repro.experiments import REGISTRY, run_file

    seeds = REGISTRY["ch4_encoders"].default_seeds(scale, model)
    stem = _stem(run_file(store, model, scale, seeds[seed % len(seeds)]))
    if not Path(f"{stem}.pt").exists():
        raise FileNotFoundError(
            f"{stem}.pt: the encoder is not trained yet (thesis-rl run ch4_encoders --scale "
            f"{scale} --out-dir {store.parent})"
        )
    return stem


def run_carracing_ppo(params: Mapping[str, Any], seed: int, out: Path) -> None:
    """PPO on one arm's frozen codes (Fig. 4.9); the stored models
    (:data:`~thesis_rl.representation.latent.MODEL_STEMS`) unless ``params["stems"]`` names
    others. ``params`` may override a field of the arm's config, nested ones by dotted name
    (``"ppo.total_steps"``). The run file is
    :func:`~thesis_rl.repro.latent_runs.run_path` in ``out``'s
    folder, which is ``out`` itself."""
    from thesis_rl.core.results import project_root
    from thesis_rl.representation.latent import MODEL_STEMS
    from thesis_rl.repro import latent_runs

    arm = params["arm"]
    cfg = _with_overrides(setting(f"carracing_ppo/{arm}", params["scale"]), params)
    stems = params.get("stems") or {k: project_root() / v for k, v in MODEL_STEMS.items()}
    if params.get("encoders"):  # the encoder grid beside this one: PPO seed s reads seed s mod 3
        store, stems = out.parent.parent / params["encoders"], {}
        if arm in ENCODER_OF_ARM:  # the controls read no encoder
            stems[arm] = _encoder_stem(store, ENCODER_OF_ARM[arm], seed, params["scale"])
    latent_runs.run_arm(
        arm,
        seed,
        cfg,
        out=out.parent,
        stems=stems,
        scale=params["scale"],
        progress=False,
        command=_command("carracing_ppo", params, seed),
        name=params.get("variant"),  # a reading of an arm (vae_beta) files under its own name
    )
    _finish_checkpoint(out)


# ----------------------------------------------------------------------------- §5.1
def run_bandit(params: Mapping[str, Any], seed: int, out: Path) -> None:
    """Figs 5.2-5.3: every static rate and Eq. 5.1's dynamic rate, ``runs`` runs (common random
    numbers from ``seed``); one row per (scheme, run) with the metrics (a)-(c) of §5.1's chapter."""
    from thesis_rl.rl import bandit

    t0 = time.perf_counter()
    cfg = dataclasses.replace(setting("bandit", params["scale"]), seed=seed)
    res = bandit.train(cfg)
    m = bandit.metrics(res)
    table: dict[str, list] = {"scheme": [], "run": [], **{k: [] for k in bandit.METRICS}}
    for k, scheme in enumerate(res.schemes):
        for r in range(cfg.runs):
            table["scheme"].append(scheme.name)
            table["run"].append(r)
            for name in bandit.METRICS:
                table[name].append(float(m[name][k, r]))
    _save("bandit", out, table, cfg, params, seed, t0)


def run_changing_maze(params: Mapping[str, Any], seed: int, out: Path) -> None:
    """S&B Figs 8.4/8.5 with Dyna-Q, Dyna-Q+ and the entropy-adaptive step size (§5.1); runs i use
    seed + i. Checkpoints after every (agent, run) to ``<stem>.json.ckpt``."""
    from thesis_rl.rl import nonstationary as ns

    cfg = dataclasses.replace(setting(f"maze/{params['task']}", params["scale"]), seed=seed)
    ns.train(
        cfg,
        run_path=out,
        checkpoint_path=checkpoint_of(out),
        progress=False,
        scale=params["scale"],
        command=_command("changing_maze", params, seed),
    )
    _finish_checkpoint(out)
