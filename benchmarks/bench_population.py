"""K seeds in one process (``thesis_rl.rl.ppo.Population``) against K separate runs, same script.

For K = 1, 4 and 10: aggregate environment steps per CPU-second of PPO (Table 3.2's settings,
horizon 2048, minibatch 16) on Hopper-v5 and Pendulum-v1, and of Dyna-PPO with the centred ±1σ
gate on Hopper-v5, each as a population and as K separate single-seed runs, measured in turn
(so that machine load hits both alike); and of Dyna-PPO's model fit alone, K models fitted in
one batched loop (``thesis_rl.rl.model_population``) against K fitted one by one. Both give
the same numbers bit for bit (tests/test_population.py, tests/test_model_population.py); this
measures only their cost. Also timed here:

- the environment-step limit: ``env.step`` alone on a fixed action sequence;
- the rollout-bound limit of one run: ``env.step`` plus one policy forward per step;
- single-seed PPO as a fraction of that limit;
- the update's floor: one minibatch step (gradient and Adam, timed apart) per run, for one run
  on its own (``ppo_step``) and for K = 1, 10 and 20 stacked runs (``stacked_step`` and
  ``StackedAdam``). Per run, what a stack still costs is arithmetic that grows with K (Adam
  sweeps the K × P buffers several times), so these figures bound the ratio a population can
  reach, whatever its overheads.

    python benchmarks/bench_population.py [--quick | --floor]

``--floor`` times the update's floor only (seconds) and writes ``population_floor.json``.

Writes ``benchmarks/results/population.json`` (``population_quick.json`` with ``--quick``) and
prints a table.
"""

from __future__ import annotations

import dataclasses
import json
import os
import sys
import time
from pathlib import Path

import numpy as np
import torch

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from thesis_rl.core.results import atomic_write_text, package_versions  # noqa: E402
from thesis_rl.rl import dyna_ppo, ppo  # noqa: E402

if set(sys.argv[1:]) - {"--quick", "--floor"} and __name__ == "__main__":
    sys.exit(__doc__)
QUICK = "--quick" in sys.argv
SIZES = (1, 4) if QUICK else (1, 4, 10)
UPDATES = 1 if QUICK else 2


def cpu() -> float:
    return time.process_time()


def env_limit(env_id: str, steps: int = 20_000, policy: bool = False) -> float:
    """Environment steps per CPU-second of ``env.step`` alone on a fixed action sequence (or with
    one policy forward per step, ``policy=True``: the rollout-bound limit)."""
    env = ppo.make_env(env_id)
    rng = np.random.default_rng(0)
    low, high = env.action_space.low, env.action_space.high
    actions = rng.uniform(low, high, (steps, low.shape[0])).astype(np.float32)
    agent = ppo.ActorCritic(env.observation_space.shape[0], low.shape[0], 100)
    obs, _ = env.reset(seed=0)
    t0 = cpu()
    for a in actions:
        if policy:
            with torch.no_grad():
                x = torch.from_numpy(np.asarray(obs, np.float32)[None])
                ppo.mlp_forward(agent.actor, x)
        obs, _, term, trunc, _ = env.step(a)
        if term or trunc:
            obs, _ = env.reset()
    spent = cpu() - t0
    env.close()
    return steps / spent


def pair(cfg: ppo.PPOConfig, k: int, dyna: dyna_ppo.DynaPPOConfig | None = None) -> dict:
    """Steps per CPU-second of a population of k and of k separate runs (UPDATES updates each);
    with ``dyna``, every run has its Dyna-PPO hook (built inside the timed part). The steady
    state of a long run: the population's one-off choice of batched forms per operand layout
    (``thesis_rl.core.stacked.exact``) is made in an untimed update first."""

    def hook(seed):
        return None if dyna is None else dyna_ppo.make_hook(dyna, seed)

    steps = UPDATES * cfg.horizon * k
    warm = ppo.Population(cfg, range(k), hooks=[hook(s) for s in range(k)])
    warm.step()  # untimed: a process chooses its batched forms once per layout (core/stacked.py)
    warm.close()
    t0 = cpu()
    pop = ppo.Population(cfg, range(k), hooks=[hook(s) for s in range(k)])
    for _ in range(UPDATES):
        pop.step()
    pop.close()
    t_pop = cpu() - t0
    t0 = cpu()
    for seed in range(k):
        runner = ppo.Runner(cfg, seed, extra_transitions=hook(seed))
        for _ in range(UPDATES):
            runner.update(runner.collect())
        runner.close()
    t_sep = cpu() - t0
    return {"population": steps / t_pop, "separate": steps / t_sep, "ratio": t_sep / t_pop}


