"""Check the built HTML book in a real browser, as a reader with no network sees it
(``make check``).

Every page under the HTML root is served on 127.0.0.1 and loaded in headless Debian Chromium
(driven by selenium through Debian's chromedriver; nothing is downloaded at run time, and every
host name but 127.0.0.1 is made unresolvable, so a page that needs a CDN fails here as it would
offline). On every page it asserts:

- no console errors (``SEVERE`` browser log entries: script errors, failed loads);
- every ``<img>`` loaded (``naturalWidth > 0``);
- every math element (``.math``) typeset by MathJax (contains an ``mjx-container``);
- no raw TeX left in the text (``$...$`` with TeX inside, ``\\(``, ``\\[``, ``$$``, ``\\frac`` ...);
- every internal link resolves to a file, and every ``#anchor`` to an id on its target page;
- no traceback or stderr in a cell output;
- in dark mode, no image with transparent pixels and dark ink shown on a dark background;
- no caption carries two figure numbers (the builder's "Fig. 12" and the thesis's "Fig. 3.5");
- no code line is cut: no visible code ``pre`` (outside cell outputs) is wider inside than its box
  (``scrollWidth > clientWidth``);
- no table is wider than the article's text column, and no table row is taller than a quarter of
  the window (Sphinx's generated index tables, ``indextable``, are layout, not content);
- on a phone (390 px wide, emulated), the pages in ``PHONE_PAGES`` have nothing that sticks out
  to the right, outside the scroll boxes of their own (an ancestor with ``overflow-x`` auto,
  scroll or hidden).

The window is 1280 x 1000 px.

A screenshot of each page (light) and of each page with figures (dark, scrolled to its first
figure) goes to the screenshot folder. ``python -m thesis_rl.bookcheck _build/html`` prints a
report and exits 1 when any page fails.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import functools
import http.server
import json
import re
import shutil
import sys
import tempfile
import threading
import time
from pathlib import Path
from urllib.parse import unquote, urldefrag, urlparse

CHROMIUM = "/usr/bin/chromium"
CHROMEDRIVER = "/usr/bin/chromedriver"
FLAGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--disable-dev-shm-usage",
    "--window-size=1280,1000",
    # no network: only the loopback server resolves
    "--host-resolver-rules=MAP * ~NOTFOUND , EXCLUDE 127.0.0.1",
)
SKIP_DIRS = {"_static", "_sources", "_images", "_downloads"}
NO_SCREENSHOT = {"genindex.html", "search.html", "py-modindex.html"}
PHONE_PAGES = (
    "index.html",
    "book/00_preface.html",
    "book/03_confidence.html",
    "book/06b_scorecard.html",
)
"""Pages also checked (and shot) at a phone's width; pages missing from a site are skipped."""
PHONE = {"width": 390, "height": 844, "deviceScaleFactor": 2, "mobile": True}

