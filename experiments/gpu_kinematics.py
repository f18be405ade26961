"""GPU run of the kinematics benchmark: batched FK + Jacobian and CLIK, Pallas kernels against ``vmap``, one process.

    PYTHONUNBUFFERED=1 python3 experiments/gpu_kinematics.py --out $OUT/gpu_kinematics.json   # one GPU
    # pytorch-kinematics on the GPU: carry its wheels (.whl_kin: pytorch-kinematics 0.10.0,
    # arm-pytorch-utilities 0.5.0, pytorch-seed 0.2.0; the device image has torch) and add --parts pk
    .venv/bin/python experiments/gpu_kinematics.py --smoke --out runs/gpu_kin_smoke          # CPU dry run

Rows (all on the same float32 inputs, uniform in [-pi, pi] for FK + J; CLIK inputs as in
``jaxclutter.kinematics.benchmark.clik_inputs``):

* FK + J: ``jax.jit(jax.vmap(position_and_jacobian))`` (the path of the main benchmark) against
  ``position_and_jacobian_batch(backend="pallas")`` in both layouts and a few launch shapes; every
  variant's outputs are compared with the vmap path first (max |difference|).
* CLIK: ``jax.jit(jax.vmap(clik_rollout))`` against ``clik_rollout_batch(backend="pallas")``, same
  outputs (q trajectory, errors, w_m, reached); agreement of the trajectories and of ``reached``.

Timings: ``jaxclutter.utils.bench`` (``jax_time``: median of several calls after a warm-up,
synchronised with ``block_until_ready``; ``compile_time`` apart). ``--smoke`` runs tiny sizes with the kernels in
interpret mode (no GPU needed) to check the script end to end.
"""

from __future__ import annotations

import argparse
import json
import sys

import jax
import jax.numpy as jnp
import numpy as np

from jaxclutter import robots
from jaxclutter.ik import CLIKConfig, clik_rollout
from jaxclutter.ik.batched import clik_rollout_batch
from jaxclutter.kinematics import position_and_jacobian
from jaxclutter.kinematics.batched import position_and_jacobian_batch
from jaxclutter.kinematics.benchmark import clik_inputs
from jaxclutter.utils.bench import compile_time, jax_time, machine, median_time, result_path, timed
from jaxclutter.utils.report import write_metrics


def _time(compiled, args, repeats):
    return jax_time(compiled, *args, repeats=repeats, min_sample_s=0.05)


def fk_rows(robot, sizes, kernels, repeats, interpret, log):
    rows = []
    rng = np.random.default_rng(0)
    for B in sizes:
        q = jnp.asarray(rng.uniform(-np.pi, np.pi, (B, robot.n)).astype(np.float32))
        qT = jnp.asarray(np.asarray(q).T.copy())
        base = jax.vmap(lambda x: position_and_jacobian(robot, x))
        variants = {"vmap": (base, q, "aos")}
        for layout, block, warps in kernels:
            f = (lambda x, layout=layout, block=block, warps=warps: position_and_jacobian_batch(
                robot, x, layout=layout, backend="pallas", block=block, num_warps=warps, interpret=interpret))
            variants[f"pallas-{layout}-b{block}-w{warps}"] = (f, q if layout == "aos" else qT, layout)
        ref = None
        for name, (f, x, layout) in variants.items():
            row = dict(robot=robot.name, batch=B, variant=name)
            try:
                c, row["compile_s"] = compile_time(f, x)
                out = [np.asarray(o) for o in c(x)]
                if layout == "soa":
                    out = [np.moveaxis(o, -1, 0) for o in out]
                if ref is None:
                    ref = out
                row["maxdiff_vs_vmap"] = max(float(np.max(np.abs(a - b))) for a, b in zip(out, ref))
                del out
                row["configs_per_s"] = B / _time(c, (x,), repeats)
                row["useful_GB_per_s"] = row["configs_per_s"] * 4 * (12 + 7 * robot.n) / 1e9
            except Exception as err:  # a variant that fails to build is reported, not fatal
                row["error"] = f"{type(err).__name__}: {str(err)[:400]}"
            rows.append(row)
            log(json.dumps(row))
    return rows


