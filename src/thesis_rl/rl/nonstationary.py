"""Non-stationary mazes: Dyna-Q, Dyna-Q+ and Dyna-Q with the entropy-adaptive step size (§5.1).

Thesis §5.1 motivates the entropy-adaptive learning rate (Eq. 5.1) with Sutton &
Barto's Blocking Maze and Shortcut Maze, where a wall moves after some steps, and
with Dyna-Q+ as the classical answer -- but tests the idea only on a bandit. This
module runs the thesis's proposed direction:

- :class:`ChangingMaze` -- two :class:`thesis_rl.rl.mdp.Maze` layouts and the time step
  at which the first is replaced by the second. :data:`BLOCKING_MAZE` is S&B's
  Example 8.2 / Fig. 8.4 (the short path on the right is blocked after 1000 steps,
  a longer one opens on the left); :data:`SHORTCUT_MAZE` is Example 8.3 / Fig. 8.5
  (a shorter path opens on the right after 3000 steps).
- :func:`run` -- one agent on one task for ``total_steps`` time steps, returning the
  cumulative reward (goals reached) after every step, the quantity of Figs 8.4/8.5.
  Agents: ``"dyna_q"`` (S&B §8.2), ``"dyna_q_plus"`` (S&B §8.3: planning reward
  r + kappa sqrt(tau), untried actions modelled as "stay, reward 0"),
  ``"entropy_dyna_q"`` (Dyna-Q whose step size in every update of state s is
  Eq. 5.1 at the entropy of softmax(Q(s, .) / T)), and ``"dyna_q_alpha1"`` /
  ``"dyna_q_plus_alpha1"`` (step size 1: the largest valid rate, a reference for "just learn
  faster").
- :func:`train` -- every agent, ``runs`` seeds, with a progress bar and an optional
  checkpoint so an interrupted long run resumes.
- :func:`change_table` -- the run file's table: reward before and after the change.

``thesis-rl run changing_maze`` runs both tasks, checkpointed, at the active scale.

S&B give the layouts, the change times and the horizons, not alpha, epsilon, n or
kappa; the values below are our choices and are stated in each field's docstring.

References: Sutton & Barto (2018) §8.3, Examples 8.2-8.3, Figs 8.4-8.5; Nagata (2022) §5.1, Eq. 5.1.
"""

from __future__ import annotations

import math
import os
import random
import sys
from dataclasses import asdict, dataclass, field, replace

import numpy as np

from thesis_rl.core.validation import check_field_types
from thesis_rl.rl.bandit import entropy_adaptive_lr
from thesis_rl.rl.mdp import Maze, check_gamma, epsilon_greedy, td_error

LN4 = math.log(4.0)
AGENTS: tuple[str, ...] = (
    "dyna_q",
    "dyna_q_plus",
    "entropy_dyna_q",
    "dyna_q_alpha1",
    "dyna_q_plus_alpha1",
)
AGENT_LABELS = {
    "dyna_q": "Dyna-Q",
    "dyna_q_plus": "Dyna-Q+",
    "entropy_dyna_q": "Dyna-Q, entropy-adaptive step size (Eq. 5.1)",
    "dyna_q_alpha1": "Dyna-Q, step size 1",
    "dyna_q_plus_alpha1": "Dyna-Q+, step size 1",
}


# ============================================================================ the mazes
@dataclass(frozen=True)
class ChangingMaze:
    """A maze whose layout is ``before`` for steps ``t < change_at`` and ``after`` from then on."""

    name: str
    before: Maze
    after: Maze
    change_at: int

    def __post_init__(self) -> None:
        if self.before.shape != self.after.shape:
            raise ValueError(
                f"{self.name}: layouts differ in shape, {self.before.shape} vs {self.after.shape}"
            )
        if self.before.start != self.after.start or self.before.goals != self.after.goals:
            raise ValueError(
                f"{self.name}: start and goals must be the same before and after the change"
            )
        if self.change_at < 1:
            raise ValueError(f"{self.name}: change_at must be >= 1, got {self.change_at}")

    def maze_at(self, t: int) -> Maze:
        """The layout in force at time step ``t`` (0-based)."""
        return self.after if t >= self.change_at else self.before

    @property
    def n_states(self) -> int:
        return self.before.n_states

    @property
    def n_actions(self) -> int:
        return self.before.n_actions


