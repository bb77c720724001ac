"""Sphinx extension for this book's build: a library-aware execution cache, an execution status table,
the claims export, and one fix for a duplicated script.

- **Library-aware cache.** myst-nb's cache keys a notebook on its own cells only, so a change under
  ``src/`` or ``data/`` would silently reuse stale outputs. At ``config-inited`` we hash ``src/``,
  ``data/``, the dependency spec and ``THESIS_RL_SCALE`` into a *library key*, and point the
  jupyter-cache (``nb_execution_cache_path``) and the claim records (``THESIS_RL_CLAIMS_DIR``) at
  folders named by it. The key is also a config value that rebuilds the Sphinx environment, so a
  new key re-reads (and so re-executes) every chapter; an unchanged book reuses everything.
- **Pages that read other pages' results** (the scorecard) are listed in ``thesis_book_always_reread``:
  Sphinx re-reads them on every build, and they carry ``mystnb: execution_mode: force``.
- **Execution status.** The ``thesis-exec-status`` directive renders, per executed page, its title,
  scale, how it was executed (run or cache), run time and ok/failed, from myst-nb's execution data.
- **Claims export.** ``THESIS_RL_CLAIMS_EXPORT_DIR`` is a folder in ``html_extra_path``: the scorecard
  writes ``claims.json``/``claims.csv`` there and they land at the root of the HTML.
- **sphinx-thebe** registers its inline ``const THEBE_JS_URL = ...`` script after the HTML builder
  exists, so the builder lists it twice (its own copy and the registry's) and every page throws
  "Identifier 'THEBE_JS_URL' has already been declared". We register the same script once, before
  the builder is created.
"""

from __future__ import annotations

import hashlib
import os
import posixpath
import shutil
from pathlib import Path

from docutils import nodes
from sphinx.addnodes import pending_xref
from sphinx.application import Sphinx
from sphinx.transforms.post_transforms import SphinxPostTransform
from sphinx.util.docutils import SphinxDirective

KEY_LEN = 16
HASHED = ("src", "data")  # folders whose contents the chapters' outputs depend on
SPEC = ("pyproject.toml", "requirements.lock")
SKIP_PARTS = {"__pycache__", ".ipynb_checkpoints"}
SKIP_SUFFIXES = (".pyc", ".egg-info")
KEEP_KEYS = 3  # cache folders kept per kind (e.g. smoke and book scale, and one older library)


def library_key(root: Path, scale: str) -> str:
    """Hash of every file under ``src/`` and ``data/`` (path and bytes), the dependency spec and the scale."""
    h = hashlib.sha256(f"scale={scale}\n".encode())
    files = [root / s for s in SPEC if (root / s).is_file()]
    for d in HASHED:
        files += sorted(p for p in (root / d).rglob("*")
                        if p.is_file() and not SKIP_PARTS & set(p.parts) and not p.name.endswith(SKIP_SUFFIXES)
                        and not any(part.endswith(".egg-info") for part in p.parts))
    for p in files:
        h.update(p.relative_to(root).as_posix().encode() + b"\0")
        h.update(hashlib.sha256(p.read_bytes()).digest())
    return h.hexdigest()[:KEY_LEN]


def _prune(folder: Path, key: str) -> None:
    """Keep the current key's folder and the most recently used others, up to KEEP_KEYS in all."""
    if not folder.is_dir():
        return
    (folder / key).mkdir(parents=True, exist_ok=True)
    (folder / key).touch()  # mark as used now
    others = sorted((p for p in folder.iterdir() if p.is_dir() and p.name != key), key=lambda p: p.stat().st_mtime)
    for old in others[: max(0, len(others) - (KEEP_KEYS - 1))]:
        shutil.rmtree(old, ignore_errors=True)


def _config_inited(app: Sphinx, config) -> None:
    root = Path(app.srcdir)
    build = Path(app.outdir).parent  # _build
    scale = os.environ.get("THESIS_RL_SCALE") or "book"
    key = library_key(root, scale)
    config.thesis_book_library_key = key
    config.nb_execution_cache_path = str(build / ".jupyter_cache" / key)
    os.environ.setdefault("THESIS_RL_CLAIMS_DIR", str(build / "claims" / key))
    export = build / "claims_export" / key
    export.mkdir(parents=True, exist_ok=True)
    os.environ["THESIS_RL_CLAIMS_EXPORT_DIR"] = str(export)
    config.html_extra_path = [p for p in config.html_extra_path if "claims_export" not in str(p)] + [str(export)]
    static = str(Path(__file__).parent / "static")  # the book's stylesheet (static/thesis_book.css)
    config.html_static_path = [p for p in config.html_static_path if str(p) != static] + [static]
    for kind in (".jupyter_cache", "claims", "claims_export"):
        if kind != "claims" or os.environ["THESIS_RL_CLAIMS_DIR"] == str(build / "claims" / key):
            _prune(build / kind, key)
    # sphinx-thebe's config script, registered once (see module docstring)
    import sphinx_thebe

    sphinx_thebe.init_thebe_default_config(app, None, None)
    sphinx_thebe.init_thebe_core(app, None, None)


def _read_last(app: Sphinx, env, docnames: list[str]) -> None:
    """Pages that read what other pages recorded (``thesis_book_always_reread``) are read, and so
    executed, after every other page."""
    last = [d for d in app.config.thesis_book_always_reread if d in docnames]
    for d in last:
        docnames.remove(d)
    docnames.extend(last)


def _page_being_read(app: Sphinx, docname: str, source: list[str]) -> None:
    """The page about to be executed, for its claim records (``thesis_rl.repro.claims``'s
    ``PAGE_ENV_VAR``): the kernel that executes it inherits this environment."""
    os.environ["THESIS_RL_PAGE"] = docname


