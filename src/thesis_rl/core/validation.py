"""Type checks for the config dataclasses, so a bad value is a ``ValueError`` naming its field.

Each config's ``__post_init__`` calls :func:`check_field_types` first; its range checks can then
compare numbers without a ``TypeError`` (``"0.5" > 0``) and without NaN slipping through. The
rules, read from the field annotations:

- ``int``: an integer (a ``bool`` is not one);
- ``float``: a finite real number (an integer is fine);
- ``bool``: a ``bool``; ``str``: a ``str``; ``Literal[...]``: one of the listed values;
- ``tuple[X, ...]`` / ``tuple[X, Y]``: a tuple whose items follow the rules above.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import numbers
import typing
from typing import Any, Literal


@functools.cache
def _hints(cls: type) -> dict[str, Any]:
    return typing.get_type_hints(cls)


def _problem(value: Any, tp: Any) -> str | None:
    """Why ``value`` does not fit the annotation ``tp`` (``None`` if it does, or if ``tp`` is not
    checked)."""
    origin = typing.get_origin(tp)
    if tp is bool:
        return None if isinstance(value, (bool, _np_bool())) else "a bool"
    if tp is int:
        ok = isinstance(value, numbers.Integral) and not isinstance(value, (bool, _np_bool()))
        return None if ok else "an integer"
    if tp is float:
        if not isinstance(value, numbers.Real) or isinstance(value, (bool, _np_bool())):
            return "a real number"
        return None if math.isfinite(float(value)) else "a finite number"
    if tp is str:
        return None if isinstance(value, str) else "a string"
    if origin is Literal:
        choices = typing.get_args(tp)
        return None if isinstance(value, str | int) and value in choices else f"one of {choices}"
    if origin is tuple:
        args = typing.get_args(tp)
        if not isinstance(value, tuple):
            return "a tuple"
        if len(args) == 2 and args[1] is Ellipsis:
            items = [(v, args[0]) for v in value]
        else:
            if len(value) != len(args):
                return f"a tuple of {len(args)} items"
            items = list(zip(value, args))
        for v, t in items:
            why = _problem(v, t)
            if why:
                return f"a tuple whose items are each {why}"
        return None
    return None  # other annotations (objects, unions) are left to the config's own checks


@functools.cache
def _np_bool() -> type:
    import numpy as np

    return np.bool_


def check_field_types(obj: Any) -> None:
    """Raise ``ValueError("Config.field must be ..., got ...")`` for the first field whose value
    does not fit its annotation."""
    cls = type(obj)
    hints = _hints(cls)
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        why = _problem(value, hints.get(f.name))
        if why:
            raise ValueError(f"{cls.__name__}.{f.name} must be {why}, got {value!r}")
