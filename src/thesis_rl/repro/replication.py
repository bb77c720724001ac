"""The replication report's content, gathered from a book build (``make report``).

The report is a short article in the shape of a ReScience C replication. Its numbers and its
verdicts are never written by hand; everything it states is read from three places:

- **the claim records of one build** (:func:`thesis_rl.repro.claims.load_all`): every number,
  interval and verdict, the readings and the checks. The abstract's verdict counts and headline
  sentences are the preface's own (:func:`thesis_rl.repro.scorecard.headline_groups`);
- **the built book** (``_build/html``): each headline's figure is the image file that the build
  wrote, found by its label on the built page (:data:`FIGURES`), and each chapter's answer is the
  first paragraph of its "What we found", as the build rendered it;
- **the stored run files**: their commits, software versions and training time (CPU-hours).

:func:`gather` returns an :class:`Article`; :mod:`thesis_rl.repro.replication_html` renders it
as HTML (printed to PDF by ``tools/report.py``) and as text for ``thesis-rl report``.
"""

from __future__ import annotations

import dataclasses
import datetime
import functools
import re
from collections import Counter
from pathlib import Path
from typing import Any

from thesis_rl.core.results import RunFileError, git_commit, project_root, read_meta
from thesis_rl.repro import scorecard
from thesis_rl.repro.claims import (
    CHECK_FAILED,
    REPRODUCED,
    VERDICTS,
    Claim,
    build_scale,
    checks_of,
    load_all,
    runs_needed,
    verdict,
)

THESIS_KEY = "nagata_2022_thesis"
"""The thesis's entry in the book's bibliography (``book/bib/core.bib``)."""

FIGURES = {
    "Table 3.1": ("book/03_confidence", "fig-ch3-35-deciding"),
    "Fig. 3.6": ("book/03_confidence", "fig-ch3-1m"),
    # the figure of the grid the claim reads: the driving grid once its runs are complete
    "Fig. 4.9": (
        "book/04b_carracing",
        {"ch4_drive": "fig-carracing-49-drive", "": "fig-carracing-49-grid"},
    ),
    "Fig. 4.11": ("book/04a_dsprites", "fig-dsprites-411"),
    "Figs. 5.2-5.3": ("book/05a_entropy_lr", "fig-ch5-fig53"),
}
"""For each headline of :data:`~thesis_rl.repro.scorecard.HEADLINES`, the built page and the
figure label (a MyST ``name``) whose image the results section shows. Where a chapter shows
one figure per grid, the label is a map from run folder to label (``""``: any other), read by
:func:`figure_of`."""


def figure_of(label: str, group) -> tuple[str, str]:
    """The built page and figure label for headline ``label`` whose claims are ``group``: where
    :data:`FIGURES` maps run folders to labels, the figure of the folder that the headline's
    claims (not its checks) read their runs from."""
    page, fig = FIGURES.get(label, ("", ""))
    if isinstance(fig, dict):
        folders = {Path(r).parent.name for c in group if c.kind != "check" for r in c.runs}
        fig = next((v for k, v in fig.items() if k and k in folders), fig.get("", ""))
    return page, fig


VERSION_PACKAGES = (
    "thesis-rl",
    "torch",
    "gymnasium",
    "mujoco",
    "numpy",
    "scikit-learn",
    "matplotlib",
    "jupyter-book",
)
"""The packages whose versions the reproducibility section lists, for the build."""


class BuildMissing(FileNotFoundError):
    """The build the report reads is not there (no records, or no built page)."""


@dataclasses.dataclass(frozen=True)
class Figure:
    """One figure of the built book: its image file and its caption."""

    image: Path
    caption: str
    page: str
    label: str


@dataclasses.dataclass(frozen=True)
class RunFolder:
    """One stored experiment (a folder of run files) that a headline's claims read."""

    name: str
    where: str
    description: str
    variants: tuple[str, ...]
    seeds: tuple[int, ...]
    scales: tuple[str, ...]
    files: int
    commits: tuple[str, ...]
    cpu_hours: float


