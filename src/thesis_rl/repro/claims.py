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

Provenance: a record names the book page that measured it (``page``, set by the book build through
``$THESIS_RL_PAGE``; ``section``, a MyST label on that page, where the chapter gives one) and the
stored run files its numbers come from (``runs``, paths under the project root, each with the git
commit that produced it, read from the file when the claim is recorded). The scorecard turns the
run files into the ``thesis-rl run`` command that regenerates them.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
from pathlib import Path
from typing import Any, Literal

from thesis_rl.core.results import (
    RunFileError,
    atomic_write_text,
    project_root,
    read_meta,
    run_stem,
    stored_path,
)
from thesis_rl.core.scale import check_scale, get_scale
from thesis_rl.core.schema import CLAIM_MAX_BYTES, ID_PATTERN, InvalidFile, check, read_json
from thesis_rl.core.stats import Estimate

Kind = Literal["magnitude", "ordering", "shape", "check"]
KINDS = ("magnitude", "ordering", "shape", "check")
REPRODUCED, SMALLER, NOT_REPRODUCED = "reproduced", "smaller than claimed", "not reproduced"
INCONCLUSIVE, CHECK_FAILED = "inconclusive", "model check failed"
VERDICTS = (REPRODUCED, SMALLER, INCONCLUSIVE, NOT_REPRODUCED, CHECK_FAILED)
RUNS_CAP = 1000
"""Above this many runs, "runs needed to decide" is said in words ("more than 1,000 runs")."""
ENV_VAR = "THESIS_RL_CLAIMS_DIR"
EXPORT_ENV_VAR = "THESIS_RL_CLAIMS_EXPORT_DIR"
PAGE_ENV_VAR = "THESIS_RL_PAGE"
"""The book page (Sphinx docname, e.g. ``book/03_confidence``) being executed; the book build
sets it, and :func:`record` writes it into records that do not name their page."""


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
    checks: tuple[str, ...] = ()  # ids of the validity checks (kind "check") the verdict rests on
    page: str = ""  # the book page that measured it (docname); record() fills it from the build
    section: str = ""  # a MyST label on that page, for a link to the section
    runs: Any = ()  # run files (paths under the project root) -> their git commit ("" unknown)
    identical: str = ""  # why the arm equals its baseline by construction, in words, where it does

    def __post_init__(self) -> None:
        import re

        if not isinstance(self.id, str) or not re.fullmatch(ID_PATTERN, self.id):
            raise ValueError(
                f"claim id must be lower-case letters, digits, '_', '.' and '-' (it names the "
                f"record's file), got {self.id!r}"
            )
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
        object.__setattr__(self, "checks", tuple(self.checks))
        object.__setattr__(self, "runs", _run_map(self.runs))
        if self.identical and self.ours.low != self.ours.high:
            raise ValueError(
                f"{self.id}: a claim whose arm equals its baseline by construction has an "
                f"interval of zero width, not {self.ours}"
            )
        if self.kind == "check" and self.checks:
            raise ValueError(f"{self.id}: a check does not rest on other checks")
        if not all(isinstance(r, Reading) for r in self.other_readings):
            raise ValueError(f"{self.id}: other_readings must be claims.Reading records")

    def reading_verdict(self, reading: Reading) -> str:
        """The verdict the same rule gives under another reading of the claim."""
        return verdict(
            dataclasses.replace(self, ours=reading.ours, other_readings=(), checks=(), identical="")
        )

    @property
    def verdict(self) -> str:
        return verdict(self)

    @property
    def provisional(self) -> bool:
        return self.scale != "paper"

    @property
    def depends_on_reading(self) -> bool:
        """Whether another reading's verdict differs from the primary reading's (the numbers'
        verdict, before any failed check)."""
        primary = verdict(dataclasses.replace(self, checks=()))
        return any(self.reading_verdict(r) != primary for r in self.other_readings)


def _effect(claim: Claim, est: Estimate) -> tuple[float, float, float]:
    """(effect, lo, hi) in the thesis's direction, relative to ``null``."""
    d = claim.direction
    lo, hi = sorted((d * (est.low - claim.null), d * (est.high - claim.null)))
    return d * (est.value - claim.null), lo, hi


def _target(claim: Claim) -> float | None:
    """The thesis's number in the same units as :func:`_effect`, for a magnitude claim."""
    if claim.kind != "magnitude":
        return None
    return claim.direction * (claim.thesis_value - claim.null)  # type: ignore[operator]


