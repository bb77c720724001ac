"""The claims registry: every quantitative thesis claim, measured, with a computed verdict.

Implements the rules of evidence of the book's preface ("How a claim is judged"). A chapter measures
a claim and calls :func:`record`; the record (thesis statement and number, our
estimate with its 95 % CI, the scale it comes from) is written as one JSON
file under :func:`claims_dir`. The verdict is never typed in: :func:`verdict`
computes it from the numbers. The scorecard page (Chapter 6) renders all
records with :mod:`thesis_rl.repro.scorecard`.

Conventions for the numbers (so one rule fits all claims):

- ``ours`` is an :class:`~thesis_rl.core.stats.Estimate` of the *effect* the thesis
  talks about, e.g. "improvement of Dyna-PPO over PPO, in %" or
  "steps(n=0) - steps(n=50)";
- ``null`` is the value meaning "no effect" (default 0);
- ``direction`` is +1 if the thesis says the effect is above ``null``, -1 if below;
- ``thesis_value`` is the thesis's number for a *magnitude* claim, else ``None``;
- ``reading`` names the reading of the thesis the verdict uses where the thesis is
  ambiguous, and ``other_readings`` holds the others (each a :class:`Reading`
  with its own estimate, judged by the same rule).

:func:`thesis_rl.repro.scorecard.export` writes every record as ``claims.json`` and
``claims.csv`` (the scorecard page links them).
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
from pathlib import Path
from typing import Any, Literal

from thesis_rl.core.results import atomic_write_text
from thesis_rl.core.scale import check_scale
from thesis_rl.core.stats import Estimate

Kind = Literal["magnitude", "ordering", "shape", "check"]
KINDS = ("magnitude", "ordering", "shape", "check")
REPRODUCED, PARTLY, NOT_REPRODUCED = "reproduced", "partly reproduced", "not reproduced"
INCONCLUSIVE = "inconclusive"
VERDICTS = (REPRODUCED, PARTLY, INCONCLUSIVE, NOT_REPRODUCED)
ENV_VAR = "THESIS_RL_CLAIMS_DIR"
EXPORT_ENV_VAR = "THESIS_RL_CLAIMS_EXPORT_DIR"


def claims_dir() -> Path:
    """Where records go: ``$THESIS_RL_CLAIMS_DIR``, else ``./_claims`` (set by ``make``)."""
    return Path(os.environ.get(ENV_VAR) or Path.cwd() / "_claims")


def export_dir() -> Path:
    """Where :func:`thesis_rl.repro.scorecard.export` writes.

    ``$THESIS_RL_CLAIMS_EXPORT_DIR``, else ``claims_dir()/export``.

    The book build sets the variable.
    """
    return Path(os.environ.get(EXPORT_ENV_VAR) or claims_dir() / "export")


@dataclasses.dataclass(frozen=True)
class Reading:
    """Another reading of an ambiguous claim (the preface's rules): its name, our estimate under it,
    how it is measured."""

    name: str
    ours: Estimate
    measure: str = ""
    note: str = ""

    def __post_init__(self) -> None:
        if not self.name:
            raise ValueError("a reading needs a name")
        if not self.ours.low <= self.ours.value <= self.ours.high:
            raise ValueError(
                f"reading {self.name!r}: estimate {self.ours} is not inside its own interval"
            )


@dataclasses.dataclass(frozen=True)
class Claim:
    """One thesis claim and our measurement (see module docstring for the sign conventions)."""

    id: str
    statement: str  # the thesis's words, quoted
    source: str  # section / figure / table
    kind: Kind
    measure: str  # metric, formula, runs and seeds
    ours: Estimate
    scale: str
    thesis_value: float | None = None
    null: float = 0.0
    direction: int = 1
    unit: str = ""
    note: str = ""
    reading: str = ""  # the reading the verdict uses, where the thesis allows several
    other_readings: tuple[Reading, ...] = ()

    def __post_init__(self) -> None:
        if not self.id or any(c.isspace() for c in self.id):
            raise ValueError(f"claim id must be a non-empty string without spaces, got {self.id!r}")
        if self.kind not in KINDS:
            raise ValueError(f"claim kind must be one of {KINDS}, got {self.kind!r}")
        if self.direction not in (1, -1):
            raise ValueError(f"direction must be +1 or -1, got {self.direction!r}")
        if self.kind == "magnitude" and self.thesis_value is None:
            raise ValueError(
                f"{self.id}: a magnitude claim needs the thesis's number (thesis_value)"
            )
        if not self.ours.low <= self.ours.value <= self.ours.high:
            raise ValueError(f"{self.id}: estimate {self.ours} is not inside its own interval")
        check_scale(self.scale)
        object.__setattr__(self, "other_readings", tuple(self.other_readings))
        if not all(isinstance(r, Reading) for r in self.other_readings):
            raise ValueError(f"{self.id}: other_readings must be claims.Reading records")

    def reading_verdict(self, reading: Reading) -> str:
        """The verdict the same rule gives under another reading of the claim."""
        return verdict(dataclasses.replace(self, ours=reading.ours, other_readings=()))

    @property
    def verdict(self) -> str:
        return verdict(self)

    @property
    def provisional(self) -> bool:
        return self.scale != "paper"


def verdict(claim: Claim) -> str:
    """The verdict of the preface's rules, computed from the numbers (scale is reported apart).

    - *reproduced*: the effect has the thesis's sign and the CI excludes ``null``;
      for a magnitude, additionally the thesis's number lies inside our CI or
      short of it (we measured at least as large an effect as the thesis).
    - *partly reproduced*: the sign matches but the CI includes ``null``, or the
      magnitude is clearly smaller (our whole CI lies short of the thesis's number).
    - *inconclusive*: the point estimate has the opposite sign (or shows no effect
      at all) but the CI includes ``null``: the runs neither confirm nor refute the claim.
    - *not reproduced*: the opposite sign, and the CI excludes ``null``.
    """
    d = claim.direction
    effect = d * (claim.ours.value - claim.null)
    lo, hi = sorted((d * (claim.ours.low - claim.null), d * (claim.ours.high - claim.null)))
    if effect <= 0:
        return INCONCLUSIVE if lo <= 0 <= hi else NOT_REPRODUCED
    if lo <= 0:
        return PARTLY
    if claim.kind == "magnitude":
        target = d * (claim.thesis_value - claim.null)  # type: ignore[operator]
        if hi < target:  # whole CI short of the thesis's number
            return PARTLY
    return REPRODUCED


def seeds_to_settle(claim: Claim) -> int | None:
    """For a claim whose CI includes "no effect", about how many runs would make the CI exclude it
    if the effect and the spread stayed as measured, ``n * (half_width / abs(effect))**2``, since
    the half-width shrinks as 1/√n (the preface's rules ask inconclusive verdicts to say this).
    ``None`` when the CI already excludes "no effect", or when the measured effect is exactly
    zero."""
    effect = claim.ours.value - claim.null
    if not claim.ours.low <= claim.null <= claim.ours.high or effect == 0 or claim.ours.n < 2:
        return None
    half = (claim.ours.high - claim.ours.low) / 2
    return max(claim.ours.n + 1, math.ceil(claim.ours.n * (half / abs(effect)) ** 2))


def verdict_label(claim: Claim) -> str:
    """The verdict as the scorecard shows it, with the provisional flag of the preface's rules."""
    v = verdict(claim)
    if claim.provisional:
        return f"not yet measured at paper scale (provisional, {claim.scale} scale: {v})"
    return v


def record(claim: Claim, directory: str | os.PathLike | None = None) -> Path:
    """Write ``claim`` (with its computed verdict) to the registry; return the file path."""
    directory = Path(directory) if directory is not None else claims_dir()
    doc = dataclasses.asdict(claim)
    doc["verdict"] = verdict(claim)
    doc["verdict_label"] = verdict_label(claim)
    return atomic_write_text(
        directory / f"{claim.id}.json", json.dumps(doc, indent=1, sort_keys=True)
    )


def load_all(directory: str | os.PathLike | None = None) -> list[Claim]:
    """Every recorded claim sorted by id; a corrupt record raises ``ValueError`` naming the file."""
    directory = Path(directory) if directory is not None else claims_dir()
    out = []
    for path in sorted(directory.glob("*.json")):
        try:
            doc: dict[str, Any] = json.loads(path.read_text(encoding="utf-8"))
            doc.pop("verdict", None)
            doc.pop("verdict_label", None)
            doc["ours"] = Estimate(**doc["ours"])
            doc["other_readings"] = tuple(
                Reading(**{**r, "ours": Estimate(**r["ours"])})
                for r in doc.get("other_readings", ())
            )
            out.append(Claim(**doc))
        except (json.JSONDecodeError, KeyError, TypeError, AttributeError) as exc:
            raise ValueError(
                f"{path}: not a valid claim record ({exc}); re-run the chapter that writes it"
            ) from exc
    return out