@dataclasses.dataclass(frozen=True)
class Headline:
    """One headline result: its claims, their verdicts in words, figure, page and answer."""

    label: str
    says: str
    sentence: str
    claims: tuple[Claim, ...]
    counts: dict[str, int]
    figure: Figure | None
    page: str
    finding: str
    experiments: tuple[RunFolder, ...]


@dataclasses.dataclass(frozen=True)
class Article:
    """Everything the report says, computed from one build."""

    thesis: str
    repository: str
    commit: str
    scale: str
    date: str
    records_dir: Path
    claims: tuple[Claim, ...]
    checks: dict[str, Claim]
    headlines: tuple[Headline, ...]
    versions: dict[str, str]
    run_versions: dict[str, tuple[str, ...]]
    commands: tuple[str, ...]
    experiments: tuple[RunFolder, ...]
    references: tuple[str, ...]

    @property
    def thesis_claims(self) -> list[Claim]:
        return [c for c in self.claims if c.kind != "check"]

    @property
    def counts(self) -> dict[str, int]:
        """Verdict -> number of thesis claims (checks left out), in ``VERDICTS`` order."""
        n = Counter(verdict(c, self.checks) for c in self.thesis_claims)
        return {v: n[v] for v in VERDICTS if n[v]}

    @property
    def check_counts(self) -> tuple[int, int]:
        """(checks that pass, checks recorded)."""
        own = [c for c in self.claims if c.kind == "check"]
        return sum(verdict(c, self.checks) == REPRODUCED for c in own), len(own)

    @property
    def cpu_hours(self) -> float:
        return sum(e.cpu_hours for e in self.experiments)


# ------------------------------------------------------------------------ the built book
@functools.lru_cache(maxsize=16)
def _soup(path: Path, mtime_ns: int):
    from thesis_rl.core.optional import require

    bs4 = require("bs4", "dev", feature="the replication report (reading the built book)")
    return bs4.BeautifulSoup(path.read_text(encoding="utf-8"), "html.parser")


def _page(html_dir: Path, page: str):
    path = Path(html_dir) / f"{page}.html"
    if not path.is_file():
        raise BuildMissing(f"{path}: no built page (make book builds it)")
    return path, _soup(path, path.stat().st_mtime_ns)


def _text(el) -> str:
    """An element's text on one line, without the spaces that joining its parts left inside
    brackets and before punctuation."""
    text = re.sub(r"\s+", " ", el.get_text(" ", strip=True))
    return re.sub(r"\s+([,.;:)\]])", r"\1", re.sub(r"([(\[])\s+", r"\1", text))


def built_figure(html_dir: str | Path, page: str, label: str) -> Figure | None:
    """The image file and caption of the figure labelled ``label`` on the built ``page``, or
    ``None`` where the page has no such figure (it was not drawn at this scale)."""
    path, soup = _page(Path(html_dir), page)
    fig = soup.find(id=label)
    img = fig.find("img") if fig is not None else None
    if img is None or not img.get("src"):
        return None
    cap = fig.find(class_="caption-text")
    return Figure(
        image=(path.parent / img["src"]).resolve(),
        caption=_text(cap) if cap is not None else "",
        page=page,
        label=label,
    )


def built_finding(html_dir: str | Path, page: str) -> str:
    """The first paragraph of the built ``page``'s "What we found" (a section or an
    admonition): the chapter's answer, as the build rendered it; ``""`` where it has none."""
    _, soup = _page(Path(html_dir), page)
    sec = soup.find("section", id="what-we-found")
    if sec is not None:
        p = sec.find("p")
    else:
        title = soup.find("p", class_="admonition-title", string="What we found")
        p = title.find_next_sibling("p") if title is not None else None
    return _text(p) if p is not None else ""


# ------------------------------------------------------------------------ run files
def _meta(path: str) -> dict[str, Any]:
    try:
        return read_meta(project_root() / path)
    except (OSError, RunFileError, ValueError):
        return {}


