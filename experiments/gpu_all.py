"""Every GPU figure of the project, one part per call: ``--part kernels|kinematics|feasibility|collision|workspace``.

Each part fits the device tool's ten-minute command limit and writes its JSON into ``--out`` as soon as
it finishes (``gpu_<part>.json``; the kinematics part rewrites its JSON after each row group, so a cut run
keeps what it did). At most a handful of files per part, since a device call returns at most 8.

On a GPU machine that has only JAX and PyTorch (the device image), install the missing packages from
local wheels first (downloaded here with the device README's ``pip download`` line into the git-ignored
``.whl/``; mujoco's viewer and mjx's test data removed to fit the 64 MiB carry limit)::

    python3 -m pip install -q --no-index --no-deps --no-compile --target /tmp/site .whl/*.whl && export PYTHONPATH=/tmp/site:.

then, from the repository root::

    PYTHONUNBUFFERED=1 python3 experiments/gpu_all.py --part kernels --out $OUT
    PYTHONUNBUFFERED=1 python3 experiments/gpu_all.py --part kinematics --out $OUT
    PYTHONUNBUFFERED=1 python3 experiments/gpu_all.py --part feasibility --out $OUT
    PYTHONUNBUFFERED=1 python3 experiments/gpu_all.py --part collision --models fast_pointnet --out $OUT
    PYTHONUNBUFFERED=1 python3 experiments/gpu_all.py --part workspace --out $OUT
    python experiments/gpu_all.py --part kinematics --smoke --out /tmp/gpu_smoke   # CPU dry run (interpret mode)

Parts:

* ``kernels``: ``pytest -m gpu tests/test_gpu_kernels.py`` (Pallas FK + J and CLIK kernels against the
  float64 NumPy references), its summary and the deprecation warnings it printed.
* ``kinematics``: the device copy rate measured in this process (an elementwise pass over a 4 GiB buffer,
  bytes read + written), FK + J of the Jaco2 (Pallas in both layouts, ``vmap``) as configs/s and as a
  fraction of the copy rate (bytes per configuration: q in, p, R, J out), pytorch-kinematics beside it
  (compiled and plain, same process, same inputs), and IK as a user needs it: solved problems per second
  at the tolerance 1 mm / 1e-3 rad with :mod:`jaxclutter.ik.solve` (a ``vmap``-ed while loop that stops
  with its last lane, and the compacting batched solver over the Pallas kernel), beside
  pytorch-kinematics' ``PseudoInverseIK`` with the same starts, goals and tolerances.
* ``feasibility``: trajectory collision checks of real thesis_15 plans, one batched MJX call against CPU
  MuJoCo on one core and in one process per host core (what a user would run instead).
* ``collision``: Tables 4.1-4.2 for the models named by ``--models`` (``experiments/collision_models.py``,
  same epochs for every model, no time budget), one or two models per call.
* ``workspace``: chapter 5 at full size (``experiments/gpu_workspace.py``), figures zipped.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
import zipfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))

PARTS = ("kernels", "kinematics", "feasibility", "collision", "workspace")


def _log(s: str) -> None:
    print(s, flush=True)


def _write(path: Path, payload: dict, config=None) -> Path:
    from jaxclutter.utils.report import write_metrics

    return write_metrics(path, payload, config=config)


def _child_metrics(path: Path) -> dict:
    """The metrics JSON a sub-script wrote, its own machine and config kept under ``child_*`` keys
    (this script's write sets ``machine`` and ``config``)."""
    res = json.loads(path.read_text())
    for key in ("machine", "config"):
        if key in res:
            res[f"child_{key}"] = res.pop(key)
    return res


# --------------------------------------------------------------------------------------------- kernels
def part_kernels(out: Path, args) -> dict:
    import xml.etree.ElementTree as ET

    junit = Path(args.work) / "gpu_kernels_junit.xml"
    junit.parent.mkdir(parents=True, exist_ok=True)
    cmd = [sys.executable, "-m", "pytest", "-m", "gpu", "-q", "-p", "no:cacheprovider", "-W", "default",
           f"--junitxml={junit}", "tests/test_gpu_kernels.py"]
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    text = proc.stdout + proc.stderr
    suite = ET.parse(junit).getroot()
    suite = suite if suite.tag == "testsuite" else suite.find("testsuite")
    cases = [{"name": c.get("name"), "seconds": float(c.get("time", 0)),
              "outcome": ("failed" if c.find("failure") is not None or c.find("error") is not None
                          else "skipped" if c.find("skipped") is not None else "passed")}
             for c in suite.iter("testcase")]
    warn = sorted({ln.strip() for ln in text.splitlines() if "Warning" in ln and "deprecat" in ln.lower()})
    res = {"command": " ".join(cmd[1:]), "returncode": proc.returncode, "wall_s": wall,
           "passed": sum(c["outcome"] == "passed" for c in cases),
           "failed": sum(c["outcome"] == "failed" for c in cases),
           "skipped": sum(c["outcome"] == "skipped" for c in cases),
           "cases": cases, "deprecation_warnings": warn, "output_tail": text[-4000:]}
    _log(f"kernels: {res['passed']} passed, {res['failed']} failed, {res['skipped']} skipped in {wall:.0f} s")
    return res


# ------------------------------------------------------------------------------------------ kinematics
def copy_rate(n_bytes: int, repeats: int) -> dict:
    """Bytes read + written per second by one elementwise pass over a float32 buffer (x + 1)."""
    import jax
    import jax.numpy as jnp

    from jaxclutter.utils.bench import compile_time, jax_time

    x = jnp.zeros(n_bytes // 4, jnp.float32)
    f, _ = compile_time(lambda a: a + 1.0, x)
    t = jax_time(f, x, repeats=repeats, min_sample_s=0.05)
    del x
    jax.clear_caches()
    return {"buffer_bytes": n_bytes, "seconds": t, "bytes_per_s": 2 * n_bytes / t}


def ik_rows(B: int, max_iters: int, chunk: int, interpret: bool, with_pk: bool, repeats: int) -> list[dict]:
    """Solved IK problems per second (1 mm / 1e-3 rad): vmap while loop, compacting Pallas solver, pk."""
    import jax
    import jax.numpy as jnp
    import numpy as np
    from jaxclutter.kinematics.benchmark import clik_inputs

    from jaxclutter import robots
    from jaxclutter.ik.solve import BatchSolveConfig, make_ik_solver, newton_config, solve_ik
    from jaxclutter.utils.bench import compile_time, median_time

    robot = robots.jaco2(jnp.float32)
    q0, goal = clik_inputs(robot, "pose", B, 0)
    cfg = newton_config(chunk=chunk)
    rows = []

    def record(row, reached, iters, seconds):
        if iters is not None:
            row.update(iterations_median=float(np.median(iters)), iterations_max=int(np.max(iters)))
        row.update(batch=B, reached_frac=float(np.mean(reached)), seconds=seconds,
                   solved_per_s=float(np.sum(reached)) / seconds, problems_per_s=B / seconds)
        rows.append(row)
        _log(json.dumps(row))

    vm = jax.vmap(lambda a, b: solve_ik(robot, a, b, cfg, max_iters=max_iters))
    c, cs = compile_time(vm, jnp.asarray(q0), jnp.asarray(goal))
    sol = c(jnp.asarray(q0), jnp.asarray(goal))
    t = median_time(lambda: c(jnp.asarray(q0), jnp.asarray(goal)), repeats, 0.0, sync=jax.block_until_ready)
    record({"solver": "vmap_while_loop", "compile_s": cs}, np.asarray(sol.reached), np.asarray(sol.iterations), t)

    for backend in (("pallas",) if not interpret else ("pallas", "lanes")):
        kw = {"interpret": True} if (interpret and backend == "pallas") else {}
        solver = make_ik_solver(robot, BatchSolveConfig(clik=cfg, max_iters=max_iters, backend=backend,
                                                        min_batch=min(4096, B)), **kw)
        t0 = time.perf_counter()
        sol = solver(q0, goal)  # first call: compiles every batch size of the ladder it meets
        first = time.perf_counter() - t0
        t = median_time(lambda: solver(q0, goal), repeats, 0.0)
        record({"solver": f"compacting_{backend}", "first_call_s": first, "chunk": chunk}, sol.reached,
               sol.iterations, t)

    if with_pk:
        import pytorch_kinematics as pk
        import torch

        from jaxclutter.urdf import to_urdf

        dev = "cuda" if torch.cuda.is_available() else "cpu"
        chain = pk.build_serial_chain_from_urdf(to_urdf(robot).encode(), "ee_link").to(dtype=torch.float32,
                                                                                      device=dev)
        sync = torch.cuda.synchronize if dev == "cuda" else (lambda: None)
        target = pk.Transform3d(pos=torch.as_tensor(goal[:, :3], device=dev),
                                rot=torch.as_tensor(goal[:, 3:], device=dev), device=dev)
        init = torch.as_tensor(q0[:, None, :], device=dev)
        for iters in sorted({max_iters, 50}):
            row = {"solver": "pytorch_kinematics_PseudoInverseIK", "torch_device": dev, "max_iterations": iters}
            try:
                ik = pk.PseudoInverseIK(chain, retry_configs=init[0], max_iterations=iters, pos_tolerance=1e-3,
                                        rot_tolerance=1e-3, early_stopping_any_converged=True,
                                        early_stopping_no_improvement=None, enforce_joint_limits=False)
                ik.initial_config = init  # (B, 1, n): each problem its own start, as ours (solve() takes it)

                def call():
                    s = ik.solve(target)
                    sync()
                    return s
                s = call()
                conv = s.converged_any.cpu().numpy() if hasattr(s, "converged_any") else \
                    s.converged.any(dim=1).cpu().numpy()
                t = median_time(call, max(2, repeats // 2), 0.0)
                record(row, conv, None, t)  # pk does not report per-problem iterations
            except Exception as err:  # e.g. memory at the batch size: reported, not fatal
                row["error"] = f"{type(err).__name__}: {str(err)[:300]}"
                rows.append(row)
                _log(json.dumps(row))
    return rows


def part_kinematics(out: Path, args) -> dict:
    import jax
    import jax.numpy as jnp
    from gpu_kinematics import competitor_rows, fk_rows

    from jaxclutter import robots

    path = out / "gpu_kinematics.json"
    smoke = args.smoke
    res: dict = {"smoke": smoke}
    robot = robots.jaco2(jnp.float32)
    res["copy"] = copy_rate(1 << 20 if smoke else 1 << 32, 3 if smoke else 10)
    _log(f"copy: {res['copy']['bytes_per_s'] / 1e12:.3f} TB/s")
    bytes_per_config = 4 * (robot.n + 3 + 9 + 6 * robot.n)  # q in; p, R, J out (float32)
    res["bytes_per_config"] = bytes_per_config
    res["copy_equivalent_configs_per_s"] = res["copy"]["bytes_per_s"] / bytes_per_config
    _write(path, res)
    sizes = (300,) if smoke else (4_194_304, 16_777_216, 33_554_432)
    kernels = [("soa", 128, 4)] if smoke else [("soa", 256, 4), ("soa", 512, 4), ("aos", 256, 4)]
    res["fk_jacobian"] = fk_rows(robot, sizes, kernels, 2 if smoke else 10, smoke, _log)
    for row in res["fk_jacobian"]:
        if "configs_per_s" in row:
            row["fraction_of_copy_rate"] = row["configs_per_s"] / res["copy_equivalent_configs_per_s"]
    _write(path, res)
    jax.clear_caches()
    try:
        res["competitors"] = competitor_rows(robot, (1_000,) if smoke else (1_048_576, 4_194_304),
                                             2 if smoke else 5, smoke, _log)
    except ImportError as err:
        res["competitors"] = f"not run: {err}"
    _write(path, res)
    jax.clear_caches()
    try:
        import pytorch_kinematics  # noqa: F401
        with_pk = True
    except ImportError:
        with_pk = False
    res["ik"] = ik_rows(256 if smoke else 1_048_576, 200, 4, smoke, with_pk, 2 if smoke else 5)
    _write(path, res)
    return res


# ----------------------------------------------------------------------------------------- feasibility
_CHECKER = None


def _pool_init(scene_name: str) -> None:
    """Each process builds its own CPU MuJoCo checker once (as a user's worker pool would)."""
    global _CHECKER
    import jaxclutter as jc
    from jaxclutter.planning import load_scenario
    from jaxclutter.planning.collision_check import MujocoChecker

    _CHECKER = MujocoChecker(load_scenario(scene_name), jc.robots.jaco2())


def _pool_worker(args) -> tuple[int, float]:
    """Checks this process's trajectories over and over for ``seconds``; (checks done, loop time [s])."""
    trajs, seconds = args
    done, t0 = 0, time.perf_counter()
    while True:
        for q, present in trajs:
            _CHECKER.collides(q, present, stop_early=False)
        done += len(trajs)
        if time.perf_counter() - t0 >= seconds:
            return done, time.perf_counter() - t0


def part_feasibility(out: Path, args) -> dict:
    import multiprocessing as mp

    import jaxclutter as jc
    from jaxclutter.planning import compare, load_scenario

    scene = load_scenario("thesis_5" if args.smoke else "thesis_15")
    res: dict = {"scenario": scene.name, "smoke": args.smoke}
    rows = []
    for batch in ((8,) if args.smoke else (4096, 16384, 65536)):
        r = compare.collision_throughput(scene, batch, jc.robots.jaco2(), repeats=1 if args.smoke else 3)
        rows.append(r)
        _log(json.dumps(r))
        res["mjx_vs_one_core"] = rows
        _write(out / "gpu_feasibility.json", res)
    trajs = compare.plan_trajectories(scene, 8)
    W = min(len(q) for q, _ in trajs)
    trajs = [(q[:W], m) for q, m in trajs]
    cores = os.cpu_count() or 1
    work = (trajs * (64 // len(trajs) + 1))[:64]
    seconds = 0.2 if args.smoke else 2.0  # long enough that start-up and IPC are a small part
    ctx = mp.get_context("spawn")  # no forked JAX/MuJoCo state
    with ctx.Pool(cores, initializer=_pool_init, initargs=(scene.name,)) as pool:
        pool.map(_pool_worker, [(work[:1], 0.0)] * cores, chunksize=1)  # start-up and imports apart
        t0 = time.perf_counter()
        got = pool.map(_pool_worker, [(work, seconds)] * cores, chunksize=1)
        wall = time.perf_counter() - t0
    checks = sum(n for n, _ in got)
    res["cpu_processes"] = {"processes": cores, "trajectories": checks, "waypoints": W, "wall_s": wall,
                            "max_process_s": max(t for _, t in got), "checks_per_s": checks / wall,
                            "checks_per_s_by_process_time": sum(n / t for n, t in got),
                            "configs_per_s": checks * W / wall}
    best = max(rows, key=lambda r: r["mjx_checks_per_s"])
    res["mjx_over_all_cores"] = best["mjx_checks_per_s"] / res["cpu_processes"]["checks_per_s"]
    _log(json.dumps(res["cpu_processes"]) + f" -> MJX / all cores {res['mjx_over_all_cores']:.2f}")
    return res


# ------------------------------------------------------------------------------------ collision, ch. 5
def _zip_files(zpath: Path, files) -> None:
    with zipfile.ZipFile(zpath, "w", zipfile.ZIP_DEFLATED) as zf:
        for f in files:
            zf.write(f, f.name)


def part_collision(out: Path, args) -> dict:
    work = Path(args.work) / ("collision" if not args.noise_std else f"collision_noise{args.noise_std:g}")
    cmd = [sys.executable, str(HERE / "collision_models.py"), "--out", str(work), "--models", args.models,
           "--epochs", str(args.epochs), "--workers", str(os.cpu_count() or 1), "--noise-std", str(args.noise_std)]
    if args.smoke:
        cmd.append("--smoke")
    if args.data:
        cmd += ["--data", args.data]
    t0 = time.perf_counter()
    subprocess.run(cmd, cwd=ROOT, check=True)
    res = _child_metrics(work / "collision_models.json")
    res["gpu_all_wall_s"] = time.perf_counter() - t0
    return res


def part_workspace(out: Path, args) -> dict:
    work = Path(args.work) / "workspace"
    cmd = [sys.executable, str(HERE / "gpu_workspace.py"), "--out", str(work), "--work", str(work / "scratch")]
    if args.smoke:
        cmd.append("--smoke")
    subprocess.run(cmd, cwd=ROOT, check=True)
    res = _child_metrics(work / "gpu_workspace.json")
    figs = sorted(p for p in work.iterdir() if p.suffix in (".png", ".md"))
    if figs:
        _zip_files(out / "gpu_workspace_figures.zip", figs)
    return res


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--part", required=True, choices=PARTS)
    ap.add_argument("--out", required=True, help="folder for the part's JSON (the device call's $OUT)")
    ap.add_argument("--smoke", action="store_true", help="tiny sizes, kernels in interpret mode: a CPU check")
    ap.add_argument("--models", default="fast_pointnet", help="collision part: comma-separated model names")
    ap.add_argument("--epochs", type=int, default=18, help="collision part: epochs of every model")
    ap.add_argument("--data", default=None, help="collision part: existing train/ + test_unseen/ folder")
    ap.add_argument("--noise-std", type=float, default=0.0,
                    help="collision part: camera depth-noise std at 1 m [m] (0: clean depth; datasets in their own folder)")
    ap.add_argument("--work", default="/tmp/gpu_all_work", help="scratch folder (datasets, checkpoints)")
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    from jaxclutter.utils.bench import machine

    _log(json.dumps(machine()))
    t0 = time.perf_counter()
    res = globals()[f"part_{args.part}"](out, args)
    name = f"gpu_{args.part}" + (f"_{args.models.replace(',', '_')}" if args.part == "collision" else "")
    res["part_wall_s"] = time.perf_counter() - t0
    path = _write(out / f"{name}.json", res, config=vars(args))
    _log(f"wrote {path} in {res['part_wall_s']:.0f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
