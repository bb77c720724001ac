"""How long a part of a chapter took: wall-clock and CPU seconds, side by side.

CPU seconds (``time.process_time``) do not depend on what else the machine runs; wall-clock
seconds (``time.perf_counter``) do. A chapter reports both for each of its sections::

    seconds = {}
    with timed(seconds, "VAE on digits"):
        ...  # train the model
    seconds["VAE on digits"]  # (wall, CPU) seconds
"""

from __future__ import annotations

import time
from collections.abc import Iterator, MutableMapping
from contextlib import contextmanager


@contextmanager
def timed(into: MutableMapping[str, tuple[float, float]], name: str) -> Iterator[None]:
    """Time the ``with`` block and store its ``(wall, CPU)`` seconds as ``into[name]``, also
    when the block raises."""
    t0, c0 = time.perf_counter(), time.process_time()
    try:
        yield
    finally:
        into[name] = (time.perf_counter() - t0, time.process_time() - c0)