def experiments_of(claims: list[Claim]) -> list[RunFolder]:
    """The stored experiments (folders of run files) that ``claims`` read, with the variants
    and seeds read, their commits and their training time (the run files' ``wall_time_s``,
    one core a run: CPU-hours)."""
    from thesis_rl.repro import experiments as registry

    folders: dict[str, dict[str, Any]] = {}
    for c in claims:
        for path, commit in dict(c.runs).items():
            p = Path(path)
            f = folders.setdefault(p.parent.as_posix(), {"files": {}})
            f["files"][path] = commit
    out = []
    for folder, f in sorted(folders.items()):
        name = Path(folder).name
        try:
            exp = registry.get(name)
            where, description = exp.where, exp.description
        except ValueError:
            where, description = "", ""
        variants, seeds, scales, hours = set(), set(), set(), 0.0
        for path in f["files"]:
            try:
                v, s, seed = registry.parse_run_file(path)
                variants.add(v)
                scales.add(s)
                seeds.add(seed)
            except ValueError:
                pass
            hours += float(_meta(path).get("wall_time_s") or 0.0) / 3600
        commits = tuple(sorted({c[:7] for c in f["files"].values() if c}))
        out.append(
            RunFolder(
                name=name,
                where=where,
                description=description,
                variants=tuple(sorted(variants)),
                seeds=tuple(sorted(seeds)),
                scales=tuple(sorted(scales)),
                files=len(f["files"]),
                commits=commits,
                cpu_hours=hours,
            )
        )
    return out


def run_versions(claims: list[Claim]) -> dict[str, tuple[str, ...]]:
    """Package -> the versions the claims' run files recorded (one each where they agree)."""
    seen: dict[str, set[str]] = {}
    for c in claims:
        for path in dict(c.runs):
            for pkg, v in (_meta(path).get("versions") or {}).items():
                seen.setdefault(pkg, set()).add(str(v))
    return {k: tuple(sorted(v)) for k, v in sorted(seen.items())}


def hours_per_run(claim: Claim) -> float | None:
    """The mean training time of the claim's run files, in CPU-hours (``None`` where they
    record none)."""
    hours = [float(_meta(p).get("wall_time_s") or 0.0) / 3600 for p in dict(claim.runs)]
    hours = [h for h in hours if h > 0]
    return sum(hours) / len(hours) if hours else None


def what_would_decide(claim: Claim, checks: dict[str, Claim]) -> str:
    """What would still change the claim's answer, in words: the checks that fail, or the
    runs (and CPU-hours, from its own run files) an undecided interval needs; ``""`` where the
    answer is decided."""
    v = verdict(claim, checks)
    if v == CHECK_FAILED:
        failing = [k for k in claim.checks if k in checks and verdict(checks[k]) != REPRODUCED]
        return "passing its failed check" + ("s " if len(failing) > 1 else " ") + ", ".join(failing)
    n = runs_needed(claim)
    if n is None or n <= claim.ours.n:
        return ""
    more = n - claim.ours.n
    hours = hours_per_run(claim)
    cost = f", about {more * hours:,.0f} CPU-hours at its runs' pace" if hours else ""
    return f"about {n:,} runs where it has {claim.ours.n} ({more:,} more{cost})"


# ------------------------------------------------------------------------ bibliography
def _bib_files() -> list[Path]:
    return sorted((project_root() / "book" / "bib").glob("*.bib"))


def _person(p) -> str:
    last = " ".join(p.prelast_names + p.last_names)
    initials = " ".join(f"{n[0]}." for n in p.first_names + p.middle_names if n)
    return f"{last}, {initials}".strip(", ")


_ACCENTS = {'"': "\u0308", "'": "\u0301", "`": "\u0300", "~": "\u0303", "^": "\u0302"}


def _strip_tex(s: str) -> str:
    """A bibliography field as plain text: TeX accents (``{\\"u}``, ``{\\o}``) as letters,
    braces dropped."""
    import unicodedata

    s = re.sub(r"\\o(?![a-z])", "ø", s)
    s = re.sub(
        r"""\\(["'`~^])\{?([A-Za-z])\}?""",
        lambda m: unicodedata.normalize("NFC", m.group(2) + _ACCENTS[m.group(1)]),
        s,
    )
    return re.sub(r"[{}]", "", s).replace("\\&", "&").replace("--", "–")


