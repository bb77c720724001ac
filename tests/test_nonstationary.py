"""Checks of thesis_rl.rl.nonstationary: the changing mazes, the Dyna-Q+ bonus, Eq. 5.1 in a maze,
seeding, resume, errors."""

import dataclasses
import math

import numpy as np
import pytest

from thesis_rl.core.results import load_checkpoint, save_checkpoint
from thesis_rl.rl import bandit
from thesis_rl.rl import nonstationary as ns
from thesis_rl.rl.nonstationary import (
    BLOCKING,
    BLOCKING_MAZE,
    SHORTCUT,
    SHORTCUT_MAZE,
    NonstationaryConfig,
)


def test_blocking_maze_changes_its_wall_at_the_configured_step():
    m = BLOCKING_MAZE
    assert m.change_at == 1000
    assert m.maze_at(999) is m.before and m.maze_at(1000) is m.after
    changed = np.argwhere(m.before.walls != m.after.walls)
    assert sorted(map(tuple, changed)) == [
        (3, 0),
        (3, 8),
    ]  # gap moves from the right end to the left end
    assert (m.before.shortest_path_length(), m.after.shortest_path_length()) == (10, 16)
    # the configured change step is the one the agent sees
    cfg = dataclasses.replace(BLOCKING, change_at=7, total_steps=20)
    assert cfg.maze.maze_at(6) is m.before and cfg.maze.maze_at(7) is m.after


def test_blocked_cell_blocks_from_the_change_on():
    m = BLOCKING_MAZE
    w = m.before.shape[1]
    below_gap = (
        4 * w + 8
    )  # row 4, col 8: straight up leads through the right-hand gap before the change
    up = 0
    assert m.maze_at(999).step(below_gap, up)[0] == 3 * w + 8
    assert m.maze_at(1000).step(below_gap, up)[0] == below_gap  # now a wall: stay put


def test_shortcut_maze_opens_a_shorter_path():
    m = SHORTCUT_MAZE
    assert m.change_at == 3000 and SHORTCUT.total_steps == 6000
    assert (m.before.shortest_path_length(), m.after.shortest_path_length()) == (16, 10)


def test_dyna_q_plus_bonus_grows_with_time_since_last_visit():
    bonuses = [ns.exploration_bonus(1e-3, tau) for tau in (0, 1, 4, 100, 10_000)]
    assert bonuses == pytest.approx([0.0, 1e-3, 2e-3, 1e-2, 1e-1])
    assert all(b1 < b2 for b1, b2 in zip(bonuses, bonuses[1:]))
    with pytest.raises(ValueError, match="tau"):
        ns.exploration_bonus(1e-3, -1)


def test_policy_entropy_matches_the_bandit_module_and_the_closed_forms():
    assert ns.policy_entropy([0.0, 0.0, 0.0, 0.0], 0.02) == pytest.approx(math.log(4))
    assert ns.policy_entropy([1.0, 0.0, 0.0, 0.0], 1e-3) == pytest.approx(0.0, abs=1e-12)
    q = [0.3, 0.31, 0.25, 0.1]
    expected = bandit.entropy(bandit.softmax(np.array(q), 0.02))
    assert ns.policy_entropy(q, 0.02) == pytest.approx(float(expected))


def test_adaptive_step_size_is_eq_5_1():
    cfg = BLOCKING
    assert ns.adaptive_step_size([0.0] * 4, cfg) == pytest.approx(
        1.0
    )  # uniform: base + ln 4 * w = 1
    assert ns.adaptive_step_size([1.0, 0, 0, 0], cfg) == pytest.approx(
        cfg.base_lr
    )  # peaky: base_lr
    q = [0.3, 0.31, 0.25, 0.1]
    expected = bandit.entropy_adaptive_lr(
        ns.policy_entropy(q, 0.02), cfg.base_lr, cfg.const, cfg.uncertainty_weight
    )
    assert ns.adaptive_step_size(q, cfg) == pytest.approx(float(expected))