def competitor_rows(robot, sizes, repeats, interpret, log):
    """pytorch-kinematics (compiled and plain, on CUDA when available) and NumPy on the host, beside
    jaxclutter's vmap and batch-last kernel, same inputs, with ratios (the GPU row of the kinematics benchmark)."""
    import torch
    import pytorch_kinematics as pk
    from jaxclutter.kinematics import numpy_fk

    from jaxclutter.urdf import to_urdf

    dev = "cuda" if torch.cuda.is_available() else "cpu"
    chain = pk.build_serial_chain_from_urdf(to_urdf(robot).encode(), "ee_link").to(dtype=torch.float32, device=dev)
    plain = lambda th: chain.jacobian_tensor(th, ret_eef_pose=True)  # noqa: E731
    compiled = torch.compile(plain, fullgraph=True, dynamic=True)
    sync = torch.cuda.synchronize if dev == "cuda" else (lambda: None)
    rows, rng = [], np.random.default_rng(0)
    for B in sizes:
        q_np = rng.uniform(-np.pi, np.pi, (B, robot.n)).astype(np.float32)
        q, qT = jnp.asarray(q_np), jnp.asarray(q_np.T.copy())
        row = dict(robot=robot.name, batch=B, torch_device=dev)
        vm, _ = compile_time(jax.vmap(lambda x: position_and_jacobian(robot, x)), q)
        ker, _ = compile_time(lambda x: position_and_jacobian_batch(robot, x, layout="soa", backend="pallas",
                                                                    interpret=interpret), qT)
        J_ref = np.asarray(vm(q)[2])
        row["vmap"] = B / _time(vm, (q,), repeats)
        row["pallas_soa"] = B / _time(ker, (qT,), repeats)
        th = torch.from_numpy(q_np).to(dev)
        for name, fn in (("pk_compiled", compiled), ("pk_plain", plain)):
            try:
                with torch.no_grad():
                    (J_pk, _), row[f"{name}_first_call_s"] = timed(fn, th, sync=lambda _: sync())
                    row[f"{name}_maxdiff_J"] = float(np.max(np.abs(J_pk.cpu().numpy() - J_ref)))
                    del J_pk

                    def call(fn=fn):
                        out = fn(th)
                        sync()
                        return out
                    row[name] = B / median_time(call, repeats, 0.05)
            except Exception as err:  # e.g. out of memory at the largest batch
                row[f"{name}_error"] = f"{type(err).__name__}: {str(err)[:300]}"
        nb = min(B, 100_000)
        dh = numpy_fk.dh_table(robot)
        row["numpy_host_batch"] = nb
        row["numpy_host"] = nb / median_time(lambda: numpy_fk.dh_position_and_jacobian(dh, q_np[:nb], dtype=None), 3, 0.05)
        for k in ("pk_compiled", "pk_plain", "numpy_host"):
            if k in row:
                row[f"pallas_soa_over_{k}"] = row["pallas_soa"] / row[k]
                row[f"vmap_over_{k}"] = row["vmap"] / row[k]
        rows.append(row)
        log(json.dumps(row))
    return rows


