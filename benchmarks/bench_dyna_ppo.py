"""Dyna-PPO's cost against PPO's, in the same process (Chapter 3).

1. Per-epoch wall time of Dyna-PPO with the ±1σ gate (N = 128, I = 20, Table 3.2) against PPO on
   Hopper-v5, epochs interleaved (so that machine load hits both alike). Each epoch is broken into
   rollout collection, model fitting, simulation (with the gate) and the policy update.
   Target: Dyna-PPO's epoch <= 1.5 x PPO's.
2. The same for the primary model (``dyna_ci_res``: Δs prediction, normalised, fitted with early
   stopping on a replay of the last 20,480 real transitions; ``settings.PRIMARY_MODEL``), epoch by
   epoch: its cost grows with the replay until the replay is full (epoch 10), so the ratio is
   reported at epoch 10 and at the last epoch. Target: <= 1.5 x, late epochs included.
3. MC-dropout inference: I = 20 passes as one batched (I·B)-row forward against a Python loop of
   I passes, for B = 1 (one simulated chain) and B = 256.

    python benchmarks/bench_dyna_ppo.py [--quick]

Writes ``benchmarks/results/dyna_ppo.json`` and prints it.
"""

from __future__ import annotations

import json
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np
import torch

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from thesis_rl.core.results import atomic_write_text, package_versions  # noqa: E402
from thesis_rl.rl import dyna_ppo, dynamics, ppo  # noqa: E402


def epoch_costs(
    epochs: int, seed: int = 0, cfg: dyna_ppo.DynaPPOConfig | None = None
) -> dict[str, list[float]]:
    """Interleaved epochs of a PPO agent and a Dyna-PPO (+ gate) agent, each with its own env
    (``cfg``: the Dyna-PPO config, default the literal reading's)."""
    cfg = cfg if cfg is not None else dyna_ppo.DynaPPOConfig()
    out = {
        k: []
        for k in (
            "ppo_collect",
            "ppo_update",
            "dyna_collect",
            "dyna_fit",
            "dyna_sim",
            "dyna_update",
        )
    }
    agents = {}
    for name in ("ppo", "dyna"):
        env = ppo.make_env("Hopper-v5")
        obs, _ = env.reset(seed=seed)
        torch.manual_seed(seed)
        agent = ppo.ActorCritic(
            env.observation_space.shape[0], env.action_space.shape[0], cfg.ppo.hidden_size
        )
        opt = ppo.FlatAdam(
            agent.parameters(),
            cfg.ppo.learning_rate,
            cfg.ppo.adam_eps,
            max_grad_norm=cfg.ppo.max_grad_norm,
        )
        hook = dyna_ppo.DynaHook(
            cfg,
            env.observation_space.shape[0],
            env.action_space.shape[0],
            env.action_space.low.astype(np.float64),
            env.action_space.high.astype(np.float64),
            seed,
        )
        agents[name] = (
            env,
            agent,
            opt,
            ppo.Rollout(env, obs),
            torch.Generator().manual_seed(seed),
            hook,
        )
    rng = np.random.default_rng(seed)
    episodes = {"end_step": [], "return": [], "length": []}
    for _ in range(epochs):
        for name, (_env, agent, opt, state, gen, hook) in agents.items():
            t0 = time.perf_counter()
            batch = ppo.collect(state, agent, cfg.ppo.horizon, gen, episodes, 0)
            t1 = time.perf_counter()
            if name == "dyna":
                sim = hook(agent, batch, rng)
                out["dyna_fit"].append(hook.log["t_fit_s"][-1])
                out["dyna_sim"].append(hook.log["t_sim_s"][-1])
                batch = ppo.concat_batches(batch, sim) if sim is not None else batch
            t2 = time.perf_counter()
            ppo.ppo_update(agent, opt, batch, cfg.ppo, gen)
            t3 = time.perf_counter()
            out[f"{name}_collect"].append(t1 - t0)
            out[f"{name}_update"].append(t3 - t2)
    return out


def mc_throughput(batch: int, iterations: int = 20, repeats: int = 200) -> dict[str, float]:
    torch.manual_seed(0)
    vae = dynamics.TransitionVAE(11, 3, 100, 0.5)
    x = torch.randn(batch, 14)
    res = {}
    for mode in ("batched", "loop"):
        t0 = time.perf_counter()
        for _ in range(repeats):
            if mode == "batched":
                vae.mc_predict(x, iterations)
            else:
                with torch.no_grad():
                    z = vae.encode(x)[0]
                    outs = torch.stack([vae.decode(z, vae.masks(batch)) for _ in range(iterations)])
                    outs.mean(0), outs.std(0, unbiased=False)
        res[mode] = repeats * batch / (time.perf_counter() - t0)  # predictions per second
    res["ratio"] = res["batched"] / res["loop"]
    return res


def main() -> None:
    quick = "--quick" in sys.argv
    torch.set_num_threads(1)
    load0 = os.getloadavg()
    costs = epoch_costs(3 if quick else 12)
    from thesis_rl.repro.settings import ARMS

    primary_cfg = dyna_ppo.make_config(env_id="Hopper-v5", **ARMS["dyna_ci_res"])
    n_primary = 4 if quick else 20
    primary = epoch_costs(n_primary, cfg=primary_cfg)
    ppo_s = np.add(primary["ppo_collect"], primary["ppo_update"])
    dyna_s = np.sum(
        [primary[k] for k in ("dyna_collect", "dyna_fit", "dyna_sim", "dyna_update")], 0
    )
    ratio = dyna_s / ppo_s
    at10 = min(10, n_primary) - 1
    # the first epoch fits no model before simulating from scratch; keep it out of the medians
    skip = 1
    med = {k: statistics.median(v[skip:]) for k, v in costs.items()}
    ppo_epoch = med["ppo_collect"] + med["ppo_update"]
    dyna_epoch = med["dyna_collect"] + med["dyna_fit"] + med["dyna_sim"] + med["dyna_update"]
    summary = {
        "format": "thesis-rl-bench-dyna-ppo",
        "mode": "quick" if quick else "full",
        "versions": package_versions(),
        "cpu_count": os.cpu_count(),
        "load_avg_at_start": load0,
        "env_id": "Hopper-v5",
        "epochs": len(costs["ppo_update"]),
        "median_seconds": med,
        "ppo_epoch_s": ppo_epoch,
        "dyna_epoch_s": dyna_epoch,
        "ratio_dyna_over_ppo": dyna_epoch / ppo_epoch,
        "primary": {
            "arm": "dyna_ci_res",
            "epochs": n_primary,
            "ratio_per_epoch": ratio.tolist(),
            "seconds_per_epoch": {k: v for k, v in primary.items()},
            "ratio_at_epoch_10": float(ratio[at10]),
            "ratio_at_last_epoch": float(ratio[-1]),
            "median_ratio_after_epoch_10": float(np.median(ratio[at10:])),
        },
        "mc_dropout": {f"B={b}": mc_throughput(b, repeats=50 if quick else 200) for b in (1, 256)},
        "load_avg_at_end": os.getloadavg(),
    }
    out = ROOT / "benchmarks" / "results" / "dyna_ppo.json"
    atomic_write_text(out, json.dumps(summary, indent=1))
    print(json.dumps(summary, indent=1))


if __name__ == "__main__":
    main()
