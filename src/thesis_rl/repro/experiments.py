"""The experiments the ``thesis-rl`` command line runs, one seed at a time, as sweep tasks.

Each entry of :data:`REGISTRY` names a *run function* ``fn(params, seed, out)`` (as
``"module:function"``, so a worker process or a Ray node can import it) that runs one seed
of one configuration and writes the run file ``out`` with :func:`thesis_rl.core.results.save_run`,
and a *variants* function ``scale -> {variant: params}``: the configurations of the
experiment at that scale, sized by the same :class:`~thesis_rl.core.scale.Budgets` the chapters
use. :func:`tasks` turns an experiment, a scale and seeds into :class:`~thesis_rl.repro.sweep.Task`
objects for :func:`thesis_rl.repro.sweep.run_sweep`, which skips runs already finished.

Long runs (PPO, the dSprites models, the changing mazes) checkpoint next to their run file
(``<out>.ckpt``) and resume from it; the checkpoint is removed once the run file is written.

To add an experiment, add one line to :data:`REGISTRY`, e.g. Chapter 3's grid::

    "dyna_ppo": Experiment("thesis_rl.repro.dyna_grid:run_experiment", "Ch. 3", "Dyna-PPO vs PPO", dyna_ppo_variants),
"""

from __future__ import annotations

import dataclasses
import os
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

from thesis_rl.core.scale import Budgets, check_scale, scaled
from thesis_rl.repro.sweep import Task

Variants = Callable[[str], dict[str, dict[str, Any]]]


@dataclasses.dataclass(frozen=True)
class Experiment:
    """One entry of the registry."""

    fn: str
    """``"module:function"`` run as ``fn(params, seed, out)``; writes one run file per seed"""
    where: str
    """the thesis section / book chapter it reproduces"""
    description: str
    """one line for ``thesis-rl list``"""
    variants: Variants
    """scale -> {variant name: JSON-able params of one configuration}"""
    seeds: Mapping[str, tuple[int, ...]]
    """default seeds per scale (``--seeds`` overrides)"""


# ----------------------------------------------------------------------------- helpers
def _command(name: str, params: Mapping[str, Any], seed: int) -> str:
    variant = f" --variant {params['variant']}" if "variant" in params else ""
    return f"thesis-rl run {name} --scale {params['scale']} --seeds {seed}{variant}"


def _overrides(cfg: Any, params: Mapping[str, Any]) -> dict[str, Any]:
    """The entries of ``params`` that name fields of ``cfg`` (applied after the scale's budget)."""
    fields = {f.name for f in dataclasses.fields(cfg)}
    return {k: v for k, v in params.items() if k in fields}


def _finish_checkpoint(out: Path) -> None:
    Path(f"{out}.ckpt").unlink(missing_ok=True)  # the run file now holds everything


# ----------------------------------------------------------------------------- Chapter 2: Dyna maze
def dyna_maze_variants(scale: str) -> dict[str, dict[str, Any]]:
    from thesis_rl.rl.mdp import DynaMazeExperiment

    return {f"n{n}": {"planning_steps": n} for n in DynaMazeExperiment().planning_steps}


def run_dyna_maze(params: Mapping[str, Any], seed: int, out: Path) -> None:
    """One run of tabular Dyna-Q with ``planning_steps`` n on the Dyna maze (S&B Fig. 8.2, thesis §2.2.1)."""
    from thesis_rl.core.results import save_run
    from thesis_rl.rl import mdp

    t0 = time.perf_counter()
    cfg = mdp.DynaQConfig(planning_steps=int(params["planning_steps"]))
    res = mdp.dyna_q(mdp.DYNA_MAZE, cfg, seed)
    table = {
        "episode": list(range(1, len(res.steps) + 1)),
        "steps": res.steps,
        "return": res.returns,
    }
    save_run(
        out,
        table,
        config=cfg,
        seed=seed,
        scale=params["scale"],
        wall_time_s=time.perf_counter() - t0,
        command=_command("dyna_maze", params, seed),
    )


# ----------------------------------------------------------------------------- §5.1: the flipping bandit
def bandit_variants(scale: str) -> dict[str, dict[str, Any]]:
    return {"fig5_3": {}}


