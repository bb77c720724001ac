"""One source for every experiment's settings, and the registry the ``thesis-rl`` command runs.

:data:`SETTINGS` holds each experiment's configuration (the thesis's values, i.e. ``paper``) and
its smaller per-scale budgets; the chapters, the benchmarks and the command line read them with
:func:`setting` and never copy a number::

    cfg = setting("ppo/Hopper-v5")            # PPOConfig at $THESIS_RL_SCALE
    cfg = setting("bandit", "paper")          # the thesis's budget

:data:`REGISTRY` names what ``thesis-rl run NAME`` runs: a *run function* ``fn(params, seed,
out)`` (``"module:function"``, so a worker process or a Ray node can import it, all in
:mod:`thesis_rl.repro.runners`) that runs one seed of one variant and writes the run file
``out``, and a *variants* function ``scale -> {variant: params}`` built from :data:`SETTINGS`.
:func:`tasks` turns an experiment, a scale and seeds into :class:`~thesis_rl.repro.sweep.Task`
objects for :func:`thesis_rl.repro.sweep.run_sweep`, which skips runs already finished.

Every run file, whether written by ``thesis-rl run`` or stored under ``data/``, is named by
:func:`run_file`: ``<folder>/<variant>_<scale>_s<seed>.json``, where the folder is
``<out-dir>/<experiment>`` (``data/dyna_ppo`` for the stored Chapter 3 grid, for example).
Long runs checkpoint next to their run file (``<run file>.ckpt``) and resume from it exactly;
the checkpoint is removed once the run file is written.

To add an experiment, add its settings to :data:`SETTINGS`, a run function to
:mod:`thesis_rl.repro.runners` and one entry to :data:`REGISTRY`.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

from thesis_rl.core.scale import SCALES, Budgets, check_scale, get_scale, scaled
from thesis_rl.repro.sweep import Task

Variants = Callable[[str], dict[str, dict[str, Any]]]


# ============================================================================ settings
@dataclasses.dataclass(frozen=True)
class Setting:
    """One experiment's configuration at the thesis's values and its per-scale budgets."""

    make: Callable[[], Any]
    """builds the ``paper`` configuration: a config dataclass or a dict of parameters"""
    budgets: Budgets
    """the smaller ``smoke`` and ``book`` budgets (fields of the configuration)"""
    where: str
    """the thesis section it reproduces"""
    seeds: Mapping[str, tuple[int, ...]] | None = None
    """seeds per scale, where the chapter runs several"""

    def config(self, scale: str | None = None) -> Any:
        base = self.make()
        if isinstance(base, dict):  # parameters of a factory such as dyna_ppo.make_config
            return {**base, **self.budgets.for_scale(scale)}
        return scaled(base, self.budgets, scale)


def _lazy(module: str, name: str, **kwargs: Any) -> Callable[[], Any]:
    """A factory that imports ``module`` only when the setting is used (the CLI starts fast)."""

    def make() -> Any:
        import importlib

        return getattr(importlib.import_module(module), name)(**kwargs)

    return make


def _maze(task: str) -> Callable[[], Any]:
    def make() -> Any:
        from thesis_rl.rl import nonstationary as ns

        return {"blocking": ns.BLOCKING, "shortcut": ns.SHORTCUT}[task]

    return make


PPO_ENVS = ("Pendulum-v1", "Hopper-v5", "Swimmer-v5")
"""The environments of §3.3.2 (and of the PPO chapter)."""
LATENT_ARMS = ("vae", "vaegan", "random", "state")
"""Fig. 4.9's encoder arms (:data:`thesis_rl.representation.latent.ARMS`)."""
_TABULAR = Budgets(smoke=dict(runs=2), book=dict(runs=10), paper={})
_DSPRITES_SMOKE = dict(steps=3, batch_size=8, log_every=1)
_GEN = "thesis_rl.representation.generative"
_CARRACING_MODELS = "thesis_rl.representation.latent"