def fit_pair(k: int, fits: int = 2, rows: int = 2048) -> dict:
    """Rows per CPU-second of Dyna-PPO's model fit (Table 3.2's models, Hopper's shapes, one
    epoch's ``rows`` real transitions, ``fits`` epochs): k models fitted together
    (``ModelPopulation``) against k fitted one by one. Both give the same numbers bit for bit
    (tests/test_model_population.py)."""
    from thesis_rl.rl.dynamics import EnvModel, ModelConfig
    from thesis_rl.rl.model_population import ModelPopulation

    def data(seed):
        rng = np.random.default_rng(seed)
        obs = rng.normal(size=(rows, 11))
        nxt = obs + 0.1 * rng.normal(size=(rows, 11))
        return obs, rng.uniform(-1, 1, (rows, 3)), rng.normal(size=rows), nxt, obs[:, 0] > 2.5

    cfg, sets = ModelConfig(), [[data(10 * e + s) for s in range(k)] for e in range(fits)]
    together = ModelPopulation([EnvModel(11, 3, cfg, s) for s in range(k)])
    together.fit(sets[0])  # the first fit of each layout chooses its batched forms: untimed
    t0 = cpu()
    for ds in sets:
        together.fit(ds)
    t_pop = cpu() - t0
    alone = [EnvModel(11, 3, cfg, s) for s in range(k)]
    for m, d in zip(alone, sets[0]):
        m.fit(*d)
    t0 = cpu()
    for ds in sets:
        for m, d in zip(alone, ds):
            m.fit(*d)
    t_sep = cpu() - t0
    n = fits * rows * k
    return {"population": n / t_pop, "separate": n / t_sep, "ratio": t_sep / t_pop}


def update_floor(env_id: str, sizes=(1, 10, 20), steps: int = 300) -> dict:
    """Microseconds per run of one minibatch step (Table 3.2's minibatch of 16) on random rows:
    ``separate`` is one run's :func:`~thesis_rl.rl.ppo.ppo_step` (gradient and Adam together);
    for each K, ``gradient`` is :func:`~thesis_rl.rl.ppo.population.stacked_step` and ``adam``
    the :class:`~thesis_rl.core.optim.StackedAdam` step of K stacked runs, each divided by K.
    ``ceiling`` is ``separate`` over the stack's sum: the most an update can gain by stacking."""
    from thesis_rl.rl.ppo.core import ppo_step
    from thesis_rl.rl.ppo.population import stacked_step

    cfg = dataclasses.replace(ppo.PPOConfig(total_steps=10**6), env_id=env_id)
    env = ppo.make_env(env_id)
    d_s, d_a = env.observation_space.shape[0], env.action_space.shape[0]
    env.close()
    mb, gen = cfg.minibatch_size, torch.Generator().manual_seed(0)

    def rows(*lead):
        return torch.randn(*lead, mb, d_s + d_a + 3, generator=gen)

    def split(part):
        return (
            part[..., :d_s],
            part[..., d_s : d_s + d_a],
            part[..., -3],
            part[..., -2],
            part[..., -1],
        )

    def timed(fn) -> float:
        for _ in range(20):
            fn()
        t0 = cpu()
        for _ in range(steps):
            fn()
        return (cpu() - t0) / steps * 1e6

    runner = ppo.Runner(cfg, 0)
    one = split(rows())
    out = {"separate": timed(lambda: ppo_step(runner.agent, runner.opt, *one, cfg))}
    runner.close()
    for k in sizes:
        pop = ppo.Population(cfg, range(k))
        args = split(rows(k))
        grad = timed(lambda p=pop, a=args: stacked_step(p.params, p.grads, *a, cfg)) / k
        adam = timed(pop.opt.step) / k
        pop.close()
        out[k] = {"gradient": grad, "adam": adam, "ceiling": out["separate"] / (grad + adam)}
    return out


