"""The student's path, ``make lab``: the 'lab' extra (JupyterLab with jupytext's Jupyter
integration) is pinned in requirements.lock together with everything it pulls in, a chapter
opens, changes and saves as a notebook through a real JupyterLab server, and a chapter converted
with jupytext executes headless (``jupyter execute``) at smoke scale.

The pin check of the extra runs everywhere; the check of what it pulls in runs where JupyterLab
is installed. The server and execution tests run in ``make check-lab``, which installs the extra
(as ``make lab`` does) and sets ``THESIS_RL_TEST_LAB=1``; then a missing JupyterLab is an error,
not a skip. ``make test`` skips them: it runs every chapter through nbmake already, and the extra
is not part of the test environment.
"""

import json
import os
import re
import secrets
import socket
import subprocess
import sys
import time
import tomllib
import urllib.error
import urllib.request
from importlib import metadata
from pathlib import Path

import pytest
from packaging.requirements import Requirement

ROOT = Path(__file__).parents[1]
BIN = Path(sys.executable).parent
LAB_TEST = os.environ.get("THESIS_RL_TEST_LAB") == "1"
# a small chapter, seconds at smoke scale
CHAPTER = ROOT / "book" / "05a_entropy_lr.md"
# installed with the interpreter by `python -m venv`, never pinned in the lock
VENV_TOOLS = {"pip", "setuptools", "wheel"}

needs_lab = pytest.mark.skipif(
    not LAB_TEST,
    reason="JupyterLab is tested by `make check-lab`, which installs the 'lab' extra",
)


def _canon(name: str) -> str:
    return re.sub(r"[-_.]+", "-", name).lower()


def _lock() -> dict[str, str]:
    pins: dict[str, str] = {}
    for raw in (ROOT / "requirements.lock").read_text().splitlines():
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        name, sep, version = line.partition("==")
        assert sep and version.strip(), f"requirements.lock: {raw!r} is not pinned with =="
        assert _canon(name) not in pins, f"requirements.lock pins {name.strip()} twice"
        pins[_canon(name)] = version.strip()
    return pins


def _lab_extra() -> list[Requirement]:
    pyproject = tomllib.loads((ROOT / "pyproject.toml").read_text())
    return [Requirement(s) for s in pyproject["project"]["optional-dependencies"]["lab"]]


def test_every_package_of_the_lab_extra_is_pinned_in_the_lock():
    lock = _lock()
    extra = _lab_extra()
    assert {_canon(r.name) for r in extra} >= {"jupyterlab", "jupytext"}
    for req in extra:
        (spec,) = req.specifier  # exactly one specifier, ==
        assert spec.operator == "==", f"lab extra: {req} is not pinned with =="
        assert lock.get(_canon(req.name)) == spec.version, (
            f"lab extra pins {req}, requirements.lock has {lock.get(_canon(req.name))}"
        )


def _closure(top: str) -> dict[str, str]:
    """Every installed distribution that ``top`` needs (its extras' markers evaluated), with its
    installed version."""
    found: dict[str, str] = {}
    seen: set[tuple[str, str]] = set()
    todo = [Requirement(top)]
    while todo:
        req = todo.pop()
        key = _canon(req.name)
        extras = {""} | set(req.extras)
        if all((key, e) in seen for e in extras):
            continue
        seen.update((key, e) for e in extras)
        try:
            dist = metadata.distribution(req.name)
        except metadata.PackageNotFoundError:
            pytest.fail(f"{req.name} (needed by the 'lab' extra) is not installed")
        found[key] = dist.version
        for spec in dist.requires or []:
            sub = Requirement(spec)
            if sub.marker is None or any(sub.marker.evaluate({"extra": e}) for e in extras):
                todo.append(sub)
    return found


def test_what_jupyterlab_pulls_in_is_pinned_in_the_lock_at_the_installed_version():
    try:
        metadata.distribution("jupyterlab")
    except metadata.PackageNotFoundError:
        if LAB_TEST:
            raise
        pytest.skip("JupyterLab is not installed (`make lab` or `make check-lab` installs it)")
    lock = _lock()
    installed: dict[str, str] = {}
    for req in _lab_extra():
        installed |= _closure(str(req))
    unpinned = sorted(k for k in installed if k not in lock and k not in VENV_TOOLS)
    assert not unpinned, (
        f"installed for the 'lab' extra but not pinned in requirements.lock: {unpinned}"
    )
    drift = {k: (v, lock[k]) for k, v in installed.items() if k in lock and lock[k] != v}
    assert not drift, f"installed version differs from requirements.lock (installed, lock): {drift}"


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _get(url: str, token: str) -> dict:
    req = urllib.request.Request(url, headers={"Authorization": f"token {token}"})
    with urllib.request.urlopen(req, timeout=30) as r:
        return json.loads(r.read())


