"""Stored run files as per-seed arrays and tables, for the pages that report on them.

A chapter that reads a grid of stored runs asks the same few questions many times: which
seeds of one variant are stored, which seeds two variants share, one column of every
seed's table as an array, one number per seed. These functions answer them, so that a
chapter's visible code is the statistic, not the indexing. They work on any
:class:`thesis_rl.core.results.Run` (``meta`` and ``table``) and know nothing of a
chapter's arms, tasks or claims.

A *group* is a mapping seed -> run of one variant, such as ``by_seed(runs, arm, env_id)``
for a grid keyed by ``(arm, env_id, seed)``, or one arm of
:func:`thesis_rl.repro.latent_runs.load_arm_runs`.
"""

from __future__ import annotations

from collections.abc import Callable, Hashable, Iterable, Mapping, Sequence
from typing import Any

import numpy as np
import pandas as pd

from thesis_rl.core.stats import Estimate, interval_kind

Column = str | Callable[[Mapping[str, np.ndarray]], np.ndarray]
"""A column name of a run's table, or a function of the table that returns one value per
row (for example the ratio of two columns)."""


def by_seed(runs: Mapping[tuple, Any], *key: Hashable) -> dict[int, Any]:
    """The runs of one variant of a grid, by seed.

    **Parameters**

    runs
        Runs keyed by tuples whose last element is the seed, such as
        ``(arm, env_id, seed)``.
    key
        One or more leading elements of the key that name the variant, such as ``arm, env_id``.

    **Returns**

    dict
        Seed -> run for every stored seed of that variant, seeds ascending; empty when
        none is stored.
    """
    n = len(key)
    found = {k[-1]: run for k, run in runs.items() if len(k) == n + 1 and tuple(k[:n]) == key}
    return {seed: found[seed] for seed in sorted(found)}


def paired_seeds(*groups: Mapping[int, Any]) -> list[int]:
    """The seeds stored in every group, ascending: the seeds a paired comparison can use.

    **Parameters**

    groups
        One or more mappings seed -> run.

    **Returns**

    list of int
        The seeds common to all groups.
    """
    if not groups:
        raise ValueError("paired_seeds needs at least one group of runs")
    common = set(groups[0])
    for group in groups[1:]:
        common &= set(group)
    return sorted(common)


def _values(run: Any, column: Column) -> np.ndarray:
    table = run.table
    if callable(column):
        return np.asarray(column(table))
    if column not in table:
        raise KeyError(
            f"{getattr(run, 'path', 'a run')} has no column {column!r}; "
            f"its table has {sorted(table)}"
        )
    return np.asarray(table[column])


def _seeds(group: Mapping[int, Any], seeds: Iterable[int] | None) -> list[int]:
    chosen = sorted(group) if seeds is None else list(seeds)
    missing = [s for s in chosen if s not in group]
    if missing:
        raise KeyError(f"seeds {missing} are not in the group (it has {sorted(group)})")
    return chosen


def seed_columns(
    group: Mapping[int, Any],
    column: Column,
    *,
    seeds: Iterable[int] | None = None,
    first: int | None = None,
) -> list[np.ndarray]:
    """One column of each seed's table, as a list of 1-D arrays (runs may differ in length).

    **Parameters**

    group
        Mapping seed -> run.
    column
        A column name, or a function of the table (see :data:`Column`).
    seeds
        The seeds to read, in this order; default: all of the group's, ascending.
    first
        Keep only the first ``first`` rows of each run (all of a shorter run's rows).

    **Returns**

    list of numpy.ndarray
        One array per seed.
    """
    if first is not None and first < 1:
        raise ValueError(f"first must be >= 1, got {first}")
    return [_values(group[s], column)[:first] for s in _seeds(group, seeds)]


def stack_column(
    group: Mapping[int, Any],
    column: Column,
    *,
    seeds: Iterable[int] | None = None,
    first: int | None = None,
) -> np.ndarray:
    """One column of each seed's table as a (seeds, rows) array, cut to the shortest run.

    **Parameters**

    group, column, seeds, first
        As for :func:`seed_columns`.

    **Returns**

    numpy.ndarray
        Shape (seeds, rows), where rows is the shortest run's length (or ``first`` if
        that is smaller); shape (0, 0) for an empty group.
    """
    cols = seed_columns(group, column, seeds=seeds, first=first)
    if not cols:
        return np.empty((0, 0))
    n = min(len(c) for c in cols)
    return np.stack([c[:n] for c in cols])


def seed_means(
    group: Mapping[int, Any],
    column: Column,
    *,
    seeds: Iterable[int] | None = None,
    first: int | None = None,
    skip_nan: bool = True,
) -> np.ndarray:
    """The mean of one column over each seed's rows: one value per seed.

    **Parameters**

    group, column, seeds, first
        As for :func:`seed_columns`.
    skip_nan
        Average over the finite rows only (``numpy.nanmean``); with False a NaN row
        makes that seed's mean NaN.

    **Returns**

    numpy.ndarray
        Shape (seeds,), in the order of ``seeds``.
    """
    mean = np.nanmean if skip_nan else np.mean
    cols = seed_columns(group, column, seeds=seeds, first=first)
    return np.array([float(mean(c)) for c in cols])