def run_bandit(params: Mapping[str, Any], seed: int, out: Path) -> None:
    """Figs 5.2-5.3: every static rate and Eq. 5.1's dynamic rate, ``n_runs`` runs (common random numbers
    from ``seed``); one row per (scheme, run) with the metrics (a)-(c) of §5.1's chapter."""
    from thesis_rl.core.results import save_run
    from thesis_rl.rl import bandit

    t0 = time.perf_counter()
    cfg = scaled(bandit.BanditConfig(seed=seed), bandit.BANDIT_BUDGETS, params["scale"])
    res = bandit.train(cfg)
    m = bandit.metrics(res)
    table: dict[str, list] = {"scheme": [], "run": [], **{k: [] for k in bandit.METRICS}}
    for k, scheme in enumerate(res.schemes):
        for r in range(cfg.n_runs):
            table["scheme"].append(scheme.name)
            table["run"].append(r)
            for name in bandit.METRICS:
                table[name].append(float(m[name][k, r]))
    save_run(
        out,
        table,
        config=cfg,
        seed=seed,
        scale=params["scale"],
        wall_time_s=time.perf_counter() - t0,
        command=_command("bandit", params, seed),
    )


# ----------------------------------------------------------------------------- §5.1: the changing mazes
def maze_variants(scale: str) -> dict[str, dict[str, Any]]:
    return {"blocking": {"task": "blocking"}, "shortcut": {"task": "shortcut"}}


def run_changing_maze(params: Mapping[str, Any], seed: int, out: Path) -> None:
    """S&B Figs 8.4/8.5 with Dyna-Q, Dyna-Q+ and the entropy-adaptive step size (§5.1); runs i use seed + i.
    Checkpoints after every (agent, run) to ``<out>.ckpt``."""
    from thesis_rl.core.results import save_run
    from thesis_rl.rl import nonstationary as ns

    t0 = time.perf_counter()
    base = {"blocking": ns.BLOCKING, "shortcut": ns.SHORTCUT}[params["task"]]
    cfg = scaled(dataclasses.replace(base, seed=seed), ns.MAZE_BUDGETS, params["scale"])
    res = ns.train(cfg, checkpoint=f"{out}.ckpt", progress=False)
    table: dict[str, list] = {
        "agent": [],
        "run": [],
        "reward_before_change": [],
        "reward_after_change": [],
    }
    for a in ns.AGENTS:
        for i, (b, after) in enumerate(
            zip(res.cum_reward[a][:, cfg.change_at - 1], res.reward_after_change(a))
        ):
            table["agent"].append(a)
            table["run"].append(i)
            table["reward_before_change"].append(float(b))
            table["reward_after_change"].append(float(after))
    save_run(
        out,
        table,
        config=cfg,
        seed=seed,
        scale=params["scale"],
        wall_time_s=time.perf_counter() - t0,
        command=_command("changing_maze", params, seed),
    )
    _finish_checkpoint(out)


# ----------------------------------------------------------------------------- §2.4: PPO (Table 3.2)
PPO_BUDGETS = {
    "Pendulum-v1": Budgets(smoke=dict(total_steps=2048), book=dict(total_steps=40_960)),
    "Hopper-v5": Budgets(smoke=dict(total_steps=2048), book=dict(total_steps=16_384)),
    "Swimmer-v5": Budgets(smoke=dict(total_steps=2048), book=dict(total_steps=16_384)),
}
"""Env steps per run at each scale: the budgets of the PPO chapter (paper: ``PPOConfig().total_steps``)."""


def ppo_variants(scale: str) -> dict[str, dict[str, Any]]:
    return {env.split("-")[0].lower(): {"env_id": env} for env in PPO_BUDGETS}


