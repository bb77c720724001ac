"""VAE / beta-VAE / VAE/GAN: closed-form losses, training smoke runs, determinism, resume, bad
input."""

import dataclasses
import random

import numpy as np
import pytest
import torch

from thesis_rl.core.results import load_run, project_root
from thesis_rl.representation.data import DSprites
from thesis_rl.representation.generative import (
    Decoder,
    Discriminator,
    Encoder,
    GenerativeConfig,
    balance,
    build,
    collapse_check,
    collapse_stats,
    decode,
    encode,
    feature_matching_loss,
    kl_divergence,
    load_trained,
    save_trained,
    train,
    vaegan_step,
)

torch.set_num_threads(1)
TINY = dict(minibatch_size=8, log_every=1)


@pytest.fixture(scope="module")
def images():
    return DSprites().sample(16, np.random.default_rng(0))[0]


def test_kl_and_feature_matching_closed_forms():
    mu, logvar = torch.zeros(3, 4), torch.zeros(3, 4)
    assert torch.allclose(kl_divergence(mu, logvar), torch.zeros(3))
    mu, logvar = torch.ones(1, 2), torch.log(torch.full((1, 2), 2.0))
    expected = 0.5 * 2 * (1 + 2 - 1 - np.log(2))  # per dim: (mu^2 + s^2 - 1 - log s^2) / 2
    assert kl_divergence(mu, logvar).item() == pytest.approx(expected, rel=1e-6)
    f_real, f_fake = torch.tensor([[1.0, 0.0], [3.0, 2.0]]), torch.tensor([[0.0, 0.0], [0.0, 0.0]])
    assert feature_matching_loss(f_real, f_fake).item() == pytest.approx(2.0**2 + 1.0**2)


def test_vae_loss_falls_on_a_tiny_batch(images):
    cfg = GenerativeConfig(
        model="vae", total_steps=40, learning_rate=1e-3, minibatch_size=16, log_every=1
    )
    res = train(cfg, images, seed=0)
    loss = np.array(res.history["loss"])
    assert loss[-5:].mean() < 0.7 * loss[:5].mean()


def test_beta_weights_the_kl(images):
    r1 = train(GenerativeConfig(beta=1.0, total_steps=1, **TINY), images, seed=0).history
    r4 = train(GenerativeConfig(beta=4.0, total_steps=1, **TINY), images, seed=0).history
    assert r1["recon"] == r4["recon"] and r1["kl"] == r4["kl"]  # same first batch and init
    assert r4["loss"][0] == pytest.approx(r4["recon"][0] + 4 * r4["kl"][0], rel=1e-5)


def test_one_vaegan_step_changes_all_three_networks(images):
    torch.manual_seed(0)
    m = build(GenerativeConfig(model="vaegan", **TINY))
    before = {k: [p.detach().clone() for p in n.parameters()] for k, n in m.networks().items()}
    logs = vaegan_step(m, torch.from_numpy(images[:8]))
    assert set(before) == {"encoder", "decoder", "discriminator"}
    for k, net in m.networks().items():
        changed = [not torch.equal(a, b) for a, b in zip(before[k], net.parameters())]
        assert sum(changed) >= len(changed) - 2, (
            f"{k}: only {sum(changed)}/{len(changed)} tensors changed"
        )
    assert all(np.isfinite(v) for v in logs.values())


def test_the_profilers_marks_see_every_phase_and_change_nothing(images):
    x, cfg = torch.from_numpy(images[:8]), GenerativeConfig(model="vaegan", **TINY)
    torch.manual_seed(0)
    plain = vaegan_step(build(cfg), x)
    marks: list[str] = []
    torch.manual_seed(0)
    marked = vaegan_step(build(cfg), x, marks.append)
    assert marks == ["forward", "discriminator_grad", "encoder_decoder_grad", "steps"]
    assert marked == plain


@pytest.mark.parametrize("model", ["vae", "vaegan"])
def test_seeded_runs_are_identical(model):
    cfg = GenerativeConfig(model=model, total_steps=3, **TINY)
    a, b = train(cfg, DSprites(), seed=5), train(cfg, DSprites(), seed=5)
    assert a.history == b.history
    for pa, pb in zip(a.model.encoder.parameters(), b.model.encoder.parameters()):
        assert torch.equal(pa, pb)


