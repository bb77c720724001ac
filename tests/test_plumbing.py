"""Scale switch, result store, seeding, statistics and the claims registry."""

import csv
import dataclasses
import json

import numpy as np
import pytest

from thesis_rl.core import results, scale, seeding, stats
from thesis_rl.core.stats import Estimate
from thesis_rl.repro import claims, scorecard


@dataclasses.dataclass(frozen=True)
class Cfg:
    runs: int = 30
    lr: float = 3e-4


BUDGETS = scale.Budgets(smoke=dict(runs=2), book=dict(runs=10))


# ----------------------------------------------------------------------------- scale
def test_scale_default_is_book(monkeypatch):
    monkeypatch.delenv(scale.ENV_VAR, raising=False)
    assert scale.get_scale() == "book"


@pytest.mark.parametrize("name, runs", [("smoke", 2), ("book", 10), ("paper", 30)])
def test_scaled_reads_the_switch(monkeypatch, name, runs):
    monkeypatch.setenv(scale.ENV_VAR, name)
    assert scale.scaled(Cfg(), BUDGETS) == Cfg(runs=runs)


def test_unknown_scale_lists_valid_ones(monkeypatch):
    monkeypatch.setenv(scale.ENV_VAR, "huge")
    with pytest.raises(ValueError, match="smoke, book, paper"):
        scale.get_scale()


def test_budget_with_unknown_field_is_an_error():
    with pytest.raises(ValueError, match="unknown field"):
        scale.scaled(Cfg(), scale.Budgets(smoke=dict(epochs=1), book={}), "smoke")


@dataclasses.dataclass(frozen=True)
class Outer:
    inner: Cfg = Cfg()
    arm: str = "a"


def test_a_dotted_budget_reaches_into_a_composed_config():
    b = scale.Budgets(smoke={"inner.runs": 3, "arm": "b"}, book={})
    assert scale.scaled(Outer(), b, "smoke") == Outer(inner=Cfg(runs=3), arm="b")
    with pytest.raises(ValueError, match=r"unknown field\(s\) \['epochs'\]"):
        scale.scaled(Outer(), scale.Budgets(smoke={"inner.epochs": 1}, book={}), "smoke")


# ----------------------------------------------------------------------------- result store
def test_run_file_roundtrip(tmp_path):
    path = results.save_run(
        tmp_path / "r.json",
        {"episode": [1, 2, 3], "ret": [0.5, np.nan, 2.0]},
        config=Cfg(),
        seed=4,
        scale="smoke",
        wall_time_s=1.5,
    )
    run = results.load_run(path, required_columns=("episode", "ret"))
    np.testing.assert_array_equal(run.table["episode"], [1, 2, 3])
    assert np.isnan(run.table["ret"][1])
    assert run.meta["config"] == {"runs": 30, "lr": 3e-4}
    assert run.meta["seed"] == 4 and run.meta["scale"] == "smoke"
    assert "numpy" in run.meta["versions"] and "command" in run.meta
    assert list(tmp_path.iterdir()) == [path]  # no temporary file left behind
    assert run.frame().shape == (3, 2)


def test_truncated_run_file_is_a_clear_error(tmp_path):
    path = results.save_run(tmp_path / "r.json", {"x": [1, 2]}, config=Cfg(), seed=0, scale="book")
    path.write_text(path.read_text()[:40])
    with pytest.raises(results.RunFileError, match="r.json.*truncated or corrupt"):
        results.load_run(path)


def test_edited_run_file_fails_its_checksum(tmp_path):
    path = results.save_run(tmp_path / "r.json", {"x": [1, 2]}, config=Cfg(), seed=0, scale="book")
    doc = json.loads(path.read_text())
    doc["table"]["x"][0] = 99
    path.write_text(json.dumps(doc))
    with pytest.raises(results.RunFileError, match="checksum"):
        results.load_run(path)


def test_missing_file_and_missing_column(tmp_path):
    with pytest.raises(results.RunFileError, match="no such run file"):
        results.load_run(tmp_path / "nope.json")
    path = results.save_run(tmp_path / "r.json", {"x": [1]}, config=Cfg(), seed=0, scale="book")
    with pytest.raises(results.RunFileError, match="missing required column"):
        results.load_run(path, required_columns=("y",))


def test_unequal_columns_rejected_before_writing(tmp_path):
    with pytest.raises(ValueError, match="different lengths"):
        results.save_run(
            tmp_path / "r.json", {"x": [1], "y": [1, 2]}, config=Cfg(), seed=0, scale="book"
        )
    assert not (tmp_path / "r.json").exists()


