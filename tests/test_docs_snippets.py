"""Every snippet of the front page (README.md) and of the book's "Running the experiments"
page works.

Each fenced ``python`` block runs in a fresh interpreter, in an empty folder, at smoke scale.
Each line of a fenced ``bash`` block names something real: a ``make`` target (``make -n``
succeeds), a ``thesis-rl`` subcommand (``thesis-rl <cmd> --help`` exits 0), a script that
exists, or a program in ``.venv/bin``. The last tests feed the collector broken snippets and
check that it says so.
"""

from __future__ import annotations

import functools
import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
DOCS = ("README.md", "book/running.md")
BIN = Path(sys.executable).parent
PYTHON_TIMEOUT_S = 120
FENCE = re.compile(r"^(`{3,})\s*([\w+-]*)\s*$")


def fenced_blocks(text: str, language: str) -> list[tuple[int, str]]:
    """The fenced blocks of ``language`` in markdown ``text``, as (first line number, code)."""
    out, lines, i = [], text.splitlines(), 0
    while i < len(lines):
        m = FENCE.match(lines[i])
        if not m:
            i += 1
            continue
        fence, lang, start = m.group(1), m.group(2), i + 1
        i += 1
        while i < len(lines) and lines[i].strip() != fence:
            i += 1
        if lang == language:
            out.append((start + 1, "\n".join(lines[start:i]) + "\n"))
        i += 1
    return out


def _snippets(language: str) -> list:
    params = []
    for doc in DOCS:
        for line, code in fenced_blocks((ROOT / doc).read_text(encoding="utf-8"), language):
            params.append(pytest.param(code, id=f"{doc}:{line}"))
    return params


def _env() -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k not in ("MAKEFLAGS", "MFLAGS", "MAKELEVEL")}
    env.update(THESIS_RL_SCALE="smoke", MPLBACKEND="Agg", PYTHONDONTWRITEBYTECODE="1")
    env.pop("THESIS_RL_CLAIMS_DIR", None)
    return env


def run_python(code: str, cwd: Path) -> str | None:
    """Run ``code`` in a fresh interpreter in ``cwd``; ``None`` if it succeeds, else why not."""
    try:
        proc = subprocess.run(
            [sys.executable, "-c", code],
            cwd=cwd,
            env=_env(),
            capture_output=True,
            text=True,
            timeout=PYTHON_TIMEOUT_S,
        )
    except subprocess.TimeoutExpired:
        return f"took more than {PYTHON_TIMEOUT_S} s: give it a smaller budget"
    if proc.returncode:
        return f"exit status {proc.returncode}:\n{proc.stderr[-3000:]}"
    return None


def shell_commands(code: str) -> list[list[str]]:
    """The commands of a shell block as token lists: comments dropped, continued lines joined,
    ``&&``, ``||``, ``;`` and ``|`` split, leading ``VAR=value`` assignments removed."""
    out = []
    for line in code.replace("\\\n", " ").splitlines():
        lex = shlex.shlex(line, posix=True, punctuation_chars=True)
        lex.whitespace_split = True
        command: list[str] = []
        for token in [*lex, ";"]:
            if token in ("&&", "||", ";", "|", "&"):
                while command and re.match(r"^[A-Za-z_][A-Za-z0-9_]*=", command[0]):
                    command.pop(0)
                if command:
                    out.append(command)
                command = []
            else:
                command.append(token)
    return out


@functools.cache
def _exit_status(*cmd: str) -> tuple[int, str]:
    proc = subprocess.run(cmd, cwd=ROOT, env=_env(), capture_output=True, text=True, timeout=120)
    return proc.returncode, (proc.stderr or proc.stdout)[-800:]


def check_command(tokens: list[str], root: Path = ROOT) -> str | None:
    """``None`` if the command names a real make target, ``thesis-rl`` subcommand, script or
    ``.venv/bin`` program; else what is wrong."""
    prog, args = tokens[0], tokens[1:]
    if prog == "make":
        targets = [a for a in args if not a.startswith("-") and "=" not in a]
        assigns = [a for a in args if "=" in a and not a.startswith("-")]
        rc, err = _exit_status("make", "-n", "-C", str(root), *targets[:1], *assigns)
        return None if rc == 0 else f"make -n {' '.join(targets[:1])} fails: {err.strip()}"
    if Path(prog).name == "thesis-rl":
        cmd = [str(BIN / "thesis-rl"), *args[:1]]
        if not args or not args[0].startswith("-"):
            cmd.append("--help")
        rc, err = _exit_status(*cmd)
        return None if rc == 0 else f"{' '.join(cmd)} exits {rc}: {err.strip()}"
    if Path(prog).name in ("python", "python3"):
        if args[:1] == ["-m"]:
            found = _exit_status(sys.executable, "-c", f"import {args[1]}")[0] == 0
            return None if found else f"no module {args[1]}"
        script = next((a for a in args if not a.startswith("-")), None)
        if script is None or not (root / script).is_file():
            return f"no script {script} in the repository"
        return None
    if prog.startswith(".venv/bin/"):
        return None if (BIN / Path(prog).name).exists() else f"{prog} is not installed"
    return f"unknown program {prog!r}: extend tests/test_docs_snippets.py to check it"


@pytest.mark.parametrize("code", _snippets("python"))
def test_python_snippet_runs(code: str, tmp_path: Path) -> None:
    why = run_python(code, tmp_path)
    assert why is None, why


@pytest.mark.parametrize("code", _snippets("bash"))
def test_shell_snippet_names_real_commands(code: str) -> None:
    problems = [f"{' '.join(t)}: {why}" for t in shell_commands(code) if (why := check_command(t))]
    assert not problems, "\n".join(problems)


def test_every_doc_has_snippets() -> None:
    """The collector finds the blocks (a changed fence syntax would make every test vanish)."""
    assert len(_snippets("python")) >= 5
    assert len(_snippets("bash")) >= 5


BROKEN = """
Some prose.

```python
from thesis_rl.rl import mdp
mdp.no_such_function()
```

```bash
make no-such-target            # not in the Makefile
thesis-rl no-such-command --x  # not a subcommand
python tools/no_such_script.py
frobnicate --all
```

```text
not checked
```
"""


def test_collector_finds_and_fails_broken_snippets(tmp_path: Path) -> None:
    ((python_line, code),) = fenced_blocks(BROKEN, "python")
    assert python_line == 5
    why = run_python(code, tmp_path)
    assert why is not None and "no_such_function" in why
    assert run_python("print('ok')\n", tmp_path) is None
    ((_, shell),) = fenced_blocks(BROKEN, "bash")
    commands = shell_commands(shell)
    assert [c[0] for c in commands] == ["make", "thesis-rl", "python", "frobnicate"]
    assert all(check_command(c) for c in commands), [check_command(c) for c in commands]
    assert check_command(["make", "-n", "help"]) is None
    assert check_command(["thesis-rl", "list"]) is None


def test_shell_commands_drop_assignments_and_comments() -> None:
    code = (
        "THESIS_RL_SCALE=smoke make lab  # smallest budgets\n"
        "make test \\\n  PYTEST_JOBS=0\n"
        "make book && make readme-figure\n"
    )
    assert shell_commands(code) == [
        ["make", "lab"],
        ["make", "test", "PYTEST_JOBS=0"],
        ["make", "book"],
        ["make", "readme-figure"],
    ]