def test_resume_from_checkpoint_gives_the_same_model(tmp_path):
    cfg = GenerativeConfig(model="vaegan", total_steps=4, **TINY)
    full = train(cfg, DSprites(), seed=1)
    ck = tmp_path / "run.ckpt"
    train(
        dataclasses.replace(cfg, total_steps=2),
        DSprites(),
        seed=1,
        checkpoint_path=ck,
        checkpoint_every=1,
    )
    resumed = train(cfg, DSprites(), seed=1, checkpoint_path=ck, checkpoint_every=1)
    assert resumed.history == full.history
    for pa, pb in zip(full.model.decoder.parameters(), resumed.model.decoder.parameters()):
        assert torch.equal(pa, pb)
    with pytest.raises(ValueError, match="another config"):
        train(dataclasses.replace(cfg, beta=2.0), DSprites(), seed=1, checkpoint_path=ck)


def _same_weights(a, b) -> bool:
    return all(
        torch.equal(x, y)
        for k in a.networks()
        for x, y in zip(
            a.networks()[k].state_dict().values(), b.networks()[k].state_dict().values()
        )
    )


def test_each_resume_is_recorded_in_the_result_and_the_run_file(tmp_path):
    cfg = GenerativeConfig(total_steps=4, **TINY)
    full = train(cfg, DSprites(), seed=3)
    assert full.resumed_at == []
    ck = tmp_path / "run.ckpt"
    for steps in (2, 3):
        train(dataclasses.replace(cfg, total_steps=steps), DSprites(), seed=3, checkpoint_path=ck)
    resumed = train(cfg, DSprites(), seed=3, checkpoint_path=ck)
    assert resumed.resumed_at == [2, 3] and resumed.exact_resume
    assert resumed.history == full.history and _same_weights(full.model, resumed.model)
    save_trained(resumed, tmp_path / "m", seed=3, scale="smoke", command="test")
    meta = load_run(tmp_path / "m.json").meta
    assert meta["resumed_at"] == [2, 3] and meta["exact_resume"] is True


def test_a_checkpoint_of_the_old_layout_resumes_and_says_it_may_not_be_exact(tmp_path):
    from thesis_rl.core.results import load_checkpoint, save_checkpoint

    cfg = GenerativeConfig(total_steps=3, **TINY)
    ck = tmp_path / "run.ckpt"
    train(dataclasses.replace(cfg, total_steps=2), DSprites(), seed=0, checkpoint_path=ck)
    new = ("data", "threads", "python_rng", "numpy_global_rng", "resumed_at", "exact_resume")
    save_checkpoint(ck, {k: v for k, v in load_checkpoint(ck).items() if k not in new})
    res = train(cfg, DSprites(), seed=0, checkpoint_path=ck)
    assert res.resumed_at == [2] and res.exact_resume is False
    assert load_checkpoint(ck)["exact_resume"] is False  # and so for every later resume
    assert res.history == train(cfg, DSprites(), seed=0).history  # same threads: exact anyway


def test_a_resumed_run_keeps_the_thread_count_it_started_with(tmp_path):
    """The thread count changes the order of the convolutions' sums, so the last bits of every
    number: a run started on 1 thread and resumed on 2 goes on on 1 and matches one never
    interrupted."""
    cfg = GenerativeConfig(model="vae", total_steps=4, **TINY)
    full = train(cfg, DSprites(), seed=2)  # on 1 thread (set at the top of this file)
    ck = tmp_path / "run.ckpt"
    train(dataclasses.replace(cfg, total_steps=2), DSprites(), seed=2, checkpoint_path=ck)
    torch.set_num_threads(2)
    try:
        two = train(cfg, DSprites(), seed=2)
        with pytest.warns(RuntimeWarning, match="on 1 torch threads"):
            resumed = train(cfg, DSprites(), seed=2, checkpoint_path=ck)
        assert torch.get_num_threads() == 2  # the caller's thread count is given back
    finally:
        torch.set_num_threads(1)
    assert two.history != full.history  # else this test would not test anything
    assert resumed.history == full.history and _same_weights(full.model, resumed.model)


def test_an_extended_run_has_the_history_of_one_trained_that_long(tmp_path):
    cfg = GenerativeConfig(model="vae", total_steps=8, minibatch_size=8, log_every=3)
    full = train(cfg, DSprites(), seed=4)
    assert full.history["step"] == [0.0, 3.0, 6.0, 7.0]
    ck = tmp_path / "run.ckpt"
    short = train(dataclasses.replace(cfg, total_steps=5), DSprites(), seed=4, checkpoint_path=ck)
    assert short.history["step"] == [0.0, 3.0, 4.0]  # the last step of a run is always logged
    longer = train(cfg, DSprites(), seed=4, checkpoint_path=ck)
    assert longer.history == full.history and _same_weights(full.model, longer.model)


