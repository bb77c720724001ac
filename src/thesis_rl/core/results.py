"""The result store: a run's metrics and metadata in one validated, atomically written file.

A *run file* is gzip-compressed JSON, ``<stem>.json.gz``, with three parts::

    {"format": "thesis-rl-run", "version": 1,
     "meta":  {config, seed, scale, command, versions, git_commit, wall_time_s, ...},
     "table": {"column": [values, ...], ...},     # tidy: one row per step/episode
     "sha256": "<hash of the canonical meta+table>"}

Every reader takes a run file by either name, ``<stem>.json`` or ``<stem>.json.gz``, and reads
the one that is stored (:func:`~thesis_rl.core.runfiles.stored_path`; files written before
compression are plain JSON).
Writes go to a temporary file in the same folder and are renamed into place,
so a crash never leaves a half-written file under the real name. Loading
checks the format, the column lengths and the checksum: a truncated, edited
or corrupt file raises :class:`RunFileError` naming the file, instead of
becoming a silently wrong plot.

Long runs checkpoint with :func:`save_checkpoint` / :func:`load_checkpoint`
(``torch.save`` under the same atomic-rename rule; loading uses ``weights_only=True``
with a small allow-list, so a checkpoint cannot run code).
"""

from __future__ import annotations

import dataclasses
import functools
import glob
import hashlib
import json
import math
import os
import platform
import subprocess
import sys
import tempfile
import time
from collections.abc import Mapping
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np

from thesis_rl.core.runfiles import (  # noqa: F401  (where a run file is stored: read from here)
    RUN_SUFFIX,
    checkpoint_of,
    compressed,
    find_runs,
    run_exists,
    run_name,
    run_stem,
    stored_path,
)
from thesis_rl.core.schema import RUN_FILE_MAX_BYTES, InvalidFile, check, read_json

FORMAT = "thesis-rl-run"
VERSION = 1
_TRACKED_PACKAGES = (
    "thesis-rl",
    "numpy",
    "torch",
    "gymnasium",
    "scikit-learn",
    "matplotlib",
    "mujoco",
    "stable-baselines3",
)


class RunFileError(InvalidFile):
    """A run file is missing, truncated, corrupt, of the wrong format or does not fit its schema
    (:data:`thesis_rl.core.schema.RUN_FILE`)."""


# ----------------------------------------------------------------------------- atomic writes
def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:  # e.g. no permission to signal it: it exists
        return True
    return True


