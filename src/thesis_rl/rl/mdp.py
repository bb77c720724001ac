"""Finite MDPs, dynamic programming, tabular Q-learning and Dyna-Q (thesis Chapter 2).

What is here, in the thesis's order:

- :class:`FiniteMDP` -- the tuple (S, A, P, R) of §2.1.2 as arrays ``P[s, a, s']``
  and ``R[s, a]`` (expected immediate reward, Eq. 2.2), plus gamma and terminal states.
- :func:`discounted_return` -- G_t of Eq. 2.1.
- :func:`policy_evaluation` -- iterates the Bellman expectation equation (Eq. 2.3).
- :func:`value_iteration` / :func:`policy_iteration` -- the Bellman optimality
  equations (Eq. 2.5 for v*, Eq. 2.6 for q*).
- :class:`Maze` -- a deterministic gridworld; :data:`DYNA_MAZE` is the 9x6 maze of
  Sutton & Barto (2018, Fig. 8.2) that the thesis cites in §3.2.1.
- :func:`dyna_q` -- tabular Dyna-Q (§2.2.1; Sutton 1991; S&B §8.2) with n planning
  steps per real step; ``planning_steps=0`` is exactly Q-learning (TD error Eq. 2.7,
  update Eq. 2.8) with epsilon-greedy or decaying epsilon-greedy exploration (§2.1.4).
- :func:`run_dyna_maze` -- the experiment of S&B Fig. 8.2 (steps per episode for
  n = 0, 5, 50); its per-scale run counts are the setting ``"dyna_maze"`` of
  :mod:`thesis_rl.repro.experiments`.

References: Sutton & Barto, *Reinforcement Learning: An Introduction*, 2nd ed. (2018),
ch. 3, 4, 6, 8; Watkins & Dayan (1992); Sutton (1991).
"""

from __future__ import annotations

import bisect
import dataclasses
import random
from collections import deque
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from thesis_rl.core.validation import check_field_types


# ============================================================================ finite MDPs
@dataclass(frozen=True, eq=False)
class FiniteMDP:
    """A finite MDP (§2.1.2): ``P[s, a, s']`` transition probabilities, ``R[s, a]`` expected reward.

    ``terminal[s]`` marks absorbing states whose value is 0 by definition; their
    rows of ``P`` must still be distributions but are never used. ``start`` is the
    initial state used when the MDP is sampled as an environment.
    """

    P: np.ndarray  # (S, A, S)
    R: np.ndarray  # (S, A)
    gamma: float
    terminal: np.ndarray | None = None  # (S,) bool
    start: int = 0

    def __post_init__(self) -> None:
        P = np.asarray(self.P, dtype=float)
        R = np.asarray(self.R, dtype=float)
        if P.ndim != 3 or P.shape[0] != P.shape[2]:
            raise ValueError(f"P must have shape (S, A, S), got {P.shape}")
        if R.shape != P.shape[:2]:
            raise ValueError(f"R must have shape (S, A) = {P.shape[:2]}, got {R.shape}")
        check_gamma(self.gamma)
        if (P < 0).any():
            raise ValueError("transition probabilities must be non-negative")
        sums = P.sum(axis=2)
        bad = np.argwhere(~np.isclose(sums, 1.0, atol=1e-8))
        if bad.size:
            s, a = bad[0]
            raise ValueError(
                f"transition rows must sum to 1: P[{s}, {a}, :] sums to {sums[s, a]:.6g} "
                f"({len(bad)} bad row(s))"
            )
        term = (
            np.zeros(P.shape[0], bool) if self.terminal is None else np.asarray(self.terminal, bool)
        )
        if term.shape != (P.shape[0],):
            raise ValueError(f"terminal must have shape (S,) = ({P.shape[0]},), got {term.shape}")
        if not 0 <= self.start < P.shape[0]:
            raise ValueError(f"start state {self.start} outside 0..{P.shape[0] - 1}")
        object.__setattr__(self, "P", P)
        object.__setattr__(self, "R", R)
        object.__setattr__(self, "terminal", term)
        object.__setattr__(self, "_cum", np.cumsum(P, axis=2))

    @property
    def n_states(self) -> int:
        return self.P.shape[0]

    @property
    def n_actions(self) -> int:
        return self.P.shape[1]

    # -- the environment interface used by dyna_q (sampled transitions)
    def reset(self, rng: random.Random) -> int:
        return self.start

    def step(self, s: int, a: int, rng: random.Random) -> tuple[int, float, bool]:
        s2 = min(bisect.bisect_right(self._cum[s, a], rng.random()), self.n_states - 1)
        return s2, float(self.R[s, a]), bool(self.terminal[s2])


