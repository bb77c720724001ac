"""Our PPO against Stable-Baselines3 PPO, paired seeds, two evaluation protocols.

Both implementations run the same hyperparameters (Table 3.2 plus the choices marked "ours"
in :class:`thesis_rl.rl.ppo.PPOConfig`, which are SB3's defaults where SB3 has one) for exactly
the same number of updates: ``updates × 2048`` environment steps each (SB3's ``learn(T)``
collects ``ceil(T / 2048)`` rollouts, so an unrounded ``T`` would give it one more update than
ours). Seed ``s`` means: our ``train(cfg, s)``, and SB3's ``PPO(..., seed=s)``; the pairing is
by seed index and by the evaluation episodes, which start from the same seeded resets.

Two protocols per run:

- *training*: mean return of the last 10 training episodes (stochastic policy), as in
  ``bench_ppo.py``; and, less noisy, of all training episodes that ended in the last 10 updates;
- *evaluation*: after training, 10 episodes of the deterministic policy (the mean action,
  clipped to the action bounds) on a fresh environment whose first reset is seeded with
  ``10_000 + s`` (the same starts for both implementations).

One run file per (implementation, env, budget, seed) under ``data/ppo/paired`` (written with
:func:`thesis_rl.core.results.save_run`; an existing file is skipped, so the script resumes). For
the training protocol, a seed without such a file but with a longer stored run of ``bench_ppo.py``
(``data/ppo/bench``) is read from that run, cut at the same number of steps: runs are
deterministic and nothing in either implementation depends on the total budget (constant
learning rate and clip range), so the first ``updates`` updates are the same run. Where a seed
has both, the two are compared (``stored_vs_new_max_abs_diff``).

``--part lockstep`` (see ``sb3_lockstep.py``) stores, under ``data/ppo/lockstep``, the
swapped-halves comparison of one full Table 3.2 update and a few updates of ours and SB3 driven
by the same random numbers.

The summary, paired differences ours − SB3 with bootstrap CIs per env and protocol, goes to
``benchmarks/results/ppo_paired.json``.

    python benchmarks/bench_ppo_paired.py [--quick] [--part runs|lockstep|all] [--seeds 0-9]
                                          [--budget Pendulum-v1=48 Hopper-v5=50] [--summary-only]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from importlib import metadata
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
# runs as a plain script (no install needed): thesis_rl is imported from src/, put on the path
# first, so the imports below follow code (hence their noqa for E402)
sys.path.insert(0, str(ROOT / "src"))
sys.path.insert(0, str(ROOT / "benchmarks"))

from bench_ppo import sb3_model  # noqa: E402

from thesis_rl.core.results import atomic_write_text, load_run, package_versions, save_run  # noqa: E402
from thesis_rl.core.stats import bootstrap_ci, bootstrap_diff  # noqa: E402
from thesis_rl.rl import ppo  # noqa: E402

IMPLS = ("ours", "sb3")
# updates of 2048 steps: Pendulum-v1 48 (98,304 steps, as the stored 100k runs of bench_ppo.py),
# Hopper-v5 50 (102,400)
BUDGETS = {
    "full": {"Pendulum-v1": 48, "Hopper-v5": 50},
    "quick": {"Pendulum-v1": 2, "Hopper-v5": 2},
}
SEEDS = {"full": tuple(range(10)), "quick": (0, 1)}
EVAL_EPISODES = 10
EVAL_SEED0 = 10_000
FOLDER = {"full": ROOT / "data" / "ppo" / "paired", "quick": ROOT / "data" / "ppo" / "paired_quick"}


def run_path(folder: Path, impl: str, env_id: str, updates: int, seed: int) -> Path:
    return folder / f"{impl}_{env_id}_u{updates}_s{seed}.json"


def evaluate(env_id: str, mean_action, seed: int, episodes: int = EVAL_EPISODES) -> np.ndarray:
    """Returns of ``episodes`` episodes of the deterministic policy
    ``mean_action(obs) -> action``."""
    env = ppo.make_env(env_id)
    low, high = env.action_space.low, env.action_space.high
    out = []
    obs, _ = env.reset(seed=EVAL_SEED0 + seed)
    for _ in range(episodes):
        total, done = 0.0, False
        while not done:
            obs, r, term, trunc, _ = env.step(np.clip(mean_action(obs), low, high))
            total, done = total + float(r), term or trunc
        out.append(total)
        obs, _ = env.reset()
    env.close()
    return np.asarray(out)


def run_one(impl: str, env_id: str, updates: int, seed: int, path: Path) -> float:
    """Train one run, evaluate it, store it; returns the wall time (training only)."""
    import torch

    torch.set_num_threads(1)
    cfg = ppo.PPOConfig(env_id=env_id, total_steps=updates * 2048)
    if impl == "ours":
        res = ppo.train(cfg, seed, progress=False, scale="book")
        episodes, wall = res.episodes, res.wall_time_s
        agent = res.agent

        def mean_action(obs):
            with torch.no_grad():
                return agent.actor(torch.as_tensor(obs, dtype=torch.float32)[None])[0].numpy()
    else:
        model, env = sb3_model(cfg, seed)
        t0 = time.perf_counter()
        model.learn(cfg.total_steps)
        wall = time.perf_counter() - t0
        if model.num_timesteps != cfg.total_steps:
            raise RuntimeError(f"SB3 ran {model.num_timesteps} steps, expected {cfg.total_steps}")
        lengths = np.asarray(env.get_episode_lengths())
        episodes = {
            "end_step": np.cumsum(lengths),
            "return": np.asarray(env.get_episode_rewards()),
            "length": lengths,
        }

        def mean_action(obs):
            return model.predict(obs, deterministic=True)[0]

    eval_returns = evaluate(env_id, mean_action, seed)
    extra = {
        "implementation": "thesis_rl.rl.ppo" if impl == "ours" else "stable-baselines3",
        "updates": updates,
        "eval_returns": eval_returns,
        "eval_seed": EVAL_SEED0 + seed,
        "eval_protocol": f"{EVAL_EPISODES} episodes, mean action clipped to the bounds",
    }
    if impl == "sb3":
        extra["sb3_version"] = metadata.version("stable-baselines3")
    save_run(path, episodes, config=cfg, seed=seed, scale="book", wall_time_s=wall, extra=extra)
    return wall


def episodes_until(episodes, steps: int) -> dict[str, np.ndarray]:
    """The episodes of a run that ended within its first ``steps`` environment steps."""
    keep = np.asarray(episodes["end_step"]) <= steps
    return {k: np.asarray(v)[keep] for k, v in episodes.items()}


def late_return(episodes, steps: int, updates: int = 10) -> float:
    """Mean return of the training episodes that ended in the last ``updates`` updates' rollouts."""
    end = np.asarray(episodes["end_step"])
    keep = (end > steps - updates * 2048) & (end <= steps)
    return float(np.asarray(episodes["return"], dtype=float)[keep].mean())


