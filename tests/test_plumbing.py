"""Scale switch, result store, seeding, statistics and the claims registry."""

import csv
import dataclasses
import gzip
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
    # the commit of the code the process runs, beside the one at save time
    assert run.meta["git_commit_at_start"] == results._START_COMMIT
    assert results.read_meta(path) == run.meta


def test_read_meta_is_cached_per_file_version_and_rejects_other_files(tmp_path):
    path = results.save_run(tmp_path / "r.json", {"x": [1]}, config=Cfg(), seed=1, scale="smoke")
    assert results.read_meta(path)["seed"] == 1
    results.save_run(path, {"x": [1, 2]}, config=Cfg(), seed=2, scale="smoke")
    assert results.read_meta(path)["seed"] == 2  # a rewritten file is read again
    (tmp_path / "other.json").write_text('{"a": 1}')
    with pytest.raises(results.RunFileError, match="not a thesis-rl run file"):
        results.read_meta(tmp_path / "other.json")
    with pytest.raises(results.RunFileError, match="no such run file"):
        results.read_meta(tmp_path / "missing.json")


def test_truncated_run_file_is_a_clear_error(tmp_path):
    path = results.save_run(tmp_path / "r.json", {"x": [1, 2]}, config=Cfg(), seed=0, scale="book")
    assert path.name == "r.json.gz"  # stored compressed, whichever suffix it was given
    text = gzip.decompress(path.read_bytes()).decode()
    path.write_bytes(path.read_bytes()[:40])  # a truncated gzip stream
    with pytest.raises(results.RunFileError, match="r.json.gz.*truncated or corrupt"):
        results.load_run(path)
    path.write_bytes(results.compressed(text[:40]))  # whole gzip, truncated JSON
    with pytest.raises(results.RunFileError, match="r.json.gz.*truncated or corrupt"):
        results.load_run(tmp_path / "r.json")  # the plain name finds the compressed file
    plain = tmp_path / "p.json"  # a plain file of the layout before compression
    plain.write_text(text[:40])
    with pytest.raises(results.RunFileError, match="p.json.*truncated or corrupt"):
        results.load_run(plain)


def test_run_files_are_compressed_reproducibly_and_plain_ones_still_read(tmp_path):
    a = results.save_run(
        tmp_path / "a.json.gz", {"x": [1.5, 2]}, config=Cfg(), seed=0, scale="book"
    )
    doc = json.loads(gzip.decompress(a.read_bytes()))
    again = results.write_run_document(tmp_path / "b.json", doc)
    assert again.read_bytes() == a.read_bytes()  # no time or name in the gzip header
    plain = tmp_path / "c.json"
    plain.write_text(json.dumps(doc))
    run = results.load_run(tmp_path / "c.json.gz")  # either name finds the stored file
    assert run.path == plain and list(run.table["x"]) == [1.5, 2]
    assert results.find_runs(tmp_path) == [a, again, plain]
    results.write_run_document(plain, doc)  # the compressed copy replaces the plain one
    assert not plain.exists() and results.run_exists(plain)


def test_edited_run_file_fails_its_checksum(tmp_path):
    path = results.save_run(tmp_path / "r.json", {"x": [1, 2]}, config=Cfg(), seed=0, scale="book")
    doc = json.loads(gzip.decompress(path.read_bytes()))
    doc["table"]["x"][0] = 99
    path.write_bytes(results.compressed(json.dumps(doc)))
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
    assert not (tmp_path / "r.json").exists() and not results.run_exists(tmp_path / "r.json")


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
        ((2.0, -1.0, 3.0), claims.INCONCLUSIVE),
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
    # thesis +31.84 %: inside our CI or below it -> reproduced
    assert make_claim(30, 20, 40, "magnitude", 31.84).verdict == claims.REPRODUCED
    assert make_claim(50, 40, 60, "magnitude", 31.84).verdict == claims.REPRODUCED
    # a real effect whose CI lies below the thesis's number -> smaller than claimed
    assert make_claim(10, 5, 15, "magnitude", 31.84).verdict == claims.SMALLER
    # CI includes 0 but not the thesis's number -> not reproduced (the thesis's size is ruled out)
    assert make_claim(5, -1, 15, "magnitude", 31.84).verdict == claims.NOT_REPRODUCED
    # CI includes 0 and the thesis's number -> inconclusive
    assert make_claim(5, -1, 40, "magnitude", 31.84).verdict == claims.INCONCLUSIVE
    # the opposite effect -> not reproduced
    assert make_claim(-5, -9, -1, "magnitude", 31.84).verdict == claims.NOT_REPRODUCED
    with pytest.raises(ValueError, match="thesis_value"):
        make_claim(1, 0, 2, "magnitude", None)


