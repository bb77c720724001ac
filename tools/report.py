"""The replication report: written, printed to PDF and checked (``make report``, ``make check``).

``python -m tools.report build`` writes ``_build/report/replication.html`` (with its figures in
``_build/report/figures/``) from the latest book build's claim records and built pages
(:mod:`thesis_rl.repro.replication`), then prints it to ``replication.pdf`` in the browser
check's headless Chromium (:mod:`tools.bookcheck`: same browser, flags and offline server):
A4, page numbers in the footer, no LaTeX and no network.

``python -m tools.report check`` checks what ``build`` wrote:

- every PDF page, rendered to PNG by ``pdftoppm`` (Debian's poppler-utils), has ink on it
  above the footer (no blank page);
- no text runs outside the page: every word of the HTML is in the PDF's text (Chromium cuts
  what runs past the page's edge), and no word of the PDF (``pdftotext -bbox``) lies outside
  its page;
- the PDF holds as many images as the HTML has figures, and every figure's file is there;
- in print layout at the page's width, nothing in the HTML is wider than the text column;
- the HTML passes the book's browser check (:func:`tools.bookcheck.check_site`).

``python -m tools.report picture`` writes the README's picture of the first page
(:data:`PICTURE`, with the sidecar :data:`PICTURE_SIDECAR`).
"""

from __future__ import annotations

import argparse
import base64
import functools
import hashlib
import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
OUT = Path("_build/report")
HTML_NAME, PDF_NAME = "replication.html", "replication.pdf"
PICTURE = Path("docs/replication_first_page.png")
PICTURE_SIDECAR = Path("docs/replication_first_page.json")
PDFTOPPM = "/usr/bin/pdftoppm"
PDFTOTEXT = "/usr/bin/pdftotext"
PDFIMAGES = "/usr/bin/pdfimages"
A4_INCH = (8.27, 11.69)
MARGIN_INCH = {"marginTop": 0.63, "marginBottom": 0.71, "marginLeft": 0.59, "marginRight": 0.59}
FOOTER = (
    "<div style='font: 8px sans-serif; width: 100%; text-align: center; color: #555'>"
    "<span class='pageNumber'></span> / <span class='totalPages'></span></div>"
)
INK_MIN = 0.003
"""The least share of a page's pixels, above the footer, that must carry ink."""


def poppler_available() -> str | None:
    """``None`` when poppler-utils is installed, else how to install it."""
    missing = [p for p in (PDFTOPPM, PDFTOTEXT, PDFIMAGES) if not Path(p).exists()]
    if missing:
        return (
            f"{', '.join(missing)} not found: install Debian's poppler-utils "
            "(apt-get install poppler-utils; make chromium installs it)"
        )
    return None


# the widest element inside the article in print layout, against the article's text column
PRINT_WIDTH_JS = """const done = arguments[0];
document.fonts.ready.then(() => {
  const art = document.querySelector("article") || document.body;
  const cs = getComputedStyle(art);
  const left = art.getBoundingClientRect().left + parseFloat(cs.paddingLeft);
  const right = art.getBoundingClientRect().right - parseFloat(cs.paddingRight);
  const over = [...art.querySelectorAll("*")].filter(e => {
    const b = e.getBoundingClientRect();
    return b.width > 0 && (b.right > right + 1 || b.left < left - 1
      || e.scrollWidth > e.clientWidth + 1 && getComputedStyle(e).overflowX !== "visible");
  }).slice(0, 10).map(e => e.tagName.toLowerCase()
      + ` ${Math.round(e.getBoundingClientRect().width)} px`
      + ` in a ${Math.round(right - left)} px column: `
      + e.textContent.trim().replace(/\\s+/g, " ").slice(0, 60));
  done({over: over, figures: document.querySelectorAll("figure img").length});
});"""


