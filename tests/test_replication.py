"""The replication report's content (``thesis_rl.repro.replication``): computed from the records
and the built pages of a stand-in build, never typed in."""

import subprocess
import sys

import pytest
from replication_fixtures import stand_in_build

from thesis_rl.repro import claims, replication, replication_html, scorecard


@pytest.fixture
def build(tmp_path):
    return stand_in_build(tmp_path)


def test_the_abstract_counts_the_records_verdicts_and_says_the_prefaces_sentences(build):
    rec, html = build
    a = replication.gather(rec, html, date="2026-01-02", commit="abc1234")
    assert a.counts == {"reproduced": 1, "not reproduced": 1, "model check failed": 1}
    assert a.check_counts == (1, 2)
    recs = claims.load_all(rec)
    preface = scorecard.headline_groups(recs, claims.checks_of(recs))
    assert [h.sentence for h in a.headlines] == [h["sentence"] for h in preface]
    first, *heads = replication_html.abstract(a)
    assert "its 3 quantitative claims" in first and "1 reproduced" in first
    assert "2 validity checks" in first and "of which 1 pass" in first
    assert heads[0].startswith("Table 3.1, ") and "1 model check failed" in heads[0]
    # a record whose verdict changes changes the abstract: nothing in it is stored by hand
    c = next(c for c in recs if c.id == "ch3.table3_1.hopper.model")
    claims.record(
        claims.Claim(**{**c.__dict__, "ours": c.ours.__class__(-2.0, -3.0, -1.0, 10, "t")}), rec
    )
    b = replication.gather(rec, html, date="2026-01-02", commit="abc1234")
    assert b.counts == {"not reproduced": 2, "model check failed": 1}


def test_figures_and_answers_come_from_the_built_pages(build):
    rec, html = build
    a = replication.gather(rec, html, date="2026-01-02", commit="abc1234")
    t31 = a.headlines[0]
    assert t31.figure.label == "fig-ch3-35-deciding"
    assert t31.figure.image == (html / "_images" / "fig-ch3-35-deciding.png").resolve()
    assert t31.figure.caption == "Fig. 3.5 · mean return per epoch"
    assert t31.finding == "The answer. The gate keeps nothing."  # a section's first paragraph
    assert a.headlines[-1].finding == "On the bandit the static rate wins."  # an admonition's
    # a headline with no record shows no figure and no answer
    assert a.headlines[1].claims == () and a.headlines[1].figure is None
    assert a.headlines[1].sentence == "not measured in this build."
    # a page that was not built is an error that names it, not an empty section
    (html / "book" / "05a_entropy_lr.html").unlink()
    with pytest.raises(replication.BuildMissing, match="05a_entropy_lr.html"):
        replication.gather(rec, html)


def test_fig_4_9_shows_the_figure_of_the_grid_its_claim_reads():
    def claim(kind, folder):
        return claims.Claim(
            id=f"ch4.x.{kind}",
            statement="s",
            source="Fig. 4.9",
            kind=kind,
            measure="m",
            ours=claims.Estimate(1.0, 0.0, 2.0, 3),
            scale="paper",
            runs={f"data/{folder}/vae_paper_s0.json.gz": ""},
        )

    page, old = replication.figure_of("Fig. 4.9", [claim("ordering", "ch4_fig49")])
    assert (page, old) == ("book/04b_carracing", "fig-carracing-49-grid")
    # the claim, not a check beside it, decides which grid's figure is shown
    group = [claim("ordering", "ch4_drive"), claim("check", "ch4_fig49")]
    assert replication.figure_of("Fig. 4.9", group)[1] == "fig-carracing-49-drive"
    group = [claim("ordering", "ch4_fig49"), claim("check", "ch4_drive")]
    assert replication.figure_of("Fig. 4.9", group)[1] == "fig-carracing-49-grid"
    assert replication.figure_of("Fig. 3.6", [])[1] == "fig-ch3-1m"  # one figure: always it


def test_no_records_is_a_clear_error(tmp_path):
    with pytest.raises(replication.BuildMissing, match="no claim records"):
        replication.gather(tmp_path / "none", tmp_path)


def test_what_would_decide_names_the_failed_check_or_the_runs(build):
    rec, html = build
    a = replication.gather(rec, None)
    by_id = {c.id: c for c in a.claims}
    failed = by_id["ch3.table3_1.pendulum.model"]
    assert replication.what_would_decide(failed, a.checks) == (
        "passing its failed check ch3.check.agent_learns"
    )
    assert replication.what_would_decide(by_id["ch3.table3_1.hopper.model"], a.checks) == ""


def test_references_are_the_books_entries_that_the_pages_cite():
    refs, thesis = replication.references(["book/03_confidence"])
    assert thesis.startswith("Nagata, T. (2022). Towards Data Efficiency")
    assert any(r.startswith("Gal, Y. and Ghahramani, Z. (2016)") for r in refs.values())
    assert all("{" not in r and "\\" not in r for r in refs.values())
    assert (
        "Larsen, A. B. L., Sønderby, S. K."
        in replication.references(["book/04b_carracing"])[0]["larsen_2016"]
    )


def test_the_html_has_every_section_and_the_text_has_the_verdicts(build, tmp_path):
    rec, html = build
    a = replication.gather(rec, html, date="2026-01-02", commit="abc1234")
    figures = replication_html.copy_figures(a, tmp_path / "out")
    assert figures["fig-ch3-35-deciding"] == "figures/fig-ch3-35-deciding.png"
    assert (tmp_path / "out" / figures["fig-ch5-fig53"]).is_file()
    page = replication_html.to_html(a, figures)
    for title in (
        "Abstract",
        "1 Introduction",
        "2 Methods",
        "3 Results",
        "4 Discussion",
        "5 Reproducibility",
        "References",
    ):
        assert f"<h2>{title}</h2>" in page
    assert "commit <code>abc1234</code>" in page and "2026-01-02" in page
    assert page.count("<figure") == 2  # the two measured headlines with a figure
    assert "literal model" in page  # another reading, named in the methods
    assert "passing its failed check ch3.check.agent_learns" in page
    text = replication_html.to_text(a)
    assert "ABSTRACT" in text and "VERDICTS" in text
    assert "model check failed   table3_1.pendulum.model" in text
    assert "3 thesis claims: 1 reproduced, 1 not reproduced, 1 model check failed" in text


def test_thesis_rl_report_prints_the_abstract_and_the_verdicts(build, tmp_path):
    rec, _ = build
    cmd = [sys.executable, "-m", "thesis_rl.repro.cli", "report", "--dir", str(rec)]
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert "ABSTRACT" in out.stdout and "reproduced           table3_1.hopper.model" in out.stdout
    empty = subprocess.run(
        [*cmd[:-1], str(tmp_path / "none")], capture_output=True, text=True, timeout=120
    )
    assert empty.returncode == 1 and "no claim records" in empty.stderr
