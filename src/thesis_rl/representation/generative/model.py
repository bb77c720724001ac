"""The models of §4.2 (VAE, beta-VAE, VAE/GAN): config, networks, losses (Eq. 4.1-4.4), one
training step each (Algorithm 2), and encoding, decoding and the collapse check. The package
docstring (:mod:`thesis_rl.representation.generative`) tells the whole story."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, fields
from typing import Any, Literal

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from thesis_rl.core.optim import gradient_share
from thesis_rl.core.validation import check_field_types

MODELS = ("vae", "vaegan")
IMAGE_SIZE = 64


@dataclass(frozen=True)
class GenerativeConfig:
    """Hyperparameters; defaults are Table 4.1 where it gives them."""

    model: Literal["vae", "vaegan"] = "vae"
    """'vae' (beta-VAE, Eq. 4.4) or 'vaegan' (VAE/GAN, Algorithm 2)"""
    latent_dim: int = 10
    """latent size; Table 4.1 uses 16 for CarRacing, we use 10 for dSprites as Higgins et al.
    (2017a)"""
    channels: int = 1
    """image channels: 1 for binary dSprites, 3 for RGB"""
    beta: float = 1.0
    """KL weight of Eq. 4.4 (beta = 1: plain VAE)"""
    learning_rate: float = 1e-4
    """Adam learning rate of all networks (Table 4.1)"""
    minibatch_size: int = 100
    """minibatch size (Table 4.1)"""
    total_steps: int = 30_000
    """parameter updates (the thesis gives epochs for CarRacing only; 30k x 100 images ~ 4 passes
    over dSprites)"""
    likelihood: Literal["bernoulli", "gaussian"] = "bernoulli"
    """reconstruction term: Bernoulli (binary images) or Gaussian / squared error (RGB)"""
    feature_weight: float = 1.0
    """VAE/GAN: gamma of Larsen et al. (2016, Sec. 2.2), weight of the feature reconstruction
    against the GAN term in the decoder loss (the thesis gives none)"""
    pixel_weight: float = 0.0
    """VAE/GAN: weight of an extra pixel reconstruction term (0 = as Larsen et al. and the
    thesis)"""
    feature_layer: int = 3
    """VAE/GAN: the discriminator block whose output is f (Algorithm 2 line 7, Eq. 4.1); block 3
    is 8 x 8 x 64, an intermediate layer as in Larsen et al. (the thesis does not name the
    layer)"""
    real_weight: float = 0.5
    """VAE/GAN: weight of the real images in Eq. 4.2 against the two fake batches (Larsen et al.'s
    code: 0.5)"""
    equilibrium: float = 0.68
    """VAE/GAN: target discriminator cross-entropy for the balance rule (Larsen et al.'s code:
    0.68)"""
    margin: float = 0.4
    """VAE/GAN: skip the discriminator's update when a cross-entropy is below equilibrium - margin
    and the decoder's when one is above equilibrium + margin (Larsen et al.'s code: 0.4; 0
    disables the rule)"""
    adversarial_weight: float = 0.0
    """VAE/GAN: weight of the non-saturating GAN term -log D(x~) on the reconstructions and the
    prior samples in the decoder's loss (Larsen et al. 2016, Sec. 2.2, whose decoder also fights
    the discriminator; 0 = the thesis's Algorithm 2, where the generator sees feature matching
    only, line 11)"""
    instance_noise: float = 0.0
    """VAE/GAN: standard deviation of the Gaussian noise added to every image the discriminator
    sees, real or fake (instance noise, Sonderby et al. 2017), which keeps a discriminator from
    separating real and fake images by pixel-level detail alone; 0 = none, as the thesis"""
    channels_last: bool = True
    """store activations channels-last (NHWC): faster convolutions on the CPU, the same numbers up
    to rounding"""
    bf16: bool = True
    """run the networks' forward and backward passes in bfloat16 on the CPU (torch.autocast; about
    2x faster where the CPU has bfloat16 units); weights, optimiser and losses stay float32"""
    batchnorm: bool = True
    """batch normalisation after the encoder's and the decoder's hidden convolutions and the
    discriminator's (the thesis's networks, as DCGAN); False drops it everywhere, as the networks
    of Locatello et al. (2019), whose dSprites recipe the known-result check follows"""
    log_every: int = 50
    """steps between history entries"""

    def __post_init__(self) -> None:
        check_field_types(self)  # first: a wrong type is a ValueError naming the field
        if self.model not in MODELS:
            raise ValueError(f"model must be one of {MODELS}, got {self.model!r}")
        if self.latent_dim < 1:
            raise ValueError(f"latent_dim must be >= 1, got {self.latent_dim}")
        if self.channels not in (1, 3):
            raise ValueError(f"channels must be 1 (binary) or 3 (RGB), got {self.channels}")
        for name, ok, need in (
            ("beta", self.beta >= 0, ">= 0"),
            ("learning_rate", self.learning_rate > 0, "> 0"),
            ("minibatch_size", self.minibatch_size >= 1, ">= 1"),
            ("total_steps", self.total_steps >= 0, ">= 0"),
            ("log_every", self.log_every >= 1, ">= 1"),
            ("feature_weight", self.feature_weight >= 0, ">= 0"),
            ("pixel_weight", self.pixel_weight >= 0, ">= 0"),
            ("adversarial_weight", self.adversarial_weight >= 0, ">= 0"),
            ("instance_noise", self.instance_noise >= 0, ">= 0"),
        ):
            if not ok:
                raise ValueError(f"{name} must be {need}, got {getattr(self, name)!r}")
        if not 1 <= self.feature_layer <= 4:
            raise ValueError(
                f"feature_layer must be a discriminator block 1..4, got {self.feature_layer}"
            )
        for name, ok, need in (
            ("real_weight", 0 < self.real_weight < 1, "in (0, 1)"),
            ("margin", self.margin >= 0, ">= 0"),
        ):
            if not ok:
                raise ValueError(f"{name} must be {need}, got {getattr(self, name)!r}")
        if self.likelihood not in ("bernoulli", "gaussian"):
            raise ValueError(
                f"likelihood must be 'bernoulli' or 'gaussian', got {self.likelihood!r}"
            )

    @classmethod
    def from_dict(cls, saved: Mapping[str, Any]) -> GenerativeConfig:
        """The config saved as ``saved`` (``dataclasses.asdict`` of one, as in a model's ``.pt``,
        its run file's ``meta["config"]`` or a training checkpoint), old field names read through
        ``OLD_FIELD_NAMES``. A field left out takes its default; an unknown field is a
        ``ValueError`` naming it."""
        return cls(**current_field_names(saved))


OLD_FIELD_NAMES: dict[str, str] = {
    "lr": "learning_rate",
    "batch_size": "minibatch_size",
    "steps": "total_steps",
}
"""old name -> new name of the :class:`GenerativeConfig` fields renamed to PPOConfig's vocabulary.
The models stored before the rename (``data/dsprites/``, ``data/carracing_models/``) and any
training checkpoint of that time carry the old names in their saved config; every reader goes
through :func:`current_field_names`."""


def current_field_names(saved: Mapping[str, Any]) -> dict[str, Any]:
    """``saved`` (a saved :class:`GenerativeConfig` as a dict) with its old field names replaced
    by the new ones (``OLD_FIELD_NAMES``). A name that is no field, old or new, or a field
    given under both names, is a ``ValueError`` naming it."""
    known = {f.name for f in fields(GenerativeConfig)}
    out: dict[str, Any] = {}
    for key, value in saved.items():
        name = OLD_FIELD_NAMES.get(key, key)
        if name not in known:
            renamed = ", ".join(f"{old} -> {new}" for old, new in OLD_FIELD_NAMES.items())
            raise ValueError(
                f"GenerativeConfig has no field {key!r} (fields: {', '.join(sorted(known))}; "
                f"old names read as new: {renamed})"
            )
        if name in out:
            raise ValueError(f"GenerativeConfig field {name!r} is given twice (as {key!r} too)")
        out[name] = value
    return out


# ----------------------------------------------------------------------------- networks
WIDTHS = (32, 32, 64, 64)


def check_images(x: torch.Tensor, channels: int) -> None:
    if x.ndim != 4 or tuple(x.shape[1:]) != (channels, IMAGE_SIZE, IMAGE_SIZE):
        raise ValueError(f"images must have shape (N, {channels}, 64, 64), got {tuple(x.shape)}")


def _down(c_in: int, c_out: int, norm: bool = True) -> nn.Sequential:
    layers: list[nn.Module] = [nn.Conv2d(c_in, c_out, 4, 2, 1)]
    if norm:
        layers.append(nn.BatchNorm2d(c_out))
    return nn.Sequential(*layers, nn.ReLU())


class Encoder(nn.Module):
    """q(z|x): image (N, C, 64, 64) -> mu, log sigma^2 (N, d)."""

    def __init__(self, latent_dim: int, channels: int = 1, batchnorm: bool = True):
        super().__init__()
        self.channels = channels
        w = (channels,) + WIDTHS
        self.conv = nn.Sequential(
            *[_down(w[i], w[i + 1], norm=batchnorm) for i in range(4)]
        )  # (N, 64, 4, 4)
        self.head = nn.Sequential(
            nn.Flatten(), nn.Linear(64 * 16, 256), nn.ReLU(), nn.Linear(256, 2 * latent_dim)
        )

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        check_images(x, self.channels)
        mu, logvar = self.head(self.conv(x)).chunk(2, dim=1)  # (N, d) each
        return mu, logvar


class Decoder(nn.Module):
    """p(x|z), the VAE/GAN generator: z (N, d) -> image logits (N, C, 64, 64)."""

    def __init__(self, latent_dim: int, channels: int = 1, batchnorm: bool = True):
        super().__init__()
        self.latent_dim = latent_dim
        self.fc = nn.Sequential(
            nn.Linear(latent_dim, 256), nn.ReLU(), nn.Linear(256, 64 * 16), nn.ReLU()
        )
        w = WIDTHS[::-1] + (channels,)  # 64, 64, 32, 32, C
        blocks: list[nn.Module] = []
        for i in range(4):
            blocks.append(nn.ConvTranspose2d(w[i], w[i + 1], 4, 2, 1))
            if i < 3:
                blocks += [nn.BatchNorm2d(w[i + 1])] if batchnorm else []
                blocks.append(nn.ReLU())
        self.deconv = nn.Sequential(*blocks)

    def forward(self, z: torch.Tensor) -> torch.Tensor:
        if z.ndim != 2 or z.shape[1] != self.latent_dim:
            raise ValueError(
                f"latent codes must have shape (N, {self.latent_dim}), got {tuple(z.shape)}"
            )
        return self.deconv(self.fc(z).view(-1, 64, 4, 4))  # (N, C, 64, 64) logits


class Discriminator(nn.Module):
    """D(x): image -> (real logit (N,), intermediate features f(x) (N, F)) for Eq. 4.1 / 4.2.

    f is the output of conv block ``feature_layer`` (1..4: 32 x 32 x 32, 16 x 16 x 32, 8 x 8 x 64,
    4 x 4 x 64)."""

    def __init__(self, channels: int = 1, feature_layer: int = 4, batchnorm: bool = True):
        super().__init__()
        self.channels, self.feature_layer = channels, feature_layer
        w = (channels,) + WIDTHS
        self.conv = nn.Sequential(
            *[_down(w[i], w[i + 1], norm=batchnorm and i > 0) for i in range(4)]
        )  # DCGAN: no BN first
        self.head = nn.Sequential(nn.Linear(64 * 16, 256), nn.ReLU(), nn.Linear(256, 1))

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        check_images(x, self.channels)
        h, f = x, None
        for i, block in enumerate(self.conv, start=1):
            h = block(h)
            if i == self.feature_layer:
                f = h.flatten(1)  # (N, F): the layer f of Eq. 4.1 and Algorithm 2 line 7
        return self.head(h.flatten(1)).squeeze(1), f


# ----------------------------------------------------------------------------- losses (pure)
def reparameterise(mu: torch.Tensor, logvar: torch.Tensor) -> torch.Tensor:
    """z = mu + sigma * eps, eps ~ N(0, I) (Section 4.1; Kingma & Welling 2013)."""
    return mu + torch.exp(0.5 * logvar) * torch.randn_like(mu)


def kl_divergence(mu: torch.Tensor, logvar: torch.Tensor) -> torch.Tensor:
    """KL(N(mu, sigma^2) || N(0, I)) per example, summed over latent dims: (N,)."""
    return 0.5 * (mu.pow(2) + logvar.exp() - 1.0 - logvar).sum(dim=1)


def reconstruction_loss(
    logits: torch.Tensor, x: torch.Tensor, likelihood: str = "bernoulli"
) -> torch.Tensor:
    """-log p(x|z) per example (up to a constant), summed over pixels: (N,)."""
    if likelihood == "bernoulli":
        return F.binary_cross_entropy_with_logits(logits, x, reduction="none").flatten(1).sum(1)
    return 0.5 * (torch.sigmoid(logits) - x).pow(2).flatten(1).sum(1)


def feature_matching_loss(f_real: torch.Tensor, f_fake: torch.Tensor) -> torch.Tensor:
    """Eq. 4.1: || E_x f(x) - E_z f(G(z)) ||_2^2 over a batch of real and generated features."""
    return (f_real.mean(0) - f_fake.mean(0)).pow(2).sum()


def discriminator_loss(logit_real: torch.Tensor, logits_fake: list[torch.Tensor]) -> torch.Tensor:
    """Eq. 4.2, -(y log p + (1 - y) log(1 - p)), with y = 1 for data and y = 0 for each fake
    batch."""
    loss = F.binary_cross_entropy_with_logits(logit_real, torch.ones_like(logit_real))
    for lf in logits_fake:
        loss = loss + F.binary_cross_entropy_with_logits(lf, torch.zeros_like(lf))
    return loss


# ----------------------------------------------------------------------------- training
@dataclass
class Model:
    """A trained (or training) model: the networks and their optimisers."""

    cfg: GenerativeConfig
    encoder: Encoder
    decoder: Decoder
    discriminator: Discriminator | None
    optimisers: dict[str, torch.optim.Optimizer] = field(default_factory=dict)

    def networks(self) -> dict[str, nn.Module]:
        nets = {"encoder": self.encoder, "decoder": self.decoder}
        if self.discriminator is not None:
            nets["discriminator"] = self.discriminator
        return nets


def build(cfg: GenerativeConfig) -> Model:
    """Fresh networks and Adam optimisers (learning rate of Table 4.1) for ``cfg``."""
    bn = cfg.batchnorm
    enc = Encoder(cfg.latent_dim, cfg.channels, bn)
    dec = Decoder(cfg.latent_dim, cfg.channels, bn)
    dis = Discriminator(cfg.channels, cfg.feature_layer, bn) if cfg.model == "vaegan" else None
    m = Model(cfg, enc, dec, dis)
    if cfg.channels_last:
        for net in m.networks().values():
            net.to(memory_format=torch.channels_last)
    m.optimisers = {
        k: torch.optim.Adam(n.parameters(), lr=cfg.learning_rate) for k, n in m.networks().items()
    }
    return m


def _as_input(x: torch.Tensor, cfg: GenerativeConfig) -> torch.Tensor:
    return x.contiguous(memory_format=torch.channels_last) if cfg.channels_last else x


def _low_precision(cfg: GenerativeConfig):
    """bfloat16 autocast for the network passes when ``cfg.bf16`` (a no-op context otherwise)."""
    return torch.autocast("cpu", dtype=torch.bfloat16, enabled=cfg.bf16)


def vae_step(m: Model, x: torch.Tensor) -> dict[str, float]:
    """One beta-VAE update (Eq. 4.4) on the batch ``x``."""
    x = _as_input(x, m.cfg)
    with _low_precision(m.cfg):
        mu, logvar = (t.float() for t in m.encoder(x))
        logits = m.decoder(reparameterise(mu, logvar)).float()
    rec, kl = (
        reconstruction_loss(logits, x, m.cfg.likelihood).mean(),
        kl_divergence(mu, logvar).mean(),
    )
    loss = rec + m.cfg.beta * kl
    for opt in m.optimisers.values():
        opt.zero_grad(set_to_none=True)
    loss.backward()
    for opt in m.optimisers.values():
        opt.step()
    return {"loss": loss.item(), "recon": rec.item(), "kl": kl.item()}


def balance(real_ce: float, fake_ce: float, equilibrium: float, margin: float) -> tuple[bool, bool]:
    """Larsen et al.'s discriminator / generator balance: (update discriminator?, update decoder?).

    The discriminator pauses while it wins (a cross-entropy below ``equilibrium - margin``), the
    decoder while it loses badly (one above ``equilibrium + margin``); if both would pause, both
    update. The rule keeps no state: it sees only the current batch's cross-entropies."""
    if margin <= 0:
        return True, True
    dis_ok = real_ce >= equilibrium - margin and fake_ce >= equilibrium - margin
    dec_ok = real_ce <= equilibrium + margin and fake_ce <= equilibrium + margin
    return (dis_ok, dec_ok) if (dis_ok or dec_ok) else (True, True)


def vaegan_step(
    m: Model,
    x: torch.Tensor,
    mark: Callable[[str], None] | None = None,
    grad_share: bool = False,
) -> dict[str, float]:
    """One VAE/GAN update following Algorithm 2; each network gets its own loss (Larsen et al.
    2016).

    Encoder: beta KL + feature reconstruction (lines 5, 7). Decoder: gamma x feature
    reconstruction + feature matching against prior samples (lines 7, 11; Eq. 4.1).
    Discriminator: Eq. 4.2 on real, reconstructed and generated images (line 10). One decoder
    pass makes the reconstructions and the prior samples and one discriminator pass sees real and
    fake images together, so all three share batch-norm statistics; the balance rule of
    :func:`balance` decides which networks step.

    ``mark(phase)``, if given, is called as each phase ends ("forward", "discriminator_grad",
    "encoder_decoder_grad", "steps"): a profiler's hook (``benchmarks/bench_vaegan_step.py``).
    ``grad_share``: also log ``d_grad_share``, the share of the decoder's gradient that comes
    through the discriminator, not the pixel term (:func:`~thesis_rl.core.optim.gradient_share`)."""
    mark = mark or (lambda phase: None)
    cfg, dis = m.cfg, m.discriminator
    assert dis is not None
    x = _as_input(x, cfg)
    n = len(x)
    with _low_precision(cfg):
        mu, logvar = (t.float() for t in m.encoder(x))  # line 4: Z <- Enc(X)
        kl = kl_divergence(mu, logvar).mean()  # line 5
        z = torch.cat(
            [reparameterise(mu, logvar), torch.randn_like(mu)]
        )  # (2N, d): posterior and prior (line 8)
        logits = m.decoder(z).float()  # lines 6 and 9, (2N, C, 64, 64)
        seen = torch.cat([x, torch.sigmoid(logits)])  # (3N, C, 64, 64): real, rec, prior
        if cfg.instance_noise:
            seen = seen + cfg.instance_noise * torch.randn_like(seen)
        logit_d, f = (t.float() for t in dis(seen))  # (3N,), (3N, F)
    d_real, d_rec, d_gen = logit_d.split(n)
    f_real, f_rec, f_gen = f.split(n)
    real_ce = F.binary_cross_entropy_with_logits(d_real, torch.ones_like(d_real))
    fake_ce = 0.5 * (
        F.binary_cross_entropy_with_logits(d_rec, torch.zeros_like(d_rec))
        + F.binary_cross_entropy_with_logits(d_gen, torch.zeros_like(d_gen))
    )
    d_loss = cfg.real_weight * real_ce + (1 - cfg.real_weight) * fake_ce  # line 10, Eq. 4.2
    f_target = f_real.detach()
    feat_rec = (
        0.5 * (f_rec - f_target).pow(2).sum(1).mean()
    )  # line 7: Gaussian log-likelihood in feature space
    fm = feature_matching_loss(f_target, f_gen)  # line 11, Eq. 4.1
    pix = (
        reconstruction_loss(logits[:n], x, cfg.likelihood).mean()
        if cfg.pixel_weight
        else torch.zeros(())
    )
    adv = (
        0.5
        * (
            F.binary_cross_entropy_with_logits(d_rec, torch.ones_like(d_rec))
            + F.binary_cross_entropy_with_logits(d_gen, torch.ones_like(d_gen))
        )
        if cfg.adversarial_weight
        else torch.zeros(())
    )  # the decoder's GAN term: fakes called real (non-saturating)
    enc_loss = cfg.beta * kl + feat_rec + cfg.pixel_weight * pix
    dec_loss = cfg.feature_weight * feat_rec + fm + cfg.pixel_weight * pix
    dec_loss = dec_loss + cfg.adversarial_weight * adv
    update_dis, update_dec = balance(real_ce.item(), fake_ce.item(), cfg.equilibrium, cfg.margin)
    mark("forward")
    params = {k: list(net.parameters()) for k, net in m.networks().items()}
    g_pix = None  # the pixel term's own decoder gradient, to split the decoder's by source
    if grad_share and cfg.pixel_weight:
        g_pix = torch.autograd.grad(cfg.pixel_weight * pix, params["decoder"], retain_graph=True)
    grads = {
        "discriminator": torch.autograd.grad(d_loss, params["discriminator"], retain_graph=True)
    }
    mark("discriminator_grad")
    if cfg.feature_weight == 1.0 and not cfg.adversarial_weight:
        # then the decoder and encoder losses differ only in kl and fm, which the decoder (kl)
        # does not see and the encoder sees only through shared batch-norm statistics (fm): one
        # backward pass
        g = torch.autograd.grad(
            cfg.beta * kl + feat_rec + fm + cfg.pixel_weight * pix,
            params["encoder"] + params["decoder"],
        )
        grads["encoder"], grads["decoder"] = (
            g[: len(params["encoder"])],
            g[len(params["encoder"]) :],
        )
    else:
        grads["encoder"] = torch.autograd.grad(enc_loss, params["encoder"], retain_graph=True)
        grads["decoder"] = torch.autograd.grad(dec_loss, params["decoder"])
    mark("encoder_decoder_grad")
    share = {"d_grad_share": gradient_share(grads["decoder"], g_pix)} if grad_share else {}
    for k, opt in m.optimisers.items():  # line 12
        if (k == "discriminator" and not update_dis) or (k == "decoder" and not update_dec):
            continue
        for p, g in zip(params[k], grads[k]):
            p.grad = g
        opt.step()
    mark("steps")
    return {
        "loss": (enc_loss + dec_loss).item(),
        "recon": feat_rec.item(),
        "kl": kl.item(),
        "feature_matching": fm.item(),
        **({"adversarial": adv.item()} if cfg.adversarial_weight else {}),
        "discriminator": d_loss.item(),
        "real_ce": real_ce.item(),
        "fake_ce": fake_ce.item(),
        "update_dis": float(update_dis),
        "update_dec": float(update_dec),
        # the discriminator's accuracy on this batch: real images called real, reconstructions
        # and prior samples called fake (logit > 0 means "real")
        "acc_real": (d_real > 0).float().mean().item(),
        "acc_rec": (d_rec < 0).float().mean().item(),
        "acc_gen": (d_gen < 0).float().mean().item(),
        **share,
    }


@torch.no_grad()
def encode(encoder: Encoder, images: np.ndarray, batch: int = 500) -> np.ndarray:
    """The posterior means mu(x) (N, d) of images (N, C, 64, 64): the representation the metrics
    score."""
    encoder.eval()
    out = [
        encoder(torch.from_numpy(np.asarray(images[i : i + batch], dtype=np.float32)))[0]
        for i in range(0, len(images), batch)
    ]
    return (
        torch.cat(out).numpy()
        if out
        else np.zeros((0, encoder.head[-1].out_features // 2), np.float32)
    )


@torch.no_grad()
def decode(decoder: Decoder, z: np.ndarray) -> np.ndarray:
    """Images in [0, 1] (N, C, 64, 64) for latent codes z (N, d)."""
    decoder.eval()
    return torch.sigmoid(decoder(torch.as_tensor(z, dtype=torch.float32))).numpy()


def collapse_stats(images: np.ndarray, reconstructions: np.ndarray) -> dict[str, float]:
    """Mode-collapse statistics of reconstructions (N, C, 64, 64) of ``images`` (N, C, 64, 64):

    - ``spread``: mean pairwise RMS pixel distance between the reconstructions of different
      inputs, divided by that between the inputs (about 1 if reconstructions follow the inputs, 0
      if collapsed);
    - ``mse_ratio``: the reconstructions' pixel MSE divided by the MSE of predicting the mean
      image for every input (below 1 if the code carries information about the image; about 1 or
      more if not).
    """
    x = np.asarray(images, dtype=np.float64)
    rec = np.asarray(reconstructions, dtype=np.float64)
    if len(x) < 2 or x.shape != rec.shape:
        raise ValueError(
            "need at least 2 images and reconstructions of the same shape, got "
            f"{x.shape}, {rec.shape}"
        )

    def mean_pairwise_rms(a: np.ndarray) -> float:
        a = a.reshape(
            len(a), -1
        )  # float64: float32 cancellation in |a|^2 + |b|^2 - 2 a.b reads as spread
        sq = (a**2).sum(1)
        d2 = (
            np.maximum(sq[:, None] + sq[None, :] - 2 * a @ a.T, 0) / a.shape[1]
        )  # (N, N) mean squared distance
        return float(np.sqrt(d2)[np.triu_indices(len(a), 1)].mean())

    mse = float(((rec - x) ** 2).mean())
    mean_mse = float(((x.mean(0, keepdims=True) - x) ** 2).mean())
    return {
        "spread": mean_pairwise_rms(rec) / mean_pairwise_rms(x),
        "mse": mse,
        "mean_image_mse": mean_mse,
        "mse_ratio": mse / mean_mse,
    }


def collapse_check(m: Model, images: np.ndarray) -> dict[str, float]:
    """Does the model reconstruct *its input*, or one image for every input (mode collapse)?
    :func:`collapse_stats` of its reconstructions from the posterior mean."""
    if len(images) < 2:
        raise ValueError(f"collapse_check needs at least 2 images, got {len(images)}")
    x = np.asarray(images, dtype=np.float32)
    return collapse_stats(x, decode(m.decoder, encode(m.encoder, x)))


# ----------------------------------------------------------------------------- stored runs
