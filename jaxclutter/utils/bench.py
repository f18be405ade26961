"""The one benchmark timer and machine description (host-side; never traced).

Every benchmark in ``experiments/`` and every timed chapter uses these, so a figure in RESULTS.md
always means the same thing:

* :func:`median_time`: warm-up call, then the median of ``repeats`` samples; each sample runs the
  function ``k`` times back to back (``k`` doubled until one sample lasts ``min_sample_s``, so
  microsecond calls are not lost in timer noise) and synchronises the last result (``sync``, e.g.
  ``jax.block_until_ready``) before the clock stops.
* :func:`compile_time`: ``jax.jit(f).lower(*args).compile()`` timed apart from steady state.
* :func:`time_per_query`: a jitted batch function's time per query at several batch sizes (its input
  tiled to each), compile apart: batch 1 and the throughput-best batch of a Table 4.2-style row.
* :func:`timed`: one call and its wall time, for a stage that runs once (dataset, training run, a
  chapter, a first call that compiles); :func:`stopwatch` for elapsed time in progress lines.
* :func:`interleaved`: several timers sampled in turn, so a competitor and ours see the same
  machine state (thermal, other load) in each round.
* :func:`machine`: versions, CPU, devices and their kinds, written under ``"machine"`` into every
  results JSON by :func:`jaxclutter.utils.report.write_metrics`; :func:`result_path` maps a
  benchmark's ``--out`` (a ``.json`` file or a folder) to that file.

This module imports nothing else of ``jaxclutter.utils`` (the reporting layer builds on it).
"""

from __future__ import annotations

import os
import platform
import time
from pathlib import Path
from typing import Any, Callable

import numpy as np


