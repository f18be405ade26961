"""Tests of jaxclutter.utils.bench.timed (the one-shot stage timer the chapters use)."""

import time

import pytest

from jaxclutter.utils.bench import timed

SLEEP_S = 0.05
SLACK_S = 2.0  # a loaded 2-core machine may delay the return by a lot; the lower bound is the real test


def test_timed_returns_the_result_and_the_wall_time():
    calls = []
    out, seconds = timed(lambda a, b=0: calls.append((a, b)) or (time.sleep(SLEEP_S), a + b)[1], 2, b=3)
    assert out == 5 and calls == [(2, 3)]
    assert SLEEP_S <= seconds < SLEEP_S + SLACK_S
    synced = []
    out, _ = timed(lambda: "r", sync=synced.append)
    assert out == "r" and synced == ["r"]


def test_timed_propagates_errors():
    with pytest.raises(ZeroDivisionError):
        timed(lambda: 1 / 0)
