"""The regression check of moving a chapter's plumbing into the library: every claim record in a
snapshot folder must be byte-identical to the record of the same name that a fresh run of the
book wrote. The snapshot holds the records of the pages already moved (``tests/records/<scale>``),
taken before their move; ``make test`` compares the smoke-scale ones after it runs the pages.

Run as ``python -m tools.records_match SNAPSHOT CLAIMS_DIR``; exits 1 naming each record that is
missing or differs, and the first field where it does. A claim that changes on purpose (new
data, a new reading) gets a new snapshot: copy the fresh record over the old one."""

from __future__ import annotations

import json
import sys
from pathlib import Path


def _first_difference(old: dict, new: dict) -> str:
    for key in sorted(set(old) | set(new)):
        if old.get(key) != new.get(key):
            return f"{key}: {str(old.get(key))[:80]!r} -> {str(new.get(key))[:80]!r}"
    return "the same fields, written differently"


def mismatches(snapshot: str | Path, claims_dir: str | Path) -> list[str]:
    """One line per snapshot record that ``claims_dir`` lacks or holds with other bytes."""
    problems = []
    snaps = sorted(Path(snapshot).glob("*.json"))
    if not snaps:
        return [f"{snapshot}: no snapshot records"]
    for snap in snaps:
        fresh = Path(claims_dir) / snap.name
        if not fresh.exists():
            problems.append(f"{snap.name}: not recorded by this run")
        elif fresh.read_bytes() != snap.read_bytes():
            try:
                why = _first_difference(json.loads(snap.read_text()), json.loads(fresh.read_text()))
            except ValueError:
                why = "not JSON"
            problems.append(f"{snap.name}: differs ({why})")
    return problems


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    if len(args) != 2:
        print(__doc__, file=sys.stderr)
        return 2
    problems = mismatches(*args)
    for p in problems:
        print(p, file=sys.stderr)
    n = len(list(Path(args[0]).glob("*.json")))
    print(f"claim records: {n - len(problems)} of {n} as in {args[0]}")
    return 1 if problems else 0


if __name__ == "__main__":
    raise SystemExit(main())
