"""One PPO run step by step (:class:`Runner`: ``collect`` then ``update``), :func:`train` as a
loop over it with checkpoints that resume exactly, and the readers of its results."""

from __future__ import annotations

import dataclasses
import random
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import torch

from thesis_rl.core.optim import FlatAdam
from thesis_rl.rl.ppo.core import (
    ActorCritic,
    Batch,
    PPOConfig,
    check_env,
    concat_batches,
    make_env,
    ppo_update,
)
from thesis_rl.rl.ppo.rollout import Rollout, collect

# ============================================================================ training
CURVE_COLUMNS = (
    "update",
    "env_steps",
    "episodes",
    "mean_return",
    "wall_time_s",
    "simulated_steps",
    "approx_kl",
    "clip_fraction",
    "value_loss",
    "policy_std",
    "obs_rms",
    "obs_max",
)
"""The per-update learning curve of a run (one row per update)."""

CHECKPOINT_FORMAT = "thesis-rl-ppo-checkpoint-2"
"""Marks a checkpoint that resumes exactly (one with a :class:`Rollout`); older ones lack it."""


@dataclasses.dataclass
class PPOResult:
    """Per-update learning curve, per-episode returns, the trained agent, and how the run went.

    ``resumed_at``: the updates after which the run was resumed from a checkpoint (empty if it
    ran in one go); ``exact_resume``: whether every resume was exact (false only for a run
    resumed from a checkpoint written before exact resume).
    """

    config: PPOConfig
    seed: int
    curve: dict[str, np.ndarray]  # one row per update: env_steps, episodes, mean_return, ...
    episodes: dict[str, np.ndarray]  # one row per finished episode: end_step, return, length
    agent: ActorCritic
    wall_time_s: float
    resumed_at: list[int] = dataclasses.field(default_factory=list)
    exact_resume: bool = True


ExtraTransitions = Callable[[ActorCritic, Batch, np.random.Generator], "Batch | None"]
"""A hook that adds transitions to each update's batch (Dyna-PPO's simulated ones). A hook
may also have ``steps(agent, batch, rng)``, a generator of the same answer that yields the
requests it needs served (a model fit): each request has ``serve()`` and a static
``serve_together(requests)``, so that a population serves its runs' requests at once
(:func:`serve_together`)."""


def hook_steps(hook: ExtraTransitions, agent: ActorCritic, batch: Batch, rng):
    """``hook``'s generator of requests on ``batch`` (an ``ExtraTransitions`` hook); for a hook
    without ``steps``, one that yields nothing and returns the hook's answer."""
    if hasattr(hook, "steps"):
        return hook.steps(agent, batch, rng)
    return _answer(hook, agent, batch, rng)


def _answer(hook, agent, batch, rng):
    return hook(agent, batch, rng)
    yield  # a generator that yields nothing


def serve_alone(gen):
    """Run one hook generator (:func:`hook_steps`) to its answer, serving each request on its
    own (``request.serve()``)."""
    try:
        request = next(gen)
        while True:
            request = gen.send(request.serve())
    except StopIteration as stop:
        return stop.value


def serve_together(gens: list) -> list:
    """Run hook generators (:func:`hook_steps`) in lockstep to their answers: at each round
    the pending requests of one type are served by that type's ``serve_together``."""
    out, pending = [None] * len(gens), {}
    for i, g in enumerate(gens):
        try:
            pending[i] = next(g)
        except StopIteration as stop:
            out[i] = stop.value
    while pending:
        by_type: dict[type, list[int]] = {}
        for i, q in pending.items():
            by_type.setdefault(type(q), []).append(i)
        served = {}
        for kind, ix in by_type.items():
            served.update(zip(ix, kind.serve_together([pending[i] for i in ix])))
        pending = {}
        for i, value in served.items():
            try:
                pending[i] = gens[i].send(value)
            except StopIteration as stop:
                out[i] = stop.value
    return out


