"""The browser check (``make check``) fails on each kind of broken page, and passes a sound one.

A tiny site is written to a temporary folder: one sound page (a loaded opaque figure, typeset math,
a link with an anchor) and one page per assertion, each broken in exactly that way. One headless
Chromium session checks them all.
"""

import importlib
import io
import os
from pathlib import Path

import pytest

from tools import bookcheck

why = bookcheck.browser_available()
pytestmark = pytest.mark.skipif(why is not None, reason=f"browser check needs Chromium: {why}")

HEAD = """<!DOCTYPE html><html><head><meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<script>document.documentElement.dataset.theme = localStorage.getItem("theme") || "light";</script>
<style>html[data-theme=dark] body{background:#121212;color:#eee}</style>
{extra}</head><body>"""
MATHJAX = """<script>window.MathJax = {options: {processHtmlClass: "math"}};</script>
<script defer src="mathjax/tex-chtml.js"></script>"""


def _png(transparent: bool) -> bytes:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(2, 1.5), dpi=60)
    ax.plot([0, 1], [0, 1], color="black")
    ax.set_title("black text")
    buf = io.BytesIO()
    if transparent:
        fig.savefig(buf, format="png", transparent=True)  # figure and axes backgrounds alpha 0
    else:
        fig.savefig(buf, format="png", facecolor="white")
    plt.close(fig)
    return buf.getvalue()


def _page(body: str, extra: str = "") -> str:
    return HEAD.replace("{extra}", extra) + body + "</body></html>"


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    site = tmp_path_factory.mktemp("site")
    mj = (
        Path(importlib.import_module("sphinx-mathjax-offline").__file__).parent
        / "static"
        / "mathjax"
    )
    os.symlink(mj, site / "mathjax")
    (site / "opaque.png").write_bytes(_png(transparent=False))
    (site / "transparent.png").write_bytes(_png(transparent=True))
    pages = {
        "index.html": _page(
            '<h1 id="top">Sound page</h1><img src="opaque.png">'
            "<figure><figcaption>Fig. 3.5 · one number per caption, which may cite Table 3.2"
            "</figcaption></figure>"
            '<p>Inline <span class="math">\\(x^2 + \\frac{1}{2}\\)</span> and a price of $5.</p>'
            '<div class="math">\\[\\mathrm{lr} = \\alpha\\]</div>'
            '<p><a href="other.html#sec">a section</a> <a href="#top">top</a> '
            '<a href="https://example.org/x">external</a></p>'
            '<div class="cell_output"><div class="output stream"><pre>ok</pre></div></div>',
            MATHJAX,
        ),
        "other.html": _page('<h2 id="sec">Section</h2>'),
        "console.html": _page("<p>fine text</p><script>undefinedFunction();</script>"),
        "image.html": _page('<img src="missing.png">'),
        "math.html": _page('<p><span class="math">\\(x^2\\)</span></p>'),  # no MathJax loaded
        "rawtex.html": _page("<p>The rate $\\alpha_t$ is \\[ x \\]</p>"),
        "link.html": _page(
            '<a href="nowhere.html">a</a> <a href="other.html#gone">b</a> <a href="#missing">c</a>'
        ),
        "traceback.html": _page(
            '<div class="cell_output"><div class="output traceback highlight-ipythontb">'
            "<pre>Traceback (most recent call last):\nValueError</pre></div></div>"
        ),
        "stderr.html": _page(
            '<div class="cell_output"><div class="output stderr"><pre>warning: x</pre></div></div>'
        ),
        "dark.html": _page('<img src="transparent.png">'),
        "caption.html": _page(
            '<figure><img src="opaque.png"><figcaption><span class="caption-number">Fig. 12 '
            "</span>Fig. 3.5 · the thesis's figure, numbered twice</figcaption></figure>"
        ),
        "code.html": _page(
            '<article style="width:300px"><div class="highlight"><pre style="overflow-x:auto">'
            + "x = 1  # "
            + "a long comment " * 12
            + "</pre></div><div class='cell_output'><pre style='overflow-x:auto'>"
            + "an output may scroll " * 12
            + "</pre></div></article>"
        ),
        "table.html": _page(
            '<article style="width:300px"><div style="overflow-x:auto"><table><tr>'
            + "<td>a&nbsp;wide&nbsp;cell</td>" * 12
            + "</tr></table></div></article>"
        ),
        "tall.html": _page(
            '<article style="width:600px"><table><tr><td>'
            + "tall<br>" * 40
            + "</td></tr></table></article>"
        ),
        "phone.html": _page(
            '<article><p style="width:700px">a fixed 700 px paragraph</p>'
            '<div style="overflow-x:auto"><p style="width:900px">in its own scroll box</p></div>'
            "</article>"
        ),
    }
    for name, html in pages.items():
        (site / name).write_text(html)
    return bookcheck.check_site(
        site, screenshots=site / "shots", phone_pages=("index.html", "phone.html")
    )