def clik_rows(cases, B, horizon, kernels, repeats, interpret, log):
    rows = []
    for rname, task, secondary in cases:
        robot = getattr(robots, rname)(jnp.float32)
        cfg = CLIKConfig(horizon=horizon, task=task, secondary=secondary)
        q0, goal = (jnp.asarray(a) for a in clik_inputs(robot, task, B, 0))
        variants = {"vmap": jax.vmap(lambda a, b: clik_rollout(robot, a, b, cfg))}
        for block, warps in kernels:
            variants[f"pallas-b{block}-w{warps}"] = (
                lambda a, b, block=block, warps=warps: clik_rollout_batch(
                    robot, a, b, cfg, backend="pallas", block=block, num_warps=warps, interpret=interpret))
        ref = None
        for name, f in variants.items():
            row = dict(robot=rname, task=task, secondary=secondary, batch=B, horizon=horizon, variant=name)
            try:
                c, row["compile_s"] = compile_time(f, q0, goal)
                out = c(q0, goal)
                qs, reached = np.asarray(out.q), np.asarray(out.reached)
                row["reached_frac"] = float(reached.mean())
                row["nonfinite_frac"] = float(np.mean(~np.all(np.isfinite(qs), axis=(1, 2))))
                if ref is None:
                    ref = (qs, reached)
                else:
                    ok = np.all(np.isfinite(qs), axis=(1, 2)) & np.all(np.isfinite(ref[0]), axis=(1, 2))
                    d = np.abs(qs[ok] - ref[0][ok]).max(axis=(1, 2))
                    row["maxdiff_q_vs_vmap_median"] = float(np.median(d))
                    row["maxdiff_q_vs_vmap_p99"] = float(np.quantile(d, 0.99))
                    row["reached_agree_frac"] = float(np.mean(reached == ref[1]))
                del out, qs
                row["iterations_per_s"] = B * horizon / _time(c, (q0, goal), repeats)
            except Exception as err:
                row["error"] = f"{type(err).__name__}: {str(err)[:400]}"
            rows.append(row)
            log(json.dumps(row))
    return rows


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", default="runs/gpu_kinematics/gpu_kinematics.json",
                   help="results JSON (a folder: <folder>/gpu_kinematics.json)")
    p.add_argument("--smoke", action="store_true", help="tiny sizes, kernels in interpret mode (CPU)")
    p.add_argument("--parts", default="fk,clik", help="comma list of fk, clik, pk (pytorch-kinematics + NumPy rows)")
    p.add_argument("--clik-cases", default=None,
                   help="comma list of robot:task:secondary (default: all five), e.g. planar3:position2d:manipulability")
    p.add_argument("--fk-sizes", default=None,
                   help="comma list of FK + J batch sizes (default 1048576,4194304,16777216,33554432)")
    args = p.parse_args(argv)
    log = lambda s: print(s, flush=True)  # noqa: E731
    res = {"command": " ".join(sys.argv), "parts": args.parts, "smoke": args.smoke}
    log(json.dumps(machine()))
    if args.smoke:
        sizes, cb, ch, reps = (300,), 40, 5, 2
        fk_k = [("aos", 128, 4), ("soa", 128, 4)]
        clik_k = [(32, 1)]
    else:
        sizes, cb, ch, reps = (1_000_000, 4_194_304, 16_777_216, 33_554_432), 1_048_576, 50, 10
        fk_k = [("aos", 128, 4), ("aos", 256, 4), ("aos", 512, 4), ("soa", 256, 4), ("soa", 512, 4)]
        clik_k = [(128, 4), (64, 2)]
    if args.fk_sizes:
        sizes = tuple(int(x) for x in args.fk_sizes.split(","))
    cases = (("jaco2", "pose", "none"), ("jaco2", "pose", "manipulability"), ("jaco2", "pose", "joint_limits"),
             ("planar3", "position2d", "none"), ("planar3", "position2d", "manipulability"))
    if args.clik_cases:
        cases = tuple(tuple(c.split(":")) for c in args.clik_cases.split(","))
        if any(len(c) != 3 for c in cases):
            p.error(f"--clik-cases entries must be robot:task:secondary, got {args.clik_cases!r}")
    path = result_path(args.out, "gpu_kinematics")
    if "fk" in args.parts:
        res["fk_jacobian"] = fk_rows(robots.jaco2(jnp.float32), sizes, fk_k, reps, args.smoke, log)
        write_metrics(path, res)
    if "pk" in args.parts:
        res["competitors"] = competitor_rows(robots.jaco2(jnp.float32), (1_000, 2_000) if args.smoke else
                                             (100_000, 1_000_000, 4_194_304), reps, args.smoke, log)
        write_metrics(path, res)
    if "clik" in args.parts:
        res["clik"] = clik_rows(cases, cb, ch, clik_k, max(3, reps // 2), args.smoke, log)
        write_metrics(path, res)
    log(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
