"""The stored Chapter 4 models and metric scores under ``data/`` are the registry's runs: named by
its run-file scheme (``thesis-rl run ... --scale book --out-dir data`` reports them done), and each
recorded config is the one the registry runs for that variant, scale and seed."""

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from thesis_rl.core.results import load_checkpoint, load_run, project_root, run_stem
from thesis_rl.representation import latent
from thesis_rl.representation.generative import GenerativeConfig
from thesis_rl.repro import experiments
from thesis_rl.repro.runners import SCORED_DSPRITES
from thesis_rl.repro.settings import setting
from thesis_rl.repro.sweep import is_done

DATA = project_root() / "data"
MODELS = [("dsprites", "dsprites", v) for v in SCORED_DSPRITES] + [
    ("carracing_models", "carracing", m) for m in ("vae", "vaegan")
]


@pytest.mark.parametrize("experiment, prefix, variant", MODELS)
def test_a_stored_model_is_the_registry_s_book_run(experiment, prefix, variant):
    (task,) = experiments.tasks(experiment, "book", out_dir=DATA, variants=[variant])
    assert is_done(task), f"{task.out} is not stored"
    run = load_run(task.out)
    wanted = setting(f"{prefix}/{variant}", "book")
    assert run.meta["scale"] == "book" and run.meta["seed"] == task.seed
    # the stored files predate the field names learning_rate, minibatch_size, total_steps
    assert "steps" in run.meta["config"]
    assert GenerativeConfig.from_dict(run.meta["config"]) == wanted
    weights = load_checkpoint(f"{run_stem(task.out)}.pt")
    assert GenerativeConfig.from_dict(weights["cfg"]) == wanted and weights["seed"] == task.seed


def test_the_arms_read_the_stored_carracing_models():
    for model, stem in latent.MODEL_STEMS.items():
        (task,) = experiments.tasks("carracing_models", "book", out_dir=DATA, variants=[model])
        assert project_root() / f"{stem}.json.gz" == Path(task.out)


def test_the_stored_metric_scores_are_one_registry_run_per_metric_seed():
    planned = experiments.tasks("dsprites_metrics", "book", out_dir=DATA)
    planned = [t for t in planned if t.name.startswith("stored_models_")]
    assert [t.seed for t in planned] == list(range(10))
    wanted = dataclasses.asdict(setting("dsprites/metrics", "book"))
    names = [*SCORED_DSPRITES, "ground truth", "constant", "noise", "random projection"]
    for t in planned:
        assert is_done(t), f"{t.out} is not stored"
        run = load_run(t.out)
        assert run.meta["config"] == wanted and run.meta["seed"] == t.seed
        assert sorted(run.table["representation"]) == sorted(names)
        assert np.all(run.table["seed"] == t.seed)
        curves = run.meta["curves"]
        assert set(curves["seed"]) == {t.seed} and len(curves["epoch"]) == len(names) * 300
        # provenance of the five-seed run it was split from
        assert run.meta["command"].startswith("python -m thesis_rl.disentanglement")
        lo, hi = run.meta["split_from"]["seeds"]
        assert lo <= t.seed < hi


def test_the_balanced_dsprites_vaegan_is_stored_with_its_metric_scores_or_not_at_all():
    """The balanced VAE/GAN (``thesis-rl run dsprites --variant vaegan_balanced``) is the one the
    dSprites page ranks once stored; then its ten metric seeds must be stored too, each scoring
    it under its variant's name with the page's metric sizes."""
    (model,) = experiments.tasks("dsprites", "book", out_dir=DATA, variants=["vaegan_balanced"])
    scored = experiments.tasks(
        "dsprites_metrics", "book", out_dir=DATA, variants=["balanced_vaegan"]
    )
    if not is_done(model):
        assert not any(is_done(t) for t in scored), "metric scores of a model not stored"
        pytest.skip("the balanced dSprites VAE/GAN is not stored yet")
    run = load_run(model.out)
    assert GenerativeConfig.from_dict(run.meta["config"]) == setting(
        "dsprites/vaegan_balanced", "book"
    )
    assert [t.seed for t in scored] == list(range(10))
    wanted = dataclasses.asdict(setting("dsprites/metrics", "book"))
    for t in scored:
        assert is_done(t), f"{t.out} is not stored"
        r = load_run(t.out)
        assert r.meta["config"] == wanted and r.meta["seed"] == t.seed
        assert "vaegan_balanced" in set(r.table["representation"])


def test_the_dsprites_page_reads_every_metric_variant_but_disentanglement_lib_s_sizes():
    variants = set(experiments.get("dsprites_metrics").variants("book"))
    assert set(experiments.DSPRITES_PAGE_METRICS) == variants - {"dlib_sizes"}
    runs = experiments.stored_runs(
        "dsprites_metrics", "book", DATA / "dsprites_metrics", variants=["stored_models"]
    )
    assert [r.meta["seed"] for r in runs] == list(range(10))
    assert experiments.stored_runs("dsprites_metrics", "book", DATA / "nowhere") == []