# Runs in the page once it has loaded: waits for MathJax and the images, then measures everything.
PROBE_JS = r"""
const done = arguments[arguments.length - 1];
const dark = arguments[0];
(async () => {
  const t0 = Date.now();
  while (document.readyState !== "complete" && Date.now() - t0 < 20000)
    await new Promise(r => setTimeout(r, 50));
  if (window.MathJax && MathJax.startup && MathJax.startup.promise) {
    try { await MathJax.startup.promise; } catch (e) {}
  }
  await Promise.all([...document.images].map(img => img.complete ? null :
      new Promise(r => {
        img.addEventListener("load", r); img.addEventListener("error", r); setTimeout(r, 10000);
      })));
  const out = {};
  out.images = [...document.images].map(img => ({
    src: img.currentSrc || img.src, ok: img.complete && img.naturalWidth > 0}));
  const maths = [...document.querySelectorAll(".math")];
  out.math_total = maths.length;
  out.math_untypeset = maths.filter(m => !m.querySelector("mjx-container"))
    .map(m => m.textContent.trim().slice(0, 80));
  // raw TeX in visible text
  const skip = new Set(
    ["SCRIPT", "STYLE", "PRE", "CODE", "TEXTAREA", "KBD", "SAMP", "MJX-CONTAINER", "NOSCRIPT"]);
  // TeX delimiters, a TeX command, or $...$ holding a backslash, ^, _ or a brace
  const tex = new RegExp([
    String.raw`\\\(|\\\)|\\\[|\\\]|\$\$`,
    String.raw`\\(?:frac|mathrm|mathbb|mathcal|mathbf|sum|prod|alpha|beta|gamma|epsilon|theta`
      + String.raw`|lambda|sigma|left|right|begin|cdot|leq|geq|infty|sqrt)(?![a-zA-Z])`,
    String.raw`\$[^$\s][^$]{0,200}?[\\^_{}][^$]{0,200}?\$`,
  ].join("|"));
  const hits = [];
  const walker = document.createTreeWalker(document.body, NodeFilter.SHOW_TEXT, {acceptNode(n) {
    for (let e = n.parentElement; e; e = e.parentElement) {
      if (skip.has(e.tagName.toUpperCase()) || e.classList.contains("highlight")
          || e.classList.contains("math")) return NodeFilter.FILTER_REJECT;
    }
    return NodeFilter.FILTER_ACCEPT;
  }});
  for (let n = walker.nextNode(); n; n = walker.nextNode()) {
    const m = n.textContent.match(tex);
    if (m) hits.push(n.textContent.trim().slice(0, 120));
  }
  out.raw_tex = hits;
  // cell outputs
  const bad = [...document.querySelectorAll(".cell_output .stderr, .cell_output .traceback, "
    + ".cell_output .error, .output.stderr, .output.traceback")];
  out.cell_errors = bad.map(e => e.textContent.trim().slice(0, 160));
  for (const o of document.querySelectorAll(".cell_output")) {
    if (o.textContent.includes("Traceback (most recent call last)")
        && !bad.some(b => o.contains(b))) out.cell_errors.push(o.textContent.trim().slice(0, 160));
  }
  // a caption carries one number: the builder's ("Fig. 12") or the book's own label, not both
  // (a number, then straight away another: "Fig. 12 Our Fig. 3.5", "Fig. 1 Extra 2.a")
  const num = String.raw`(?:Fig\.|Figure|Table|Extra)\s+[0-9]+(?:\.[0-9a-z]+)?`;
  const twice = new RegExp(String.raw`^${num}[.:]?\s+(?:S&B\s+|Our\s+)?${num}`);
  out.double_numbered = [...document.querySelectorAll("figcaption, .caption")]
    .map(c => c.textContent.trim().replace(/\s+/g, " "))
    .filter(t => twice.test(t))
    .map(t => t.slice(0, 80));
  // layout: cut code, over-wide tables, over-tall rows, content sticking out on a phone
  const shown = e => e.getClientRects().length > 0 && getComputedStyle(e).visibility !== "hidden";
  const article = document.querySelector("article.bd-article") || document.querySelector("article")
    || document.body;
  const acs = getComputedStyle(article);
  const column = article.clientWidth - parseFloat(acs.paddingLeft) - parseFloat(acs.paddingRight);
  out.column_px = column;
  out.cut_code = [...document.querySelectorAll("pre")]
    .filter(p => !p.closest(".cell_output, .output") && shown(p)
                 && p.scrollWidth > p.clientWidth + 1)
    .map(p => {
      const long = p.textContent.split("\n").reduce((a, b) => b.length > a.length ? b : a, "");
      return `${p.scrollWidth - p.clientWidth} px over: ${long.trim().slice(0, 90)}`;
    });
  const layout = t => !t.closest("table.indextable, table.modindextable");
  out.wide_tables = [...document.querySelectorAll("table")]
    .filter(t => layout(t) && shown(t) && t.getBoundingClientRect().width > column + 1)
    .map(t => `${Math.round(t.getBoundingClientRect().width)} px > ${Math.round(column)} px: `
              + t.textContent.trim().replace(/\s+/g, " ").slice(0, 60));
  out.tall_rows = [...document.querySelectorAll("tr")]
    .filter(r => layout(r) && shown(r) && r.getBoundingClientRect().height > innerHeight / 4)
    .map(r => `${Math.round(r.getBoundingClientRect().height)} px: `
              + r.textContent.trim().replace(/\s+/g, " ").slice(0, 60));
  const viewport = document.documentElement.clientWidth;  // the layout viewport (390 on a phone)
  const clipped = e => {
    for (let a = e.parentElement; a && a !== document.body; a = a.parentElement)
      if (["auto", "scroll", "hidden", "clip"].includes(getComputedStyle(a).overflowX)) return true;
    return false;
  };
  out.sticks_out = [...document.body.querySelectorAll("*")]
    .filter(e => shown(e) && e.getBoundingClientRect().right > viewport + 1 && !clipped(e)
                 && !e.closest("script, style, noscript, .bd-sidebar-primary, .skip-link"))
    .slice(0, 20)
    .map(e => `${e.tagName.toLowerCase()}.${String(e.className).split(" ")[0]} right edge `
              + `${Math.round(e.getBoundingClientRect().right)} px`);
  out.links = [...document.querySelectorAll("a[href]")].map(a => a.href);
  out.ids = [...document.querySelectorAll("[id]")].map(e => e.id)
    .concat([...document.querySelectorAll("a[name]")].map(a => a.name));
  out.illegible = [];
  if (dark) {
    const lum = c => {
      const m = c.match(/[\d.]+/g); if (!m) return [1, 0]; const [r, g, b, a] = m.map(Number);
      return [(0.2126 * r + 0.7152 * g + 0.0722 * b) / 255, a === undefined ? 1 : a];
    };
    const bgOf = el => {
      for (let e = el; e; e = e.parentElement) {
        const [l, a] = lum(getComputedStyle(e).backgroundColor);
        if (a > 0.5) return l;
      }
      return lum(getComputedStyle(document.documentElement).backgroundColor)[0] || 1;
    };
    for (const img of document.images) {
      if (!(img.complete && img.naturalWidth > 0)) continue;
      try {
        const w = Math.min(img.naturalWidth, 400);
        const h = Math.max(1, Math.round(img.naturalHeight * w / img.naturalWidth));
        const c = document.createElement("canvas"); c.width = w; c.height = h;
        const ctx = c.getContext("2d"); ctx.drawImage(img, 0, 0, w, h);
        const d = ctx.getImageData(0, 0, w, h).data;
        let transparent = 0, darkInk = 0;
        for (let i = 0; i < d.length; i += 4) {
          if (d[i + 3] < 20) transparent++;
          else if (d[i + 3] > 200 && (0.2126 * d[i] + 0.7152 * d[i + 1] + 0.0722 * d[i + 2]) < 60)
            darkInk++;
        }
        const n = d.length / 4, bg = bgOf(img);
        if (transparent / n > 0.05 && darkInk > 0 && bg < 0.5)
          out.illegible.push({src: img.currentSrc || img.src, transparent: transparent / n,
                              background_luminance: bg});
      } catch (e) { out.illegible.push({src: img.src, error: String(e)}); }
    }
  }
  done(out);
})();
"""


