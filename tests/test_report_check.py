"""The replication report's check (``make check``) passes a sound report and fails a broken one.

A report is built from a stand-in build (``replication_fixtures``), printed to PDF in headless
Chromium and checked; then broken on purpose, once in each way the check guards against.
"""

import re

import pytest
from replication_fixtures import stand_in_build

from tools import bookcheck, report

why = bookcheck.browser_available() or report.poppler_available()
pytestmark = pytest.mark.skipif(why is not None, reason=f"the report check needs: {why}")


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    root = tmp_path_factory.mktemp("report")
    rec, html = stand_in_build(root)
    out = root / "out"
    report.build(rec, html, out, date="2026-01-02")
    return out


def _copy(built, tmp_path):
    import shutil

    out = tmp_path / "r"
    shutil.copytree(built, out)
    return out


def test_a_sound_report_passes(built):
    assert (built / report.PDF_NAME).read_bytes()[:5] == b"%PDF-"
    assert report.check(built) == []
    pages = sorted((built / "pages").glob("page-*.png"))
    assert len(pages) >= 2  # every page rendered


def test_a_missing_figure_fails(built, tmp_path):
    out = _copy(built, tmp_path)
    next((out / "figures").glob("*.png")).unlink()
    report.print_pdf(out / report.HTML_NAME, out / report.PDF_NAME)
    problems = report.check(out)
    assert any(p.startswith("figure file missing") for p in problems)
    assert any("the PDF draws 1 images, the HTML has 2 figures" in p for p in problems)
    assert any("broken_images" in p for p in problems)  # and the browser check sees it


def test_an_over_wide_table_fails(built, tmp_path):
    out = _copy(built, tmp_path)
    page = out / report.HTML_NAME
    wide = (
        "<table style='width:1400px;table-layout:auto'><tr>"
        + "".join(
            f"<td style='white-space:nowrap'>column{i}_with_a_long_name</td>" for i in range(12)
        )
        + "</tr></table>"
    )
    page.write_text(page.read_text().replace("<h2>3 Results</h2>", "<h2>3 Results</h2>" + wide))
    report.print_pdf(page, out / report.PDF_NAME)
    problems = report.check(out, browser=False)
    assert any(p.startswith("wider than the column in print: table") for p in problems)
    assert any(p.startswith("text outside the page") for p in problems), problems


def test_a_blank_page_fails(built, tmp_path):
    out = _copy(built, tmp_path)
    page = out / report.HTML_NAME
    gap = "<div style='break-before: page; break-after: page'></div>"
    head = "<h2>4 Discussion</h2>"
    page.write_text(page.read_text().replace(head, gap + head))
    report.print_pdf(page, out / report.PDF_NAME)
    problems = report.check(out, browser=False)
    assert any(re.match(r"blank page \d+", p) for p in problems), problems
