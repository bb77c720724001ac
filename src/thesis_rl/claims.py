"""The claims registry: every quantitative thesis claim, measured, with a computed verdict.

Implements the protocol of ``shared/REPRODUCTION.md``. A chapter measures a
claim and calls :func:`record`; the record (thesis statement and number, our
estimate with its 95 % CI, the scale it comes from) is written as one JSON
file under :func:`claims_dir`. The verdict is never typed in: :func:`verdict`
computes it from the numbers. The scorecard page (Chapter 6) renders all
records with :func:`scorecard`.

Conventions for the numbers (so one rule fits all claims):

- ``ours`` is an :class:`~thesis_rl.stats.Estimate` of the *effect* the thesis
  talks about, e.g. "improvement of Dyna-PPO over PPO, in %" or
  "steps(n=0) - steps(n=50)";
- ``null`` is the value meaning "no effect" (default 0);
- ``direction`` is +1 if the thesis says the effect is above ``null``, -1 if below;
- ``thesis_value`` is the thesis's number for a *magnitude* claim, else ``None``.
"""

from __future__ import annotations

import dataclasses
import json
import os
from pathlib import Path
from typing import Any, Literal

from .results import atomic_write_text
from .scale import check_scale
from .stats import Estimate

Kind = Literal["magnitude", "ordering", "shape", "check"]
KINDS = ("magnitude", "ordering", "shape", "check")
REPRODUCED, PARTLY, NOT_REPRODUCED = "reproduced", "partly reproduced", "not reproduced"
ENV_VAR = "THESIS_RL_CLAIMS_DIR"


def claims_dir() -> Path:
    """Where records go: ``$THESIS_RL_CLAIMS_DIR``, else ``./_claims`` (``make`` sets the variable)."""
    return Path(os.environ.get(ENV_VAR) or Path.cwd() / "_claims")


@dataclasses.dataclass(frozen=True)
class Claim:
    """One thesis claim and our measurement of it (see module docstring for the sign conventions)."""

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

    def __post_init__(self) -> None:
        if not self.id or any(c.isspace() for c in self.id):
            raise ValueError(f"claim id must be a non-empty string without spaces, got {self.id!r}")
        if self.kind not in KINDS:
            raise ValueError(f"claim kind must be one of {KINDS}, got {self.kind!r}")
        if self.direction not in (1, -1):
            raise ValueError(f"direction must be +1 or -1, got {self.direction!r}")
        if self.kind == "magnitude" and self.thesis_value is None:
            raise ValueError(f"{self.id}: a magnitude claim needs the thesis's number (thesis_value)")
        if not self.ours.low <= self.ours.value <= self.ours.high:
            raise ValueError(f"{self.id}: estimate {self.ours} is not inside its own interval")
        check_scale(self.scale)

    @property
    def verdict(self) -> str:
        return verdict(self)

    @property
    def provisional(self) -> bool:
        return self.scale != "paper"


def verdict(claim: Claim) -> str:
    """The verdict of ``REPRODUCTION.md``, computed from the numbers (scale is reported separately).

    - *reproduced*: the effect has the thesis's sign and the CI excludes ``null``;
      for a magnitude, additionally the thesis's number lies inside our CI or
      short of it (we measured at least as large an effect as the thesis).
    - *partly reproduced*: the sign matches but the CI includes ``null``, or the
      magnitude is clearly smaller (our whole CI lies short of the thesis's number).
    - *not reproduced*: the point estimate has the opposite sign. Where the CI
      still includes ``null`` the scorecard label says so (:func:`verdict_label`):
      the data then neither support the thesis nor clearly contradict it.
    """
    d = claim.direction
    effect = d * (claim.ours.value - claim.null)
    lo, hi = sorted((d * (claim.ours.low - claim.null), d * (claim.ours.high - claim.null)))
    if effect <= 0:
        return NOT_REPRODUCED
    if lo <= 0:
        return PARTLY
    if claim.kind == "magnitude":
        target = d * (claim.thesis_value - claim.null)  # type: ignore[operator]
        if hi < target:  # whole CI short of the thesis's number
            return PARTLY
    return REPRODUCED


def verdict_label(claim: Claim) -> str:
    """The verdict as the scorecard shows it, with the provisional flag of REPRODUCTION.md."""
    v = verdict(claim)
    if v == NOT_REPRODUCED and _ci_includes_null(claim):
        v = f"{v} (opposite sign, but the CI includes no effect)"
    if claim.provisional:
        return f"not yet measured at paper scale (provisional, {claim.scale} scale: {v})"
    return v


def _ci_includes_null(claim: Claim) -> bool:
    return claim.ours.low <= claim.null <= claim.ours.high