@dataclasses.dataclass
class PageReport:
    """What one page showed in the browser; ``problems`` lists every failed assertion."""

    page: str
    mode: str = "light"
    console_errors: list = dataclasses.field(default_factory=list)
    images: int = 0
    broken_images: list = dataclasses.field(default_factory=list)
    math: int = 0
    untypeset_math: list = dataclasses.field(default_factory=list)
    raw_tex: list = dataclasses.field(default_factory=list)
    cell_errors: list = dataclasses.field(default_factory=list)
    links: int = 0
    broken_links: list = dataclasses.field(default_factory=list)
    illegible_dark: list = dataclasses.field(default_factory=list)
    double_numbered: list = dataclasses.field(default_factory=list)
    cut_code: list = dataclasses.field(default_factory=list)
    wide_tables: list = dataclasses.field(default_factory=list)
    tall_rows: list = dataclasses.field(default_factory=list)
    sticks_out: list = dataclasses.field(default_factory=list)
    column_px: float = 0.0
    screenshot: str = ""

    def problems(self) -> list[str]:
        out = []
        for name in (
            "console_errors",
            "broken_images",
            "untypeset_math",
            "raw_tex",
            "cell_errors",
            "broken_links",
            "illegible_dark",
            "double_numbered",
            "cut_code",
            "wide_tables",
            "tall_rows",
            "sticks_out",
        ):
            for item in getattr(self, name):
                out.append(f"{self.page} [{self.mode}] {name}: {item}")
        return out