SETTINGS: dict[str, Setting] = {
    # ---------------------------------------------------------------- Chapter 2
    "dyna_maze": Setting(
        _lazy("thesis_rl.rl.mdp", "DynaMazeExperiment"), _TABULAR, "§2.2.1 (S&B Fig. 8.2)"
    ),
    "q_learning_maze": Setting(
        _lazy("thesis_rl.rl.mdp", "DynaMazeExperiment", planning_steps=(0,)),
        _TABULAR,
        "§2.2.1 (Q-learning, n = 0)",
    ),
    **{
        f"ppo/{env}": Setting(
            _lazy("thesis_rl.rl.ppo", "PPOConfig", env_id=env),
            Budgets(
                smoke=dict(total_steps=2048),
                book=dict(total_steps=40_960 if env == "Pendulum-v1" else 16_384),
            ),
            "§2.1.7 (Table 3.2)",
        )
        for env in PPO_ENVS
    },
    "ppo/one_update": Setting(
        _lazy("thesis_rl.rl.ppo", "PPOConfig", env_id="Pendulum-v1"),
        Budgets(
            smoke=dict(total_steps=256, horizon=256),
            book=dict(total_steps=2048),
            paper=dict(total_steps=2048),
        ),
        "Eq. 2.12 (one PPO update)",
    ),
    "digits_vae": Setting(
        _lazy("thesis_rl.representation.generative_toys", "DigitsVAEConfig"),
        Budgets(smoke=dict(epochs=3), book={}),
        "§2.3 (Kingma & Welling)",
    ),
    "mixture_gan": Setting(
        _lazy("thesis_rl.representation.generative_toys", "MixtureGANConfig"),
        Budgets(
            smoke=dict(steps=60, snapshots=(0, 20, 60)),
            book=dict(steps=1500, snapshots=(0, 100, 400, 1500)),
        ),
        "§2.3 (Goodfellow et al.)",
    ),
    "bimodal": Setting(
        _lazy("thesis_rl.representation.generative_toys", "BimodalConfig"),
        Budgets(smoke=dict(steps=60), book=dict(steps=800, batch_size=128)),
        "§2.3 (Fig. 2.11)",
        seeds={"smoke": (0, 1), "book": (0, 1, 2), "paper": (0, 1, 2, 3, 4)},
    ),
    # ---------------------------------------------------------------- Chapter 3
    "dyna_ppo/live": Setting(
        lambda: dict(env_id="Pendulum-v1", total_steps=10 * 2048),
        Budgets(
            smoke=dict(
                total_steps=512,
                horizon=256,
                minibatch_size=16,
                model_fit_passes=1,
                model_mc_iterations=4,
            ),
            book={},
        ),
        "§3.3.2 (the chapter's live run)",
        seeds={"smoke": (0,), "book": (0, 1), "paper": (0, 1)},
    ),
    "dyna_ppo/gate_reference": Setting(
        lambda: dict(steps=2048),
        Budgets(smoke=dict(steps=256), book={}),
        "§3.2.4 (random-policy states for the gates' reference rates)",
    ),
    # ---------------------------------------------------------------- Chapter 4: dSprites
    # book: the budgets of the stored models in data/dsprites (their run files name the command)
    "dsprites/vae_beta1": Setting(
        _lazy(_GEN, "GenerativeConfig", model="vae", beta=1.0),
        Budgets(smoke=_DSPRITES_SMOKE, book=dict(steps=8000, lr=5e-4)),
        "§4.2 (VAE, Eq. 4.1)",
    ),
    "dsprites/vae_beta4": Setting(
        _lazy(_GEN, "GenerativeConfig", model="vae", beta=4.0),
        Budgets(smoke=_DSPRITES_SMOKE, book=dict(steps=8000, lr=5e-4)),
        "§4.2 (β-VAE, Eq. 4.2)",
    ),
    "dsprites/vaegan": Setting(
        _lazy(_GEN, "GenerativeConfig", model="vaegan"),
        Budgets(smoke=_DSPRITES_SMOKE, book=dict(steps=6000, lr=3e-4)),
        "§4.2 (VAE/GAN, Eq. 4.3-4.4, Algorithm 2)",
    ),
    "dsprites/vaegan_pixel": Setting(
        _lazy(_GEN, "GenerativeConfig", model="vaegan", pixel_weight=1.0),
        Budgets(smoke=_DSPRITES_SMOKE, book=dict(steps=6000, lr=3e-4)),
        "Algorithm 2 (a second reading: an extra pixel term)",
    ),
    "dsprites/metrics": Setting(
        _lazy("thesis_rl.representation.disentanglement", "MetricConfig"),
        Budgets(
            smoke=dict(
                higgins_pairs=2,
                higgins_train=40,
                higgins_eval=20,
                higgins_epochs=20,
                factorvae_batch=8,
                factorvae_train=20,
                factorvae_eval=10,
                n_samples=200,
                dci_trees=3,
                seeds=2,
            ),
            book=dict(
                higgins_pairs=16,
                higgins_train=250,
                higgins_eval=100,
                factorvae_batch=32,
                factorvae_train=100,
                factorvae_eval=60,
                n_samples=2000,
                dci_trees=30,
            ),
        ),
        "§4.4 (Higgins et al., FactorVAE, MIG, DCI)",
    ),
    # ---------------------------------------------------------------- Chapter 4: CarRacing
    "carracing/rollouts": Setting(
        lambda: dict(rollouts=2000, holdout=100),
        Budgets(smoke=dict(rollouts=2, holdout=1), book={}),
        "§4.3.1 (random-policy rollouts)",
    ),
    **{
        f"carracing/{model}": Setting(
            _lazy(_CARRACING_MODELS, "carracing_model_config", model=model, steps=470_000),
            # paper: about 200 passes over the 1,900 training rollouts (Table 4.1)
            Budgets(smoke=dict(steps=3, batch_size=8, log_every=1), book=dict(steps=4000)),
            "§4.3.1 (Table 4.1)",
        )
        for model in ("vae", "vaegan")
    },
    **{
        f"carracing_ppo/{arm}": Setting(
            _lazy(_CARRACING_MODELS, "LatentRLConfig", arm=arm),
            Budgets(
                smoke=dict(
                    decisions=32,
                    horizon=16,
                    minibatch_size=8,
                    update_epochs=1,
                    max_episode_steps=64,
                    calibration_decisions=2,
                ),
                book=dict(decisions=100_000),
            ),
            "§4.3.2 (Fig. 4.9, Table 4.1)",
        )
        for arm in LATENT_ARMS
    },
    "carracing/forward": Setting(
        _lazy("thesis_rl.representation.latent_forward", "ForwardModelConfig"),
        Budgets(smoke=dict(steps=5, seq_len=4, batch_size=4), book=dict(steps=800)),
        "§5.2 (Figs 5.4-5.5)",
    ),
    # ---------------------------------------------------------------- Chapter 5
    "bandit": Setting(
        _lazy("thesis_rl.rl.bandit", "BanditConfig"),
        Budgets(smoke=dict(n_runs=5), book=dict(n_runs=300), paper={}),
        "§5.1 (Figs 5.2-5.3)",
    ),
    **{
        f"maze/{task}": Setting(
            _maze(task),
            Budgets(smoke=dict(runs=2), book=dict(runs=50), paper={}),
            "§5.1 (S&B Figs 8.4-8.5)",
        )
        for task in ("blocking", "shortcut")
    },
}
"""Every experiment's settings by name; :func:`setting` applies the scale."""


