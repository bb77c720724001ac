"""The published recipes and the balances that the settings (:mod:`thesis_rl.repro.settings`)
build on: what a configuration takes from a paper other than the thesis, or from our own trials,
with the reason beside each. The settings import them from here; nothing here knows a scale."""

from __future__ import annotations

from typing import Any

BALANCED_VAEGAN: dict[str, Any] = dict(
    pixel_weight=20.0,
    adversarial_weight=30.0,
    instance_noise=0.3,
    margin=0.0,
)
"""What the balanced VAE/GAN adds to §4.3.1's (Table 4.1's) VAE/GAN so that its discriminator
stays in the game and its reconstructions carry no per-pixel noise: a pixel term (as many VAE/GAN
implementations add), the decoder's GAN term of Larsen et al. (2016), and instance noise on the
discriminator's inputs (Sonderby et al. 2017) in place of Larsen et al.'s pausing rule (margin 0:
every network steps every step). Chosen on the 1,000-update trials of ``tools/vaegan_trials.py``
(``data/carracing_models/balance_trials.json``, reading ``pixel20_gan30_noise0.3_nopause``): the
only reading with speckle at most twice the frames' own (1.78) at a pixel error below the VAE's
(0.71 times), its discriminator stepping in every step. Its mean accuracy, 0.96 (real 0.96,
reconstructed 0.93, sampled 0.98), is just above the trial table's bound of 0.95: right most of
the time, not always. With a pixel term 20 times the feature term, its decoder is driven by the
pixels and the adversarial term more than by the discriminator's features."""
DSPRITES_BALANCED_VAEGAN: dict[str, Any] = {**BALANCED_VAEGAN, "instance_noise": 1.0}
"""The balance of :data:`BALANCED_VAEGAN` on dSprites, with heavier instance noise. With
Bernoulli pixels the CarRacing weights leave the discriminator right almost always (accuracy
0.99 / 0.99 / 1.00 on real / reconstructed / sampled images). Chosen on the 500-update trials of
``tools/vaegan_trials.py --dataset dsprites`` (``data/dsprites/balance_trials.json``, reading
``pixel20_gan30_noise1_nopause``): the only reading that meets all four targets of
:mod:`thesis_rl.repro.balance`, at a pixel error 0.99 times the VAE's, its discriminator
stepping every step and right 0.90 / 0.69 / 1.00 of the time (it always tells prior samples
from images)."""
HEALTH_DECISIONS = 12_000
"""PPO decisions of each run of the health check of Fig. 4.9's learner: six updates of Table
4.1's horizon (2,000), enough to read clip fraction and approx-KL from its first updates."""
HEALTH_READINGS: tuple[tuple[str, str, dict[str, Any]], ...] = (
    ("vae", "vae", {}),
    ("vae_calib10", "vae", {"calibration_rollouts": 10}),
    ("vae_lr3e-4", "vae", {"ppo.learning_rate": 3e-4}),
    ("vaegan", "vaegan", {}),
    ("vaegan_calib10", "vaegan", {"calibration_rollouts": 10}),
    ("state", "state", {}),
    ("state_driving", "state", {"state": "driving"}),
    ("blind", "blind", {}),
)
"""The readings of the health check, as (name, arm, what it changes): each arm as the Fig. 4.9
grid ran it (codes standardised over 100 decisions of one random-policy rollout), then one
suspect changed at a time: the codes standardised over 10 rollouts, on 10 tracks (input scale),
and Adam's learning rate at 3e-4 instead of Table 4.1's 1e-3; the state as the probes read it and
as a driver needs it (:mod:`thesis_rl.representation.carracing.driving`); the blind agent."""
BUDGET_DECISIONS = 1_000_000
"""PPO decisions of each run that finds Fig. 4.9's budget: ten times the stored grid's, long
enough to see where the ground-truth arm's learning curve levels off (the thesis gives none)."""
BUDGET_READINGS: tuple[tuple[str, str, dict[str, Any]], ...] = (
    ("state_driving", "state", {"state": "driving"}),
    ("blind", "blind", {}),
    ("state_driving_beta", "state", {"state": "driving", "ppo.policy": "beta"}),
)
"""The runs that find the budget, as (name, arm, what it changes): the driving state under
Table 4.1's PPO, the blind agent it must beat, and the same state under the Beta policy of
public CarRacing PPO implementations."""
LOCATELLO_DSPRITES: dict[str, Any] = dict(
    minibatch_size=64,
    learning_rate=1e-4,
    batchnorm=False,
    bf16=False,
    total_steps=300_000,
    log_every=1000,
)
"""The dSprites training recipe of Locatello et al. (2019, Sec. 5 and their Table 2), under
which the literature's known result (a beta-VAE's MIG above a VAE's, and at least 0.1) is
reported: batches of 64, Adam at a learning rate of 1e-4, 300,000 updates, their encoder and
decoder (ours: the same four 4 x 4 stride-2 convolutions of 32, 32, 64, 64 channels and a
256-unit layer, 10 latents) without batch normalisation, in float32. Only the batch, the rate,
the length, the normalisation and the precision differ from the book's dSprites models."""
MIG_TRACE: dict[str, Any] = dict(every=10_000, samples=10_000, bins=20, seed=2019)
"""How a long dSprites run records its MIG against steps: every ``every`` updates, on the mean
codes of ``samples`` images of factors drawn uniformly by a generator of its own (``seed``, the
same images for every model and every evaluation), 20 equal-width bins per latent as Locatello
et al. (disentanglement_lib's defaults: 10,000 points, 20 bins)."""
SMOKE_TRACE: dict[str, Any] = dict(every=1, samples=64)
"""The smoke scale's MIG trace: every update, on 64 images (seconds, for the tests)."""
PIXEL_WEIGHTED_VAE: dict[str, Any] = dict(beta=1.0 / BALANCED_VAEGAN["pixel_weight"])
"""The control that separates the balanced VAE/GAN's adversary from its weak KL pressure: the
Table 4.1 VAE whose pixel term weighs what the balanced VAE/GAN's does against its KL term
(20 : 1), with no discriminator at all. The VAE's loss is pixel + beta KL, so 20 : 1 is
beta = 1/20; under Adam, which divides each step by the gradient's own scale, multiplying the
whole loss by 20 changes nothing but the effect of Adam's epsilon."""
