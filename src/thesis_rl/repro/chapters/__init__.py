"""What each chapter of the book computes besides the thesis's methods: loading its stored runs,
building its tables and figures, assembling and recording its claims, and the numbers its prose
quotes. One module per page, named after it (``policy_gradients`` for
``book/02b_policy_gradients.md``), or a few for a long page (``confidence``,
``confidence_gates``, ``confidence_table31``, ``confidence_tables`` and ``confidence_figures``
for Chapter 3; ``dsprites`` and ``dsprites_claims`` for Chapter 4.1; ``carracing`` and its
``_probes``, ``_grid``, ``_ppo``, ``_checks``, ``_figures``, ``_claims`` and ``_record`` for
Chapter 4.2); the page keeps the code that teaches and calls these in one line each, and hands
the values its prose quotes to it with :func:`glue_all`. Nothing else in the library imports
them, except that Chapter 4.2's §4.4 reads the dSprites scores as Chapter 4.1 does
(``dsprites.metric_runs``)."""

from collections.abc import Mapping
from typing import Any


def glue_all(values: Mapping[str, Any]) -> None:
    """Glue each of ``values`` (name -> value) for the page's prose to quote, without showing it
    in the cell (``myst_nb.glue(name, value, display=False)``, one call per value)."""
    try:
        from myst_nb import glue
    except ImportError as e:  # the book's environment has it; a plain install may not
        raise ImportError(
            "glue_all needs myst-nb, which the book's environment installs (make book)"
        ) from e
    for name, value in values.items():
        glue(name, value, display=False)
