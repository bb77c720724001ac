"""Probes of CarRacing codes, t-SNE maps and their cluster quality (§4.3.1, Figs. 4.5-4.6), and the
latent forward model against copy-last (§5.2, Fig. 5.5)."""

import re

import numpy as np
import pytest
import torch

from thesis_rl.core.optional import MissingDependency
from thesis_rl.representation import carracing as cr
from thesis_rl.representation import image_quality as IQ
from thesis_rl.representation import latent_forward as F
from thesis_rl.representation import latent_probes as P

torch.set_num_threads(1)


def _synthetic(n_groups=20, per=30, seed=0):
    """Codes where column 0 carries a binary label and column 1 is noise; continuous target in
    column 2."""
    rng = np.random.default_rng(seed)
    groups = np.repeat(np.arange(n_groups), per)
    y = rng.random(len(groups)) < 0.4
    c = rng.standard_normal(len(groups))
    z = np.stack(
        [
            y + 0.2 * rng.standard_normal(len(y)),
            rng.standard_normal(len(y)),
            c + 0.1 * rng.standard_normal(len(y)),
        ],
        1,
    )
    return z, y, c, groups


def test_split_by_rollout_is_disjoint_and_deterministic():
    groups = np.repeat(np.arange(10), 5)
    tr, te = P.split_by_rollout(groups, 0.3, seed=1)
    assert set(groups[tr]).isdisjoint(groups[te]) and len(set(groups[te])) == 3
    assert sorted(np.concatenate([tr, te])) == list(range(50))
    np.testing.assert_array_equal(te, P.split_by_rollout(groups, 0.3, seed=1)[1])
    assert any(
        not np.array_equal(te, P.split_by_rollout(groups, 0.3, seed=s)[1]) for s in range(2, 6)
    )
    with pytest.raises(ValueError, match="at least 2 rollouts"):
        P.split_by_rollout(np.zeros(5), 0.3)


def test_probes_find_the_informative_code_and_not_the_noise():
    z, y, c, groups = _synthetic()
    good = P.probe(z[:, :1], y, groups, kind="binary", seed=0)
    noise = P.probe(z[:, 1:2], y, groups, kind="binary", seed=0)
    assert (
        good["knn_accuracy"] > 0.95
        and good["linear_accuracy"] > 0.95
        and good["linear_balanced_accuracy"] > 0.95
    )
    assert (
        noise["linear_accuracy"] <= noise["chance"] + 0.05 and noise["knn_balanced_accuracy"] < 0.6
    )
    assert 0.5 < good["chance"] < 0.75  # the majority class, about 60%
    r_good = P.probe(z[:, 2:], c, groups, kind="continuous")
    r_noise = P.probe(z[:, 1:2], c, groups, kind="continuous")
    assert r_good["linear_r2"] > 0.95 and r_good["knn_r2"] > 0.9
    assert r_noise["linear_r2"] < 0.05 and r_noise["knn_r2"] < 0.1
    res = P.probe_all(
        z[:, :2],
        {
            "curve": y,
            "on_road": np.ones(len(y), bool),
            "speed": c,
            "heading_error": c,
            "curvature_ahead": c,
            "rollout": groups,
        },
    )
    assert res["curve"]["linear_accuracy"] > 0.95 and np.isnan(res["on_road"]["linear_accuracy"])
    assert set(res) == {"curve", "on_road", "speed", "heading_error", "curvature_ahead"}
    with pytest.raises(ValueError, match="kind"):
        P.probe(z, y, groups, kind="ordinal")
    with pytest.raises(ValueError, match=r"codes \(N, d\)"):
        P.probe(z[:, 0], y, groups, kind="binary")


def test_map_quality_separated_blobs_versus_mixed_points():
    z, y, _, groups = _synthetic()
    rng = np.random.default_rng(3)
    blobs = np.stack([4.0 * y, np.zeros(len(y))], 1) + 0.5 * rng.standard_normal((len(y), 2))
    mixed = rng.standard_normal((len(y), 2))
    good, bad = P.map_quality(blobs, y, groups), P.map_quality(mixed, y, groups)
    assert good["silhouette"] > 0.5 and good["knn_accuracy"] > 0.95
    assert abs(bad["silhouette"]) < 0.1 and bad["knn_balanced_accuracy"] < 0.65
    with pytest.raises(ValueError, match="one class"):
        P.map_quality(blobs, np.ones(len(y), bool), groups)