class Runner:
    """One PPO run, one update at a time: :meth:`collect` a horizon, then :meth:`update` on it.

    Builds the environment (``gymnasium.make(cfg.env_id)``, or ``env_fn()``), seeds every RNG
    from ``seed``, and creates the agent and its :class:`~thesis_rl.core.optim.FlatAdam`;
    :func:`train` is a loop of
    ``runner.update(runner.collect())`` with a progress bar, checkpoints and the run file. The
    state between two updates is :meth:`state_dict` (a checkpoint) and :meth:`load_state_dict`
    continues from one exactly (module docstring, "Exact resume").

    ``extra_transitions(agent, real_batch, rng)`` (the Dyna seam) is called by :meth:`update`
    on each real batch; the batch it returns, if any, joins the update. A hook with state (e.g.
    :class:`thesis_rl.rl.dyna_ppo.DynaHook`) resumes exactly if it has ``state_dict()`` and
    ``load_state_dict(state)``; its state is saved inside the runner's.

    Attributes: ``agent``, ``opt``, ``gen`` (torch, the policy noise and minibatch order),
    ``rng`` (NumPy, passed to the hook), ``rollout`` (:class:`Rollout`), ``curve`` and
    ``episodes`` (lists so far), ``updates`` and ``steps`` done, ``resumed_at``.
    """

    def __init__(
        self,
        cfg: PPOConfig,
        seed: int = 0,
        *,
        env_fn: Callable[[], object] | None = None,
        extra_transitions: ExtraTransitions | None = None,
    ):
        from thesis_rl.core.seeding import seed_everything

        torch.set_num_threads(1)  # single-threaded torch for repeatability
        env = make_env(cfg.env_id) if env_fn is None else check_env(env_fn(), cfg.env_id)
        self.cfg, self.seed, self.extra_transitions = cfg, seed, extra_transitions
        self.rng = seed_everything(seed)
        self.gen = torch.Generator().manual_seed(seed)
        self.agent = ActorCritic(
            env.observation_space.shape[0],
            env.action_space.shape[0],
            cfg.hidden_size,
            cfg.init_log_std,
            cfg.policy,
        )
        self.opt = FlatAdam(
            self.agent.parameters(),
            cfg.learning_rate,
            cfg.adam_eps,
            max_grad_norm=cfg.max_grad_norm,
        )
        self.curve: dict[str, list] = {k: [] for k in CURVE_COLUMNS}
        self.episodes: dict[str, list] = {"end_step": [], "return": [], "length": []}
        self.updates, self.steps = 0, 0
        self.resumed_at: list[int] = []
        self.exact_resume = True
        self.rollout = Rollout.start(env, seed)
        self._episodes_before: int | None = None  # set by collect(), consumed by update()
        self._t0 = time.perf_counter()

    @property
    def n_updates(self) -> int:
        """Updates of the whole run: ``cfg.total_steps // cfg.horizon``."""
        return self.cfg.total_steps // self.cfg.horizon

    @property
    def done(self) -> bool:
        return self.updates >= self.n_updates

    @property
    def wall_time_s(self) -> float:
        """Seconds of training so far, the killed processes' included."""
        return time.perf_counter() - self._t0

    def collect(self) -> Batch:
        """One horizon of real experience from the current policy (Algorithm 1 l. 6-10)."""
        self.begin_collect()
        batch = collect(
            self.rollout, self.agent, self.cfg.horizon, self.gen, self.episodes, self.steps
        )
        self.steps += self.cfg.horizon
        return batch

    def update(self, batch: Batch) -> dict[str, Any]:
        """One PPO update on ``batch`` (the last :meth:`collect`'s) and the hook's transitions.

        Appends the update's row to ``curve`` and returns it. ``simulated_steps`` counts the
        rows of the update's batch flagged ``simulated``.
        """
        batch = self.with_extra(batch)
        return self.record(batch, ppo_update(self.agent, self.opt, batch, self.cfg, self.gen))

    # The three steps of collect() and update() that a population of runs
    # (:class:`thesis_rl.rl.ppo.population.Population`) takes for each of its runs.
    def begin_collect(self) -> None:
        """Mark the start of a horizon (collect and update must alternate)."""
        if self._episodes_before is not None:
            raise RuntimeError("collect() was called twice; update() on the first batch first")
        self._episodes_before = len(self.episodes["return"])

    def with_extra(self, batch: Batch) -> Batch:
        """``batch`` joined by the hook's transitions, if any."""
        if self.extra_transitions is None:
            return self.join(batch, None)
        return self.join(batch, serve_alone(self.extra_steps(batch)))

    def extra_steps(self, batch: Batch):
        """The hook's generator of requests on ``batch`` (:func:`hook_steps`)."""
        if self._episodes_before is None:
            raise RuntimeError("update() needs the batch of a collect() first")
        return hook_steps(self.extra_transitions, self.agent, batch, self.rng)

    def join(self, batch: Batch, extra: Batch | None) -> Batch:
        """``batch`` joined by the hook's answer ``extra`` (None or empty: nothing)."""
        if self._episodes_before is None:
            raise RuntimeError("update() needs the batch of a collect() first")
        if extra is not None and len(extra):
            batch = concat_batches(batch, extra)
        return batch

    def record(self, batch: Batch, stats: dict[str, float]) -> dict[str, Any]:
        """Close the update on ``batch`` with diagnostics ``stats``: append its curve row."""
        new = self.episodes["return"][self._episodes_before :]
        self._episodes_before = None
        self.updates += 1
        row = {
            "update": self.updates,
            "env_steps": self.steps,
            "episodes": len(self.episodes["return"]),
            "mean_return": float(np.mean(new)) if new else float("nan"),
            "wall_time_s": self.wall_time_s,
            "simulated_steps": int(batch.simulated.sum()),
            **stats,
        }
        for k, v in row.items():
            self.curve[k].append(v)
        return row

    def close(self) -> None:
        self.rollout.env.close()

    def result(self) -> PPOResult:
        return PPOResult(
            self.cfg,
            self.seed,
            {k: np.asarray(v) for k, v in self.curve.items()},
            {k: np.asarray(v) for k, v in self.episodes.items()},
            self.agent,
            self.wall_time_s,
            list(self.resumed_at),
            self.exact_resume,
        )

    # ---------------------------------------------------------------- checkpoints
    def state_dict(self) -> dict[str, Any]:
        """Everything the next update depends on, as tensors, numbers, strings and containers.

        Networks and optimiser, every RNG (the torch generator, the NumPy generator, the global
        torch, NumPy and Python RNGs), the episode in progress (:meth:`Rollout.state_dict`), the
        curve and episodes so far with their counters, and the hook's state.
        """
        if self._episodes_before is not None:
            raise RuntimeError("a checkpoint is taken between updates, not after a collect()")
        hook = self.extra_transitions
        py_version, py_state, py_gauss = random.getstate()
        np_global = np.random.get_state(legacy=False)
        return {
            "format": CHECKPOINT_FORMAT,
            "config": dataclasses.asdict(self.cfg),
            "seed": self.seed,
            "agent": self.agent.state_dict(),
            "opt": self.opt.state_dict(),
            "gen": self.gen.get_state(),
            "rng": self.rng.bit_generator.state,
            "torch_rng": torch.get_rng_state(),
            "python_rng": [py_version, list(py_state), py_gauss],
            "numpy_global_rng": {
                **np_global,
                "state": {**np_global["state"], "key": np_global["state"]["key"].tolist()},
            },
            "curve": self.curve,
            "episodes": self.episodes,
            "update": self.updates,
            "steps": self.steps,
            "elapsed": self.wall_time_s,
            "rollout": self.rollout.state_dict(),
            "resumed_at": list(self.resumed_at),
            "exact_resume": self.exact_resume,
            "hook": hook.state_dict() if hasattr(hook, "state_dict") else None,
        }

    def load_state_dict(self, state: dict[str, Any], source: str | Path = "checkpoint") -> None:
        """Continue from ``state`` (:meth:`state_dict`), exactly; ``source`` names it in errors.

        The config may differ in ``total_steps`` only (a run may be extended); the seed must be
        the same. The episode in progress is replayed (:meth:`Rollout.restore`). A checkpoint
        written before exact resume (no episode in it) continues with a fresh, seeded reset, as
        those runs did, and the run is marked ``exact_resume = False``.
        """
        cfg = self.cfg
        # a checkpoint written before the Beta policy existed is a Gaussian policy's
        old = {"policy": "gaussian", **state["config"], "total_steps": cfg.total_steps}
        same = old == dataclasses.asdict(cfg)
        if not same or state["seed"] != self.seed:
            raise ValueError(
                f"{source}: checkpoint is for another config or seed; delete it or pass another "
                "path"
            )
        hook = self.extra_transitions
        if hasattr(hook, "load_state_dict"):
            if state.get("hook") is None:
                raise ValueError(
                    f"{source}: checkpoint has no state of the extra_transitions hook (it was "
                    "written by a run without one); delete it or pass another path"
                )
            hook.load_state_dict(state["hook"])
        self.agent.load_state_dict(state["agent"])
        self.opt.load_state_dict(state["opt"])
        self.gen.set_state(state["gen"])
        self.rng.bit_generator.state = state["rng"]
        self.curve, self.episodes = state["curve"], state["episodes"]
        self.updates, self.steps = int(state["update"]), int(state["steps"])
        self.resumed_at = [*state.get("resumed_at", []), self.updates]
        env = self.rollout.env
        if state.get("format") == CHECKPOINT_FORMAT:
            self.rollout = Rollout.restore(env, state["rollout"])
            self.exact_resume = bool(state["exact_resume"])
            # the global RNGs last: nothing above may draw from them after they are set
            torch.set_rng_state(state["torch_rng"])
            np_global = state["numpy_global_rng"]
            key = np.asarray(np_global["state"]["key"], dtype=np.uint32)
            np.random.set_state({**np_global, "state": {**np_global["state"], "key": key}})
            version, py_state, gauss = state["python_rng"]
            random.setstate((version, tuple(py_state), gauss))
        else:  # before exact resume: a fresh episode, seeded by the update
            self.rollout = Rollout.start(env, self.seed + 7919 * self.updates)
            self.exact_resume = False
        self._t0 = time.perf_counter() - float(state["elapsed"])


