"""Dyna-PPO with simulation confidence (thesis Chapter 3, Algorithm 1, §3.2.4, §3.3).

Every epoch (Algorithm 1): PPO collects T = 2048 real steps (l. 6-10); the epoch's real states
give a mean μ and standard deviation σ per state dimension (l. 11, Fig. 3.2); the three models
of :mod:`thesis_rl.rl.dynamics` are fitted on that epoch's transitions (l. 4 empties the
dataset every epoch; l. 13); then N model steps are simulated (l. 15-26) and the policy is
updated on real and accepted simulated transitions together (l. 27).

Simulation (§3.2.4, §3.3.1). A rollout starts from a real state of the epoch chosen at random,
acts with the current policy, and steps the models: ŝ' is the MC-dropout mean (l. 21), r̂ and
the termination come from the reward and termination models. At a predicted termination a new
rollout starts from another random real state, "until the total number reaches N". A simulated
next state is accepted only if it passes the gate; a rejected one is "simulated again" (a fresh
action and fresh dropout masks), and after ``max_rejections`` (R) rejections in a row "the
model simulation step is skipped altogether in that iteration". Rollouts run
``parallel_rollouts`` at a time as one batch; 1, a single chain at a time, is the thesis's
sequential description.

Gates (``gate``), each a reading of the text or a control:

- ``"centred"``: every dimension within μ ± kσ (§3.2.4; k = 1 is "the ±σ confidence interval",
  §3.3.1);
- ``"literal"``: Alg. 1 l. 23 as printed, -σ < ŝ' < σ, not centred on μ;
- ``"uncertainty"``: beyond the thesis (its §3.4 future work): the MC-dropout spread, in units of
  each dimension's σ, at most the ``uncertainty_quantile`` of the same score on real transitions
  the model has not been fitted on yet (the epoch's new data, before fitting) -- no per-task
  constant;
- ``"ensemble"``: the same rule on the disagreement of ``ModelConfig.ensemble_size`` transition
  models (PETS/MBPO style) instead of the dropout spread;
- ``"random"``: a control the thesis lacks: each candidate is kept with probability p_e, the
  acceptance rate of the ±1σ gate on one-step predictions from the epoch's real states, without
  looking at the candidate. If it does as well as the ±1σ gate, the gain is from using less model
  data, not from confidence;
- ``"none"``: plain Dyna-PPO.

With ``model_steps = 0`` no model is fitted: that is the PPO baseline ("no model steps",
§3.3.2). Simulated transitions reach PPO through the seam of :func:`thesis_rl.rl.ppo.train`
(:class:`thesis_rl.rl.ppo.Runner`): :class:`DynaHook` is its ``extra_transitions`` hook, and
returns them labelled with the current policy's log-probabilities and values and flagged
``simulated``. A checkpoint of :func:`train` holds the hook's state (its models, their
optimiser, normalisers and RNGs, its log and diagnostics), so a resumed run is exact.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch

from thesis_rl.core.validation import check_field_types
from thesis_rl.rl import gates, ppo
from thesis_rl.rl.dynamics import EnvModel, ModelConfig, load_model_state, model_state
from thesis_rl.rl.gates import GATES
from thesis_rl.rl.model_check import COLUMNS as CHECK_COLUMNS
from thesis_rl.rl.model_check import ModelCheck
from thesis_rl.rl.model_population import FitRequest
from thesis_rl.rl.simulation import (
    REJECTION_RULES,
    acceptance_by_action,
    k_step_errors,
    scale_actions,
    selection_kl,
    simulate,
    spearman,
)


# ============================================================================ configuration
@dataclasses.dataclass(frozen=True)
class DynaPPOConfig:
    """Dyna-PPO: PPO (Table 3.2), the models (Table 3.2) and the simulation and gate (§3.2.4,
    §3.3)."""

    ppo: ppo.PPOConfig = ppo.PPOConfig()
    """The model-free learner (Table 3.2; :class:`thesis_rl.rl.ppo.PPOConfig`)."""
    model: ModelConfig = ModelConfig()
    """The transition, reward and termination models (§3.2.3, Table 3.2)."""
    model_steps: int = 128
    """N, simulated steps kept per epoch (§3.3.2: "The number of model steps is 128"); 0 = PPO."""
    gate: str = "centred"
    """Which gate filters simulated states (see the module docstring); §3.3.1 uses "centred"."""
    gate_k: float = 1.0
    """Width of the centred gate, μ ± kσ (§3.3.1: ±σ; §3.2.4 also names ±2σ and ±3σ)."""
    uncertainty_quantile: float = 0.9
    """Quantile of real-data model spread that the uncertainty/ensemble gates accept up to
    (ours)."""
    max_rejections: int = 10
    """R: rejections in a row after which the epoch's model steps are skipped (ours; §3.3.1
    "multiple times")."""
    parallel_rollouts: int = 1
    """Simulated rollouts stepped side by side (ours; 1 is the thesis's one chain at a time)."""
    random_gate_pilot: int = 256
    """Real states whose one-step predictions set the matched random gate's rate p_e (ours)."""
    diagnostics_every: int = 10
    """Every this many epochs, store calibration pairs and k-step errors and measure the gate's
    selection bias (ours; 0 disables)."""
    rejection: str = "resimulate"
    """What a rejected simulated transition does (:data:`thesis_rl.rl.simulation.REJECTION_RULES`):
    "resimulate" (§3.3.1's text, re-simulate and skip the epoch after R rejections in a row) or
    "drop" (Algorithm 1: N candidates, a rejected one is dropped)."""
    gate_share: float = 0.9
    """The share of the epoch's real next states the "calibrated" gate lets through (ours)."""
    gate_matched: bool = False
    """Run the gate's matched random control instead (ours): each round, the gate decides how
    many candidates are kept and when the epoch is skipped, and which ones are kept is drawn at
    random (:func:`thesis_rl.rl.simulation.matched_random`)."""

    def __post_init__(self) -> None:
        check_field_types(self)  # a wrong type is a ValueError naming the field
        for name, cls in (("ppo", ppo.PPOConfig), ("model", ModelConfig)):
            if not isinstance(getattr(self, name), cls):
                raise ValueError(
                    f"DynaPPOConfig.{name} must be a {cls.__name__}, got {getattr(self, name)!r}"
                )
        if self.model_steps < 0:
            raise ValueError(
                f"DynaPPOConfig.model_steps (N) must be an integer >= 0, got {self.model_steps!r}"
            )
        if self.model_steps and self.ppo.policy != "gaussian":
            raise ValueError(
                "DynaPPOConfig: the simulation acts with the Gaussian policy (§3.2.4); "
                f"ppo.policy={self.ppo.policy!r} runs only with model_steps = 0"
            )
        if self.rejection not in REJECTION_RULES:
            raise ValueError(
                f"DynaPPOConfig.rejection must be one of {REJECTION_RULES}, got {self.rejection!r}"
            )
        if not 0 < self.gate_share < 1:
            raise ValueError(f"DynaPPOConfig.gate_share must lie in (0, 1), got {self.gate_share}")
        if self.gate not in GATES:
            raise ValueError(
                f"DynaPPOConfig.gate must be one of {tuple(GATES)} (thesis_rl.rl.gates), "
                f"got {self.gate!r}"
            )
        if self.gate_matched and self.gate in ("none", "random"):
            raise ValueError(
                f"DynaPPOConfig.gate_matched matches a gate that selects; gate {self.gate!r} "
                "has no selection to match"
            )
        if not self.gate_k > 0:
            raise ValueError(
                f"DynaPPOConfig.gate_k must be > 0 (the interval is μ ± kσ), got {self.gate_k!r}"
            )
        if not 0.0 < self.uncertainty_quantile <= 1.0:
            raise ValueError(
                "DynaPPOConfig.uncertainty_quantile must lie in (0, 1], "
                f"got {self.uncertainty_quantile!r}"
            )
        for name in ("max_rejections", "parallel_rollouts", "random_gate_pilot"):
            v = getattr(self, name)
            if v < 1:
                raise ValueError(f"DynaPPOConfig.{name} must be a positive integer, got {v!r}")
        if self.diagnostics_every < 0:
            raise ValueError(
                "DynaPPOConfig.diagnostics_every must be an integer >= 0, "
                f"got {self.diagnostics_every!r}"
            )


PPO_FIELDS = {f.name for f in dataclasses.fields(ppo.PPOConfig)}
MODEL_FIELDS = {f.name for f in dataclasses.fields(ModelConfig)}
OWN_FIELDS = {f.name for f in dataclasses.fields(DynaPPOConfig)} - {"ppo", "model"}


def make_config(**params: Any) -> DynaPPOConfig:
    """A :class:`DynaPPOConfig` from flat keyword parameters (``env_id=..., total_steps=...,
    gate=...``).

    PPO fields go to ``ppo``, model fields to ``model`` (``hidden_size`` means the PPO one;
    ``model_hidden_size`` the models'). An unknown name is a ``ValueError`` listing the known ones.
    """
    p, m, own = {}, {}, {}
    for key, value in params.items():
        if key.startswith("model_") and key[6:] in MODEL_FIELDS and key != "model_steps":
            m[key[6:]] = value
        elif key in OWN_FIELDS:
            own[key] = value
        elif key in PPO_FIELDS:
            p[key] = value
        elif key in MODEL_FIELDS:
            m[key] = value
        else:
            known = sorted(OWN_FIELDS | PPO_FIELDS | MODEL_FIELDS)
            raise ValueError(f"unknown Dyna-PPO parameter {key!r}; known: {', '.join(known)}")
    return DynaPPOConfig(ppo=ppo.PPOConfig(**p), model=ModelConfig(**m), **own)


# ============================================================================ the agent
@dataclasses.dataclass
class DynaPPOResult:
    """PPO's per-update curve with the model's per-epoch diagnostics, per-episode returns,
    extras; ``resumed_at`` and ``exact_resume`` as :class:`thesis_rl.rl.ppo.PPOResult`'s."""

    config: DynaPPOConfig
    seed: int
    curve: dict[str, np.ndarray]
    episodes: dict[str, np.ndarray]
    diagnostics: dict[str, Any]
    agent: ppo.ActorCritic
    wall_time_s: float
    resumed_at: list[int] = dataclasses.field(default_factory=list)
    exact_resume: bool = True


EPOCH_COLUMNS = (
    "real_reward_sum",
    "sim_kept",
    "sim_candidates",
    "sim_accepted",
    "sim_skipped",
    "ref_centred_k1",
    "ref_centred_k2",
    "ref_centred_k3",
    "ref_literal",
    "pilot_accept_k1",
    "gate_threshold",
    "onestep_error",
    "calib_rho",
    "model_loss",
    "t_fit_s",
    "t_sim_s",
    "sim_discarded",
    "gate_k_calibrated",
    "selection_kl",
    *CHECK_COLUMNS,
)


class DynaHook:
    """Dyna-PPO's model side: the ``extra_transitions`` hook of :class:`thesis_rl.rl.ppo.Runner`.

    Called once per epoch with the epoch's real batch (``hook(agent, real, rng)``), it logs
    the epoch's state statistics, fits the models of :mod:`thesis_rl.rl.dynamics` on the real
    transitions, simulates ``cfg.model_steps`` gated model steps and returns them as a
    simulated :class:`thesis_rl.rl.ppo.Batch` (or ``None``: no model, or skipped).

    ``log``: one list per column of ``EPOCH_COLUMNS``, one entry per epoch (``t_fit_s`` and
    ``t_sim_s`` are wall-clock times; in a population ``t_fit_s`` is the whole time of the fit
    that its runs shared); ``diag``: every ``cfg.diagnostics_every`` epochs,
    calibration pairs and k-step errors; ``model``: the
    :class:`~thesis_rl.rl.dynamics.EnvModel` (``None`` when
    ``model_steps`` is 0); ``epoch``: epochs so far. :meth:`state_dict` and
    :meth:`load_state_dict` carry all of it (the models' networks, optimiser, normalisers and
    RNGs included) through a checkpoint of :func:`thesis_rl.rl.ppo.train`.
    """

    def __init__(self, cfg: DynaPPOConfig, obs_dim: int, act_dim: int, low, high, seed: int):
        self.cfg, self.low, self.high = cfg, low, high
        self.log: dict[str, list] = {k: [] for k in EPOCH_COLUMNS}
        self.diag: dict[str, Any] = {"calibration": [], "k_step": []}
        self.model = None
        if cfg.model_steps > 0:
            if GATES[
                cfg.gate
            ].ensemble:  # deterministic members; their disagreement is the uncertainty
                self.model = EnvModel(
                    obs_dim,
                    act_dim,
                    dataclasses.replace(cfg.model, dropout_rate=0.0),
                    seed,
                    ensemble=cfg.model.ensemble_size,
                )
            else:
                self.model = EnvModel(obs_dim, act_dim, cfg.model, seed)
        self.check = ModelCheck(obs_dim, act_dim) if self.model is not None else None
        self.epoch = 0

    def __call__(
        self, agent: ppo.ActorCritic, real: ppo.Batch, rng: np.random.Generator
    ) -> ppo.Batch | None:
        return ppo.serve_alone(self.steps(agent, real, rng))

    def steps(self, agent: ppo.ActorCritic, real: ppo.Batch, rng: np.random.Generator):
        """The epoch of a call of the hook as a generator that yields its model fit as a
        :class:`~thesis_rl.rl.model_population.FitRequest` and returns the simulated batch,
        so that a population fits its runs' models together
        (:func:`thesis_rl.rl.ppo.serve_together`)."""
        log = self.log
        self.epoch += 1
        obs = real.obs.numpy().astype(np.float64)
        mu, sigma = obs.mean(0), obs.std(0) + 1e-12  # Alg. 1 l. 11
        row = dict.fromkeys(EPOCH_COLUMNS, float("nan"))
        row.update(
            real_reward_sum=float(real.rewards.sum()),
            sim_kept=0,
            sim_candidates=0,
            sim_accepted=0,
            sim_skipped=False,
            t_fit_s=0.0,
            t_sim_s=0.0,
        )
        for k in (1, 2, 3):
            row[f"ref_centred_k{k}"] = float(gates.centred_gate(obs, mu, sigma, k).mean())
        row["ref_literal"] = float(gates.literal_gate(obs, sigma).mean())
        sim = None
        if self.model is not None:
            sim = yield from self._model_epoch(agent, real, rng, mu, sigma, row)
        for k in EPOCH_COLUMNS:
            log[k].append(row[k])
        return sim

    def _model_epoch(self, agent, real, rng, mu, sigma, row) -> ppo.Batch | None:
        cfg, model = self.cfg, self.model
        obs, nxt = real.obs.numpy(), real.next_obs.numpy()
        acts = scale_actions(real.actions.numpy(), self.low, self.high)
        threshold = float("nan")
        if model.fitted:  # the epoch's new data is held out from the model fitted so far
            o, a = torch.as_tensor(obs), torch.as_tensor(acts, dtype=torch.float32)
            pred, spread, _, _ = model.predict(o, a)
            err = np.sqrt(
                (((pred.numpy() - nxt) / sigma) ** 2).mean(-1)
            )  # (T,) normalised RMS error
            score = gates.uncertainty_score(spread.numpy(), sigma)
            row["onestep_error"] = float(err.mean())
            row["calib_rho"] = spearman(score, err)
            threshold = float(np.quantile(score, cfg.uncertainty_quantile))
            if cfg.diagnostics_every and self.epoch % cfg.diagnostics_every == 0:
                pick = rng.choice(len(err), size=min(256, len(err)), replace=False)
                self.diag["calibration"].append(
                    {"epoch": self.epoch, "score": score[pick], "error": err[pick]}
                )
                self.diag["k_step"].append(
                    {
                        "epoch": self.epoch,
                        "error": k_step_errors(model, real, self.low, self.high, sigma, rng=rng),
                    }
                )
        row["gate_threshold"] = threshold
        # the validity check, on this epoch's data before anything is fitted on it
        ends = real.ends.numpy()
        row.update(self.check.measure(obs, acts, nxt, ends, sigma, model=model, seed=self.epoch))
        known = ~np.isnan(nxt).any(1)
        self.check.update(obs[known], acts[known], nxt[known])
        request = FitRequest(model, (obs, acts, real.rewards.numpy(), nxt, real.terminated.numpy()))
        fit = yield request  # served alone, or with the other runs' of a population
        row["model_loss"] = fit["model_loss"]
        row["t_fit_s"] = request.seconds  # in a population: the shared fit's
        t1 = time.perf_counter()
        # one-step predictions from real states under the current policy: the model's own acceptance
        pick = rng.integers(0, len(obs), cfg.random_gate_pilot)
        with torch.no_grad():
            o = torch.as_tensor(obs[pick])
            a = ppo.mlp_forward(agent.actor, o)[0] + agent.log_std.exp() * torch.randn(
                (len(pick), acts.shape[1]), generator=model.gen
            )
        pred, _, _, _ = model.predict(
            o, torch.as_tensor(scale_actions(a.numpy(), self.low, self.high), dtype=torch.float32)
        )
        p_e = float(gates.centred_gate(pred.numpy(), mu, sigma, 1.0).mean())
        row["pilot_accept_k1"] = p_e
        k_cal = gates.calibrated_k(nxt, mu, sigma, cfg.gate_share)
        row["gate_k_calibrated"] = k_cal
        accept_fn = self._gate(mu, sigma, threshold, p_e, rng, k_cal)
        if (
            accept_fn is None
        ):  # the uncertainty gates need a held-out reference: none before the first fit
            row["sim_skipped"] = True
            row["t_sim_s"] = time.perf_counter() - t1
            return None
        # the random gates draw from the run
        measure_bias = cfg.gate not in ("none", "random") and not cfg.gate_matched
        if measure_bias and cfg.diagnostics_every and self.epoch % cfg.diagnostics_every == 0:
            states = obs[np.random.default_rng(self.epoch).choice(len(obs), min(32, len(obs)))]
            q = acceptance_by_action(
                agent, model, states, accept_fn, self.low, self.high, seed=self.epoch
            )
            row["selection_kl"] = float(np.nanmean(selection_kl(q)))
        res = simulate(agent, model, obs, cfg, accept_fn, self.low, self.high, rng)
        row.update(
            sim_candidates=res.candidates,
            sim_accepted=res.accepted,
            sim_discarded=res.discarded,
            sim_skipped=res.skipped,
            sim_kept=0 if res.batch is None else len(res.batch),
            t_sim_s=time.perf_counter() - t1,
        )
        return res.batch

    def state_dict(self) -> dict[str, Any]:
        """The hook's state for a checkpoint: its config, epoch counter, log, diagnostics and
        model (tensors, numbers, NumPy arrays and containers only)."""
        return {
            "config": dataclasses.asdict(self.cfg),
            "epoch": self.epoch,
            "log": self.log,
            "diag": self.diag,
            "model": None if self.model is None else model_state(self.model),
            "check": None if self.check is None else self.check.state_dict(),
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Continue from ``state`` (:meth:`state_dict`); a hook of another config is an error
        (``ppo.total_steps`` may differ: a run may be extended, as in PPO's checkpoints)."""
        mine = dataclasses.asdict(self.cfg)
        theirs = {**state["config"], "ppo": {**state["config"]["ppo"]}}
        theirs["ppo"]["total_steps"] = mine["ppo"]["total_steps"]
        if theirs != mine:
            raise ValueError(
                "the checkpoint's Dyna-PPO hook has another configuration; delete the checkpoint "
                "or pass another path"
            )
        self.epoch, self.log, self.diag = int(state["epoch"]), state["log"], state["diag"]
        if self.model is not None:
            load_model_state(self.model, state["model"])
        if self.check is not None and state.get("check") is not None:
            self.check.load_state_dict(state["check"])

    def _gate(self, mu, sigma, threshold, p_e, rng, k_cal=float("nan")):
        """The accept function of the configured gate (:data:`thesis_rl.rl.gates.GATES`), or
        ``None`` where it needs a held-out reference that the model does not have yet."""
        gate = GATES[self.cfg.gate]
        if gate.needs_reference and np.isnan(threshold):
            return None
        ctx = gates.GateContext(mu, sigma, self.cfg.gate_k, threshold, p_e, rng, k_cal)
        return lambda x, s: gate.accept(ctx, x, s)


def train(
    cfg: DynaPPOConfig,
    seed: int = 0,
    *,
    run_path: str | Path | None = None,
    checkpoint_path: str | Path | None = None,
    progress: bool | None = None,
    scale: str | None = None,
    command: str | None = None,
) -> DynaPPOResult:
    """Algorithm 1: PPO on ``cfg.ppo.env_id`` with ``cfg.model_steps`` gated model steps per epoch.

    ``run_path`` stores the merged per-epoch table (PPO's curve plus the model's columns) and
    the episodes and diagnostics with :func:`thesis_rl.core.results.save_run`; its meta has
    ``resumed_at`` (the epochs after which the run was resumed, [] if none) and
    ``exact_resume``. ``checkpoint_path`` checkpoints every ``cfg.ppo.checkpoint_every`` epochs
    (PPO's checkpoint, with the :class:`DynaHook`'s state inside) and resumes from an existing
    checkpoint exactly: the resumed run gives the uninterrupted run's numbers (all but the
    wall-clock columns ``wall_time_s``, ``t_fit_s``, ``t_sim_s``). A grid skips finished run
    files (:mod:`thesis_rl.repro.sweep`).
    """
    from thesis_rl.core.scale import get_scale

    scale = get_scale(scale)
    hook = make_hook(cfg, seed)
    res = ppo.train(
        cfg.ppo,
        seed,
        extra_transitions=hook,
        checkpoint_path=checkpoint_path,
        progress=progress,
        scale=scale,
    )
    return _finish(cfg, res, hook, run_path, scale, command, {"mode": "single", "size": 1})


def train_population(
    cfg: DynaPPOConfig,
    seeds: Sequence[int],
    *,
    run_paths: Sequence[str | Path] | None = None,
    checkpoint_paths: Sequence[str | Path] | None = None,
    progress: bool | None = None,
    scale: str | None = None,
    commands: Sequence[str | None] | None = None,
) -> list[DynaPPOResult]:
    """:func:`train` for K seeds in one process (:func:`thesis_rl.rl.ppo.train_population`):
    each seed has its own :class:`DynaHook` (models, generators, gate), the PPO updates are
    batched, and each run equals its separate run bit for bit. One run file and one checkpoint
    per seed, in :func:`train`'s formats."""
    from thesis_rl.core.scale import get_scale

    scale = get_scale(scale)
    hooks = [make_hook(cfg, s) for s in seeds]
    results = ppo.train_population(
        cfg.ppo,
        seeds,
        hooks=hooks,
        checkpoint_paths=checkpoint_paths,
        progress=progress,
        scale=scale,
    )
    runner = {"mode": "population", "size": len(seeds)}
    paths = run_paths or [None] * len(seeds)
    cmds = commands or [None] * len(seeds)
    return [
        _finish(cfg, res, hook, path, scale, cmd, runner)
        for res, hook, path, cmd in zip(results, hooks, paths, cmds)
    ]


def make_hook(cfg: DynaPPOConfig, seed: int) -> DynaHook:
    """The :class:`DynaHook` of one run on ``cfg.ppo.env_id`` (its shapes and action bounds)."""
    env = ppo.make_env(cfg.ppo.env_id)
    obs_dim, act_dim = env.observation_space.shape[0], env.action_space.shape[0]
    low, high = env.action_space.low.astype(np.float64), env.action_space.high.astype(np.float64)
    env.close()
    return DynaHook(cfg, obs_dim, act_dim, low, high, seed)


def _finish(cfg, res, hook, run_path, scale, command, runner) -> DynaPPOResult:
    """A run's result (PPO's curve merged with the model's columns), and its run file."""
    from thesis_rl.core.results import save_run

    curve = {**res.curve, **{k: np.asarray(v, dtype=float) for k, v in hook.log.items()}}
    diag = hook.diag  # arrays; save_run writes them as JSON lists
    out = DynaPPOResult(
        cfg,
        res.seed,
        curve,
        res.episodes,
        diag,
        res.agent,
        res.wall_time_s,
        res.resumed_at,
        res.exact_resume,
    )
    if run_path is not None:
        save_run(
            run_path,
            curve,
            config=cfg,
            seed=res.seed,
            scale=scale,
            wall_time_s=res.wall_time_s,
            command=command,
            extra={
                "episodes": res.episodes,
                "diagnostics": diag,
                "resumed_at": res.resumed_at,
                "exact_resume": res.exact_resume,
                "runner": runner,
            },
        )
    return out