def meta_records(group: Mapping[int, Any], *path: str) -> list[Any]:
    """The records listed at one place in each seed's ``meta``, pooled over seeds.

    **Parameters**

    group
        Mapping seed -> run.
    path
        The keys that lead from ``meta`` to a list, such as
        ``"diagnostics", "calibration"``.

    **Returns**

    list
        The lists' items, seeds ascending, each seed's items in their stored order.
    """
    out: list[Any] = []
    for seed in sorted(group):
        node: Any = group[seed].meta
        for i, key in enumerate(path):
            if not isinstance(node, Mapping) or key not in node:
                where = "meta" + "".join(f"[{k!r}]" for k in path[:i])
                raise KeyError(f"seed {seed}: {where} has no {key!r}")
            node = node[key]
        out.extend(node)
    return out


def concat_tables(runs: Sequence[Any]) -> pd.DataFrame:
    """The tables of several runs as one ``pandas.DataFrame``, rows in run order.

    **Parameters**

    runs
        Runs whose tables share their columns (a column missing from one run is NaN in
        its rows).

    **Returns**

    pandas.DataFrame
        One row per row of every run, with a fresh index.
    """
    if not runs:
        raise ValueError("concat_tables needs at least one run")
    return pd.concat([r.frame() for r in runs], ignore_index=True)


def interval_text(
    e: Estimate | None,
    spec: str = ".3f",
    *,
    unit: str = "",
    show_n: bool = False,
    show_kind: bool = False,
    missing: str = "not stored yet",
) -> str:
    """An estimate as text: ``value [low, high]``, each number formatted with ``spec``.

    **Parameters**

    e
        The estimate; None gives ``missing``.
    spec
        A format specification for the three numbers, such as ``".3f"`` or ``"+.1f"``.
    unit
        Text after the value, such as ``" %"``.
    show_n
        Append the number of values, as ``(n = 5)``.
    show_kind
        Name the interval (:func:`thesis_rl.core.stats.interval_kind`), as
        ``(Student-t)`` or, with ``show_n``, ``(Student-t, n = 5)``.
    missing
        The text for a missing estimate.

    **Returns**

    str
        For example ``+1.2 % [-0.3, +2.7] (n = 5)``.
    """
    if e is None:
        return missing
    text = f"{e.value:{spec}}{unit} [{e.low:{spec}}, {e.high:{spec}}]"
    notes = [interval_kind(e)] if show_kind and interval_kind(e) else []
    notes += [f"n = {e.n}"] if show_n else []
    return text + (f" ({', '.join(notes)})" if notes else "")


def estimate_fields(name: str, e: Estimate) -> dict[str, float]:
    """An estimate's three numbers under the names a page's text refers to.

    **Parameters**

    name
        The name of the value; the interval's ends get ``name`` + ``_lo`` and ``_hi``.
    e
        The estimate.

    **Returns**

    dict
        ``{name: value, name_lo: low, name_hi: high}``, as floats.
    """
    return {name: float(e.value), f"{name}_lo": float(e.low), f"{name}_hi": float(e.high)}


def resume_note(meta: Mapping[str, Any]) -> str:
    """Whether a stored run was interrupted, in words, from its run file's ``meta``: "not
    interrupted", "resumed exactly at 3,700" (the update or step of each resume), "resumed at
    15 (not exactly)", or, for a run saved before runs recorded their resumes, "not recorded
    (trained before exact resume)"."""
    if "resumed_at" not in meta:
        return "not recorded (trained before exact resume)"
    at = list(meta.get("resumed_at") or [])
    if not at:
        return "not interrupted"
    how = "exactly" if meta.get("exact_resume", False) else "not exactly"
    return f"resumed {how} at {', '.join(f'{int(a):,}' for a in at)}"


def training_budget(cfg: Any, n_items: int, passes: str, *, beta: bool = False) -> dict:
    """A generative model's budget and configuration as one table row: its steps, minibatch,
    learning rate, β (where ``beta``) and code size, and under ``passes`` how many passes over
    the ``n_items`` it trained on that budget makes."""
    row = {
        "total_steps": cfg.total_steps,
        "minibatch_size": cfg.minibatch_size,
        "learning_rate": cfg.learning_rate,
    }
    if beta:
        row["beta"] = cfg.beta
    row["latent"] = cfg.latent_dim
    row[passes] = round(cfg.total_steps * cfg.minibatch_size / n_items, 2)
    return row


def best_readers(means: Mapping[str, Mapping[str, float]]) -> str:
    """Which representation reads each probe row best, in words: ``means`` maps a
    representation to its mean score per row (balanced accuracy or R², higher is better; NaN
    where not measured)."""
    rows = list(dict.fromkeys(r for m in means.values() for r in m))
    parts = []
    for row in rows:
        scored = {n: m.get(row, float("nan")) for n, m in means.items()}
        scored = {n: v for n, v in scored.items() if np.isfinite(v)}
        if scored:
            best = max(scored, key=scored.get)
            parts.append(f"{row}: {best} ({scored[best]:.2f})")
    return "; ".join(parts) if parts else "no probe was scored"
