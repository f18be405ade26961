"""Benchmark: rollouts/s of ``label_pairs`` (its batch labeller ``labels.make_jitted_labeller``: lane-wise on the CPU,
vmap on a GPU; 3 CLIK rollouts per pair) against the plain NumPy loop implementation of the same three
rollouts (``jaxclutter.testing.numpy_reference``), same inputs; ``vmap`` of ``label_pair`` is timed beside it.

    .venv/bin/python experiments/bench_workspace.py --pairs 20000 --np-pairs 30 --repeats 5 --out results/workspace/label_throughput_cpu.json

Timing: ``jaxclutter.utils.bench``. Compile time is reported separately (``compile_time``); the
steady-state time is the median of ``--repeats`` synchronised runs (``median_time``). The NumPy loop labels the first ``--np-pairs`` of the same pairs
(it is too slow for the whole batch) and its classes must equal ours there.
"""

from __future__ import annotations

import argparse
import functools
import sys

import jax
import jax.numpy as jnp
import numpy as np

from jaxclutter import robots
from jaxclutter.workspace.dataset import sample_planar3_pairs
from jaxclutter.backends import auto_backend
from jaxclutter.workspace.labels import LabelConfig, jitted_vmap_labeller, make_jitted_labeller
from jaxclutter.testing.numpy_reference import label_pairs_np
from jaxclutter.utils.bench import compile_time, median_time, result_path, throughput, timed
from jaxclutter.utils.report import write_metrics


def bench(pairs: int, np_pairs: int, repeats: int = 3, seed: int = 0, config: LabelConfig | None = None) -> dict:
    """Times label_pairs on ``pairs`` uniform pairs and the NumPy loop on the first ``np_pairs``."""
    config = LabelConfig() if config is None else config
    q0, goal = sample_planar3_pairs(np.random.default_rng(seed), pairs)
    qd, gd = jax.device_put(jnp.asarray(q0)), jax.device_put(jnp.asarray(goal))

    def compiled_and_timed(fn):
        compiled, c_s = compile_time(fn, qd, gd)
        out = jax.block_until_ready(compiled(qd, gd))  # also the warm-up call
        t = median_time(lambda: compiled(qd, gd), repeats, 0.0, jax.block_until_ready, warmup=0)
        return c_s, t, np.asarray(out)

    # what label_pairs runs on this backend, and (for the ratio) vmap of label_pair
    compile_s, jax_s, classes = compiled_and_timed(make_jitted_labeller(config, np.float32))
    _, vmap_s, vmap_classes = compiled_and_timed(functools.partial(jitted_vmap_labeller(config), robots.planar3(jnp.float32)))
    ref, np_s = timed(label_pairs_np, q0[:np_pairs], goal[:np_pairs], config)  # seconds per call: once
    jax_rate = throughput(3 * pairs, jax_s)
    np_rate = throughput(3 * np_pairs, np_s)
    return {
        "config": {"pairs": pairs, "np_pairs": np_pairs, "repeats": repeats, "horizon": config.horizon, "seed": seed},
        "compile_s": compile_s, "jax_seconds": jax_s,
        "jax_pairs_per_s": pairs / jax_s, "jax_rollouts_per_s": jax_rate,
        "jax_clik_steps_per_s": jax_rate * (config.horizon + 1),
        "numpy_seconds": np_s, "numpy_rollouts_per_s": np_rate, "speedup": jax_rate / np_rate,
        "numpy_agrees_on_subset": bool(np.array_equal(ref, classes[:np_pairs])),
        "labeler": auto_backend("labeller"),
        "vmap_pairs_per_s": throughput(pairs, vmap_s),
        "vmap_classes_equal": bool(np.array_equal(vmap_classes, classes)),
        "class_counts": np.bincount(classes, minlength=9)[1:].tolist(),
    }


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--pairs", type=int, default=20_000)
    p.add_argument("--np-pairs", type=int, default=20)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--out", default="runs/bench_workspace", help="results JSON (a folder: <folder>/bench_workspace.json)")
    args = p.parse_args(argv)
    r = bench(args.pairs, args.np_pairs, args.repeats)
    cfg = r.pop("config")
    path = write_metrics(result_path(args.out, "bench_workspace"), {"command": " ".join(sys.argv), **r},
                         config=cfg)
    print(f"wrote {path}: label_pairs {r['jax_pairs_per_s']:.4g} pairs/s "
          f"({r['jax_rollouts_per_s']:.4g} rollouts/s, compile {r['compile_s']:.1f} s); NumPy loop "
          f"{r['numpy_rollouts_per_s']:.4g} rollouts/s; ratio {r['speedup']:.4g}x; "
          f"agree on subset: {r['numpy_agrees_on_subset']}; labeller {r['labeler']}, vmap "
          f"{r['vmap_pairs_per_s']:.4g} pairs/s, classes equal {r['vmap_classes_equal']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
