"""Benchmark: joint-torque regressor and RNEA of the Jaco2, jaxclutter (jit + vmap) vs Pinocchio.

Reports compile time separately, warms up, synchronises and takes the median of several samples. The
Pinocchio competitor runs in the same process on the same inputs (a Python loop over configurations,
float64, on the URDF exported from the same DH model); Pinocchio's C++ per-call figure (published: RNEA
0.2-0.65 us, about 1 us as the target, for a 7-DoF arm on one core) is quoted, not measured.

    python experiments/bench_dynamics.py --out results/dynamics/speed_regressor_rnea_cpu.json      # CPU, with Pinocchio
    taskset -c 0 python experiments/bench_dynamics.py --tag 1core ...           # one CPU core
    python3 experiments/bench_dynamics.py --skip-pinocchio --gpu --out $OUT/bench_dynamics_gpu.json  # GPU

Timing: ``jaxclutter.utils.bench`` (``compile_time`` apart, ``jax_time`` / ``median_time``).
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
from pathlib import Path

import numpy as np

from jaxclutter.utils.bench import compile_time, jax_time, machine, median_time, result_path
from jaxclutter.utils.io import atomic_write_text
from jaxclutter.utils.report import markdown_table, write_metrics


@dataclasses.dataclass(frozen=True)
class BenchConfig:
    """Sizes. batch_regressor: the identification chapter's 5 trajectories x 60 s x 100 Hz.
    rnea_batches: RNEA sizes."""

    batch_regressor: int = 30_000
    rnea_batches: tuple[int, ...] = (30_000, 300_000)
    dtypes: tuple[str, ...] = ("float32", "float64")
    repeats: int = 7
    pin_samples: int = 3_000
    skip_pinocchio: bool = False
    chunk: int = 4096
    tag: str = "cpu"
    seed: int = 0

    @staticmethod
    def quick() -> "BenchConfig":
        return BenchConfig(batch_regressor=3_000, rnea_batches=(3_000,), repeats=3, pin_samples=300)


def run(cfg: BenchConfig, out: Path) -> dict:
    import jax

    jax.config.update("jax_enable_x64", True)
    import jax.numpy as jnp

    from jaxclutter import robots
    from jaxclutter.dynamics import mass_matrix, regressor, rnea

    robot64 = robots.jaco2(jnp.float64)
    n = robot64.n
    rng = np.random.default_rng(cfg.seed)
    big = max((cfg.batch_regressor,) + tuple(cfg.rnea_batches))
    X = rng.uniform(-2.0, 2.0, (3, big, n))
    meta = machine()
    affinity = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else None
    res: dict = {"affinity_cores": affinity, "command": " ".join(sys.argv), "jax": {}, "pinocchio": {}}

    for dt in cfg.dtypes:
        dtype = jnp.dtype(dt)
        r = robot64.astype(dtype)
        pi = jnp.asarray(r.inertial).reshape(-1)
        B = cfg.batch_regressor
        q, qd, qdd = (jnp.asarray(x[:B], dtype) for x in X)
        f_Y = jax.vmap(lambda a, b, c: regressor(r, a, b, c))
        c, t_comp = compile_time(f_Y, q, qd, qdd)
        t = jax_time(c, q, qd, qdd, repeats=cfg.repeats)
        res["jax"][f"regressor_{dt}"] = {"batch": B, "compile_s": t_comp, "time_s": t,
                                         "rows_per_s": B * n / t, "samples_per_s": B / t}
        print(f"[{cfg.tag}] regressor {dt}: {B} samples in {t * 1e3:.1f} ms ({B * n / t:.3g} rows/s), "
              f"compile {t_comp:.2f} s", flush=True)
        f_M = jax.vmap(lambda a: mass_matrix(r, pi, a))
        c, t_comp = compile_time(f_M, q)
        t = jax_time(c, q, repeats=cfg.repeats)
        res["jax"][f"mass_matrix_{dt}"] = {"batch": B, "compile_s": t_comp, "time_s": t, "per_call_us": t / B * 1e6}
        for Bn in cfg.rnea_batches:
            q, qd, qdd = (jnp.asarray(x[:Bn], dtype) for x in X)
            f_R = jax.vmap(lambda a, b, c: rnea(r, pi, a, b, c))
            c, t_comp = compile_time(f_R, q, qd, qdd)
            t = jax_time(c, q, qd, qdd, repeats=cfg.repeats)
            res["jax"][f"rnea_{dt}_{Bn}"] = {"batch": Bn, "compile_s": t_comp, "time_s": t,
                                             "calls_per_s": Bn / t, "per_call_us": t / Bn * 1e6}
            print(f"[{cfg.tag}] rnea {dt} batch {Bn}: {t / Bn * 1e6:.3f} us/config ({Bn / t:.3g} calls/s), "
                  f"compile {t_comp:.2f} s", flush=True)
            if cfg.chunk:  # CPU: vmap over cache-sized chunks, lax.map over the chunks
                f_C = lambda a, b, c: jax.lax.map(lambda t: rnea(r, pi, *t), (a, b, c), batch_size=cfg.chunk)  # noqa: E731
                c, t_comp = compile_time(f_C, q, qd, qdd)
                t = jax_time(c, q, qd, qdd, repeats=cfg.repeats)
                res["jax"][f"rnea_chunked{cfg.chunk}_{dt}_{Bn}"] = {
                    "batch": Bn, "compile_s": t_comp, "time_s": t, "calls_per_s": Bn / t, "per_call_us": t / Bn * 1e6}
                print(f"[{cfg.tag}] rnea chunked {dt} batch {Bn}: {t / Bn * 1e6:.3f} us/config", flush=True)

    if not cfg.skip_pinocchio:
        import pinocchio as pin

        from jaxclutter.urdf import to_urdf

        model = pin.buildModelFromXML(to_urdf(robot64))
        data = model.createData()
        Ns = cfg.pin_samples
        qs, qds, qdds = (np.ascontiguousarray(x[:Ns]) for x in X)
        for name, call in (("rnea", pin.rnea), ("regressor", pin.computeJointTorqueRegressor)):
            def loop(call=call):
                for i in range(Ns):
                    call(model, data, qs[i], qds[i], qdds[i])
            t = median_time(loop, repeats=3, min_sample_s=0.0)
            res["pinocchio"][name] = {"samples": Ns, "per_call_us": t / Ns * 1e6, "calls_per_s": Ns / t,
                                      "rows_per_s": Ns * n / t}
            print(f"[{cfg.tag}] pinocchio {name} python loop: {t / Ns * 1e6:.2f} us/call", flush=True)
        # same answers (sanity): jaxclutter float64 vs Pinocchio on the first samples
        pi64 = jnp.asarray(robot64.inertial).reshape(-1)
        tau_j = np.asarray(jax.jit(jax.vmap(lambda a, b, c: rnea(robot64, pi64, a, b, c)))(qs[:100], qds[:100], qdds[:100]))
        tau_p = np.stack([pin.rnea(model, data, qs[i], qds[i], qdds[i]) for i in range(100)])
        res["pinocchio"]["max_abs_diff_rnea_Nm"] = float(np.max(np.abs(tau_j - tau_p)))
    res["pinocchio"]["cpp_rnea_us_anchor"] = "0.2-0.65 (published), about 1 (target)"

    lines = [f"# bench_dynamics ({cfg.tag})", "",
             f"Device: {meta['device_kind']} ({meta['backend']}), jax {meta['versions']['jax']}, "
             f"{affinity} usable CPU cores, load {meta['loadavg']}", ""]
    rows = []
    for k, v in res["jax"].items():
        thr = (f"{v['rows_per_s']:.3g} rows/s" if "rows_per_s" in v else f"{v['per_call_us']:.3f} us/config")
        rows.append([f"jaxclutter {k}", v["batch"], f"{v['time_s'] * 1e3:.1f} ms", thr, f"{v['compile_s']:.2f} s"])
    for k, v in res["pinocchio"].items():
        if isinstance(v, dict):
            rows.append([f"pinocchio {k} (Python loop)", v["samples"], "-", f"{v['per_call_us']:.2f} us/call", "-"])
    lines.append(markdown_table(["what", "batch", "time", "throughput", "compile"], rows))
    path = write_metrics(result_path(out, f"bench_dynamics_{cfg.tag}"), res, config=cfg)
    atomic_write_text(path.with_suffix(".md"), "\n".join(lines) + "\n")
    print("\n".join(lines))
    return res


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", default="runs/bench_dynamics",
                   help="results JSON, or a folder for bench_dynamics_<tag>.json (the Markdown goes beside it)")
    p.add_argument("--quick", action="store_true")
    p.add_argument("--skip-pinocchio", action="store_true")
    p.add_argument("--gpu", action="store_true", help="GPU sizes (RNEA batches up to 4M)")
    p.add_argument("--tag", default=None)
    p.add_argument("--dtypes", default="float32,float64")
    a = p.parse_args(argv)
    cfg = BenchConfig.quick() if a.quick else BenchConfig()
    if a.gpu:
        cfg = dataclasses.replace(cfg, rnea_batches=(30_000, 1_000_000, 4_000_000), batch_regressor=30_000, chunk=0)
    cfg = dataclasses.replace(cfg, skip_pinocchio=a.skip_pinocchio, dtypes=tuple(a.dtypes.split(",")),
                              tag=a.tag or ("gpu" if a.gpu else "cpu"))
    run(cfg, Path(a.out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
