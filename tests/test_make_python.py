"""The wrong Python: make stops before creating anything and says how to set PYTHON=."""

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).parents[1]
pytestmark = pytest.mark.skipif(shutil.which("make") is None, reason="make is not installed")


@pytest.fixture
def checkout(tmp_path):
    """A copy of the build files in an empty folder (no .venv), so a make run there is
    observable."""
    for name in ("Makefile", "pyproject.toml", "requirements.lock"):
        shutil.copy(ROOT / name, tmp_path / name)
    (tmp_path / "book").mkdir()
    return tmp_path


def _fake_python(folder: Path, version: str) -> Path:
    """A python3 that says it is ``version`` and logs every call (it would create .venv if
    asked)."""
    folder.mkdir(exist_ok=True)
    exe = folder / "python3"
    exe.write_text(f"""#!/bin/sh
echo "$@" >> "{folder}/calls.log"
case "$1" in
  -c) echo "{version}" ;;
  -m) mkdir -p .venv/bin ;;
esac
""")
    exe.chmod(0o755)
    return exe


def _make(checkout, *args, path_first=None):
    env = {**os.environ, "MAKEFLAGS": ""}
    env.pop("PYTHON", None)
    if path_first:
        env["PATH"] = f"{path_first}:{env['PATH']}"
    return subprocess.run(
        ["make", "--no-print-directory", "-C", str(checkout), *args],
        capture_output=True,
        text=True,
        env=env,
        timeout=60,
    )


@pytest.mark.parametrize("target", ["venv", "test", "book"])
def test_another_python3_on_path_stops_make_before_anything_is_created(checkout, target):
    fake = _fake_python(checkout.parent / f"fakebin-{target}", "3.12")
    before = sorted(p.name for p in checkout.iterdir())
    r = _make(checkout, target, path_first=fake.parent)
    assert r.returncode != 0
    assert "needs Python 3.11" in r.stderr and "PYTHON=python3 is 3.12" in r.stderr
    assert "make test PYTHON=python3.11" in r.stderr
    assert sorted(p.name for p in checkout.iterdir()) == before  # no .venv, no build/ folder
    assert (fake.parent / "calls.log").read_text().splitlines() == [
        '-c import sys; print("%d.%d" % sys.version_info[:2])'
    ]


def test_a_missing_interpreter_is_named(checkout):
    r = _make(checkout, "venv", "PYTHON=/nonexistent/python3.11")
    assert (
        r.returncode != 0 and "PYTHON=/nonexistent/python3.11 is not a working Python" in r.stderr
    )
    assert not (checkout / ".venv").exists()


def test_the_check_passes_for_python_3_11(checkout):
    if sys.version_info[:2] != (3, 11):
        pytest.skip("this interpreter is not 3.11")
    r = _make(checkout, "check-python", f"PYTHON={sys.executable}")
    assert r.returncode == 0, r.stderr
    fake = _fake_python(checkout.parent / "fakebin-ok", "3.11")
    assert _make(checkout, "check-python", path_first=fake.parent).returncode == 0
