"""The registry the ``thesis-rl`` command runs, and the one naming scheme of run files.

Every experiment's configuration and budgets are :data:`thesis_rl.repro.settings.SETTINGS`.
:data:`REGISTRY` names what ``thesis-rl run NAME`` runs: a *run function* ``fn(params, seed,
out)`` (``"module:function"``, so a worker process or a Ray node can import it, all in
:mod:`thesis_rl.repro.runners`) that runs one seed of one variant and writes the run file
``out``, and a *variants* function ``scale -> {variant: params}`` built from the settings.
:func:`tasks` turns an experiment, a scale and seeds into :class:`~thesis_rl.repro.sweep.Task`
objects for :func:`thesis_rl.repro.sweep.run_sweep`, which skips runs already finished.

Every run file, whether written by ``thesis-rl run`` or stored under ``data/``, is named by
:func:`run_file`: ``<folder>/<variant>_<scale>_s<seed>.json``, where the folder is
``<out-dir>/<experiment>`` (``data/dyna_ppo`` for the stored Chapter 3 grid, for example).
Long runs checkpoint next to their run file (``<run file>.ckpt``) and resume from it exactly;
the checkpoint is removed once the run file is written.

To add an experiment, add its settings to :data:`~thesis_rl.repro.settings.SETTINGS`, a run
function to
:mod:`thesis_rl.repro.runners` and one entry to :data:`REGISTRY`.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from thesis_rl.core.scale import SCALES, check_scale
from thesis_rl.core.schema import SEED_LIMIT
from thesis_rl.repro.recipes import (
    BUDGET_DECISIONS,
    BUDGET_READINGS,
    HEALTH_DECISIONS,
    HEALTH_READINGS,
    SMOKE_TRACE,
)
from thesis_rl.repro.settings import (
    ARMS,
    DECIDING_ARMS,
    DECIDING_CONVERGENCE_ARMS,
    DECIDING_GATE_ARMS,
    DECIDING_MATCHED_ARMS,
    DECIDING_SEEDS,
    DECIDING_STEPS,
    DRIVE_DECISIONS,
    DRIVE_SEEDS,
    ENCODER_MODELS,
    ENCODER_SEEDS,
    ENCODER_STEPS,
    FIG49_DECISIONS,
    FIG49_SEEDS,
    GRID_SEEDS,
    GRID_STEPS,
    HOPPER_EXTRA_ARMS,
    LATENT_ARMS,
    PPO_ENVS,
    TABLE31_ARMS,
    TABLE31_ENVS,
    names,
    setting,
)
from thesis_rl.repro.sweep import MAX_TASKS, Task

if TYPE_CHECKING:
    from thesis_rl.core.results import Run

Variants = Callable[[str], dict[str, dict[str, Any]]]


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
    population: str | None = None
    """``"module:function"`` run as ``fn(params, seeds, outs)``: several seeds of one variant in
    one process (``thesis-rl run --population K``), each run equal to its separate run"""
    output_mb: float = 30.0
    """about how much disk one run needs at most, its checkpoint and model included (the sweep
    checks the free disk against it before it starts)"""

    def default_seeds(self, scale: str, variant: str) -> tuple[int, ...]:
        if self.variant_seeds is not None:
            return self.variant_seeds(scale, variant)
        return self.seeds[scale]


def _grid_codes(arm: str) -> dict[str, Any]:
    """A Chapter 4 grid arm's codes: ch4_encoders' models, standardised alike (blind: none)."""
    return {"encoders": "ch4_encoders", "standardise": "all"} if arm != "blind" else {}


def _decisions(n: int, default: bool) -> dict[str, Any]:
    """PPO's budget of ``n`` decisions, or the scale's default where ``default``."""
    return {} if default else {"ppo.total_steps": n}


def dyna_maze_variants(scale: str) -> dict[str, dict[str, Any]]:
    return {f"n{n}": {"planning_steps": n} for n in setting("dyna_maze", scale).planning_steps}


def ppo_variants(scale: str) -> dict[str, dict[str, Any]]:
    return {env.split("-")[0].lower(): {"env_id": env} for env in PPO_ENVS}


def dsprites_variants(scale: str) -> dict[str, dict[str, Any]]:
    return {name: {"setting": name} for name in names("dsprites") if name != "metrics"}


def dsprites_metrics_seeds(scale: str, variant: str) -> tuple[int, ...]:
    """Metric seeds: 10 (2 at smoke), but 2 for the disentanglement_lib sizes, whose 10,000
    points leave little spread between metric seeds and whose 480,000 rendered and encoded
    images per seed cost about half an hour here."""
    if scale == "smoke":
        return (0, 1)
    return (0, 1) if variant == "dlib_sizes" else tuple(range(10))


def dyna_ppo_variants(scale: str) -> dict[str, dict[str, Any]]:
    """The grid's runs as ``<arm>__<env>`` variants of the ``dyna_ppo`` experiment: Table 3.1's
    three arms on three environments, then Hopper's gate readings, Δs model and model-step sweep.
    At ``paper`` scale the stored grid's budgets (:data:`~thesis_rl.repro.settings.GRID_STEPS`),
    at ``book`` and ``smoke``
    those of the chapter's live run (:data:`thesis_rl.repro.settings.SETTINGS`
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