_TOP = ("........G", ".........", ".........")
_BOTTOM = (".........", "...S.....")
BLOCKING_MAZE = ChangingMaze(
    "blocking",
    Maze(_TOP + ("########.",) + _BOTTOM),  # the only gap is on the right: shortest path 16 steps
    Maze(_TOP + (".########",) + _BOTTOM),  # right blocked, gap on the left: shortest path 22 steps
    change_at=1000,
)
"""S&B Example 8.2 / Fig. 8.4: 6 x 9 grid, S in the bottom row, G top right.

The wall moves after 1000 steps."""
SHORTCUT_MAZE = ChangingMaze(
    "shortcut",
    Maze(_TOP + (".########",) + _BOTTOM),  # the long way round on the left
    Maze(_TOP + (".#######.",) + _BOTTOM),  # a shortcut opens on the right, the left path stays
    change_at=3000,
)
"""S&B Example 8.3 / Fig. 8.5: same grid; a shorter path on the right opens after 3000 steps."""
TASKS = {"blocking": BLOCKING_MAZE, "shortcut": SHORTCUT_MAZE}


# ============================================================================ the config
@dataclass(frozen=True)
class NonstationaryConfig:
    """One task and the agents' hyperparameters (S&B §8.3 where given, else our choices)."""

    task: str = "blocking"
    """'blocking' (S&B Example 8.2) or 'shortcut' (Example 8.3)."""
    total_steps: int = 3000
    """Time steps per run (S&B Fig. 8.4: 3000 for blocking; Fig. 8.5: 6000 for shortcut)."""
    change_at: int = 1000
    """Time step of the wall change (S&B: 1000 for blocking, 3000 for shortcut)."""
    runs: int = 100
    """Independent runs per agent (not given by S&B; ours)."""
    alpha: float = 0.1
    """Dyna-Q/Dyna-Q+ step size (not given for Figs 8.4/8.5; S&B's Dyna-maze value, Example 8.1)."""
    gamma: float = 0.95
    """Discount (S&B Example 8.1)."""
    epsilon: float = 0.1
    """epsilon-greedy exploration (S&B Example 8.1)."""
    planning_steps: int = 10
    """n planning updates per real step (not given for Figs 8.4/8.5; ours)."""
    kappa: float = 1e-4
    """Dyna-Q+ bonus weight in r + kappa sqrt(tau) (not given by S&B; ours; shortcut maze: 1e-3)."""
    base_lr: float = 0.1
    """Eq. 5.1 base_lr (maze agent): Dyna-Q's alpha, so the two differ only by the entropy term."""
    const: float = 0.0
    """Eq. 5.1 const (ours): 0, so the adaptive rate never falls below Dyna-Q's alpha."""
    uncertainty_weight: float = (1.0 - 0.1) / LN4
    """Eq. 5.1 uncertainty_weight (ours): the rate is 1 at a uniform 4-action policy (H = ln 4)."""
    entropy_temperature: float = 0.02
    """Softmax temperature for H (ours): about the Q gap of a one-step detour at mid-maze values."""
    seed: int = 0
    """Run i of every agent uses seed ``seed + i``."""

    def __post_init__(self) -> None:
        check_field_types(self)  # first: a wrong type is a ValueError naming the field
        if self.task not in TASKS:
            raise ValueError(f"unknown task {self.task!r}; choose one of {sorted(TASKS)}")
        if self.total_steps < 2:
            raise ValueError(f"total_steps must be >= 2, got {self.total_steps}")
        if not 1 <= self.change_at < self.total_steps:
            raise ValueError(
                f"change_at={self.change_at} must lie inside the horizon "
                f"[1, total_steps={self.total_steps}); "
                "a change at or beyond the horizon never happens"
            )
        if self.runs < 1:
            raise ValueError(f"runs must be >= 1, got {self.runs}")
        for name in ("alpha", "base_lr"):
            if not 0.0 < getattr(self, name) <= 1.0:
                raise ValueError(f"{name} must lie in (0, 1], got {getattr(self, name)}")
        check_gamma(self.gamma)
        if not 0.0 <= self.epsilon <= 1.0:
            raise ValueError(f"epsilon must lie in [0, 1], got {self.epsilon}")
        if self.planning_steps < 0:
            raise ValueError(f"planning_steps must be >= 0, got {self.planning_steps}")
        if self.kappa < 0 or self.uncertainty_weight < 0:
            raise ValueError(
                "kappa and uncertainty_weight must be >= 0, got "
                f"{self.kappa}, {self.uncertainty_weight}"
            )
        if not self.entropy_temperature > 0:
            raise ValueError(f"entropy_temperature must be > 0, got {self.entropy_temperature}")

    @property
    def maze(self) -> ChangingMaze:
        return replace(TASKS[self.task], change_at=self.change_at)


