"""Small generative models for the background chapter (thesis Section 2.4.1, Eq. 2.13-2.15,
Fig. 2.7, 2.11).

Three toys that run in seconds on a CPU, on data that ships with scikit-learn or is drawn here:

- :func:`train_digits_vae`: a VAE (Kingma & Welling 2013) with a 2-d latent on scikit-learn's 8 x 8
  digits, trained by maximising the ELBO of Eq. 2.13; its posterior means give the latent map of
  Fig. 2.7.
- :func:`train_mixture_gan`: a GAN (Goodfellow et al. 2014) playing the minimax game of Eq. 2.15 on
  a 2-D mixture of Gaussians; :func:`mode_coverage` says which modes its samples reach.
- :func:`train_bimodal_predictors`: why squared error blurs and an adversarial loss sharpens
  (Fig. 2.11): the target is one of two values with equal probability, so the squared-error-optimal
  prediction is their mean, which is neither; a predictor trained against a discriminator lands on
  one of them.

Networks are small MLPs; every function takes a seed and gives the same numbers for the same seed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from thesis_rl.core.validation import check_field_types
from thesis_rl.representation.generative import kl_divergence, reparameterise


def _mlp(sizes: tuple[int, ...], out_act: nn.Module | None = None) -> nn.Sequential:
    layers: list[nn.Module] = []
    for i in range(len(sizes) - 1):
        layers.append(nn.Linear(sizes[i], sizes[i + 1]))
        if i < len(sizes) - 2:
            layers.append(nn.ReLU())
    if out_act is not None:
        layers.append(out_act)
    return nn.Sequential(*layers)


def _check_positive(cfg, names: tuple[str, ...]) -> None:
    for name in names:
        if getattr(cfg, name) <= 0:
            raise ValueError(f"{type(cfg).__name__}.{name} must be > 0, got {getattr(cfg, name)}")


# ---------------------------------------------------------------------------- the VAE on 8x8 digits
@dataclass(frozen=True)
class DigitsVAEConfig:
    """A VAE on scikit-learn's 8 x 8 digits; the thesis's Fig. 2.7 uses MNIST with a 2-d latent."""

    latent_dim: int = 2
    """latent size (2, as Fig. 2.7, so the code can be drawn as a map)"""
    hidden_size: int = 128
    """units of the one hidden layer of encoder and decoder (not given in the thesis)"""
    epochs: int = 60
    """passes over the training images"""
    minibatch_size: int = 64
    """minibatch size"""
    learning_rate: float = 2e-3
    """Adam learning rate"""
    test_fraction: float = 0.25
    """held-out share of the 1,797 images, for the held-out ELBO"""

    def __post_init__(self) -> None:
        check_field_types(self)  # a wrong type is a ValueError naming the field
        _check_positive(
            self, ("latent_dim", "hidden_size", "epochs", "minibatch_size", "learning_rate")
        )
        if not 0 < self.test_fraction < 1:
            raise ValueError(f"test_fraction must be in (0, 1), got {self.test_fraction}")


class DigitsVAE(nn.Module):
    """q(z|x) and p(x|z) as one-hidden-layer MLPs; x is 64 pixel intensities in [0, 1]."""

    def __init__(self, latent_dim: int = 2, hidden: int = 128, pixels: int = 64):
        super().__init__()
        self.encoder = _mlp((pixels, hidden, 2 * latent_dim))
        self.decoder = _mlp((latent_dim, hidden, pixels))  # logits

    def encode(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        mu, logvar = self.encoder(x).chunk(2, dim=1)  # (N, d) each
        return mu, logvar

    def elbo(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Per-image ELBO (Eq. 2.13, nats) with one reparameterised sample, and its two terms: (N,)
        each."""
        mu, logvar = self.encode(x)
        logits = self.decoder(reparameterise(mu, logvar))
        log_lik = -F.binary_cross_entropy_with_logits(logits, x, reduction="none").sum(
            1
        )  # E_q log p(x|z)
        kl = kl_divergence(mu, logvar)
        return log_lik - kl, log_lik, kl


def load_digits_unit() -> tuple[np.ndarray, np.ndarray]:
    """scikit-learn's 1,797 digits as float32 (N, 64) in [0, 1] and their labels (N,)."""
    from sklearn.datasets import load_digits

    d = load_digits()
    return (d.data / 16.0).astype(np.float32), d.target.astype(np.int64)