def print_pdf(html: Path, pdf: Path | None) -> dict:
    """Print ``html`` to ``pdf`` (A4, page numbers) in headless Chromium; return the print
    layout's measurements (elements wider than the column, number of figures). With ``pdf``
    ``None``, only measure."""
    from tools import bookcheck

    with bookcheck.served_browser(html.parent, prefix="report") as (drv, base):
        drv.get(base + html.name)
        # the print layout: A4's text column (210 mm less the margins) at 96 px an inch
        width = int((A4_INCH[0] - MARGIN_INCH["marginLeft"] - MARGIN_INCH["marginRight"]) * 96)
        drv.execute_cdp_cmd("Emulation.setEmulatedMedia", {"media": "print"})
        drv.execute_cdp_cmd(
            "Emulation.setDeviceMetricsOverride",
            {"width": width, "height": 1000, "deviceScaleFactor": 1, "mobile": False},
        )
        layout = drv.execute_async_script(PRINT_WIDTH_JS)
        drv.execute_cdp_cmd("Emulation.clearDeviceMetricsOverride", {})
        if pdf is None:
            return layout
        out = drv.execute_cdp_cmd(
            "Page.printToPDF",
            {
                "paperWidth": A4_INCH[0],
                "paperHeight": A4_INCH[1],
                **MARGIN_INCH,
                "printBackground": True,
                "displayHeaderFooter": True,
                "headerTemplate": "<div></div>",
                "footerTemplate": FOOTER,
            },
        )
        tmp = pdf.with_suffix(".pdf.part")
        tmp.write_bytes(base64.b64decode(out["data"]))
        tmp.replace(pdf)
    return layout


def build(records: Path, html_dir: Path, out: Path, date: str | None = None) -> dict:
    """Write the report's HTML, figures and PDF into ``out``; return the print layout's
    measurements, with the paths written."""
    sys.path.insert(0, str(ROOT / "src"))
    from thesis_rl.repro import replication, replication_html

    article = replication.gather(records, html_dir, date=date)
    if out.exists():
        shutil.rmtree(out)
    out.mkdir(parents=True)
    figures = replication_html.copy_figures(article, out)
    page = out / HTML_NAME
    page.write_text(replication_html.to_html(article, figures), encoding="utf-8")
    layout = print_pdf(page, out / PDF_NAME)
    layout.update(scale=article.scale, verdicts=article.counts, records=records.name)
    (out / "layout.json").write_text(json.dumps(layout, indent=1))
    return {"html": page, "pdf": out / PDF_NAME, **layout}


# ------------------------------------------------------------------------ the checks
def pdf_pages(pdf: Path, out: Path, dpi: int = 40) -> list[Path]:
    """Render every page of ``pdf`` to PNG in ``out`` with pdftoppm; the files, in order."""
    out.mkdir(parents=True, exist_ok=True)
    subprocess.run([PDFTOPPM, "-r", str(dpi), "-png", str(pdf), str(out / "page")], check=True)
    return sorted(out.glob("page-*.png"), key=lambda p: int(re.findall(r"\d+", p.stem)[-1]))


def blank_pages(pngs: list[Path]) -> list[str]:
    """The pages with almost no ink above the footer (:data:`INK_MIN`)."""
    from PIL import Image

    out = []
    for i, png in enumerate(pngs, 1):
        img = Image.open(png).convert("L")
        w, h = img.size
        body = img.crop((0, 0, w, int(h * 0.92)))
        ink = sum(n for v, n in enumerate(body.histogram()) if v < 200) / (w * body.size[1])
        if ink < INK_MIN:
            out.append(f"page {i}: {100 * ink:.2f} % ink")
    return out


WORD_BOX = r'<word xMin="([-\d.]+)" yMin="([-\d.]+)" xMax="([-\d.]+)" yMax="([-\d.]+)">(.*?)</word>'


def words_outside(pdf: Path) -> list[str]:
    """Words of the PDF's text whose box lies outside their page (``pdftotext -bbox``)."""
    xml = subprocess.run(
        [PDFTOTEXT, "-bbox", str(pdf), "-"], check=True, capture_output=True, text=True
    ).stdout
    out = []
    for n, (attrs, body) in enumerate(re.findall(r"<page ([^>]*)>(.*?)</page>", xml, re.S), 1):
        w = float(re.search(r'width="([\d.]+)"', attrs).group(1))
        h = float(re.search(r'height="([\d.]+)"', attrs).group(1))
        for x0, y0, x1, y1, word in re.findall(WORD_BOX, body):
            if float(x0) < -0.5 or float(y0) < -0.5 or float(x1) > w + 0.5 or float(y1) > h + 0.5:
                out.append(f"page {n}: {word!r} at x {float(x0):.0f}-{float(x1):.0f} of {w:.0f}")
    return out


def words_cut(html: Path, pdf: Path) -> list[str]:
    """Words of the HTML's text that the PDF does not hold: text that ran outside the page and
    was cut there. Compared with whitespace and hyphens left out, since a line may break a word
    at a hyphen or anywhere in a long one."""
    import bs4

    soup = bs4.BeautifulSoup(html.read_text(encoding="utf-8"), "html.parser")
    for el in soup(["style", "script", "title"]):
        el.decompose()
    text = subprocess.run(
        [PDFTOTEXT, str(pdf), "-"], check=True, capture_output=True, text=True
    ).stdout
    norm = functools.partial(re.sub, r"[\s\-\u00ad\u2010]+", "")
    joined = norm(text)
    return [w for w in soup.get_text(" ").split() if norm(w) not in joined]