BLOCKING = NonstationaryConfig()
"""S&B Fig. 8.4 settings: change after 1000 of 3000 steps."""
SHORTCUT = NonstationaryConfig(task="shortcut", total_steps=6000, change_at=3000, kappa=1e-3)
"""S&B Fig. 8.5 settings: change after 3000 of 6000 steps."""


# ============================================================================ the equations
def exploration_bonus(kappa: float, tau: float) -> float:
    """Dyna-Q+ planning bonus kappa sqrt(tau) (S&B §8.3).

    tau = steps since the pair was last tried for real.
    """
    if tau < 0:
        raise ValueError(f"tau (steps since last tried) must be >= 0, got {tau}")
    return kappa * math.sqrt(tau)


def policy_entropy(q_row: list[float], temperature: float) -> float:
    """``H(softmax(q / T))`` in nats: 0 if deterministic, ``ln(n_actions)`` for a uniform policy."""
    top = max(q_row)
    w = [math.exp((q - top) / temperature) for q in q_row]
    z = sum(w)
    return -sum(x / z * math.log(x / z) for x in w if x > 0)


def adaptive_step_size(q_row: list[float], cfg: NonstationaryConfig) -> float:
    """Eq. 5.1 at the entropy of the softmax policy in this state, clipped to [0, 1]."""
    h = policy_entropy(q_row, cfg.entropy_temperature)
    return float(entropy_adaptive_lr(h, cfg.base_lr, cfg.const, cfg.uncertainty_weight, 0.0, 1.0))


# ============================================================================ one run
@dataclass
class MazeRun:
    """One agent, one seed: cumulative reward and the step size of the real update, per step."""

    cum_reward: np.ndarray  # (total_steps,)
    step_size: np.ndarray  # (total_steps,)


def run(cfg: NonstationaryConfig, agent: str, seed: int) -> MazeRun:
    """Run ``agent`` on ``cfg.task`` for ``cfg.total_steps`` time steps (reaching G restarts at
    S)."""
    if agent not in AGENTS:
        raise ValueError(f"unknown agent {agent!r}; choose one of {AGENTS}")
    task, rng = cfg.maze, random.Random(seed)
    S, A = task.n_states, task.n_actions
    plus, adaptive = agent.startswith("dyna_q_plus"), agent == "entropy_dyna_q"
    alpha = 1.0 if agent.endswith("_alpha1") else cfg.alpha
    Q = [[0.0] * A for _ in range(S)]
    model: dict[int, dict[int, tuple[float, int, bool]]] = {}
    seen: list[int] = []
    last_tried = [[0] * A for _ in range(S)]
    cum, step_sizes = np.empty(cfg.total_steps), np.empty(cfg.total_steps)
    total, s = 0.0, task.before.start
    for t in range(cfg.total_steps):
        a = epsilon_greedy(Q[s], cfg.epsilon, rng)
        s2, r, done = task.maze_at(t).step(s, a)
        lr = adaptive_step_size(Q[s], cfg) if adaptive else alpha
        Q[s][a] += lr * td_error(Q, s, a, r, s2, done, cfg.gamma)
        if s not in model:
            seen.append(s)
            # Dyna-Q+ (S&B §8.3 footnote): untried actions are modelled as "stay, reward 0"
            model[s] = {b: (0.0, s, False) for b in range(A)} if plus else {}
        model[s][a] = (r, s2, done)
        last_tried[s][a] = t
        for _ in range(cfg.planning_steps):
            ps = seen[rng.randrange(len(seen))]
            acts = model[ps]
            pa = rng.randrange(A) if plus else list(acts)[rng.randrange(len(acts))]
            pr, ps2, pdone = acts[pa]
            if plus:
                pr += exploration_bonus(cfg.kappa, t - last_tried[ps][pa])
            plr = adaptive_step_size(Q[ps], cfg) if adaptive else alpha
            Q[ps][pa] += plr * td_error(Q, ps, pa, pr, ps2, pdone, cfg.gamma)
        total += r
        cum[t], step_sizes[t] = total, lr
        s = task.before.start if done else s2
    return MazeRun(cum, step_sizes)


