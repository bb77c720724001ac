"""One source for every experiment's settings: configurations at the thesis's values and their
smaller per-scale budgets.

:data:`SETTINGS` holds each experiment's configuration (the thesis's values, i.e. ``paper``) and
its ``smoke`` and ``book`` budgets; the chapters, the benchmarks, the registry
(:mod:`thesis_rl.repro.experiments`) and the run functions (:mod:`thesis_rl.repro.runners`) read
them with :func:`setting` and never copy a number::

    cfg = setting("ppo/Hopper-v5")            # PPOConfig at $THESIS_RL_SCALE
    cfg = setting("bandit", "paper")          # the thesis's budget

Chapter 3's grid (its arms, environments, budgets and seeds) is here too.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping
from typing import Any

from thesis_rl.core.scale import Budgets, get_scale, scaled
from thesis_rl.repro.page_sizes import CarRacingPage
from thesis_rl.repro.recipes import (  # noqa: F401  (the settings' recipes, read from here too)
    BALANCED_VAEGAN,
    DSPRITES_BALANCED_VAEGAN,
    LOCATELLO_DSPRITES,
    MIG_TRACE,
    PIXEL_WEIGHTED_VAE,
)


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


PPO_ENVS = ("Pendulum-v1", "Hopper-v5", "Swimmer-v5")  # §3.3.2's (and the PPO chapter's)
LATENT_ARMS = ("vae", "vaegan", "random", "state")
"""Fig. 4.9's stored encoder arms (of :data:`thesis_rl.representation.latent.ARMS`)."""
_TABULAR = Budgets(smoke=dict(runs=2), book=dict(runs=10), paper={})
_DSPRITES_SMOKE = dict(total_steps=3, minibatch_size=8, log_every=1)
# The thesis gives no dSprites training length. Our "paper" budget is five passes over the
# 737,280 images (37,000 steps of 100), the least at which the literature's beta-VAE > VAE
# ordering on MIG is worth testing (Locatello et al. 2019 train 300k steps of 64); the learning
# rate is the book models' 5e-4, which trains stably at batch 100.
_DSPRITES_PAPER = dict(total_steps=37_000, learning_rate=5e-4, log_every=250)
# book: the budgets of the stored models (data/dsprites/*_book_s0; their run files name the command)
_DSPRITES_BOOK_VAE = dict(total_steps=8000, learning_rate=5e-4)
_DSPRITES_BOOK_VAEGAN = dict(total_steps=6000, learning_rate=3e-4)
_GEN = "thesis_rl.representation.generative"
_CARRACING_MODELS = "thesis_rl.representation.latent"


# -------------------------------------------------------- Chapter 4: the encoders that decide
DSPRITES_RANKED_VAEGAN = ("vaegan_balanced", "vaegan")
"""The dSprites VAE/GAN that the verdicts of Fig. 4.11 and §4.4 rank, by its name in the metric
scores (its ``dsprites`` variant), first choice first: the balanced one
(:data:`~thesis_rl.repro.recipes.DSPRITES_BALANCED_VAEGAN`, scored by the ``dsprites_metrics``
variant ``balanced_vaegan``) wherever it is scored, else Algorithm 2 as printed, whose discriminator
steps in about 1 % of its steps. The other is a second reading."""
ENCODER_MODELS = ("vae", "vaegan_balanced", "vae_pixel")
"""The encoders trained several times over: Fig. 4.9's VAE and balanced VAE/GAN, and the control
:data:`~thesis_rl.repro.recipes.PIXEL_WEIGHTED_VAE`."""
ENCODER_SEEDS = (0, 1, 2)
"""Training seeds per encoder type: three, so that "VAE against VAE/GAN" is not "this network
against that one"."""
ENCODER_STEPS = 12_000
"""Updates per encoder (minibatches of 100: about 5 passes over the 1,900 training rollouts; the
thesis's 200 epochs would be about 100 CPU-hours per pair here). Each run's held-out error says
whether it reached its plateau."""