def test_table_3_1_hopper_is_not_reproduced_under_the_magnitude_rule():
    # Table 3.1, Hopper: ours -1.72 [-6.55, +3.48] against the thesis's +17.54 %: the thesis's
    # size is ruled out even though no effect is not
    c = make_claim(-1.72, -6.55, 3.48, "magnitude", 17.54)
    assert c.verdict == claims.NOT_REPRODUCED
    assert claims.runs_needed(c) is None  # the numbers decide it already


def test_verdict_of_an_estimate_equals_the_verdict_of_its_claim():
    est = Estimate(-1.72, -6.55, 3.48, n=5, method="t")
    assert claims.verdict_of(est, 17.54) == claims.NOT_REPRODUCED
    assert (
        claims.verdict_of(est, 17.54) == make_claim(-1.72, -6.55, 3.48, "magnitude", 17.54).verdict
    )
    # a negative thesis number sets the direction: -4.44 against ours of -6 [-9, -3]
    assert claims.verdict_of(Estimate(-6, -9, -3, n=5, method="t"), -4.44) == claims.REPRODUCED
    ok = make_claim(0.5, 0.2, 0.8, "check", None)
    ok = dataclasses.replace(ok, id="ch.check")
    bad = dataclasses.replace(make_claim(-0.5, -0.8, -0.2, "check", None), id="ch.bad")
    good = Estimate(40, 35, 45, n=5, method="t")
    assert claims.verdict_of(good, 31.84, checks=("ch.check",), recorded={"ch.check": ok}) == (
        claims.REPRODUCED
    )
    assert claims.verdict_of(good, 31.84, checks=("ch.bad",), recorded={"ch.bad": bad}) == (
        claims.CHECK_FAILED
    )


def test_a_failed_or_missing_check_withholds_the_verdict(tmp_path):
    check = dataclasses.replace(
        make_claim(-1.0, -2.0, -0.5), id="ch3.check.model_beats_copy", kind="check"
    )
    c = dataclasses.replace(make_claim(2.0, 1.0, 3.0), checks=(check.id,))
    assert c.verdict == claims.REPRODUCED  # the numbers' verdict
    assert claims.verdict(c, {}) == claims.CHECK_FAILED  # not recorded
    assert claims.verdict(c, {check.id: check}) == claims.CHECK_FAILED  # recorded, failing
    passing = dataclasses.replace(check, ours=Estimate(1.0, 0.5, 2.0, 10))
    assert claims.verdict(c, {check.id: passing}) == claims.REPRODUCED
    claims.record(check, tmp_path)
    path = claims.record(c, tmp_path)
    assert json.loads(path.read_text())["verdict"] == claims.CHECK_FAILED
    verdicts = dict(zip(*(scorecard.table(tmp_path)[k] for k in ("claim", "verdict"))))
    assert verdicts == {check.id: claims.NOT_REPRODUCED, c.id: claims.CHECK_FAILED}
    line = scorecard.claim_line(c, claims.checks_of(claims.load_all(tmp_path)))
    assert "rests on" in line and "ch3.check.model_beats_copy" in line
    assert line.count("class='sc-badge'") == 2  # the claim's verdict and its failing check's
    with pytest.raises(ValueError, match="does not rest on other checks"):
        dataclasses.replace(check, checks=("x",))