def run_ppo(params: Mapping[str, Any], seed: int, out: Path) -> None:
    """PPO with Table 3.2's hyperparameters on ``env_id`` (other ``PPOConfig`` fields in ``params`` override
    the scale's budget); checkpoints to ``<out>.ckpt`` every ``checkpoint_every`` updates and resumes from it."""
    from thesis_rl.rl import ppo

    budgets = PPO_BUDGETS.get(
        params["env_id"], Budgets(smoke=dict(total_steps=2048), book=dict(total_steps=16_384))
    )
    cfg = scaled(ppo.PPOConfig(env_id=params["env_id"]), budgets, params["scale"])
    cfg = dataclasses.replace(cfg, **_overrides(cfg, params))
    ppo.train(cfg, seed, run_path=out, checkpoint_path=f"{out}.ckpt", scale=params["scale"])
    _finish_checkpoint(out)


# ----------------------------------------------------------------------------- Ch. 4: dSprites models
DSPRITES_MODELS = {
    "vae_beta1": dict(model="vae", beta=1.0),
    "vae_beta4": dict(model="vae", beta=4.0),
    "vaegan": dict(model="vaegan"),
    "vaegan_pixel": dict(model="vaegan", pixel_weight=1.0),
}
"""The four models of Chapter 4's chapter (VAE, beta-VAE, VAE/GAN and VAE/GAN with a pixel term)."""
DSPRITES_BUDGETS = Budgets(smoke=dict(steps=3, batch_size=8, log_every=1), book=dict(steps=1500))
"""Updates per model: the chapter's smoke budget, and the 1,500 steps of the stored book-scale models."""


def dsprites_variants(scale: str) -> dict[str, dict[str, Any]]:
    return {name: dict(kw) for name, kw in DSPRITES_MODELS.items()}


def run_dsprites(params: Mapping[str, Any], seed: int, out: Path) -> None:
    """Train one generative model on generated dSprites (Eq. 4.1-4.4, Algorithm 2); ``out`` is ``<stem>.json``
    and the weights go to ``<stem>.pt`` (:func:`thesis_rl.representation.generative.save_trained`)."""
    import torch

    from thesis_rl.representation import generative as gen
    from thesis_rl.representation.data import DSprites

    cfg = scaled(gen.GenerativeConfig(), DSPRITES_BUDGETS, params["scale"])
    cfg = dataclasses.replace(
        cfg, **_overrides(cfg, params)
    )  # the variant's model, beta, ... and any other field
    torch.set_num_threads(1)
    every = int(params.get("checkpoint_every", 100))
    res = gen.train(
        cfg, DSprites(), seed=seed, checkpoint=f"{out}.ckpt", checkpoint_every=every, progress=None
    )
    stem = str(out)[: -len(".json")] if str(out).endswith(".json") else str(out)
    gen.save_trained(
        res, stem, seed=seed, scale=params["scale"], command=_command("dsprites", params, seed)
    )
    _finish_checkpoint(out)


# ----------------------------------------------------------------------------- Ch. 3: Dyna-PPO
def dyna_ppo_variants(scale: str) -> dict[str, dict[str, Any]]:
    """Chapter 3's agents as ``<arm>__<env>`` variants: Table 3.1's three arms on three environments and
    Hopper's gate readings, Δs model and model-step sweep; paper scale uses the stored grid's budgets
    (:data:`thesis_rl.rl.dyna_grid.GRID_STEPS`), which ``python -m thesis_rl.repro.dyna_grid grid`` runs with its seeds."""
    from thesis_rl.repro import dyna_grid

    small = {
        "smoke": dict(total_steps=512, horizon=256, model_fit_passes=1, model_mc_iterations=4),
        "book": dict(total_steps=10 * 2048),
    }.get(scale)
    out = {}
    for env_id, arms in [(e, dyna_grid.TABLE31_ARMS) for e in dyna_grid.TABLE31_ENVS] + [
        ("Hopper-v5", dyna_grid.HOPPER_EXTRA_ARMS)
    ]:
        for arm in arms:
            steps = dyna_grid.GRID_STEPS["Hopper-v5/extra" if arm in dyna_grid.HOPPER_EXTRA_ARMS else env_id]
            out[f"{arm}__{env_id}"] = {
                **dyna_grid.ARMS[arm],
                "env_id": env_id,
                **(small or {"total_steps": steps}),
            }
    return out


