"""The dSprites known-result machinery: Locatello et al.'s networks (no batch norm), MIG recorded
against steps as a run trains (and resumed exactly), the sanity check, and the pixel-weighted VAE
control's setting."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch
from torch import nn

from thesis_rl.representation import generative as gen
from thesis_rl.representation.data import DSprites
from thesis_rl.representation.known_result import MIG_FLOOR, known_result_check, mig_trace
from thesis_rl.repro.settings import BALANCED_VAEGAN, LOCATELLO_DSPRITES, setting

SMALL = dict(model="vae", beta=16.0, minibatch_size=8, batchnorm=False, bf16=False, log_every=2)


def _norms(model) -> int:
    return sum(
        isinstance(m, nn.BatchNorm2d) for n in model.networks().values() for m in n.modules()
    )


def test_the_locatello_networks_have_no_batch_norm_and_the_book_s_do():
    assert _norms(gen.build(gen.GenerativeConfig(**SMALL))) == 0
    assert _norms(gen.build(gen.GenerativeConfig(model="vaegan", batchnorm=False))) == 0
    assert _norms(gen.build(gen.GenerativeConfig())) == 7  # 4 encoder + 3 decoder layers
    cfg = setting("dsprites_locatello/beta16", "paper")
    assert (cfg.minibatch_size, cfg.learning_rate, cfg.total_steps) == (64, 1e-4, 300_000)
    assert not cfg.batchnorm and not cfg.bf16 and cfg.beta == 16.0
    assert {k: getattr(cfg, k) for k in LOCATELLO_DSPRITES} == LOCATELLO_DSPRITES


def test_mig_is_recorded_against_steps_and_a_resumed_run_records_the_same(tmp_path):
    cfg = gen.GenerativeConfig(**SMALL, total_steps=8)
    score = mig_trace(DSprites(), samples=128, seed=1)
    seen = []
    whole = gen.train(
        cfg,
        DSprites(),
        seed=2,
        evaluate=score,
        evaluate_every=3,
        on_evaluation=seen.append,
        progress=False,
    )
    ev = whole.evaluations
    assert ev["step"] == [0.0, 3.0, 6.0, 8.0]  # before the first update, every 3, and the last
    assert set(ev) >= {"mig", "mig_x", "mig_shape"} and all(0 <= m <= 1 for m in ev["mig"])
    assert len(seen) == 4 and whole.evaluation_config == {"samples": 128, "bins": 20, "seed": 1}
    ckpt = tmp_path / "c.ckpt"
    short = dataclasses.replace(cfg, total_steps=4)  # a shorter run, extended: its last row goes
    gen.train(
        short,
        DSprites(),
        seed=2,
        evaluate=score,
        evaluate_every=3,
        checkpoint_path=ckpt,
        checkpoint_every=2,
        progress=False,
    )
    longer = gen.train(
        cfg,
        DSprites(),
        seed=2,
        evaluate=score,
        evaluate_every=3,
        checkpoint_path=ckpt,
        checkpoint_every=2,
        progress=False,
    )

    def timeless(e):
        return {k: v for k, v in e.items() if k != "wall_time_s"}

    assert timeless(longer.evaluations) == timeless(ev) and longer.history == whole.history
    assert len(longer.evaluations["wall_time_s"]) == 4
    for a, b in zip(
        whole.model.encoder.state_dict().values(), longer.model.encoder.state_dict().values()
    ):
        assert torch.equal(a, b)
    # the evaluation draws from none of the training's generators
    plain = gen.train(cfg, DSprites(), seed=2, progress=False)
    assert plain.history == whole.history and plain.evaluations == {}
    old = tmp_path / "old.ckpt"  # a checkpoint from before the wall time was recorded
    gen.train(
        short,
        DSprites(),
        seed=2,
        evaluate=score,
        evaluate_every=3,
        checkpoint_path=old,
        checkpoint_every=2,
        progress=False,
    )
    state = torch.load(old, weights_only=False)
    state["evaluations"].pop("wall_time_s")
    torch.save(state, old)
    resumed = gen.train(
        cfg,
        DSprites(),
        seed=2,
        evaluate=score,
        evaluate_every=3,
        checkpoint_path=old,
        checkpoint_every=2,
        progress=False,
    )
    wall = resumed.evaluations["wall_time_s"]
    assert np.isnan(wall[:2]).all() and np.isfinite(wall[2:]).all()


def test_a_bad_trace_is_refused():
    with pytest.raises(ValueError, match="samples and bins"):
        mig_trace(DSprites(), samples=1)
    with pytest.raises(ValueError, match="evaluate_every"):
        gen.train(gen.GenerativeConfig(**SMALL, total_steps=1), DSprites(), evaluate_every=-1)


def test_the_known_result_check_says_which_part_fails():
    ok = known_result_check({"beta16": [0.2, 0.25, 0.22], "vae": [0.05, 0.07, 0.06]})
    assert ok["passed"] and ok["difference"]["low"] > 0 and ok["difference"]["kind"] == "welch"
    low = known_result_check({"beta16": [0.06, 0.05, 0.07], "vae": [0.01, 0.02, 0.015]})
    assert not low["passed"] and f"< {MIG_FLOOR}" in low["reason"]
    tie = known_result_check({"beta16": [0.12, 0.3, 0.11], "vae": [0.2, 0.1, 0.25]})
    assert not tie["passed"] and "reaches 0" in tie["reason"]
    one = known_result_check({"beta16": [0.3], "vae": [0.05]})
    assert not one["passed"] and "fewer than 2" in one["reason"]
    assert known_result_check({"vae": [0.1]})["reason"] == "no beta16 run has finished"


def test_the_pixel_weighted_vae_weighs_pixels_as_the_balanced_vaegan_and_has_no_discriminator():
    cfg = setting("carracing/vae_pixel", "paper")
    vaegan = setting("carracing/vaegan_balanced", "paper")
    assert cfg.model == "vae" and cfg.beta == pytest.approx(1 / BALANCED_VAEGAN["pixel_weight"])
    assert vaegan.pixel_weight / vaegan.beta == pytest.approx(1 / cfg.beta)  # 20 : 1 both
    assert gen.build(cfg).discriminator is None
    plain = setting("carracing/vae", "paper")
    differs = {k for k, v in dataclasses.asdict(cfg).items() if dataclasses.asdict(plain)[k] != v}
    assert differs == {"beta"}  # the one factor: the KL weight against the pixels
    x = torch.rand(4, 3, 64, 64)
    m = gen.build(dataclasses.replace(cfg, minibatch_size=4))
    logs = gen.vae_step(m, x)
    assert np.isclose(logs["loss"], logs["recon"] + cfg.beta * logs["kl"], rtol=1e-5)


def test_the_chapter_reads_finished_runs_and_runs_still_training(tmp_path):
    from thesis_rl.core.results import save_run
    from thesis_rl.repro import dsprites_runs, runners

    store = tmp_path / "dsprites_locatello"
    from thesis_rl.repro.experiments import REGISTRY

    params = REGISTRY["dsprites_locatello"].variants("smoke")["vae"]  # as the CLI passes them
    runners.run_dsprites_locatello(
        {**params, "scale": "smoke", "variant": "vae"}, 0, store / "vae_smoke_s0.json.gz"
    )
    assert not list(store.glob("*.progress.*"))  # the progress record goes once the run is done
    save_run(
        store / "beta16_smoke_s1.progress.json.gz",
        {"step": [0, 1], "mig": [0.01, 0.02], "wall_time_s": [float("nan"), 2.0]},
        config={},
        seed=1,
        scale="smoke",
    )
    traces = dsprites_runs.load_traces(store, "smoke")
    assert [(t.name, t.seed, t.finished) for t in traces] == [
        ("vae", 0, True),
        ("beta16", 1, False),
    ]
    done, going = traces
    assert list(done.steps) == [0, 1, 2, 3] and done.total_steps == 3
    assert going.done_steps == 1 and going.seconds_per_step == 2.0
    text = dsprites_runs.trace_text(traces)
    assert "still training (2 updates to go" in text and "not judged" in text
    assert "No run" in dsprites_runs.trace_text([])


def test_a_climbing_trace_is_projected_along_its_line_and_a_flat_one_is_short():
    from thesis_rl.repro import dsprites_runs

    def trace(mig):
        steps = 10_000.0 * np.arange(len(mig))
        return dsprites_runs.Trace(
            "beta16", 0, steps, np.asarray(mig, float), 300_000, False, None, ""
        )

    climbing = trace([0.01, 0.02, 0.03, 0.04, 0.05, 0.06])  # 0.001 per 1,000 updates
    p = dsprites_runs.projection(climbing)
    assert p.value == pytest.approx(0.31) and p.low == pytest.approx(p.high)  # exact line
    assert "on course for 0.1" in dsprites_runs.trace_text([climbing])
    flat = trace([0.03, 0.031, 0.029, 0.03, 0.031, 0.03])
    p = dsprites_runs.projection(flat)
    assert p.high < 0.1 and "short of 0.1" in dsprites_runs.trace_text([flat])
    assert flat.state == "training" and "no further seeds" not in dsprites_runs.trace_text([flat])
    assert dsprites_runs.projection(trace([0.01, 0.02])) is None  # too few evaluations


def test_a_run_whose_next_evaluation_would_pass_its_budget_has_stopped():
    from thesis_rl.repro import dsprites_runs

    budget = dsprites_runs.FIRST_RUN_HOURS * 3600
    steps = 10_000.0 * np.arange(14)  # 130,000 updates at 0.16 s an update: 5.8 hours
    mig = np.linspace(0.01, 0.037, 14)

    def trace(wall):
        return dsprites_runs.Trace("beta16", 0, steps, mig, 300_000, False, wall, "")

    going, spent = trace(budget - 3_000.0), trace(budget - 500.0)
    assert going.state == "training" and spent.state == "stopped at its budget"
    text = dsprites_runs.trace_text([spent])
    assert "it stopped there, at its budget of 6 hours on one core" in text
    assert "170,000 updates short of the recipe's 300,000" in text
    assert "no further seeds and no beta = 4" in text  # its projection is short of 0.1