def test_depends_on_the_reading_when_another_reading_changes_the_verdict():
    other = claims.Reading("episode return", Estimate(0.5, -1.0, 2.0, 10))
    c = dataclasses.replace(make_claim(2.0, 1.0, 3.0), other_readings=(other,))
    assert c.depends_on_reading
    same = claims.Reading("episode return", Estimate(1.5, 0.5, 2.0, 10))
    assert not dataclasses.replace(c, other_readings=(same,)).depends_on_reading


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
    assert "class='sc-claim'" in html and "pseudo-code reading" in html and "text reading" in html
    with pytest.raises(ValueError, match="inside its own interval"):
        claims.Reading("bad", Estimate(5.0, 0.0, 1.0, 3))


def test_scorecard_html_groups_by_chapter_and_escapes(tmp_path):
    assert scorecard.html(tmp_path) == ""
    c = dataclasses.replace(make_claim(2.0, 1.0, 3.0), id="ch2.a", statement="A < B & more")
    claims.record(c, tmp_path)
    out = scorecard.html(tmp_path)
    assert "Chapter 2" in out and "A &lt; B &amp; more" in out
    assert out.count("class='sc-badge'") == 2  # one in the summary, one on the claim's line
    assert "sc-bar" in out and out.count("<details class='sc-claim'") == 1
    assert "data-key='verdict'" in out and "data-key='chapter'" in out and "<script>" in out


def test_a_record_carries_its_page_and_run_files_with_commits_and_command(tmp_path, monkeypatch):
    folder = tmp_path / "data" / "dyna_ppo"
    files = [
        results.save_run(
            folder / f"ppo__Hopper-v5_paper_s{s}.json",
            {"x": [1.0]},
            config={},
            seed=s,
            scale="paper",
            extra={"git_commit": f"abc{s}def0123"},
        )
        for s in (0, 1, 2)
    ]
    other = results.save_run(
        tmp_path / "elsewhere" / "odd.json",
        {"x": [1.0]},
        config={},
        seed=0,
        scale="paper",
        command="make odd",
        extra={"git_commit": None},
    )
    monkeypatch.setenv(claims.PAGE_ENV_VAR, "book/03_confidence")
    c = dataclasses.replace(make_claim(2.0, 1.0, 3.0), runs=[*files, other], section="table-3-1")
    (tmp_path / "rec").mkdir()
    claims.record(c, tmp_path / "rec")
    (loaded,) = claims.load_all(tmp_path / "rec")
    assert loaded.page == "book/03_confidence"
    assert loaded.runs[str(files[1])] == "abc1def0123" and loaded.runs[str(other)] == ""
    cmds = scorecard.commands(loaded.runs)
    assert cmds[0] == (
        f"thesis-rl run dyna_ppo --scale paper --out-dir {tmp_path / 'data'} "
        "--variant ppo__Hopper-v5 --seeds 0-2"
    )
    assert cmds[1:] == ["make odd"]
    line = scorecard.claim_line(loaded, {}, here="book/06b_scorecard")
    assert "href='03_confidence.html#table-3-1'" in line and "abc0def" in line
    monkeypatch.delenv(claims.PAGE_ENV_VAR)
    live = dataclasses.replace(make_claim(2.0, 1.0, 3.0), id="live")
    claims.record(live, tmp_path / "rec")
    assert "computed on that page" in scorecard.claim_line(claims.load_all(tmp_path / "rec")[0], {})