ENCODER_OF_ARM = {"vae": "vae", "vaegan": "vaegan_balanced", "vae_pixel": "vae_pixel"}
"""The ch4_encoders model each trained arm of the Fig. 4.9 grid reads."""
FIG49_SEEDS = {
    "vae": tuple(range(10)),
    "vaegan": tuple(range(10)),
    "random": tuple(range(5)),
    "state": tuple(range(5)),
    "vae_beta": tuple(range(3)),
    "vaegan_beta": tuple(range(3)),
}
"""PPO seeds per arm of the Fig. 4.9 grid that decides; PPO seed s of a trained arm reads
encoder seed s mod 3, so ten runs spread over the three encoders (and the intervals resample
encoders, then runs). ``<arm>_beta`` is the arm with PPO's Beta policy (``PPOConfig.policy``),
one run per encoder."""
FIG49_DECISIONS = 100_000
"""PPO decisions per run of that grid (8 frames each)."""
DRIVE_DECISIONS = 500_000
"""PPO decisions per run of the grid whose reference can drive (``ch4_drive``): the driving
state's learning curve levels off at about 330,000 decisions (``data/ch4_budget``, one seed),
and half as much again leaves room for the pixel arms, which see the road through a code."""
DRIVE_SEEDS = {
    **{arm: tuple(range(9)) for arm in ("vae", "vaegan", "vae_pixel")},
    **{arm: tuple(range(5)) for arm in ("random", "state", "blind")},
}
"""PPO seeds per arm of that grid: three per trained encoder (seed s reads encoder s mod 3),
five per control; :data:`DRIVE_CPU_HOURS` in all."""
DRIVE_CPU_HOURS = 27 * 1.0 + 5 * 1.0 + 10 * 0.25
"""What that grid costs here, in CPU-hours: about an hour a run for the 32 runs that draw frames
(the three trained arms and the untrained encoder: 260,000 decisions took 1,930 s beside one
other job), a quarter hour for each of the 10 that draw none (the driving state and the blind
agent: 1,000,000 decisions took 1,400 and 1,800 s in ``ch4_budget``)."""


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
            smoke=dict(total_steps=60, snapshots=(0, 20, 60)),
            book=dict(total_steps=1500, snapshots=(0, 100, 400, 1500)),
        ),
        "§2.3 (Goodfellow et al.)",
    ),
    "bimodal": Setting(
        _lazy("thesis_rl.representation.generative_toys", "BimodalConfig"),
        Budgets(smoke=dict(total_steps=60), book=dict(total_steps=800, minibatch_size=128)),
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
    "dyna_ppo/model_check": Setting(
        lambda: dict(total_steps=8 * 2048, model_steps=128),
        Budgets(
            smoke=dict(
                total_steps=768,
                horizon=256,
                minibatch_size=16,
                model_fit_passes=1,
                model_mc_iterations=4,
            ),
            book={},
        ),
        "§3.2.3 (does the transition model beat copying the state? the chapter's live check)",
        seeds={"smoke": (0,), "book": (0,), "paper": (0,)},
    ),
    "dyna_ppo/gate_reference": Setting(
        lambda: dict(steps=2048),
        Budgets(smoke=dict(steps=256), book={}),
        "§3.2.4 (random-policy states for the gates' reference rates)",
    ),
    "ch3_shrinkage": Setting(  # Monte Carlo chains per epoch; the first `skip` epochs left out
        lambda: dict(arm="dyna_ci_res", mc_draws=200, skip=5),
        Budgets(smoke=dict(mc_draws=20, skip=0), book={}),
        "§3.2.4, §3.3.1 (the ±1σ gate against one-step error; the deciding grid's budgets)",
    ),
    # ---------------------------------------------------------------- Chapter 4: dSprites
    "dsprites/vae_beta1": Setting(
        _lazy(_GEN, "GenerativeConfig", model="vae", beta=1.0),
        Budgets(smoke=_DSPRITES_SMOKE, book=_DSPRITES_BOOK_VAE, paper=_DSPRITES_PAPER),
        "§4.2 (VAE, Eq. 4.1)",
    ),
    "dsprites/vae_beta4": Setting(
        _lazy(_GEN, "GenerativeConfig", model="vae", beta=4.0),
        Budgets(smoke=_DSPRITES_SMOKE, book=_DSPRITES_BOOK_VAE, paper=_DSPRITES_PAPER),
        "§4.2 (β-VAE, Eq. 4.2)",
    ),
    "dsprites/vaegan": Setting(
        _lazy(_GEN, "GenerativeConfig", model="vaegan"),
        Budgets(smoke=_DSPRITES_SMOKE, book=_DSPRITES_BOOK_VAEGAN),
        "§4.2 (VAE/GAN, Eq. 4.3-4.4, Algorithm 2)",
    ),
    "dsprites/vaegan_pixel": Setting(
        _lazy(_GEN, "GenerativeConfig", model="vaegan", pixel_weight=1.0),
        Budgets(smoke=_DSPRITES_SMOKE, book=_DSPRITES_BOOK_VAEGAN),
        "Algorithm 2 (a second reading: an extra pixel term)",
    ),
    "dsprites/vaegan_balanced": Setting(
        _lazy(_GEN, "GenerativeConfig", model="vaegan", **DSPRITES_BALANCED_VAEGAN),
        Budgets(smoke=_DSPRITES_SMOKE, book=_DSPRITES_BOOK_VAEGAN),
        "Algorithm 2 balanced for dSprites (DSPRITES_BALANCED_VAEGAN)",
    ),
    **{
        f"dsprites_locatello/{name}": Setting(
            _lazy(_GEN, "GenerativeConfig", model="vae", beta=beta, **LOCATELLO_DSPRITES),
            Budgets(smoke=_DSPRITES_SMOKE, book={}),  # book: the stored paper-scale runs
            "§4.4 (the known result first: Locatello et al.'s recipe, LOCATELLO_DSPRITES)",
        )
        for name, beta in (("vae", 1.0), ("beta4", 4.0), ("beta16", 16.0))
    },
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
            _lazy(_CARRACING_MODELS, "carracing_model_config", model=model, total_steps=470_000),
            # paper: about 200 passes over the 1,900 training rollouts (Table 4.1)
            Budgets(
                smoke=dict(total_steps=3, minibatch_size=8, log_every=1),
                book=dict(total_steps=4000),
            ),
            "§4.3.1 (Table 4.1)",
        )
        for model in ("vae", "vaegan")
    },
    "carracing/vaegan_balanced": Setting(
        _lazy(
            _CARRACING_MODELS,
            "carracing_model_config",
            model="vaegan",
            total_steps=470_000,
            **BALANCED_VAEGAN,
        ),
        Budgets(
            smoke=dict(total_steps=3, minibatch_size=8, log_every=1),
            book=dict(total_steps=4000),
        ),
        "§4.3.1 (Table 4.1; a VAE/GAN whose three networks train)",
    ),
    "carracing/vae_pixel": Setting(
        _lazy(
            _CARRACING_MODELS,
            "carracing_model_config",
            model="vae",
            total_steps=470_000,
            **PIXEL_WEIGHTED_VAE,
        ),
        Budgets(smoke=_DSPRITES_SMOKE, book=dict(total_steps=4000)),
        "§4.3.1 (the control: the balanced VAE/GAN's pixel-to-KL weights, no discriminator)",
    ),
    **{
        f"carracing_ppo/{arm}": Setting(
            _lazy(_CARRACING_MODELS, "LatentRLConfig", arm=arm),
            Budgets(
                # a PPO step is a decision (8 frames): ppo.total_steps counts decisions
                smoke={
                    "ppo.total_steps": 32,
                    "ppo.horizon": 16,
                    "ppo.minibatch_size": 8,
                    "ppo.update_epochs": 1,
                    "env.max_episode_steps": 64,
                    "calibration_decisions": 2,
                },
                book={"ppo.total_steps": 100_000},
            ),
            "§4.3.2 (Fig. 4.9, Table 4.1)",
        )
        for arm in (*LATENT_ARMS, "vae_pixel", "blind")
    },
    "carracing/page": Setting(
        CarRacingPage,
        Budgets(
            smoke=dict(
                recon_stride=1,
                probe_stride=1,
                split_seeds=2,
                tsne_frames=30,
                thumbnails=4,
                interactive_points=20,
                horizons=(1, 2),
                context=2,
                n_boot=200,
                ppo_seeds=(0, 1),
                final_episodes=2,
                smooth=2,
            ),
            book={},
        ),
        "§4.3 (the page's sample sizes)",
    ),
    "carracing/forward": Setting(
        _lazy("thesis_rl.representation.latent_forward", "ForwardModelConfig"),
        Budgets(smoke=dict(total_steps=5, seq_len=4, minibatch_size=4), book=dict(total_steps=800)),
        "§5.2 (Figs 5.4-5.5)",
    ),
    # ---------------------------------------------------------------- Chapter 5
    "bandit": Setting(
        _lazy("thesis_rl.rl.bandit", "BanditConfig"),
        Budgets(smoke=dict(runs=5), book=dict(runs=300), paper={}),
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


# ---------------------------------------------------------------- Chapter 3's grid (§3.3)
PRIMARY_MODEL: dict[str, Any] = {
    "target": "delta",
    "replay_size": 20_480,
    "early_stopping": True,
    "fit_passes": 20,
    "kl_weight": 0.1,
}
"""The transition model built to pass the validity check (beats copying the state): the same
MC-dropout VAE (I = 20, dropout 0.5, Table 3.2), predicting s' as s + f(s, a), with normalised
inputs and targets, fitted on the last 20,480 real transitions (10 epochs of 2,048; §3.2.4
speaks of stored data) with early stopping on 10 % held out, and the KL term weighted 0.1: the
thesis's unweighted KL (1.0) left the model worse than copying the state on Hopper, and 0.1 is
the largest of the weights we tried (1, 0.1, 0.01) that passes."""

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
    # the primary model (PRIMARY_MODEL), without and with the ±1σ gate
    "dyna_res": {"gate": "none", **PRIMARY_MODEL},
    "dyna_ci_res": {"gate": "centred", "gate_k": 1.0, **PRIMARY_MODEL},
    # the gate's readings on the primary model: Algorithm 1's rule (drop a rejected transition,
    # N candidates), §3.1's variance reading, a data-calibrated box and the matched random gate
    "res_ci_drop": {"gate": "centred", "gate_k": 1.0, "rejection": "drop", **PRIMARY_MODEL},
    "res_variance": {"gate": "variance", "gate_k": 1.0, **PRIMARY_MODEL},
    "res_calibrated": {"gate": "calibrated", "gate_share": 0.9, **PRIMARY_MODEL},
    "res_random": {"gate": "random", **PRIMARY_MODEL},
    # the model-step sweep of §3.3.2, with the ±1σ gate (N = 128 is "dyna_ci")
    **{f"ci_n{n}": {"gate": "centred", "gate_k": 1.0, "model_steps": n} for n in (16, 32, 64, 256)},
}
"""Named settings of the stored grid: the arm name is the first part of every run file's name."""
# the matched random controls of the readings that keep simulations: the same gate decides how
# many candidates each round keeps and when an epoch is skipped, chance decides which
for _reading in ("res_ci_drop", "res_calibrated"):
    ARMS[f"{_reading}_matched"] = {**ARMS[_reading], "gate_matched": True}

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


