"""Store the run files of ``data/`` compressed: every plain ``<stem>.json`` run file becomes
``<stem>.json.gz`` with the same document (the same meta, table and checksum), and the plain
file goes once the compressed one validates. Other JSON files (a trials table, a resume record)
are left as they are. Running it again changes nothing::

    .venv/bin/python tools/compress_runs.py            # compress data/
    .venv/bin/python tools/compress_runs.py --check    # exit 1 if a plain run file is left
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from thesis_rl.core import results


def plain_run_files(data: Path) -> list[Path]:
    """The run files under ``data`` still stored as plain JSON (what validates as a run file;
    the progress record of a run going on now is one too)."""
    found = []
    for path in sorted(data.rglob("*.json")):
        try:
            results.load_run(path)
        except results.RunFileError:
            continue  # not a run file
        found.append(path)
    return found


def compress(path: Path) -> Path:
    """``path`` stored as ``<stem>.json.gz``; :class:`RunFileError` (and the plain file kept)
    unless the compressed one reads back as the same run."""
    results.load_run(path)  # it validates, checksum included
    doc = results._read_run_file(path)
    stem = results.run_stem(path)
    written = results.atomic_write_bytes(
        stem + results.RUN_SUFFIX, results.compressed(json.dumps(doc, sort_keys=True))
    )
    results.load_run(written)
    if results._read_run_file(written) != doc:
        written.unlink()
        raise results.RunFileError(f"{path}: the compressed copy reads back differently; kept")
    path.unlink()
    return written


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--data", default=str(results.project_root() / "data"))
    parser.add_argument("--check", action="store_true", help="report, change nothing")
    args = parser.parse_args(argv)
    plain = plain_run_files(Path(args.data))
    for path in plain:
        if args.check:
            print(f"not compressed: {path}")
        else:
            size = path.stat().st_size
            new = compress(path)
            print(f"{path} -> {new.name} ({size / 1e6:.2f} -> {new.stat().st_size / 1e6:.2f} MB)")
    print(f"{len(plain)} run file(s) {'not compressed' if args.check else 'compressed'}")
    return 1 if args.check and plain else 0


if __name__ == "__main__":
    sys.exit(main())