def setting(name: str, scale: str | None = None) -> Any:
    """The setting ``name`` of :data:`SETTINGS` at ``scale`` (default: ``$THESIS_RL_SCALE``)."""
    if name not in SETTINGS:
        import difflib

        near = difflib.get_close_matches(name, list(SETTINGS), n=1)
        hint = f" (did you mean {near[0]!r}?)" if near else ""
        raise ValueError(f"unknown setting {name!r}{hint}; settings: {', '.join(SETTINGS)}")
    return SETTINGS[name].config(scale)


def seeds(name: str, scale: str | None = None) -> tuple[int, ...]:
    """The seeds the chapter runs for setting ``name`` at ``scale``."""
    s = SETTINGS[name].seeds
    if s is None:
        raise ValueError(f"setting {name!r} names no seeds")
    return s[get_scale(scale)]


# ============================================================================ the registry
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
    variant_seeds: Callable[[str, str], tuple[int, ...]] | None = None
    """``(scale, variant) -> seeds`` where variants differ (overrides ``seeds``)"""

    def default_seeds(self, scale: str, variant: str) -> tuple[int, ...]:
        if self.variant_seeds is not None:
            return self.variant_seeds(scale, variant)
        return self.seeds[scale]


def _names(prefix: str) -> list[str]:
    return [k.split("/", 1)[1] for k in SETTINGS if k.startswith(prefix + "/")]