def test_runs_needed_scales_with_the_ci_width_to_the_nearer_of_0_and_the_thesis():
    def claim(value, low, high, n, kind="ordering", t=None):
        return claims.Claim(
            id="x",
            statement="s",
            source="t",
            kind=kind,
            measure="m",
            ours=Estimate(value, low, high, n),
            scale="paper",
            thesis_value=t,
        )

    # effect 1, half-width 2 with 5 runs: the half-width must shrink 2x, so 4x the runs
    assert claims.runs_needed(claim(1.0, -1.0, 3.0, 5)) == 20
    assert claims.runs_needed(claim(1.0, 0.5, 1.5, 5)) is None  # decided: reproduced
    assert claims.runs_needed(claim(0.0, -1.0, 1.0, 5)) is None  # on 0: no distance to measure
    assert claims.runs_needed(claim(-0.5, -1.0, 0.1, 3)) == 4  # opposite sign: 3 * (0.55/0.5)^2
    # magnitude: the distance to the thesis's number 4 (1) is nearer than to 0 (3)
    assert claims.runs_needed(claim(3.0, -1.0, 7.0, 5, "magnitude", 4.0)) == 80
    far = claim(0.1, -10.0, 10.2, 5)
    assert claims.runs_needed(far) > claims.RUNS_CAP
    assert claims.runs_needed_text(far) == "more than 1,000 runs"
    assert claims.runs_needed_text(claim(1.0, -1.0, 3.0, 5)) == "about 20 runs"


def test_the_books_interval_is_student_t_below_30_runs_and_bca_from_30():
    from scipy import stats as sps

    from thesis_rl.core import stats

    x = np.array([1.0, 2.0, 3.0, 4.0, 6.0])
    e = stats.ci(x)
    lo, hi = sps.t.interval(0.95, 4, loc=x.mean(), scale=sps.sem(x))
    assert e.method == "t" and np.isclose(e.low, lo) and np.isclose(e.high, hi)
    assert e.low < stats.bootstrap_ci(x).low  # the bootstrap over five values is narrower
    assert stats.ci(np.arange(10.0)).method == "t"  # 10 runs: still Student-t
    assert stats.ci(np.arange(29.0)).method == "t"
    assert stats.ci(x, np.median).method == "bootstrap"  # t is for means only
    d = stats.ci_diff(x, x[::-1], paired=True)
    assert d.method == "t" and np.isclose(d.low, stats.t_interval(x - x[::-1]).low)
    welch = stats.ci_diff(x, x + 1.0)
    assert welch.method == "welch" and np.isclose(welch.value, -1.0) and welch.low < -1 < welch.high
    # from 30 runs, scipy's BCa bootstrap
    y = np.random.default_rng(0).exponential(size=40)
    bca = stats.ci(y)
    ref = sps.bootstrap(
        (y,), np.mean, method="BCa", n_resamples=10_000, random_state=np.random.default_rng(0)
    ).confidence_interval
    assert bca.method == "bca" and np.isclose(bca.low, ref.low) and np.isclose(bca.high, ref.high)
    assert stats.ci_diff(y, y[::-1], paired=True).method == "bca"
    assert stats.ci_diff(y, y + 1.0).method == "bca"
    assert stats.ci(np.arange(40.0), np.median).method == "bca"
    rows = np.stack([y, 2 * y + 1], axis=1)  # a statistic of whole rows (a ratio of means)
    ratio = stats.ci(rows, lambda r: r[:, 1].mean() / r[:, 0].mean())
    assert ratio.method == "bca" and ratio.low < ratio.value < ratio.high
    same = stats.ci(np.ones(30))  # identical runs: no interval of noise to draw
    assert same.method == "constant" and same.low == same.high == 1.0
    assert stats.interval_kind(bca) == "BCa bootstrap" and stats.interval_kind(e) == "Student-t"


def test_the_t_interval_keeps_its_coverage_where_the_percentile_bootstrap_does_not():
    """REPRODUCTION.md's reason for the rule: at n = 10 a percentile bootstrap covers about
    91 % of the time where it claims 95 %; the t-interval keeps its 95 %."""
    from thesis_rl.core import stats

    rng = np.random.default_rng(1)
    hits_t = hits_boot = 0
    trials = 400
    for i in range(trials):
        x = rng.normal(size=10)
        e, b = stats.ci(x), stats.bootstrap_ci(x, n_boot=2000, seed=i)
        hits_t += e.low <= 0 <= e.high
        hits_boot += b.low <= 0 <= b.high
    assert hits_t / trials > 0.925  # about 0.95
    assert hits_boot / trials < hits_t / trials


