"""Side-by-side FK + Jacobian and CLIK throughput benchmark (:mod:`jaxclutter.kinematics.benchmark`).

Usage::

    .venv/bin/python experiments/bench_kinematics.py --out results/kinematics/throughput_fk_clik_cpu.json   # CPU, all rows
    .venv/bin/python experiments/bench_kinematics.py --out runs/bench --quick              # small sizes
    python3 experiments/bench_kinematics.py --gpu-only --out $OUT/bench_kinematics_gpu.json  # GPU machine

What is timed and how: the module docstring of :mod:`jaxclutter.kinematics.benchmark`, which holds the
code (``jaxclutter kinematics bench`` runs the same); this script parses the arguments and calls its
``run``.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path
from typing import Any

from jaxclutter.kinematics.benchmark import GPU, QUICK, BenchConfig, run, set_host_devices
from jaxclutter.utils.bench import timed


def parse_args(argv: list[str] | None = None) -> tuple[BenchConfig, argparse.Namespace]:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--out", default="runs/bench/bench_kinematics.json",
                   help="results JSON (a folder: <folder>/bench_kinematics.json); the Markdown goes beside it")
    p.add_argument("--quick", action="store_true", help="small sizes, few repeats (smoke run)")
    p.add_argument("--gpu-only", action="store_true",
                   help="GPU machine: jaxclutter (+ layout variants) and NumPy only, large batches")
    p.add_argument("--skip-competitors", action="store_true", help="no pytorch-kinematics / Pinocchio")
    p.add_argument("--sizes", type=lambda s: tuple(int(x) for x in s.split(",")), default=None,
                   help="comma-separated FK + Jacobian batch sizes")
    p.add_argument("--robots", type=lambda s: tuple(s.split(",")), default=None)
    p.add_argument("--repeats", type=int, default=None)
    p.add_argument("--clik-batch", type=int, default=None)
    p.add_argument("--clik-horizon", type=int, default=None)
    p.add_argument("--host-devices", type=int, default=None,
                   help="CPU: split the batch over this many XLA host devices, one per core (default: "
                        "the number of cores; 0 or 1: one device with XLA's own intra-op threads, which "
                        "ran the rolled joint scan about 1.7x slower at batch 10k on 2 cores)")
    args = p.parse_args(argv)
    kw: dict[str, Any] = {}
    if args.gpu_only:
        kw.update(GPU)
    if args.quick:
        kw.update(QUICK)
        if args.gpu_only:
            kw.update(sizes=(1, 64, 1_000, 100_000), clik_gpu_batches=(65_536,), clik_batch=65_536)
    for name in ("sizes", "robots", "repeats", "clik_batch", "clik_horizon"):
        if getattr(args, name) is not None:
            kw[name] = getattr(args, name)
    if args.skip_competitors:
        kw["competitors"] = False
    if args.host_devices is None:
        args.host_devices = 0 if args.gpu_only else (os.cpu_count() or 1)
    return BenchConfig(**kw), args


def main(argv: list[str] | None = None) -> int:
    cfg, args = parse_args(argv)
    if args.host_devices > 1:  # before JAX initialises its CPU backend
        set_host_devices(args.host_devices)
    result, secs = timed(run, cfg, args.out, args.host_devices, progress=lambda s, done=0, total=0: print(s, flush=True))
    print(f"\nwrote {result['path']} and .md in {secs:.0f} s")
    print(Path(result["path"]).with_suffix(".md").read_text())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