def test_frame_labels_from_shards(tmp_path):
    cr.collect(2, tmp_path, workers=1, max_decisions=1, progress=False)
    rolls = cr.load_rollouts(tmp_path)
    lab = P.frame_labels(rolls)
    assert all(len(v) == 4 for v in lab.values())  # 2 rollouts x 2 frames
    np.testing.assert_array_equal(lab["rollout"], [0, 0, 1, 1])
    np.testing.assert_array_equal(
        lab["curve"], np.abs(np.concatenate([r["curvature_ahead"] for r in rolls])) > 0.35
    )
    assert lab["on_road"].dtype == bool and lab["on_road"].all()  # the car starts on the road


def test_tsne_same_seed_same_map_and_missing_extra(monkeypatch):
    pytest.importorskip("openTSNE")
    z = _synthetic(n_groups=6, per=20)[0]
    a, b = P.tsne_map(z, seed=0, n_iter=100), P.tsne_map(z, seed=0, n_iter=100)
    assert a.shape == (120, 2) and np.all(np.isfinite(a))
    np.testing.assert_array_equal(a, b)
    monkeypatch.setitem(__import__("sys").modules, "openTSNE", None)
    with pytest.raises(MissingDependency, match="'tsne' extra"):
        P.tsne_map(z)


def test_thumbnail_plot_places_thumbnails_at_spread_points():
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.offsetbox import AnnotationBbox

    rng = np.random.default_rng(0)
    y2 = rng.standard_normal((200, 2))
    frames = rng.integers(0, 256, (200, 64, 64, 3), dtype=np.uint8)
    idx = P.spread_sample(y2, 12, seed=0)
    assert len(idx) == len(set(idx)) and 6 <= len(idx) <= 12
    np.testing.assert_array_equal(idx, P.spread_sample(y2, 12, seed=0))
    fig = P.thumbnail_plot(y2, frames, rng.random(200) < 0.5, n_thumbnails=12)
    assert sum(isinstance(a, AnnotationBbox) for a in fig.axes[0].artists) == len(idx)
    import matplotlib.pyplot as plt

    plt.close(fig)


def test_interactive_map_is_self_contained(tmp_path):
    rng = np.random.default_rng(0)
    y2 = rng.standard_normal((30, 2))
    frames = rng.integers(0, 256, (30, 64, 64, 3), dtype=np.uint8)
    caps = [f"frame {i} </script><b>" for i in range(30)]
    frag = P.interactive_map_html(
        y2,
        frames,
        rng.random(30) < 0.5,
        captions=caps,
        title="VAE/GAN",
        max_points=20,
        element_id="m1",
        path=tmp_path / "map.html",
    )
    assert not re.search(r"<script[^>]*\bsrc\s*=", frag) and not re.search(r"https?://", frag)
    assert (
        frag.count("data:image/png;base64,") == 21 and frag.count("<circle") == 20
    )  # + the first, shown at load
    assert frag.count("</script>") == 2  # a caption cannot close the data element
    page = (tmp_path / "map.html").read_text()
    assert page.startswith("<!DOCTYPE html>") and frag in page
    with pytest.raises(ValueError, match="element_id"):
        P.interactive_map_html(y2, frames, element_id="a b")


def _linear_system(n_seq, steps, seed):
    """z' = A z + B a with a stable rotation A and random actions."""
    rng = np.random.default_rng(seed)
    th = 0.3
    rot = np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
    A = 0.95 * np.block([[rot, np.zeros((2, 2))], [np.zeros((2, 2)), rot.T]])
    B = np.random.default_rng(99).standard_normal((4, 2)) * 0.5
    codes, actions = [], []
    for _ in range(n_seq):
        a = rng.uniform(-1, 1, (steps, 2))
        z = [rng.standard_normal(4)]
        for t in range(steps):
            z.append(A @ z[-1] + B @ a[t])
        codes.append(np.asarray(z, np.float32))
        actions.append(a.astype(np.float32))
    return codes, actions