def remove_stale_temporaries(path: str | os.PathLike) -> list[Path]:
    """Delete the temporary files ``.<name>.<pid>.*.tmp`` of ``path`` left by writers that died (a
    SIGKILL in the middle of :func:`atomic_write_bytes`); a live writer's file is left alone."""
    path = Path(path)
    removed = []
    prefix = f".{path.name}."
    for tmp in path.parent.glob(f".{glob.escape(path.name)}.*.tmp"):
        pid = tmp.name[len(prefix) :].split(".", 1)[0]
        if pid.isdigit() and int(pid) != os.getpid() and not _pid_alive(int(pid)):
            tmp.unlink(missing_ok=True)
            removed.append(tmp)
    return removed


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> Path:
    """Write ``data`` to ``path`` via a temporary file and ``os.replace`` (atomic on POSIX).

    The temporary file is ``.<name>.<pid>.<random>.tmp`` in the same folder; temporaries of
    writers that were killed before they could clean up are removed first. The file gets the
    permissions of any new file under the process's umask (``mkstemp`` alone would make it
    0600). A write that fails (a full disk) raises ``OSError`` naming ``path``, and leaves the
    file that was there before as it was."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    remove_stale_temporaries(path)
    fd, tmp = tempfile.mkstemp(
        prefix=f".{path.name}.{os.getpid()}.", suffix=".tmp", dir=path.parent
    )
    try:
        os.fchmod(fd, 0o666 & ~_umask())
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except OSError as exc:
        Path(tmp).unlink(missing_ok=True)
        raise OSError(
            exc.errno,
            f"cannot write {path} ({exc.strerror or exc}); the file that was there is unchanged",
        ) from exc
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def atomic_write_text(path: str | os.PathLike, text: str) -> Path:
    return atomic_write_bytes(path, text.encode("utf-8"))


# ----------------------------------------------------------------------------- locations
def project_root() -> Path:
    """The checkout this package runs from (``$THESIS_RL_ROOT`` overrides): where ``data/``
    (stored runs) and ``benchmarks/results/`` live, whatever the current directory is."""
    env = os.environ.get("THESIS_RL_ROOT")
    return (
        Path(env) if env else Path(__file__).resolve().parents[3]
    )  # src/thesis_rl/core/results.py


# ----------------------------------------------------------------------------- provenance
def package_versions() -> dict[str, str]:
    out = {"python": platform.python_version()}
    for name in _TRACKED_PACKAGES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            pass
    return out


def git_commit(cwd: str | os.PathLike | None = None) -> str | None:
    """The current commit (with ``-dirty`` if the tree has changes), or ``None`` outside git."""
    cwd = Path(cwd) if cwd else Path(__file__).resolve().parent
    try:
        sha = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=cwd, capture_output=True, text=True, timeout=5
        )
        if sha.returncode != 0:
            return None
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no"],
            cwd=cwd,
            capture_output=True,
            text=True,
            timeout=5,
        )
        return sha.stdout.strip() + ("-dirty" if dirty.stdout.strip() else "")
    except (OSError, subprocess.SubprocessError):
        return None


_START_COMMIT = git_commit()
"""The commit when this process imported the result store, that is, of the code it runs: a long
run saves its file several commits later, and ``git_commit`` at save time names the later one."""


def _portable_arg(arg: str, root: Path) -> str:
    """``arg`` with a path inside the checkout (alone or as ``--flag=PATH``) made relative."""
    flag, eq, value = arg.partition("=") if arg.startswith("-") else ("", "", arg)
    if value.startswith("/"):
        try:
            value = Path(value).resolve().relative_to(root).as_posix()
        except ValueError:
            pass  # outside the checkout: kept as given
    return f"{flag}{eq}{value}"


def portable_command(argv: list[str] | None = None) -> str:
    """The command line that ran this process, as a reader can type it in their own checkout:
    the ``thesis-rl`` script by its name rather than the path of a virtual environment's copy, a
    module run with ``python -m`` by its module name, and paths inside the checkout relative."""
    argv = list(sys.argv if argv is None else argv)
    if not argv:
        return ""
    root = project_root().resolve()
    head = Path(argv[0])
    if head.name == "thesis-rl":
        first = "thesis-rl"
    elif head.suffix == ".py" and "thesis_rl" in head.parts:
        parts = head.with_suffix("").parts
        module = ".".join(parts[parts.index("thesis_rl") :]).removesuffix(".__main__")
        first = f"python -m {module}"
    else:
        first = _portable_arg(argv[0], root)
    return " ".join([first, *(_portable_arg(a, root) for a in argv[1:])])


def _jsonable(obj: Any) -> Any:
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {k: _jsonable(v) for k, v in dataclasses.asdict(obj).items()}
    if isinstance(obj, Mapping):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return [_jsonable(v) for v in obj.tolist()]
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (np.floating, float)):
        f = float(obj)
        return f if math.isfinite(f) else str(f)  # JSON has no NaN/inf; keep them readable
    if isinstance(obj, (np.bool_,)):
        return bool(obj)
    if isinstance(obj, Path):
        return str(obj)
    return obj


def _restore_float(v: Any) -> Any:
    if isinstance(v, str) and v in ("nan", "inf", "-inf"):
        return float(v)
    return v


def _checksum(meta: Any, table: Any) -> str:
    canon = json.dumps({"meta": meta, "table": table}, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(canon.encode("utf-8")).hexdigest()


# ----------------------------------------------------------------------------- runs
@dataclasses.dataclass
class Run:
    """A loaded run: ``meta`` (dict) and ``table`` (column name -> 1-D ``np.ndarray``)."""

    meta: dict[str, Any]
    table: dict[str, np.ndarray]
    path: Path | None = None

    def frame(self):
        """The table as a ``pandas.DataFrame``."""
        import pandas as pd

        return pd.DataFrame(self.table)

    @property
    def cpu_share_s(self) -> float | None:
        """Seconds of one core that this run took: its ``wall_time_s`` (None if not recorded),
        divided by the population's size where a population produced it (``runner`` meta
        ``{"mode": "population", "size": K}``). The K runs of a population share one
        process on one core, and each records that process's elapsed time."""
        wall = self.meta.get("wall_time_s")
        if wall is None:
            return None
        runner = self.meta.get("runner") or {}
        size = runner.get("size", 1) if runner.get("mode") == "population" else 1
        return float(wall) / int(size)


