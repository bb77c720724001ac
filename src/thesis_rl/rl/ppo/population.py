"""K PPO runs in one process (:class:`Population`): their parameters stacked, one batched policy
forward per environment step and one batched minibatch step, each run equal to its own
:class:`~thesis_rl.rl.ppo.Runner`.

With the thesis's minibatch of 16 (Table 3.2) a PPO update is thousands of tiny steps whose cost
is per-call overhead, not arithmetic; stacking K runs' networks along a leading dimension
(``torch.baddbmm``/``torch.bmm``) makes one call do K runs' work. This is PureJaxRL's idea of
vectorising over seeds (Lu et al. 2022), done on the CPU.

Every run keeps everything of its own: its :class:`Runner` (environment, episode in progress,
torch and NumPy generators, hook, curve), so its policy noise, minibatch order and model
randomness are the draws of its separate run. Only the arithmetic is shared. Each batched
operation computes, for each run, the same floating-point operations in the same order as the
single run's (same GEMM shapes, the same reductions), so on this CPU build a run in a population
gives its separate run's numbers **bit for bit**, whole curves included; the tests check it for
K = 1, for K = 3 on Pendulum and Hopper, for runs with unequal batches, and for a run in
populations of different sizes. A BLAS that rounds a batched product differently would make the
runs equal only to float32 rounding; the run file records which runner produced each run
(``runner``: ``{"mode": "population", "size": K}``). MKL does, on an AVX-512 CPU, unless it runs
in its reproducible mode (``MKL_CBWR``, :func:`thesis_rl.core.seeding.reproducible_blas`, set
when this package is imported): there its bits depend on the operands' memory alignment, which
differs between a run's own buffer and its row of the population's stack.

Runs whose batches differ in size (Dyna-PPO's simulated transitions) are masked, not truncated:
at each minibatch index the runs whose minibatch has the same size step together, and a run
whose batch has run out takes no step, so its parameters, Adam moments and step count do not
move (:class:`~thesis_rl.core.optim.StackedAdam`).

A hook with ``steps`` (Dyna-PPO's :class:`~thesis_rl.rl.dyna_ppo.DynaHook`) yields the requests
it needs served; a population serves its runs' requests together
(:func:`~thesis_rl.rl.ppo.serve_together`), so their model fits are one batched loop
(:mod:`thesis_rl.rl.model_population`).
"""

from __future__ import annotations

import math
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch

from thesis_rl.core.optim import StackedAdam
from thesis_rl.core.stacked import linear, matmul, standardise, sum_dim, views
from thesis_rl.rl.ppo.core import (
    LOG_SQRT_2PI,
    Batch,
    PPOConfig,
    label_batch,
    update_diagnostics,
    update_rows,
)
from thesis_rl.rl.ppo.runner import (
    ExtraTransitions,
    PPOResult,
    Runner,
    save_result,
    serve_together,
)

_LAYERS = (0, 2, 4)  # the Linear layers of an mlp (Tanh between them)


# ============================================================================ stacked networks
def _mlp_forward(p: dict, net: str, x: torch.Tensor):
    """:func:`~thesis_rl.rl.ppo.mlp_forward` for K stacked nets: x (K, B, in)."""
    w = [p[f"{net}.{i}.weight"] for i in _LAYERS]
    b = [p[f"{net}.{i}.bias"] for i in _LAYERS]
    h1 = torch.tanh(linear(x, w[0], b[0]))  # (K, B, H)
    h2 = torch.tanh(linear(h1, w[1], b[1]))
    return linear(h2, w[2], b[2]), (h1, h2)  # (K, B, n_out)


def _mlp_backward(p: dict, g: dict, net: str, x, hidden, d_out) -> None:
    """:func:`~thesis_rl.rl.ppo.mlp_backward` for K stacked nets; writes their gradients."""
    w = [p[f"{net}.{i}.weight"] for i in _LAYERS]
    h1, h2 = hidden
    d2 = matmul(d_out, w[2]).mul_(1 - h2.square())
    d1 = matmul(d2, w[1]).mul_(1 - h1.square())
    for i, d, h_in in ((4, d_out, h2), (2, d2, h1), (0, d1, x)):
        g[f"{net}.{i}.weight"].copy_(matmul(d, h_in, transpose_a=True))
        g[f"{net}.{i}.bias"].copy_(sum_dim(d, 0))