class NoisyImages:
    """A dataset that also draws from Python's and NumPy's global RNGs (none of ours does)."""

    def sample(self, n, rng):
        x = DSprites().sample(n, rng)[0]
        flip = np.random.random_sample(x.shape) < 0.05 * random.random()
        return np.where(flip, 1.0 - x, x).astype(np.float32), None


def test_resume_restores_the_global_rngs_a_dataset_may_use(tmp_path):
    cfg = GenerativeConfig(total_steps=4, **TINY)
    full = train(cfg, NoisyImages(), seed=6)
    ck = tmp_path / "run.ckpt"
    train(dataclasses.replace(cfg, total_steps=2), NoisyImages(), seed=6, checkpoint_path=ck)
    resumed = train(cfg, NoisyImages(), seed=6, checkpoint_path=ck)
    assert resumed.history == full.history and _same_weights(full.model, resumed.model)


def test_a_checkpoint_is_not_resumed_on_other_data(tmp_path, images):
    cfg = GenerativeConfig(total_steps=2, **TINY)
    ck = tmp_path / "run.ckpt"
    train(dataclasses.replace(cfg, total_steps=1), images, seed=0, checkpoint_path=ck)
    with pytest.raises(ValueError, match="other data"):
        train(cfg, images[::-1], seed=0, checkpoint_path=ck)
    with pytest.raises(ValueError, match="other data"):
        train(cfg, DSprites(), seed=0, checkpoint_path=ck)
    assert train(cfg, images.copy(), seed=0, checkpoint_path=ck).resumed_at == [1]  # equal data


def test_store_and_reload_a_trained_model(tmp_path, images):
    res = train(GenerativeConfig(total_steps=2, **TINY), images, seed=0)
    save_trained(res, tmp_path / "m", seed=0, scale="smoke", command="test")
    assert load_run(tmp_path / "m.json").meta["resumed_at"] == []
    m = load_trained(tmp_path / "m")
    z_a, z_b = encode(res.model.encoder, images), encode(m.encoder, images)
    np.testing.assert_allclose(z_a, z_b, atol=2e-2)  # weights are stored as float16
    assert decode(m.decoder, z_b).shape == images.shape


def test_rgb_images_and_latent_size():
    enc, dec, dis = Encoder(16, 3), Decoder(16, 3), Discriminator(3)
    x = torch.rand(2, 3, 64, 64)
    mu, logvar = enc(x)
    assert mu.shape == logvar.shape == (2, 16)
    assert dec(mu).shape == (2, 3, 64, 64)
    logit, feat = dis(x)
    assert logit.shape == (2,) and feat.shape == (2, 1024)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(latent_dim=0), "latent_dim"),
        (dict(model="gan"), "model"),
        (dict(learning_rate=-1.0), "learning_rate"),
        (dict(channels=2), "channels"),
        (dict(likelihood="poisson"), "likelihood"),
    ],
)
def test_bad_config_raises_valueerror(kwargs, match):
    with pytest.raises(ValueError, match=match):
        GenerativeConfig(**kwargs)


# ----------------------------------------------------------------------------- old field names
def _old_names(cfg: dict) -> dict:
    """A saved config as the stored models have it: ``lr``, ``batch_size``, ``steps``."""
    new_to_old = {"learning_rate": "lr", "minibatch_size": "batch_size", "total_steps": "steps"}
    return {new_to_old.get(k, k): v for k, v in cfg.items()}


def test_a_model_saved_with_the_old_field_names_loads(tmp_path, images):
    from thesis_rl.core.results import load_checkpoint, save_checkpoint, save_run

    cfg = GenerativeConfig(total_steps=1, learning_rate=2e-4, **TINY)
    res = train(cfg, images, seed=0)
    save_trained(res, tmp_path / "new", seed=0, scale="smoke", command="test")
    state = load_checkpoint(tmp_path / "new.pt")  # the same weights, the old config names
    save_checkpoint(tmp_path / "old.pt", {**state, "cfg": _old_names(state["cfg"])})
    old_config = _old_names(dataclasses.asdict(cfg))
    save_run(tmp_path / "old.json", res.history, config=old_config, seed=0, scale="smoke")
    assert set(old_config) >= {"lr", "batch_size", "steps"}
    old, new = load_trained(tmp_path / "old"), load_trained(tmp_path / "new")
    assert old.cfg == new.cfg == cfg
    assert _same_weights(old, new)
    assert GenerativeConfig.from_dict(old_config) == cfg


