"""Where a run file is stored: its names, its suffix and its compression.

A run file (:mod:`thesis_rl.core.results`) is stored gzip-compressed as ``<stem>.json.gz``;
files written before compression are plain ``<stem>.json``. Every reader takes either name and
reads the one stored (:func:`stored_path`); a run's checkpoint and a model's weights share its
stem (:func:`checkpoint_of`, ``<stem>.pt``). The result store imports these, so
``thesis_rl.core.results.stored_path`` is the same function."""

from __future__ import annotations

import os
from pathlib import Path

RUN_SUFFIX = ".json.gz"
"""The suffix of a stored run file: JSON, gzip-compressed (a run's columns of floats shrink
about fourfold)."""


def run_stem(path: str | os.PathLike) -> str:
    """``path`` without its run-file suffix (``.json.gz`` or ``.json``): the stem that a model's
    weights (``<stem>.pt``) and checkpoints (``<stem>.json.ckpt``) share."""
    text = os.fspath(path)
    for suffix in (RUN_SUFFIX, ".json"):
        if text.endswith(suffix):
            return text[: -len(suffix)]
    return text


def run_name(path: str | os.PathLike) -> str:
    """The name of a run file without its folder and suffix (``hopper_paper_s0``)."""
    return Path(run_stem(path)).name


def stored_path(path: str | os.PathLike) -> Path:
    """The file that the run-file name ``path`` refers to: ``path`` itself where it exists, else
    the other of ``<stem>.json.gz`` and ``<stem>.json`` where that exists (a name written either
    way finds the compressed file, and a plain file stored before compression is still read),
    else the compressed name, where :func:`~thesis_rl.core.results.save_run` writes."""
    path = Path(path)
    if path.exists():
        return path
    stem = run_stem(path)
    for other in (Path(stem + RUN_SUFFIX), Path(stem + ".json")):
        if other.exists():
            return other
    return Path(stem + RUN_SUFFIX) if os.fspath(path).endswith((".json", RUN_SUFFIX)) else path


def checkpoint_of(path: str | os.PathLike) -> Path:
    """Where the run whose run file is ``path`` checkpoints: ``<stem>.json.ckpt``, whichever
    suffix ``path`` has (the name checkpoints had before run files were compressed, so a run
    started then resumes)."""
    return Path(run_stem(path) + ".json.ckpt")


def find_runs(folder: str | os.PathLike, pattern: str = "*") -> list[Path]:
    """The run files in ``folder`` whose stem matches the glob ``pattern``, sorted by name: each
    ``<stem>.json.gz``, and a plain ``<stem>.json`` where no compressed one has that stem."""
    folder = Path(folder)
    found = {run_stem(p): p for p in folder.glob(f"{pattern}.json")}
    found.update({run_stem(p): p for p in folder.glob(f"{pattern}{RUN_SUFFIX}")})
    return [found[k] for k in sorted(found)]


def run_exists(path: str | os.PathLike) -> bool:
    """Whether a run file named ``path`` (either suffix, :func:`stored_path`) is stored."""
    return stored_path(path).is_file()


def compressed(text: str) -> bytes:
    """``text`` as UTF-8, gzip-compressed reproducibly: no file name and time 0 in the header,
    so that the same run file gives the same bytes (and the same checksum of ``data/``)."""
    import gzip

    return gzip.compress(text.encode("utf-8"), compresslevel=9, mtime=0)