def test_detectable_effect_matches_the_paired_t_test_power_tables():
    from thesis_rl.core import stats

    # G*Power, paired t-test, two-sided alpha = 0.05, power 0.8: d = 1.68 (n = 5), 0.996 (n = 10)
    assert abs(stats.detectable_effect(1.0, 5) - 1.68) < 0.01
    assert abs(stats.detectable_effect(1.0, 10) - 0.996) < 0.005
    assert np.isclose(stats.detectable_effect(2.0, 10), 2 * stats.detectable_effect(1.0, 10))
    assert stats.detectable_effect(1.0, 30) < stats.detectable_effect(1.0, 10)
    with pytest.raises(ValueError, match="at least 2 runs"):
        stats.detectable_effect(1.0, 1)


def test_headlines_count_the_verdicts_of_each_headline_from_the_records(tmp_path):
    empty = scorecard.headlines(tmp_path / "none")
    assert empty.count("not measured in this build") == len(scorecard.HEADLINES)
    rec = tmp_path / "rec"
    rec.mkdir()
    for i, (v, lo, hi) in enumerate([(2.0, 1.0, 3.0), (0.0, -1.0, 1.0)]):
        c = dataclasses.replace(make_claim(v, lo, hi), id=f"ch3.table3_1.env{i}", page="book/03_x")
        claims.record(c, rec)
    claims.record(dataclasses.replace(make_claim(1.0, 0.5, 2.0), id="ch9.other"), rec)
    out = scorecard.headlines(rec, here="book/00_preface")
    first = out.split("Table 3.1", 1)[1].split("</p>", 1)[0]
    assert "of 2 measured claims, 1 reproduced, 1 inconclusive (paper scale)." in first
    assert "href='03_x.html'" in first
    assert out.count("<details class='sc-claim'") == 2  # ch9.other is no headline
    assert out.count("not measured in this build") == len(scorecard.HEADLINES) - 1


def test_the_hierarchical_bootstrap_is_wider_than_a_run_level_one_when_groups_differ():
    rng = np.random.default_rng(0)
    # three encoders of different quality, ten PPO runs on each
    groups = [m + rng.normal(0, 1.0, 10) for m in (0.0, 5.0, 10.0)]
    runs = np.concatenate(groups)
    flat = stats.bootstrap_ci(runs)
    nested = stats.hierarchical_bootstrap(groups)
    assert nested.value == pytest.approx(np.mean([g.mean() for g in groups]))
    assert (nested.high - nested.low) > 2 * (flat.high - flat.low)
    assert nested.n == 30 and nested.method == "hierarchical bootstrap"
    # groups that do not differ: about as wide as the run-level interval
    same = [rng.normal(0, 1.0, 10) for _ in range(3)]
    flat_same = stats.bootstrap_ci(np.concatenate(same))
    nested_same = stats.hierarchical_bootstrap(same)
    assert (nested_same.high - nested_same.low) < 2 * (flat_same.high - flat_same.low)
    t = stats.t_over_groups(groups)
    assert t.n == 3 and t.method == "t over groups"
    assert t.low < nested.low and t.high > nested.high  # t on 3 means is wider still
    with pytest.raises(ValueError, match="empty"):
        stats.hierarchical_bootstrap([np.ones(3), []])