def train(
    cfg: PPOConfig,
    seed: int = 0,
    *,
    extra_transitions: ExtraTransitions | None = None,
    run_path: str | Path | None = None,
    checkpoint_path: str | Path | None = None,
    progress: bool | None = None,
    scale: str | None = None,
    env_fn: Callable[[], object] | None = None,
    command: str | None = None,
) -> PPOResult:
    """Train PPO on ``cfg.env_id`` for ``cfg.total_steps`` environment steps (a :class:`Runner`
    loop).

    ``env_fn`` (optional): a function of no arguments that builds the environment instead of
    ``gymnasium.make(cfg.env_id)`` (e.g. CarRacing seen through frozen latent codes,
    :func:`thesis_rl.representation.latent.make_latent_env`); ``cfg.env_id`` then only names it.

    ``extra_transitions(agent, real_batch, rng)`` (optional, the Dyna seam) may return a
    :class:`Batch` of simulated transitions to add to each update. ``run_path`` writes the
    curve with :func:`thesis_rl.core.results.save_run`; its meta has ``resumed_at`` (the updates
    after which the run was resumed, [] if none) and ``exact_resume``. ``checkpoint_path`` saves
    every ``cfg.checkpoint_every`` updates (and after the last) and resumes from an existing
    checkpoint, exactly: a resumed run gives the numbers of an uninterrupted one (all but the
    wall-clock times). ``command`` is the command line the run file records (default: this
    process's, :func:`thesis_rl.core.results.portable_command`). ``progress``: a tqdm bar
    (default: only on a terminal and not at smoke scale). Single-threaded torch for
    repeatability.
    """
    from tqdm import tqdm

    from thesis_rl.core.results import load_checkpoint, save_checkpoint
    from thesis_rl.core.scale import get_scale

    scale = get_scale(scale)
    runner = Runner(cfg, seed, env_fn=env_fn, extra_transitions=extra_transitions)
    ckpt = load_checkpoint(checkpoint_path) if checkpoint_path else None
    if ckpt is not None:
        runner.load_state_dict(ckpt, source=checkpoint_path)
    show = progress if progress is not None else (sys.stderr.isatty() and scale != "smoke")
    bar = tqdm(
        total=runner.n_updates * cfg.horizon,
        initial=runner.steps,
        disable=not show,
        unit="step",
        desc=cfg.env_id,
    )
    while not runner.done:
        row = runner.update(runner.collect())
        bar.update(cfg.horizon)
        bar.set_postfix(ret=f"{row['mean_return']:.1f}")
        if checkpoint_path and (
            runner.updates % cfg.checkpoint_every == 0 or runner.updates == runner.n_updates
        ):
            save_checkpoint(checkpoint_path, runner.state_dict())
    bar.close()
    runner.close()
    result = runner.result()
    if run_path is not None:
        save_result(run_path, result, scale, runner={"mode": "single", "size": 1}, command=command)
    return result


