"""Chapter 4.2's figures (``book/04b_carracing.md``): the reconstructions of Fig. 4.4
(:func:`fig_44`), the decoded prior samples of Fig. 5.4 (:func:`fig_54`), the forward model's
strip of Fig. 5.5 (:func:`fig_55`) and its table (:func:`forward_table`), the t-SNE maps of
Fig. 4.5 (:func:`fig_45`), their captions for the interactive map (:func:`map_captions`) and the
grid's encoders during training (:func:`encoder_curves`). Each returns a figure that the page
glues into its caption; a reader who wants to change one finds it here."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np


def _plt():
    import matplotlib.pyplot as plt

    return plt


def tile_4x4(imgs: np.ndarray) -> np.ndarray:
    """Sixteen (64, 64, 3) images as one 4 x 4 mosaic."""
    mosaic = imgs.reshape(4, 4, 64, 64, 3).transpose(0, 2, 1, 3, 4)
    return mosaic.reshape(256, 256, 3).clip(0, 1)


def fig_44(rollouts, models, names: Mapping[str, str], seed: int = 4):
    """Fig. 4.4: sixteen held-out frames drawn at random (after the first seven frames of a
    rollout, the camera's zoom-in) and their reconstructions from the posterior mean by each
    model of ``models``, 2 x 2 or one row."""
    from thesis_rl.representation import carracing as cr
    from thesis_rl.representation import generative as gen

    pick_rng = np.random.default_rng(seed)
    show_r = pick_rng.choice(len(rollouts), size=16, replace=len(rollouts) < 16)
    show_t = [
        int(pick_rng.integers(min(7, len(rollouts[r]["frames"]) - 1), len(rollouts[r]["frames"])))
        for r in show_r
    ]
    originals = np.stack(  # (16, 64, 64, 3)
        [rollouts[r]["frames"][t] for r, t in zip(show_r, show_t)]
    )
    panels = {"original (held-out)": originals / 255.0}
    for m, model in models.items():
        z = gen.encode(model.encoder, cr.to_model_input(originals))
        panels[names[m]] = gen.decode(model.decoder, z).transpose(0, 2, 3, 1)
    cols = 2 if len(panels) == 4 else len(panels)  # 2 x 2, or one row
    rows = len(panels) // cols
    fig, axes = _plt().subplots(rows, cols, figsize=(4.3 * cols, 4.4 * rows))
    for ax, (title, imgs) in zip(axes.flat, panels.items()):
        ax.imshow(tile_4x4(imgs))
        ax.set(title=title, xticks=[], yticks=[])
    fig.tight_layout()
    return fig


def encoder_curves(enc_hist: Mapping[tuple[str, int], Any]):
    """The grid's encoders during training: the held-out pixel MSE against the update (log
    scale), one line per stored training seed (blue VAE, red balanced VAE/GAN, green the
    pixel-weighted VAE); a history without held-out scores (trained in the notebook) is left
    out."""
    fig, ax = _plt().subplots(figsize=(7, 3.4), facecolor="white")
    for (model, s), h in enc_hist.items():
        if "heldout_mse" not in h:  # trained in the notebook: not scored
            continue
        color = {"vae": "tab:blue", "vae_pixel": "tab:green"}.get(model, "tab:red")
        ax.plot(
            h["step"],
            h["heldout_mse"],
            color=color,
            alpha=0.5 + 0.2 * s,
            label=f"{model}, seed {s}",
        )
    ax.set(xlabel="update", ylabel="held-out pixel MSE", yscale="log")
    if ax.get_lines():
        ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return fig


def fig_45(maps: Mapping[str, np.ndarray], frames: np.ndarray, curve: np.ndarray, thumbnails: int):
    """Fig. 4.5: each t-SNE map of ``maps`` with thumbnails of ``frames`` spread over it,
    coloured by whether the road ahead curves."""
    from thesis_rl.representation import latent_probes as lp

    fig, axes = _plt().subplots(1, len(maps), figsize=(5.2 * len(maps), 5.6))
    for ax, (name, y2) in zip(axes, maps.items()):
        lp.thumbnail_plot(y2, frames, curve, n_thumbnails=thumbnails, ax=ax)
        ax.set_title(name)
    fig.tight_layout()
    return fig


def map_captions(rollouts, labels: Mapping[str, np.ndarray], map_idx: np.ndarray) -> list[str]:
    """The interactive map's caption of each frame ``map_idx`` of the held-out rollouts: its
    rollout and decision, and whether the road curves ahead and the speed there."""
    cap_r = labels["rollout"][map_idx]
    cap_t = np.concatenate([np.arange(len(r["frames"])) for r in rollouts])[map_idx]
    return [
        f"rollout {r}, decision {t}: {'curve' if c else 'straight'}, speed {s:.0f}"
        for r, t, c, s in zip(cap_r, cap_t, labels["curve"][map_idx], labels["speed"][map_idx])
    ]


def vaegan_map_html(
    points, frames, rollouts, labels: Mapping[str, np.ndarray], map_idx, max_points: int
) -> str:
    """The VAE/GAN's t-SNE map ``points`` of the held-out frames ``map_idx`` of ``rollouts``
    (``frames``, those frames) as an interactive HTML figure: hovering over a point shows its
    frame and :func:`map_captions`' caption (at most ``max_points`` points)."""
    from thesis_rl.representation import latent_probes as lp

    return lp.interactive_map_html(
        points,
        frames,
        labels["curve"][map_idx],
        captions=map_captions(rollouts, labels, map_idx),
        title="VAE/GAN codes, t-SNE",
        max_points=max_points,
        element_id="carracing-vaegan-map",
    )