def _put(url: str, token: str, body: dict) -> dict:
    req = urllib.request.Request(
        url,
        data=json.dumps(body).encode(),
        method="PUT",
        headers={"Authorization": f"token {token}", "Content-Type": "application/json"},
    )
    with urllib.request.urlopen(req, timeout=30) as r:
        return json.loads(r.read())


@needs_lab
def test_jupyterlab_opens_changes_and_saves_a_chapter_as_a_notebook(tmp_path):
    """What a student does in `make lab`: the .md chapter is served as a notebook (jupytext's
    contents manager), an edited cell saved from the notebook lands in the .md, and a double click
    opens a chapter as a notebook (the settings override `make lab` installs)."""
    (tmp_path / CHAPTER.name).write_text(CHAPTER.read_text())
    port, token = _free_port(), secrets.token_hex(16)
    log = tmp_path / "lab.log"
    with open(log, "w") as out:
        proc = subprocess.Popen(
            [
                str(BIN / "jupyter"),
                "lab",
                "--no-browser",
                f"--ServerApp.port={port}",
                "--ServerApp.ip=127.0.0.1",
                f"--IdentityProvider.token={token}",
                *(["--allow-root"] if os.geteuid() == 0 else []),  # as `make lab` does
                str(tmp_path),
            ],
            stdout=out,
            stderr=subprocess.STDOUT,
        )
    base = f"http://127.0.0.1:{port}"
    try:
        deadline = time.monotonic() + 120
        while True:
            try:
                _get(f"{base}/api/status", token)
                break
            except (urllib.error.URLError, ConnectionError):
                assert proc.poll() is None, f"jupyter lab exited:\n{log.read_text()}"
                assert time.monotonic() < deadline, f"jupyter lab did not start:\n{log.read_text()}"
                time.sleep(0.5)
        url = f"{base}/api/contents/{CHAPTER.name}"
        model = _get(f"{url}?type=notebook&content=1", token)
        assert model["type"] == "notebook" and model["format"] == "json"
        cells = model["content"]["cells"]
        code = [c for c in cells if c["cell_type"] == "code"]
        assert code and any(c["cell_type"] == "markdown" for c in cells)
        code[0]["source"] = "# a student's change\n" + "".join(code[0]["source"])
        _put(url, token, {"type": "notebook", "format": "json", "content": model["content"]})
        saved = (tmp_path / CHAPTER.name).read_text()
        assert "# a student's change\n" in saved and "format_name: myst" in saved
        assert "```{code-cell} ipython3" in saved  # still the MyST chapter, no .ipynb beside it
        assert not list(tmp_path.glob("*.ipynb"))
        settings = _get(f"{base}/lab/api/settings/@jupyterlab/docmanager-extension:plugin", token)
        # the override becomes the setting's default (a user's own setting would still win)
        viewers = settings["schema"]["properties"]["defaultViewers"]["default"]
        assert viewers.get("markdown") == "Jupytext Notebook", viewers
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


@needs_lab
def test_a_chapter_converted_with_jupytext_executes_headless_at_smoke_scale(tmp_path):
    import jupytext
    import nbformat

    notebook = tmp_path / (CHAPTER.stem + ".ipynb")
    jupytext.write(jupytext.read(CHAPTER), notebook)
    claims_dir = tmp_path / "claims"
    env = {**os.environ, "THESIS_RL_SCALE": "smoke", "THESIS_RL_CLAIMS_DIR": str(claims_dir)}
    proc = subprocess.run(
        [
            str(BIN / "jupyter"),
            "execute",
            "--timeout=600",
            "--output=executed",
            str(notebook),
        ],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert proc.returncode == 0, proc.stdout[-4000:] + proc.stderr[-4000:]
    nb = nbformat.read(tmp_path / "executed.ipynb", as_version=4)
    code = [c for c in nb.cells if c.cell_type == "code"]
    assert code and all(c.execution_count for c in code)
    errors = [o for c in code for o in c.outputs if o.output_type == "error"]
    assert not errors, errors
    assert any(claims_dir.rglob("*")), "the chapter recorded no claims in THESIS_RL_CLAIMS_DIR"