def save_run(
    path: str | os.PathLike,
    table: Mapping[str, Any],
    *,
    config: Any,
    seed: int | None,
    scale: str,
    wall_time_s: float | None = None,
    command: str | None = None,
    extra: Mapping[str, Any] | None = None,
) -> Path:
    """Write a run file atomically, gzip-compressed as ``<stem>.json.gz`` whichever suffix
    ``path`` has, and return the path written; a plain ``<stem>.json`` of an earlier write is
    removed once the compressed file is in place.

    ``table`` maps column names to equal-length sequences (a tidy table, e.g.
    one row per episode). ``config`` is typically the frozen config dataclass.
    """
    from thesis_rl.core.scale import check_scale

    check_scale(scale)
    cols = {str(k): _jsonable(np.asarray(v).reshape(-1)) for k, v in table.items()}
    lengths = {k: len(v) for k, v in cols.items()}
    if len(set(lengths.values())) > 1:
        raise ValueError(f"table columns have different lengths: {lengths}")
    meta = _jsonable(
        {
            "config_type": type(config).__name__,
            "config": config,
            "seed": seed,
            "scale": scale,
            "command": command if command is not None else portable_command(),
            "versions": package_versions(),
            "git_commit": git_commit(),
            "git_commit_at_start": _START_COMMIT,
            "wall_time_s": wall_time_s,
            "created_unix": time.time(),
            **(dict(extra) if extra else {}),
        }
    )
    doc = {
        "format": FORMAT,
        "version": VERSION,
        "meta": meta,
        "table": cols,
        "sha256": _checksum(meta, cols),
    }
    return write_run_document(path, doc)


def write_run_document(path: str | os.PathLike, doc: Mapping[str, Any]) -> Path:
    """Store a whole run-file document (``format`` ... ``sha256``, as :func:`save_run` builds it
    or a tool mends it) atomically at ``<stem>.json.gz``, removing a plain ``<stem>.json``
    once it is in place; returns the path written."""
    stem = run_stem(path)
    written = atomic_write_bytes(stem + RUN_SUFFIX, compressed(json.dumps(doc, sort_keys=True)))
    Path(stem + ".json").unlink(missing_ok=True)
    return written


def _read_run_file(path: Path) -> dict[str, Any]:
    """The run file at ``path`` read within bounds and validated against
    :data:`thesis_rl.core.schema.RUN_FILE`; :class:`RunFileError` naming it otherwise."""
    path = stored_path(path)
    if not path.is_file():
        raise RunFileError(
            f"{path}: no such run file (produce it with the command named in the chapter)"
        )
    try:
        doc = read_json(path, max_bytes=RUN_FILE_MAX_BYTES, what="run file")
        if not isinstance(doc, dict) or doc.get("format") != FORMAT:
            raise RunFileError(
                f"{path}: not a thesis-rl run file (missing format marker {FORMAT!r})"
            )
        if doc.get("version") != VERSION:
            raise RunFileError(
                f"{path}: run-file version {doc.get('version')!r}, this library reads {VERSION}"
            )
        return check(doc, "run", path, "run file")
    except RunFileError:
        raise
    except InvalidFile as exc:
        raise RunFileError(str(exc)) from None


def load_run(path: str | os.PathLike, *, required_columns: tuple[str, ...] = ()) -> Run:
    """Load and validate a run file; any problem raises :class:`RunFileError` naming the file.

    The file is read within bounds and checked against its schema
    (:mod:`thesis_rl.core.schema`), then its checksum and column lengths are checked. ``path``
    may name the file with either suffix (:func:`~thesis_rl.core.runfiles.stored_path`); the
    run's ``path`` is the file read."""
    path = stored_path(path)
    doc = _read_run_file(path)
    meta, cols = doc["meta"], doc["table"]
    if _checksum(meta, cols) != doc["sha256"]:
        raise RunFileError(
            f"{path}: checksum mismatch, the file was modified or corrupted after it was written"
        )
    lengths = {k: len(v) for k, v in cols.items()}
    if len(set(lengths.values())) > 1:
        raise RunFileError(f"{path}: table columns have different lengths {lengths}")
    missing = [c for c in required_columns if c not in cols]
    if missing:
        raise RunFileError(f"{path}: missing required column(s) {missing}; has {sorted(cols)}")
    table = {k: np.asarray([_restore_float(x) for x in v]) for k, v in cols.items()}
    return Run(meta=meta, table=table, path=path)


