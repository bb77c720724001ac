"""Determinism of every training entry point: the same seed twice gives identical numbers on the
CPU, a different seed gives different ones (tabular Dyna-Q, the changing mazes, the bandit, PPO,
the generative models and the disentanglement metrics)."""

import dataclasses
import json
import subprocess
import sys

import numpy as np
import pytest
import torch

from thesis_rl.representation import disentanglement as dis
from thesis_rl.representation import generative as gen
from thesis_rl.representation.data import DSprites
from thesis_rl.rl import bandit, mdp, ppo
from thesis_rl.rl import nonstationary as ns


def _same(a: dict, b: dict) -> None:
    assert a.keys() == b.keys()
    for k in a:
        np.testing.assert_array_equal(np.asarray(a[k]), np.asarray(b[k]), err_msg=k)


def _differs(a: dict, b: dict) -> bool:
    return any(not np.array_equal(np.asarray(a[k]), np.asarray(b[k]), equal_nan=True) for k in a)


def test_dyna_q():
    cfg = mdp.DynaQConfig(planning_steps=5, episodes=8)
    run = lambda s: dataclasses.asdict(mdp.dyna_q(mdp.DYNA_MAZE, cfg, s))  # noqa: E731
    _same(run(3), run(3))
    assert _differs(run(3), run(4))


def test_changing_maze_agents():
    # 3000 steps: long enough to reach the goal many times
    cfg = dataclasses.replace(ns.BLOCKING, runs=1)

    def run(agent: str, s: int) -> dict:
        return dataclasses.asdict(ns.run(cfg, agent, s))

    for agent in ("dyna_q_plus", "entropy_dyna_q"):
        _same(run(agent, 0), run(agent, 0))
        assert _differs(run(agent, 0), run(agent, 1))


def test_bandit():
    def run(seed):
        r = bandit.train(
            bandit.BanditConfig(runs=4, n_iterations=400, flip_at=200, window=50, seed=seed)
        )
        return {"q_a": r.q_a, "p_a": r.p_a, "lr": r.lr_mean, "reward": r.reward_mean}

    _same(run(0), run(0))
    assert _differs(run(0), run(1))


PPO_CFG = ppo.PPOConfig(
    env_id="Pendulum-v1", total_steps=512, horizon=256, minibatch_size=64, update_epochs=2
)


def _ppo(seed: int) -> dict:
    r = ppo.train(PPO_CFG, seed, progress=False, scale="smoke")
    params = torch.cat([p.detach().reshape(-1) for p in r.agent.parameters()]).numpy()
    curve = {k: v for k, v in r.curve.items() if k != "wall_time_s"}
    return {**curve, **{f"ep_{k}": v for k, v in r.episodes.items()}, "params": params}


def test_ppo_in_process_and_in_a_fresh_interpreter(tmp_path):
    a = _ppo(0)
    _same(a, _ppo(0))
    assert _differs(a, _ppo(1))
    # a fresh interpreter (new hash seed, fresh global RNGs and thread pools) gives the same numbers
    here, out = str(__import__("pathlib").Path(__file__).parent), str(tmp_path / "r.json")
    code = (
        f"import json, sys; sys.path.insert(0, {here!r}); import test_determinism as t; "
        f"r = t._ppo(0); json.dump({{k: v.tolist() for k, v in r.items()}}, open({out!r}, 'w'))"
    )
    subprocess.run(
        [sys.executable, "-c", code],
        check=True,
        timeout=300,
        env={
            "PYTHONHASHSEED": "123",
            **{k: v for k, v in __import__("os").environ.items() if k != "PYTHONHASHSEED"},
        },
    )
    b = {
        k: np.asarray(v, dtype=a[k].dtype)
        for k, v in json.loads((tmp_path / "r.json").read_text()).items()
    }
    _same(a, b)


@pytest.mark.parametrize("model", ["vae", "vaegan"])
def test_generative(model):
    cfg = gen.GenerativeConfig(model=model, total_steps=3, minibatch_size=8, log_every=1, beta=4.0)

    def run(seed):
        torch.set_num_threads(1)
        r = gen.train(cfg, DSprites(), seed=seed, progress=False)
        weights = {f"w_{k}": v.numpy() for k, v in r.model.encoder.state_dict().items()}
        return {**r.history, **weights}

    _same(run(0), run(0))
    assert _differs(run(0), run(1))


METRICS = dis.MetricConfig(
    higgins_pairs=2,
    higgins_train=40,
    higgins_eval=20,
    higgins_epochs=10,
    factorvae_batch=8,
    factorvae_train=20,
    factorvae_eval=10,
    n_samples=200,
    dci_trees=3,
    seeds=1,
)


def test_disentanglement_metrics():
    sizes = DSprites().factor_sizes

    def run(seed):
        # fresh encoders each time: the noise encoder draws from its own generator as it is called
        reps = {
            "ground truth": dis.ground_truth_encoder(sizes),
            "noise": dis.noise_encoder(10, seed=0),
        }
        out = dis.evaluate(reps, METRICS, seed, sizes)
        return {
            f"{name}/{k}": np.asarray(v if not isinstance(v, dict) else v["eval_accuracy"])
            for name, r in out.items()
            for k, v in r.items()
            if k != "seconds"
        }

    _same(run(0), run(0))
    assert _differs(run(0), run(1))
