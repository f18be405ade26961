"""The one benchmark timer and machine description (``jaxclutter.utils.bench``), on functions whose
cost is known (sleeps), plus the results-path helper."""

import time
from pathlib import Path

import jax.numpy as jnp
import numpy as np
import pytest

from jaxclutter.utils import bench

SLEEP_S = 0.002
# time.sleep never undershoots; it overshoots by scheduler latency, which on a 2-core machine shared with
# other jobs reached 20 ms, so the upper bound only catches a timer that is off by orders of magnitude.
SLEEP_LO, SLEEP_HI = 0.75 * SLEEP_S, 0.2


def test_median_time_batches_short_calls_to_reach_min_sample():
    calls = []

    def sleeper():
        calls.append(1)
        time.sleep(SLEEP_S)

    t = bench.median_time(sleeper, repeats=3, min_sample_s=2 * SLEEP_S)
    assert SLEEP_LO < t < SLEEP_HI
    assert len(calls) >= 1 + 3 * 2  # warm-up, then k >= 2 calls per sample to reach 4 ms
    calls.clear()
    bench.median_time(sleeper, repeats=2, min_sample_s=0.0, warmup=0)
    assert len(calls) == 2  # no warm-up, one call per sample


def test_median_time_syncs_the_last_result():
    synced = []
    bench.median_time(lambda: 7, repeats=2, min_sample_s=0.0, sync=synced.append)
    assert synced and set(synced) == {7}


def test_median_time_cpu_clock_leaves_out_sleeping():
    # time.sleep uses no CPU: the process clock sees (almost) none of it, the wall clock all of it
    wall = bench.median_time(lambda: time.sleep(SLEEP_S), repeats=3, min_sample_s=0.0, warmup=0)
    cpu = bench.median_time(lambda: time.sleep(SLEEP_S), repeats=3, min_sample_s=0.0, warmup=0,
                            clock=time.process_time)
    assert wall > SLEEP_LO and cpu < 0.5 * SLEEP_LO


@pytest.mark.parametrize("kwargs,match", [({"repeats": 0}, "repeats"), ({"warmup": -1}, "warmup")])
def test_median_time_rejects_bad_counts(kwargs, match):
    with pytest.raises(ValueError, match=match):
        bench.median_time(lambda: None, **kwargs)


def test_interleaved_takes_timers_in_turn_and_returns_medians():
    order = []
    vals = iter([3.0, 1.0, 2.0])
    res = bench.interleaved({"a": lambda: order.append("a") or next(vals), "b": lambda: order.append("b") or 5.0}, 3)
    assert order == ["a", "b"] * 3 and res == {"a": 2.0, "b": 5.0}
    with pytest.raises(ValueError, match="rounds"):
        bench.interleaved({}, 0)


def test_throughput_stopwatch_and_compile_time():
    assert bench.throughput(10, 2.0) == 5.0
    with pytest.raises(ValueError, match="seconds"):
        bench.throughput(10, 0.0)
    elapsed = bench.stopwatch()
    time.sleep(SLEEP_S)
    first = elapsed()
    assert SLEEP_LO < first < SLEEP_HI and elapsed() >= first  # (timed: tests/test_bench_timed.py)
    compiled, c_s = bench.compile_time(lambda x: x * 2, jnp.arange(3.0))
    assert c_s > 0 and compiled(jnp.arange(3.0)).tolist() == [0.0, 2.0, 4.0]
    assert bench.jax_time(compiled, jnp.arange(3.0), repeats=2, min_sample_s=0.0) > 0


def test_result_path_maps_a_folder_or_a_json_file():
    assert bench.result_path("x/y.json", "name") == Path("x/y.json")
    assert bench.result_path("folder", "name") == Path("folder") / "name.json"


def test_bench_imports_nothing_of_utils_so_there_is_no_circle():
    import ast

    tree = ast.parse(Path(bench.__file__).read_text())
    imported = []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            imported.append(node.module or "")
        elif isinstance(node, ast.Import):
            imported += [a.name for a in node.names]
    assert "jax" in imported  # the walk sees function-level imports too
    assert not [m for m in imported if m.startswith("jaxclutter.utils")], imported


def test_time_per_query_tiles_the_rows_to_each_batch_and_picks_the_best():
    seen = []

    def fn(scale, x):  # traced once per batch size: records the tiled shape
        seen.append(x["a"].shape)
        return (x["a"] * scale).sum(axis=1) + x["b"]

    rows = {"a": np.arange(6.0, dtype=np.float32).reshape(3, 2), "b": np.ones(3, np.float32)}
    t = bench.time_per_query(fn, (jnp.float32(2.0),), rows, (1, 5, 8))
    assert seen == [(1, 2), (5, 2), (8, 2)]  # 3 rows cut to 1, tiled to 5 and 8
    assert set(t["by_batch"]) == {"1", "5", "8"}
    for b, r in t["by_batch"].items():
        assert r["us_per_query"] == pytest.approx(1e6 * r["s_per_batch"] / int(b))
        assert r["compile_s"] > 0 and r["s_per_batch"] > 0
    best = min(t["by_batch"], key=lambda k: t["by_batch"][k]["us_per_query"])
    assert t["best_batch"] == int(best) and t["us_per_query_best"] == t["by_batch"][best]["us_per_query"]
    assert t["us_per_query_batch1"] == t["by_batch"]["1"]["us_per_query"]
    assert bench.time_per_query(fn, (jnp.float32(2.0),), rows, (4,))["us_per_query_batch1"] is None


def test_time_per_query_rejects_bad_batches():
    rows = {"a": np.zeros((3, 2), np.float32)}
    with pytest.raises(ValueError, match="batches must be positive integer"):
        bench.time_per_query(lambda x: x["a"], (), rows, ())
    with pytest.raises(ValueError, match="batches must be positive integer"):
        bench.time_per_query(lambda x: x["a"], (), rows, (0, 4))
    with pytest.raises(ValueError, match="one leading size"):
        bench.time_per_query(lambda x: x["a"], (), {"a": rows["a"], "b": np.zeros(2)}, (1,))