# ---------------------------------------------------------------- Chapter 3: the grid that decides
DECIDING_ARMS = ("ppo", "dyna", "dyna_ci", "dyna_res", "dyna_ci_res")
"""PPO, Dyna and Dyna + gate with the literal model (the stored grid's) and with the primary
model (:data:`PRIMARY_MODEL`), seeds paired across arms."""
DECIDING_GATE_ARMS = ("res_ci_drop", "res_variance", "res_calibrated", "res_random")
"""The gate's readings on the primary model (Hopper)."""
DECIDING_MATCHED_ARMS = ("res_ci_drop_matched", "res_calibrated_matched")
"""The matched random controls of the two gate readings that keep simulations (Algorithm 1's
drop rule, the data-calibrated box), each differing from its reading only in which candidates
are kept (Hopper, the readings' seeds)."""
DECIDING_CONVERGENCE_ARMS = ("ppo", "dyna_res", "dyna_ci_res")
"""The three primary arms run to 1M steps on Hopper (Fig. 3.5's "all three converge")."""
DECIDING_STEPS = {
    "Hopper-v5": 300_000,
    "Pendulum-v1": 100_000,
    "Swimmer-v5": 200_000,
    "Hopper-v5/gates": 300_000,
    "Hopper-v5/matched": 300_000,
    "Hopper-v5/convergence": 1_000_000,
}
"""Environment steps per run of each part of the deciding grid (ours: the thesis gives no
budget; Hopper's 300k doubles the stored grid's 100-200k, and the convergence runs go to PPO's
MuJoCo budget of 1M)."""
DECIDING_SEEDS = {
    "Hopper-v5": tuple(range(10)),
    "Pendulum-v1": tuple(range(10)),
    "Swimmer-v5": tuple(range(5)),
    "Hopper-v5/gates": tuple(range(5)),
    "Hopper-v5/matched": tuple(range(5)),
    "Hopper-v5/convergence": tuple(range(3)),
}
"""Seeds per part, sized by power, not by the thesis's five: on Hopper 10 paired seeds detect
about 1.0 standard deviation of the per-seed improvement (5 detect 1.7); Swimmer's spread is so
wide that no affordable count settles it (the chapter gives the number), so it gets 5. The grid
is fixed here before any of its runs is read."""


def names(prefix: str) -> list[str]:
    """The names under ``prefix/`` in :data:`SETTINGS` (``names("maze")`` -> blocking, shortcut)."""
    return [k.split("/", 1)[1] for k in SETTINGS if k.startswith(prefix + "/")]