def dyna_maze_variants(scale: str) -> dict[str, dict[str, Any]]:
    return {f"n{n}": {"planning_steps": n} for n in setting("dyna_maze", scale).planning_steps}


def ppo_variants(scale: str) -> dict[str, dict[str, Any]]:
    return {env.split("-")[0].lower(): {"env_id": env} for env in PPO_ENVS}


def dsprites_variants(scale: str) -> dict[str, dict[str, Any]]:
    return {name: {"setting": name} for name in _names("dsprites") if name != "metrics"}


# ---------------------------------------------------------------- Chapter 3's grid (§3.3)
ARMS: dict[str, dict[str, Any]] = {
    # Table 3.1 / Fig. 3.5 (§3.3.2) and the ablation of Fig. 3.6 (§3.3.3)
    "ppo": {"model_steps": 0},
    "dyna": {"gate": "none"},
    "dyna_ci": {"gate": "centred", "gate_k": 1.0},
    # readings of the gate, and the controls (Hopper)
    "ci_k2": {"gate": "centred", "gate_k": 2.0},
    "ci_k3": {"gate": "centred", "gate_k": 3.0},
    "literal": {"gate": "literal"},
    "uncertainty": {"gate": "uncertainty"},
    "ensemble": {"gate": "ensemble"},
    "random": {"gate": "random"},
    # the Δs reading of the transition model (PETS/MBPO) against the thesis's s'
    "dyna_delta": {"gate": "none", "target": "delta"},
    "dyna_ci_delta": {"gate": "centred", "gate_k": 1.0, "target": "delta"},
    # the model-step sweep of §3.3.2, with the ±1σ gate (N = 128 is "dyna_ci")
    **{f"ci_n{n}": {"gate": "centred", "gate_k": 1.0, "model_steps": n} for n in (16, 32, 64, 256)},
}
"""Named settings of the stored grid: the arm name is the first part of every run file's name."""

TABLE31_ARMS = ("ppo", "dyna", "dyna_ci")
TABLE31_ENVS = ("Pendulum-v1", "Hopper-v5", "Swimmer-v5")
HOPPER_EXTRA_ARMS = (
    "random",
    "literal",
    "ci_k2",
    "ci_k3",
    "uncertainty",
    "ensemble",
    "dyna_delta",
    "dyna_ci_delta",
    "ci_n16",
    "ci_n32",
    "ci_n64",
    "ci_n256",
)
GRID_STEPS = {
    "Pendulum-v1": 100_000,
    "Hopper-v5": 200_000,
    "Swimmer-v5": 200_000,
    "Hopper-v5/extra": 100_000,
}
"""Environment steps per stored run (ours: the thesis gives no budget). The Hopper readings run 100k
steps: nothing in a run depends on its length, so they compare exactly with the first 100k steps
(48 epochs) of the 200k Table 3.1 runs of the same seeds."""
GRID_SEEDS = {"table31": tuple(range(5)), "extra": tuple(range(3))}