def verdict(claim: Claim, checks: dict[str, Claim] | None = None) -> str:
    """The verdict of the book's rules of evidence (``REPRODUCTION.md``), from the numbers.

    With the effect in the thesis's direction, CI [lo, hi], and t the thesis's number (for a
    magnitude claim):

    - *reproduced*: lo > 0, and for a magnitude also hi >= t;
    - *smaller than claimed* (magnitude only): lo > 0 but hi < t, a real effect clearly
      below the thesis's;
    - *not reproduced*: hi < 0 (the opposite effect), or for a magnitude hi < t while the CI
      includes 0 (the thesis's size is ruled out, no effect is not);
    - *inconclusive*: the CI includes 0 and, for a magnitude, t as well;
    - *model check failed*: one of the validity checks in ``claim.checks`` fails (its own
      verdict is not *reproduced*) or has not been recorded. ``checks`` maps ids to recorded
      checks; without it, the verdict is the numbers' alone.
    """
    if claim.checks and checks is not None:
        for cid in claim.checks:
            chk = checks.get(cid)
            if chk is None or verdict(chk) != REPRODUCED:
                return CHECK_FAILED
    _, lo, hi = _effect(claim, claim.ours)
    target = _target(claim)
    if lo > 0:
        return SMALLER if target is not None and hi < target else REPRODUCED
    if hi < 0:
        return NOT_REPRODUCED
    if target is not None and hi < target:
        return NOT_REPRODUCED
    return INCONCLUSIVE


def verdict_of(
    ours: Estimate,
    thesis_value: float | None = None,
    *,
    kind: Kind = "magnitude",
    direction: int | None = None,
    checks: tuple[str, ...] = (),
    recorded: dict[str, Claim] | None = None,
) -> str:
    """The verdict :func:`verdict` gives an estimate before it is recorded as a claim, e.g. for a
    table cell: ``direction`` defaults to the sign of ``thesis_value`` (else +1), ``checks`` are
    looked up in ``recorded`` (:func:`checks_of`)."""
    if direction is None:
        direction = -1 if thesis_value is not None and thesis_value < 0 else 1
    claim = Claim(
        id="table-cell",
        statement="",
        source="",
        kind=kind,
        measure="",
        ours=ours,
        scale="paper",
        thesis_value=thesis_value,
        direction=direction,
        checks=checks,
    )
    return verdict(claim, recorded)


def runs_needed(claim: Claim) -> int | None:
    """For an inconclusive claim, about how many runs would decide it if the effect and spread
    stayed as measured: ``n * (half-width / distance)**2``, the distance measured from our
    estimate to the nearer of 0 and (for a magnitude) the thesis's number, since the
    half-width shrinks as 1/√n. ``None`` when the numbers already decide, or no distance is
    left (the estimate sits on 0 or on the thesis's number)."""
    if verdict(dataclasses.replace(claim, checks=())) != INCONCLUSIVE or claim.ours.n < 2:
        return None
    effect, lo, hi = _effect(claim, claim.ours)
    target = _target(claim)
    distance = abs(effect) if target is None else min(abs(effect), abs(target - effect))
    if distance == 0:
        return None
    half = (hi - lo) / 2
    return max(claim.ours.n + 1, math.ceil(claim.ours.n * (half / distance) ** 2))


def detectable(claim: Claim) -> float | None:
    """The smallest effect (in the claim's units, from its null) that its runs detect with 80 %
    power at α = 0.05: :func:`thesis_rl.core.stats.detectable_of` of its estimate. ``None``
    below 2 runs."""
    from thesis_rl.core.stats import detectable_of

    return detectable_of(claim.ours)


def runs_needed_text(claim: Claim) -> str:
    """:func:`runs_needed` in words: "about 40 runs", "more than 1,000 runs", or ""."""
    n = runs_needed(claim)
    if n is None:
        return ""
    return f"more than {RUNS_CAP:,} runs" if n > RUNS_CAP else f"about {n:,} runs"


def verdict_label(claim: Claim, checks: dict[str, Claim] | None = None) -> str:
    """The verdict as the scorecard shows it, with the provisional flag of the preface's rules."""
    v = verdict(claim, checks)
    if claim.provisional:
        return f"not yet measured at paper scale (provisional, {claim.scale} scale: {v})"
    return v


def _recorded_checks(claim: Claim, directory: Path) -> dict[str, Claim]:
    """The checks ``claim`` rests on, read from the records in ``directory`` (absent if not
    recorded yet)."""
    out = {}
    for cid in claim.checks:
        path = directory / f"{cid}.json"
        if path.exists():
            out[cid] = _load(path)
    return out


