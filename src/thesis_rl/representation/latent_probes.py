"""What the CarRacing codes know, and the t-SNE maps of §4.3.1 (Figs. 4.5, 4.6), measured.

§4.3.1 reads the t-SNE map of the VAE/GAN codes as showing "some clear clusters, such as
corner images at the bottom left cluster or straight courses at the upper left part", and
hypothesises that RL agents benefit from this separation. The thesis judges the maps by eye.
Here the claims become numbers, against ground truth stored with every frame
(:func:`thesis_rl.representation.carracing.car_state`):

- :func:`frame_labels` -- per frame: curve ahead vs straight (``|curvature_ahead| >``
  ``carracing.CURVE_THRESHOLD``), on / off the road, speed, heading
  error.
- :func:`probe` / :func:`probe_all` -- how well each label can be read from the codes
  Z (N, d): k-nearest-neighbour and linear probes (logistic regression for the binary labels,
  ridge regression R^2 for the continuous ones), trained and tested on disjoint rollouts
  (:func:`split_by_rollout`), so that neighbouring frames of one drive cannot carry a label
  from the training set into the test set.
- :func:`pixel_thumbnails` -- the trivial baseline a code must beat: each frame averaged down to
  8 x 8 x 3 = 192 numbers (``REPRODUCTION.md``: a probe's label must not be readable from raw
  pixels already); :func:`consecutive_pairs` -- codes of frames t and t + 1 side by side, from
  which motion (speed) can be read where one frame shows none.
- :func:`kl_per_dimension` -- how much of its 16-d code an encoder uses: the KL divergence of
  q(z_j | x) from the prior per latent dimension, averaged over frames (dimensions above
  :data:`ACTIVE_KL` nats are "active").
- reconstructions (Fig. 4.4) are measured in :mod:`thesis_rl.representation.image_quality`.
- :func:`map_quality` -- the clusters of a 2-d map against a label: silhouette and k-NN
  accuracy in the map itself.
- :func:`tsne_map` -- the 2-d map (openTSNE; the ``tsne`` extra), deterministic given a seed;
  :func:`thumbnail_plot` draws it with frame thumbnails as Figs. 4.5-4.6 do;
  :func:`interactive_map_html` writes a self-contained page fragment where hovering over a
  point shows its frame.
"""

from __future__ import annotations

import base64
import html
import io
import json
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from thesis_rl.representation import carracing as cr

BINARY_LABELS = ("curve", "on_road")
"""labels probed by classification (accuracy)"""
CONTINUOUS_LABELS = ("speed", "heading_error", "curvature_ahead")
"""labels probed by regression (R^2)"""


# ============================================================================ labels and splits
def frame_labels(rollouts: Sequence[Mapping[str, np.ndarray]]) -> dict[str, np.ndarray]:
    """Ground truth of every frame of ``rollouts`` (shards of
    :func:`thesis_rl.representation.carracing.load_rollouts`).

    Returns (N,) arrays, N the total number of frames, in the order of the rollouts' frames:
    ``curve`` (bool: the road ahead turns by more than ``CURVE_THRESHOLD`` radians), ``on_road``
    (bool: a wheel touches the road), ``speed``, ``heading_error``, ``curvature_ahead`` (float:
    the signed turn of the road ahead, radians) and ``rollout`` (int:
    the rollout's position in ``rollouts``, the groups of :func:`split_by_rollout`).
    """
    if not rollouts:
        raise ValueError("frame_labels needs at least one rollout")
    cat = lambda k: np.concatenate([np.asarray(r[k]) for r in rollouts])  # noqa: E731
    return {
        "curve": np.abs(cat("curvature_ahead")) > cr.CURVE_THRESHOLD,
        "on_road": cat("wheels_on_road") > 0,
        "speed": cat("speed").astype(np.float64),
        "heading_error": cat("heading_error").astype(np.float64),
        "curvature_ahead": cat("curvature_ahead").astype(np.float64),
        "rollout": np.concatenate([np.full(len(r["frames"]), i) for i, r in enumerate(rollouts)]),
    }