def median_time(fn: Callable[[], Any], repeats: int = 5, min_sample_s: float = 0.02,
                sync: Callable[[Any], Any] | None = None, warmup: int = 1,
                clock: Callable[[], float] = time.perf_counter) -> float:
    """Median time of one call of ``fn`` [s] (wall time unless ``clock`` says otherwise).

    Args:
      fn: the call to time (no arguments).
      repeats: number of samples (>= 1); the median is returned.
      min_sample_s: a sample runs ``fn`` k times, k doubled until the sample lasts this long
        (at most 65,536 calls); the per-call time is the sample's time / k.
      sync: applied to the last result of a sample before the clock stops
        (``jax.block_until_ready`` for JAX); None for host code that is done when it returns.
      warmup: calls before timing (compilation, caches).
      clock: the clock read before and after each sample: wall time (default), or
        ``time.process_time`` for the CPU time of this process (on a loaded machine it leaves out the
        time spent waiting for a core, which wall time of a microsecond call is mostly made of).
    """
    if repeats < 1:
        raise ValueError(f"repeats must be >= 1, got {repeats}")
    if warmup < 0:
        raise ValueError(f"warmup must be >= 0, got {warmup}")
    sync = sync if sync is not None else (lambda x: x)
    for _ in range(warmup):
        sync(fn())
    k = 1
    while True:
        t0 = clock()
        for _ in range(k):
            out = fn()
        sync(out)
        dt = clock() - t0
        if dt >= min_sample_s or k >= 1 << 16:
            break
        k *= 2
    samples = [dt / k]
    for _ in range(repeats - 1):
        t0 = clock()
        for _ in range(k):
            out = fn()
        sync(out)
        samples.append((clock() - t0) / k)
    samples.sort()
    return samples[len(samples) // 2]


def jax_time(fn: Callable[..., Any], *args: Any, repeats: int = 5, min_sample_s: float = 0.02) -> float:
    """:func:`median_time` of ``fn(*args)`` synchronised with ``jax.block_until_ready`` [s]."""
    import jax

    return median_time(lambda: fn(*args), repeats, min_sample_s, jax.block_until_ready)


def compile_time(fn: Callable[..., Any], *args: Any, **jit_kwargs: Any) -> tuple[Callable[..., Any], float]:
    """Compiles ``jax.jit(fn, **jit_kwargs)`` for ``args``; returns (compiled, seconds to lower + compile)."""
    import jax

    t0 = time.perf_counter()
    compiled = jax.jit(fn, **jit_kwargs).lower(*args).compile()
    return compiled, time.perf_counter() - t0


def time_per_query(fn: Callable[..., Any], args: tuple, batch: dict, batches: tuple) -> dict:
    """Per-query time of jitted ``fn(*args, x)`` at each batch size, x = ``batch`` tiled to it, compile apart.

    Args:
      fn: traceable; its last argument is a dict of arrays with a leading batch axis. args: its leading
        arguments (e.g. a module's state). batch: the query rows {key: (n, ...)}, all with the same n >= 1,
        repeated and cut to each batch size. batches: batch sizes (positive ints).

    Returns:
      dict by_batch {str(b): s_per_batch, us_per_query, compile_s}, best_batch, us_per_query_best,
      us_per_query_batch1 (None when 1 is not among ``batches``).
    """
    import jax

    sizes = {k: len(v) for k, v in batch.items()}
    if not sizes or min(sizes.values()) < 1 or len(set(sizes.values())) != 1:
        raise ValueError(f"batch must be a non-empty dict of arrays with one leading size >= 1, got sizes {sizes}")
    if not batches or any(int(b) != b or b < 1 for b in batches):
        raise ValueError(f"batches must be positive integer batch sizes, got {tuple(batches)}")
    out = {}
    n0 = next(iter(sizes.values()))
    for b in batches:
        b = int(b)
        reps = -(-b // n0)
        xb = {k: jax.device_put(np.concatenate([np.asarray(v)] * reps)[:b]) for k, v in batch.items()}
        compiled, tc = compile_time(fn, *args, xb)
        t = jax_time(compiled, *args, xb, repeats=5)
        out[str(b)] = {"s_per_batch": t, "us_per_query": 1e6 * t / b, "compile_s": tc}
    best = min(out, key=lambda k: out[k]["us_per_query"])
    return {"by_batch": out, "best_batch": int(best), "us_per_query_best": out[best]["us_per_query"],
            "us_per_query_batch1": out["1"]["us_per_query"] if "1" in out else None}


def timed(fn: Callable[..., Any], *args: Any, sync: Callable[[Any], Any] | None = None,
          **kwargs: Any) -> tuple[Any, float]:
    """One call ``fn(*args, **kwargs)`` and its wall time [s], for a stage run once (a dataset, a
    training run) whose result is needed; ``sync`` (e.g. ``jax.block_until_ready``) before the clock stops."""
    t0 = time.perf_counter()
    out = fn(*args, **kwargs)
    if sync is not None:
        sync(out)
    return out, time.perf_counter() - t0


def stopwatch() -> Callable[[], float]:
    """A clock started now: the returned function gives the seconds since (progress lines of long runs)."""
    t0 = time.perf_counter()
    return lambda: time.perf_counter() - t0


def interleaved(timers: dict[str, Callable[[], float]], rounds: int) -> dict[str, float]:
    """Median over ``rounds`` of each timer's sample [s], taking the timers in turn each round."""
    if rounds < 1:
        raise ValueError(f"rounds must be >= 1, got {rounds}")
    samples: dict[str, list[float]] = {name: [] for name in timers}
    for _ in range(rounds):
        for name, timer in timers.items():
            samples[name].append(timer())
    return {name: sorted(v)[len(v) // 2] for name, v in samples.items()}


def throughput(items: int, seconds: float) -> float:
    """Items per second (configs/s, iterations/s, queries/s)."""
    if seconds <= 0:
        raise ValueError(f"seconds must be > 0, got {seconds}")
    return items / seconds


def _cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def machine() -> dict[str, Any]:
    """Versions and hardware of this process: the ``machine`` entry of every results JSON.

    Names the CPU and core count, JAX's backend and every device's kind (e.g. ``NVIDIA H100 80GB
    HBM3``), the versions of the packages the numbers depend on, the host name and the 1/5/15-minute
    load average when it was called (CPU figures on a shared machine move with it).
    """
    import jax

    from jaxclutter import __version__

    versions = {"jaxclutter": __version__, "jax": jax.__version__, "numpy": np.__version__,
                "python": platform.python_version()}
    for name in ("jaxlib", "flax", "optax", "mujoco", "cvxpy", "torch"):
        try:
            from importlib.metadata import version

            versions[name] = version(name)
        except Exception:  # noqa: BLE001 - a missing optional package is simply not listed
            continue
    devs = jax.devices()
    return {
        "versions": versions,
        "platform": platform.platform(),
        "cpu": _cpu_model(),
        "cpu_count": os.cpu_count(),
        "backend": jax.default_backend(),
        "device_kind": devs[0].device_kind,
        "devices": [d.device_kind for d in devs],
        "x64": bool(jax.config.jax_enable_x64),
        "host": platform.node(),
        "loadavg": list(os.getloadavg()) if hasattr(os, "getloadavg") else None,
    }


def result_path(out: str | os.PathLike, name: str) -> Path:
    """Where a benchmark's ``--out`` puts its JSON: ``out`` itself if it ends in ``.json``, else ``out/<name>.json``."""
    out = Path(out)
    return out if out.suffix == ".json" else out / f"{name}.json"
