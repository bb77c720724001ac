"""K PPO runs in one process equal K separate runs, bit for bit (thesis_rl.rl.ppo.population)."""

import dataclasses

import numpy as np
import pytest
import torch

from thesis_rl.core.optim import FlatAdam, StackedAdam
from thesis_rl.rl import ppo
from thesis_rl.rl.ppo.core import concat_batches, label_batch

CFG = ppo.PPOConfig(
    env_id="Pendulum-v1", total_steps=384, horizon=128, minibatch_size=16, update_epochs=2
)
HOPPER = dataclasses.replace(CFG, env_id="Hopper-v5")


def flat_params(agent) -> torch.Tensor:
    return torch.cat([p.detach().reshape(-1) for p in agent.parameters()])


def same_run(a: ppo.PPOResult, b: ppo.PPOResult) -> bool:
    curves = all(
        np.array_equal(a.curve[k], b.curve[k], equal_nan=True)
        for k in a.curve
        if k != "wall_time_s"
    )
    episodes = all(np.array_equal(a.episodes[k], b.episodes[k]) for k in a.episodes)
    return curves and episodes and torch.equal(flat_params(a.agent), flat_params(b.agent))


def separate(cfg, seeds, hooks=None):
    hooks = hooks or [None] * len(seeds)
    return [
        ppo.train(cfg, s, extra_transitions=h, progress=False, scale="smoke")
        for s, h in zip(seeds, hooks)
    ]


def test_one_run_is_the_runner():
    (pop,) = ppo.train_population(CFG, [5], progress=False, scale="smoke")
    (alone,) = separate(CFG, [5])
    assert same_run(pop, alone)


@pytest.mark.parametrize("cfg", [CFG, HOPPER], ids=["Pendulum", "Hopper"])
def test_first_update_equals_separate_runs(cfg):
    pop = ppo.Population(cfg, [0, 1, 2])
    pop.step()
    for seed, runner in zip([0, 1, 2], pop.runners):
        alone = ppo.Runner(cfg, seed)
        alone.update(alone.collect())
        assert torch.equal(flat_params(runner.agent), flat_params(alone.agent)), seed
        assert torch.equal(runner.opt.m, alone.opt.m) and runner.opt.t == alone.opt.t


def test_whole_curves_equal_separate_runs():
    seeds = [0, 1, 2]
    for pop, alone in zip(ppo.train_population(CFG, seeds, progress=False), separate(CFG, seeds)):
        assert same_run(pop, alone)


class CopyHook:
    """Adds the first ``n`` real transitions again, flagged simulated: batches of unequal size."""

    def __init__(self, n: int):
        self.n = n

    def __call__(self, agent, real, rng):
        if self.n == 0:
            return None
        idx = slice(0, self.n)
        ends = real.ends[idx].clone()
        ends[-1] = True
        return label_batch(
            agent,
            real.obs[idx],
            real.actions[idx],
            real.rewards[idx],
            real.next_obs[idx],
            real.terminated[idx],
            ends,
            simulated=True,
        )


def test_unequal_batches_are_masked_not_truncated():
    # seed 1 adds nothing, seed 2 a partial minibatch, seed 0 several minibatches more
    seeds, sizes = [0, 1, 2], [70, 0, 5]
    pop = ppo.train_population(
        CFG, seeds, hooks=[CopyHook(n) for n in sizes], progress=False, scale="smoke"
    )
    alone = separate(CFG, seeds, [CopyHook(n) for n in sizes])
    for a, b in zip(pop, alone):
        assert same_run(a, b)
    assert list(pop[0].curve["simulated_steps"]) == [70] * 3


def test_a_run_does_not_depend_on_its_population():
    small = ppo.train_population(CFG, [0, 1, 2, 3], progress=False)[3]
    large = ppo.train_population(CFG, [3, 4, 5, 6, 7, 8, 9, 10], progress=False)[0]
    assert small.seed == large.seed == 3 and same_run(small, large)