def save_result(
    run_path: str | Path,
    result: PPOResult,
    scale: str,
    *,
    runner: dict[str, Any],
    command: str | None = None,
) -> None:
    """The run file of a PPO run (:func:`thesis_rl.core.results.save_run`): the curve, and in
    its meta the episodes, ``resumed_at``, ``exact_resume`` and which ``runner`` produced it
    (``{"mode": "single"}`` or ``{"mode": "population", "size": K}``)."""
    from thesis_rl.core.results import save_run

    save_run(
        run_path,
        result.curve,
        config=result.config,
        seed=result.seed,
        scale=scale,
        wall_time_s=result.wall_time_s,
        command=command,
        extra={
            "episodes": result.episodes,
            "resumed_at": result.resumed_at,
            "exact_resume": result.exact_resume,
            "runner": runner,
        },
    )


def final_return(episodes: dict[str, np.ndarray], last: int = 10) -> float:
    """Mean return of the last ``last`` finished episodes (the 'final return' of a run)."""
    r = np.asarray(episodes["return"], dtype=float)
    if r.size == 0:
        raise ValueError("no finished episode: train longer than one episode to get a final return")
    return float(r[-last:].mean())


def returns_per_window(
    episodes: dict[str, np.ndarray], window: int, total_steps: int
) -> np.ndarray:
    """Mean return of the episodes ending in each consecutive window of ``window`` env steps.

    Puts runs that log per episode (e.g. SB3's Monitor) and ours on one grid; NaN where no
    episode ended in a window. Window k covers env steps (k·window, (k+1)·window].
    """
    if window < 1 or total_steps < window:
        raise ValueError(
            f"need 1 <= window <= total_steps, got window={window}, total_steps={total_steps}"
        )
    end = np.asarray(episodes["end_step"], dtype=np.int64)
    ret = np.asarray(episodes["return"], dtype=float)
    k = (end - 1) // window  # (E,) window index of each episode's last step
    n = total_steps // window
    keep = k < n
    sums = np.bincount(k[keep], weights=ret[keep], minlength=n)
    counts = np.bincount(k[keep], minlength=n)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(counts > 0, sums / np.maximum(counts, 1), np.nan)