def training_stats(episodes, steps: int) -> tuple[float, float]:
    """(mean of the last 10 training episodes, mean of the episodes of the last 10 updates), within
    ``steps``."""
    eps = episodes_until(episodes, steps)
    return ppo.final_return(eps), late_return(eps, steps)


def stored_training_return(
    impl: str, env_id: str, steps: int, seed: int
) -> tuple[float, float] | None:
    """:func:`training_stats` of a stored ``bench_ppo.py`` run cut at ``steps``, if that run is long
    enough."""
    p = ROOT / "data" / "ppo" / "bench" / f"{impl}_{env_id}_s{seed}.json"
    if not p.exists():
        return None
    run = load_run(p)
    eps = run.meta["episodes"] if impl == "ours" else run.table
    ran = (
        run.meta["config"]["total_steps"] // 2048
        + (impl == "sb3" and run.meta["config"]["total_steps"] % 2048 > 0)
    ) * 2048
    return training_stats(eps, steps) if ran >= steps else None


def _paired(a: np.ndarray, b: np.ndarray) -> dict:
    out = {"ours": a.tolist(), "sb3": b.tolist()}
    if len(a):
        d = bootstrap_diff(a, b, paired=True)
        ea, eb = bootstrap_ci(a), bootstrap_ci(b)
        out.update(
            {
                "ours_mean": ea.value,
                "ours_ci": [ea.low, ea.high],
                "sb3_mean": eb.value,
                "sb3_ci": [eb.low, eb.high],
                "diff": d.value,
                "diff_ci": [d.low, d.high],
                "ours_better": int((a > b).sum()),
            }
        )
    return out


