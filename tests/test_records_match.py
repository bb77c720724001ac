"""The move's regression check (tools.records_match): a fresh record identical to its snapshot
passes; a changed number, a missing record or an empty snapshot fails, naming the field."""

import json
from pathlib import Path

from tools import records_match

SNAPSHOTS = Path(__file__).resolve().parent / "records"


def _write(folder: Path, name: str, doc: dict) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / name).write_text(json.dumps(doc, indent=1, sort_keys=True))


def test_identical_records_pass_and_a_changed_or_missing_one_fails(tmp_path):
    doc = {"id": "ch9.x", "ours": {"value": 1.0, "low": 0.5, "high": 1.5}, "verdict": "reproduced"}
    _write(tmp_path / "snap", "ch9.x.json", doc)
    _write(tmp_path / "snap", "ch9.y.json", {**doc, "id": "ch9.y"})
    _write(tmp_path / "fresh", "ch9.x.json", doc)
    _write(tmp_path / "fresh", "ch9.y.json", {**doc, "id": "ch9.y"})
    assert records_match.mismatches(tmp_path / "snap", tmp_path / "fresh") == []
    _write(tmp_path / "fresh", "ch9.y.json", {**doc, "id": "ch9.y", "ours": {"value": 1.0000001}})
    (tmp_path / "fresh" / "ch9.x.json").unlink()
    problems = records_match.mismatches(tmp_path / "snap", tmp_path / "fresh")
    assert problems[0] == "ch9.x.json: not recorded by this run"
    assert problems[1].startswith("ch9.y.json: differs (ours:")
    assert records_match.main([str(tmp_path / "snap"), str(tmp_path / "fresh")]) == 1
    assert records_match.mismatches(tmp_path / "empty", tmp_path / "fresh")  # nothing to compare


BOOK_ONLY = {"ch4.check.beta_vae_beats_vae_mig.json"}
"""claims a page records at book scale only: Chapter 4.1's known result reads stored models that
the smoke scale does not score"""


def test_the_snapshots_hold_the_same_claims_at_both_scales():
    names = {s: sorted(p.name for p in (SNAPSHOTS / s).glob("*.json")) for s in ("smoke", "book")}
    assert names["smoke"] and sorted(set(names["smoke"]) | BOOK_ONLY) == names["book"]
    for scale, files in names.items():
        for name in files:
            doc = json.loads((SNAPSHOTS / scale / name).read_text())
            assert f"{doc['id']}.json" == name
