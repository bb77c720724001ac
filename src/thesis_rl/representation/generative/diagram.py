"""The VAE/GAN of thesis Fig. 4.2 (§4.2.1, Algorithm 2, Eq. 4.1, 4.2 and 4.4), drawn from a
:class:`~thesis_rl.representation.generative.GenerativeConfig` by building its networks and
reading their layers, so that the picture is the model that trains: a change to the latent
size, the image channels, the feature layer or the layer widths redraws it.

:func:`network_layers` runs one forward pass of a zero batch through a network with hooks on
its weight layers and lists each layer's kind and output shape; :func:`layer_label` turns one
into a row of a :func:`thesis_rl.core.diagrams.layer_stack`.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from matplotlib.figure import Figure
from torch import nn

from thesis_rl.core.diagrams import arrow, box, canvas, layer_stack, note, same_size
from thesis_rl.representation.generative.model import (
    IMAGE_SIZE,
    Decoder,
    Discriminator,
    Encoder,
    GenerativeConfig,
)

_KINDS = {nn.Conv2d: "conv", nn.ConvTranspose2d: "deconv", nn.Linear: "fc"}
_ACTIVATIONS = {nn.ReLU: "ReLU", nn.Tanh: "tanh", nn.LeakyReLU: "leaky ReLU"}


@dataclass(frozen=True)
class Layer:
    """One weight layer of a network, as a forward pass saw it."""

    kind: str
    """'conv', 'deconv' or 'fc'"""
    shape: tuple[int, ...]
    """its output shape without the batch axis: (C, H, W) or (n,)"""
    kernel: int | None = None
    """kernel side of a convolution"""
    stride: int | None = None
    """stride of a convolution"""
    norm: bool = False
    """followed by batch normalisation"""
    activation: str | None = None
    """the nonlinearity after it, if any"""


def network_layers(net: nn.Module, example: torch.Tensor) -> list[Layer]:
    """The weight layers of ``net`` in the order a forward pass of ``example`` runs them.

    Parameters
        net : torch.nn.Module
            A network built of ``Conv2d``, ``ConvTranspose2d`` and ``Linear`` layers, optionally
            followed by batch norm and an activation (as
            :class:`~thesis_rl.representation.generative.Encoder`,
            :class:`~thesis_rl.representation.generative.Decoder` and
            :class:`~thesis_rl.representation.generative.Discriminator`, or the MLPs of
            :mod:`thesis_rl.rl.ppo`).
        example : torch.Tensor
            An input batch; it runs once in eval mode without gradients. The network's own
            train or eval mode is restored afterwards.

    Returns
        list of Layer
    """
    seen: list[tuple[nn.Module, tuple[int, ...]]] = []
    hooks = [
        m.register_forward_hook(lambda mod, i, o: seen.append((mod, tuple(o.shape[1:]))))
        for m in net.modules()
        if isinstance(m, (*_KINDS, nn.BatchNorm2d, nn.BatchNorm1d, *_ACTIVATIONS))
    ]
    was_training = net.training
    try:
        net.eval()
        with torch.no_grad():
            net(example)
    finally:
        net.train(was_training)
        for h in hooks:
            h.remove()
    layers: list[dict] = []
    for mod, shape in seen:
        kind = next((k for t, k in _KINDS.items() if type(mod) is t), None)
        if kind is not None:
            conv = kind in ("conv", "deconv")
            layers.append(
                dict(
                    kind=kind,
                    shape=shape,
                    kernel=mod.kernel_size[0] if conv else None,
                    stride=mod.stride[0] if conv else None,
                )
            )
        elif layers and isinstance(mod, (nn.BatchNorm2d, nn.BatchNorm1d)):
            layers[-1]["norm"] = True
        elif layers:
            layers[-1]["activation"] = next(
                v for t, v in _ACTIVATIONS.items() if isinstance(mod, t)
            )
    return [Layer(**kw) for kw in layers]


def layer_label(layer: Layer) -> str:
    """A stack row for ``layer``: ``'conv 32 · 32×32 +BN'``, ``'fc 256'``."""
    if layer.kind == "fc":
        return f"fc {layer.shape[0]}"
    c, h, w = layer.shape
    return f"{layer.kind} {c} · {h}×{w}" + (" +BN" if layer.norm else "")


def vaegan_diagram(config: GenerativeConfig | None = None) -> Figure:
    """The VAE/GAN (thesis Fig. 4.2) or, for ``config.model == 'vae'``, the (beta-)VAE.

    The encoder gives the mean and log-variance of the posterior q over z, z is drawn by
    reparameterisation, the generator (the VAE's decoder) maps z back to an image, and the
    discriminator tells data from reconstructions and from images generated from prior samples.
    Every row of a network's stack is one of its layers with its output shape, read from the
    network that ``config`` builds; the discriminator row whose output is the feature f of
    Eq. 4.1 and Algorithm 2 line 7 (``config.feature_layer``) is shaded. The losses below are
    those of :func:`thesis_rl.representation.generative.vaegan_step` (or ``vae_step``).

    Parameters
        config : GenerativeConfig or None
            The model to draw; ``None`` is the CarRacing VAE/GAN of Table 4.1 (3 channels,
            z of 16 dimensions).

    Returns
        Figure
    """
    cfg = GenerativeConfig(model="vaegan", latent_dim=16, channels=3) if config is None else config
    if not isinstance(cfg, GenerativeConfig):
        raise TypeError(f"config must be a GenerativeConfig, got {type(cfg).__name__}")
    gan = cfg.model == "vaegan"
    d, c, s = cfg.latent_dim, cfg.channels, IMAGE_SIZE
    image = torch.zeros(2, c, s, s)
    enc = network_layers(Encoder(d, c), image)
    dec = network_layers(Decoder(d, c), torch.zeros(2, d))
    dis = network_layers(Discriminator(c, cfg.feature_layer), image) if gan else []
    fig, ax = canvas(4.75 if gan else 3.05)
    top, width = fig.get_figheight() - 0.08, 1.62
    xs = {"x": 0.38, "enc": 1.87, "z": 3.5, "dec": 5.13, "out": 6.62}
    enc_rows = [layer_label(la) for la in enc]
    enc_rows[-1] += " → μ, log σ²"
    encoder = layer_stack(
        ax, (xs["enc"], top), width, "Encoder $q(z \\mid x)$", enc_rows, fontsize=8
    )
    dec_rows = [layer_label(la) for la in dec]
    dec_rows[-1] += " → x̃"
    generator = layer_stack(
        ax,
        (xs["dec"], top),
        width,
        "Generator $G(z)$" if gan else "Decoder $p(x \\mid z)$",
        dec_rows,
        fontsize=8,
    )
    y_mid = encoder.box.y
    x_in = box(ax, (xs["x"], y_mid), (0.66, 0.75), f"image $x$\n{c}×{s}×{s}", role="data")
    z = box(
        ax,
        (xs["z"], y_mid + (0.3 if gan else 0.0)),  # room for the prior below it
        (0.92, 0.7),
        f"$z = \\mu + \\sigma \\epsilon$\n{d}-d code",
        role="data",
    )
    x_out = box(
        ax,
        (xs["out"], y_mid),
        (0.66, 0.75),
        f"$\\tilde{{x}}$, $x_p$\n{c}×{s}×{s}" if gan else f"$\\tilde{{x}}$\n{c}×{s}×{s}",
        role="data",
    )
    arrow(ax, x_in, encoder.box)
    arrow(ax, encoder.box.point("right", 0.5 + (z.y - y_mid) / encoder.box.h), z)
    note(ax, (xs["z"], z.top + 0.13), "μ, σ → reparameterise", fontsize=7.5)
    arrow(ax, z, generator.box.point("left", (z.y - generator.box.bottom) / generator.box.h))
    arrow(ax, generator.box, x_out)
    conv = [la for la in enc + dec + dis if la.kind in ("conv", "deconv")]
    kernels = {(la.kernel, la.stride) for la in conv}
    k, st = kernels.pop() if len(kernels) == 1 else (None, None)
    all_relu = all(
        la.activation == "ReLU" for net in (enc, dec, dis) for la in net[:-1]
    ) and not any(net[-1].activation for net in (enc, dec, dis) if net)
    legend = "; ".join(
        t
        for t in (
            f"conv: {k}×{k} kernels, stride {st}" if k else "",
            "ReLU after every layer but each network's last" if all_relu else "",
            "BN: batch norm",
            f"plus a pixel term × {cfg.pixel_weight:g}" if cfg.pixel_weight else "",
        )
        if t
    )
    if not gan:
        rec = "squared error" if cfg.likelihood == "gaussian" else "Bernoulli cross-entropy"
        kl = f"{cfg.beta:g} × " if cfg.beta != 1 else ""
        loss = box(
            ax,
            (3.5, 0.5),
            (5.0, 0.62),
            f"loss (Eq. 4.4): {rec} of $\\tilde{{x}}$ against $x$\n"
            f"+ {kl}KL$(q(z \\mid x) \\,\\Vert\\, \\mathcal{{N}}(0, I))$",
            role="loss",
            fontsize=8.5,
        )
        note(ax, (3.5, loss.bottom - 0.13), legend, fontsize=7.5)
        return fig
    prior = box(
        ax,
        (xs["z"], y_mid - 0.62),
        (0.92, 0.42),
        "$z_p \\sim \\mathcal{N}(0, I)$",
        role="data",
        dashed=True,
    )
    x_join = generator.box.left - 0.14
    arrow(ax, prior, (x_join, prior.y), via=[], dashed=True, head=False)
    arrow(ax, (x_join, prior.y), (x_join, z.y), dashed=True, head=False)
    dis_rows = [layer_label(la) for la in dis]
    dis_rows[cfg.feature_layer - 1] += " = f"
    dis_rows[-1] += " → D(·)"
    channel = encoder.box.bottom - 0.2
    dis_top = channel - 0.2
    discriminator = layer_stack(
        ax,
        (6.0, dis_top),
        1.85,
        "Discriminator $D$",
        dis_rows,
        role="gate",
        highlight=[cfg.feature_layer - 1],
        fontsize=8,
    )
    x_fake = discriminator.box.point("top", 0.8)[0]
    arrow(
        ax,
        x_out.point("bottom", 0.5),
        (x_fake, dis_top),
        "fake",
        via=[(x_out.x, channel), (x_fake, channel)] if abs(x_out.x - x_fake) > 0.01 else [],
        target=discriminator.box,
        label_at=0.4,
        label_offset=(-0.07, 0.0),
        ha="right",
        dashed=True,
        fontsize=7.5,
    )
    x_real = discriminator.box.point("top", 0.25)[0]
    arrow(
        ax,
        x_in.point("bottom"),
        (x_real, dis_top),
        "real $x$",
        via=[(x_in.x, channel), (x_real, channel)],
        target=discriminator.box,
        label_at=0.3,
        fontsize=7.5,
    )
    losses = [
        "KL$(q(z \\mid x) \\,\\Vert\\, \\mathcal{N}(0, I))$"
        + (f" × {cfg.beta:g}" if cfg.beta != 1 else "")
        + "\nEq. 4.4 · trains the encoder",
        "$-(y \\log p + (1 - y) \\log (1 - p))$\nEq. 4.2 · the discriminator",
        "$\\Vert f(\\tilde{x}) - f(x) \\Vert_2^2$\nAlg. 2 l. 7 · encoder, generator",
        "$\\Vert \\mathbb{E} f(x) - \\mathbb{E} f(G(z_p)) \\Vert_2^2$\nEq. 4.1 · the generator",
    ]
    lw, lh = 2.2, 0.58
    spots = [(1.2, 0), (1.2, 1), (3.5, 0), (3.5, 1)]
    y0 = dis_top - 0.5
    loss_boxes = [
        box(ax, (x, y0 - r * (lh + 0.22)), (lw, lh), text, role="loss", fontsize=8)
        for (x, r), text in zip(spots, losses)
    ]
    same_size([b.label for b in loss_boxes])
    f_row, out_row = discriminator.rows[cfg.feature_layer - 1], discriminator.rows[-1]
    x_bus = (loss_boxes[2].right + discriminator.box.left) / 2
    arrow(
        ax,
        f_row.point("left"),
        loss_boxes[2].point("right"),
        "f",
        via=[(x_bus, f_row.y), (x_bus, loss_boxes[2].y)],
        target=loss_boxes[2],
        label_segment=1,
        label_offset=(-0.06, 0.0),
        ha="right",
        fontsize=7.5,
    )
    arrow(ax, (x_bus, loss_boxes[2].y), (x_bus, loss_boxes[3].y), head=False)
    arrow(ax, (x_bus, loss_boxes[3].y), loss_boxes[3].point("right"), target=loss_boxes[3])
    y_d = loss_boxes[1].bottom - 0.17
    arrow(
        ax,
        out_row.point("left"),
        loss_boxes[1].point("bottom"),
        "D(·)",
        via=[
            (discriminator.box.left - 0.1, out_row.y),
            (discriminator.box.left - 0.1, y_d),
            (loss_boxes[1].x, y_d),
        ],
        target=loss_boxes[1],
        label_at=0.6,
        fontsize=7.5,
    )
    note(ax, (3.5, 0.1), legend, fontsize=7.5)
    return fig