def test_failed_atomic_write_keeps_the_old_file(tmp_path, monkeypatch):
    path = tmp_path / "f.txt"
    results.atomic_write_text(path, "old")

    def boom(*a, **k):
        raise OSError("disk full")

    monkeypatch.setattr(results.os, "replace", boom)
    with pytest.raises(OSError):
        results.atomic_write_text(path, "new")
    assert path.read_text() == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["f.txt"]


def test_checkpoint_roundtrip_and_corrupt(tmp_path):
    import torch

    p = tmp_path / "c.ckpt"
    assert results.load_checkpoint(p) is None
    results.save_checkpoint(p, {"step": 3, "w": torch.ones(2)})
    assert results.load_checkpoint(p)["step"] == 3
    p.write_bytes(b"garbage")
    with pytest.raises(results.RunFileError, match="could not be read"):
        results.load_checkpoint(p)


# ----------------------------------------------------------------------------- seeding
def test_seed_everything_repeats_numpy_and_torch():
    import torch

    def draw():
        rng = seeding.seed_everything(123)
        return rng.random(3), np.random.random(2), torch.randn(3).numpy()

    a, b = draw(), draw()
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x, y)


def test_seed_everything_seeds_an_env():
    import gymnasium as gym

    def obs():
        env = gym.make("Pendulum-v1")
        seeding.seed_everything(5, env)
        return env.reset(seed=5)[0], env.action_space.sample()

    (o1, a1), (o2, a2) = obs(), obs()
    np.testing.assert_array_equal(o1, o2)
    np.testing.assert_array_equal(a1, a2)


def test_bad_seed():
    with pytest.raises(ValueError, match="non-negative"):
        seeding.seed_everything(-1)


# ----------------------------------------------------------------------------- stats
def test_bootstrap_ci_covers_mean_and_shrinks_with_n():
    rng = np.random.default_rng(0)
    small, large = (
        stats.bootstrap_ci(rng.normal(2, 1, 10)),
        stats.bootstrap_ci(rng.normal(2, 1, 1000)),
    )
    assert small.low < small.value < small.high
    assert large.low < 2 < large.high
    assert (large.high - large.low) < (small.high - small.low)


def test_bootstrap_diff_and_iqm():
    d = stats.bootstrap_diff(np.full(20, 3.0) + np.arange(20) * 1e-3, np.zeros(20))
    assert d.low > 2.9
    assert stats.iqm(np.array([0, 1, 2, 3, 100.0])) == pytest.approx(2.0)


def test_t_interval_is_wider_than_the_bootstrap_with_three_runs():
    x = np.array([-23.1, -64.8, -9.2])
    t = stats.t_interval(x)
    assert t.value == pytest.approx(x.mean()) and t.n == 3
    # mean ± t(0.975, 2) · s / √3, with t(0.975, 2) = 4.303
    assert t.high - t.value == pytest.approx(4.3027 * x.std(ddof=1) / np.sqrt(3), rel=1e-4)
    b = stats.bootstrap_ci(x)
    assert t.low < b.low and b.high < t.high
    with pytest.raises(ValueError, match="at least two"):
        stats.t_interval(np.array([1.0]))


# ----------------------------------------------------------------------------- claims
def make_claim(value, low, high, kind="ordering", thesis_value=None, direction=1, scale_="paper"):
    return claims.Claim(
        id="test.claim",
        statement="A beats B",
        source="Fig. 0",
        kind=kind,
        measure="difference of means",
        ours=Estimate(value, low, high, 10),
        scale=scale_,
        thesis_value=thesis_value,
        direction=direction,
    )


@pytest.mark.parametrize(
    "args, expected",
    [
        ((2.0, 1.0, 3.0), claims.REPRODUCED),
        ((2.0, -1.0, 3.0), claims.PARTLY),
        ((-2.0, -3.0, -1.0), claims.NOT_REPRODUCED),
        ((-0.5, -3.0, 1.0), claims.INCONCLUSIVE),
        ((0.0, 0.0, 0.0), claims.INCONCLUSIVE),
    ],
)
def test_ordering_verdicts(args, expected):
    assert make_claim(*args).verdict == expected


def test_direction_minus_one_flips_the_sign():
    assert make_claim(-2.0, -3.0, -1.0, direction=-1).verdict == claims.REPRODUCED


def test_magnitude_verdicts():
    # thesis +31.84 %: inside our CI -> reproduced; our CI above it -> reproduced; below -> partly
    assert make_claim(30, 20, 40, "magnitude", 31.84).verdict == claims.REPRODUCED
    assert make_claim(50, 40, 60, "magnitude", 31.84).verdict == claims.REPRODUCED
    assert make_claim(10, 5, 15, "magnitude", 31.84).verdict == claims.PARTLY
    with pytest.raises(ValueError, match="thesis_value"):
        make_claim(1, 0, 2, "magnitude", None)