def split_by_rollout(
    groups: np.ndarray, test_fraction: float = 0.3, seed: int = 0
) -> tuple[np.ndarray, np.ndarray]:
    """Indices (train, test) of the rows of ``groups`` (N,), whole groups on one side; deterministic
    given ``seed``.

    A random ``test_fraction`` of the distinct groups (at least one, and at least one left for
    training) goes to the test side.
    """
    groups = np.asarray(groups)
    ids = np.unique(groups)
    if len(ids) < 2:
        raise ValueError(f"need at least 2 rollouts to split train from test, got {len(ids)}")
    if not 0 < test_fraction < 1:
        raise ValueError(f"test_fraction must be in (0, 1), got {test_fraction}")
    n_test = min(len(ids) - 1, max(1, int(round(test_fraction * len(ids)))))
    test_ids = np.random.default_rng(seed).permutation(ids)[:n_test]
    is_test = np.isin(groups, test_ids)
    return np.flatnonzero(~is_test), np.flatnonzero(is_test)


# ============================================================================ baselines and pairs
THUMBNAIL_SIZE = 8
"""side of the raw-pixel baseline: 8 x 8 x 3 = 192 numbers per frame (ours)"""


def pixel_thumbnails(frames: np.ndarray, size: int = THUMBNAIL_SIZE) -> np.ndarray:
    """Frames (N, S, S, 3) uint8 (or float in [0, 1]) -> (N, size * size * 3) float64 in [0, 1]:
    each frame averaged over blocks of (S / size) x (S / size) pixels per channel, flattened.

    The raw-pixel baseline of the probes: a code that reads a label no better than this thumbnail
    has learned nothing about it that the pixels did not already show.
    """
    x = np.asarray(frames)
    if x.ndim != 4 or x.shape[-1] != 3 or x.shape[1] != x.shape[2]:
        raise ValueError(f"frames must be (N, S, S, 3), got shape {x.shape}")
    if size < 1 or x.shape[1] % size:
        raise ValueError(f"the frame side {x.shape[1]} must be a multiple of size={size}")
    x = x.astype(np.float64) / (255.0 if x.dtype == np.uint8 else 1.0)
    b = x.shape[1] // size
    blocks = x.reshape(len(x), size, b, size, b, 3).mean((2, 4))  # (N, size, size, 3)
    return blocks.reshape(len(x), -1)