@torch.no_grad()
def stacked_step(p: dict, g: dict, obs, actions, old_log_probs, advantages, returns, cfg) -> None:
    """The gradient of :func:`~thesis_rl.rl.ppo.ppo_step` for K stacked runs, written to
    ``g``; the tensors are (K, B, ...) with one minibatch per run (the caller takes the step)."""
    adv = advantages
    if cfg.normalize_advantages and adv.shape[1] > 1:
        adv = standardise(adv)
    mean, actor_hidden = _mlp_forward(p, "actor", obs)  # (K, B, d_a)
    value, critic_hidden = _mlp_forward(p, "critic", obs)  # (K, B, 1)
    log_std = p["log_std"].unsqueeze(1)  # (K, 1, d_a)
    inv_std = torch.exp(-log_std)
    z = (actions - mean) * inv_std
    log_probs = -sum_dim(0.5 * z.square() + log_std + LOG_SQRT_2PI, -1)  # (K, B)
    ratio = torch.exp(log_probs - old_log_probs)
    unclipped = ratio * adv <= ratio.clamp(1 - cfg.clip_eps, 1 + cfg.clip_eps) * adv
    n = obs.shape[1]
    d_log_prob = (adv * ratio * unclipped).mul_(-1.0 / n)  # (K, B)
    g["log_std"].copy_(sum_dim(d_log_prob[..., None] * (z.square() - 1), 0))
    g["log_std"].sub_(cfg.entropy_coef)
    _mlp_backward(p, g, "actor", obs, actor_hidden, d_log_prob[..., None] * z * inv_std)
    _mlp_backward(
        p,
        g,
        "critic",
        obs,
        critic_hidden,
        (value - returns[..., None]).mul_(2 * cfg.value_coef / n),
    )