def check_gamma(gamma: float) -> float:
    if not 0.0 <= gamma <= 1.0:
        raise ValueError(f"discount gamma must lie in [0, 1] (Eq. 2.1), got {gamma}")
    return gamma


def discounted_return(rewards, gamma: float) -> float:
    """G_t = sum_k gamma^k R_{t+k} over a finite reward sequence (Eq. 2.1)."""
    check_gamma(gamma)
    g = 0.0
    for r in reversed(list(rewards)):
        g = float(r) + gamma * g
    return g


def q_from_v(mdp: FiniteMDP, V: np.ndarray) -> np.ndarray:
    """``q(s, a) = R(s, a) + gamma * sum_s' P(s' | s, a) v(s')`` (Eq. 2.4); terminal states have
    v = 0."""
    V = np.where(mdp.terminal, 0.0, V)
    return mdp.R + mdp.gamma * mdp.P @ V  # (S, A)


def policy_evaluation(
    mdp: FiniteMDP, policy: np.ndarray, *, tol: float = 1e-10, max_iter: int = 100_000
) -> np.ndarray:
    """v_pi by iterating the Bellman expectation equation (Eq. 2.3) to a sup-norm change < ``tol``.

    ``policy`` is an (S, A) array of action probabilities (rows sum to 1) or an
    (S,) array of deterministic actions.
    """
    pi = _as_stochastic(policy, mdp)
    V = np.zeros(mdp.n_states)
    for _ in range(max_iter):
        V_new = np.where(mdp.terminal, 0.0, (pi * q_from_v(mdp, V)).sum(axis=1))
        if np.max(np.abs(V_new - V)) < tol:
            return V_new
        V = V_new
    raise RuntimeError(
        f"policy evaluation did not converge in {max_iter} sweeps (gamma = 1 without termination?)"
    )


def value_iteration(
    mdp: FiniteMDP, *, tol: float = 1e-10, max_iter: int = 100_000
) -> tuple[np.ndarray, np.ndarray]:
    """(v*, greedy policy) by iterating the Bellman optimality equation (Eq. 2.5)."""
    V = np.zeros(mdp.n_states)
    for _ in range(max_iter):
        V_new = np.where(mdp.terminal, 0.0, q_from_v(mdp, V).max(axis=1))
        if np.max(np.abs(V_new - V)) < tol:
            return V_new, q_from_v(mdp, V_new).argmax(axis=1)
        V = V_new
    raise RuntimeError(f"value iteration did not converge in {max_iter} sweeps")


def policy_iteration(
    mdp: FiniteMDP, *, max_iter: int = 1_000
) -> tuple[np.ndarray, np.ndarray, int]:
    """(v*, optimal deterministic policy, number of improvement steps) by policy iteration."""
    policy = np.zeros(mdp.n_states, dtype=int)
    for it in range(1, max_iter + 1):
        V = policy_evaluation(mdp, policy)
        Q = q_from_v(mdp, V)
        # keep the current action unless another is strictly better: avoids cycling between ties
        best = Q.max(axis=1)
        keep = Q[np.arange(mdp.n_states), policy] >= best - 1e-12
        new_policy = np.where(keep, policy, Q.argmax(axis=1))
        if np.array_equal(new_policy, policy):
            return V, policy, it
        policy = new_policy
    raise RuntimeError(f"policy iteration did not converge in {max_iter} iterations")


def _as_stochastic(policy: np.ndarray, mdp: FiniteMDP) -> np.ndarray:
    policy = np.asarray(policy)
    if policy.shape == (mdp.n_states,):
        if policy.min() < 0 or policy.max() >= mdp.n_actions:
            raise ValueError(f"deterministic policy actions must lie in 0..{mdp.n_actions - 1}")
        return np.eye(mdp.n_actions)[policy]
    if policy.shape != (mdp.n_states, mdp.n_actions):
        raise ValueError(
            f"policy must have shape (S,) or (S, A) = {(mdp.n_states, mdp.n_actions)}, "
            f"got {policy.shape}"
        )
    if (policy < 0).any() or not np.allclose(policy.sum(axis=1), 1.0):
        raise ValueError("policy rows must be probability distributions")
    return policy.astype(float)