def train_digits_vae(
    cfg: DigitsVAEConfig, seed: int = 0
) -> tuple[DigitsVAE, dict[str, list[float]], dict]:
    """Train the digits VAE; returns the model, a per-epoch history (epoch, train / test ELBO, KL)
    and the data split {"x_train", "y_train", "x_test", "y_test"}. ELBOs are nats per image."""
    x, y = load_digits_unit()
    rng = np.random.default_rng(seed)
    perm = rng.permutation(len(x))
    n_test = int(round(cfg.test_fraction * len(x)))
    split = {
        "x_test": x[perm[:n_test]],
        "y_test": y[perm[:n_test]],
        "x_train": x[perm[n_test:]],
        "y_train": y[perm[n_test:]],
    }
    torch.manual_seed(seed)
    g = torch.Generator().manual_seed(seed)
    model = DigitsVAE(cfg.latent_dim, cfg.hidden_size)
    opt = torch.optim.Adam(model.parameters(), lr=cfg.learning_rate)
    xt, xe = torch.from_numpy(split["x_train"]), torch.from_numpy(split["x_test"])
    hist: dict[str, list[float]] = {"epoch": [], "elbo_train": [], "elbo_test": [], "kl_test": []}

    def record(epoch: int) -> None:
        with torch.no_grad():
            tr, te = model.elbo(xt)[0].mean().item(), model.elbo(xe)
        for k, v in zip(hist, (epoch, tr, te[0].mean().item(), te[2].mean().item())):
            hist[k].append(float(v))

    record(0)
    for epoch in range(1, cfg.epochs + 1):
        order = torch.randperm(len(xt), generator=g)
        for i in range(0, len(xt), cfg.minibatch_size):
            loss = -model.elbo(xt[order[i : i + cfg.minibatch_size]])[0].mean()  # maximise the ELBO
            opt.zero_grad()
            loss.backward()
            opt.step()
        record(epoch)
    model.eval()
    return model, hist, split


@torch.no_grad()
def digits_latent_means(model: DigitsVAE, x: np.ndarray) -> np.ndarray:
    """Posterior means mu(x) (N, d): the points of the latent map."""
    return model.encode(torch.as_tensor(x, dtype=torch.float32))[0].numpy()


@torch.no_grad()
def digits_decode(model: DigitsVAE, z: np.ndarray) -> np.ndarray:
    """Decoder means (N, 8, 8) in [0, 1] for latent codes z (N, d)."""
    return (
        torch.sigmoid(model.decoder(torch.as_tensor(z, dtype=torch.float32)))
        .numpy()
        .reshape(-1, 8, 8)
    )


# -------------------------------------------------------------------- the GAN on a Gaussian mixture
@dataclass(frozen=True)
class MixtureGANConfig:
    """A GAN on a 2-D mixture of Gaussians on a ring (the classic mode-collapse test bed)."""

    modes: int = 8
    """number of mixture components, equally spaced on a circle"""
    radius: float = 2.0
    """radius of the circle of means"""
    std: float = 0.05
    """standard deviation of each component"""
    noise_dim: int = 2
    """dimension of the generator's input z ~ N(0, I)"""
    hidden_size: int = 128
    """units of the two hidden layers of generator and discriminator"""
    total_steps: int = 3000
    """alternating updates (one discriminator step, one generator step each)"""
    minibatch_size: int = 256
    """real and generated points per step"""
    learning_rate: float = 1e-3
    """Adam learning rate of both networks (Adam betas 0.5, 0.999 as Radford et al. 2016)"""
    snapshots: tuple[int, ...] = (0, 250, 1000, 3000)
    """steps at which generated samples are kept for the figure"""

    def __post_init__(self) -> None:
        check_field_types(self)  # a wrong type is a ValueError naming the field
        _check_positive(
            self,
            (
                "modes",
                "radius",
                "std",
                "noise_dim",
                "hidden_size",
                "total_steps",
                "minibatch_size",
                "learning_rate",
            ),
        )