def test_a_saved_config_with_an_unknown_field_fails_clearly(tmp_path, images):
    from thesis_rl.core.results import load_checkpoint, save_checkpoint

    with pytest.raises(ValueError, match="no field 'dropout'.*lr -> learning_rate"):
        GenerativeConfig.from_dict({"model": "vae", "dropout": 0.1})
    with pytest.raises(ValueError, match="'learning_rate' is given twice"):
        GenerativeConfig.from_dict({"lr": 1e-4, "learning_rate": 1e-4})
    res = train(GenerativeConfig(total_steps=1, **TINY), images, seed=0)
    save_trained(res, tmp_path / "m", seed=0, scale="smoke", command="test")
    state = load_checkpoint(tmp_path / "m.pt")
    save_checkpoint(tmp_path / "m.pt", {**state, "cfg": {**state["cfg"], "dropout": 0.1}})
    with pytest.raises(ValueError, match=r"m\.pt: .*no field 'dropout'"):
        load_trained(tmp_path / "m")


def test_a_checkpoint_with_the_old_field_names_resumes_exactly(tmp_path):
    from thesis_rl.core.results import load_checkpoint, save_checkpoint

    cfg = GenerativeConfig(total_steps=3, **TINY)
    full = train(cfg, DSprites(), seed=5)
    ck = tmp_path / "run.ckpt"
    train(dataclasses.replace(cfg, total_steps=2), DSprites(), seed=5, checkpoint_path=ck)
    state = load_checkpoint(ck)
    save_checkpoint(ck, {**state, "cfg": _old_names(state["cfg"])})
    resumed = train(cfg, DSprites(), seed=5, checkpoint_path=ck)
    assert resumed.resumed_at == [2] and resumed.history == full.history
    assert _same_weights(full.model, resumed.model)


def test_wrong_image_shape_raises_valueerror():
    with pytest.raises(ValueError, match=r"\(N, 1, 64, 64\)"):
        Encoder(10)(torch.zeros(2, 1, 32, 32))
    with pytest.raises(ValueError, match=r"\(N, 3, 64, 64\)"):
        Discriminator(3)(torch.zeros(2, 1, 64, 64))
    with pytest.raises(ValueError, match=r"\(N, 10\)"):
        Decoder(10)(torch.zeros(2, 4))


# ----------------------------------------------------------------------------- collapse
STORE = project_root() / "data" / "dsprites"
MIN_SPREAD, MAX_MSE_RATIO = 0.3, 0.8  # reconstructions must differ and beat the mean image


def assert_not_collapsed(check: dict) -> None:
    assert check["spread"] > MIN_SPREAD, (
        f"reconstructions of different inputs barely differ: {check}"
    )
    assert check["mse_ratio"] < MAX_MSE_RATIO, (
        f"reconstruction error not well below the mean image's: {check}"
    )


@pytest.fixture(scope="module")
def probe():
    data = DSprites()
    return data.images(data.sample_factors(200, np.random.default_rng(2)))


def test_collapse_check_on_known_cases(probe):
    m = build(GenerativeConfig())
    with torch.no_grad():  # a decoder that ignores z: the same image for every input
        m.decoder.deconv[-1].weight.zero_()
    m.encoder.eval(), m.decoder.eval()
    c = collapse_check(m, probe[:20])
    assert c["spread"] < 1e-6
    with pytest.raises(AssertionError, match="barely differ"):
        assert_not_collapsed(c)
    with pytest.raises(ValueError, match="at least 2"):
        collapse_check(m, probe[:1])


def test_the_first_recipe_vaegan_fails_the_collapse_check(probe):
    """The VAE/GAN first stored for Chapter 4.1 (separate batch statistics per discriminator pass,
    no balance rule) drew one image for every input.
    ``data/dsprites/previous/vaegan_reconstructions.npz`` holds its reconstructions of ``probe``
    (uint8, x 255), made by ``decode(m.decoder, encode(m.encoder, probe))``."""
    rec = np.load(STORE / "previous" / "vaegan_reconstructions.npz")["reconstructions"] / 255.0
    c = collapse_stats(probe, rec)
    assert c["spread"] < 0.01
    with pytest.raises(AssertionError, match="barely differ"):
        assert_not_collapsed(c)