@dataclasses.dataclass
class Report:
    """All pages; ``ok`` is true when no page has a problem."""

    pages: list[PageReport]

    @property
    def problems(self) -> list[str]:
        return [p for page in self.pages for p in page.problems()]

    @property
    def ok(self) -> bool:
        return not self.problems

    def by_page(self, page: str, mode: str = "light") -> PageReport:
        return next(p for p in self.pages if p.page == page and p.mode == mode)

    def summary(self) -> str:
        light = [p for p in self.pages if p.mode == "light"]
        dark = [p for p in self.pages if p.mode == "dark"]
        phone = [p for p in self.pages if p.mode == "phone"]
        return (
            f"{len(light)} pages ({len(dark)} also in dark mode, {len(phone)} on a phone): "
            f"{sum(p.images for p in light)} images, {sum(p.math for p in light)} math elements, "
            f"{sum(p.links for p in light)} links checked; "
            f"{len(self.problems)} problems"
        )


class _QuietHandler(http.server.SimpleHTTPRequestHandler):
    def do_GET(self) -> None:
        # Chromium asks every http page for /favicon.ico;
        # a page opened from disk makes no such request
        if self.path == "/favicon.ico" and not (Path(self.directory) / "favicon.ico").exists():
            self.send_response(204)
            self.end_headers()
            return
        super().do_GET()

    def log_message(self, *args) -> None:  # keep the report readable
        pass


def browser_available() -> str | None:
    """``None`` when Chromium and chromedriver are installed, else why not
    (for a clear skip or error)."""
    missing = [p for p in (CHROMIUM, CHROMEDRIVER) if not Path(p).exists()]
    if missing:
        return (
            f"{' and '.join(missing)} not found: install Debian's chromium and chromium-driver "
            "(apt-get install chromium chromium-driver)"
        )
    try:
        import selenium  # noqa: F401
    except ImportError:
        return "selenium is not installed: run `make venv` (it is in the dev extra)"
    return None


def _driver(profile: Path):
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    opts = webdriver.ChromeOptions()
    opts.binary_location = CHROMIUM
    for f in FLAGS:
        opts.add_argument(f)
    opts.add_argument(f"--user-data-dir={profile}")
    opts.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    drv = webdriver.Chrome(service=Service(executable_path=CHROMEDRIVER), options=opts)
    drv.set_script_timeout(60)
    drv.set_page_load_timeout(60)
    return drv


@contextlib.contextmanager
def served_browser(directory: Path, prefix: str = "bookcheck"):
    """Serve ``directory`` on 127.0.0.1 and open the check's headless Chromium (its flags, a
    throw-away profile); yield ``(driver, base_url)``. The browser, the server and the profile
    are gone afterwards, whatever happens inside. Raises ``RuntimeError`` (saying what to
    install) when Chromium or selenium is missing."""
    why = browser_available()
    if why:
        raise RuntimeError(why)
    handler = functools.partial(_QuietHandler, directory=str(directory))
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    profile = Path(tempfile.mkdtemp(prefix=f"{prefix}-profile-"))
    try:
        drv = _driver(profile)
        try:
            yield drv, f"http://127.0.0.1:{server.server_address[1]}/"
        finally:
            drv.quit()
    finally:
        server.shutdown()
        server.server_close()
        shutil.rmtree(profile, ignore_errors=True)


def _pages(root: Path) -> list[str]:
    return sorted(
        p.relative_to(root).as_posix()
        for p in root.rglob("*.html")
        if not SKIP_DIRS & set(p.relative_to(root).parts[:-1])
    )


def _static_ids(path: Path) -> set[str]:
    text = path.read_text(encoding="utf-8", errors="replace")
    return set(re.findall(r'\s(?:id|name)="([^"]+)"', text))


def _console_errors(drv) -> list[str]:
    return [e["message"] for e in drv.get_log("browser") if e.get("level") == "SEVERE"]


def _shot_name(page: str, mode: str) -> str:
    return (
        page.replace("/", "__").removesuffix(".html")
        + ("" if mode == "light" else f"-{mode}")
        + ".png"
    )


