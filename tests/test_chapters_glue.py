"""The chapters' one call that hands a table of values to the page's prose."""

from __future__ import annotations

import sys

import pytest

from thesis_rl.repro.chapters import glue_all


def test_glue_all_glues_each_value_without_showing_it(monkeypatch):
    import myst_nb

    calls = []
    monkeypatch.setattr(myst_nb, "glue", lambda *a, **k: calls.append((a, k)))
    glue_all({"x_text": "1.0 [0.5, 1.5]", "n": 3})
    assert calls == [(("x_text", "1.0 [0.5, 1.5]"), {"display": False}),
                     (("n", 3), {"display": False})]  # fmt: skip


def test_glue_all_without_myst_nb_says_what_installs_it(monkeypatch):
    monkeypatch.setitem(sys.modules, "myst_nb", None)  # as if not installed
    with pytest.raises(ImportError, match="make book"):
        glue_all({"n": 3})