@pytest.mark.parametrize(
    "name", ["vae_beta1", "vae_beta4", "vaegan", "vaegan_pixel", "vaegan_balanced"]
)
def test_stored_models_are_not_collapsed(probe, name):
    """Every stored dSprites model of Chapter 4.1 must pass the collapse check (the first-recipe
    VAE/GAN above fails it)."""
    stem = STORE / f"{name}_book_s0"  # the registry's name (thesis-rl run dsprites --scale book)
    if name in ("vaegan_pixel", "vaegan_balanced") and not stem.with_suffix(".json").exists():
        pytest.skip(f"no stored run of the optional {name} reading")
    assert_not_collapsed(collapse_check(load_trained(stem), probe))


@pytest.mark.parametrize("model", ["vae", "vaegan"])
def test_short_training_on_a_tiny_image_set_reduces_reconstruction_error(model):
    """Seeded training on 24 fixed synthetic images: the pixel error of the reconstructions falls,
    both models."""
    x = DSprites().sample(24, np.random.default_rng(3))[0]
    cfg = GenerativeConfig(
        model=model, total_steps=0, learning_rate=1e-3, minibatch_size=24, log_every=1
    )
    before = collapse_check(train(cfg, x, seed=0).model, x)["mse"]
    after = collapse_check(train(dataclasses.replace(cfg, total_steps=60), x, seed=0).model, x)[
        "mse"
    ]
    assert after < 0.5 * before, (before, after)


def test_balance_rule():
    assert balance(0.7, 0.7, 0.68, 0.4) == (True, True)
    assert balance(0.1, 0.7, 0.68, 0.4) == (False, True)  # discriminator wins: it pauses
    assert balance(0.7, 1.5, 0.68, 0.4) == (True, False)  # decoder loses badly: it pauses
    assert balance(0.1, 1.5, 0.68, 0.4) == (True, True)  # both would pause: both update
    assert balance(0.1, 1.5, 0.68, 0.0) == (True, True)  # margin 0: no rule


def test_channels_last_and_bf16_give_the_same_losses_up_to_rounding(images):
    cfg = GenerativeConfig(model="vaegan", total_steps=2, bf16=False, **TINY)
    a = train(cfg, images, seed=0).history
    b = train(dataclasses.replace(cfg, channels_last=False), images, seed=0).history
    c = train(dataclasses.replace(cfg, bf16=True), images, seed=0).history
    for k in ("recon", "kl", "discriminator"):
        np.testing.assert_allclose(a[k], b[k], rtol=1e-3)
        np.testing.assert_allclose(
            a[k], c[k], rtol=5e-2
        )  # bfloat16 keeps about 3 significant digits


@pytest.mark.parametrize(
    "equilibrium, margin, dis, dec",
    [(5.0, 0.1, 0.0, 1.0), (0.68, 0.0, 1.0, 1.0)],
    ids=["the rule pauses the discriminator", "no rule"],
)
def test_the_update_activity_log_counts_every_step(images, equilibrium, margin, dis, dec):
    from thesis_rl.representation.generative import update_shares

    # cross-entropies near 0.7 lie below 5 - 0.1: the discriminator "wins" and must pause
    cfg = GenerativeConfig(
        model="vaegan",
        total_steps=5,
        equilibrium=equilibrium,
        margin=margin,
        minibatch_size=8,
        log_every=2,
    )
    h = train(cfg, images, seed=0).history
    assert h["step"] == [0.0, 2.0, 4.0]
    shares = update_shares(h)
    assert np.allclose(shares["dis"], dis) and np.allclose(shares["dec"], dec)
    assert h["dis_updates"][-1] == 5 * dis and h["dec_updates"][-1] == 5 * dec
    for k in ("acc_real", "acc_rec", "acc_gen"):
        assert all(0.0 <= a <= 1.0 for a in h[k])


def test_heldout_scores_change_nothing_in_the_training(images):
    from thesis_rl.representation.generative import heldout_scores

    for model in ("vae", "vaegan"):
        cfg = GenerativeConfig(model=model, total_steps=4, **TINY)
        a = train(cfg, images, seed=3)
        b = train(cfg, images, seed=3, heldout=images[:5])
        assert all(a.history[k] == b.history[k] for k in a.history)
        assert set(b.history) - set(a.history) == {"heldout_mse", "heldout_kl"}
        for p, q in zip(a.model.decoder.parameters(), b.model.decoder.parameters()):
            assert torch.equal(p, q)
        # the last row is the final model's score
        assert b.history["heldout_mse"][-1] == heldout_scores(b.model, images[:5])["heldout_mse"]


