"""dSprites (Matthey et al. 2017), generated: 64x64 binary images of one sprite from its factor
grid.

The thesis (Section 4.3.2, "Disentanglement Measure") trains VAE and VAE/GAN on
dSprites and scores them with the classifier metric of Higgins et al. (2017).
The original file cannot be downloaded here, so :class:`DSprites` renders the
images from the same factor grid, on demand and vectorised (the 737,280-image
set is never materialised). :class:`DSpritesNpz` reads the original
``dsprites_ndarray_co1sh3sc6or40x32y32_64x64.npz`` for users who have it, and
both expose the same interface (``factor_sizes``, ``sample_factors``,
``images``), so the metrics of :mod:`thesis_rl.representation.disentanglement` accept either.

The factor grid is the original's (colour, constant, is left out)::

    shape        3   square, ellipse, heart      (class index 0, 1, 2)
    scale        6   linspace(0.5, 1, 6)
    orientation 40   linspace(0, 2*pi, 40)       (0 and 2*pi both present, as in the original)
    position x  32   linspace(0, 1, 32)
    position y  32   linspace(0, 1, 32)          -> 3*6*40*32*32 = 737,280 combinations

How the rasteriser matches the original, and where it may differ
-----------------------------------------------------------------
- Pixels are filled when their *centre* lies inside the sprite (binary, no
  anti-aliasing), white (1) on black (0), as in the original's binary images.
- Size: at scale 1 the square's side is ``2 * HALF_SIZE = 20`` px, and every
  sprite is drawn relative to that half-size; the ellipse has semi-axes
  (1, 0.5) x half-size, the heart fits the same box as the square. The
  original's exact pixel sizes are not published; ours are read off its images
  by eye (a square at scale 1 covers about a third of the width) and may
  differ by a pixel or two.
- Position: the sprite centre moves over ``[MARGIN, 64 - MARGIN]`` px with
  ``MARGIN = 10`` (x to the right, y downwards); rotated large sprites near the
  border are clipped, as in the original.
- Rotation is about the sprite's centre (the centre of its bounding box; for
  the heart this is slightly above its area centroid), anticlockwise on the
  screen. The angle is reduced modulo 2*pi before rendering, so orientation 0
  and 2*pi give the identical image. As in the original, the range is 2*pi for
  every shape, so the square repeats every 10 steps and the ellipse every 20:
  orientation is not identifiable from the image alone for those shapes.
- Heart: the implicit curve ``(x^2 + y^2 - 1)^3 - x^2 y^3 <= 0``, scaled into
  the unit box and pointing down at orientation 0. It is mirror symmetric
  about its vertical axis only (the original's heart is too); its exact
  outline differs from the original's hand-drawn sprite.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

FACTOR_NAMES: tuple[str, ...] = ("shape", "scale", "orientation", "x", "y")
FACTOR_SIZES: tuple[int, ...] = (3, 6, 40, 32, 32)
SHAPE_NAMES: tuple[str, ...] = ("square", "ellipse", "heart")
IMAGE_SIZE = 64
HALF_SIZE = 10.0  # px, half the square's side at scale 1
MARGIN = 10.0  # px, centre range is [MARGIN, IMAGE_SIZE - MARGIN]
NPZ_NAME = "dsprites_ndarray_co1sh3sc6or40x32y32_64x64.npz"
NPZ_ENV_VAR = "THESIS_RL_DSPRITES_NPZ"

# The heart curve (x^2+y^2-1)^3 - x^2 y^3 = 0 spans x in [-1.139, 1.139], y in [-1, 1.236]:
_HEART_HALF_W, _HEART_Y_MID, _HEART_HALF_H = 1.139, 0.118, 1.118


def factor_values() -> dict[str, np.ndarray]:
    """The value of each class index of each factor (the original's ``latents_values`` columns)."""
    return {
        "shape": np.arange(1.0, 4.0),  # the original stores shape as 1, 2, 3
        "scale": np.linspace(0.5, 1.0, 6),
        "orientation": np.linspace(0.0, 2 * np.pi, 40),
        "x": np.linspace(0.0, 1.0, 32),
        "y": np.linspace(0.0, 1.0, 32),
    }


def check_factors(classes: np.ndarray, sizes: tuple[int, ...] = FACTOR_SIZES) -> np.ndarray:
    """``classes`` as an int64 array (N, 5) of class indices, or ``ValueError`` saying what is
    wrong."""
    c = np.asarray(classes)
    if c.ndim != 2 or c.shape[1] != len(sizes):
        raise ValueError(
            f"factor classes must have shape (N, {len(sizes)}) for {FACTOR_NAMES}, got {c.shape}"
        )
    if c.size and not np.issubdtype(c.dtype, np.integer):
        raise ValueError(f"factor classes must be integer class indices, got dtype {c.dtype}")
    c = c.astype(np.int64)
    for j, (name, n) in enumerate(zip(FACTOR_NAMES, sizes)):
        bad = (c[:, j] < 0) | (c[:, j] >= n)
        if bad.any():
            raise ValueError(
                f"factor {name!r} (column {j}) has class index {c[bad, j][0]} "
                f"out of range 0..{n - 1}"
            )
    return c


def sample_uniform_factors(
    n: int, rng: np.random.Generator, sizes: tuple[int, ...] = FACTOR_SIZES
) -> np.ndarray:
    """``n`` factor combinations drawn uniformly from the grid: int64 (n, 5)."""
    if n < 0:
        raise ValueError(f"number of samples must be >= 0, got {n}")
    return np.stack([rng.integers(0, k, size=n) for k in sizes], axis=1).astype(np.int64)


def render(classes: np.ndarray, chunk: int = 1024) -> np.ndarray:
    """Rasterise factor class indices (N, 5) into binary images float32 (N, 1, 64, 64)."""
    c = check_factors(classes)
    vals = factor_values()
    out = np.empty((len(c), 1, IMAGE_SIZE, IMAGE_SIZE), dtype=np.float32)
    grid = np.arange(IMAGE_SIZE, dtype=np.float32) + 0.5  # pixel centres
    for s in range(0, len(c), chunk):
        b = c[s : s + chunk]
        half = (HALF_SIZE * vals["scale"][b[:, 1]]).astype(np.float32)  # (B,)
        theta = np.mod(vals["orientation"][b[:, 2]], 2 * np.pi)  # 2*pi -> exactly 0
        cx = (MARGIN + vals["x"][b[:, 3]] * (IMAGE_SIZE - 2 * MARGIN)).astype(np.float32)  # (B,)
        cy = (MARGIN + vals["y"][b[:, 4]] * (IMAGE_SIZE - 2 * MARGIN)).astype(np.float32)
        dx = grid[None, None, :] - cx[:, None, None]  # (B, 1, W)
        dy = grid[None, :, None] - cy[:, None, None]  # (B, H, 1)
        cos = np.cos(theta).astype(np.float32)[:, None, None]
        sin = np.sin(theta).astype(np.float32)[:, None, None]
        # rotate the pixel into the sprite's frame (anticlockwise on screen, y down), unit box
        u = (cos * dx - sin * dy) / half[:, None, None]  # (B, H, W)
        v = (sin * dx + cos * dy) / half[:, None, None]
        img = np.empty(u.shape, dtype=bool)
        for k in range(3):  # evaluate each image's own outline only
            i = b[:, 0] == k
            uk, vk = u[i], v[i]
            if k == 0:  # square: the unit box
                img[i] = (np.abs(uk) <= 1) & (np.abs(vk) <= 1)
            elif k == 1:  # ellipse: semi-axes 1 and 0.5
                img[i] = uk**2 + (vk / 0.5) ** 2 <= 1
            else:  # heart, in the maths frame (y up), tip down on screen
                hx, hy = uk * _HEART_HALF_W, _HEART_Y_MID - vk * _HEART_HALF_H
                img[i] = (hx**2 + hy**2 - 1) ** 3 - hx**2 * hy**3 <= 0
        out[s : s + chunk, 0] = img
    return out


@dataclass(frozen=True)
class DSprites:
    """The generated dSprites set: sample factors, render images (nothing is stored)."""

    factor_sizes: tuple[int, ...] = FACTOR_SIZES
    factor_names: tuple[str, ...] = FACTOR_NAMES

    def __len__(self) -> int:
        return int(np.prod(self.factor_sizes))

    def sample_factors(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """``n`` uniform factor combinations, int64 (n, 5)."""
        return sample_uniform_factors(n, rng, self.factor_sizes)

    def images(self, classes: np.ndarray) -> np.ndarray:
        """Images of the given factor class indices, float32 (N, 1, 64, 64)."""
        return render(classes)

    def sample(self, n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """``n`` random images and their factors: ((n, 1, 64, 64), (n, 5))."""
        f = self.sample_factors(n, rng)
        return self.images(f), f


class DSpritesNpz:
    """The original ``dsprites_ndarray_co1sh3sc6or40x32y32_64x64.npz``, with :class:`DSprites`'s
    interface.

    ``path`` defaults to ``$THESIS_RL_DSPRITES_NPZ``. The file needs ``imgs``
    (N, 64, 64) and ``latents_classes`` (N, 6: colour, shape, scale,
    orientation, x, y); a subset of the grid is accepted (the sampler then
    draws only among the rows present), which is how the tests check it.
    """

    def __init__(self, path: str | os.PathLike | None = None):
        path = path if path is not None else os.environ.get(NPZ_ENV_VAR)
        if not path:
            raise ValueError(
                f"no dSprites file given: pass a path or set {NPZ_ENV_VAR} "
                f"to the {NPZ_NAME} you have"
            )
        self.path = Path(path)
        if not self.path.is_file():
            raise ValueError(f"{self.path}: no such file (expected the original {NPZ_NAME})")
        with np.load(self.path, allow_pickle=False) as z:
            missing = [k for k in ("imgs", "latents_classes") if k not in z.files]
            if missing:
                raise ValueError(f"{self.path}: missing array(s) {missing}; has {z.files}")
            imgs, lat = z["imgs"], z["latents_classes"]
        if imgs.ndim != 3 or imgs.shape[1:] != (IMAGE_SIZE, IMAGE_SIZE):
            raise ValueError(f"{self.path}: imgs must have shape (N, 64, 64), got {imgs.shape}")
        if lat.shape != (len(imgs), 6):
            raise ValueError(
                f"{self.path}: latents_classes must have shape ({len(imgs)}, 6), got {lat.shape}"
            )
        self.factor_sizes, self.factor_names = FACTOR_SIZES, FACTOR_NAMES
        self._imgs = imgs
        self._classes = check_factors(lat[:, 1:].astype(np.int64))  # drop the constant colour
        keys = self._flat(self._classes)
        self._order = np.argsort(keys, kind="stable")
        self._keys = keys[self._order]

    @staticmethod
    def _flat(c: np.ndarray) -> np.ndarray:
        return np.ravel_multi_index(tuple(c.T), FACTOR_SIZES)

    def __len__(self) -> int:
        return len(self._imgs)

    def sample_factors(self, n: int, rng: np.random.Generator) -> np.ndarray:
        if n < 0:
            raise ValueError(f"number of samples must be >= 0, got {n}")
        return self._classes[rng.integers(0, len(self._classes), size=n)]

    def images(self, classes: np.ndarray) -> np.ndarray:
        keys = self._flat(check_factors(classes))
        pos = np.clip(np.searchsorted(self._keys, keys), 0, len(self._keys) - 1)
        absent = self._keys[pos] != keys
        if absent.any():
            raise ValueError(
                f"{self.path}: factor combination {np.asarray(classes)[absent][0]} "
                "is not in the file"
            )
        return self._imgs[self._order[pos]][:, None].astype(np.float32)

    def sample(self, n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        f = self.sample_factors(n, rng)
        return self.images(f), f