def check_site(
    root: str | Path,
    screenshots: str | Path | None = None,
    pages: list[str] | None = None,
    phone_pages: tuple[str, ...] = PHONE_PAGES,
) -> Report:
    """Load every page of the HTML tree ``root`` in headless Chromium (light, then dark mode, then
    :data:`PHONE_PAGES` at a phone's width) and check it."""
    root = Path(root).resolve()
    if not (root / "index.html").exists() and not pages:
        raise FileNotFoundError(f"{root} has no index.html: build the book first (make book)")
    pages = pages if pages is not None else _pages(root)
    shots = Path(screenshots) if screenshots else None
    if shots:
        shutil.rmtree(shots, ignore_errors=True)
        shots.mkdir(parents=True)
    reports: list[PageReport] = []
    ids: dict[str, set[str]] = {}
    links: dict[str, list[str]] = {}
    with served_browser(root) as (drv, base):
        for mode in ("light", "dark", "phone"):
            if mode == "phone":
                drv.execute_script(
                    "localStorage.setItem('mode', 'light');localStorage.setItem('theme', 'light');"
                )
                drv.execute_cdp_cmd("Emulation.setDeviceMetricsOverride", PHONE)
            if mode == "dark":
                drv.get(base + pages[0])
                drv.execute_script(
                    "localStorage.setItem('mode', 'dark'); localStorage.setItem('theme', 'dark');"
                )
                drv.get_log("browser")  # drop this bootstrap load's log
            for page in pages if mode != "phone" else [p for p in phone_pages if p in pages]:
                drv.get(base + page)
                res = drv.execute_async_script(PROBE_JS, mode == "dark")
                if mode == "dark" and not res["images"]:
                    drv.get_log("browser")
                    continue
                rep = PageReport(
                    page=page,
                    mode=mode,
                    console_errors=_console_errors(drv),
                    images=len(res["images"]),
                    broken_images=[i["src"] for i in res["images"] if not i["ok"]],
                    math=res["math_total"],
                    untypeset_math=res["math_untypeset"],
                    raw_tex=res["raw_tex"],
                    cell_errors=res["cell_errors"],
                    illegible_dark=res["illegible"],
                    double_numbered=res["double_numbered"],
                    column_px=res["column_px"],
                )
                if mode == "light":  # the layout at 1280 px (dark mode lays out the same)
                    rep.cut_code = res["cut_code"]
                    rep.wide_tables = res["wide_tables"]
                    rep.tall_rows = res["tall_rows"]
                if mode == "phone":  # only what a phone's width breaks; the rest is checked above
                    rep.sticks_out = res["sticks_out"]
                    for name in ("untypeset_math", "raw_tex", "cell_errors", "double_numbered"):
                        setattr(rep, name, [])
                if mode == "light":
                    ids[page] = set(res["ids"])
                    links[page] = res["links"]
                    rep.links = len(res["links"])
                if shots and page not in NO_SCREENSHOT:
                    if mode == "dark":
                        drv.execute_script(
                            "const i = document.querySelector('.bd-content img'); "
                            "if (i) i.scrollIntoView();"
                        )
                    rep.screenshot = str(shots / _shot_name(page, mode))
                    drv.save_screenshot(rep.screenshot)
                reports.append(rep)
    # links, once every page's ids are known
    for rep in reports:
        if rep.mode != "light":
            continue
        for href in links[rep.page]:
            if not href.startswith(base):
                continue  # external: not followed (the reader may be offline)
            url, frag = urldefrag(href)
            target = unquote(urlparse(url).path).lstrip("/") or "index.html"
            if target.endswith("/"):
                target += "index.html"
            path = root / target
            if not path.is_file():
                rep.broken_links.append(f"{href} (no file {target})")
                continue
            if frag and target.endswith(".html"):
                known = ids.get(target)
                if known is None:
                    known = ids[target] = _static_ids(path)
                if unquote(frag) not in known:
                    rep.broken_links.append(f"{href} (no id {unquote(frag)!r} on {target})")
    return Report(reports)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m thesis_rl.bookcheck", description=__doc__.split("\n\n")[0]
    )
    ap.add_argument("root", help="the built HTML, e.g. _build/html")
    ap.add_argument(
        "--screenshots", default=None, help="folder for the screenshots (emptied first)"
    )
    ap.add_argument("--json", default=None, help="also write the full report as JSON here")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    try:
        report = check_site(args.root, args.screenshots)
    except (RuntimeError, FileNotFoundError) as exc:
        print(f"bookcheck: {exc}", file=sys.stderr)
        return 2
    if args.json:
        Path(args.json).write_text(
            json.dumps([dataclasses.asdict(p) for p in report.pages], indent=1)
        )
    for p in report.problems:
        print("FAIL", p)
    print(f"bookcheck: {report.summary()} ({time.perf_counter() - t0:.0f} s)")
    if args.screenshots:
        print(f"bookcheck: screenshots in {args.screenshots}")
    return 0 if report.ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
