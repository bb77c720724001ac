"""A chapter keeps its teaching code and calls into the library for the rest: at most
:data:`HIDDEN_MAX` lines of code in cells hidden from the reader (tagged ``hide-*`` or
``remove-*``) and at most :data:`FILE_MAX` lines in all.

A page whose plumbing has moved but whose prose and shown teaching code keep its source over
:data:`FILE_MAX` is held to a ceiling in :data:`LONG_PAGES`, its length when its plumbing had
moved, so that it can shrink but not grow.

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
LONG_PAGES = {
    "03_confidence": 1428,
    "04b_carracing": 1680,
}
"""page stem -> the most lines its source may hold, where its prose and its shown code keep it
over :data:`FILE_MAX`: Chapter 3 (about 600 lines of prose) and Chapter 4.2 (about 710, with room
for the readings of the grid still being run). Their hidden code is held to :data:`HIDDEN_MAX`
like every page's. Splitting such a page in two would change its address and its claim
records' ``page``, which the move keeps as they were."""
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
        file_max = LONG_PAGES.get(page.stem, FILE_MAX)
        if hidden > HIDDEN_MAX:
            problems.append(f"{page}: {hidden} hidden code lines, at most {HIDDEN_MAX}")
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