def _deciding_parts() -> list[tuple[str, str, tuple[str, ...]]]:
    """(part, env_id, arms) of Chapter 3's deciding grid; a part is a key of DECIDING_STEPS."""
    main = [(env, env, DECIDING_ARMS) for env in ("Hopper-v5", "Pendulum-v1", "Swimmer-v5")]
    return main + [
        ("Hopper-v5/gates", "Hopper-v5", DECIDING_GATE_ARMS),
        ("Hopper-v5/matched", "Hopper-v5", DECIDING_MATCHED_ARMS),
        ("Hopper-v5/convergence", "Hopper-v5", DECIDING_CONVERGENCE_ARMS),
    ]


def _deciding_name(part: str, arm: str, env_id: str) -> str:
    suffix = {"Hopper-v5/convergence": "__1M"}.get(part, "")
    return f"{arm}__{env_id}{suffix}"


def ch3_grid_variants(scale: str) -> dict[str, dict[str, Any]]:
    """Chapter 3's deciding grid as ``<arm>__<env>`` variants (``__1M`` for the convergence runs):
    at ``paper`` scale :data:`~thesis_rl.repro.settings.DECIDING_STEPS`, else the live run's
    budget."""
    live = setting("dyna_ppo/live", scale)
    small = {k: v for k, v in live.items() if k != "env_id"}
    out = {}
    for part, env_id, arms in _deciding_parts():
        for arm in arms:
            budget = {"total_steps": DECIDING_STEPS[part]} if scale == "paper" else small
            name = _deciding_name(part, arm, env_id)
            out[name] = {**ARMS[arm], "env_id": env_id, **budget}
    return out


def ch3_grid_seeds(scale: str, variant: str) -> tuple[int, ...]:
    if scale != "paper":
        return {"smoke": (0,), "book": (0, 1)}[scale]
    for part, env_id, arms in _deciding_parts():
        if variant in {_deciding_name(part, a, env_id) for a in arms}:
            return DECIDING_SEEDS[part]
    raise ValueError(f"{variant!r} is not a variant of the Chapter 3 grid")