def test_non_paper_scale_is_labelled_provisional(tmp_path):
    c = make_claim(2.0, 1.0, 3.0, scale_="book")
    assert claims.verdict_label(c).startswith("not yet measured at paper scale")
    claims.record(c, tmp_path)
    table = scorecard.table(tmp_path)
    assert list(table["claim"]) == ["test.claim"]
    assert "provisional" in table["verdict"].iloc[0]


def test_record_roundtrip_and_corrupt_record(tmp_path):
    claims.record(make_claim(2.0, 1.0, 3.0), tmp_path)
    (loaded,) = claims.load_all(tmp_path)
    assert loaded.ours == Estimate(2.0, 1.0, 3.0, 10)
    (tmp_path / "bad.json").write_text("{")
    with pytest.raises(ValueError, match="bad.json"):
        claims.load_all(tmp_path)


def test_claim_validation():
    with pytest.raises(ValueError, match="kind"):
        make_claim(1, 0, 2, kind="vibes")
    with pytest.raises(ValueError, match="inside its own interval"):
        make_claim(5, 0, 2)


def test_opposite_sign_is_inconclusive_only_while_the_ci_includes_no_effect():
    # REPRODUCTION.md: opposite sign + CI through "no effect" -> inconclusive; CI excluding it ->
    # not reproduced
    assert make_claim(-0.5, -3.0, 1.0).verdict == claims.INCONCLUSIVE
    assert make_claim(-0.5, -3.0, -0.1).verdict == claims.NOT_REPRODUCED
    assert (
        make_claim(0.5, -1.0, 3.0, direction=-1).verdict == claims.INCONCLUSIVE
    )  # sign taken with direction
    assert make_claim(0.5, 0.1, 3.0, direction=-1).verdict == claims.NOT_REPRODUCED
    assert "inconclusive" in claims.verdict_label(make_claim(-0.5, -3.0, 1.0, scale_="book"))


def test_other_readings_roundtrip_get_their_own_verdict_and_export(tmp_path):
    other = claims.Reading(
        "pseudo-code reading", Estimate(-1.0, -2.0, -0.5, 10), measure="Algorithm 2 as printed"
    )
    c = dataclasses.replace(
        make_claim(2.0, 1.0, 3.0), reading="text reading", other_readings=(other,)
    )
    assert c.reading_verdict(other) == claims.NOT_REPRODUCED
    claims.record(c, tmp_path / "rec")
    (loaded,) = claims.load_all(tmp_path / "rec")
    assert loaded == c
    json_path, csv_path = scorecard.export(tmp_path / "out", tmp_path / "rec")
    doc = json.loads(json_path.read_text())
    assert (
        doc[0]["verdict"] == claims.REPRODUCED
        and doc[0]["other_readings"][0]["verdict"] == claims.NOT_REPRODUCED
    )
    rows = list(csv.DictReader(csv_path.open()))
    assert (
        rows[0]["id"] == "test.claim"
        and float(rows[0]["ci_low"]) == 1.0
        and "pseudo-code" in rows[0]["other_readings"]
    )
    html = scorecard.html(tmp_path / "rec")
    assert "<details>" in html and "pseudo-code reading" in html and "text reading" in html
    with pytest.raises(ValueError, match="inside its own interval"):
        claims.Reading("bad", Estimate(5.0, 0.0, 1.0, 3))


def test_scorecard_html_groups_by_chapter_and_escapes(tmp_path):
    assert scorecard.html(tmp_path) == ""
    c = dataclasses.replace(make_claim(2.0, 1.0, 3.0), id="ch2.a", statement="A < B & more")
    claims.record(c, tmp_path)
    out = scorecard.html(tmp_path)
    assert "Chapter 2" in out and "A &lt; B &amp; more" in out
    assert out.count("class='sc-badge'") == 2  # one in the summary, one in the row
    assert "sc-bar" in out and "white-space:nowrap" in out


def test_seeds_to_settle_scales_with_the_ci_width():
    from thesis_rl.core.stats import Estimate
    from thesis_rl.repro import claims

    def claim(value, low, high, n):
        return claims.Claim(
            id="x",
            statement="s",
            source="t",
            kind="ordering",
            measure="m",
            ours=Estimate(value, low, high, n),
            scale="paper",
        )

    # effect 1, half-width 2 with 5 runs: the half-width must shrink 2x, so 4x the runs
    assert claims.seeds_to_settle(claim(1.0, -1.0, 3.0, 5)) == 20
    assert claims.seeds_to_settle(claim(1.0, 0.5, 1.5, 5)) is None  # already excludes no effect
    assert claims.seeds_to_settle(claim(0.0, -1.0, 1.0, 5)) is None  # no effect measured
    assert (
        claims.seeds_to_settle(claim(-0.5, -1.0, 0.1, 3)) == 4
    )  # opposite sign: how many to refute