def test_population_resumes_exactly_and_shares_the_checkpoint_format(tmp_path):
    seeds = [0, 1]
    ckpts = [tmp_path / f"s{s}.ckpt" for s in seeds]
    short = dataclasses.replace(CFG, total_steps=2 * CFG.horizon, checkpoint_every=1)
    ppo.train_population(short, seeds, checkpoint_paths=ckpts, progress=False)
    resumed = ppo.train_population(
        dataclasses.replace(short, total_steps=CFG.total_steps),
        seeds,
        checkpoint_paths=ckpts,
        run_paths=[tmp_path / f"s{s}.json" for s in seeds],
        progress=False,
    )
    whole = separate(dataclasses.replace(CFG, checkpoint_every=1), seeds)
    for a, b in zip(resumed, whole):
        assert same_run(a, b) and a.resumed_at == [2]
    # a population's checkpoint resumes a separate run
    alone = ppo.train(
        dataclasses.replace(short, total_steps=CFG.total_steps),
        1,
        checkpoint_path=ckpts[1],
        progress=False,
    )
    assert same_run(alone, whole[1])
    from thesis_rl.core.results import load_run

    assert load_run(tmp_path / "s0.json").meta["runner"] == {"mode": "population", "size": 2}


def test_stacked_adam_steps_only_the_rows_it_is_given():
    torch.manual_seed(0)
    nets = [torch.nn.Linear(4, 3) for _ in range(3)]
    opts = [FlatAdam(n.parameters(), 1e-2, 1e-8, max_grad_norm=0.5) for n in nets]
    twins = [torch.nn.Linear(4, 3) for _ in range(3)]
    for n, t in zip(nets, twins):
        t.load_state_dict(n.state_dict())
    twin_opts = [FlatAdam(t.parameters(), 1e-2, 1e-8, max_grad_norm=0.5) for t in twins]
    stack = StackedAdam(opts)
    for step in range(3):
        g = torch.randn(3, stack.grad.shape[1])
        stack.grad.copy_(g)
        rows = [0, 2] if step == 1 else None
        stack.step(rows)
        for k, o in enumerate(twin_opts):
            if rows is None or k in rows:
                o.grad.copy_(g[k])
                o.step()
    for o, t in zip(opts, twin_opts):
        assert torch.equal(o.flat, t.flat) and torch.equal(o.v, t.v) and o.t == t.t
    assert [o.t for o in opts] == [3, 2, 3]


def test_bad_populations_are_refused():
    with pytest.raises(ValueError, match="distinct seeds"):
        ppo.Population(CFG, [1, 1])
    with pytest.raises(ValueError, match="hooks"):
        ppo.Population(CFG, [1, 2], hooks=[None])
    with pytest.raises(ValueError, match="run_paths"):
        ppo.train_population(CFG, [1, 2], run_paths=["a.json"])


def test_concat_of_unequal_batches_is_what_the_hook_returns():
    # the hook's batches end their last segment, as concat_batches requires
    runner = ppo.Runner(CFG, 0)
    real = runner.collect()
    extra = CopyHook(5)(runner.agent, real, None)
    assert len(concat_batches(real, extra)) == CFG.horizon + 5


def test_dyna_ppo_population_equals_separate_runs_with_the_gate(tmp_path):
    """Seeds accept different numbers of simulated transitions, so their batches differ."""
    from thesis_rl.core.results import load_run
    from thesis_rl.rl import dyna_ppo

    cfg = dyna_ppo.make_config(
        env_id="Pendulum-v1",
        total_steps=384,
        horizon=128,
        minibatch_size=16,
        update_epochs=2,
        model_steps=64,
        gate="centred",
        model_fit_passes=1,
        model_mc_iterations=4,
    )
    seeds = [0, 1, 2]
    pop = dyna_ppo.train_population(
        cfg, seeds, run_paths=[tmp_path / f"{s}.json" for s in seeds], scale="smoke"
    )
    alone = [dyna_ppo.train(cfg, s, scale="smoke") for s in seeds]
    sims = set()
    for a, b in zip(pop, alone):
        for k in a.curve:
            if k not in ("wall_time_s", "t_fit_s", "t_sim_s"):
                assert np.array_equal(a.curve[k], b.curve[k], equal_nan=True), k
        assert torch.equal(flat_params(a.agent), flat_params(b.agent))
        sims.add(tuple(a.curve["simulated_steps"]))
    assert len(sims) > 1, "the seeds should accept different numbers of transitions"
    assert load_run(tmp_path / "1.json").meta["runner"]["size"] == 3