def pdf_images(pdf: Path) -> int:
    """How many images the PDF draws (``pdfimages -list``): soft masks are not counted, nor
    images under 32 px a side (the browser's broken-image icon is one)."""
    text = subprocess.run(
        [PDFIMAGES, "-list", str(pdf)], check=True, capture_output=True, text=True
    ).stdout
    rows = [line.split() for line in text.splitlines()[2:]]
    return sum(1 for r in rows if r[2] == "image" and min(int(r[3]), int(r[4])) >= 32)


def check(out: Path, browser: bool = True) -> list[str]:
    """Every problem of the report in ``out`` (empty when it passes)."""
    from tools import bookcheck

    why = poppler_available()
    if why:
        raise RuntimeError(why)
    html, pdf = out / HTML_NAME, out / PDF_NAME
    problems = [f"missing {p}" for p in (html, pdf) if not p.is_file()]
    if problems:
        return problems
    text = html.read_text(encoding="utf-8")
    srcs = re.findall(r"<figure[^>]*>\s*<img src='([^']+)'", text)
    problems += [f"figure file missing: {s}" for s in srcs if not (out / s).is_file()]
    pngs = pdf_pages(pdf, out / "pages")
    problems += [f"blank {b}" for b in blank_pages(pngs)]
    problems += [f"text outside the page: {w}" for w in words_outside(pdf)[:10]]
    problems += [f"text outside the page, cut: {w!r}" for w in words_cut(html, pdf)[:10]]
    n_img = pdf_images(pdf)
    if n_img < len(srcs):
        problems.append(f"the PDF draws {n_img} images, the HTML has {len(srcs)} figures")
    layout = print_pdf(html, None)
    problems += [f"wider than the column in print: {x}" for x in layout["over"]]
    if browser:
        rep = bookcheck.check_site(out, pages=[HTML_NAME], phone_pages=(HTML_NAME,))
        problems += rep.problems
    return problems


# ------------------------------------------------------------------------ the README picture
def picture(out: Path) -> Path:
    """The report's first page as the README's picture (a palette PNG), with a sidecar that
    records the build it shows and what its verdicts are computed from."""
    from tools import readme_figure

    pdf = out / PDF_NAME
    png = pdf_pages(pdf, out / "first", dpi=80)[0]
    readme_figure.make_image(png, ROOT / PICTURE)
    layout = json.loads((out / "layout.json").read_text())
    sidecar = {
        "image": PICTURE.as_posix(),
        "image_sha256": hashlib.sha256((ROOT / PICTURE).read_bytes()).hexdigest(),
        "report": (OUT / PDF_NAME).as_posix(),
        "build_scale": layout["scale"],
        "verdicts": layout["verdicts"],
        "inputs": readme_figure.inputs_digest(),
    }
    (ROOT / PICTURE_SIDECAR).write_text(json.dumps(sidecar, indent=1) + "\n")
    return ROOT / PICTURE


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m tools.report", description=__doc__.split("\n")[0])
    ap.add_argument("what", choices=("build", "check", "picture"))
    ap.add_argument("--build-dir", default="_build", help="the book's build folder")
    ap.add_argument("--out", default=str(OUT), help="where the report goes")
    ap.add_argument("--records", default=None, help="claim records (default: the latest build's)")
    args = ap.parse_args(argv)
    if str(ROOT) not in sys.path:
        sys.path.insert(0, str(ROOT))
    from tools import readme_figure

    build_dir, out = ROOT / args.build_dir, ROOT / args.out
    try:
        if args.what == "build":
            latest = readme_figure.latest_records(build_dir)
            records = Path(args.records) if args.records else latest
            if records is None:
                print(f"report: no claim records under {build_dir / 'claims'}", file=sys.stderr)
                return 3
            res = build(records, build_dir / "html", out)
            print(f"report: {res['html'].relative_to(ROOT)}, {res['pdf'].relative_to(ROOT)}")
            return 0
        if args.what == "picture":
            print(f"report: {picture(out).relative_to(ROOT)}")
            return 0
        problems = check(out)
    except (RuntimeError, FileNotFoundError) as exc:
        print(f"report: {exc}", file=sys.stderr)
        return 2
    for p in problems:
        print("FAIL", p)
    n = len(list((out / "pages").glob("page-*.png")))
    print(f"report: {n} PDF pages checked, {len(problems)} problems")
    return 1 if problems else 0


if __name__ == "__main__":
    raise SystemExit(main())