def _run_map(runs: Any) -> dict[str, str]:
    """``runs`` (paths, or a path -> commit mapping) as sorted paths relative to the project root
    -> commit."""
    pairs = runs.items() if isinstance(runs, dict) else ((r, "") for r in runs)
    root = project_root().resolve()
    out = {}
    for path, commit in pairs:
        p = Path(path)
        full = p if p.is_absolute() else project_root() / p
        if run_stem(p) != str(p) and stored_path(full).exists():
            p = p.with_name(stored_path(full).name)  # the run file as stored (.json.gz)
        if p.is_absolute():
            try:
                p = p.resolve().relative_to(root)
            except ValueError:
                pass  # outside the checkout: kept as given
        out[p.as_posix()] = str(commit or "")
    return dict(sorted(out.items()))


def _with_commits(runs: dict[str, str]) -> dict[str, str]:
    """Each run file's git commit, read from its metadata where not given ("" when unreadable)."""
    out = {}
    for path, commit in runs.items():
        if not commit:
            full = Path(path) if Path(path).is_absolute() else project_root() / path
            try:
                commit = str(read_meta(full).get("git_commit") or "")
            except (OSError, RunFileError, ValueError):
                commit = ""
        out[path] = commit
    return out


BUILD_MARK = ".build"
"""A file in a claims folder naming the scale of the build that wrote it (``scale=book``)."""


def _mark_build(directory: Path) -> None:
    text = f"scale={get_scale()}\n"
    mark = directory / BUILD_MARK
    try:
        if mark.read_text(encoding="utf-8") == text:
            return
    except OSError:
        pass
    atomic_write_text(mark, text)


def build_scale(directory: str | os.PathLike) -> str | None:
    """The scale of the build that wrote the records in ``directory`` (``$THESIS_RL_SCALE``
    when they were recorded), or ``None`` where it was not recorded."""
    try:
        text = (Path(directory) / BUILD_MARK).read_text(encoding="utf-8").strip()
    except OSError:
        return None
    scale = text.removeprefix("scale=")
    return scale if text.startswith("scale=") and scale in ("smoke", "book", "paper") else None


def record(claim: Claim, directory: str | os.PathLike | None = None) -> Path:
    """Write ``claim`` (with its computed verdict) to the registry; return the file path.

    A claim that names no page gets ``$THESIS_RL_PAGE`` (the page the book build is executing),
    and its run files get the git commit stored in each (see the module docstring)."""
    directory = Path(directory) if directory is not None else claims_dir()
    claim = dataclasses.replace(
        claim,
        page=claim.page or os.environ.get(PAGE_ENV_VAR, ""),
        runs=_with_commits(claim.runs),
    )
    doc = dataclasses.asdict(claim)
    checks = _recorded_checks(claim, directory)
    doc["verdict"] = verdict(claim, checks)
    doc["verdict_label"] = verdict_label(claim, checks)
    doc["runs_needed"] = runs_needed_text(claim)
    doc["detectable"] = detectable(claim)
    doc["depends_on_reading"] = claim.depends_on_reading
    _mark_build(directory)
    return atomic_write_text(
        directory / f"{claim.id}.json", json.dumps(doc, indent=1, sort_keys=True)
    )


def load_all(directory: str | os.PathLike | None = None) -> list[Claim]:
    """Every recorded claim sorted by id; a corrupt record raises ``ValueError`` naming the file."""
    directory = Path(directory) if directory is not None else claims_dir()
    return [_load(path) for path in sorted(directory.glob("*.json"))]


def checks_of(records: list[Claim]) -> dict[str, Claim]:
    """The checks among ``records`` by id (for :func:`verdict`'s ``checks``)."""
    return {c.id: c for c in records if c.kind == "check"}


def _load(path: Path) -> Claim:
    """The record at ``path``, read within bounds and checked against
    :data:`thesis_rl.core.schema.CLAIM_RECORD`; ``ValueError`` naming the file otherwise."""
    try:
        doc: dict[str, Any] = check(
            read_json(path, max_bytes=CLAIM_MAX_BYTES, what="claim record"),
            "claim",
            path,
            "claim record",
        )
    except InvalidFile as exc:
        raise InvalidFile(f"{exc}; re-run the chapter that writes it") from None
    try:
        for derived in (
            "verdict",
            "verdict_label",
            "runs_needed",
            "depends_on_reading",
            "detectable",
        ):
            doc.pop(derived, None)
        doc["ours"] = Estimate(**doc["ours"])
        doc["other_readings"] = tuple(
            Reading(**{**r, "ours": Estimate(**r["ours"])}) for r in doc.get("other_readings", ())
        )
        doc["checks"] = tuple(doc.get("checks", ()))
        doc["runs"] = dict(doc.get("runs", {}))
        return Claim(**doc)
    except (KeyError, TypeError, ValueError) as exc:
        raise InvalidFile(
            f"{path}: not a valid claim record ({exc}); re-run the chapter that writes it"
        ) from exc