def consecutive_pairs(codes: Sequence[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """:func:`consecutive_stacks` of two frames: rows [z_t, z_t+1]."""
    return consecutive_stacks(codes, 2)


def consecutive_stacks(codes: Sequence[np.ndarray], k: int) -> tuple[np.ndarray, np.ndarray]:
    """Codes of ``k`` consecutive frames side by side, within each rollout.

    ``codes``: one (T_i, d) array per rollout (as :func:`encode_rollouts` returns). Returns
    ``stacks`` (sum of (T_i - k + 1), k d), the row [z_t, ..., z_t+k-1], and ``first`` (same
    length), the index of frame t among all frames of the rollouts concatenated (the order of
    :func:`frame_labels`), so that ``labels[key][first + j]`` is the label of the stack's
    frame j.
    """
    if not len(codes):
        raise ValueError("consecutive_stacks needs at least one rollout")
    if k < 1:
        raise ValueError(f"k must be >= 1, got {k}")
    stacks, first, start = [], [], 0
    for z in codes:
        z = np.asarray(z)
        if z.ndim != 2:
            raise ValueError(f"each rollout's codes must be (T, d), got shape {z.shape}")
        n = max(len(z) - k + 1, 0)
        stacks.append(np.concatenate([z[j : j + n] for j in range(k)], axis=1)[:n])
        first.append(start + np.arange(n))
        start += len(z)
    return np.concatenate(stacks), np.concatenate(first)


ACTIVE_KL = 0.01
"""a latent dimension is active when its mean KL from the prior exceeds this many nats (ours)"""


def kl_per_dimension(encoder: Any, frames: np.ndarray, batch: int = 500) -> np.ndarray:
    """Mean over ``frames`` (N, 64, 64, 3) uint8 of KL(q(z_j | x) || N(0, 1)) for each latent
    dimension j, in nats: (d,) float64.

    Per frame and dimension 0.5 (mu^2 + sigma^2 - 1 - log sigma^2) (Kingma & Welling 2013,
    Appendix B); summed over j it is the KL term of the VAE loss
    (:func:`thesis_rl.representation.generative.kl_divergence`). A dimension the encoder ignores
    has mu = 0 and sigma = 1 for every frame and scores 0. ``encoder``: a
    :class:`thesis_rl.representation.generative.Encoder` with 3 channels.
    """
    import torch

    frames = np.asarray(frames)
    if not len(frames):
        raise ValueError("kl_per_dimension needs at least one frame")
    encoder.eval()
    total = None
    with torch.no_grad():
        for i in range(0, len(frames), batch):
            x = cr.to_model_input(frames[i : i + batch])  # (n, 3, 64, 64) float32
            mu, logvar = encoder(torch.from_numpy(x))  # (n, d) each
            kl = 0.5 * (mu.pow(2) + logvar.exp() - 1.0 - logvar)  # (n, d)
            part = kl.double().sum(0).numpy()
            total = part if total is None else total + part
    return total / len(frames)


# ============================================================================ probes
def _check(
    z: np.ndarray, y: np.ndarray, groups: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    z = np.asarray(z, dtype=np.float64)
    y, groups = np.asarray(y), np.asarray(groups)
    if z.ndim != 2 or y.shape != (len(z),) or groups.shape != (len(z),):
        raise ValueError(
            "need codes (N, d), labels (N,) and rollout ids (N,); "
            f"got {z.shape}, {y.shape}, {groups.shape}"
        )
    if not np.all(np.isfinite(z)):
        raise ValueError("codes contain NaN or infinite values")
    return z, y, groups


def probe(
    z: np.ndarray,
    y: np.ndarray,
    groups: np.ndarray,
    *,
    kind: str,
    k: int = 10,
    seed: int = 0,
    test_fraction: float = 0.3,
) -> dict[str, float]:
    """How well the label ``y`` (N,) can be read from codes ``z`` (N, d), on rollouts not trained
    on.

    ``kind="binary"``: ``knn_accuracy`` (k nearest neighbours, majority vote), ``linear_accuracy``
    (logistic regression), their balanced accuracies, and ``chance`` (the test accuracy of always
    answering the training set's majority class). ``kind="continuous"``: ``knn_r2`` and
    ``linear_r2`` (ridge regression), test-set R^2 (0 = no better than the training mean). Codes
    are standardised with the training rows' mean and standard deviation.
    """
    from sklearn.linear_model import LogisticRegression, Ridge
    from sklearn.metrics import balanced_accuracy_score, r2_score
    from sklearn.neighbors import KNeighborsClassifier, KNeighborsRegressor

    z, y, groups = _check(z, y, groups)
    tr, te = split_by_rollout(groups, test_fraction, seed)
    mu, sd = z[tr].mean(0), z[tr].std(0) + 1e-8
    ztr, zte = (z[tr] - mu) / sd, (z[te] - mu) / sd
    kk = min(k, len(tr))
    if kind == "binary":
        y = y.astype(bool)
        if len(np.unique(y[tr])) < 2:
            raise ValueError(
                "the training rollouts hold only one class of this label; nothing to probe"
            )
        majority = bool(y[tr].mean() >= 0.5)
        out = {
            "chance": float(np.mean(y[te] == majority)),
            "n_train": float(len(tr)),
            "n_test": float(len(te)),
        }
        for name, clf in (
            ("knn", KNeighborsClassifier(kk)),
            ("linear", LogisticRegression(max_iter=1000)),
        ):
            pred = clf.fit(ztr, y[tr]).predict(zte)
            out[f"{name}_accuracy"] = float(np.mean(pred == y[te]))
            out[f"{name}_balanced_accuracy"] = float(balanced_accuracy_score(y[te], pred))
        return out
    if kind == "continuous":
        y = y.astype(np.float64)
        out = {"n_train": float(len(tr)), "n_test": float(len(te))}
        for name, reg in (("knn", KNeighborsRegressor(kk)), ("linear", Ridge(alpha=1.0))):
            out[f"{name}_r2"] = float(r2_score(y[te], reg.fit(ztr, y[tr]).predict(zte)))
        return out
    raise ValueError(f"kind must be 'binary' or 'continuous', got {kind!r}")


def probe_all(
    z: np.ndarray,
    labels: Mapping[str, np.ndarray],
    *,
    k: int = 10,
    seed: int = 0,
    test_fraction: float = 0.3,
) -> dict[str, dict[str, float]]:
    """:func:`probe` of every label of :func:`frame_labels` (binary and continuous) on codes ``z``
    (N, d).

    A binary label with one class only among the training rollouts (e.g. ``on_road`` when the car
    never leaves the road) gets NaN scores instead of an error."""
    out = {}
    for name in BINARY_LABELS + CONTINUOUS_LABELS:
        kind = "binary" if name in BINARY_LABELS else "continuous"
        try:
            out[name] = probe(
                z,
                labels[name],
                labels["rollout"],
                kind=kind,
                k=k,
                seed=seed,
                test_fraction=test_fraction,
            )
        except ValueError as exc:
            if "only one class" not in str(exc):
                raise
            nan = float("nan")
            out[name] = {
                key: nan
                for key in (
                    "chance",
                    "n_train",
                    "n_test",
                    "knn_accuracy",
                    "knn_balanced_accuracy",
                    "linear_accuracy",
                    "linear_balanced_accuracy",
                )
            }
    return out


def map_quality(
    y2: np.ndarray,
    label: np.ndarray,
    groups: np.ndarray,
    *,
    k: int = 10,
    seed: int = 0,
    test_fraction: float = 0.3,
    max_silhouette: int = 5000,
) -> dict[str, float]:
    """Do a 2-d map's clusters follow a binary ``label``? (the reading of Figs. 4.5-4.6, as numbers)

    - ``silhouette``: mean silhouette of the map's points grouped by the label (from -1 to 1; near
      0: the two classes are not separated; above about 0.25: visible clusters), on at most
      ``max_silhouette`` points drawn with ``seed``;
    - ``knn_accuracy`` (and ``chance``): k-NN accuracy of the label from map position, trained and
      tested on disjoint rollouts as in :func:`probe`.
    """
    from sklearn.metrics import silhouette_score

    y2, label, groups = _check(y2, label, groups)
    if y2.shape[1] != 2:
        raise ValueError(f"a map is (N, 2), got {y2.shape}")
    label = label.astype(bool)
    if label.all() or not label.any():
        raise ValueError("the label has one class only; a silhouette needs two")
    n = min(len(y2), max_silhouette)
    sil = silhouette_score(y2, label, sample_size=n if n < len(y2) else None, random_state=seed)
    p = probe(y2, label, groups, kind="binary", k=k, seed=seed, test_fraction=test_fraction)
    return {
        "silhouette": float(sil),
        "knn_accuracy": p["knn_accuracy"],
        "knn_balanced_accuracy": p["knn_balanced_accuracy"],
        "chance": p["chance"],
    }


# ============================================================================ t-SNE
def tsne_map(
    z: np.ndarray, seed: int = 0, *, perplexity: float = 30.0, n_iter: int = 500
) -> np.ndarray:
    """t-SNE (van der Maaten & Hinton 2008, as §4.3.1) of codes ``z`` (N, d) -> (N, 2) float64.

    openTSNE with PCA initialisation, one thread and ``random_state=seed``: the same seed and
    codes give the same map. Needs the ``tsne`` extra. The perplexity is capped below N / 3.
    """
    from thesis_rl.core.optional import require

    openTSNE = require("openTSNE", feature="t-SNE maps of latent codes")
    z = np.asarray(z, dtype=np.float64)
    if z.ndim != 2 or len(z) < 4:
        raise ValueError(f"need codes (N, d) with N >= 4, got shape {z.shape}")
    if not np.all(np.isfinite(z)):
        raise ValueError("codes contain NaN or infinite values")
    perp = min(perplexity, (len(z) - 1) / 3.0)
    tsne = openTSNE.TSNE(
        perplexity=perp,
        n_iter=n_iter,
        initialization="pca",
        random_state=int(seed),
        n_jobs=1,
        neighbors="exact" if len(z) < 1000 else "auto",
        negative_gradient_method="bh" if len(z) < 1000 else "fft",
        verbose=False,
    )
    return np.asarray(tsne.fit(z), dtype=np.float64)


def spread_sample(y2: np.ndarray, n: int, seed: int = 0) -> np.ndarray:
    """Indices of about ``n`` points spread over a 2-d map: one random point per occupied cell of a
    grid."""
    y2 = np.asarray(y2, dtype=np.float64)
    if y2.ndim != 2 or y2.shape[1] != 2:
        raise ValueError(f"a map is (N, 2), got {y2.shape}")
    rng = np.random.default_rng(seed)
    lo, hi = y2.min(0), y2.max(0)
    side = max(1, int(np.ceil(np.sqrt(n * 1.5))))  # more cells than points: some are empty
    cell = np.floor((y2 - lo) / np.maximum(hi - lo, 1e-12) * (side - 1e-9)).astype(int)
    key = cell[:, 0] * side + cell[:, 1]
    order = rng.permutation(len(y2))
    _, first = np.unique(key[order], return_index=True)
    picked = order[first]
    return np.sort(rng.permutation(picked)[:n])


def thumbnail_plot(
    y2: np.ndarray,
    frames: np.ndarray,
    label: np.ndarray | None = None,
    *,
    n_thumbnails: int = 40,
    zoom: float = 0.35,
    seed: int = 0,
    ax=None,
    label_names: tuple[str, str] = ("straight", "curve"),
):
    """A 2-d map as Figs. 4.5-4.6 draw it: every point, and frame thumbnails at a spread sample of
    them.

    ``y2`` (N, 2), ``frames`` (N, S, S, 3) uint8, ``label`` (N,) bool or None (colours the points).
    Returns the matplotlib Figure.
    """
    import matplotlib.pyplot as plt
    from matplotlib.offsetbox import AnnotationBbox, OffsetImage

    y2, frames = np.asarray(y2), np.asarray(frames)
    if y2.ndim != 2 or y2.shape[1] != 2 or len(frames) != len(y2):
        raise ValueError(f"need a map (N, 2) and N frames; got {y2.shape} and {frames.shape}")
    if ax is None:
        fig, ax = plt.subplots(figsize=(7, 7))
    else:
        fig = ax.figure
    if label is None:
        ax.scatter(y2[:, 0], y2[:, 1], s=3, c="0.5", lw=0)
    else:
        label = np.asarray(label, dtype=bool)
        for value, colour in ((False, "tab:blue"), (True, "tab:orange")):
            m = label == value
            ax.scatter(y2[m, 0], y2[m, 1], s=3, c=colour, lw=0, label=label_names[int(value)])
        ax.legend(loc="upper right", markerscale=4)
    for i in spread_sample(y2, n_thumbnails, seed):
        box = AnnotationBbox(OffsetImage(frames[i], zoom=zoom), y2[i], frameon=True, pad=0.1)
        ax.add_artist(box)
    ax.set_xticks([])
    ax.set_yticks([])
    return fig


# ============================================================================ interactive map
def png_data_uri(frame: np.ndarray) -> str:
    """A (S, S, 3) uint8 frame as a ``data:image/png;base64,...`` URI."""
    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(np.asarray(frame, dtype=np.uint8)).save(buf, format="PNG", optimize=True)
    return "data:image/png;base64," + base64.b64encode(buf.getvalue()).decode("ascii")


_MAP_JS = """(function () {
  var root = document.getElementById(%(id)s);
  var data = JSON.parse(root.querySelector("script[type='application/json']").textContent);
  var img = root.querySelector("img"), cap = root.querySelector(".tl-map-caption");
  function show(ev) {
    var i = ev.target.getAttribute("data-i");
    if (i === null) return;
    img.src = data.thumbs[+i];
    cap.textContent = data.captions[+i];
  }
  root.querySelector("svg").addEventListener("mouseover", show);
})();"""


def interactive_map_html(
    y2: np.ndarray,
    frames: np.ndarray,
    label: np.ndarray | None = None,
    *,
    captions: Sequence[str] | None = None,
    title: str = "",
    max_points: int = 600,
    seed: int = 0,
    element_id: str = "latent-map",
    size: int = 480,
    path: str | os.PathLike | None = None,
    label_names: tuple[str, str] = ("straight", "curve"),
) -> str:
    """A self-contained HTML fragment: the 2-d map as SVG points; hovering a point shows its frame.

    Plain SVG and a few lines of inline JavaScript, no library and no external resource (works
    offline; thumbnails are base64 PNG data URIs inside the fragment). At most ``max_points`` points
    (a spread sample drawn with ``seed``) keep the page small: about 3-6 KB per 64 x 64 thumbnail.
    The frame of the first point is shown until the pointer moves over another.
    ``element_id`` must be unique on its page. ``captions`` (N strings) are shown under the frame.
    Returns the fragment; also writes it as a whole HTML page to ``path`` if given.
    """
    y2, frames = np.asarray(y2, dtype=np.float64), np.asarray(frames)
    if y2.ndim != 2 or y2.shape[1] != 2 or len(frames) != len(y2) or len(y2) == 0:
        raise ValueError(
            f"need a map (N, 2) and N frames, N >= 1; got {y2.shape} and {frames.shape}"
        )
    if not element_id.replace("-", "").replace("_", "").isalnum():
        raise ValueError(f"element_id must be letters, digits, '-' or '_', got {element_id!r}")
    idx = spread_sample(y2, max_points, seed) if len(y2) > max_points else np.arange(len(y2))
    lo, hi = y2.min(0), y2.max(0)
    xy = 8 + (y2[idx] - lo) / np.maximum(hi - lo, 1e-12) * (size - 16)  # (n, 2) pixels
    lab = None if label is None else np.asarray(label, dtype=bool)[idx]
    colours = ("#1f77b4", "#ff7f0e")
    circles = []
    for j, (x, y) in enumerate(xy):
        c = colours[int(lab[j])] if lab is not None else "#777777"
        circles.append(
            f'<circle cx="{x:.1f}" cy="{size - y:.1f}" r="3.5" fill="{c}" fill-opacity="0.75" '
            f'data-i="{j}"/>'
        )
    caps = [str(captions[i]) if captions is not None else f"frame {i}" for i in idx]
    data = {"thumbs": [png_data_uri(frames[i]) for i in idx], "captions": caps}
    payload = json.dumps(data).replace("</", "<\\/")  # cannot close the script element early
    legend = ""
    if lab is not None:
        legend = " ".join(
            f'<span style="color:{colours[v]}">&#9679; {html.escape(label_names[v])}</span>'
            for v in (0, 1)
        )
    frag = (
        f'<div id="{element_id}" class="tl-map" '
        'style="display:flex;gap:16px;align-items:flex-start;flex-wrap:wrap">'
        f'<svg width="{size}" height="{size}" viewBox="0 0 {size} {size}" role="img" '
        f'aria-label="{html.escape(title or "2-d map of latent codes")}" '
        f'style="border:1px solid #ccc;background:#fff;cursor:crosshair">{"".join(circles)}</svg>'
        f'<div style="min-width:160px"><div style="font-weight:bold">{html.escape(title)}</div>'
        f"<div>{legend}</div><p>Hover over a point to see its frame.</p>"
        f'<img alt="frame under the pointer" width="128" height="128" src="{data["thumbs"][0]}" '
        f'style="image-rendering:pixelated;border:1px solid #ccc"/>'
        f'<div class="tl-map-caption">{html.escape(caps[0])}</div></div>'
        f'<script type="application/json">{payload}</script>'
        f"<script>{_MAP_JS % {'id': json.dumps(element_id)}}</script></div>"
    )
    if path is not None:
        from thesis_rl.core.results import atomic_write_text

        page = (
            '<!DOCTYPE html><html lang="en"><head><meta charset="utf-8">'
            f"<title>{html.escape(title or 'map')}"
            f"</title></head><body>{frag}</body></html>"
        )
        atomic_write_text(Path(path), page)
    return frag


def encode_rollouts(encoder: Any, rollouts: Sequence[Mapping[str, np.ndarray]]) -> list[np.ndarray]:
    """Codes of every frame of each rollout: a list of (T+1, d) float32 arrays.

    ``encoder``: a :class:`thesis_rl.representation.latent.PixelEncoder` (``encode_frames``) or
    :class:`thesis_rl.representation.latent_controls.StateEncoder` (``encode_states``, from the
    stored state arrays).
    """
    if hasattr(encoder, "encode_frames"):
        return [encoder.encode_frames(r["frames"]) for r in rollouts]
    if hasattr(encoder, "encode_states"):
        return [encoder.encode_states(r) for r in rollouts]
    raise TypeError(f"{type(encoder).__name__} has neither encode_frames nor encode_states")
