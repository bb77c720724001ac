"""Our PPO (``thesis_rl.rl.ppo``) against Stable-Baselines3 PPO: throughput and learning.

Both use the same hyperparameters: Table 3.2 (horizon 2048, minibatch 16, lr 3e-4, γ 0.99,
λ 0.98, ε 0.2, two hidden layers of 100 tanh units for actor and critic) and our choices
for what the thesis leaves open (10 epochs, value coefficient 0.5, no entropy bonus,
gradient-norm clip 0.5, per-minibatch advantage normalisation, Adam ε 1e-5, σ state-
independent with log σ = 0 at start, orthogonal init), one environment, CPU, one thread.

0. Step cost: µs per minibatch gradient step of three variants of the same update (where the
   time goes: autograd and a per-tensor optimiser vs. the hand-written gradient and flat Adam).
1. Throughput: environment steps per second including updates (the training loop only),
   ours / SB3, interleaved repeats, median ratio, on Hopper-v5 and Pendulum-v1.
2. Learning: final return (mean of the last 10 training episodes; also the mean of all
   episodes of the last 10 updates) over seeds at a fixed budget (100k steps Pendulum-v1, 200k
   Hopper-v5, seeds 0-4; ``--quick``: 20k and 20k, 2 seeds), both implementations getting
   ``total_steps // 2048`` updates, the difference paired by seed.

Learning runs are stored one file per (implementation, env, seed) under ``data/ppo/bench``
(``--quick``: ``data/ppo/bench_quick``) with :func:`thesis_rl.core.results.save_run`; an existing
file is reused unless ``--fresh``, so an interrupted benchmark resumes. ``--jobs 2`` runs
the learning runs in two processes (throughput is always measured alone, single-threaded).
The summary goes to ``benchmarks/results/ppo.json`` (``ppo_quick.json``) and is printed.

    python benchmarks/bench_ppo.py [--quick] [--part all|throughput|steps|learning] [--fresh]
        [--jobs N]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from importlib import metadata
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from thesis_rl.core.results import atomic_write_text, load_run, package_versions, save_run  # noqa: E402
from thesis_rl.core.stats import bootstrap_ci, bootstrap_diff  # noqa: E402
from thesis_rl.rl import ppo  # noqa: E402

THROUGHPUT_ENVS = ("Hopper-v5", "Pendulum-v1")
LEARNING = {
    "full": {"Pendulum-v1": 100_000, "Hopper-v5": 200_000},
    "quick": {"Pendulum-v1": 20_480, "Hopper-v5": 20_480},
}
SEEDS = {"full": (0, 1, 2, 3, 4), "quick": (0, 1)}


def sb3_model(cfg: ppo.PPOConfig, seed: int):
    """SB3 PPO configured exactly as ``cfg`` (same network, optimiser, losses and clipping)."""
    import gymnasium as gym
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.monitor import Monitor

    env = Monitor(gym.make(cfg.env_id))
    return PPO(
        "MlpPolicy",
        env,
        n_steps=cfg.horizon,
        batch_size=cfg.minibatch_size,
        n_epochs=cfg.update_epochs,
        learning_rate=cfg.learning_rate,
        gamma=cfg.gamma,
        gae_lambda=cfg.gae_lambda,
        clip_range=cfg.clip_eps,
        ent_coef=cfg.entropy_coef,
        vf_coef=cfg.value_coef,
        max_grad_norm=cfg.max_grad_norm,
        normalize_advantage=cfg.normalize_advantages,
        policy_kwargs=dict(
            net_arch=dict(pi=[cfg.hidden_size] * 2, vf=[cfg.hidden_size] * 2),
            activation_fn=torch.nn.Tanh,
            log_std_init=cfg.init_log_std,
            optimizer_kwargs=dict(eps=cfg.adam_eps),
        ),
        device="cpu",
        seed=seed,
        verbose=0,
    ), env


def updates_steps(cfg: ppo.PPOConfig) -> int:
    """Environment steps of ours' ``total_steps // horizon`` updates.

    The budget both implementations get.
    """
    return (cfg.total_steps // cfg.horizon) * cfg.horizon


def run_ours(cfg: ppo.PPOConfig, seed: int, path: Path | None = None) -> tuple[float, dict]:
    res = ppo.train(cfg, seed, run_path=path, progress=False, scale="book" if path else "smoke")
    return res.wall_time_s, res.episodes


def run_sb3(cfg: ppo.PPOConfig, seed: int, path: Path | None = None) -> tuple[float, dict]:
    import torch

    torch.set_num_threads(1)
    model, env = sb3_model(cfg, seed)
    t0 = time.perf_counter()
    model.learn(
        updates_steps(cfg)
    )  # learn(T) would run ceil(T / horizon) rollouts, one more update than ours
    wall = time.perf_counter() - t0
    lengths = np.asarray(env.get_episode_lengths())
    episodes = {
        "end_step": np.cumsum(lengths),
        "return": np.asarray(env.get_episode_rewards()),
        "length": lengths,
    }
    if path is not None:
        save_run(
            path,
            episodes,
            config=cfg,
            seed=seed,
            scale="book",
            wall_time_s=wall,
            extra={
                "implementation": "stable-baselines3",
                "sb3_version": metadata.version("stable-baselines3"),
            },
        )
    return wall, episodes


RUNNERS = {"ours": run_ours, "sb3": run_sb3}


def throughput(repeats: int, updates: int) -> list[dict]:
    rows = []
    for env_id in THROUGHPUT_ENVS:
        cfg = ppo.PPOConfig(env_id=env_id, total_steps=updates * 2048)
        ratios, sps = [], {"ours": [], "sb3": []}
        for rep in range(repeats):  # interleaved, so background load hits both alike
            walls = {impl: RUNNERS[impl](cfg, rep)[0] for impl in ("ours", "sb3")}
            for impl, w in walls.items():
                sps[impl].append(cfg.total_steps / w)
            ratios.append(walls["sb3"] / walls["ours"])
            print(
                f"  throughput {env_id} repeat {rep}: ours {sps['ours'][-1]:.0f} steps/s, "
                f"sb3 {sps['sb3'][-1]:.0f} steps/s, ratio {ratios[-1]:.2f}",
                flush=True,
            )
        rows.append(
            {
                "env_id": env_id,
                "steps_per_repeat": cfg.total_steps,
                "repeats": repeats,
                "ours_steps_per_s": statistics.median(sps["ours"]),
                "sb3_steps_per_s": statistics.median(sps["sb3"]),
                "ratio_median": statistics.median(ratios),
                "ratios": ratios,
            }
        )
    return rows


def step_costs(calls: int = 500, blocks: int = 5) -> list[dict]:
    """Where the update's time goes.

    µs per minibatch step (B = 16, Hopper-v5 sizes) for three variants.
    """
    import copy

    import torch

    torch.set_num_threads(1)
    cfg = ppo.PPOConfig()
    torch.manual_seed(0)
    base = ppo.ActorCritic(11, 3, cfg.hidden_size)
    obs, act, adv, ret = torch.randn(16, 11), torch.randn(16, 3), torch.randn(16), torch.randn(16)
    with torch.no_grad():
        old = ppo.gaussian_log_prob(act, base.actor(obs), base.log_std)

    def autograd_torch_adam():
        agent = copy.deepcopy(base)
        opt = torch.optim.Adam(agent.parameters(), lr=cfg.learning_rate, eps=cfg.adam_eps)

        def step():
            opt.zero_grad()
            ppo.ppo_loss(agent, obs, act, old, adv, ret, cfg).backward()
            torch.nn.utils.clip_grad_norm_(agent.parameters(), cfg.max_grad_norm)
            opt.step()

        return step

    def autograd_flat_adam():
        agent = copy.deepcopy(base)
        opt = ppo.FlatAdam(
            agent.parameters(), cfg.learning_rate, cfg.adam_eps, max_grad_norm=cfg.max_grad_norm
        )

        def step():
            opt.zero_grad()
            ppo.ppo_loss(agent, obs, act, old, adv, ret, cfg).backward()
            opt.step()

        return step

    def hand_flat_adam():
        agent = copy.deepcopy(base)
        opt = ppo.FlatAdam(
            agent.parameters(), cfg.learning_rate, cfg.adam_eps, max_grad_norm=cfg.max_grad_norm
        )
        return lambda: ppo.ppo_step(agent, opt, obs, act, old, adv, ret, cfg)

    rows = []
    for name, make in (
        ("autograd loss + torch.optim.Adam + clip_grad_norm_", autograd_torch_adam),
        ("autograd loss + FlatAdam", autograd_flat_adam),
        ("hand-written gradient + FlatAdam (ours)", hand_flat_adam),
    ):
        step = make()
        step()
        times = []
        for _ in range(blocks):
            t0 = time.perf_counter()
            for _ in range(calls):
                step()
            times.append((time.perf_counter() - t0) / calls * 1e6)
        rows.append({"variant": name, "us_per_step": statistics.median(times)})
        print(f"  step cost: {name}: {rows[-1]['us_per_step']:.0f} µs", flush=True)
    return rows


def _learning_job(args: tuple[str, str, int, int, str]) -> tuple[str, str, int, float]:
    impl, env_id, steps, seed, path = args
    cfg = ppo.PPOConfig(env_id=env_id, total_steps=steps)
    wall, _ = RUNNERS[impl](cfg, seed, Path(path))
    return impl, env_id, seed, wall


def learning(mode: str, fresh: bool, jobs: int) -> list[dict]:
    folder = ROOT / "data" / "ppo" / ("bench" if mode == "full" else "bench_quick")
    todo = []
    for env_id, steps in LEARNING[mode].items():
        for seed in SEEDS[mode]:
            for impl in RUNNERS:
                path = folder / f"{impl}_{env_id}_s{seed}.json"
                if fresh or not path.exists():
                    todo.append((impl, env_id, steps, seed, str(path)))
    print(
        f"  learning: {len(todo)} run(s) to do, results under {folder.relative_to(ROOT)}",
        flush=True,
    )
    if jobs > 1 and len(todo) > 1:
        with ProcessPoolExecutor(jobs) as pool:
            for impl, env_id, seed, wall in pool.map(_learning_job, todo):
                print(f"  done {impl} {env_id} seed {seed}: {wall:.0f} s", flush=True)
    else:
        for job in todo:
            impl, env_id, seed, wall = _learning_job(job)
            print(f"  done {impl} {env_id} seed {seed}: {wall:.0f} s", flush=True)
    rows = []
    for env_id, steps in LEARNING[mode].items():
        finals, lates = {impl: [] for impl in RUNNERS}, {impl: [] for impl in RUNNERS}
        for impl in RUNNERS:
            for seed in SEEDS[mode]:
                run = load_run(folder / f"{impl}_{env_id}_s{seed}.json")
                eps = run.meta["episodes"] if impl == "ours" else run.table
                # SB3 runs stored before the budgets were matched ran one update more:
                # cut them at ours' steps
                end = updates_steps(ppo.PPOConfig(env_id=env_id, total_steps=steps))
                keep = np.asarray(eps["end_step"]) <= end
                finals[impl].append(
                    ppo.final_return({k: np.asarray(v)[keep] for k, v in eps.items()})
                )
                late = keep & (
                    np.asarray(eps["end_step"]) > end - 10 * 2048
                )  # episodes of the last 10 updates
                lates[impl].append(float(np.asarray(eps["return"], dtype=float)[late].mean()))
        diff = bootstrap_diff(
            np.array(finals["ours"]), np.array(finals["sb3"]), paired=True
        )  # same seeds
        rows.append(
            {
                "env_id": env_id,
                "total_steps": steps,
                "seeds": list(SEEDS[mode]),
                "ours_final": finals["ours"],
                "sb3_final": finals["sb3"],
                "ours_mean": float(np.mean(finals["ours"])),
                "sb3_mean": float(np.mean(finals["sb3"])),
                "ours_ci": list(_ci(finals["ours"])),
                "sb3_ci": list(_ci(finals["sb3"])),
                "diff": diff.value,
                "diff_low": diff.low,
                "diff_high": diff.high,
                "diff_paired": True,
                "ours_last10_updates": lates["ours"],
                "sb3_last10_updates": lates["sb3"],
                "diff_last10_updates": _estimate(
                    bootstrap_diff(np.array(lates["ours"]), np.array(lates["sb3"]), paired=True)
                ),
                "env_steps_each": updates_steps(ppo.PPOConfig(env_id=env_id, total_steps=steps)),
            }
        )
    return rows


def _estimate(e) -> list[float]:
    return [e.value, e.low, e.high]


def _ci(x) -> tuple[float, float]:
    e = bootstrap_ci(np.asarray(x))
    return e.low, e.high


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--quick",
        action="store_true",
        help="small budgets (minutes) instead of the full comparison",
    )
    ap.add_argument("--part", choices=("all", "throughput", "steps", "learning"), default="all")
    ap.add_argument("--fresh", action="store_true", help="recompute learning runs even if stored")
    ap.add_argument("--jobs", type=int, default=1, help="processes for the learning runs")
    args = ap.parse_args(argv)
    mode = "quick" if args.quick else "full"
    out_path = ROOT / "benchmarks" / "results" / ("ppo_quick.json" if args.quick else "ppo.json")
    summary = json.loads(out_path.read_text()) if out_path.exists() else {}
    versions = {**package_versions(), "stable-baselines3": metadata.version("stable-baselines3")}
    summary.update(
        {
            "format": "thesis-rl-bench-ppo",
            "mode": mode,
            "versions": versions,
            "cpu_count": os.cpu_count(),
        }
    )
    if args.part in ("all", "throughput"):
        summary["load_avg_at_start"] = os.getloadavg()  # the load the throughput was timed under
        summary["throughput"] = throughput(
            repeats=3 if args.quick else 5, updates=1 if args.quick else 2
        )
        summary["throughput_load_avg_after"] = os.getloadavg()
    if args.part in ("all", "steps"):
        summary["step_cost"] = step_costs()
    if args.part in ("all", "learning"):
        summary["learning"] = learning(mode, args.fresh, args.jobs)
    atomic_write_text(out_path, json.dumps(summary, indent=1))
    print(f"\nPPO vs Stable-Baselines3 ({mode}); written to {out_path.relative_to(ROOT)}")
    for r in summary.get("throughput", []):
        print(
            f"  {r['env_id']:<12} throughput: ours {r['ours_steps_per_s']:.0f} steps/s, SB3 "
            f"{r['sb3_steps_per_s']:.0f} steps/s, median ratio {r['ratio_median']:.2f} "
            f"({r['repeats']} repeats)"
        )
    for r in summary.get("step_cost", []):
        print(f"  one minibatch step (B = 16), {r['variant']}: {r['us_per_step']:.0f} µs")
    for r in summary.get("learning", []):
        print(
            f"  {r['env_id']:<12} final return at {r['total_steps']} steps: "
            f"ours {r['ours_mean']:.1f} [{r['ours_ci'][0]:.1f}, {r['ours_ci'][1]:.1f}], "
            f"SB3 {r['sb3_mean']:.1f} [{r['sb3_ci'][0]:.1f}, {r['sb3_ci'][1]:.1f}]; "
            f"ours - SB3 = {r['diff']:.1f} [{r['diff_low']:.1f}, {r['diff_high']:.1f}]"
        )
    return summary


if __name__ == "__main__":
    main(sys.argv[1:] if sys.argv[0].endswith("bench_ppo.py") else [])