def dyna_ppo_variants(scale: str) -> dict[str, dict[str, Any]]:
    """The grid's runs as ``<arm>__<env>`` variants of the ``dyna_ppo`` experiment: Table 3.1's
    three arms on three environments, then Hopper's gate readings, Δs model and model-step sweep.
    At ``paper`` scale the stored grid's budgets (:data:`GRID_STEPS`), at ``book`` and ``smoke``
    those of the chapter's live run (:data:`thesis_rl.repro.experiments.SETTINGS`
    ``"dyna_ppo/live"``)."""
    live = setting("dyna_ppo/live", scale)
    small = {k: v for k, v in live.items() if k != "env_id"}
    out = {}
    for env_id, arms in [(e, TABLE31_ARMS) for e in TABLE31_ENVS] + [
        ("Hopper-v5", HOPPER_EXTRA_ARMS)
    ]:
        for arm in arms:
            steps = GRID_STEPS["Hopper-v5/extra" if arm in HOPPER_EXTRA_ARMS else env_id]
            budget = {"total_steps": steps} if scale == "paper" else small
            out[f"{arm}__{env_id}"] = {**ARMS[arm], "env_id": env_id, **budget}
    return out


def dyna_ppo_seeds(scale: str, variant: str) -> tuple[int, ...]:
    """One variant's seeds: at ``paper`` scale 5 for Table 3.1's arms, 3 for Hopper's readings."""
    if scale != "paper":
        return {"smoke": (0,), "book": (0, 1)}[scale]
    arm = variant.split("__")[0]
    return GRID_SEEDS["extra" if arm in HOPPER_EXTRA_ARMS else "table31"]


REGISTRY: dict[str, Experiment] = {
    "dyna_maze": Experiment(
        "thesis_rl.repro.runners:run_dyna_maze",
        "Ch. 2 (S&B Fig. 8.2)",
        "tabular Dyna-Q on the Dyna maze, n = 0, 5, 50 planning steps",
        dyna_maze_variants,
        {"smoke": (0, 1), "book": tuple(range(10)), "paper": tuple(range(30))},
    ),
    "ppo": Experiment(
        "thesis_rl.repro.runners:run_ppo",
        "§2.1.7 (Table 3.2)",
        "PPO on Pendulum-v1, Hopper-v5, Swimmer-v5",
        ppo_variants,
        {"smoke": (0, 1), "book": (0, 1, 2), "paper": (0, 1, 2, 3, 4)},
    ),
    "dyna_ppo": Experiment(
        "thesis_rl.repro.runners:run_dyna_ppo",
        "Ch. 3 (Algorithm 1, Table 3.1)",
        "PPO, Dyna-PPO and Dyna-PPO with confidence gates on Pendulum, Hopper, Swimmer",
        dyna_ppo_variants,
        {"smoke": (0,), "book": (0, 1), "paper": (0, 1, 2, 3, 4)},
        variant_seeds=dyna_ppo_seeds,
    ),
    "dsprites": Experiment(
        "thesis_rl.repro.runners:run_dsprites",
        "Ch. 4 (Eq. 4.1-4.4, Alg. 2)",
        "VAE, beta-VAE and VAE/GAN trained on generated dSprites",
        dsprites_variants,
        {"smoke": (0,), "book": (0,), "paper": (0,)},
    ),
    "dsprites_metrics": Experiment(
        "thesis_rl.repro.runners:run_dsprites_metrics",
        "§4.4 (Fig. 4.11)",
        "Higgins, FactorVAE, MIG and DCI scores of the stored dSprites models, "
        "one metric seed a run",
        lambda scale: {"stored_models": {}},
        {"smoke": (0, 1), "book": tuple(range(10)), "paper": tuple(range(10))},
    ),
    "carracing_rollouts": Experiment(
        "thesis_rl.repro.runners:run_carracing_rollouts",
        "§4.3.1",
        "random-policy CarRacing-v3 rollouts (64 x 64 frames, car state) for the encoders",
        lambda scale: {"random_policy": {}},
        {"smoke": (0,), "book": (0,), "paper": (0,)},
    ),
    "carracing_models": Experiment(
        "thesis_rl.repro.runners:run_carracing_model",
        "§4.3.1 (Table 4.1)",
        "VAE and VAE/GAN trained on the CarRacing rollouts' frames",
        lambda scale: {m: {"setting": m} for m in ("vae", "vaegan")},
        {"smoke": (0,), "book": (0,), "paper": (0,)},
    ),
    "carracing_ppo": Experiment(
        "thesis_rl.repro.runners:run_carracing_ppo",
        "§4.3.2 (Fig. 4.9)",
        "PPO on frozen VAE, VAE/GAN, random-encoder codes and the car's state",
        lambda scale: {arm: {"arm": arm} for arm in LATENT_ARMS},
        {"smoke": (0,), "book": (0, 1, 2), "paper": (0, 1, 2)},
    ),
    "bandit": Experiment(
        "thesis_rl.repro.runners:run_bandit",
        "§5.1 (Figs 5.2-5.3)",
        "static vs entropy-adaptive learning rates on the flipping bandit",
        lambda scale: {"fig5_3": {}},
        {"smoke": (0,), "book": (0,), "paper": (0,)},
    ),
    "changing_maze": Experiment(
        "thesis_rl.repro.runners:run_changing_maze",
        "§5.1 (S&B Figs 8.4-8.5)",
        "Dyna-Q, Dyna-Q+ and the entropy-adaptive rate on the blocking and shortcut mazes",
        lambda scale: {task: {"task": task} for task in _names("maze")},
        {"smoke": (0,), "book": (0,), "paper": (0,)},
    ),
}
"""Experiment name -> :class:`Experiment`."""