def _claims_fingerprint() -> tuple:
    d = Path(os.environ.get("THESIS_RL_CLAIMS_DIR", ""))
    return tuple(sorted((p.name, p.stat().st_mtime_ns) for p in d.glob("*.json"))) if d.is_dir() else ()


def _always_reread(app: Sphinx, env, added, changed, removed) -> list[str]:
    """The pages that read other pages' records, whenever anything was re-read or a record changed."""
    if not (added or changed or removed) and getattr(env, "thesis_book_claims", None) == _claims_fingerprint():
        return []  # an unchanged book: nothing to redo
    return [d for d in app.config.thesis_book_always_reread if d in env.found_docs and d not in changed | added]


def _env_updated(app: Sphinx, env) -> list[str]:
    env.thesis_book_claims = _claims_fingerprint()  # the records the pages read in this build
    return []


# ----------------------------------------------------------------------------- execution status table
class ExecStatusNode(nodes.General, nodes.Element):
    """Placeholder, replaced by the table once every page has been read."""


class ExecStatus(SphinxDirective):
    """``{thesis-exec-status}``: per executed page, its scale, method, run time and ok/failed."""

    def run(self):
        from myst_nb.ext.execution_tables import METADATA_KEY
        from myst_nb.sphinx_ import NbMetadataCollector

        # marks the page for myst-nb, which re-writes it whenever some page was re-executed
        NbMetadataCollector.set_doc_data(self.env, self.env.docname, METADATA_KEY, True)
        return [ExecStatusNode()]


class ExecStatusTransform(SphinxPostTransform):
    default_priority = 8  # before the reference resolvers

    def run(self, **kwargs) -> None:
        from myst_nb.sphinx_ import NbMetadataCollector

        data = NbMetadataCollector.get_doc_data(self.env)
        for node in list(self.document.findall(ExecStatusNode)):
            node.replace_self(_status_table(self.env, self.env.docname, data))  # table + summary line


def _entry(*children) -> nodes.entry:
    p = nodes.paragraph()
    p.extend(children)
    return nodes.entry("", p)


def _status_table(env, parent: str, data) -> list[nodes.Node]:
    scale = os.environ.get("THESIS_RL_SCALE") or "book"
    heads = ["Page", "Scale", "Method", "Run time (s)", "Status"]
    table = nodes.table(classes=["colwidths-auto", "thesis-exec-status"])
    tgroup = nodes.tgroup(cols=len(heads))
    table += tgroup
    for _ in heads:
        tgroup += nodes.colspec(colwidth=1)
    thead, tbody = nodes.thead(), nodes.tbody()
    tgroup += thead
    tgroup += tbody
    row = nodes.row()
    thead += row
    for h in heads:
        row += _entry(nodes.Text(h))
    n_ok = n_failed = 0
    total = 0.0
    for docname in sorted(data):
        ex = data[docname].get("exec_data")
        if not ex:
            continue
        ref = pending_xref(refdoc=parent, reftarget=posixpath.relpath(docname, posixpath.dirname(parent)),
                           reftype="doc", refdomain="std", refexplicit=True, refwarn=True, classes=["xref", "doc"])
        title = env.titles.get(docname)
        ref += nodes.inline(text=title.astext() if title is not None else docname)
        ok = ex.get("succeeded") is True
        n_ok, n_failed = n_ok + ok, n_failed + (not ok)
        rt = ex.get("runtime")
        total += rt or 0.0
        status = nodes.Text("ok") if ok else nodes.abbreviation(text="failed", explanation=ex.get("error") or "")
        row = nodes.row()
        tbody += row
        for cell in (ref, nodes.Text(scale), nodes.Text(str(ex.get("method", ""))),
                     nodes.Text("-" if rt is None else f"{rt:.1f}"), status):
            row += _entry(cell)
    summary = nodes.paragraph(text=f"{n_ok} ok, {n_failed} failed; {total:.0f} s of execution in all "
                                   f"(the time of a cached page is that of the run that filled the cache).")
    return [table, summary]


def _keep_numfig(app: Sphinx, config) -> None:
    given = {**getattr(config, "_raw_config", {}), **getattr(config, "_overrides", {})}
    if "numfig" in given and getattr(app, "_buildername", "html") != "latex":
        config.numfig = str(given["numfig"]).lower() not in ("false", "0", "")


def setup(app: Sphinx) -> dict:
    app.add_config_value("thesis_book_library_key", "", "env")
    app.add_config_value("thesis_book_always_reread", [], "env")
    # sphinx-thebe's own env-before-read-docs registration is the one that duplicates (module docstring)
    import sphinx_thebe

    for listener in list(app.events.listeners.get("env-before-read-docs", [])):
        if getattr(listener, "handler", None) is sphinx_thebe.init_thebe_core:
            app.disconnect(listener.id)
    app.connect("config-inited", _config_inited, priority=400)  # before html_extra_path is validated (800)
    # sphinx-jupyterbook-latex turns numfig on for every builder at config-inited; the HTML book
    # numbers its captions itself (the thesis's "Fig. 3.5 ·", or "Extra 3.a ·"), so the config's
    # numfig wins, set after that extension's handler (priority 500)
    app.connect("config-inited", _keep_numfig, priority=900)
    app.connect("env-get-outdated", _always_reread)
    app.connect("env-before-read-docs", _read_last)
    app.connect("source-read", _page_being_read)
    app.connect("env-updated", _env_updated)
    app.add_css_file("thesis_book.css")
    app.add_node(ExecStatusNode)
    app.add_directive("thesis-exec-status", ExecStatus)
    app.add_post_transform(ExecStatusTransform)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