def file_sha256(path: str | os.PathLike) -> str:
    """The SHA-256 of a file's bytes (of a model's weights, for its run file's
    ``weights_sha256``)."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def artefacts(run: Run) -> dict[Path, str | None]:
    """The files beside a run file that belong to it: its ``weights`` (a model's ``.pt``),
    each with its recorded SHA-256 (``None`` where the run file predates the checksum)."""
    name = run.meta.get("weights")
    if not name or run.path is None:
        return {}
    return {run.path.parent / name: run.meta.get("weights_sha256")}


def check_artefacts(run: Run) -> None:
    """:class:`RunFileError` naming the file if one of :func:`artefacts` is missing or does not
    match its checksum: the run file alone is not the finished run."""
    for path, sha in artefacts(run).items():
        if not path.is_file():
            raise RunFileError(f"{path}: missing, though its run file {run.path} names it")
        if sha is not None and file_sha256(path) != sha:
            raise RunFileError(
                f"{path}: checksum mismatch with its run file {run.path}; the weights were "
                "changed or damaged after they were written"
            )


def read_meta(path: str | os.PathLike) -> dict[str, Any]:
    """The ``meta`` part of a run file, without checking its table or checksum (for provenance:
    commands and commits), cached per file version (path, modification time, size).

    A file that is not a run file raises :class:`RunFileError`; use :func:`load_run` for the
    numbers, which it validates."""
    path = stored_path(path)
    try:
        st = path.stat()
    except OSError as exc:
        raise RunFileError(f"{path}: no such run file") from exc
    return dict(_meta(str(path.resolve()), st.st_mtime_ns, st.st_size))


@functools.lru_cache(maxsize=4096)
def _meta(path: str, mtime_ns: int, size: int) -> dict[str, Any]:
    return _read_run_file(Path(path))["meta"]


# ----------------------------------------------------------------------------- checkpoints
def save_checkpoint(path: str | os.PathLike, state: Mapping[str, Any]) -> Path:
    """``torch.save(state)`` to ``path`` atomically (interrupted saves keep the old checkpoint)."""
    import io

    import torch

    buf = io.BytesIO()
    torch.save(dict(state), buf)
    return atomic_write_bytes(path, buf.getvalue())


def _checkpoint_allow_list() -> list:
    """The only non-torch types a checkpoint may contain: NumPy arrays of plain dtypes (the maze
    checkpoints store per-run curves as arrays). Anything else in the pickle is refused."""
    from numpy._core.multiarray import _reconstruct

    dtypes = [
        getattr(np.dtypes, n)
        for n in (
            "BoolDType",
            "Int8DType",
            "Int16DType",
            "Int32DType",
            "Int64DType",
            "UInt8DType",
            "Float16DType",
            "Float32DType",
            "Float64DType",
        )
    ]
    return [_reconstruct, np.ndarray, np.dtype, *dtypes]


def load_checkpoint(path: str | os.PathLike) -> dict[str, Any] | None:
    """The checkpoint at ``path``, or ``None`` if none; a corrupt one raises :class:`RunFileError`.

    Loading never runs code from the file: ``torch.load(weights_only=True)`` unpickles only
    tensors, containers, numbers and strings, plus the NumPy types of ``_checkpoint_allow_list()``;
    a pickle that asks for anything else (e.g. a crafted ``os.system`` call) is refused with a
    :class:`RunFileError`.
    """
    import pickle

    import torch

    path = Path(path)
    if not path.exists():
        return None
    try:
        with torch.serialization.safe_globals(_checkpoint_allow_list()):
            state = torch.load(path, map_location="cpu", weights_only=True)
    except pickle.UnpicklingError as exc:
        why = next(
            (
                ln.strip()
                for ln in str(exc).splitlines()
                if "GLOBAL" in ln or "Unsupported global" in ln
            ),
            "",
        )
        if not why:  # no forbidden object asked for: a damaged file
            core = [
                ln.strip()
                for ln in str(exc).splitlines()
                if ln.strip()
                and not ln.startswith(
                    ("Weights only load failed", "Please file", "Check the documentation")
                )
            ]
            raise RunFileError(
                f"{path}: checkpoint could not be read ({'; '.join(core) or 'damaged'}); "
                "delete it to start afresh"
            ) from exc
        raise RunFileError(
            f"{path}: refused to load: the checkpoint holds objects outside the allow-list of "
            f"tensors, numbers, containers and NumPy arrays ({why}), so it was not written by "
            "this library and could run code; delete it to start afresh"
        ) from exc
    except Exception as exc:  # torch raises several types for a damaged file
        raise RunFileError(
            f"{path}: checkpoint could not be read ({exc}); delete it to start afresh"
        ) from exc
    if not isinstance(state, dict):
        raise RunFileError(
            f"{path}: not a checkpoint (a {type(state).__name__}, not a dict); "
            "delete it to start afresh"
        )
    return state