def get(name: str) -> Experiment:
    """The registered experiment ``name``; unknown names raise ``ValueError`` listing known ones."""
    if name not in REGISTRY:
        import difflib

        near = difflib.get_close_matches(name, list(REGISTRY), n=1)
        hint = f" (did you mean {near[0]!r}?)" if near else ""
        raise ValueError(
            f"unknown experiment {name!r}{hint}; known experiments: {', '.join(REGISTRY)}"
        )
    return REGISTRY[name]


def run_file(folder: str | os.PathLike, variant: str, scale: str, seed: int) -> Path:
    """The one naming scheme of run files: ``<folder>/<variant>_<scale>_s<seed>.json``."""
    return Path(folder) / f"{variant}_{check_scale(scale)}_s{int(seed)}.json"


def parse_run_file(path: str | os.PathLike) -> tuple[str, str, int]:
    """``(variant, scale, seed)`` from a :func:`run_file` name; ``ValueError`` for another name."""
    stem = Path(path).name.removesuffix(".json")
    head, sep, seed = stem.rpartition("_s")
    variant, _, scale = head.rpartition("_")
    if not sep or not seed.isdigit() or scale not in SCALES or not variant:
        raise ValueError(f"{path}: not a run-file name <variant>_<scale>_s<seed>.json")
    return variant, scale, int(seed)


def tasks(
    name: str,
    scale: str,
    seeds: Sequence[int] | None = None,
    out_dir: str | os.PathLike = "runs",
    variants: Sequence[str] | None = None,
    *,
    folder: str | os.PathLike | None = None,
) -> list[Task]:
    """The sweep tasks of experiment ``name`` at ``scale``: every variant x seed, one run file each,
    :func:`run_file` in ``folder`` (default ``<out_dir>/<name>``)."""
    exp = get(name)
    check_scale(scale)
    table = exp.variants(scale)
    chosen = list(table) if not variants else list(variants)
    unknown = [v for v in chosen if v not in table]
    if unknown:
        raise ValueError(
            f"experiment {name!r} has no variant(s) {unknown}; variants: {', '.join(table)}"
        )
    given = None if seeds is None else tuple(seeds)
    for s in given or ():
        if not isinstance(s, int) or isinstance(s, bool) or s < 0:
            raise ValueError(f"seeds must be non-negative integers, got {s!r}")
    where = Path(folder) if folder is not None else Path(out_dir) / name
    return [
        Task(
            exp.fn, int(s), {**table[v], "variant": v, "scale": scale}, run_file(where, v, scale, s)
        )
        for v in chosen
        for s in (given if given is not None else exp.default_seeds(scale, v))
    ]