def record(claim: Claim, directory: str | os.PathLike | None = None) -> Path:
    """Write ``claim`` (with its computed verdict) to the registry; return the file path."""
    directory = Path(directory) if directory is not None else claims_dir()
    doc = dataclasses.asdict(claim)
    doc["verdict"] = verdict(claim)
    doc["verdict_label"] = verdict_label(claim)
    return atomic_write_text(directory / f"{claim.id}.json", json.dumps(doc, indent=1, sort_keys=True))


def load_all(directory: str | os.PathLike | None = None) -> list[Claim]:
    """Every recorded claim, sorted by id; a corrupt record raises ``ValueError`` naming the file."""
    directory = Path(directory) if directory is not None else claims_dir()
    out = []
    for path in sorted(directory.glob("*.json")):
        try:
            doc: dict[str, Any] = json.loads(path.read_text(encoding="utf-8"))
            doc.pop("verdict", None)
            doc.pop("verdict_label", None)
            doc["ours"] = Estimate(**doc["ours"])
            out.append(Claim(**doc))
        except (json.JSONDecodeError, KeyError, TypeError) as exc:
            raise ValueError(f"{path}: not a valid claim record ({exc}); re-run the chapter that writes it") from exc
    return out


def scorecard(directory: str | os.PathLike | None = None):
    """All recorded claims as one ``pandas.DataFrame`` (one row per claim), for the scorecard page."""
    import pandas as pd

    rows = []
    for c in load_all(directory):
        unit = f" {c.unit}" if c.unit else ""
        rows.append(
            {
                "claim": c.id,
                "source": c.source,
                "thesis says": c.statement,
                "kind": c.kind,
                "thesis value": "" if c.thesis_value is None else f"{c.thesis_value:g}{unit}",
                "ours (95 % CI)": f"{c.ours.value:.3g} [{c.ours.low:.3g}, {c.ours.high:.3g}]{unit}",
                "n": c.ours.n,
                "scale": c.scale,
                "verdict": verdict_label(c),
            }
        )
    return pd.DataFrame(rows, columns=["claim", "source", "thesis says", "kind", "thesis value",
                                       "ours (95 % CI)", "n", "scale", "verdict"])


_CHAPTERS = {"ch2": "Chapter 2", "ch3": "Chapter 3", "ch4": "Chapter 4", "ch5": "Chapter 5"}


def scorecard_html(directory: str | os.PathLike | None = None) -> str:
    """The scorecard as compact HTML tables, one per chapter, with a verdict count on top."""
    import html
    from collections import Counter

    recs = load_all(directory)
    if not recs:
        return ""
    esc = html.escape
    counts = Counter(("check: " if c.kind == "check" else "") + verdict(c) for c in recs)
    parts = [
        "<style>table.scorecard{width:100%;table-layout:fixed;font-size:0.82em;border-collapse:collapse}"
        "table.scorecard td,table.scorecard th{vertical-align:top;padding:4px 6px;border-bottom:1px solid #ddd;"
        "overflow-wrap:anywhere}table.scorecard th{text-align:left}"
        "table.scorecard small{color:#666}</style>",
        "<p><b>{} records</b> ({}). Verdicts: {}.</p>".format(
            len(recs),
            ", ".join(f"{n} at {s} scale" for s, n in Counter(c.scale for c in recs).items()),
            "; ".join(f"{v}: {n}" for v, n in sorted(counts.items())),
        ),
    ]
    by_chapter: dict[str, list[Claim]] = {}
    for c in recs:
        by_chapter.setdefault(c.id.split(".")[0], []).append(c)
    for ch, group in by_chapter.items():
        rows = []
        for c in group:
            unit = f" {c.unit}" if c.unit else ""
            thesis = "" if c.thesis_value is None else f"<br><small>thesis value: {c.thesis_value:g}{esc(unit)}</small>"
            rows.append(
                "<tr>"
                f"<td><code>{esc(c.id)}</code><br><small>{esc(c.source)} &middot; {esc(c.kind)}</small></td>"
                f"<td>{esc(c.statement)}{thesis}</td>"
                f"<td>{esc(c.measure)}</td>"
                f"<td>{c.ours.value:.4g}{esc(unit)}<br><small>[{c.ours.low:.4g}, {c.ours.high:.4g}], n = {c.ours.n},"
                f" {esc(c.scale)} scale</small></td>"
                f"<td><b>{esc(verdict(c))}</b><br><small>{esc(verdict_label(c))}</small></td>"
                "</tr>"
            )
        parts.append(
            f"<h3>{esc(_CHAPTERS.get(ch, ch))}</h3><table class='scorecard'><colgroup><col style='width:22%'>"
            "<col style='width:24%'><col style='width:22%'><col style='width:14%'><col style='width:18%'></colgroup>"
            "<tr><th>claim</th><th>thesis says</th><th>how we measure it</th><th>ours (95 % CI)</th>"
            "<th>verdict</th></tr>" + "".join(rows) + "</table>"
        )
    return "\n".join(parts)
