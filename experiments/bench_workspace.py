"""Benchmark: rollouts/s of ``label_pairs`` (its batch labeller ``labels.labeler``: lane-wise on the CPU,
vmap on a GPU; 3 CLIK rollouts per pair) against the plain NumPy loop implementation of the same three
rollouts (``numpy_reference``), same inputs; ``vmap`` of ``label_pair`` is timed beside it.

    .venv/bin/python experiments/bench_workspace.py --pairs 20000 --np-pairs 20 --out runs/bench_workspace

Compile time is reported separately (``lower(...).compile()``); the steady-state time is the median
of ``--repeats`` synchronised runs. The NumPy loop labels the first ``--np-pairs`` of the same pairs
(it is too slow for the whole batch) and its classes must equal ours there.
"""

from __future__ import annotations

import argparse
import functools
import statistics
import sys
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from jaxclutter import robots  # noqa: E402
from jaxclutter.workspace.dataset import sample_uniform  # noqa: E402
from jaxclutter.workspace.labels import LabelConfig, batched_labeler, labeler  # noqa: E402
from jaxclutter.workspace.numpy_reference import label_pairs_np  # noqa: E402
from jaxclutter.utils.io import atomic_write_json, run_metadata  # noqa: E402


def bench(pairs: int, np_pairs: int, repeats: int = 3, seed: int = 0, config: LabelConfig | None = None) -> dict:
    """Times label_pairs on ``pairs`` uniform pairs and the NumPy loop on the first ``np_pairs``."""
    config = LabelConfig() if config is None else config
    q0, goal = sample_uniform(np.random.default_rng(seed), pairs)
    qd, gd = jax.device_put(jnp.asarray(q0)), jax.device_put(jnp.asarray(goal))

    def timed(fn):
        t0 = time.perf_counter()
        compiled = jax.jit(fn).lower(qd, gd).compile()
        c_s = time.perf_counter() - t0
        out = jax.block_until_ready(compiled(qd, gd))  # warm-up
        ts = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            out = jax.block_until_ready(compiled(qd, gd))
            ts.append(time.perf_counter() - t0)
        return c_s, ts, np.asarray(out)

    # what label_pairs runs on this backend, and (for the ratio) vmap of label_pair
    compile_s, times, classes = timed(labeler(config, np.float32))
    _, vmap_times, vmap_classes = timed(functools.partial(batched_labeler(config), robots.planar3(jnp.float32)))
    jax_s = statistics.median(times)
    t0 = time.perf_counter()
    ref = label_pairs_np(q0[:np_pairs], goal[:np_pairs], config)
    np_s = time.perf_counter() - t0
    jax_rate = 3 * pairs / jax_s
    np_rate = 3 * np_pairs / np_s
    return {
        "meta": run_metadata(), "config": {"pairs": pairs, "np_pairs": np_pairs, "repeats": repeats,
                                           "horizon": config.horizon, "seed": seed},
        "compile_s": compile_s, "jax_seconds": jax_s, "jax_seconds_all": times,
        "jax_pairs_per_s": pairs / jax_s, "jax_rollouts_per_s": jax_rate,
        "jax_clik_steps_per_s": jax_rate * (config.horizon + 1),
        "numpy_seconds": np_s, "numpy_rollouts_per_s": np_rate, "speedup": jax_rate / np_rate,
        "numpy_agrees_on_subset": bool(np.array_equal(ref, classes[:np_pairs])),
        "labeler": "lanes" if jax.default_backend() == "cpu" else "vmap",
        "vmap_pairs_per_s": pairs / statistics.median(vmap_times),
        "vmap_classes_equal": bool(np.array_equal(vmap_classes, classes)),
        "class_counts": np.bincount(classes, minlength=9)[1:].tolist(),
    }


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--pairs", type=int, default=20_000)
    p.add_argument("--np-pairs", type=int, default=20)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--out", default="runs/bench_workspace")
    args = p.parse_args(argv)
    r = bench(args.pairs, args.np_pairs, args.repeats)
    atomic_write_json(Path(args.out) / "bench_workspace.json", r)
    print(f"device {r['meta']['device_kind']}: label_pairs {r['jax_pairs_per_s']:.4g} pairs/s "
          f"({r['jax_rollouts_per_s']:.4g} rollouts/s, compile {r['compile_s']:.1f} s); NumPy loop "
          f"{r['numpy_rollouts_per_s']:.4g} rollouts/s; ratio {r['speedup']:.4g}x; "
          f"agree on subset: {r['numpy_agrees_on_subset']}; labeller {r['labeler']}, vmap "
          f"{r['vmap_pairs_per_s']:.4g} pairs/s, classes equal {r['vmap_classes_equal']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