def mixture_means(modes: int, radius: float) -> np.ndarray:
    """The component means (modes, 2), equally spaced on a circle, the first at angle 0."""
    a = 2 * np.pi * np.arange(modes) / modes
    return radius * np.stack([np.cos(a), np.sin(a)], 1)


def sample_mixture(n: int, cfg: MixtureGANConfig, rng: np.random.Generator) -> np.ndarray:
    """n points (n, 2) from the equal-weight mixture."""
    means = mixture_means(cfg.modes, cfg.radius)
    return (means[rng.integers(0, cfg.modes, n)] + cfg.std * rng.standard_normal((n, 2))).astype(
        np.float32
    )


def mode_coverage(
    samples: np.ndarray, means: np.ndarray, std: float, k: float = 3.0
) -> dict[str, object]:
    """Which modes the samples reach: a sample belongs to its nearest mode if within ``k * std`` of
    it.

    Returns the per-mode share of all samples (modes,), the number of modes holding at least 1 % of
    the samples, and the share of samples near some mode ("quality")."""
    d = np.linalg.norm(samples[:, None, :] - means[None], axis=2)  # (N, modes)
    near, idx = d.min(1) <= k * std, d.argmin(1)
    share = np.bincount(idx[near], minlength=len(means)) / max(len(samples), 1)
    return {
        "share": share,
        "modes_reached": int((share >= 0.01).sum()),
        "quality": float(near.mean()),
    }