def test_plateau_reads_the_fall_over_the_last_quarter():
    from thesis_rl.representation.generative import plateau

    steps = list(range(0, 4000, 100))
    flat = plateau({"step": steps, "heldout_mse": [1 + 1 / (1 + s) for s in steps]})
    assert flat["reached"] and 0 <= flat["fall"] < 0.02
    falling = plateau({"step": steps, "heldout_mse": [1 - s / 8000 for s in steps]})
    assert not falling["reached"] and falling["fall"] == pytest.approx(
        (900 / 8000) / 0.625, rel=1e-6
    )
    with pytest.raises(KeyError, match="heldout_mse"):
        plateau({"step": steps, "recon": steps})


@pytest.mark.parametrize("field", ["adversarial_weight", "instance_noise"])
def test_the_balance_fields_refuse_negative_values(field):
    with pytest.raises(ValueError, match=field):
        GenerativeConfig(model="vaegan", **{field: -0.1})


def test_the_adversarial_term_and_instance_noise_train_and_are_logged(images):
    base = GenerativeConfig(model="vaegan", total_steps=3, **TINY)
    a = train(base, images, seed=0).history
    b = train(dataclasses.replace(base, adversarial_weight=1.0), images, seed=0).history
    c = train(dataclasses.replace(base, instance_noise=0.2), images, seed=0).history
    assert "adversarial" in b and "adversarial" not in a
    assert all(np.isfinite(b["adversarial"])) and b["adversarial"][0] > 0
    # the first step's losses are computed before any update: the term adds to the decoder only
    assert b["discriminator"][0] == a["discriminator"][0] and b["loss"][0] > a["loss"][0]
    assert c["discriminator"][0] != a["discriminator"][0]  # the discriminator sees other images


def test_update_shares_of_a_history_without_running_counts_reads_the_logged_steps():
    from thesis_rl.representation.generative import update_shares

    h = {"step": [0.0, 50.0, 100.0], "update_dis": [1.0, 0.0, 0.0], "update_dec": [1.0] * 3}
    shares = update_shares(h)
    np.testing.assert_array_equal(shares["dis"], [1, 0, 0])
    np.testing.assert_array_equal(shares["dec"], [1, 1, 1])


def test_the_balance_trials_tool_writes_a_row_per_reading_and_resumes(tmp_path, monkeypatch):
    import importlib.util
    import json

    from thesis_rl.core.results import project_root

    path = project_root() / "tools" / "vaegan_trials.py"
    spec = importlib.util.spec_from_file_location("vaegan_trials", path)
    tool = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(tool)
    calls = []
    real = tool.trial
    monkeypatch.setattr(tool, "trial", lambda *a: calls.append(a) or real(*a))
    out = tmp_path / "trials.json"
    assert tool.main(["--steps", "2", "--out", str(out), "--only", "pixel1"]) == 0
    row = json.loads(out.read_text())["rows"]["pixel1"]
    assert row["overrides"] == {"pixel_weight": 1.0} and 0 <= row["dis_share"] <= 1
    assert tool.main(["--steps", "2", "--out", str(out), "--only", "pixel1"]) == 0
    assert len(calls) == 1  # the second call found the row done
    assert tool.main(["--steps", "2", "--out", str(out), "--only", "vae_reference"]) == 0
    vae = json.loads(out.read_text())["rows"]["vae_reference"]
    assert vae["mse_ratio"] > 0 and np.isnan(vae["dis_share"])  # a VAE has no discriminator


def test_the_balance_trials_tool_runs_on_dsprites_and_refuses_an_unknown_reading(tmp_path):
    import importlib.util
    import json

    from thesis_rl.core.results import project_root

    path = project_root() / "tools" / "vaegan_trials.py"
    spec = importlib.util.spec_from_file_location("vaegan_trials", path)
    tool = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(tool)
    out = tmp_path / "trials.json"
    args = ["--dataset", "dsprites", "--steps", "2", "--score-images", "8", "--out", str(out)]
    args.append("--only")
    assert tool.main([*args, "carracing_balance", "vae_reference"]) == 0
    rows = json.loads(out.read_text())["rows"]
    assert 0 <= rows["carracing_balance"]["dis_share"] <= 1
    assert rows["vae_reference"]["mse_ratio"] > 0 and np.isnan(rows["vae_reference"]["dis_share"])
    with pytest.raises(SystemExit):  # argparse's error: a CarRacing reading on dSprites
        tool.main([*args, "pixel1"])
