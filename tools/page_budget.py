"""A chapter keeps its teaching code and calls into the library for the rest: at most
:data:`HIDDEN_MAX` lines of code in cells hidden from the reader (tagged ``hide-*`` or
``remove-*``) and at most :data:`FILE_MAX` lines in all.

A chapter whose plumbing has not moved into ``thesis_rl.repro.chapters`` yet is held to the
ceilings in :data:`NOT_YET_MOVED`, its size when the check was written, so that it can shrink but
not grow; once it meets the budget, its entry goes.

Run as ``python -m tools.page_budget book/*.md`` (``make lint`` does); exits 1 naming every page
over its budget."""

from __future__ import annotations

import re
import sys
from pathlib import Path

HIDDEN_MAX = 300
"""the most lines of code a page hides (non-blank lines of cells tagged hide-* or remove-*)"""
FILE_MAX = 1000
"""the most lines a page's source holds"""
NOT_YET_MOVED = {
    "03_confidence": (HIDDEN_MAX, 1455),
    "04b_carracing": (520, 1880),
}
"""page stem -> (hidden lines, file lines) it may not exceed until its plumbing has moved: its
size when the check was written. Chapter 4's CarRacing page has moved part of its plumbing and
keeps a little room for the readings of the grid still being run. Chapter 3's plumbing has moved
and its hidden code is within budget; what keeps its file over is its prose and its shown code,
and it may not grow."""
_TAGGED = re.compile(r"^:tags:.*\b(hide|remove)-")


def count(text: str) -> tuple[int, int]:
    """(hidden code lines, file lines) of a MyST-markdown page's source ``text``."""
    lines = text.split("\n")
    hidden, i = 0, 0
    while i < len(lines):
        if not lines[i].startswith("```{code-cell}"):
            i += 1
            continue
        i += 1
        tagged = False
        while i < len(lines) and lines[i].startswith(":"):  # the cell's options
            tagged = tagged or bool(_TAGGED.match(lines[i]))
            i += 1
        while i < len(lines) and not lines[i].startswith("```"):
            hidden += tagged and bool(lines[i].strip())
            i += 1
        i += 1
    return hidden, len(lines)


def over_budget(pages: list[Path]) -> list[str]:
    """One line per page over its budget: what it holds against what it may."""
    problems = []
    for page in pages:
        hidden, total = count(page.read_text(encoding="utf-8"))
        hidden_max, file_max = NOT_YET_MOVED.get(page.stem, (HIDDEN_MAX, FILE_MAX))
        if hidden > max(hidden_max, HIDDEN_MAX):
            problems.append(f"{page}: {hidden} hidden code lines, at most {hidden_max}")
        if total > max(file_max, FILE_MAX):
            problems.append(f"{page}: {total} lines, at most {file_max}")
    return problems


def main(argv: list[str] | None = None) -> int:
    pages = [Path(a) for a in (sys.argv[1:] if argv is None else argv)]
    problems = over_budget(pages)
    for p in problems:
        print(p, file=sys.stderr)
    return 1 if problems else 0


if __name__ == "__main__":
    raise SystemExit(main())