def test_forward_model_beats_copy_last_on_a_linear_latent_system():
    codes, actions = _linear_system(40, 30, seed=0)
    test_codes, test_actions = _linear_system(8, 30, seed=1)
    cfg = F.ForwardModelConfig(
        hidden_size=32, seq_len=10, minibatch_size=16, total_steps=300, learning_rate=3e-3
    )
    model, hist = F.train_forward_model(codes, actions, cfg, seed=0)
    assert hist["loss"][-1] < 0.3 * hist["loss"][0]
    err = F.prediction_errors(model, test_codes, test_actions, horizons=(1, 5), context=4)
    assert err["ratio_k1"] < 0.3 and err["ratio_k5"] < 0.5, err
    assert err["n_k1"] == 8 * (30 - 5 - 4 + 2)
    _, hist2 = F.train_forward_model(codes, actions, cfg, seed=0)
    assert hist2["loss"] == hist["loss"]  # deterministic given the seed
    one = F.rollout_open_loop(model, test_codes[0][:4], test_actions[0][:3], test_actions[0][3:8])
    assert one.shape == (5, 4)
    with pytest.raises(ValueError, match="sequence 0"):
        F.train_forward_model([codes[0][:-1]], [actions[0]], cfg)


def test_interactive_map_loads_without_console_errors_and_shows_the_hovered_frame(tmp_path):
    from tools import bookcheck

    why = bookcheck.browser_available()
    if why:
        pytest.skip(f"needs Chromium: {why}")
    rng = np.random.default_rng(0)
    y2 = rng.standard_normal((40, 2))
    frames = rng.integers(0, 256, (40, 64, 64, 3), dtype=np.uint8)
    a = P.interactive_map_html(y2, frames, rng.random(40) < 0.5, element_id="map-a", max_points=40)
    b = P.interactive_map_html(y2[:10], frames[:10], element_id="map-b")  # two maps on one page
    (tmp_path / "index.html").write_text(
        f'<!DOCTYPE html><html lang="en"><head><meta charset="utf-8"></head>'
        f"<body>{a}{b}</body></html>"
    )
    report = bookcheck.check_site(tmp_path, pages=["index.html"])
    assert report.ok, report.problems
    from selenium.webdriver.common.action_chains import ActionChains
    from selenium.webdriver.common.by import By

    with bookcheck.served_browser(tmp_path) as (drv, base):
        drv.get(base + "index.html")
        point = drv.find_elements(By.CSS_SELECTOR, "#map-a circle")[7]
        ActionChains(drv).move_to_element(point).perform()
        src = drv.find_element(By.CSS_SELECTOR, "#map-a img").get_attribute("src")
        assert src == P.png_data_uri(frames[7])
        assert drv.find_element(By.CSS_SELECTOR, "#map-a .tl-map-caption").text == "frame 7"
        assert bookcheck._console_errors(drv) == []


def test_prediction_strip_has_the_three_rows_of_fig_5_5():
    from thesis_rl.representation.generative import Decoder

    codes, actions = _linear_system(1, 20, seed=2)
    model = F.ForwardModel(4, 2, hidden_size=8).eval()
    frames = np.random.default_rng(0).integers(0, 256, (21, 64, 64, 3), dtype=np.uint8)
    rows = F.prediction_strip(
        model, Decoder(4, channels=3).eval(), codes[0], actions[0], frames, t=5, k=3, context=4
    )
    assert all(v.shape == (3, 64, 64, 3) and v.dtype == np.uint8 for v in rows.values())
    np.testing.assert_array_equal(rows["truth"], frames[6:9])
    with pytest.raises(ValueError, match="t=18"):
        F.prediction_strip(model, Decoder(4, channels=3), codes[0], actions[0], frames, t=18, k=3)


def test_reconstruction_scores_see_blur_and_error():
    rng = np.random.default_rng(0)
    frames = (rng.random((4, 16, 16, 3)) * 255).astype(np.uint8)
    same = IQ.reconstruction_scores(frames, frames)
    np.testing.assert_allclose(same["mse"], 0.0)
    np.testing.assert_allclose(same["sharpness"], 1.0)
    f = frames.astype(np.float64) / 255
    blurred = (f + np.roll(f, 1, 1) + np.roll(f, -1, 1) + np.roll(f, 1, 2) + np.roll(f, -1, 2)) / 5
    blur = IQ.reconstruction_scores(frames, blurred)
    assert np.all(blur["sharpness"] < 0.5) and np.all(blur["mse"] > 0)
    flat = IQ.reconstruction_scores(frames, np.full(frames.shape, 0.5))
    np.testing.assert_allclose(flat["sharpness"], 0.0, atol=1e-12)
    with pytest.raises(ValueError, match="same shape"):
        IQ.reconstruction_scores(frames, frames[:2])
    with pytest.raises(ValueError, match=r"\(N, S, S, 3\)"):
        IQ.laplacian_variance(frames[..., 0])