def test_sound_page_passes(report):
    for mode in ("light", "dark"):
        page = report.by_page("index.html", mode)
        assert page.problems() == []
    light = report.by_page("index.html")
    assert light.images == 1 and light.math == 2 and light.links == 3
    assert Path(light.screenshot).stat().st_size > 1000


@pytest.mark.parametrize(
    "page, field, expect",
    [
        ("console.html", "console_errors", "undefinedFunction"),
        ("image.html", "broken_images", "missing.png"),
        ("math.html", "untypeset_math", "x^2"),
        ("rawtex.html", "raw_tex", "alpha"),
        ("traceback.html", "cell_errors", "Traceback"),
        ("stderr.html", "cell_errors", "warning"),
        ("caption.html", "double_numbered", "Fig. 12"),
        ("code.html", "cut_code", "a long comment"),
        ("table.html", "wide_tables", "a wide cell"),
        ("tall.html", "tall_rows", "tall"),
    ],
)
def test_each_assertion_fails_on_a_broken_page(report, page, field, expect):
    found = getattr(report.by_page(page), field)
    assert any(expect in str(item) for item in found), found


def test_layout_checks_spare_outputs_scroll_boxes_and_the_desktop(report):
    assert len(report.by_page("code.html").cut_code) == 1  # the code, not the output below it
    assert not report.by_page("tall.html").wide_tables  # a tall row in a table that fits
    assert not report.by_page("phone.html").problems()  # 700 px fit the desktop window
    phone = report.by_page("phone.html", "phone")
    assert len(phone.sticks_out) == 1 and phone.sticks_out[0].startswith("p.")
    assert not report.by_page("index.html", "phone").problems()
    assert Path(phone.screenshot).name == "phone-phone.png"


def test_broken_links_and_anchors_fail(report):
    broken = " ".join(report.by_page("link.html").broken_links)
    assert "nowhere.html" in broken and "'gone'" in broken and "'missing'" in broken


def test_transparent_figure_with_black_text_fails_in_dark_mode(report):
    assert report.by_page("dark.html", "dark").illegible_dark
    assert not report.by_page("dark.html", "light").problems()  # fine in light mode
    assert not report.by_page("index.html", "dark").illegible_dark  # an opaque figure is fine


def test_report_is_not_ok_and_main_exits_nonzero(report, tmp_path):
    assert not report.ok and len(report.problems) >= 12
    assert bookcheck.main([str(tmp_path)]) == 2  # no index.html: a clear error, not a pass


def test_served_browser_leaves_no_server_or_profile_behind_after_an_error(tmp_path):
    import tempfile
    import urllib.request

    site = tmp_path / "site"
    site.mkdir()
    (site / "index.html").write_text('<!DOCTYPE html><html><body><p id="x">hi</p></body></html>')
    prefix = f"served-{tmp_path.name}"
    with pytest.raises(ValueError, match="inside"):
        with bookcheck.served_browser(site, prefix=prefix) as (drv, base):
            drv.get(base + "index.html")
            assert drv.find_element("id", "x").text == "hi"
            assert list(Path(tempfile.gettempdir()).glob(f"{prefix}-profile-*"))
            raise ValueError("an error inside the session")
    with pytest.raises(OSError):  # the loopback server is shut down
        urllib.request.urlopen(base + "index.html", timeout=2)
    assert not list(Path(tempfile.gettempdir()).glob(f"{prefix}-profile-*"))