def fig_54(models, names: Mapping[str, str], latent_dim: int, seed: int = 5):
    """Fig. 5.4: sixteen codes drawn from the prior (the same for every model), decoded by each
    model of ``models``."""
    from thesis_rl.representation import generative as gen

    z_prior = np.random.default_rng(seed).standard_normal((16, latent_dim)).astype(np.float32)
    fig, axes = _plt().subplots(1, len(models), figsize=(4.3 * len(models), 4.4))
    for ax, (m, model) in zip(axes, models.items()):
        imgs = gen.decode(model.decoder, z_prior).transpose(0, 2, 3, 1)  # (16, 64, 64, 3)
        ax.imshow(tile_4x4(imgs))
        ax.set(title=names[m], xticks=[], yticks=[])
    fig.tight_layout()
    return fig


def fig_55(strip: Mapping[str, Sequence[np.ndarray]]):
    """Fig. 5.5: a forward model's open-loop strip (``latent_forward.prediction_strip``): the
    next frames, the decoded predicted codes and the decoded encoded codes, one column per
    step ahead."""
    rows = {
        "next frames (ground truth)": strip["truth"],
        "decoded predicted z'": strip["predicted"],
        "decoded encoded z'": strip["encoded"],
    }
    kk = len(strip["truth"])
    fig, axes = _plt().subplots(3, kk, figsize=(1.2 * kk, 4.0), squeeze=False)
    for r, (title, imgs) in enumerate(rows.items()):
        for c in range(kk):
            axes[r, c].imshow(imgs[c])
            axes[r, c].set_xticks([]), axes[r, c].set_yticks([])
            if r == 0:
                axes[r, c].set_title(f"t+{c + 1}", fontsize=8)
        axes[r, 0].set_ylabel(title, fontsize=7)
    fig.tight_layout()
    return fig


def forward_table(fw_errors, fw_ratio, horizons: Sequence[int], cfg):
    """Fig. 5.5's forward model against copy-last, one row per (codes, horizon), and the values
    the prose quotes: each ratio's three numbers, the longest horizon's ratio and the model's
    training sizes (``cfg``, a ``ForwardConfig``). Returns ``(table, values)``."""
    import pandas as pd

    from thesis_rl.repro import report

    rows = [
        {
            "codes": name,
            "horizon k": k,
            "model MSE": x[:, 0].mean(),
            "copy-last MSE": x[:, 1].mean(),
            "model / copy-last [95 % CI]": str(fw_ratio[(name, k)]),
            "test rollouts": len(x),
        }
        for (name, k), x in fw_errors.items()
    ]
    values: dict[str, Any] = {}
    for name, key in (("VAE/GAN", "vaegan"), ("VAE", "vae")):
        for k in horizons:
            values |= report.estimate_fields(f"fw_{key}_k{k}", fw_ratio[(name, k)])
        # the longest horizon's ratio alone, as the findings quote it
        values[f"fw_{key}_kmax"] = float(fw_ratio[(name, max(horizons))].value)
    values |= {
        "fw_kmax": int(max(horizons)),
        "fw_steps": int(cfg.total_steps),
        "fw_batch": int(cfg.minibatch_size),
        "fw_seq": int(cfg.seq_len),
    }
    return pd.DataFrame(rows).round(4), values


def budget_curves(budget: Mapping[str, Any]):
    """The budget runs' learning curves: each run's return (trailing mean of 100 episodes)
    against the decisions, in thousands."""
    import pandas as pd

    fig, ax = _plt().subplots(figsize=(7, 3.2), facecolor="white")
    for name, run in budget.items():
        ret = pd.Series(run.table["return"]).rolling(100, min_periods=1).mean()
        ax.plot(np.asarray(run.table["end_step"]) / 1e3, ret, label=name)
    ax.set(xlabel="decisions (thousands)", ylabel="return, trailing mean of 100")
    ax.grid(alpha=0.3)
    if budget:
        ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def strip_55(forward, decoder, codes, actions, rollouts, test, context: int, horizons):
    """Fig. 5.5's strip (``latent_forward.prediction_strip``) on the first test rollout long
    enough for ``context`` true codes and the longest of ``horizons``, from a third of the way
    in: the forward model's open-loop predictions of the next codes, decoded by ``decoder``."""
    from thesis_rl.representation import latent_forward as lf

    k = max(horizons)
    r = next(int(i) for i in test if len(actions[i]) >= context + k)
    t = min(max(context - 1, len(actions[r]) // 3), len(actions[r]) - k)
    return lf.prediction_strip(
        forward, decoder, codes[r], actions[r], rollouts[r]["frames"], t=t, k=k, context=context
    )