@pytest.mark.parametrize("agent", ns.AGENTS)
def test_every_agent_runs_and_its_cumulative_reward_is_a_count_of_goals(agent):
    cfg = dataclasses.replace(BLOCKING, total_steps=400, change_at=200, runs=1)
    out = ns.run(cfg, agent, seed=0)
    steps = np.diff(np.concatenate([[0.0], out.cum_reward]))
    assert set(np.unique(steps)) <= {0.0, 1.0}
    assert out.step_size.shape == (400,)
    assert ((0 < out.step_size) & (out.step_size <= 1)).all()


def test_seeded_runs_are_identical_twice_and_differ_across_seeds():
    cfg = dataclasses.replace(BLOCKING, total_steps=600, change_at=300, runs=2)
    a = ns.train(cfg, ("dyna_q_plus", "entropy_dyna_q"), progress=False)
    b = ns.train(cfg, ("dyna_q_plus", "entropy_dyna_q"), progress=False)
    for k in a.cum_reward:
        np.testing.assert_array_equal(a.cum_reward[k], b.cum_reward[k])
        np.testing.assert_array_equal(a.step_size[k], b.step_size[k])
    x, y = ns.run(cfg, "dyna_q", 1), ns.run(cfg, "dyna_q", 2)
    assert not np.array_equal(x.step_size, y.step_size) or not np.array_equal(
        x.cum_reward, y.cum_reward
    )


def test_checkpoint_resumes_and_refuses_another_config(tmp_path):
    cfg = dataclasses.replace(BLOCKING, total_steps=300, change_at=100, runs=2)
    path = tmp_path / "ck.pt"
    first = ns.train(
        dataclasses.replace(cfg, runs=1),
        ("dyna_q",),
        checkpoint_path=tmp_path / "one.pt",
        progress=False,
    )
    full = ns.train(cfg, ("dyna_q",), checkpoint_path=path, progress=False)
    resumed = ns.train(
        cfg, ("dyna_q",), checkpoint_path=path, progress=False
    )  # everything already done
    np.testing.assert_array_equal(full.cum_reward["dyna_q"], resumed.cum_reward["dyna_q"])
    np.testing.assert_array_equal(first.cum_reward["dyna_q"][0], full.cum_reward["dyna_q"][0])
    with pytest.raises(ValueError, match="another config"):
        ns.train(
            dataclasses.replace(cfg, seed=5), ("dyna_q",), checkpoint_path=path, progress=False
        )


def test_resume_is_exact_keeps_other_agents_runs_and_is_recorded(tmp_path):
    cfg = dataclasses.replace(BLOCKING, total_steps=200, change_at=100, runs=3)
    agents = ("dyna_q", "entropy_dyna_q")
    full = ns.train(cfg, agents, progress=False)
    assert full.resumed_at == []
    path = tmp_path / "ck.pt"
    # a first process finishes dyna_q and the first entropy run, then is cut off (written here
    # into its checkpoint); a second works on dyna_q_plus only; a third finishes the rest
    part = ns.train(cfg, ("dyna_q",), checkpoint_path=path, progress=False)
    state = load_checkpoint(path)
    state["runs"]["entropy_dyna_q"] = [
        (full.cum_reward["entropy_dyna_q"][0], full.step_size["entropy_dyna_q"][0])
    ]
    save_checkpoint(path, state)
    plus = ns.train(cfg, ("dyna_q_plus",), checkpoint_path=path, progress=False)
    assert part.resumed_at == [] and plus.resumed_at == [0]
    assert set(load_checkpoint(path)["runs"]) == {"dyna_q", "entropy_dyna_q", "dyna_q_plus"}
    resumed = ns.train(cfg, agents, checkpoint_path=path, progress=False)
    assert resumed.resumed_at == [0, 3 + 1]  # finished (agent, run) pairs of the agents trained
    for a in agents:
        np.testing.assert_array_equal(resumed.cum_reward[a], full.cum_reward[a], strict=True)
        np.testing.assert_array_equal(resumed.step_size[a], full.step_size[a], strict=True)


