"""Reconstruction quality that per-pixel noise cannot fool (Fig. 4.4's "sharper").

The variance of the Laplacian (:func:`laplacian_variance`)
rises with edges *and* with noise: a reconstruction covered in coloured speckle scores as
"sharp" as one with crisp edges. Three measures separate the two, each per frame, on images
(N, S, S, 3) uint8 or float in [0, 1]:

- **edge fidelity** (:func:`edge_fidelity`): at the original's strongest edges, the gradient of
  the reconstruction *along the original's gradient direction*, relative to the original's
  gradient there. 1: the edges are as steep as the original's; below 1: blurred. Noise adds
  gradients in random directions, which average out in the projection, so it cannot raise it.
- **speckle** (:func:`speckle`): the energy a 3 x 3 median filter removes (per channel). Edges
  and texture survive a median filter; isolated per-pixel noise does not. Compared with the
  originals' own.
- **flat noise** (:func:`flat_noise`): the Laplacian energy of the reconstruction on the pixels
  where the original is flat (its weakest gradients), where a faithful reconstruction has none.

:func:`reconstruction_scores` gives Fig. 4.4's "both reconstruct equally well" and the Laplacian
reading of "the adversarial loss provides sharp reconstruction" per frame: pixel MSE and the
sharpness ratio (:func:`laplacian_variance` of the reconstruction over that of the original).
"""

from __future__ import annotations

import numpy as np

EDGE_QUANTILE = 0.9
"""Edge pixels: the original's gradient magnitude in its top 10 % (per frame)."""
FLAT_QUANTILE = 0.5
"""Flat pixels: the original's gradient magnitude in its bottom half (per frame)."""


def _float(images: np.ndarray) -> np.ndarray:
    x = np.asarray(images)
    if x.ndim != 4 or x.shape[-1] != 3 or min(x.shape[1:3]) < 3:
        raise ValueError(f"images must be (N, S, S, 3) with S >= 3, got shape {x.shape}")
    return x.astype(np.float64) / (255.0 if x.dtype == np.uint8 else 1.0)