# ============================================================================ all agents, all runs
@dataclass
class MazeResult:
    """``cum_reward[agent]`` and ``step_size[agent]``: arrays (runs, total_steps). ``resumed_at``:
    the number of finished (agent, run) pairs each time :func:`train` resumed from its checkpoint
    ([] if it never did)."""

    config: NonstationaryConfig
    cum_reward: dict[str, np.ndarray]
    step_size: dict[str, np.ndarray]
    resumed_at: list[int] = field(default_factory=list)

    def reward_after_change(self, agent: str) -> np.ndarray:
        """(runs,) reward collected from the change to the end of the run."""
        c = self.cum_reward[agent]
        return c[:, -1] - c[:, self.config.change_at - 1]


def train(
    cfg: NonstationaryConfig,
    agents: tuple[str, ...] = AGENTS,
    *,
    run_path: str | os.PathLike | None = None,
    checkpoint_path: str | os.PathLike | None = None,
    progress: bool | None = None,
    scale: str | None = None,
    command: str | None = None,
) -> MazeResult:
    """Every agent for ``cfg.runs`` seeds; finished (agent, run) pairs are checkpointed and resumed.

    Resuming is exact: run i of an agent depends only on ``cfg`` and its seed ``cfg.seed + i``
    (its own ``random.Random``), so a train killed at any point and resumed gives the same
    arrays as one never interrupted; the (agent, run) that was running when it was killed is
    run again from its start. A checkpoint written for a different config is refused
    (``ValueError``) rather than mixed in; the finished runs of agents not in ``agents`` are
    kept in it. The result's ``resumed_at`` counts the finished pairs at each resume.
    ``run_path`` writes :func:`change_table` as a run file (with ``scale`` and ``command``).
    """
    import time

    from tqdm import tqdm

    from thesis_rl.core.results import load_checkpoint, save_checkpoint

    t0 = time.perf_counter()
    unknown = [a for a in agents if a not in AGENTS]
    if unknown:
        raise ValueError(f"unknown agent(s) {unknown}; choose from {AGENTS}")
    done: dict[str, list] = {a: [] for a in agents}
    resumed_at: list[int] = []
    if checkpoint_path is not None and (state := load_checkpoint(checkpoint_path)) is not None:
        if state.get("config") != asdict(cfg):
            raise ValueError(
                f"{checkpoint_path}: checkpoint was written for another config; delete it or "
                "pass another path"
            )
        done = {**{a: list(r) for a, r in state["runs"].items()}, **done}
        for a in agents:
            done[a] = list(state["runs"].get(a, []))
        resumed_at = [*state.get("resumed_at", []), sum(len(done[a]) for a in agents)]
    if progress is None:
        progress = sys.stderr.isatty() and os.environ.get("THESIS_RL_SCALE") != "smoke"
    todo = [(a, i) for a in agents for i in range(len(done[a]), cfg.runs)]
    for a, i in tqdm(todo, desc=f"{cfg.task} maze", disable=not progress):
        out = run(cfg, a, cfg.seed + i)
        done[a].append((out.cum_reward, out.step_size))
        if checkpoint_path is not None:
            save_checkpoint(
                checkpoint_path, {"config": asdict(cfg), "runs": done, "resumed_at": resumed_at}
            )
    result = MazeResult(
        cfg,
        {a: np.stack([c for c, _ in done[a]]) for a in agents},
        {a: np.stack([z for _, z in done[a]]) for a in agents},
        resumed_at,
    )
    if run_path is not None:  # the run file: change_table, with its provenance
        from thesis_rl.core.results import save_run
        from thesis_rl.core.scale import get_scale

        save_run(
            run_path,
            change_table(result),
            config=cfg,
            seed=cfg.seed,
            scale=get_scale(scale),
            wall_time_s=time.perf_counter() - t0,
            command=command,
            extra={"resumed_at": resumed_at},
        )
    return result


def change_table(result: MazeResult) -> dict[str, list]:
    """One row per (agent, run) of ``result``: the reward collected before the change (cumulative
    reward at step ``change_at - 1``) and after it (:meth:`MazeResult.reward_after_change`).

    Columns ``agent``, ``run``, ``reward_before_change``, ``reward_after_change``: the table that
    the ``changing_maze`` experiment (:mod:`thesis_rl.repro.runners`) stores with
    :func:`thesis_rl.core.results.save_run`.
    """
    table: dict[str, list] = {
        "agent": [],
        "run": [],
        "reward_before_change": [],
        "reward_after_change": [],
    }
    for a, cum in result.cum_reward.items():
        before = cum[:, result.config.change_at - 1]
        for i, (b, after) in enumerate(zip(before, result.reward_after_change(a))):
            table["agent"].append(a)
            table["run"].append(i)
            table["reward_before_change"].append(float(b))
            table["reward_after_change"].append(float(after))
    return table


# ============================================================================ command line
