"""The chapters' budget (tools.page_budget): hidden code is counted from the cells' tags, a page
over budget is named, and a page held to a longer ceiling may shrink but not grow."""

from pathlib import Path

from tools import page_budget

BOOK = Path(__file__).resolve().parents[1] / "book"


def _page(hidden: int, shown: int) -> str:
    cell = "```{code-cell} ipython3\n:tags: [hide-input]\n" + "x = 1\n\n" * hidden + "```\n"
    return (
        "# A page\n\nProse.\n\n" + cell + "```{code-cell} ipython3\n" + "y = 2\n" * shown + "```\n"
    )


def test_hidden_lines_are_counted_from_the_tags():
    hidden, total = page_budget.count(_page(hidden=5, shown=7))
    assert hidden == 5  # the blank lines and the shown cell do not count
    assert total == len(_page(hidden=5, shown=7).split("\n"))


def test_a_page_over_budget_is_named_and_a_long_one_may_not_grow(tmp_path, monkeypatch):
    fat = tmp_path / "09_fat.md"
    fat.write_text(_page(hidden=page_budget.HIDDEN_MAX + 1, shown=1))
    (problem,) = page_budget.over_budget([fat])
    assert "09_fat.md" in problem and "hidden code lines" in problem
    long = tmp_path / "09_long.md"
    long.write_text(_page(hidden=1, shown=page_budget.FILE_MAX + 10))
    (problem,) = page_budget.over_budget([long])
    assert "lines, at most 1000" in problem
    monkeypatch.setitem(page_budget.LONG_PAGES, "09_long", 2000)
    assert page_budget.over_budget([long]) == []  # within its ceiling
    long.write_text(_page(hidden=1, shown=2001))
    assert len(page_budget.over_budget([long])) == 1  # grown past it
    assert page_budget.main([str(long), str(fat)]) == 1


def test_the_books_pages_keep_their_budget():
    pages = sorted(p for p in BOOK.glob("*.md") if "{code-cell}" in p.read_text())
    assert pages and page_budget.over_budget(pages) == []
    short = {p.stem for p in pages} - set(page_budget.LONG_PAGES)
    assert {"02b_policy_gradients", "04a_dsprites", "05a_entropy_lr"} <= short
