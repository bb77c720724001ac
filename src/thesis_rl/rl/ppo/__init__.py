"""Proximal Policy Optimization for continuous control (thesis §2.1.7, §3.3.1, Table 3.2).

PPO (Schulman et al. 2017) is the model-free learner of Chapter 3 (Dyna-PPO) and
Chapter 4 (PPO on latent codes). It is an actor-critic policy-gradient method
(§2.1.6) that maximises the clipped surrogate objective of Eq. 2.12,

    L^CLIP(θ) = Ê[ min(r_t(θ) Â_t, clip(r_t(θ), 1-ε, 1+ε) Â_t) ],
    r_t(θ) = π_θ(a_t|s_t) / π_θold(a_t|s_t),

with advantages Â_t from generalised advantage estimation, GAE(λ)
(Schulman et al. 2016), a squared-error value loss and an optional entropy bonus,
optimised by Adam over minibatches of one horizon of experience.

The policy (§3.3.1): "μ_p, σ_p = P_θ(s) ... a ~ N(μ_p, σ_p²)". Here μ_p is the
output of a tanh MLP of the state and σ_p = exp(log σ) is a *learned,
state-independent* parameter vector (one per action dimension), which is part of
θ. The thesis's notation allows either reading; we take the state-independent one
because it is what the original PPO paper uses for MuJoCo (Schulman et al. 2017,
§6.1), on whose values Table 3.2 says its own are based, and because the peer
implementation we check against (Stable-Baselines3) does the same by default.
``PPOConfig.policy = "beta"`` is another reading, for Chapter 4: a Beta(α(s), β(s)) per action
dimension on [0, 1], mapped onto the action bounds, as public CarRacing PPO implementations
use (its step takes the gradient of :func:`ppo_loss` by autograd).

The seam for Chapter 3 (Dyna-PPO): one update consumes a :class:`Batch`, a flat
list of transitions made of trajectory *segments*. Each row says whether its
next state is terminal (``terminated``: no bootstrap) and whether it is the last
row of its segment (``ends``: a termination, a time-limit truncation, or the cut
at the end of a horizon, where GAE bootstraps from ``next_values``). Simulated
transitions from a model are just more segments, concatenated with
:func:`concat_batches`; they carry their own log-probabilities and values
(:func:`label_batch` computes them with the current policy) and a ``simulated``
flag. :func:`train` takes an ``extra_transitions`` hook that returns such a batch
after every real rollout.

Step by step. :class:`Runner` is one run: :meth:`Runner.collect` gathers one horizon of
real experience into a :class:`Batch` (continuing the episode held by its :class:`Rollout`),
:meth:`Runner.update` does one PPO update on it (plus the hook's simulated transitions);
:func:`train` is a loop over the two with a progress bar, checkpoints and a run file.

Exact resume. A checkpoint (:meth:`Runner.state_dict`) holds everything the next update
depends on, so a run killed and resumed gives the numbers of the uninterrupted run, bit for
bit on CPU (all but wall-clock times). Where each part comes from:

- the actor-critic's weights and the :class:`~thesis_rl.core.optim.FlatAdam` moments and step count;
- every RNG: the torch ``Generator`` of the policy noise and minibatch order, the NumPy
  ``Generator`` passed to the hook, and the global torch, NumPy and Python RNGs;
- the curve and episodes so far, the update and step counters, and the hook's own state
  (``state_dict()``, e.g. Dyna-PPO's models and logs);
- the environment. MuJoCo, Pendulum and Box2D (CarRacing) environments cannot be pickled,
  but they are deterministic given their reset and actions. So the :class:`Rollout` records,
  for the episode in progress, how it was reset (the seed of the first episode, or the
  bit-generator state of ``env.unwrapped.np_random`` just before each later, seedless,
  reset) and the clipped actions stepped since. On resume a fresh environment is reset the
  same way and the actions are replayed; the replayed observation must equal the
  checkpointed one (``np.array_equal``) and the episode's return and length must match, or
  resuming stops with an error (:meth:`Rollout.restore`) instead of silently continuing
  another run. The current observation is thus the replayed one, not a stored copy.

A checkpoint is written between updates; :func:`train` records the updates at which a run
was resumed in its run file (``resumed_at``, with ``exact_resume``).

K seeds in one process. :class:`Population` steps K runners together with their networks
stacked (one batched policy forward per environment step, one batched minibatch step);
:func:`train_population` is its :func:`train`. Each run gives its separate run's numbers bit
for bit on this CPU build (module ``thesis_rl.rl.ppo.population``).

Per-step overhead. With minibatch 16 (Table 3.2), one horizon of 2048 steps and
10 epochs is 1280 tiny gradient steps; their cost is the number of tensor
operations, not arithmetic. We keep that count low: one gather per epoch (then
minibatches are views), the Gaussian log-density written out instead of a
``torch.distributions`` object, all parameters and gradients in one flat buffer
so that zeroing, gradient clipping and Adam are a handful of operations rather
than a loop over 13 tensors (:class:`~thesis_rl.core.optim.FlatAdam`), rollout values and
log-probabilities computed in one batched pass after the rollout, and no
per-minibatch ``.item()`` logging.

References: Schulman et al. 2015 (TRPO), 2016 (GAE), 2017 (PPO);
Raffin et al. 2021 (Stable-Baselines3); Huang et al. 2022 (the 37 PPO details).
"""

from thesis_rl.core.optim import FlatAdam as FlatAdam  # PPO's optimiser, documented in core
from thesis_rl.rl.ppo.core import (
    ActorCritic,
    Batch,
    PPOConfig,
    beta_log_prob,
    beta_parameters,
    check_env,
    clip_objective,
    concat_batches,
    gae,
    gaussian_entropy,
    gaussian_log_prob,
    label_batch,
    make_env,
    mlp,
    mlp_backward,
    mlp_forward,
    ppo_loss,
    ppo_step,
    ppo_update,
)
from thesis_rl.rl.ppo.population import Population, train_population
from thesis_rl.rl.ppo.rollout import (
    Rollout,
    collect,
)
from thesis_rl.rl.ppo.runner import (
    CHECKPOINT_FORMAT,
    CURVE_COLUMNS,
    ExtraTransitions,
    PPOResult,
    Runner,
    final_return,
    hook_steps,
    random_policy_returns,
    random_policy_states,
    returns_per_window,
    serve_alone,
    serve_together,
    train,
)

__all__ = [
    "ActorCritic",
    "Batch",
    "CHECKPOINT_FORMAT",
    "CURVE_COLUMNS",
    "ExtraTransitions",
    "PPOConfig",
    "PPOResult",
    "Population",
    "Rollout",
    "Runner",
    "beta_log_prob",
    "beta_parameters",
    "check_env",
    "clip_objective",
    "collect",
    "concat_batches",
    "final_return",
    "gae",
    "gaussian_entropy",
    "gaussian_log_prob",
    "hook_steps",
    "label_batch",
    "make_env",
    "mlp",
    "mlp_backward",
    "mlp_forward",
    "ppo_loss",
    "ppo_step",
    "ppo_update",
    "random_policy_returns",
    "random_policy_states",
    "returns_per_window",
    "serve_alone",
    "serve_together",
    "train",
    "train_population",
]
