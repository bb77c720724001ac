"""Exact checks of thesis_rl.rl.mdp against closed forms, plus seeded smoke runs (Chapter 2)."""

import dataclasses

import numpy as np
import pytest

from thesis_rl.rl import mdp
from thesis_rl.rl.mdp import DYNA_MAZE, DynaQConfig, FiniteMDP, Maze


def two_state_mdp(gamma=0.9):
    # state 0: action 0 stays (r=1), action 1 -> state 1 (r=0); state 1: both actions stay, r=2.
    P = np.zeros((2, 2, 2))
    P[0, 0, 0] = P[0, 1, 1] = P[1, 0, 1] = P[1, 1, 1] = 1.0
    R = np.array([[1.0, 0.0], [2.0, 2.0]])
    return FiniteMDP(P, R, gamma)


def random_mdp(S=6, A=3, gamma=0.8, seed=0):
    rng = np.random.default_rng(seed)
    P = rng.random((S, A, S))
    P /= P.sum(axis=2, keepdims=True)
    return FiniteMDP(P, rng.normal(size=(S, A)), gamma)


def test_discounted_return_eq_2_1():
    assert mdp.discounted_return([1, 2, 3], 0.5) == pytest.approx(1 + 0.5 * 2 + 0.25 * 3)
    assert mdp.discounted_return([5, 7], 0.0) == 5


def test_value_iteration_two_state_closed_form():
    g = 0.9
    V, pi = mdp.value_iteration(two_state_mdp(g))
    v1 = 2 / (1 - g)  # state 1 collects 2 forever
    v0 = max(1 / (1 - g), g * v1)  # stay for 1 forever, or move on to state 1
    np.testing.assert_allclose(V, [v0, v1], atol=1e-8)
    assert pi[0] == 1  # g * v1 = 18 > 10


def test_policy_evaluation_equals_linear_solve():
    m = random_mdp()
    rng = np.random.default_rng(1)
    pi = rng.random((m.n_states, m.n_actions))
    pi /= pi.sum(axis=1, keepdims=True)
    P_pi = np.einsum("sa,sat->st", pi, m.P)
    R_pi = (pi * m.R).sum(axis=1)
    exact = np.linalg.solve(np.eye(m.n_states) - m.gamma * P_pi, R_pi)
    np.testing.assert_allclose(mdp.policy_evaluation(m, pi), exact, atol=1e-8)


def test_policy_iteration_matches_value_iteration():
    m = random_mdp(seed=3)
    V_vi, pi_vi = mdp.value_iteration(m)
    V_pi, pi_pi, n_iter = mdp.policy_iteration(m)
    np.testing.assert_allclose(V_pi, V_vi, atol=1e-7)
    assert n_iter >= 1


def test_q_learning_reaches_q_star_on_deterministic_chain():
    # chain 0 -> 1 -> 2 (terminal, +1 on entering); action 0 = left/stay, action 1 = right
    S, A = 3, 2
    P, R = np.zeros((S, A, S)), np.zeros((S, A))
    for s in range(S):
        P[s, 0, max(s - 1, 0)] = 1.0
        P[s, 1, min(s + 1, S - 1)] = 1.0
    R[1, 1] = 1.0
    chain = FiniteMDP(P, R, 0.9, terminal=np.array([False, False, True]), start=0)
    V, _ = mdp.value_iteration(chain)
    Q_star = mdp.q_from_v(chain, V)
    cfg = DynaQConfig(planning_steps=0, episodes=2000, alpha=0.2, gamma=0.9, epsilon=0.5)
    Q = mdp.q_learning(chain, cfg, seed=0).Q
    np.testing.assert_allclose(Q[:2], Q_star[:2], atol=1e-3)


def test_dyna_maze_geometry():
    assert DYNA_MAZE.shape == (6, 9)
    assert DYNA_MAZE.shortest_path_length() == 14
    assert int(DYNA_MAZE.walls.sum()) == 7


def test_value_iteration_on_maze_gives_gamma_to_path_length():
    V, _ = mdp.value_iteration(DYNA_MAZE.to_mdp(0.95))
    # +1 on the 14th step, so v*(start) = gamma^13
    assert V[DYNA_MAZE.start] == pytest.approx(0.95**13)


def test_planning_speeds_up_learning_in_seeded_dyna_maze():
    exp = mdp.DynaMazeExperiment(runs=3, planning_steps=(0, 50))
    steps = mdp.run_dyna_maze(exp, DynaQConfig(episodes=10))
    assert steps[50].sum() < steps[0].sum()


def test_seeded_runs_are_identical():
    a = mdp.dyna_q(DYNA_MAZE, DynaQConfig(episodes=5), seed=7)
    b = mdp.dyna_q(DYNA_MAZE, DynaQConfig(episodes=5), seed=7)
    np.testing.assert_array_equal(a.steps, b.steps)
    np.testing.assert_array_equal(a.Q, b.Q)


def test_epsilon_decays_to_floor():
    res = mdp.q_learning(
        DYNA_MAZE, DynaQConfig(episodes=30, epsilon=1.0, epsilon_decay=0.5, epsilon_min=0.05), 0
    )
    assert res.epsilons[0] == 1.0 and res.epsilons[1] == 0.5 and res.epsilons[-1] == 0.05


@pytest.mark.parametrize(
    "make, message",
    [
        (lambda: two_state_mdp(gamma=1.5), "gamma"),
        (lambda: two_state_mdp(gamma=-0.1), "gamma"),
        (lambda: FiniteMDP(np.full((2, 1, 2), 0.6), np.zeros((2, 1)), 0.9), "sum to 1"),
        (lambda: FiniteMDP(np.ones((2, 1, 3)), np.zeros((2, 1)), 0.9), "shape"),
        (lambda: DynaQConfig(planning_steps=-1), "planning_steps"),
        (lambda: DynaQConfig(alpha=0.0), "alpha"),
        (lambda: Maze(("S#.", "##.", "..G")), "no goal is reachable"),
        (lambda: Maze(("S.X", "..G")), "unknown characters"),
        (lambda: Maze(("S..", "S.G")), "exactly one start"),
        (lambda: mdp.DynaMazeExperiment(runs=0), "runs"),
        (lambda: mdp.q_learning(two_state_mdp(0.5), DynaQConfig(gamma=0.9), 0), "differs"),
    ],
)
def test_bad_input_raises_value_error(make, message):
    with pytest.raises(ValueError, match=message):
        make()


def test_config_is_frozen_and_replace_validates():
    cfg = DynaQConfig()
    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.alpha = 0.5  # type: ignore[misc]
    with pytest.raises(ValueError):
        dataclasses.replace(cfg, gamma=2.0)


def test_episodes_to_near_optimal():
    curve = np.array([500, 100, 30, 16, 15, 14, 15, 14, 15, 14, 15, 14, 15], float)
    assert (
        mdp.episodes_to_near_optimal(curve, tail=5) == 4
    )  # episode 4 (=16) onwards within 1.2 x 14.6
    runs = np.stack([curve, curve])
    assert mdp.episodes_to_near_optimal(runs, tail=5) == 4
    with pytest.raises(ValueError, match="tail"):
        mdp.episodes_to_near_optimal(curve[:3], tail=5)