# ----------------------------------------------------------------------------- the registry
REGISTRY: dict[str, Experiment] = {
    "dyna_maze": Experiment(
        "thesis_rl.repro.experiments:run_dyna_maze",
        "Ch. 2 (S&B Fig. 8.2)",
        "tabular Dyna-Q on the Dyna maze, n = 0, 5, 50 planning steps",
        dyna_maze_variants,
        {"smoke": (0, 1), "book": tuple(range(10)), "paper": tuple(range(30))},
    ),
    "ppo": Experiment(
        "thesis_rl.repro.experiments:run_ppo",
        "§2.4 (Table 3.2)",
        "PPO on Pendulum-v1, Hopper-v5, Swimmer-v5",
        ppo_variants,
        {"smoke": (0, 1), "book": (0, 1, 2), "paper": (0, 1, 2, 3, 4)},
    ),
    "dsprites": Experiment(
        "thesis_rl.repro.experiments:run_dsprites",
        "Ch. 4 (Eq. 4.1-4.4, Alg. 2)",
        "VAE, beta-VAE and VAE/GAN trained on generated dSprites",
        dsprites_variants,
        {"smoke": (0,), "book": (0,), "paper": (0,)},
    ),
    "bandit": Experiment(
        "thesis_rl.repro.experiments:run_bandit",
        "§5.1 (Figs 5.2-5.3)",
        "static vs entropy-adaptive learning rates on the flipping bandit",
        bandit_variants,
        {"smoke": (0,), "book": (0,), "paper": (0,)},
    ),
    "dyna_ppo": Experiment(
        "thesis_rl.repro.dyna_grid:run_experiment",
        "Ch. 3 (Algorithm 1, Table 3.1)",
        "PPO, Dyna-PPO and Dyna-PPO with confidence gates on Pendulum, Hopper, Swimmer",
        dyna_ppo_variants,
        {"smoke": (0,), "book": (0, 1), "paper": (0, 1, 2, 3, 4)},
    ),
    "changing_maze": Experiment(
        "thesis_rl.repro.experiments:run_changing_maze",
        "§5.1 (S&B Figs 8.4-8.5)",
        "Dyna-Q, Dyna-Q+ and the entropy-adaptive rate on the blocking and shortcut mazes",
        maze_variants,
        {"smoke": (0,), "book": (0,), "paper": (0,)},
    ),
}
"""Experiment name -> :class:`Experiment`."""


def get(name: str) -> Experiment:
    """The registered experiment ``name``; an unknown name raises ``ValueError`` listing the known ones."""
    if name not in REGISTRY:
        import difflib

        near = difflib.get_close_matches(name, list(REGISTRY), n=1)
        hint = f" (did you mean {near[0]!r}?)" if near else ""
        raise ValueError(
            f"unknown experiment {name!r}{hint}; known experiments: {', '.join(REGISTRY)}"
        )
    return REGISTRY[name]


def tasks(
    name: str,
    scale: str,
    seeds: Sequence[int] | None = None,
    out_dir: str | os.PathLike = "runs",
    variants: Sequence[str] | None = None,
) -> list[Task]:
    """The sweep tasks of experiment ``name`` at ``scale``: every variant x seed, one run file each,
    ``<out_dir>/<name>/<variant>_<scale>_s<seed>.json``."""
    exp = get(name)
    check_scale(scale)
    table = exp.variants(scale)
    chosen = list(table) if not variants else list(variants)
    unknown = [v for v in chosen if v not in table]
    if unknown:
        raise ValueError(
            f"experiment {name!r} has no variant(s) {unknown}; variants: {', '.join(table)}"
        )
    seeds = exp.seeds[scale] if seeds is None else tuple(seeds)
    for s in seeds:
        if not isinstance(s, int) or isinstance(s, bool) or s < 0:
            raise ValueError(f"seeds must be non-negative integers, got {s!r}")
    out = Path(out_dir) / name
    return [
        Task(
            exp.fn,
            int(s),
            {**table[v], "variant": v, "scale": scale},
            out / f"{v}_{scale}_s{s}.json",
        )
        for v in chosen
        for s in seeds
    ]
