"""The README's picture of the replication report's first page is not older than what it shows.

``python -m tools.report picture`` (run by ``make readme-figure``) writes the picture and a
sidecar with the build's scale, the verdicts the report counts and the hash of what they are
computed from (``tools.readme_figure.inputs_digest``), which these tests recompute.
"""

from __future__ import annotations

import hashlib
import json

import pytest

from tools import readme_figure as rf
from tools import report

ROOT = report.ROOT
REFRESH = "refresh it: make book && make readme-figure"


@pytest.fixture(scope="module")
def sidecar() -> dict:
    path = ROOT / report.PICTURE_SIDECAR
    assert path.is_file(), f"no {report.PICTURE_SIDECAR}: {REFRESH}"
    return json.loads(path.read_text(encoding="utf-8"))


def test_picture_is_small_and_is_the_sidecars(sidecar: dict) -> None:
    image = ROOT / report.PICTURE
    assert image.is_file() and image.stat().st_size < rf.MAX_BYTES
    assert hashlib.sha256(image.read_bytes()).hexdigest() == sidecar["image_sha256"], REFRESH


def test_picture_is_of_a_book_scale_report_of_todays_runs(sidecar: dict) -> None:
    assert sidecar["build_scale"] == "book", REFRESH
    assert sidecar["inputs"] == rf.inputs_digest(), f"the stored runs changed since: {REFRESH}"
    # the same runs as the preface's picture: both pictures show one build
    front = json.loads((ROOT / rf.SIDECAR).read_text(encoding="utf-8"))
    assert sidecar["inputs"] == front["inputs"]


def test_readme_shows_the_report_and_says_how_to_make_it() -> None:
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    assert f"]({report.PICTURE.as_posix()})" in text
    assert "make report" in text and "thesis-rl report" in text