# ============================================================================ mazes
ACTIONS: tuple[tuple[int, int], ...] = ((-1, 0), (1, 0), (0, -1), (0, 1))
"""Up, down, left, right as (d_row, d_col)."""
_MAZE_CHARS = set(".#SG")


@dataclass(frozen=True)
class Maze:
    """A deterministic gridworld: ``'#'`` wall, ``'S'`` start, ``'G'`` goal, ``'.'`` free.

    Moving into a wall or off the grid leaves the agent in place. Entering a goal
    gives ``goal_reward`` and ends the episode; every other step gives ``step_reward``.
    States are numbered ``row * width + col``. The start must reach a goal (checked).
    """

    layout: tuple[str, ...]
    goal_reward: float = 1.0
    step_reward: float = 0.0
    _next: tuple = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        rows = tuple(self.layout)
        if not rows or len({len(r) for r in rows}) != 1 or not rows[0]:
            raise ValueError("maze layout must be a non-empty list of equal-length rows")
        bad = set("".join(rows)) - _MAZE_CHARS
        if bad:
            raise ValueError(f"maze layout has unknown characters {sorted(bad)}; use . # S G")
        n_start = sum(r.count("S") for r in rows)
        if n_start != 1:
            raise ValueError(f"maze must have exactly one start 'S', found {n_start}")
        if not any("G" in r for r in rows):
            raise ValueError("maze must have at least one goal 'G'")
        object.__setattr__(self, "layout", rows)
        h, w = len(rows), len(rows[0])
        nxt = []
        for s in range(h * w):
            r, c = divmod(s, w)
            moves = []
            for dr, dc in ACTIONS:
                r2, c2 = r + dr, c + dc
                ok = 0 <= r2 < h and 0 <= c2 < w and rows[r2][c2] != "#"
                moves.append(r2 * w + c2 if ok else s)
            nxt.append(tuple(moves))
        object.__setattr__(self, "_next", tuple(nxt))
        if self.shortest_path_length() is None:
            raise ValueError(
                "no goal is reachable from the start in this maze (walls block every path)"
            )

    @property
    def shape(self) -> tuple[int, int]:
        return len(self.layout), len(self.layout[0])

    @property
    def n_states(self) -> int:
        return self.shape[0] * self.shape[1]

    @property
    def n_actions(self) -> int:
        return len(ACTIONS)

    def _find(self, ch: str) -> list[int]:
        w = self.shape[1]
        return [
            r * w + c for r, row in enumerate(self.layout) for c, x in enumerate(row) if x == ch
        ]

    @property
    def start(self) -> int:
        return self._find("S")[0]

    @property
    def goals(self) -> list[int]:
        return self._find("G")

    @property
    def walls(self) -> np.ndarray:
        """(H, W) bool mask of walls."""
        return np.array([[x == "#" for x in row] for row in self.layout])

    def shortest_path_length(self) -> int | None:
        """Fewest steps from start to a goal (breadth-first search), ``None`` if unreachable."""
        goals, dist, queue = set(self.goals), {self.start: 0}, deque([self.start])
        while queue:
            s = queue.popleft()
            if s in goals:
                return dist[s]
            for s2 in self._next[s]:
                if s2 not in dist:
                    dist[s2] = dist[s] + 1
                    queue.append(s2)
        return None

    # -- the environment interface used by dyna_q
    def reset(self, rng: random.Random) -> int:
        return self.start

    def step(self, s: int, a: int, rng: random.Random | None = None) -> tuple[int, float, bool]:
        s2 = self._next[s][a]
        r, c = divmod(s2, self.shape[1])
        if self.layout[r][c] == "G":
            return s2, self.goal_reward, True
        return s2, self.step_reward, False

    def to_mdp(self, gamma: float) -> FiniteMDP:
        """The maze as a :class:`FiniteMDP` (goals terminal), for dynamic programming."""
        S, A = self.n_states, self.n_actions
        P, R = np.zeros((S, A, S)), np.zeros((S, A))
        for s in range(S):
            for a in range(A):
                s2, r, _ = self.step(s, a)
                P[s, a, s2], R[s, a] = 1.0, r
        term = np.zeros(S, bool)
        term[self.goals] = True
        return FiniteMDP(P, R, gamma, terminal=term, start=self.start)


DYNA_MAZE = Maze(
    (
        ".......#G",
        "..#....#.",
        "S.#....#.",
        "..#......",
        ".....#...",
        ".........",
    )
)
"""Sutton & Barto's Dyna maze (2018, Example 8.1, Fig. 8.2): 6 rows x 9 columns, 7 walls,
reward +1 on reaching G, 0 otherwise; the shortest path takes 14 steps."""


