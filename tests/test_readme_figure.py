"""The front page's picture of "Does the thesis hold?" is not older than what it shows.

``tools/readme_figure.py`` (``make readme-figure``) writes the picture and a sidecar that
records the verdicts it shows and a hash of what they are computed from. These tests recompute
that hash from the working tree, compare the verdicts with the latest book build's claim
records where a build at the picture's scale is there, and check that the README shows the
sidecar's verdicts. The last tests make each check fail on purpose.
"""

from __future__ import annotations

import hashlib
import json
import os
import time
from pathlib import Path

import pytest

from tools import readme_figure as rf

ROOT = rf.ROOT
REFRESH = "refresh it: make book && make readme-figure"


@pytest.fixture(scope="module")
def sidecar() -> dict:
    assert (ROOT / rf.SIDECAR).is_file(), f"no {rf.SIDECAR}: {REFRESH}"
    return json.loads((ROOT / rf.SIDECAR).read_text(encoding="utf-8"))


def test_picture_is_small_and_is_the_sidecars(sidecar: dict) -> None:
    image = ROOT / rf.IMAGE
    assert image.is_file(), f"no {rf.IMAGE}: {REFRESH}"
    assert image.stat().st_size < rf.MAX_BYTES
    assert hashlib.sha256(image.read_bytes()).hexdigest() == sidecar["image_sha256"], (
        f"{rf.IMAGE} is not the picture {rf.SIDECAR} describes: {REFRESH}"
    )


def test_picture_is_not_older_than_its_inputs(sidecar: dict) -> None:
    assert rf.inputs_digest() == sidecar["inputs"], (
        "the stored runs under data/, the preface's headlines or the verdict rule changed "
        f"since {rf.IMAGE} was made: {REFRESH}"
    )


def test_picture_shows_the_latest_builds_verdicts(sidecar: dict) -> None:
    build = ROOT / "_build"
    records = rf.latest_records(build)
    scale = rf.build_scale(build)
    if records is None or scale != sidecar["build_scale"]:
        pytest.skip(f"no finished book build at {sidecar['build_scale']} scale to compare with")
    assert rf.headline_counts(records) == sidecar["headlines"], (
        f"the latest book build ({records}) counts other verdicts than {rf.IMAGE}: "
        "make readme-figure"
    )


def test_readme_shows_the_picture_and_its_verdicts(sidecar: dict) -> None:
    readme = (ROOT / rf.README).read_text(encoding="utf-8")
    assert rf.readme_block(sidecar) in readme, f"README.md's picture block is stale: {REFRESH}"


def test_book_scale_picture(sidecar: dict) -> None:
    """The front page shows what `make book` builds, not a smoke build."""
    assert sidecar["build_scale"] in ("book", "paper")


# The checks can fail.


def test_inputs_digest_moves_with_a_stored_run(tmp_path: Path) -> None:
    run = tmp_path / "data" / "exp" / "run_s0.json"
    run.parent.mkdir(parents=True)
    run.write_text('{"x": 1}')
    (tmp_path / "data" / "exp" / "run_s0.json.ckpt").write_text("partial")
    before = rf.inputs_digest(tmp_path)
    (tmp_path / "data" / "exp" / "run_s0.json.ckpt").write_text("more partial")
    assert rf.inputs_digest(tmp_path) == before  # a checkpoint is not a result
    progress = tmp_path / "data" / "exp" / "run_s0.progress.json.gz"
    progress.write_bytes(b"a run still training")
    assert rf.inputs_digest(tmp_path) == before  # nor is the progress record of one
    run.write_text('{"x": 2}')
    assert rf.inputs_digest(tmp_path) != before
    run.write_text('{"x": 1}')
    run.rename(run.with_name("run_s1.json"))
    assert rf.inputs_digest(tmp_path) != before


def test_verdict_rule_code_ignores_its_docstring() -> None:
    code = rf._verdict_rule_code()
    assert code.startswith("def verdict(")
    assert "REPRODUCTION.md" not in code  # the docstring's words


def test_headline_counts_see_a_changed_record(tmp_path: Path) -> None:
    from thesis_rl.core.stats import Estimate
    from thesis_rl.repro import claims

    def record(lo: float, hi: float) -> None:
        claim = claims.Claim(
            id="ch3.table3_1.hopper.ci",
            statement="s",
            source="Table 3.1",
            kind="ordering",
            measure="m",
            ours=Estimate((lo + hi) / 2, lo, hi, 10, "t"),
            scale="paper",
        )
        claims.record(claim, tmp_path)

    record(1.0, 2.0)
    first = rf.headline_counts(tmp_path)
    assert first[0]["verdicts"] == {claims.REPRODUCED: 1}
    record(-2.0, -1.0)
    assert rf.headline_counts(tmp_path) != first
    sidecar = {"headlines": first}
    assert rf.readme_block(sidecar) != rf.readme_block({"headlines": rf.headline_counts(tmp_path)})


def test_latest_records_is_the_most_recently_used_folder(tmp_path: Path) -> None:
    for name in ("old", "new"):
        (tmp_path / "claims" / name).mkdir(parents=True)
        (tmp_path / "claims" / name / "c.json").write_text("{}")
        time.sleep(0.01)
    past = time.time() - 100
    os.utime(tmp_path / "claims" / "old", (past, past))
    assert rf.latest_records(tmp_path).name == "new"
    assert rf.latest_records(tmp_path / "nothing") is None
