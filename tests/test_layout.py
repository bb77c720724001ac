"""The package's layout holds: layers by concern, nothing imports upward, no cycles, small files."""

from pathlib import Path

from tools import layout

ROOT = Path(__file__).resolve().parents[1] / "src" / "thesis_rl"
MAX_LINES = 550  # "no module over about 500 lines"


def test_nothing_imports_upward_and_there_are_no_cycles():
    es = layout.edges(ROOT)
    assert layout.upward(es) == []
    assert layout.cycles(es) == []


def test_every_module_lives_in_a_layer_and_stays_small():
    r = layout.report(ROOT)
    for name in r["sizes"]:
        assert layout.layer(name) is not None, (
            f"{name} is outside core/, rl/, representation/, repro/"
        )
    big = {n: s for n, s in r["sizes"].items() if s > MAX_LINES}
    assert not big, f"modules over {MAX_LINES} lines: {big}"


def test_the_checker_finds_an_upward_import_and_a_cycle(tmp_path):
    pkg = tmp_path / "thesis_rl"
    for sub in ("core", "repro"):
        (pkg / sub).mkdir(parents=True)
        (pkg / sub / "__init__.py").write_text("")
    (pkg / "__init__.py").write_text("")
    (pkg / "core" / "a.py").write_text("from thesis_rl.repro import b\n")
    (pkg / "repro" / "b.py").write_text("from thesis_rl.core import a\n")
    es = layout.edges(pkg)
    assert layout.upward(es) == [("thesis_rl.core.a", "thesis_rl.repro.b")]
    assert layout.cycles(es) == [["thesis_rl.core.a", "thesis_rl.repro.b"]]


def test_the_chapters_modules_sit_above_the_rest_of_repro(tmp_path):
    pkg = tmp_path / "thesis_rl"
    (pkg / "repro" / "chapters").mkdir(parents=True)
    for init in (pkg, pkg / "repro", pkg / "repro" / "chapters"):
        (init / "__init__.py").write_text("")
    (pkg / "repro" / "claims.py").write_text("from thesis_rl.repro.chapters import ch\n")
    (pkg / "repro" / "chapters" / "ch.py").write_text("from thesis_rl.repro import other\n")
    (pkg / "repro" / "other.py").write_text("")
    es = layout.edges(pkg)
    assert layout.upward(es) == [("thesis_rl.repro.claims", "thesis_rl.repro.chapters.ch")]