REGISTRY: dict[str, Experiment] = {
    "dyna_maze": Experiment(
        "thesis_rl.repro.runners:run_dyna_maze",
        "Ch. 2 (S&B Fig. 8.2)",
        "tabular Dyna-Q on the Dyna maze, n = 0, 5, 50 planning steps",
        dyna_maze_variants,
        {"smoke": (0, 1), "book": tuple(range(10)), "paper": tuple(range(30))},
        output_mb=1,
    ),
    "ppo": Experiment(
        "thesis_rl.repro.runners:run_ppo",
        "§2.1.7 (Table 3.2)",
        "PPO on Pendulum-v1, Hopper-v5, Swimmer-v5",
        ppo_variants,
        {"smoke": (0, 1), "book": (0, 1, 2), "paper": (0, 1, 2, 3, 4)},
        population="thesis_rl.repro.runners:run_ppo_population",
    ),
    "dyna_ppo": Experiment(
        "thesis_rl.repro.runners:run_dyna_ppo",
        "Ch. 3 (Algorithm 1, Table 3.1)",
        "PPO, Dyna-PPO and Dyna-PPO with confidence gates on Pendulum, Hopper, Swimmer",
        dyna_ppo_variants,
        {"smoke": (0,), "book": (0, 1), "paper": (0, 1, 2, 3, 4)},
        variant_seeds=dyna_ppo_seeds,
        population="thesis_rl.repro.runners:run_dyna_ppo_population",
    ),
    "ch3_grid": Experiment(
        "thesis_rl.repro.runners:run_dyna_ppo",
        "Ch. 3 (Table 3.1, Fig. 3.5; the grid that decides)",
        "PPO, Dyna, Dyna + gate with the literal and the primary model, 10 seeds on Hopper and "
        "Pendulum, 5 on Swimmer; gate readings and 1M-step convergence on Hopper",
        ch3_grid_variants,
        {"smoke": (0,), "book": (0, 1), "paper": (0,)},
        variant_seeds=ch3_grid_seeds,
        population="thesis_rl.repro.runners:run_dyna_ppo_population",
    ),
    "ch3_shrinkage": Experiment(
        "thesis_rl.repro.runners:run_ch3_shrinkage",
        "§3.2.4, §3.3.1 (why the ±1σ gate keeps nothing from a model that works)",
        "the ±1σ gate's acceptance and skipped epochs against the one-step error of the primary "
        "model's predictions shrunk toward the epoch's mean, on the grid's seed-0 dyna_ci_res "
        "runs replayed (Hopper, Pendulum, Swimmer)",
        lambda scale: {"dyna_ci_res": {"envs": ["Hopper-v5", "Pendulum-v1", "Swimmer-v5"]}},
        {"smoke": (0,), "book": (0,), "paper": (0,)},
        output_mb=1,
    ),
    "dsprites": Experiment(
        "thesis_rl.repro.runners:run_dsprites",
        "Ch. 4 (Eq. 4.1-4.4, Alg. 2)",
        "VAE, beta-VAE and VAE/GAN trained on generated dSprites",
        dsprites_variants,
        {"smoke": (0,), "book": (0,), "paper": (0,)},
    ),
    "dsprites_locatello": Experiment(
        "thesis_rl.repro.runners:run_dsprites_locatello",
        "§4.4 (the known result first)",
        "VAE, beta-VAE (4, 16) on generated dSprites with Locatello et al.'s recipe, MIG against "
        "steps",
        lambda scale: {
            name: {"setting": name, **({"trace": SMOKE_TRACE} if scale == "smoke" else {})}
            for name in names("dsprites_locatello")
        },
        {"smoke": (0,), "book": (0, 1, 2), "paper": (0, 1, 2)},
        output_mb=5,
    ),
    "dsprites_metrics": Experiment(
        "thesis_rl.repro.runners:run_dsprites_metrics",
        "§4.4 (Fig. 4.11)",
        "Higgins, FactorVAE, MIG and DCI scores of the stored dSprites models, "
        "one metric seed a run",
        lambda scale: {
            "stored_models": {},
            # the known result first: the VAE and the beta-VAE trained 5 passes (paper scale)
            "longer_vaes": {
                "models": [f"data/dsprites/{m}_paper_s0" for m in ("vae_beta1", "vae_beta4")]
            },
            # the VAE/GAN whose discriminator plays (settings.DSPRITES_BALANCED_VAEGAN)
            "balanced_vaegan": {
                "models": {"vaegan_balanced": "data/dsprites/vaegan_balanced_book_s0"}
            },
            # the Higgins metric at sizes near disentanglement_lib's (10,000 and 5,000 points)
            "dlib_sizes": {
                "models": [
                    *(
                        f"data/dsprites/{m}_book_s0"
                        for m in ("vae_beta1", "vae_beta4", "vaegan", "vaegan_balanced")
                    ),
                    *(f"data/dsprites/{m}_paper_s0" for m in ("vae_beta1", "vae_beta4")),
                ],
                **({"higgins_train": 10_000, "higgins_eval": 5_000} if scale != "smoke" else {}),
            },
        },
        {"smoke": (0, 1), "book": tuple(range(10)), "paper": tuple(range(10))},
        variant_seeds=dsprites_metrics_seeds,
        output_mb=5,
    ),
    "carracing_rollouts": Experiment(
        "thesis_rl.repro.runners:run_carracing_rollouts",
        "§4.3.1",
        "random-policy CarRacing-v3 rollouts (64 x 64 frames, car state) for the encoders",
        lambda scale: {"random_policy": {}},
        {"smoke": (0,), "book": (0,), "paper": (0,)},
        output_mb=1000,
    ),
    "carracing_models": Experiment(
        "thesis_rl.repro.runners:run_carracing_model",
        "§4.3.1 (Table 4.1)",
        "VAE and VAE/GAN trained on the CarRacing rollouts' frames",
        lambda scale: {m: {"setting": m} for m in ("vae", "vaegan")},
        {"smoke": (0,), "book": (0,), "paper": (0,)},
    ),
    "ch4_encoders": Experiment(
        "thesis_rl.repro.runners:run_carracing_model",
        "§4.3.1 (Table 4.1; the encoders that decide)",
        "the VAE and the balanced VAE/GAN on the CarRacing frames, 3 training seeds each, with "
        "their held-out error for the plateau",
        lambda scale: {
            m: {"setting": m, **({"total_steps": ENCODER_STEPS} if scale == "paper" else {})}
            for m in ENCODER_MODELS
        },
        {"smoke": (0,), "book": (0,), "paper": ENCODER_SEEDS},
    ),
    "ch4_fig49": Experiment(
        "thesis_rl.repro.runners:run_carracing_ppo",
        "§4.3.2 (Fig. 4.9; the grid that decides)",
        "PPO on the ch4_encoders' codes (VAE, balanced VAE/GAN: 10 seeds over 3 encoders each) "
        "and on the controls (5 seeds), every arm's codes standardised alike; the Beta-policy "
        "reading of the two trained arms (3 seeds each)",
        lambda scale: {
            name: {
                "arm": arm,
                **_grid_codes(arm),
                **({"ppo.policy": "beta"} if name.endswith("_beta") else {}),
                **_decisions(FIG49_DECISIONS, scale != "paper"),
            }
            for name, arm in (
                *((a, a) for a in LATENT_ARMS),
                *((f"{a}_beta", a) for a in ("vae", "vaegan")),
            )
        },
        {"smoke": (0,), "book": (0,), "paper": (0,)},
        variant_seeds=lambda scale, arm: FIG49_SEEDS[arm] if scale == "paper" else (0,),
    ),
    "ch4_drive": Experiment(
        "thesis_rl.repro.runners:run_carracing_ppo",
        "§4.3.2 (Fig. 4.9; the grid whose reference can drive)",
        "PPO on the ch4_encoders' codes (VAE, balanced VAE/GAN, pixel-weighted VAE) and on "
        "the controls (untrained encoder, driving state, blind agent), codes standardised over "
        "10 rollouts, DRIVE_DECISIONS decisions a run",
        lambda scale: {
            arm: {
                "arm": arm,
                **_grid_codes(arm),
                "calibration_rollouts": 10,
                **({"state": "driving"} if arm == "state" else {}),
                **_decisions(DRIVE_DECISIONS, scale != "paper"),
            }
            for arm in DRIVE_SEEDS
        },
        {"smoke": (0,), "book": (0,), "paper": (0,)},
        variant_seeds=lambda scale, arm: DRIVE_SEEDS[arm] if scale == "paper" else (0,),
    ),
    "ch4_health": Experiment(
        "thesis_rl.repro.runners:run_carracing_ppo",
        "§4.3.2 (Fig. 4.9's PPO, diagnosed)",
        "the first PPO updates of each arm, and of the readings that change one suspect (the "
        "codes' calibration, the learning rate), for clip fraction and approx-KL",
        lambda scale: {
            name: {
                "arm": arm,
                **_grid_codes(arm),
                **change,
                **_decisions(HEALTH_DECISIONS, scale == "smoke"),
            }
            for name, arm, change in HEALTH_READINGS
        },
        {"smoke": (0,), "book": (0,), "paper": (0,)},
        output_mb=5,
    ),
    "ch4_budget": Experiment(
        "thesis_rl.repro.runners:run_carracing_ppo",
        "§4.3.2 (Fig. 4.9's budget, from the ground truth's learning curve)",
        "the driving state, the blind agent and the state under a Beta policy, each 1M "
        "decisions, for the plateau and the task check",
        lambda scale: {
            name: {"arm": arm, **change, **_decisions(BUDGET_DECISIONS, scale == "smoke")}
            for name, arm, change in BUDGET_READINGS
        },
        {"smoke": (0,), "book": (0,), "paper": (0,)},
        output_mb=10,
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
        output_mb=1,
    ),
    "changing_maze": Experiment(
        "thesis_rl.repro.runners:run_changing_maze",
        "§5.1 (S&B Figs 8.4-8.5)",
        "Dyna-Q, Dyna-Q+ and the entropy-adaptive rate on the blocking and shortcut mazes",
        lambda scale: {task: {"task": task} for task in names("maze")},
        {"smoke": (0,), "book": (0,), "paper": (0,)},
        output_mb=2,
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
    """The one naming scheme of run files: ``<folder>/<variant>_<scale>_s<seed>.json.gz``."""
    return Path(folder) / f"{variant}_{check_scale(scale)}_s{int(seed)}.json.gz"


def parse_run_file(path: str | os.PathLike) -> tuple[str, str, int]:
    """``(variant, scale, seed)`` from a :func:`run_file` name (or its plain ``.json`` form);
    ``ValueError`` for another name."""
    name = Path(path).name
    stem = name.removesuffix(".gz").removesuffix(".json") if name.endswith(".json.gz") else ""
    stem = stem or name.removesuffix(".json")
    head, sep, seed = stem.rpartition("_s")
    variant, _, scale = head.rpartition("_")
    if not sep or not seed.isdigit() or scale not in SCALES or not variant:
        raise ValueError(f"{path}: not a run-file name <variant>_<scale>_s<seed>.json.gz")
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
        if not isinstance(s, int) or isinstance(s, bool) or not 0 <= s < SEED_LIMIT:
            raise ValueError(f"seeds must be integers from 0 to 2**32 - 1, got {s!r}")
    per_variant = (
        len(given) if given is not None else max(len(exp.default_seeds(scale, v)) for v in chosen)
    )
    if per_variant * len(chosen) > MAX_TASKS:
        raise ValueError(
            f"{per_variant * len(chosen):,} runs of {name!r} in one call; at most {MAX_TASKS:,}"
        )
    where = Path(folder) if folder is not None else Path(out_dir) / name
    return [
        Task(
            exp.fn,
            int(s),
            {**table[v], "variant": v, "scale": scale, "experiment": name},
            run_file(where, v, scale, s),
            exp.output_mb,
        )
        for v in chosen
        for s in (given if given is not None else exp.default_seeds(scale, v))
    ]


def stored_runs(
    name: str,
    scale: str,
    folder: str | os.PathLike,
    variants: Sequence[str] | None = None,
    required_columns: tuple[str, ...] = (),
) -> list[Run]:
    """The run files of :func:`tasks` (``name``, ``scale``, ``variants``) that are stored in
    ``folder``, loaded in the plan's order (:func:`thesis_rl.core.results.load_run`, which
    names a corrupt file); a run not stored is left out."""
    from thesis_rl.core.results import load_run

    return [
        load_run(t.out, required_columns=required_columns)
        for t in tasks(name, scale, variants=variants, folder=folder)
        if Path(t.out).exists()
    ]


DSPRITES_PAGE_METRICS = ("stored_models", "longer_vaes", "balanced_vaegan")
"""The ``dsprites_metrics`` variants scored at the dSprites page's metric sizes (``dlib_sizes``,
at disentanglement_lib's, is read on its own)."""


POPULATION_TASK = "thesis_rl.repro.runners:run_population"
"""The run function of a group task made by :func:`populations`."""


def populations(todo: Sequence[Task], size: int) -> list[Task]:
    """``todo`` with the seeds of each variant grouped into population tasks of up to ``size``
    seeds (one process each) where the experiment has a population runner; other tasks stay.

    A group task runs :data:`POPULATION_TASK`; its ``out`` is its first seed's run file and its
    params name the population function, the variant's params, the seeds and every run file.
    """
    if not isinstance(size, int) or isinstance(size, bool) or size < 1:
        raise ValueError(f"a population size must be a positive integer, got {size!r}")
    by_fn = {e.fn: e.population for e in REGISTRY.values() if e.population}
    groups: dict[tuple, list[Task]] = {}
    out: list[Task] = []
    for t in todo:
        if t.experiment in by_fn and size > 1:
            key = (t.experiment, repr(sorted(t.params.items())), str(Path(t.out).parent))
            groups.setdefault(key, []).append(t)
        else:
            out.append(t)
    for (fn, _, _), members in groups.items():
        for i in range(0, len(members), size):
            chunk = members[i : i + size]
            params = {
                "fn": by_fn[fn],
                "params": dict(chunk[0].params),
                "seeds": [t.seed for t in chunk],
                "outs": [str(t.out) for t in chunk],
            }
            out.append(Task(POPULATION_TASK, chunk[0].seed, params, chunk[0].out))
    return out
