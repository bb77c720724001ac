"""Optional dependencies: import one, or say exactly which extra installs it.

The library's core needs only the pinned run-time dependencies. A few features need a
package that is an *extra* in ``pyproject.toml`` (``pip install -e ".[EXTRA]"``)::

    ray = require("ray", extra="ray", feature="thesis-rl sweep --backend ray")

raises :class:`MissingDependency` (an ``ImportError``) whose message names the package,
the feature and the command that installs the extra, instead of a bare ``ModuleNotFoundError``.
"""

from __future__ import annotations

import importlib
from types import ModuleType

EXTRAS: dict[str, str] = {
    "ray": "ray",  # thesis-rl sweep --backend ray
    "stable_baselines3": "bench",  # the peer PPO of the benchmarks
    "openTSNE": "tsne",  # t-SNE embeddings of latent codes
}
"""The extra of ``pyproject.toml`` that provides each optional module."""

PIP_NAMES: dict[str, str] = {"stable_baselines3": "stable-baselines3"}


class MissingDependency(ImportError):
    """An optional package is not installed; the message says which extra installs it."""


def require(module: str, extra: str | None = None, *, feature: str | None = None) -> ModuleType:
    """Import ``module`` or raise :class:`MissingDependency` naming the extra that installs it."""
    extra = extra or EXTRAS.get(module)
    if extra is None:
        raise ValueError(
            f"no extra is known for optional module {module!r}; known: {sorted(EXTRAS)}"
        )
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        if exc.name is not None and exc.name != module and not module.startswith(exc.name + "."):
            raise  # the package is there but one of *its* imports failed: show that error as it is
        what = f" (needed for {feature})" if feature else ""
        raise MissingDependency(
            f"the optional package {PIP_NAMES.get(module, module)!r} is not installed{what}. "
            f"Install the '{extra}' extra: "
            f'.venv/bin/pip install -c requirements.lock -e ".[{extra}]"'
        ) from exc
