"""The downstream-task set-up of thesis Fig. 4.7 (§4.3.2, Table 4.1), drawn from a
:class:`thesis_rl.representation.latent.LatentRLConfig`: a CarRacing frame goes through a
frozen encoder, the last ``stack`` codes form the observation, and PPO's policy and value
networks act on it. The encoder's layers and the policy's and value's layers are read from the
networks the run builds (:func:`thesis_rl.representation.generative.diagram.network_layers`),
the sizes of frame, code, stack, action and the PPO settings from the config, so that a change
to either redraws the figure.
"""

from __future__ import annotations

import torch
from matplotlib.figure import Figure

from thesis_rl.core.diagrams import arrow, box, canvas, layer_stack, note
from thesis_rl.representation import carracing as cr
from thesis_rl.representation import generative as gen
from thesis_rl.representation.carracing.driving import DRIVING_SCALES
from thesis_rl.representation.generative.diagram import layer_label, network_layers
from thesis_rl.representation.latent import STATE_SCALES, LatentRLConfig
from thesis_rl.rl.ppo import ActorCritic

ENCODER_TITLES = {
    "vae": "VAE encoder\n(frozen)",
    "vaegan": "VAE/GAN encoder\n(frozen)",
    "vae_pixel": "pixel-weighted VAE\nencoder (frozen)",
    "random": "untrained encoder\n(frozen, random)",
}
"""the encoder card's title for each arm that codes pixels"""


def _mlp_rows(net: torch.nn.Module, n_in: int) -> list[str]:
    rows = []
    for la in network_layers(net, torch.zeros(2, n_in)):
        act = f", {la.activation}" if la.activation else ""
        rows.append(f"{layer_label(la)}{act}")
    return rows