# ============================================================================ Q-learning and Dyna-Q
class TabularEnv(Protocol):
    n_states: int
    n_actions: int

    def reset(self, rng: random.Random) -> int: ...

    def step(self, s: int, a: int, rng: random.Random) -> tuple[int, float, bool]: ...


@dataclass(frozen=True)
class DynaQConfig:
    """Tabular Dyna-Q (S&B §8.2, thesis §2.2.1). Defaults are S&B's Fig. 8.2 settings
    (the thesis gives no values for its Chapter 2 examples)."""

    planning_steps: int = 5
    """n: simulated updates from the learned model per real step (0 = plain Q-learning)."""
    episodes: int = 50
    """Episodes per run (S&B Fig. 8.2)."""
    alpha: float = 0.1
    """Step size alpha of the Q-learning update (Eq. 2.8)."""
    gamma: float = 0.95
    """Discount gamma (Eq. 2.1)."""
    epsilon: float = 0.1
    """Exploration probability of epsilon-greedy at the first episode (§2.1.4)."""
    epsilon_decay: float = 1.0
    """Multiplicative decay of epsilon per episode (1.0 = constant epsilon; §2.1.4 'decaying
    epsilon-greedy')."""
    epsilon_min: float = 0.0
    """Floor of the decaying epsilon ('eventually converges to a very small constant', §2.1.4)."""
    max_steps: int = 100_000
    """Cap on steps per episode (the episode is truncated there); ours, a safety net."""

    def __post_init__(self) -> None:
        check_field_types(self)  # first: a wrong type is a ValueError naming the field
        if self.planning_steps < 0:
            raise ValueError(f"planning_steps must be >= 0, got {self.planning_steps}")
        if self.episodes < 1:
            raise ValueError(f"episodes must be >= 1, got {self.episodes}")
        if not 0.0 < self.alpha <= 1.0:
            raise ValueError(f"step size alpha must lie in (0, 1], got {self.alpha}")
        check_gamma(self.gamma)
        for name in ("epsilon", "epsilon_decay", "epsilon_min"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"{name} must lie in [0, 1], got {getattr(self, name)}")
        if self.max_steps < 1:
            raise ValueError(f"max_steps must be >= 1, got {self.max_steps}")


@dataclass
class TabularResult:
    """Outcome of one tabular run: final Q table and per-episode learning curves."""

    Q: np.ndarray  # (S, A)
    steps: np.ndarray  # (episodes,) steps taken in each episode
    returns: np.ndarray  # (episodes,) undiscounted return of each episode
    epsilons: np.ndarray  # (episodes,) epsilon used in each episode


def td_error(Q, s: int, a: int, r: float, s2: int, terminated: bool, gamma: float) -> float:
    """TD = r + gamma * max_a' Q(s', a') - Q(s, a)  (Eq. 2.7); the bootstrap is 0 at a terminal
    s'."""
    target = r if terminated else r + gamma * max(Q[s2])
    return target - Q[s][a]


def argmax_random_tie(values, rng: random.Random) -> int:
    """Index of the largest value, ties broken uniformly at random (as S&B do: it matters early
    on)."""
    best = max(values)
    ties = [i for i, v in enumerate(values) if v == best]
    return ties[0] if len(ties) == 1 else ties[rng.randrange(len(ties))]


def epsilon_greedy(q_row, epsilon: float, rng: random.Random) -> int:
    """A random action with probability epsilon, else a greedy one (§2.1.4)."""
    if rng.random() < epsilon:
        return rng.randrange(len(q_row))
    return argmax_random_tie(q_row, rng)


