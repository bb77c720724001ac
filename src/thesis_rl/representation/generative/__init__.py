"""VAE, beta-VAE and VAE/GAN for 64x64 images (thesis Sections 2.4.1, 4.2.1, Algorithm 2,
Eq. 4.1-4.4).

- **VAE** (Kingma & Welling 2013) with the beta weight of **beta-VAE**
  (Higgins et al. 2017a, Eq. 4.4): loss = reconstruction + beta * KL(q(z|x) || N(0, I));
  beta = 1 is the plain VAE.
- **VAE/GAN** (Larsen et al. 2016) as Section 4.2.1 describes it: the encoder
  gives mu, sigma and z by reparameterisation; the generator is the decoder;
  a discriminator classifies real / reconstructed / generated images (Eq. 4.2);
  the reconstruction is compared through an intermediate discriminator layer
  (Algorithm 2 line 7) and the generator is also trained by feature matching
  between real data and samples from N(0, I) (Eq. 4.1, Salimans et al. 2016).

Networks are conv + batch-norm + ReLU blocks (Figure 4.8: kernel 4, stride 2,
padding 1, four blocks 64 -> 4 px). Figure 4.8's channel widths are only in
the figure image, not in the text we have, so we use the widths of the
beta-VAE dSprites encoder (Higgins et al. 2017a; Burgess et al. 2018):
32, 32, 64, 64, then a 256-unit dense layer. Inputs are (N, C, 64, 64) in
[0, 1] with C = 1 (binary dSprites, Bernoulli likelihood) or C = 3 (RGB, e.g.
CarRacing, for the later half of Chapter 4), and the latent size is configurable.
"""

from thesis_rl.representation.generative.model import (
    IMAGE_SIZE,
    MODELS,
    OLD_FIELD_NAMES,
    WIDTHS,
    Decoder,
    Discriminator,
    Encoder,
    GenerativeConfig,
    Model,
    balance,
    build,
    check_images,
    collapse_check,
    collapse_stats,
    current_field_names,
    decode,
    discriminator_loss,
    encode,
    feature_matching_loss,
    kl_divergence,
    reconstruction_loss,
    reparameterise,
    vae_step,
    vaegan_step,
)
from thesis_rl.representation.generative.training import (
    TrainResult,
    data_fingerprint,
    heldout_scores,
    load_trained,
    plateau,
    save_trained,
    train,
    update_shares,
)

__all__ = [
    "Decoder",
    "Discriminator",
    "Encoder",
    "GenerativeConfig",
    "IMAGE_SIZE",
    "MODELS",
    "Model",
    "OLD_FIELD_NAMES",
    "TrainResult",
    "WIDTHS",
    "balance",
    "build",
    "check_images",
    "collapse_check",
    "collapse_stats",
    "current_field_names",
    "data_fingerprint",
    "decode",
    "discriminator_loss",
    "encode",
    "feature_matching_loss",
    "heldout_scores",
    "kl_divergence",
    "load_trained",
    "plateau",
    "reconstruction_loss",
    "reparameterise",
    "save_trained",
    "train",
    "update_shares",
    "vae_step",
    "vaegan_step",
]