def test_dyna_q_plus_step_size_1_finds_the_shortcut_and_dyna_q_does_not():
    """S&B Fig. 8.5's qualitative result, a regression check on the agents (2 seeds)."""
    res = ns.train(
        dataclasses.replace(SHORTCUT, runs=2),
        ("dyna_q_alpha1", "dyna_q_plus_alpha1"),
        progress=False,
    )
    assert (
        res.reward_after_change("dyna_q_plus_alpha1").mean()
        > 1.2 * res.reward_after_change("dyna_q_alpha1").mean()
    )


@pytest.mark.parametrize(
    "kw, match",
    [
        (dict(task="spiral"), "unknown task"),
        (dict(change_at=3000), "horizon"),
        (dict(change_at=0), "horizon"),
        (dict(alpha=-0.1), "alpha"),
        (dict(base_lr=1.5), "base_lr"),
        (dict(epsilon=2.0), "epsilon"),
        (dict(kappa=-1.0), "kappa"),
        (dict(uncertainty_weight=-1.0), "uncertainty_weight"),
        (dict(entropy_temperature=0.0), "temperature"),
        (dict(runs=0), "runs"),
        (dict(gamma=1.5), "gamma"),
    ],
)
def test_invalid_config_raises_value_error(kw, match):
    with pytest.raises(ValueError, match=match):
        NonstationaryConfig(**kw)


def test_unknown_agent_raises_value_error():
    with pytest.raises(ValueError, match="unknown agent"):
        ns.run(BLOCKING, "sarsa", 0)
    with pytest.raises(ValueError, match="unknown agent"):
        ns.train(BLOCKING, ("sarsa",))


def test_dyna_q_agent_matches_mdp_dyna_q_on_a_maze_that_never_changes(monkeypatch):
    """Against the independent episode-based implementation in thesis_rl.rl.mdp (same seed, same
    RNG calls)."""
    from thesis_rl.rl import mdp

    monkeypatch.setitem(
        ns.TASKS, "dyna", ns.ChangingMaze("dyna", mdp.DYNA_MAZE, mdp.DYNA_MAZE, change_at=1)
    )
    ref = mdp.dyna_q(mdp.DYNA_MAZE, mdp.DynaQConfig(planning_steps=5, episodes=8), seed=3)
    goal_steps = np.cumsum(ref.steps)  # the time step (1-based) at which each episode reached G
    cfg = NonstationaryConfig(
        task="dyna", total_steps=int(goal_steps[-1]), change_at=1, planning_steps=5, runs=1
    )
    out = ns.run(cfg, "dyna_q", seed=3)
    np.testing.assert_array_equal(
        np.flatnonzero(np.diff(np.concatenate([[0.0], out.cum_reward]))) + 1, goal_steps
    )


def test_the_registry_run_writes_a_valid_run_file_and_resumes(tmp_path):
    from thesis_rl.core.results import load_run
    from thesis_rl.repro import runners
    from thesis_rl.repro.settings import setting

    out = tmp_path / "blocking_smoke_s0.json.gz"
    runners.run_changing_maze({"task": "blocking", "scale": "smoke"}, 0, out)
    run = load_run(out, required_columns=("agent", "run", "reward_after_change"))
    assert len(run.table["agent"]) == len(ns.AGENTS) * setting("maze/blocking", "smoke").runs
    assert run.meta["scale"] == "smoke" and run.meta["resumed_at"] == []
    first = run.table["reward_after_change"]
    out.unlink()
    runners.run_changing_maze({"task": "blocking", "scale": "smoke"}, 0, out)  # same numbers again
    np.testing.assert_array_equal(first, load_run(out).table["reward_after_change"])