# ============================================================================ the population
class Population:
    """K PPO runs of one config, one :class:`Runner` each, stepped together.

    ``seeds``: one per run; ``hooks``: one ``extra_transitions`` hook per run (or None), as
    :class:`Runner` takes. Each runner works on its own as well (checkpoints are per run, in
    :class:`Runner`'s format, so a run can move between a population and a separate process).
    """

    def __init__(
        self,
        cfg: PPOConfig,
        seeds: Sequence[int],
        *,
        env_fn: Callable[[], object] | None = None,
        hooks: Sequence[ExtraTransitions | None] | None = None,
    ):
        if cfg.policy != "gaussian":
            raise ValueError(
                f"a population runs the Gaussian policy only, got policy={cfg.policy!r}; run "
                "each seed on its own (thesis_rl.rl.ppo.train)"
            )
        seeds = [int(s) for s in seeds]
        if not seeds or len(set(seeds)) != len(seeds):
            raise ValueError(f"a population needs distinct seeds, got {seeds}")
        hooks = [None] * len(seeds) if hooks is None else list(hooks)
        if len(hooks) != len(seeds):
            raise ValueError(f"{len(hooks)} hooks for {len(seeds)} seeds")
        self.cfg = cfg
        self.runners = [
            Runner(cfg, s, env_fn=env_fn, extra_transitions=h) for s, h in zip(seeds, hooks)
        ]
        self.opt = StackedAdam([r.opt for r in self.runners])
        self.shapes = {n: q.shape for n, q in self.runners[0].agent.named_parameters()}
        self.params = views(self.opt.flat, self.shapes)
        self.grads = views(self.opt.grad, self.shapes)

    @property
    def done(self) -> bool:
        return all(r.done for r in self.runners)

    def active(self) -> list[int]:
        """The runs not finished yet (a resumed run may be ahead of the others)."""
        return [i for i, r in enumerate(self.runners) if not r.done]

    def step(self) -> list[dict[str, Any]]:
        """One horizon and one update for every active run; returns their curve rows."""
        rows = self.active()
        if len(rows) == 1:  # one run left: its own runner's steps
            r = self.runners[rows[0]]
            return [r.update(r.collect())]
        batches = self.collect(rows)
        hooked = [i for i, _ in enumerate(rows) if self.runners[rows[i]].extra_transitions]
        extras = serve_together(
            [self.runners[rows[j]].extra_steps(batches[j]) for j in hooked]
        )  # the hooks' requests (Dyna-PPO's model fits) served for all runs at once
        answers = dict(zip(hooked, extras))
        batches = [
            self.runners[i].join(b, answers.get(j)) for j, (i, b) in enumerate(zip(rows, batches))
        ]
        stats = self.update(rows, batches)
        return [self.runners[i].record(b, s) for i, b, s in zip(rows, batches, stats)]

    # ---------------------------------------------------------------- collect
    @torch.no_grad()
    def collect(self, rows: list[int]) -> list[Batch]:
        """:func:`~thesis_rl.rl.ppo.collect` for the runs ``rows`` in lockstep: each
        run's noise comes from its own generator, one batched forward gives every run's mean."""
        runners = [self.runners[i] for i in rows]
        horizon = self.cfg.horizon
        env0 = runners[0].rollout.env
        d_s, d_a = env0.observation_space.shape[0], env0.action_space.shape[0]
        k = len(rows)
        obs = np.empty((k, horizon, d_s), np.float32)
        next_obs = np.empty((k, horizon, d_s), np.float32)
        actions = np.empty((k, horizon, d_a), np.float32)
        rewards = np.empty((k, horizon), np.float32)
        terminated, ends = np.zeros((k, horizon), bool), np.zeros((k, horizon), bool)
        noise = []
        for r in runners:
            r.begin_collect()
            noise.append(torch.randn((horizon, d_a), generator=r.gen) * r.agent.log_std.exp())
        noise = torch.stack(noise).numpy()  # (K, T, d_a)
        actor = {n: q[rows] if k < len(self.runners) else q for n, q in self.params.items()}
        for t in range(horizon):
            for j, r in enumerate(runners):
                obs[j, t] = r.rollout.obs
            mean = _mlp_forward(actor, "actor", torch.from_numpy(obs[:, t : t + 1]))[0]
            actions[:, t] = mean[:, 0].numpy() + noise[:, t]
            for j, r in enumerate(runners):
                rewards[j, t], next_obs[j, t], terminated[j, t], ends[j, t] = r.rollout.step(
                    actions[j, t], r.episodes, r.steps + t + 1
                )
        ends[:, -1] = True
        out = []
        for j, r in enumerate(runners):
            r.steps += horizon
            out.append(
                label_batch(
                    r.agent, obs[j], actions[j], rewards[j], next_obs[j], terminated[j], ends[j]
                )
            )
        return out

    # ---------------------------------------------------------------- update
    def update(self, rows: list[int], batches: list[Batch]) -> list[dict[str, float]]:
        """:func:`~thesis_rl.rl.ppo.ppo_update` for the runs ``rows`` on their batches."""
        cfg, mb = self.cfg, self.cfg.minibatch_size
        runners = [self.runners[i] for i in rows]
        prepared = [update_rows(b, cfg) for b in batches]
        sizes = [len(b) for b in batches]
        d_s, d_a = batches[0].obs.shape[1], batches[0].actions.shape[1]
        steps = max(math.ceil(n / mb) for n in sizes)
        for _ in range(cfg.update_epochs):
            shuffled = [
                d[torch.randperm(n, generator=r.gen)]
                for (d, _), n, r in zip(prepared, sizes, runners)
            ]
            stacked = torch.stack(shuffled) if len(set(sizes)) == 1 else None
            for j in range(steps):
                lo = j * mb
                groups: dict[int, list[int]] = {}
                for q, n in enumerate(sizes):
                    if n > lo:
                        groups.setdefault(min(mb, n - lo), []).append(q)
                for size, qs in groups.items():
                    if stacked is not None and len(qs) == len(sizes):
                        part = stacked[:, lo : lo + size]
                    else:
                        part = torch.stack([shuffled[q][lo : lo + size] for q in qs])
                    self._step([rows[q] for q in qs], part, d_s, d_a)
        return [
            update_diagnostics(r.agent, b, ret, cfg)
            for r, b, (_, ret) in zip(runners, batches, prepared)
        ]

    def _step(self, rows: list[int], part: torch.Tensor, d_s: int, d_a: int) -> None:
        """One minibatch step of the runs ``rows``; ``part`` (K', B, d_s + d_a + 3)."""
        args = (part[..., :d_s], part[..., d_s : d_s + d_a], part[..., -3], part[..., -2])
        if rows == list(range(len(self.runners))):
            stacked_step(self.params, self.grads, *args, part[..., -1], self.cfg)
            self.opt.step()
            return
        flat, grad = self.opt.flat[rows], torch.empty(len(rows), self.opt.flat.shape[1])
        stacked_step(
            views(flat, self.shapes), views(grad, self.shapes), *args, part[..., -1], self.cfg
        )
        self.opt.step(rows, flat, grad)

    def close(self) -> None:
        for r in self.runners:
            r.close()


