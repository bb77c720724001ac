"""Scale profiles: one switch, ``THESIS_RL_SCALE``, sizes every experiment.

- ``smoke``: seconds per chapter; what ``make test`` runs.
- ``book``: what the built book shows (default).
- ``paper``: the thesis's own budgets (hours).

Config dataclass defaults are the thesis's values, i.e. the ``paper`` profile.
Each experiment's smaller budgets are a :class:`Budgets` mapping in one place, the
settings of :mod:`thesis_rl.repro.experiments`, applied with :func:`scaled`::

    budgets = Budgets(smoke=dict(runs=2), book=dict(runs=10), paper={})
    cfg = scaled(DynaMazeExperiment(), budgets)   # reads THESIS_RL_SCALE
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Mapping
from typing import Any, TypeVar

SCALES: tuple[str, ...] = ("smoke", "book", "paper")
ENV_VAR = "THESIS_RL_SCALE"
DEFAULT_SCALE = "book"

T = TypeVar("T")


def check_scale(scale: str) -> str:
    """``scale`` if it is a known profile, else ``ValueError`` naming the valid ones."""
    if scale not in SCALES:
        raise ValueError(
            f"unknown scale {scale!r}; valid scales are {', '.join(SCALES)} "
            f"(set {ENV_VAR}=smoke|book|paper)"
        )
    return scale


def get_scale(scale: str | None = None) -> str:
    """The active scale: ``scale`` if given, else ``$THESIS_RL_SCALE``, else ``book``."""
    if scale is None:
        scale = os.environ.get(ENV_VAR, "").strip() or DEFAULT_SCALE
    return check_scale(scale)


@dataclasses.dataclass(frozen=True)
class Budgets:
    """Per-scale overrides of a config's fields; ``paper`` normally empty (= thesis defaults)."""

    smoke: Mapping[str, Any]
    book: Mapping[str, Any]
    paper: Mapping[str, Any] = dataclasses.field(default_factory=dict)

    def for_scale(self, scale: str | None = None) -> Mapping[str, Any]:
        return getattr(self, get_scale(scale))


def scaled(cfg: T, budgets: Budgets, scale: str | None = None) -> T:
    """``cfg`` with the budget fields of the active (or given) scale replaced.

    A dotted name reaches into a composed config: ``"ppo.total_steps"`` replaces the field
    ``total_steps`` of ``cfg.ppo``. Raises ``ValueError`` if a budget names a field the config
    does not have, so a typo in a profile cannot silently leave a default in place.
    """
    return replace_fields(cfg, budgets.for_scale(scale))


def replace_fields(cfg: T, overrides: Mapping[str, Any]) -> T:
    """``dataclasses.replace`` that also takes dotted names for fields of nested configs."""
    flat: dict[str, Any] = {}
    nested: dict[str, dict[str, Any]] = {}
    for key, value in overrides.items():
        head, dot, rest = key.partition(".")
        if dot:
            nested.setdefault(head, {})[rest] = value
        else:
            flat[key] = value
    fields = {f.name for f in dataclasses.fields(cfg)}  # type: ignore[arg-type]
    unknown = sorted((set(flat) | set(nested)) - fields)
    if unknown:
        raise ValueError(
            f"budget for {type(cfg).__name__} names unknown field(s) {unknown}; "
            f"known fields: {sorted(fields)}"
        )
    for head, sub in nested.items():
        flat[head] = replace_fields(getattr(cfg, head), sub)
    return dataclasses.replace(cfg, **flat)  # type: ignore[type-var]
