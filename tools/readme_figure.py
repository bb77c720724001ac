"""The front page's picture of the preface's "Does the thesis hold?" (``make readme-figure``).

The picture is a screenshot of the built book, never drawn by hand: the preface's section, at
its whole height, taken in the browser check's headless Chromium (``tools/bookcheck.py``, which
``make check`` runs; its own screenshots are one window high) and written beside the check's
screenshots as ``_build/screenshots/book__00_preface-answer.png``. It is saved small (a palette
PNG under :data:`MAX_BYTES`) as :data:`IMAGE`. Beside it, :data:`SIDECAR` records what the
picture shows and what it was made from:

- ``headlines``: for each of the preface's headlines (``scorecard.HEADLINES``), its verdicts
  counted as the preface counts them, from the claim records of the build the picture shows;
- ``build_scale``: the scale of that build (``_build/.book-ok``, or ``--scale``);
- ``inputs``: :func:`inputs_digest`, a hash of what those verdicts are computed from that does
  not move with unrelated commits: every stored run under ``data/``, the headline groups, the
  verdict names and the verdict rule (:data:`VERDICT_RULE`, as code, without docstrings);
- ``image_sha256``: the picture's own hash, so that picture and sidecar travel together.

``tests/test_readme_figure.py`` fails when the picture is older than what it shows: when
:func:`inputs_digest` of the working tree differs from the sidecar's, or when the latest
build's claim records, at the picture's scale, count other verdicts. The README's block
between :data:`BEGIN` and :data:`END` is rewritten from the sidecar (:func:`readme_block`).

Usage, after ``make book`` (the default ``book`` scale, the one the README shows):
``python tools/readme_figure.py [--html _build/html] [--build _build] [--scale book]``.
"""

from __future__ import annotations

import argparse
import ast
import hashlib
import inspect
import json
import sys
from collections import Counter
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
IMAGE = Path("docs/readme_verdicts.png")
SIDECAR = Path("docs/readme_verdicts.json")
README = Path("README.md")
PAGE = "book/00_preface.html"
SECTION_ID = "answer-first"
SCREENSHOT = "screenshots/book__00_preface-answer.png"
MAX_BYTES = 300_000
BEGIN = "<!-- readme-figure: begin (make readme-figure writes this block) -->"
END = "<!-- readme-figure: end -->"
# Run files that are not results: checkpoints and files moved aside as corrupt.
IGNORED_SUFFIXES = (".ckpt", ".corrupt", ".pyc", ".progress.json.gz")
"""files under ``data/`` that no verdict reads: checkpoints, run files set aside as corrupt, and
the progress record of a run still training (it changes as the run goes)"""


# The functions of thesis_rl.repro.claims that turn a record's numbers into its verdict.
VERDICT_RULE = ("verdict", "_effect")


def _verdict_rule_code() -> str:
    """:data:`VERDICT_RULE` as normalised code: formatting, comments and docstrings left out."""
    from thesis_rl.repro import claims

    out = []
    for name in VERDICT_RULE:
        fn = ast.parse(inspect.getsource(getattr(claims, name))).body[0]
        doc = fn.body[0] if fn.body else None
        if isinstance(doc, ast.Expr) and isinstance(doc.value, ast.Constant):
            fn.body = fn.body[1:]
        out.append(ast.unparse(fn))
    return "\n".join(out)


def data_files(root: Path = ROOT) -> list[Path]:
    """Every stored result under ``root/data`` (:data:`IGNORED_SUFFIXES` left out)."""
    return sorted(
        p
        for p in (root / "data").rglob("*")
        if p.is_file() and not p.name.endswith(IGNORED_SUFFIXES) and "__pycache__" not in p.parts
    )