def floor_main() -> None:
    torch.set_num_threads(1)
    out = {
        "format": "thesis-rl-bench-population-floor",
        "versions": package_versions(),
        "cpu_count": os.cpu_count(),
        "load_avg_at_start": list(os.getloadavg()),
        "unit": "CPU microseconds per run of one minibatch step",
        "floor": {e: update_floor(e) for e in ("Hopper-v5", "Pendulum-v1")},
        "load_avg_at_end": None,
    }
    out["load_avg_at_end"] = list(os.getloadavg())
    atomic_write_text(
        ROOT / "benchmarks" / "results" / "population_floor.json", json.dumps(out, indent=1)
    )
    print_floor(out["floor"])


def print_floor(floor: dict) -> None:
    head = f"{'minibatch step':14s} {'K':>3s} {'gradient':>9s} {'adam':>6s} {'ceiling':>8s}"
    print(head + "  (µs per run)")
    for env_id, f in floor.items():
        print(f"{env_id:14s} {'sep':>3s} {f['separate']:9.0f}")
        for k, r in f.items():
            if k != "separate":
                print(
                    f"{env_id:14s} {k:3d} {r['gradient']:9.0f} {r['adam']:6.0f} "
                    f"{r['ceiling']:7.2f}x"
                )


def main() -> None:
    if "--floor" in sys.argv:
        floor_main()
        return
    torch.set_num_threads(1)
    out = {
        "format": "thesis-rl-bench-population",
        "mode": "quick" if QUICK else "full",
        "versions": package_versions(),
        "cpu_count": os.cpu_count(),
        "load_avg_at_start": list(os.getloadavg()),
        "updates_per_run": UPDATES,
        "unit": "aggregate environment steps per CPU-second",
    }
    limits = {}
    for env_id in ("Hopper-v5", "Pendulum-v1"):
        limits[env_id] = {
            "env_step": env_limit(env_id),
            "env_step_and_policy": env_limit(env_id, policy=True),
        }
    out["limits"] = limits
    base = ppo.PPOConfig(total_steps=10**6)
    runs = {}
    for env_id in ("Hopper-v5", "Pendulum-v1"):
        cfg = dataclasses.replace(base, env_id=env_id)
        runs[f"ppo {env_id}"] = {k: pair(cfg, k) for k in SIZES}
    dyna = dyna_ppo.make_config(env_id="Hopper-v5", gate="centred")
    runs["dyna_ppo+gate Hopper-v5"] = {k: pair(dyna.ppo, k, dyna) for k in SIZES}
    runs["dyna_ppo model fit (rows/CPU-s)"] = {k: fit_pair(k) for k in SIZES}
    out["runs"] = runs
    out["update_floor"] = {e: update_floor(e) for e in ("Hopper-v5", "Pendulum-v1")}
    single = runs["ppo Hopper-v5"][1]["separate"]
    out["single_ppo_fraction_of_rollout_limit"] = (
        single / limits["Hopper-v5"]["env_step_and_policy"]
    )
    out["load_avg_at_end"] = list(os.getloadavg())
    name = "population_quick.json" if QUICK else "population.json"
    atomic_write_text(ROOT / "benchmarks" / "results" / name, json.dumps(out, indent=1))

    print(f"{'':26s} {'K':>3s} {'population':>11s} {'separate':>9s} {'ratio':>6s}  (steps/CPU-s)")
    for name, by_k in runs.items():
        for k, r in by_k.items():
            print(
                f"{name:26s} {k:3d} {r['population']:11.0f} {r['separate']:9.0f} {r['ratio']:6.2f}"
            )
    print_floor(out["update_floor"])
    for env_id, lim in limits.items():
        print(
            f"{env_id}: env.step limit {lim['env_step']:.0f}/s, with the policy forward "
            f"{lim['env_step_and_policy']:.0f}/s"
        )
    hop = limits["Hopper-v5"]["env_step"]
    big = max(SIZES)
    print(
        f"PPO Hopper K={big}: {runs['ppo Hopper-v5'][big]['population'] / hop:.0%} of the env-step "
        f"limit; single-seed PPO: {out['single_ppo_fraction_of_rollout_limit']:.0%} of the "
        "rollout-bound limit"
    )


if __name__ == "__main__":
    main()