def train_population(
    cfg: PPOConfig,
    seeds: Sequence[int],
    *,
    hooks: Sequence[ExtraTransitions | None] | None = None,
    run_paths: Sequence[str | Path] | None = None,
    checkpoint_paths: Sequence[str | Path] | None = None,
    progress: bool | None = None,
    scale: str | None = None,
    env_fn: Callable[[], object] | None = None,
    commands: Sequence[str | None] | None = None,
) -> list[PPOResult]:
    """:func:`~thesis_rl.rl.ppo.train` for K seeds in one :class:`Population`.

    One run file and one checkpoint per seed, in the formats :func:`train` writes (a run's
    checkpoint resumes it here or in a separate process, exactly). Every seed checkpoints
    every ``cfg.checkpoint_every`` updates and after its last. ``commands``: the command line
    each run file records (default: this process's).
    """
    from tqdm import tqdm

    from thesis_rl.core.results import load_checkpoint, save_checkpoint
    from thesis_rl.core.scale import get_scale

    scale = get_scale(scale)
    k = len(seeds)
    for name, paths in (("run_paths", run_paths), ("checkpoint_paths", checkpoint_paths)):
        if paths is not None and len(paths) != k:
            raise ValueError(f"{name} has {len(paths)} paths for {k} seeds")
    pop = Population(cfg, seeds, env_fn=env_fn, hooks=hooks)
    for r, path in zip(pop.runners, checkpoint_paths or []):
        ckpt = load_checkpoint(path)
        if ckpt is not None:
            r.load_state_dict(ckpt, source=path)
    show = progress if progress is not None else (sys.stderr.isatty() and scale != "smoke")
    total = sum(r.n_updates for r in pop.runners) * cfg.horizon
    done = sum(r.steps for r in pop.runners)
    bar = tqdm(total=total, initial=done, disable=not show, unit="step", desc=f"{cfg.env_id} ×{k}")
    while not pop.done:
        rows = pop.active()
        out = pop.step()
        bar.update(cfg.horizon * len(rows))
        finished = [row["mean_return"] for row in out if np.isfinite(row["mean_return"])]
        if finished:
            bar.set_postfix(ret=f"{np.mean(finished):.1f}")
        for i in rows:
            r = pop.runners[i]
            if checkpoint_paths and (
                r.updates % cfg.checkpoint_every == 0 or r.updates == r.n_updates
            ):
                save_checkpoint(checkpoint_paths[i], r.state_dict())
    bar.close()
    pop.close()
    results = [r.result() for r in pop.runners]
    cmds = list(commands) if commands is not None else [None] * k
    for res, path, cmd in zip(results, run_paths or [], cmds):
        save_result(path, res, scale, runner={"mode": "population", "size": k}, command=cmd)
    return results