def dyna_q(env: TabularEnv, cfg: DynaQConfig, seed: int) -> TabularResult:
    """Tabular Dyna-Q (S&B §8.2 box 'Tabular Dyna-Q'); ``cfg.planning_steps = 0`` is Q-learning.

    Each real step: act epsilon-greedily, apply Eq. 2.8, store (r, s', terminal) in a
    deterministic model, then do n planning updates on previously observed pairs
    (a random observed state, then a random action taken there).
    """
    env_gamma = getattr(env, "gamma", None)
    if env_gamma is not None and env_gamma != cfg.gamma:
        raise ValueError(
            f"the MDP's gamma ({env_gamma}) differs from the agent's cfg.gamma ({cfg.gamma}); "
            "make them equal"
        )
    rng = random.Random(seed)
    Q = [[0.0] * env.n_actions for _ in range(env.n_states)]
    model: dict[int, dict[int, tuple[float, int, bool]]] = {}
    seen_states: list[int] = []
    tried: dict[
        int, list[int]
    ] = {}  # actions taken in each state, in first-tried order (no list per planning step)
    steps, returns, epsilons = [], [], []
    eps = cfg.epsilon
    for _ in range(cfg.episodes):
        s, ret, t, done = env.reset(rng), 0.0, 0, False
        while not done and t < cfg.max_steps:
            a = epsilon_greedy(Q[s], eps, rng)
            s2, r, done = env.step(s, a, rng)
            Q[s][a] += cfg.alpha * td_error(Q, s, a, r, s2, done, cfg.gamma)  # Eq. 2.8
            if s not in model:
                model[s], tried[s] = {}, []
                seen_states.append(s)
            if a not in model[s]:
                tried[s].append(a)
            model[s][a] = (r, s2, done)
            for _ in range(cfg.planning_steps):  # planning on simulated experience
                ps = seen_states[rng.randrange(len(seen_states))]
                pa = tried[ps][rng.randrange(len(tried[ps]))]
                pr, ps2, pdone = model[ps][pa]
                Q[ps][pa] += cfg.alpha * td_error(Q, ps, pa, pr, ps2, pdone, cfg.gamma)
            s, ret, t = s2, ret + r, t + 1
        steps.append(t)
        returns.append(ret)
        epsilons.append(eps)
        eps = max(cfg.epsilon_min, eps * cfg.epsilon_decay)
    return TabularResult(np.array(Q), np.array(steps), np.array(returns), np.array(epsilons))


def q_learning(env: TabularEnv, cfg: DynaQConfig, seed: int) -> TabularResult:
    """Tabular Q-learning (Eq. 2.7, 2.8): :func:`dyna_q` without planning."""
    return dyna_q(env, dataclasses.replace(cfg, planning_steps=0), seed)


# ========================================================================== the Fig. 8.2 experiment
@dataclass(frozen=True)
class DynaMazeExperiment:
    """S&B Fig. 8.2: steps per episode on the Dyna maze for several n, averaged over runs."""

    runs: int = 30
    """Independent runs per n (S&B average 30 repetitions)."""
    planning_steps: tuple[int, ...] = (0, 5, 50)
    """The n values compared in Fig. 8.2."""
    base_seed: int = 0
    """Run i uses seed base_seed + i for every n (common random numbers)."""

    def __post_init__(self) -> None:
        check_field_types(self)  # first: a wrong type is a ValueError naming the field
        if self.runs < 1:
            raise ValueError(f"runs must be >= 1, got {self.runs}")
        if any(n < 0 for n in self.planning_steps):
            raise ValueError(f"planning_steps must all be >= 0, got {self.planning_steps}")


def run_dyna_maze(
    exp: DynaMazeExperiment, cfg: DynaQConfig = DynaQConfig(), maze: Maze = DYNA_MAZE
) -> dict[int, np.ndarray]:
    """Steps per episode, ``{n: array (runs, episodes)}``, for each n in ``exp.planning_steps``."""
    out = {}
    for n in exp.planning_steps:
        run_cfg = dataclasses.replace(cfg, planning_steps=n)
        out[n] = np.stack([dyna_q(maze, run_cfg, exp.base_seed + i).steps for i in range(exp.runs)])
    return out


def episodes_to_near_optimal(steps: np.ndarray, *, factor: float = 1.2, tail: int = 10) -> int:
    """First episode (1-based) from which the run-averaged steps per episode stay within
    ``factor`` times their final level (the mean of the last ``tail`` episodes).

    This turns S&B's reading of Fig. 8.2 ("the nonplanning agent took about 25 episodes
    to reach (epsilon-)optimal performance ... the n = 50 agent only three") into a number
    that can be bootstrapped over runs. ``steps`` is (runs, episodes) or (episodes,).
    """
    curve = np.asarray(steps, dtype=float)
    curve = curve.mean(axis=0) if curve.ndim == 2 else curve
    if curve.ndim != 1 or curve.size <= tail:
        raise ValueError(f"need more than tail={tail} episodes, got shape {np.shape(steps)}")
    level = factor * curve[-tail:].mean()
    above = np.nonzero(curve > level)[0]
    return int(above[-1] + 2) if above.size else 1
