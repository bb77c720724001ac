"""Reconstruction measures that noise cannot fool (representation.image_quality)."""

import numpy as np
import pytest
from scipy import ndimage

from thesis_rl.representation import image_quality as iq


def _frames(n=4, size=32, seed=0):
    """Flat regions with hard-edged blocks, like a track on grass."""
    rng = np.random.default_rng(seed)
    x = np.full((n, size, size, 3), 0.4)
    for i in range(n):
        r, c = rng.integers(4, size - 14, 2)
        x[i, r : r + 10, c : c + 10] = rng.uniform(0.7, 1.0, 3)
    return x


def _blur(x, sigma=1.0):
    return ndimage.gaussian_filter(x, sigma=(0, sigma, sigma, 0))


def _speckle(x, sd=0.08, seed=1):
    rng = np.random.default_rng(seed)
    return np.clip(x + rng.normal(0, sd, x.shape), 0, 1)


def test_noise_measures_rank_speckle_above_blur_above_the_original():
    f = _frames()
    blurred, speckled = _blur(f), _speckle(f)
    orig, blur, spec = (iq.flat_noise(f, r).mean() for r in (f, blurred, speckled))
    assert spec > blur >= orig
    assert iq.speckle(speckled).mean() > iq.speckle(blurred).mean()
    # edges survive a median filter, all but the blocks' corners
    assert iq.speckle(f).mean() < 0.2 * iq.speckle(speckled).mean()


def test_edge_fidelity_ranks_the_other_way_and_noise_does_not_raise_it():
    f = _frames()
    blurred = _blur(f)
    assert iq.edge_fidelity(f, f) == pytest.approx(1.0)
    blur_edges = iq.edge_fidelity(f, blurred).mean()
    assert blur_edges < 0.9
    # speckle on the blurred image: the Laplacian "sharpness" rises above the original's,
    # the edge fidelity stays the blurred image's
    noisy_blur = _speckle(blurred)
    assert iq.laplacian_variance(noisy_blur).mean() > iq.laplacian_variance(f).mean()
    assert iq.edge_fidelity(f, noisy_blur).mean() == pytest.approx(blur_edges, abs=0.08)
    assert iq.edge_fidelity(f, noisy_blur).mean() < iq.edge_fidelity(f, f).mean()


def test_quality_scores_and_bad_shapes():
    f = _frames(n=2)
    s = iq.quality_scores((f * 255).astype(np.uint8), _speckle(f))
    assert set(s) == {
        "edge_fidelity",
        "speckle_original",
        "speckle_reconstruction",
        "speckle_ratio",
        "flat_noise",
    }
    assert all(v.shape == (2,) for v in s.values())
    with pytest.raises(ValueError, match="differ in shape"):
        iq.edge_fidelity(f, f[:, :16, :16])
    with pytest.raises(ValueError, match=r"\(N, S, S, 3\)"):
        iq.speckle(f[..., 0])


def test_the_summary_reads_a_perfect_copy_a_mean_frame_and_speckle():
    x = _frames()
    same = iq.summary(x, x)
    assert same["mse_ratio"] == 0 and same["speckle_ratio"] == pytest.approx(1.0)
    assert same["edge_fidelity"] == pytest.approx(1.0)
    mean = iq.summary(x, np.broadcast_to(x.mean(0), x.shape))
    assert mean["mse_ratio"] == pytest.approx(1.0)  # the mean frame is the baseline
    noisy = iq.summary(x, np.clip(_speckle(x), 0, 1))
    assert noisy["speckle_ratio"] > 2 and noisy["flat_noise"] > same["flat_noise"]