def inputs_digest(root: Path = ROOT) -> str:
    """A hash of what the headline verdicts are computed from, stable across unrelated commits:
    the files under ``data/`` (names and contents), the headline groups, the verdict names and
    the verdict rule's code."""
    from thesis_rl.repro import claims, scorecard

    h = hashlib.sha256()
    for path in data_files(root):
        h.update(path.relative_to(root).as_posix().encode() + b"\0")
        with path.open("rb") as f:
            for block in iter(lambda: f.read(1 << 20), b""):
                h.update(block)
        h.update(b"\0")
    h.update(repr(scorecard.HEADLINES).encode())
    h.update(repr(claims.VERDICTS).encode())
    h.update(_verdict_rule_code().encode())
    return h.hexdigest()[:16]


def headline_counts(records_dir: Path) -> list[dict]:
    """Per headline, its claims' verdicts counted as the preface counts them
    (``scorecard.headlines``), from the claim records in ``records_dir``."""
    from thesis_rl.repro import claims, scorecard

    recs = claims.load_all(records_dir)
    checks = claims.checks_of(recs)
    out = []
    for label, prefixes, says in scorecard.HEADLINES:
        group = [c for c in recs if c.id.startswith(prefixes)]
        counts = Counter(claims.verdict(c, checks) for c in group)
        out.append(
            {
                "label": label,
                "says": says,
                "claims": len(group),
                "verdicts": {v: counts[v] for v in claims.VERDICTS if counts[v]},
                "scales": sorted({c.scale for c in group}),
            }
        )
    return out


def latest_records(build: Path) -> Path | None:
    """The claim records of the latest book build: the most recently used folder under
    ``build/claims/`` that holds records (the build marks the one it uses)."""
    folders = [p for p in (build / "claims").glob("*") if p.is_dir() and any(p.glob("*.json"))]
    return max(folders, key=lambda p: p.stat().st_mtime) if folders else None


def build_scale(build: Path) -> str | None:
    """The scale of the last book build that finished (``make book`` writes ``.book-ok``)."""
    ok = build / ".book-ok"
    return ok.read_text().strip() if ok.is_file() else None


# The box of the section holding the element with id arguments[0], in page coordinates, once the
# fonts are loaded and the page has been laid out again.
MEASURE_JS = """const [id, done] = arguments;
document.fonts.ready.then(() => requestAnimationFrame(() => requestAnimationFrame(() => {
  const el = document.getElementById(id);
  const s = el && el.closest("section");
  if (!s) { done(null); return; }
  const b = s.getBoundingClientRect();
  done([b.left + scrollX, b.top + scrollY, b.width, b.height]);
})));"""


def capture_section(html: Path, out: Path, page: str = PAGE, section: str = SECTION_ID) -> None:
    """Screenshot the built ``page``'s section ``section`` (its whole height) in the browser
    check's headless Chromium (:mod:`tools.bookcheck`: the same browser, flags and offline
    server), light mode, 1280 px wide, into ``out``."""
    import base64

    from tools import bookcheck

    with bookcheck.served_browser(html, prefix="readme-figure") as (drv, base):
        drv.get(base + page)
        box = drv.execute_async_script(MEASURE_JS, section)
        if box is None:
            raise RuntimeError(f"{page} has no section #{section}: was the book built?")
        # A window tall enough to hold the whole section, at the check's width: the page keeps
        # its layout, and the section is measured again in it before the shot.
        width = drv.execute_script("return window.innerWidth")
        drv.execute_cdp_cmd(
            "Emulation.setDeviceMetricsOverride",
            {
                "width": width,
                "height": int(box[1] + box[3]) + 200,
                "deviceScaleFactor": 1,
                "mobile": False,
            },
        )
        x, y, w, h = drv.execute_async_script(MEASURE_JS, section)
        pad = 12
        clip = {"x": x - pad, "y": y - pad, "width": w + 2 * pad, "height": h + 2 * pad}
        shot = drv.execute_cdp_cmd(
            "Page.captureScreenshot", {"format": "png", "clip": {**clip, "scale": 1}}
        )
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_bytes(base64.b64decode(shot["data"]))


