"""Generated dSprites: the factor grid, known renders, the 2*pi rotation, bad input, and the .npz
loader."""

import numpy as np
import pytest

from thesis_rl.representation.data import (
    FACTOR_NAMES,
    FACTOR_SIZES,
    DSprites,
    DSpritesNpz,
    factor_values,
)
from thesis_rl.representation.data.dsprites import HALF_SIZE, MARGIN, render


def test_factor_grid_is_the_original():
    assert FACTOR_NAMES == ("shape", "scale", "orientation", "x", "y")
    assert FACTOR_SIZES == (3, 6, 40, 32, 32)
    assert len(DSprites()) == 737_280
    v = factor_values()
    np.testing.assert_array_equal(v["shape"], [1.0, 2.0, 3.0])
    np.testing.assert_array_equal(v["scale"], np.linspace(0.5, 1, 6))
    np.testing.assert_array_equal(v["orientation"], np.linspace(0, 2 * np.pi, 40))
    np.testing.assert_array_equal(v["x"], np.linspace(0, 1, 32))
    np.testing.assert_array_equal(v["y"], np.linspace(0, 1, 32))


@pytest.mark.parametrize("scale_idx, side", [(5, 2 * HALF_SIZE), (0, HALF_SIZE)])
@pytest.mark.parametrize("xi, yi", [(16, 16), (3, 28)])
def test_square_has_expected_centroid_and_area(scale_idx, side, xi, yi):
    img = render(np.array([[0, scale_idx, 0, xi, yi]]))[0, 0]
    assert set(np.unique(img)) <= {0.0, 1.0}
    rows, cols = np.nonzero(img)
    assert (
        abs(len(rows) - side**2) <= 2 * side + 1
    )  # area up to one pixel row/column of rasterisation
    cx, cy = MARGIN + xi / 31 * (64 - 2 * MARGIN), MARGIN + yi / 31 * (64 - 2 * MARGIN)
    assert (
        abs(cols.mean() + 0.5 - cx) <= 0.5 and abs(rows.mean() + 0.5 - cy) <= 0.5
    )  # pixel centres at i+0.5


def test_shapes_differ_and_ellipse_is_smaller_than_square():
    imgs = render(np.array([[s, 5, 7, 16, 16] for s in range(3)]))
    areas = imgs.sum(axis=(1, 2, 3))
    assert (
        areas[1] < areas[2] < areas[0]
    )  # ellipse (pi/2 of the box) < heart < square (the full box)
    assert abs(areas[1] / areas[0] - np.pi / 8) < 0.05


def test_rotation_by_two_pi_returns_the_same_image():
    for shape in range(3):
        a, b = render(np.array([[shape, 3, 0, 10, 20], [shape, 3, 39, 10, 20]]))
        np.testing.assert_array_equal(a, b)
    # a quarter turn is not the identity for the ellipse and the heart (orientation 10 of 40 is
    # about 92 deg)
    e0, e10 = render(np.array([[1, 5, 0, 16, 16], [1, 5, 10, 16, 16]]))
    assert (e0 != e10).sum() > 50


def test_heart_is_mirror_symmetric_about_its_vertical_axis():
    # at x index 0 the centre lies on the pixel boundary 10.0, so the mirror image is exact
    img = render(np.array([[2, 5, 0, 0, 16]]))[0, 0]
    assert img.sum() > 200 and img[:, 20:].sum() == 0
    np.testing.assert_array_equal(img[:, :20], img[:, :20][:, ::-1])
    assert not np.array_equal(img, img[::-1])  # but not up-down symmetric: the tip points down


def test_sampling_is_seeded_and_uniform_on_the_grid():
    d = DSprites()
    x1, f1 = d.sample(64, np.random.default_rng(3))
    x2, f2 = d.sample(64, np.random.default_rng(3))
    np.testing.assert_array_equal(x1, x2)
    np.testing.assert_array_equal(f1, f2)
    assert x1.shape == (64, 1, 64, 64) and x1.dtype == np.float32
    f = d.sample_factors(20_000, np.random.default_rng(0))
    assert (f.min(0) == 0).all() and (f.max(0) == np.array(FACTOR_SIZES) - 1).all()


@pytest.mark.parametrize(
    "bad, match",
    [
        (np.array([[3, 0, 0, 0, 0]]), "shape"),
        (np.array([[0, 6, 0, 0, 0]]), "scale"),
        (np.array([[0, 0, 40, 0, 0]]), "orientation"),
        (np.array([[0, 0, 0, -1, 0]]), "'x'"),
        (np.array([[0, 0, 0, 0, 32]]), "'y'"),
        (np.zeros((2, 4), dtype=int), "shape \\(N, 5\\)"),
        (np.zeros((2, 5)) + 0.5, "integer"),
    ],
)
def test_bad_factors_raise_valueerror(bad, match):
    with pytest.raises(ValueError, match=match):
        DSprites().images(bad)


def _write_npz(path, classes5):
    lat = np.concatenate([np.zeros((len(classes5), 1), np.int64), classes5], axis=1)
    imgs = render(classes5)[:, 0].astype(np.uint8)
    np.savez(path, imgs=imgs, latents_classes=lat, latents_values=lat.astype(np.float64))
    return imgs


def test_npz_loader_reads_the_original_layout(tmp_path, monkeypatch):
    classes = DSprites().sample_factors(40, np.random.default_rng(1))
    classes = np.unique(classes, axis=0)
    imgs = _write_npz(tmp_path / "d.npz", classes)
    monkeypatch.setenv("THESIS_RL_DSPRITES_NPZ", str(tmp_path / "d.npz"))
    d = DSpritesNpz()
    assert len(d) == len(classes) and d.factor_sizes == FACTOR_SIZES
    order = np.random.default_rng(0).permutation(len(classes))
    np.testing.assert_array_equal(d.images(classes[order])[:, 0], imgs[order])
    x, f = d.sample(8, np.random.default_rng(2))
    np.testing.assert_array_equal(x, DSprites().images(f))  # the same sprites as the generator
    absent = np.array([[c for c in range(5)]])
    if not (classes == absent).all(1).any():
        with pytest.raises(ValueError, match="not in the file"):
            d.images(absent)


def test_npz_loader_errors(tmp_path, monkeypatch):
    monkeypatch.delenv("THESIS_RL_DSPRITES_NPZ", raising=False)
    with pytest.raises(ValueError, match="THESIS_RL_DSPRITES_NPZ"):
        DSpritesNpz()
    with pytest.raises(ValueError, match="no such file"):
        DSpritesNpz(tmp_path / "missing.npz")
    np.savez(
        tmp_path / "bad.npz",
        imgs=np.zeros((2, 32, 32), np.uint8),
        latents_classes=np.zeros((2, 6), np.int64),
    )
    with pytest.raises(ValueError, match="64, 64"):
        DSpritesNpz(tmp_path / "bad.npz")