def latent_ppo_diagram(config: LatentRLConfig | None = None) -> Figure:
    """PPO on frozen latent codes of CarRacing frames (thesis Fig. 4.7).

    Parameters
        config : LatentRLConfig or None
            The arm to draw; ``None`` is the default
            :class:`~thesis_rl.representation.latent.LatentRLConfig` (the VAE/GAN arm of
            Table 4.1: 16-d codes, 4 stacked, action repeat 8). The labels read ``arm``,
            ``latent_dim``, ``stack``, the PPO settings ``config.ppo`` (``hidden_size``,
            ``clip_eps``, ``learning_rate``, ``gamma``, ``horizon``, ``minibatch_size``) and
            the environment's ``config.env`` (``action_repeat``, the frame size).

    Returns
        Figure
    """
    cfg = LatentRLConfig() if config is None else config
    if not isinstance(cfg, LatentRLConfig):
        raise TypeError(f"config must be a LatentRLConfig, got {type(cfg).__name__}")
    env_cfg, size = cfg.env, cfg.env.image_size
    act_dim = len(cr.ACTION_LOW)
    pixels = cfg.arm in ENCODER_TITLES
    state_names = list(STATE_SCALES if cfg.state == "car" else DRIVING_SCALES)
    code_dim = len(state_names) if cfg.arm == "state" else cfg.latent_dim
    obs_dim = cfg.stack * code_dim
    agent = ActorCritic(obs_dim, act_dim, cfg.ppo.hidden_size)
    fig, ax = canvas(4.2)
    top = 4.1
    bar = "bar masked" if env_cfg.indicator == "mask" else "bar cropped"
    frame = box(
        ax,
        (0.69, 3.05),
        (1.22, 1.05),
        f"CarRacing frame\n{cr.FRAME_SIZE}×{cr.FRAME_SIZE}×3\n→ {size}×{size}×3,\n{bar}"
        if pixels
        else "CarRacing\n(the simulation)",
        role="env",
        fontsize=8.5,
    )
    if pixels:
        enc = gen.Encoder(cfg.latent_dim, channels=3)
        rows = [layer_label(la) for la in network_layers(enc, torch.zeros(2, 3, size, size))]
        rows[-1] += " → μ, log σ²"
        encoder = layer_stack(
            ax,
            (2.38, top),
            1.62,
            ENCODER_TITLES[cfg.arm],
            rows,
            role="frozen",
            dashed=True,
            title_height=0.5,
        ).box
    else:
        encoder = box(
            ax,
            (2.38, 3.05),
            (1.62, 1.4),
            "ground-truth state\n(a control, not a code)\n" + "\n".join(state_names)
            if cfg.arm == "state"
            else f"blind agent\n(a control:\n{code_dim} zeros,\nwhatever the road)",
            role="frozen",
            dashed=True,
            fontsize=8,
        )
    y_row = frame.y
    code = box(
        ax,
        (3.93, y_row),
        (1.05, 0.75),
        f"code $z_t = \\mu(x_t)$\n{code_dim}-d" + ("\nstandardised" if cfg.arm == "random" else "")
        if pixels
        else f"state $z_t$\n{code_dim}-d",
        role="data",
        fontsize=8.5,
    )
    group = box(ax, (5.8, y_row), (2.24, 1.15), role="data")
    note(
        ax,
        (group.x, group.top - 0.22),
        f"observation: {cfg.stack} × {code_dim} = {obs_dim}-d",
        fontsize=8.5,
    )
    cell_w = min(0.5, (group.w - 0.14 - 0.04 * (cfg.stack - 1)) / cfg.stack)
    x0 = group.x - (cfg.stack * cell_w + 0.04 * (cfg.stack - 1)) / 2 + cell_w / 2
    for i in range(cfg.stack):
        lag = cfg.stack - 1 - i
        box(
            ax,
            (x0 + i * (cell_w + 0.04), group.bottom + 0.35),
            (cell_w, 0.42),
            f"$z_{{t-{lag}}}$" if lag else "$z_t$",
            role="data",
            fill="white",
            fontsize=9,
        )
    arrow(ax, frame, encoder.point("left", (y_row - encoder.bottom) / encoder.h))
    arrow(ax, encoder.point("right", (y_row - encoder.bottom) / encoder.h), code)
    arrow(ax, code, group)
    # bottom row, right to left: actor, critic, PPO update, action
    y_top = 1.95
    actor_rows = _mlp_rows(agent.actor, obs_dim)
    actor_rows[-1] += " = $\\mu_p$"
    actor_rows.append(f"+ $\\log \\sigma_p$: {act_dim} learned")
    actor = layer_stack(
        ax, (6.15, y_top), 1.55, "policy $\\pi_\\theta$ (actor)", actor_rows, role="policy"
    )
    critic_rows = _mlp_rows(agent.critic, obs_dim)
    critic_rows[-1] += " = V(s)"
    critic = layer_stack(ax, (4.47, y_top), 1.45, "value $V$ (critic)", critic_rows, role="policy")
    p = cfg.ppo
    update = box(
        ax,
        (2.72, critic.box.y),
        (1.6, critic.box.h),
        f"PPO update\nclip $\\epsilon = {p.clip_eps:g}$\nlr {p.learning_rate:g}, "
        f"$\\gamma = {p.gamma:g}$\n$T = {p.horizon}$ decisions\nminibatch {p.minibatch_size}",
        role="policy",
        fontsize=8,
    )
    action = box(
        ax,
        (0.88, critic.box.y),
        (1.6, critic.box.h),
        "action\n$a_t \\sim \\mathcal{N}(\\mu_p, \\sigma_p^2)$\nclipped: steer,\ngas, brake",
        role="policy",
        fontsize=8.5,
    )
    arrow(ax, (actor.box.x, group.bottom), actor.box.point("top", 0.5), target=actor.box)
    arrow(
        ax,
        group.point("bottom", 0.15),
        critic.box.point("top", 0.5),
        via=[
            (group.point("bottom", 0.15)[0], (group.bottom + y_top) / 2),
            (critic.box.x, (group.bottom + y_top) / 2),
        ],
        target=critic.box,
    )
    arrow(ax, critic.box, update, "V(s)", label_offset=(0.0, 0.14), fontsize=7.5)
    y_low = 0.12
    arrow(
        ax,
        actor.box.point("bottom"),
        action.point("bottom"),
        "sample",
        via=[(actor.box.x, y_low), (action.x, y_low)],
        target=action,
        label_at=0.5,
        fontsize=7.5,
    )
    arrow(
        ax,
        action.point("top", 0.5),
        frame.point("bottom", (action.x - frame.left) / frame.w),
        f"held for\n{env_cfg.action_repeat} frames",
        target=frame,
        label_offset=(-0.06, 0.0),
        ha="right",
        fontsize=7.5,
    )
    return fig