def make_image(screenshot: Path, out: Path) -> None:
    """``screenshot`` as a palette PNG under :data:`MAX_BYTES`."""
    from PIL import Image

    img = Image.open(screenshot).convert("RGB")
    out.parent.mkdir(parents=True, exist_ok=True)
    for colours in (64, 32, 16):
        img.quantize(colors=colours, method=Image.Quantize.MEDIANCUT).save(out, optimize=True)
        if out.stat().st_size < MAX_BYTES:
            return
    raise RuntimeError(f"{out}: {out.stat().st_size} bytes even at 16 colours (limit {MAX_BYTES})")


def readme_block(sidecar: dict) -> str:
    """The README's picture and, for readers without it, its verdicts in one line each."""
    lines = [
        BEGIN,
        f'![The preface\'s "Does the thesis hold?": each headline result of the thesis with the '
        f"verdicts of the claims that measure it]({IMAGE.as_posix()})",
        "",
    ]
    for h in sidecar["headlines"]:
        if h["claims"]:
            counts = ", ".join(f"{n} {v}" for v, n in h["verdicts"].items())
            scales = ", ".join(h["scales"])
            lines.append(f"- **{h['label']}**, {h['says']}: {counts} ({scales} scale).")
        else:
            lines.append(f"- **{h['label']}**, {h['says']}: not measured.")
    lines.append(END)
    return "\n".join(lines)


def write_readme_block(readme: Path, sidecar: dict) -> bool:
    """Replace the block between :data:`BEGIN` and :data:`END`; ``False`` if the README has
    none."""
    text = readme.read_text(encoding="utf-8")
    if BEGIN not in text or END not in text:
        return False
    head, rest = text.split(BEGIN, 1)
    _, tail = rest.split(END, 1)
    readme.write_text(head + readme_block(sidecar) + tail, encoding="utf-8")
    return True


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--html", default="_build/html", help="the built book")
    ap.add_argument("--build", default="_build", help="the book's build folder")
    ap.add_argument(
        "--scale", default=None, help="the build's scale, where _build/.book-ok does not say it"
    )
    args = ap.parse_args(argv)
    if str(ROOT) not in sys.path:  # run as a script: tools.bookcheck from the repository root
        sys.path.insert(0, str(ROOT))
    html, build = ROOT / args.html, ROOT / args.build
    scale = args.scale or build_scale(build)
    records = latest_records(build)
    page = html / PAGE
    problem = None
    if not page.is_file():
        problem = f"no {page}: build the book first (make book)"
    elif records is None:
        problem = f"no claim records under {build / 'claims'}: build the book first (make book)"
    elif scale is None:
        problem = "the last build did not finish (no _build/.book-ok): make book, or pass --scale"
    elif page.stat().st_mtime < max(p.stat().st_mtime for p in records.glob("*.json")):
        problem = f"{page} is older than the claim records in {records}: make book again"
    if problem:
        print(f"readme_figure: {problem}", file=sys.stderr)
        return 2
    shot = build / SCREENSHOT
    try:
        capture_section(html, shot)
    except RuntimeError as exc:
        print(f"readme_figure: {exc}", file=sys.stderr)
        return 2
    make_image(shot, ROOT / IMAGE)
    sidecar = {
        "image": IMAGE.as_posix(),
        "image_sha256": hashlib.sha256((ROOT / IMAGE).read_bytes()).hexdigest(),
        "screenshot": f"{args.build}/{SCREENSHOT}",
        "build_scale": scale,
        "inputs": inputs_digest(),
        "headlines": headline_counts(records),
    }
    (ROOT / SIDECAR).write_text(json.dumps(sidecar, indent=1, ensure_ascii=False) + "\n")
    wrote = write_readme_block(ROOT / README, sidecar)
    size = (ROOT / IMAGE).stat().st_size
    print(f"readme_figure: {IMAGE} ({size / 1000:.0f} kB), {SIDECAR}" + (", README" * wrote))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
