"""The schemas of the files the library reads back, and the one bounded way it reads JSON.

Two kinds of file come back from disk: *run files* (:mod:`thesis_rl.core.results`) and *claim
records* (:mod:`thesis_rl.repro.claims`). Either may be truncated, edited by hand, or written by
someone hostile. Before anything is computed from one, :func:`read_json` reads it within bounds
and :func:`check` validates it against its JSON Schema, here, with ``fastjsonschema`` (the
validator nbformat uses; it compiles a schema to Python once). Whatever is wrong, the caller gets
one :class:`InvalidFile` (a ``ValueError``) whose one-line message names the file:

- a file larger than its kind may be is refused before it is read (``max_bytes``);
- nesting deeper than the parser allows, an integer of thousands of digits, ``NaN`` or
  ``Infinity`` tokens (which Python's ``json`` accepts, but JSON does not), and a number that
  overflows to infinity are refused by the reader;
- wrong types, a number that must be finite and is not, columns that mix numbers with text, an
  id outside ``[a-z0-9_.-]``, a seed of 2**32 or more are refused by the schema.

Column lengths, checksums and a claim's interval containing its value are checked by the
callers, which know what they mean.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

SCALES = ("smoke", "book", "paper")  # == thesis_rl.core.scale.SCALES (a test keeps them equal)
ID_PATTERN = r"^[a-z0-9][a-z0-9_.-]*$"
"""A claim id (and so its record's file name): lower-case letters, digits, ``_``, ``.``, ``-``."""
SEED_LIMIT = 2**32
"""Seeds are below this: NumPy's and gymnasium's seeding take 32-bit seeds."""
MAX_FLOAT = 1.7976931348623157e308
"""The largest finite double: a number the parser turned into infinity lies beyond it."""
CLAIM_LIMIT = 1e12
"""No number of a claim record lies beyond ±this: the book's effects are percentages,
returns, steps and scores; 1e308 in a record is an edit, not a measurement."""
RUN_FILE_MAX_BYTES = 128 * 2**20
"""A run file is read only below 128 MiB (the largest stored one is about 1.3 MB)."""
CLAIM_MAX_BYTES = 2**20
"""A claim record is read only below 1 MiB (a record is a few kB)."""


class InvalidFile(ValueError):
    """A file that the library reads back is unreadable or does not fit its schema."""


# ----------------------------------------------------------------------------- reading
def _refuse_constant(name: str) -> Any:
    raise ValueError(f"{name} is not a JSON number")


def _finite_float(text: str) -> float:
    value = float(text)
    if value in (float("inf"), float("-inf")):
        raise ValueError(f"the number {text[:20]}... overflows a double")
    return value


def _read_bounded(path: Path, max_bytes: int, what: str) -> bytes:
    """The bytes of ``path``, or of what it decompresses to when its name ends in ``.gz``, read
    only up to ``max_bytes``: a larger file, or a small one that inflates beyond the bound (a
    gzip bomb), is an :class:`InvalidFile` before it fills the memory."""
    import gzip
    import zlib

    size = path.stat().st_size
    if size > max_bytes:
        raise InvalidFile(
            f"{path}: {size / 2**20:.1f} MiB, larger than a {what} may be "
            f"({max_bytes / 2**20:.0f} MiB); not read"
        )
    if not path.name.endswith(".gz"):
        return path.read_bytes()
    try:
        with gzip.open(path, "rb") as fh:
            data = fh.read(max_bytes + 1)
    except (gzip.BadGzipFile, EOFError, zlib.error) as exc:
        raise InvalidFile(
            f"{path}: not a valid gzip file, the {what} is truncated or corrupt ({exc})"
        ) from None
    if len(data) > max_bytes:
        raise InvalidFile(
            f"{path}: decompresses to more than a {what} may be "
            f"({max_bytes / 2**20:.0f} MiB); not read"
        )
    return data


def read_json(path: str | os.PathLike, *, max_bytes: int, what: str) -> Any:
    """The JSON document at ``path`` (gzip-compressed where its name ends in ``.gz``), read within
    bounds; :class:`InvalidFile` naming the file (``what``: "run file", "claim record") for a
    missing, oversized, undecodable, too deeply nested or non-standard one."""
    path = Path(path)
    try:
        raw = _read_bounded(path, max_bytes, what)
    except OSError as exc:
        raise InvalidFile(f"{path}: no such {what} ({exc.strerror or exc})") from exc
    try:
        text = raw.decode("utf-8")
        return json.loads(text, parse_constant=_refuse_constant, parse_float=_finite_float)
    except RecursionError:
        raise InvalidFile(f"{path}: nested too deeply to be a {what}") from None
    except json.JSONDecodeError as exc:
        raise InvalidFile(
            f"{path}: not valid JSON, the {what} is truncated or corrupt ({exc})"
        ) from None
    except UnicodeDecodeError as exc:
        raise InvalidFile(f"{path}: not UTF-8 text, not a {what} ({exc.reason})") from None
    except ValueError as exc:  # NaN/Infinity tokens, overflowing floats, 4,300+ digit integers
        reason = str(exc).split(";")[0]
        if "integer string conversion" in reason:
            reason = "an integer with too many digits"
        raise InvalidFile(f"{path}: not a valid {what} ({reason})") from None


# ----------------------------------------------------------------------------- the schemas
def _number(limit: float = MAX_FLOAT, minimum: float | None = None) -> dict[str, Any]:
    return {"type": "number", "minimum": -limit if minimum is None else minimum, "maximum": limit}


_SHA256 = {"type": "string", "pattern": "^[0-9a-f]{64}$"}
_SEED = {"type": "integer", "minimum": 0, "maximum": SEED_LIMIT - 1}
_NUMERIC_COLUMN = {
    "type": "array",
    # JSON has no NaN or infinity: the result store writes them as these strings
    "items": {"anyOf": [_number(), {"enum": ["nan", "inf", "-inf"]}]},
}
_TEXT_COLUMN = {"type": "array", "items": {"type": "string"}}

RUN_FILE: dict[str, Any] = {
    "$schema": "http://json-schema.org/draft-07/schema#",
    "title": "thesis-rl run file",
    "type": "object",
    "required": ["format", "version", "meta", "table", "sha256"],
    "properties": {
        "format": {"const": "thesis-rl-run"},
        "version": {"const": 1},
        "sha256": _SHA256,
        "meta": {
            "type": "object",
            "required": ["config_type", "config", "seed", "scale", "command", "versions"],
            "properties": {
                "config_type": {"type": "string"},
                "seed": {"anyOf": [_SEED, {"type": "null"}]},
                "scale": {"enum": list(SCALES)},
                "command": {"type": "string"},
                "versions": {"type": "object", "additionalProperties": {"type": "string"}},
                "git_commit": {"type": ["string", "null"]},
                "git_commit_at_start": {"type": ["string", "null"]},
                "wall_time_s": {"anyOf": [_number(minimum=0), {"type": "null"}]},
                "created_unix": _number(minimum=0),
                "weights": {"type": "string", "pattern": "^[^/]+$"},
                "weights_sha256": _SHA256,
                "mended": {"type": "array", "items": {"type": "object"}},
            },
        },
        "table": {
            "type": "object",
            "propertyNames": {"pattern": "^[A-Za-z0-9_.-]+$", "maxLength": 200},
            "additionalProperties": {"anyOf": [_NUMERIC_COLUMN, _TEXT_COLUMN]},
        },
    },
}
"""A run file (:func:`thesis_rl.core.results.save_run`): format marker and version, ``meta``
with its provenance fields typed, ``table`` of columns that are all numbers (``"nan"``,
``"inf"``, ``"-inf"`` standing for those) or all text, and the checksum."""

_ESTIMATE = {
    "type": "object",
    "required": ["value", "low", "high", "n"],
    "additionalProperties": False,
    "properties": {
        "value": _number(CLAIM_LIMIT),
        "low": _number(CLAIM_LIMIT),
        "high": _number(CLAIM_LIMIT),
        "n": {"type": "integer", "minimum": 0, "maximum": 10**9},
        "method": {"type": "string"},
    },
}
_TEXT = {"type": "string", "maxLength": 20_000}
CLAIM_RECORD: dict[str, Any] = {
    "$schema": "http://json-schema.org/draft-07/schema#",
    "title": "thesis-rl claim record",
    "type": "object",
    "required": ["id", "statement", "source", "kind", "measure", "ours", "scale"],
    "additionalProperties": False,
    "properties": {
        "id": {"type": "string", "pattern": ID_PATTERN, "maxLength": 200},
        "statement": _TEXT,
        "source": _TEXT,
        "kind": {"enum": ["magnitude", "ordering", "shape", "check"]},
        "measure": _TEXT,
        "ours": _ESTIMATE,
        "scale": {"enum": list(SCALES)},
        "thesis_value": {"anyOf": [_number(CLAIM_LIMIT), {"type": "null"}]},
        "null": _number(CLAIM_LIMIT),
        "direction": {"enum": [1, -1]},
        "unit": _TEXT,
        "note": _TEXT,
        "reading": _TEXT,
        "other_readings": {
            "type": "array",
            "items": {
                "type": "object",
                "required": ["name", "ours"],
                "additionalProperties": False,
                "properties": {
                    "name": _TEXT,
                    "ours": _ESTIMATE,
                    "measure": _TEXT,
                    "note": _TEXT,
                },
            },
        },
        "checks": {"type": "array", "items": {"type": "string", "pattern": ID_PATTERN}},
        "page": _TEXT,
        "section": _TEXT,
        "runs": {"type": "object", "additionalProperties": {"type": "string"}},
        "identical": _TEXT,
        # derived when recorded, recomputed when read
        "verdict": {"type": "string"},
        "verdict_label": {"type": "string"},
        "runs_needed": {"type": "string"},
        "detectable": {"anyOf": [_number(), {"type": "null"}]},
        "depends_on_reading": {"type": "boolean"},
    },
}
"""A claim record (:func:`thesis_rl.repro.claims.record`): the claim's fields typed, its numbers
finite and within ±:data:`CLAIM_LIMIT`, its id and its checks' ids matching :data:`ID_PATTERN`."""


_VALIDATORS: dict[str, Any] = {}


def _validator(name: str):
    if name not in _VALIDATORS:
        import fastjsonschema

        _VALIDATORS[name] = fastjsonschema.compile({"run": RUN_FILE, "claim": CLAIM_RECORD}[name])
    return _VALIDATORS[name]


def check(doc: Any, schema: str, path: str | os.PathLike, what: str) -> Any:
    """``doc`` if it fits schema ``"run"`` (:data:`RUN_FILE`) or ``"claim"``
    (:data:`CLAIM_RECORD`), else :class:`InvalidFile` naming ``path`` and the first misfit."""
    import fastjsonschema

    try:
        return _validator(schema)(doc)
    except fastjsonschema.JsonSchemaValueException as exc:
        rule = str(exc.message).removeprefix("data.").removeprefix("data ")
        rule = rule.replace("cannot be validated by any definition", "has a wrong type or value")
        raise InvalidFile(f"{path}: not a valid {what}: {rule[:300]}") from None
    except RecursionError:
        raise InvalidFile(f"{path}: nested too deeply to be a {what}") from None