def summarise(folder: Path, budgets: dict[str, int], seeds) -> list[dict]:
    """Paired differences ours − SB3 per env and protocol over the seeds that have both runs."""
    rows = []
    for env_id, updates in budgets.items():
        steps = updates * 2048
        per = {impl: {} for impl in IMPLS}
        for impl in IMPLS:
            for s in seeds:
                p = run_path(folder, impl, env_id, updates, s)
                if p.exists():
                    run = load_run(p)
                    per[impl][s] = (
                        training_stats(run.table, steps),
                        float(np.mean(run.meta["eval_returns"])),
                        float(run.meta["wall_time_s"]),
                    )
        done = sorted(set(per["ours"]) & set(per["sb3"]))
        row = {
            "env_id": env_id,
            "updates": updates,
            "env_steps": steps,
            "seeds": done,
            "seeds_planned": list(seeds),
        }
        # training protocol: new runs, else the stored longer runs cut at the same step
        train, source, check = {impl: {} for impl in IMPLS}, {}, []
        for s in seeds:
            stored = {impl: stored_training_return(impl, env_id, steps, s) for impl in IMPLS}
            if s in done:
                for impl in IMPLS:
                    train[impl][s] = per[impl][s][0]
                    if stored[impl] is not None:
                        check.append(
                            float(np.max(np.abs(np.subtract(stored[impl], per[impl][s][0]))))
                        )
                source[s] = "new"
            elif None not in stored.values():
                for impl in IMPLS:
                    train[impl][s] = stored[impl]
                source[s] = "stored bench run, cut"
        ts = sorted(train["ours"])
        for k, protocol in enumerate(("training", "training_last_10_updates")):
            row[protocol] = _paired(
                np.array([train["ours"][s][k] for s in ts]),
                np.array([train["sb3"][s][k] for s in ts]),
            )
            row[protocol].update(
                {
                    "seeds": ts,
                    "source": {str(s): source[s] for s in ts},
                    "stored_vs_new_max_abs_diff": max(check) if check else None,
                }
            )
        row["evaluation"] = _paired(
            np.array([per["ours"][s][1] for s in done]), np.array([per["sb3"][s][1] for s in done])
        )
        row["evaluation"]["seeds"] = done
        row["wall_time_s"] = {impl: [per[impl][s][2] for s in done] for impl in IMPLS}
        rows.append(row)
    return rows


def lockstep_part(mode: str, run_missing: bool = True) -> list[dict]:
    """Swapped halves (one full update) and a few lockstep updates per env, stored under
    data/ppo/lockstep."""
    import sb3_lockstep as L
    import torch

    torch.set_num_threads(1)
    folder = ROOT / "data" / "ppo" / ("lockstep" if mode == "full" else "lockstep_quick")
    rows = []
    for env_id in BUDGETS["full"]:
        n = 6 if mode == "full" else 2
        horizon = 2048 if mode == "full" else 256
        cfg = ppo.PPOConfig(env_id=env_id, total_steps=n * horizon, horizon=horizon)
        path = folder / f"{env_id}_s0.json"
        if not path.exists() and not run_missing:
            continue
        if not path.exists():
            t0 = time.perf_counter()
            swap = {
                "sb3_rollout_our_update": L.sb3_rollout_our_update(cfg, 0),
                "our_rollout_sb3_update": L.our_rollout_sb3_update(cfg, 0),
            }
            steps = L.lockstep(cfg, 0, n)
            steps["ours_episodes"] = [e[0] for e in steps.pop("episodes")]
            save_run(
                path,
                steps,
                config=cfg,
                seed=0,
                scale="book",
                wall_time_s=time.perf_counter() - t0,
                extra={"swap": swap, "sb3_version": metadata.version("stable-baselines3")},
            )
        run = load_run(path)
        rows.append(
            {
                "env_id": env_id,
                "swap": run.meta["swap"],
                "lockstep": {k: v.tolist() for k, v in run.table.items()},
            }
        )
        print(f"  lockstep {env_id}: swapped halves {run.meta['swap']}", flush=True)
        print(
            f"  lockstep {env_id}: mean return per update "
            f"ours {np.round(run.table['ours_mean_return'], 3).tolist()}"
            f" vs SB3 {np.round(run.table['sb3_mean_return'], 3).tolist()}",
            flush=True,
        )
    return rows