def random_policy_returns(
    env_id: str, seeds: tuple[int, ...] = (0,), episodes: int = 10
) -> np.ndarray:
    """Returns of ``episodes`` episodes per seed of the uniformly random policy: the floor a
    learner must beat."""
    env = make_env(env_id)
    out = []
    for seed in seeds:
        env.reset(seed=seed)
        env.action_space.seed(seed)
        for _ in range(episodes):
            env.reset()
            total, done = 0.0, False
            while not done:
                _, r, term, trunc, _ = env.step(env.action_space.sample())
                total, done = total + float(r), term or trunc
            out.append(total)
    env.close()
    return np.asarray(out)


def random_policy_states(env_id: str, steps: int, seed: int = 0) -> np.ndarray:
    """The ``steps`` states the uniformly random policy visits on ``env_id`` from a reset with
    ``seed``, resetting at every episode's end: real states with no learner in the loop, the
    reference of Chapter 3's gate (Fig. 3.2)."""
    env = make_env(env_id)
    obs, _ = env.reset(seed=seed)
    env.action_space.seed(seed)
    out = []
    for _ in range(steps):
        out.append(obs)
        obs, _, term, trunc, _ = env.step(env.action_space.sample())
        if term or trunc:
            obs, _ = env.reset()
    env.close()
    return np.asarray(out)
