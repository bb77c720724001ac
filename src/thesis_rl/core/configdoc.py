"""Tables of a config dataclass's fields, values and their one-line docstrings.

The hyperparameter tables of the book (e.g. Table 3.2) are generated from the config classes
with :func:`field_table`, so the printed values are the ones the code runs with and each
row carries the source its docstring cites.
"""

from __future__ import annotations

import ast
import dataclasses
import inspect
import textwrap


def field_docs(cls: type) -> dict[str, str]:
    """The docstring written under each field of dataclass ``cls`` (empty where there is none)."""
    tree = ast.parse(textwrap.dedent(inspect.getsource(cls)))
    body = tree.body[0].body  # type: ignore[attr-defined]
    docs = {}
    for node, nxt in zip(body, body[1:] + [None]):
        if isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            is_doc = (
                isinstance(nxt, ast.Expr)
                and isinstance(getattr(nxt, "value", None), ast.Constant)
                and isinstance(nxt.value.value, str)
            )
            docs[node.target.id] = " ".join(nxt.value.value.split()) if is_doc else ""
    return docs


def field_table(cfg, fields: tuple[str, ...] | None = None):
    """A ``pandas.DataFrame`` of (field, value, description) for the config instance ``cfg``."""
    import pandas as pd

    if not dataclasses.is_dataclass(cfg) or isinstance(cfg, type):
        raise ValueError(f"field_table needs a dataclass instance, got {type(cfg).__name__}")
    docs = field_docs(type(cfg))
    names = fields or tuple(f.name for f in dataclasses.fields(cfg))
    unknown = [n for n in names if n not in docs]
    if unknown:
        raise ValueError(f"{type(cfg).__name__} has no field(s) {unknown}")
    return pd.DataFrame(
        {
            "field": list(names),
            "value": [getattr(cfg, n) for n in names],
            "description": [docs[n] for n in names],
        }
    ).set_index("field")