def train_mixture_gan(
    cfg: MixtureGANConfig, seed: int = 0
) -> tuple[nn.Module, dict[str, list[float]], dict]:
    """Eq. 2.15 by alternating gradient steps: the discriminator ascends V(D, G); the generator uses
    the non-saturating form, maximising log D(G(z)) instead of minimising log(1 - D(G(z)))
    (Goodfellow et al. 2014, Sec. 3), which has the same fixed point and usable gradients early on.

    Returns the generator, a history (step, discriminator loss, generator loss, modes reached every
    ``max(total_steps // 30, 1)`` steps) and {step: generated samples (1000, 2)} at
    ``cfg.snapshots``."""
    rng = np.random.default_rng(seed)
    torch.manual_seed(seed)
    gen = _mlp((cfg.noise_dim, cfg.hidden_size, cfg.hidden_size, 2))
    dis = _mlp((2, cfg.hidden_size, cfg.hidden_size, 1))
    opt_g = torch.optim.Adam(gen.parameters(), lr=cfg.learning_rate, betas=(0.5, 0.999))
    opt_d = torch.optim.Adam(dis.parameters(), lr=cfg.learning_rate, betas=(0.5, 0.999))
    means = mixture_means(cfg.modes, cfg.radius)
    z_fixed = torch.randn(1000, cfg.noise_dim)
    hist: dict[str, list[float]] = {"step": [], "d_loss": [], "g_loss": [], "modes_reached": []}
    snaps: dict[int, np.ndarray] = {}
    every = max(cfg.total_steps // 30, 1)
    for step in range(cfg.total_steps + 1):
        if step in cfg.snapshots or step % every == 0:
            with torch.no_grad():
                s = gen(z_fixed).numpy()
            if step in cfg.snapshots:
                snaps[step] = s
        if step == cfg.total_steps:
            break
        real = torch.from_numpy(sample_mixture(cfg.minibatch_size, cfg, rng))
        fake = gen(torch.randn(cfg.minibatch_size, cfg.noise_dim))
        lr_, lf = dis(real).squeeze(1), dis(fake.detach()).squeeze(1)
        d_loss = (
            F.binary_cross_entropy_with_logits(
                lr_, torch.ones_like(lr_)
            )  # -[log D(x) + log(1 - D(G(z)))]
            + F.binary_cross_entropy_with_logits(lf, torch.zeros_like(lf))
        )
        opt_d.zero_grad()
        d_loss.backward()
        opt_d.step()
        lg = dis(fake).squeeze(1)
        g_loss = F.binary_cross_entropy_with_logits(lg, torch.ones_like(lg))  # -log D(G(z))
        opt_g.zero_grad()
        g_loss.backward()
        opt_g.step()
        if step % every == 0:
            hist["step"].append(float(step))
            hist["d_loss"].append(d_loss.item())
            hist["g_loss"].append(g_loss.item())
            hist["modes_reached"].append(float(mode_coverage(s, means, cfg.std)["modes_reached"]))
    gen.eval()
    return gen, hist, snaps


# ----------------------------------------------------------------------------- blur vs sharpness
@dataclass(frozen=True)
class BimodalConfig:
    """y = s * g(x) with a fair random sign s: two equally likely branches for every input x."""

    total_steps: int = 2000
    """updates of each predictor"""
    minibatch_size: int = 256
    """points per update"""
    hidden_size: int = 64
    """units of the two hidden layers of predictor and discriminator"""
    learning_rate: float = 1e-3
    """Adam learning rate (Adam betas 0.5, 0.999 for the adversarial pair)"""

    def __post_init__(self) -> None:
        check_field_types(self)  # a wrong type is a ValueError naming the field
        _check_positive(self, ("total_steps", "minibatch_size", "hidden_size", "learning_rate"))


def bimodal_branch(x: np.ndarray | torch.Tensor):
    """g(x) = 1 + 0.3 sin(3x): the height of the upper branch (the lower one is -g(x))."""
    return 1.0 + 0.3 * (torch.sin(3 * x) if isinstance(x, torch.Tensor) else np.sin(3 * x))


def sample_bimodal(n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """x ~ U(-1, 1) and y = +-g(x) with probability 1/2 each: (n, 1) float32 arrays."""
    x = rng.uniform(-1, 1, (n, 1)).astype(np.float32)
    s = rng.choice([-1.0, 1.0], size=(n, 1)).astype(np.float32)
    return x, s * bimodal_branch(x).astype(np.float32)


def train_bimodal_predictors(cfg: BimodalConfig, seed: int = 0) -> dict[str, nn.Module]:
    """Two deterministic predictors y_hat = f(x) of the same size: one trained on squared error, one
    trained only to fool a discriminator D(x, y) that tells real pairs from (x, f(x))
    (non-saturating GAN loss)."""
    rng = np.random.default_rng(seed)
    torch.manual_seed(seed)
    mse_net, adv_net = (
        _mlp((1, cfg.hidden_size, cfg.hidden_size, 1)),
        _mlp((1, cfg.hidden_size, cfg.hidden_size, 1)),
    )
    dis = _mlp((2, cfg.hidden_size, cfg.hidden_size, 1))
    opt_m = torch.optim.Adam(mse_net.parameters(), lr=cfg.learning_rate)
    opt_a = torch.optim.Adam(adv_net.parameters(), lr=cfg.learning_rate, betas=(0.5, 0.999))
    opt_d = torch.optim.Adam(dis.parameters(), lr=cfg.learning_rate, betas=(0.5, 0.999))
    for _ in range(cfg.total_steps):
        x, y = map(torch.from_numpy, sample_bimodal(cfg.minibatch_size, rng))
        loss = (mse_net(x) - y).pow(2).mean()
        opt_m.zero_grad()
        loss.backward()
        opt_m.step()
        pred = adv_net(x)
        lr_ = dis(torch.cat([x, y], 1)).squeeze(1)
        lf = dis(torch.cat([x, pred.detach()], 1)).squeeze(1)
        d_loss = F.binary_cross_entropy_with_logits(
            lr_, torch.ones_like(lr_)
        ) + F.binary_cross_entropy_with_logits(lf, torch.zeros_like(lf))
        opt_d.zero_grad()
        d_loss.backward()
        opt_d.step()
        lg = dis(torch.cat([x, pred], 1)).squeeze(1)
        g_loss = F.binary_cross_entropy_with_logits(lg, torch.ones_like(lg))
        opt_a.zero_grad()
        g_loss.backward()
        opt_a.step()
    mse_net.eval()
    adv_net.eval()
    return {"squared error": mse_net, "adversarial": adv_net}


@torch.no_grad()
def branch_distance(net: nn.Module, x: np.ndarray) -> np.ndarray:
    """Distance of the prediction to the nearer branch, ``min_s |f(x) - s g(x)|``, one value per row
    (N,)."""
    pred = net(torch.as_tensor(x, dtype=torch.float32)).numpy()[:, 0]
    g = bimodal_branch(np.asarray(x, dtype=np.float64)[:, 0])
    return np.minimum(np.abs(pred - g), np.abs(pred + g))