def _seeds(text: str) -> tuple[int, ...]:
    if "-" in text:
        lo, hi = text.split("-")
        return tuple(range(int(lo), int(hi) + 1))
    return tuple(int(s) for s in text.split(","))


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--quick", action="store_true", help="2 updates, 2 seeds (minutes): a check of the script"
    )
    ap.add_argument("--seeds", type=_seeds, default=None, help="e.g. 0-9 or 0,3,5")
    ap.add_argument(
        "--budget", nargs="*", default=None, help="ENV=UPDATES, e.g. Pendulum-v1=48 Hopper-v5=50"
    )
    ap.add_argument(
        "--summary-only", action="store_true", help="summarise stored runs, train nothing"
    )
    ap.add_argument("--part", choices=("runs", "lockstep", "all"), default="all")
    args = ap.parse_args(argv)
    mode = "quick" if args.quick else "full"
    budgets = dict(BUDGETS[mode])
    if args.budget:
        budgets = {k: int(v) for k, v in (b.split("=") for b in args.budget)}
    seeds = args.seeds or SEEDS[mode]
    folder = FOLDER[mode]
    out = (
        ROOT
        / "benchmarks"
        / "results"
        / ("ppo_paired_quick.json" if args.quick else "ppo_paired.json")
    )
    lock = None
    if args.part in ("lockstep", "all") and not args.summary_only:
        lock = lockstep_part(mode)
    if args.part in ("runs", "all") and not args.summary_only:
        todo = [
            (impl, env_id, u, s)
            for s in seeds
            for env_id, u in budgets.items()
            for impl in IMPLS
            if not run_path(folder, impl, env_id, u, s).exists()
        ]
        print(f"  paired: {len(todo)} run(s) to do under {folder.relative_to(ROOT)}", flush=True)
        for impl, env_id, u, s in todo:
            wall = run_one(impl, env_id, u, s, run_path(folder, impl, env_id, u, s))
            print(
                f"  done {impl} {env_id} {u} updates seed {s}: {wall:.0f} s  "
                f"({time.strftime('%H:%M:%S')})",
                flush=True,
            )
    if lock is None:  # the stored lockstep runs, without running the missing ones
        lock = lockstep_part(mode, run_missing=False) or None
    summary = {
        "format": "thesis-rl-bench-ppo-paired",
        "mode": mode,
        "versions": {
            **package_versions(),
            "stable-baselines3": metadata.version("stable-baselines3"),
        },
        "eval_episodes": EVAL_EPISODES,
        "rows": summarise(folder, budgets, seeds),
        "lockstep": lock,
    }
    atomic_write_text(out, json.dumps(summary, indent=1))
    print(f"\nPPO vs Stable-Baselines3, paired seeds ({mode}); written to {out.relative_to(ROOT)}")
    for r in summary["rows"]:
        for protocol in ("training", "training_last_10_updates", "evaluation"):
            p = r[protocol]
            if "diff" in p:
                print(
                    f"  {r['env_id']:<12} {r['env_steps']:>7} steps, {protocol:<24} "
                    f"({len(p['seeds'])} seeds): ours "
                    f"{p['ours_mean']:.1f} [{p['ours_ci'][0]:.1f}, {p['ours_ci'][1]:.1f}], "
                    f"SB3 {p['sb3_mean']:.1f} "
                    f"[{p['sb3_ci'][0]:.1f}, {p['sb3_ci'][1]:.1f}]; ours - SB3 = {p['diff']:.1f} "
                    f"[{p['diff_ci'][0]:.1f}, {p['diff_ci'][1]:.1f}] (paired)"
                )
    return summary


if __name__ == "__main__":
    main(sys.argv[1:] if sys.argv[0].endswith("bench_ppo_paired.py") else [])