def _pair(frames: np.ndarray, reconstructions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    f, r = _float(frames), _float(reconstructions)
    if f.shape != r.shape:
        raise ValueError(f"frames {f.shape} and reconstructions {r.shape} differ in shape")
    return f, r


def _gradients(grey: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Sobel derivatives (N, S, S) along rows and columns of grey images (N, S, S)."""
    from scipy import ndimage

    gy = ndimage.sobel(grey, axis=1, mode="nearest")
    gx = ndimage.sobel(grey, axis=2, mode="nearest")
    return gy, gx


def _laplacian(grey: np.ndarray) -> np.ndarray:
    from scipy import ndimage

    return np.stack([ndimage.laplace(g, mode="nearest") for g in grey])


def _masks(grey: np.ndarray, q: float, top: bool) -> np.ndarray:
    gy, gx = _gradients(grey)
    mag = np.hypot(gy, gx).reshape(len(grey), -1)
    cut = np.quantile(mag, q, axis=1, keepdims=True)
    return (mag >= cut) if top else (mag <= cut)


def edge_fidelity(
    frames: np.ndarray, reconstructions: np.ndarray, quantile: float = EDGE_QUANTILE
) -> np.ndarray:
    """Per frame (N,): mean over the original's edge pixels of the reconstruction's gradient
    projected on the original's unit gradient, over the original's mean gradient magnitude there
    (grey images, Sobel)."""
    f, r = _pair(frames, reconstructions)
    gf, gr = f.mean(-1), r.mean(-1)
    fy, fx = _gradients(gf)
    ry, rx = _gradients(gr)
    mag = np.hypot(fy, fx)
    n = len(f)
    edge = _masks(gf, quantile, top=True)
    mag, fy, fx, ry, rx = (a.reshape(n, -1) for a in (mag, fy, fx, ry, rx))
    with np.errstate(invalid="ignore", divide="ignore"):
        along = (ry * fy + rx * fx) / np.where(mag > 0, mag, np.nan)
    out = np.empty(n)
    for i in range(n):
        m = edge[i] & (mag[i] > 0)
        out[i] = along[i, m].mean() / mag[i, m].mean() if m.any() else np.nan
    return out


def speckle(images: np.ndarray) -> np.ndarray:
    """Per image (N,): the mean squared difference between the image and its 3 x 3 median
    filter, per channel (what the median filter removes)."""
    from scipy import ndimage

    x = _float(images)
    med = ndimage.median_filter(x, size=(1, 3, 3, 1), mode="nearest")
    return ((x - med) ** 2).reshape(len(x), -1).mean(1)


def flat_noise(
    frames: np.ndarray, reconstructions: np.ndarray, quantile: float = FLAT_QUANTILE
) -> np.ndarray:
    """Per frame (N,): the mean squared Laplacian of the reconstruction (grey) on the pixels where
    the original's gradient magnitude is in its lowest ``quantile``."""
    f, r = _pair(frames, reconstructions)
    flat = _masks(f.mean(-1), quantile, top=False)
    lap = _laplacian(r.mean(-1)).reshape(len(r), -1) ** 2
    return np.asarray([lap[i, flat[i]].mean() for i in range(len(r))])


def quality_scores(frames: np.ndarray, reconstructions: np.ndarray) -> dict[str, np.ndarray]:
    """The three measures per frame, with the speckle of the originals beside the
    reconstructions' (``speckle_ratio`` = reconstruction's / original's; at most about 2 for a
    reconstruction whose noise does not exceed the frames' own texture)."""
    sp_f, sp_r = speckle(frames), speckle(reconstructions)
    with np.errstate(invalid="ignore", divide="ignore"):
        ratio = sp_r / sp_f
    return {
        "edge_fidelity": edge_fidelity(frames, reconstructions),
        "speckle_original": sp_f,
        "speckle_reconstruction": sp_r,
        "speckle_ratio": ratio,
        "flat_noise": flat_noise(frames, reconstructions),
    }


def summary(frames: np.ndarray, reconstructions: np.ndarray) -> dict[str, float]:
    """One model's reconstructions of ``frames`` in four numbers: the pixel MSE over that of
    the mean frame (below 1: the code carries the image), the speckle ratio (mean speckle of
    the reconstructions over the frames'), the edge fidelity and the flat noise (means over
    frames). Both arrays (N, H, W, C) in [0, 1]."""
    f, r = (np.asarray(a, dtype=np.float64) for a in (frames, reconstructions))
    q = quality_scores(f, r)
    return {
        "mse_ratio": float(((r - f) ** 2).mean() / ((f.mean(0) - f) ** 2).mean()),
        "speckle_ratio": float(
            np.nanmean(q["speckle_reconstruction"]) / np.nanmean(q["speckle_original"])
        ),
        "edge_fidelity": float(np.nanmean(q["edge_fidelity"])),
        "flat_noise": float(np.mean(q["flat_noise"])),
    }


# ======================================================================= pixel error, Laplacian
def laplacian_variance(images: np.ndarray) -> np.ndarray:
    """Sharpness of each image: the variance of its discrete Laplacian (N,) float64 (ours, a
    standard focus measure).

    ``images`` (N, S, S, 3) uint8 or float in [0, 1] (uint8 is divided by 255); the Laplacian
    4 x[i, j] - x[i-1, j] - x[i+1, j] - x[i, j-1] - x[i, j+1] of the grey image (channel mean) on
    the interior pixels. Blur lowers it; edges and texture raise it.
    """
    x = np.asarray(images)
    if x.ndim != 4 or x.shape[-1] != 3 or min(x.shape[1:3]) < 3:
        raise ValueError(f"images must be (N, S, S, 3) with S >= 3, got shape {x.shape}")
    x = x.astype(np.float64) / (255.0 if x.dtype == np.uint8 else 1.0)
    g = x.mean(-1)  # (N, S, S)
    lap = 4 * g[:, 1:-1, 1:-1] - g[:, :-2, 1:-1] - g[:, 2:, 1:-1] - g[:, 1:-1, :-2] - g[:, 1:-1, 2:]
    return lap.reshape(len(g), -1).var(1)


def reconstruction_scores(frames: np.ndarray, reconstructions: np.ndarray) -> dict[str, np.ndarray]:
    """Per-frame quality of reconstructions: ``mse`` (pixel MSE, intensities in [0, 1]) and
    ``sharpness``.

    ``frames`` (N, S, S, 3) uint8 originals, ``reconstructions`` the same shape (uint8, or float in
    [0, 1]). ``sharpness`` is :func:`laplacian_variance` of the reconstruction divided by that of
    the original (1: as sharp as the frame; below 1: blurred); ``lap_original`` and
    ``lap_reconstruction`` are the two variances. All (N,) float64.
    """
    frames, rec = np.asarray(frames), np.asarray(reconstructions)
    if frames.shape != rec.shape:
        raise ValueError(
            "need one reconstruction per frame of the same shape, "
            f"got {frames.shape} and {rec.shape}"
        )
    to01 = lambda a: a.astype(np.float64) / (255.0 if a.dtype == np.uint8 else 1.0)  # noqa: E731
    mse = ((to01(frames) - to01(rec)) ** 2).reshape(len(frames), -1).mean(1)
    lo, lr = laplacian_variance(frames), laplacian_variance(rec)
    return {
        "mse": mse,
        "sharpness": lr / np.maximum(lo, 1e-12),
        "lap_original": lo,
        "lap_reconstruction": lr,
    }
