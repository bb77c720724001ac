"""core.timing.timed: a block's wall-clock and CPU seconds, stored also when the block fails."""

import time

import pytest

from thesis_rl.core.timing import timed


def test_timed_stores_wall_and_cpu_seconds_even_when_the_block_raises():
    seconds = {}
    with timed(seconds, "sleep"):
        time.sleep(0.05)  # wall time passes, hardly any CPU time
    wall, cpu = seconds["sleep"]
    assert wall >= 0.05 and cpu < wall
    with pytest.raises(ZeroDivisionError), timed(seconds, "fails"):
        raise ZeroDivisionError
    assert set(seconds) == {"sleep", "fails"} and seconds["fails"][0] >= 0