def reference(entry) -> str:
    """One bibliography entry as a line: authors (year). Title. Venue."""
    people = [_person(p) for p in entry.persons.get("author", [])]
    authors = ", ".join(people[:-1]) + (" and " if len(people) > 1 else "") + people[-1]
    f = entry.fields
    venue = next(
        (f[k] for k in ("journal", "booktitle", "school", "howpublished", "publisher") if k in f),
        "",
    )
    venue = venue.replace("\\url", "")
    return _strip_tex(
        f"{authors} ({f.get('year', 'n.d.')}). {f.get('title', '')}."
        + (f" {venue}." if venue else "")
    )


def references(pages: list[str]) -> tuple[dict[str, str], str]:
    """The entries of the book's bibliography that ``pages`` cite (``{cite}`` roles in their
    sources), with the thesis's: key -> formatted line, sorted by line; and the thesis's line."""
    from thesis_rl.core.optional import require

    pybtex = require("pybtex.database", "dev", feature="the replication report's references")
    entries = {}
    for path in _bib_files():
        entries.update(pybtex.parse_file(str(path)).entries)
    if THESIS_KEY not in entries:
        raise BuildMissing(f"no {THESIS_KEY} entry in {project_root() / 'book' / 'bib'}")
    cited = {THESIS_KEY}
    for page in pages:
        src = project_root() / f"{page}.md"
        if src.is_file():
            for keys in re.findall(r"\{cite(?::[a-z]+)?\}`([^`]+)`", src.read_text("utf-8")):
                cited.update(k.strip() for k in keys.split(","))
    lines = {k: reference(entries[k]) for k in cited if k in entries}
    return dict(sorted(lines.items(), key=lambda kv: kv[1])), lines[THESIS_KEY]


# ------------------------------------------------------------------------ the article
def _repository() -> str:
    import subprocess

    try:
        url = subprocess.run(
            ["git", "remote", "get-url", "origin"],
            cwd=project_root(),
            capture_output=True,
            text=True,
            timeout=10,
        ).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        url = ""
    return url or "thesis-rl (this repository)"


def gather(
    records_dir: str | Path,
    html_dir: str | Path | None,
    *,
    date: str | None = None,
    commit: str | None = None,
) -> Article:
    """The article for the build whose claim records are in ``records_dir`` and whose HTML is
    in ``html_dir`` (``None``: no figures and no chapter answers, for the terminal). ``date``
    (ISO) and ``commit`` default to today and the checkout's."""
    records_dir = Path(records_dir)
    recs = load_all(records_dir) if records_dir.is_dir() else []
    if not recs:
        raise BuildMissing(f"no claim records in {records_dir} (make book writes them)")
    checks = checks_of(recs)
    html = html_dir is not None
    heads = []
    for h in scorecard.headline_groups(recs, checks):
        group = h["claims"]
        fig_page, label = figure_of(h["label"], group) if group else ("", "")
        page = group[0].page if group and group[0].page else fig_page
        heads.append(
            Headline(
                label=h["label"],
                says=h["says"],
                sentence=h["sentence"],
                claims=tuple(group),
                counts=h["counts"],
                figure=built_figure(html_dir, fig_page, label) if label and html else None,
                page=page,
                finding=built_finding(html_dir, page) if page and html else "",
                experiments=tuple(experiments_of(group)),
            )
        )
    import platform
    from importlib import metadata

    versions = {"python": platform.python_version()}
    for pkg in VERSION_PACKAGES:
        try:
            versions[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            versions[pkg] = "not installed"
    all_runs: dict[str, str] = {}
    for c in recs:
        all_runs.update(dict(c.runs))
    pages = sorted({h.page for h in heads if h.page})
    refs, thesis = references(pages)
    return Article(
        thesis=thesis,
        repository=_repository(),
        commit=commit if commit is not None else (git_commit() or "unknown"),
        scale=build_scale(records_dir) or "unrecorded",
        date=date or datetime.date.today().isoformat(),
        records_dir=records_dir,
        claims=tuple(recs),
        checks=checks,
        headlines=tuple(heads),
        versions=versions,
        run_versions=run_versions(recs),
        commands=tuple(scorecard.commands(all_runs)),
        experiments=tuple(experiments_of(recs)),
        references=tuple(refs.values()),
    )