def test_the_nested_difference_of_two_arms_is_wider_than_welchs_when_encoders_differ():
    rng = np.random.default_rng(1)
    # arm a: three encoders of different quality; arm b: three alike, 3 or 4 runs each
    a = [m + rng.normal(0, 1.0, n) for m, n in ((0.0, 4), (6.0, 3), (12.0, 3))]
    b = [rng.normal(4.0, 1.0, n) for n in (4, 3, 3)]
    nested = stats.hierarchical_bootstrap_diff(a, b)
    plain = stats.welch_t_diff(np.concatenate(a), np.concatenate(b))
    want = np.mean([g.mean() for g in a]) - np.mean([g.mean() for g in b])
    assert nested.value == pytest.approx(want) and nested.n == 10
    assert plain.value == pytest.approx(np.concatenate(a).mean() - np.concatenate(b).mean())
    assert nested.method == "hierarchical bootstrap" and plain.method == "welch"
    # a run-level interval sees 10 runs where there are 3 encoders; the nested one does not
    flat = stats.bootstrap_diff(np.concatenate(a), np.concatenate(b))
    assert (nested.high - nested.low) > 1.5 * (flat.high - flat.low)
    with pytest.raises(ValueError, match="two runs per arm"):
        stats.welch_t_diff([1.0], [1.0, 2.0])
    with pytest.raises(ValueError, match="empty"):
        stats.hierarchical_bootstrap_diff(a, [np.ones(2), []])


def test_the_detectable_effect_of_a_claim_is_read_back_from_its_interval(tmp_path):
    rng = np.random.default_rng(3)
    x = rng.normal(2.0, 3.0, 6)
    c = dataclasses.replace(make_claim(0, 0, 0), ours=stats.ci(x))  # a t-interval, n = 6
    assert claims.detectable(c) == pytest.approx(stats.detectable_effect(x.std(ddof=1), 6))
    y = rng.normal(2.0, 3.0, 40)
    big = dataclasses.replace(c, ours=stats.ci(y))  # a bootstrap interval, n = 40
    direct = stats.detectable_effect(y.std(ddof=1), 40)
    assert claims.detectable(big) == pytest.approx(direct, rel=0.1)
    assert claims.detectable(dataclasses.replace(c, ours=Estimate(1, 1, 1, 1))) is None
    # a Welch interval of two groups is read as t on the smaller one
    w = stats.welch_t_diff(x, x[:4] + 1.0)
    assert w.n == 4 and stats.detectable_of(w) > stats.detectable_of(stats.ci(x))
    path = claims.record(c, tmp_path)
    doc = json.loads(path.read_text())
    assert doc["detectable"] == pytest.approx(claims.detectable(c))
    assert claims.load_all(tmp_path)[0].ours == c.ours  # the derived field is not a field
    assert "smallest detectable effect" in scorecard.html(tmp_path)


def test_a_checks_badge_reads_passes_or_fails(tmp_path):
    ok = dataclasses.replace(make_claim(0.5, 0.2, 0.8, "check"), id="ch9.check.ok")
    bad = dataclasses.replace(make_claim(-0.5, -0.8, -0.2, "check"), id="ch9.check.bad")
    thesis = dataclasses.replace(
        make_claim(0.5, 0.2, 0.8), id="ch9.claim", checks=("ch9.check.ok",)
    )
    for c in (ok, bad, thesis):
        claims.record(c, tmp_path)
    page = scorecard.html(tmp_path)
    assert ">passes</span>" in page and ">fails</span>" in page
    assert ">reproduced</span>" in page  # the thesis claim keeps the verdict's own word


def test_a_population_run_counts_its_share_of_the_core(tmp_path):
    """K runs of a population share one process: each counts a K-th of its wall time."""
    kw = dict(config={}, seed=0, scale="smoke", wall_time_s=600.0)
    alone = results.save_run(tmp_path / "alone.json", {"x": [1]}, **kw)
    pooled = results.save_run(
        tmp_path / "pooled.json",
        {"x": [1]},
        **kw,
        extra={"runner": {"mode": "population", "size": 4}},
    )
    unknown = results.save_run(
        tmp_path / "unknown.json", {"x": [1]}, config={}, seed=0, scale="smoke"
    )
    assert results.load_run(alone).cpu_share_s == 600.0
    assert results.load_run(pooled).cpu_share_s == 150.0
    assert results.load_run(unknown).cpu_share_s is None