def test_pixel_thumbnails_are_block_means_flattened():
    rng = np.random.default_rng(0)
    frames = (rng.random((3, 64, 64, 3)) * 255).astype(np.uint8)
    t = P.pixel_thumbnails(frames)
    assert t.shape == (3, 192) and 0 <= t.min() and t.max() <= 1
    f = frames.astype(np.float64) / 255
    # the block of rows 8-15, columns 16-23 of frame 1, green channel: thumbnail pixel (1, 2)
    expected = f[1, 8:16, 16:24, 1].mean()
    assert t[1].reshape(8, 8, 3)[1, 2, 1] == pytest.approx(expected)
    np.testing.assert_allclose(P.pixel_thumbnails(f), t)  # floats in [0, 1] give the same
    np.testing.assert_allclose(P.pixel_thumbnails(frames, size=64), f.reshape(3, -1))
    with pytest.raises(ValueError, match="multiple of size=5"):
        P.pixel_thumbnails(frames, size=5)
    with pytest.raises(ValueError, match=r"\(N, S, S, 3\)"):
        P.pixel_thumbnails(frames[..., 0])


def test_consecutive_pairs_stay_inside_each_rollout():
    codes = [np.arange(8.0).reshape(4, 2), 10 + np.arange(6.0).reshape(3, 2)]
    pairs, first = P.consecutive_pairs(codes)
    assert pairs.shape == (3 + 2, 4)
    np.testing.assert_array_equal(first, [0, 1, 2, 4, 5])  # frame 3 ends rollout 0
    flat = np.concatenate(codes)
    np.testing.assert_array_equal(pairs, np.concatenate([flat[first], flat[first + 1]], 1))
    with pytest.raises(ValueError, match=r"\(T, d\)"):
        P.consecutive_pairs([np.zeros(4)])


def test_consecutive_stacks_of_four_frames_stay_inside_each_rollout():
    codes = [np.arange(10.0).reshape(5, 2), 10 + np.arange(4.0).reshape(2, 2)]
    stacks, first = P.consecutive_stacks(codes, 4)
    np.testing.assert_array_equal(first, [0, 1])  # the 2-frame rollout has no stack of 4
    flat = np.concatenate(codes)
    np.testing.assert_array_equal(stacks, np.concatenate([flat[first + j] for j in range(4)], 1))
    with pytest.raises(ValueError, match="k must be"):
        P.consecutive_stacks(codes, 0)


def test_kl_per_dimension_sums_to_the_vae_kl_and_ignored_dimensions_score_zero():
    from thesis_rl.representation.generative import Encoder, kl_divergence

    torch.manual_seed(0)
    enc = Encoder(4, channels=3)
    with torch.no_grad():  # dimension 2 ignores the frame: mu = 0, log sigma^2 = 0
        for row in (2, 4 + 2):
            enc.head[-1].weight[row] = 0.0
            enc.head[-1].bias[row] = 0.0
    rng = np.random.default_rng(0)
    frames = (rng.random((7, 64, 64, 3)) * 255).astype(np.uint8)
    kl = P.kl_per_dimension(enc, frames, batch=3)
    assert kl.shape == (4,) and kl[2] == 0.0 and np.all(np.delete(kl, 2) > 0)
    with torch.no_grad():
        mu, logvar = enc.eval()(torch.from_numpy(cr.to_model_input(frames)))
    assert kl.sum() == pytest.approx(float(kl_divergence(mu, logvar).mean()), rel=1e-5)


def test_best_readers_names_the_best_representation_of_each_row():
    from thesis_rl.repro.report import best_readers

    text = best_readers(
        {
            "VAE": {"curve, k-NN": 0.7, "speed R²": 0.4},
            "thumbnail": {"curve, k-NN": 0.9, "speed R²": float("nan")},
        }
    )
    assert text == "curve, k-NN: thumbnail (0.90); speed R²: VAE (0.40)"
    assert best_readers({}) == "no probe was scored"
