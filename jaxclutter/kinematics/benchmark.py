"""Side-by-side FK + Jacobian and CLIK throughput benchmark: jaxclutter against pytorch-kinematics,
Pinocchio and NumPy, in one process on the same inputs.

Entry points: :func:`run` (``jaxclutter kinematics bench`` and ``experiments/bench_kinematics.py``
call it) with a :class:`BenchConfig` (``BenchConfig.quick()``: a smoke run; :data:`GPU`: the
settings of a GPU machine).

What is timed, in one process on the same inputs (float32 joint angles, uniform in [-pi, pi]):

* FK + Jacobian per configuration: the end-effector position p (3), rotation R (3, 3) and the
  geometric Jacobian J (6, n), i.e. 12 + 6 n floats written and n floats read (244 bytes for the
  7-DoF Jaco2 in float32).
  - ``jaxclutter``: ``jax.jit(jax.vmap(position_and_jacobian))`` on q (B, n) -> p (B, 3),
    R (B, 3, 3), J (B, 6, n) (array-of-structures layout, what a user gets by default).
  - ``dh-frozen``: the same through the frozen copy of the DH recursion the library ran before its
    robot model became a general chain (``jaxclutter.testing.dh_reference``): the fixed baseline,
    ``x_dh-frozen`` = jaxclutter / dh-frozen.
  - ``jaxclutter-soa`` (GPU variants): the same function vmapped with ``in_axes=1, out_axes=-1``:
    q (n, B) -> p (3, B), R (3, 3, B), J (6, n, B), so that consecutive threads write consecutive
    addresses. The same numbers per configuration, transposed.
  - ``pk-compiled``: pytorch-kinematics 0.10 ``torch.compile(chain.jacobian_tensor(th,
    ret_eef_pose=True), fullgraph=True)`` (its fastest path; returns J (B, 6, n) and T (B, 4, 4)).
  - ``pk-plain``: ``chain.jacobian(th, ret_eef_pose=True)`` without compilation.
  - ``pinocchio``: a Python loop over configurations calling ``computeJointJacobians`` (which runs
    the forward kinematics), ``updateFramePlacements`` and ``getFrameJacobian`` (float64, its only
    dtype), as a user would.
  - ``numpy``: the DH recursion vectorised over the batch in NumPy (float32):
    :func:`jaxclutter.kinematics.numpy_fk.dh_position_and_jacobian`.
* CLIK iterations per second = batch * horizon / time of ``jax.jit(jax.vmap(clik_rollout))`` and of
  ``clik_rollout_batch`` (backend "auto": the lane-wise scan on CPU, the Pallas kernel on a GPU for
  n > 3 or the manipulability objective), both writing the full trajectory, errors and manipulability per step, against the same
  CLIK law in NumPy vectorised over the batch with a Python loop over the steps.

Timing: ``jaxclutter.utils.bench`` only. Compile time (``compile_time``; ``timed``, one call, of the first
call for torch.compile) is reported separately; every timing is ``median_time`` (median of several
samples after a warm-up), synchronised with ``block_until_ready`` (JAX) or by construction (torch
CPU, NumPy), the implementations sampled in turn (``interleaved``).
"""

from __future__ import annotations

import dataclasses
import os
import sys
from pathlib import Path
from typing import Any, Callable

from jaxclutter.kinematics import numpy_fk
from jaxclutter.utils.bench import compile_time, interleaved, machine, median_time, result_path, throughput, timed
from jaxclutter.utils.io import atomic_write_text
from jaxclutter.utils.report import Progress, markdown_table, silent, write_metrics, write_report


@dataclasses.dataclass(frozen=True)
class BenchConfig:
    """Benchmark settings (defaults: the full CPU run; :meth:`quick`: a smoke run; :data:`GPU`: a GPU machine).

    Attributes:
      sizes: FK + Jacobian batch sizes. robots: bundled robot names. repeats, rounds, min_sample_s:
        timing samples per implementation, interleaved rounds, the shortest sample [s].
      competitors: time pytorch-kinematics and Pinocchio too. pinocchio_max_batch, pk_max_batch,
        numpy_max_batch: the largest batch each competitor runs. pk_robots: robots pytorch-kinematics runs.
      clik_batch, clik_horizon: CLIK batch and steps. numpy_clik_batch: the NumPy CLIK's batch.
      gpu_only: GPU machine (no Pinocchio, pytorch-kinematics on CUDA). gpu_sizes: not read (a field of the recorded configs).
      clik_gpu_batches: CLIK batches on a GPU (empty: ``clik_batch``). variants: also time the layout and
        unroll variants of the JAX path. seed: NumPy seed of the inputs.
    """

    sizes: tuple[int, ...] = (1, 64, 1_000, 10_000, 100_000)
    robots: tuple[str, ...] = ("jaco2", "planar3")
    repeats: int = 5
    rounds: int = 3
    min_sample_s: float = 0.02
    competitors: bool = True
    pinocchio_max_batch: int = 10_000
    pk_max_batch: int = 100_000
    pk_robots: tuple[str, ...] = ("jaco2", "planar3")
    numpy_max_batch: int = 100_000
    clik_batch: int = 1_000
    clik_horizon: int = 300  # CLIKConfig's default; Jaco2 pose goals need about 300 steps
    numpy_clik_batch: int = 1_000
    gpu_only: bool = False
    gpu_sizes: tuple[int, ...] = ()
    clik_gpu_batches: tuple[int, ...] = ()
    variants: bool = False
    seed: int = 0

    @classmethod
    def quick(cls, **overrides: Any) -> "BenchConfig":
        """The smoke run (small sizes, few repeats: about a minute on 2 CPU cores), with ``overrides``."""
        return cls(**{**QUICK, **overrides})


QUICK = dict(sizes=(1, 64, 1_000), repeats=3, rounds=1, min_sample_s=0.005, clik_batch=64, clik_horizon=20,
             numpy_clik_batch=64, pinocchio_max_batch=1_000)
"""The smoke run's settings (:meth:`BenchConfig.quick`)."""
GPU = dict(sizes=(1, 64, 1_000, 10_000, 100_000, 1_000_000, 4_194_304, 16_777_216), repeats=10, rounds=1,
           competitors=True, gpu_only=True, pk_max_batch=4_194_304, pk_robots=("jaco2",), clik_batch=1_048_576, clik_horizon=50,
           clik_gpu_batches=(1_048_576,), numpy_clik_batch=1_000, numpy_max_batch=100_000,
           variants=True)
"""The settings of a GPU machine (``experiments/bench_kinematics.py --gpu-only``)."""


TITLE = "Kinematics benchmark"


# --- table helpers ----------------------------------------------------------------------------------


def format_rate(x: float | None) -> str:
    """Compact rate for tables: 3.1e+06."""
    return "-" if x is None else f"{x:.2e}"


def _cell(v: Any) -> str:
    """A table cell: floats in %.3g, a missing value as "-"."""
    if v is None:
        return "-"
    if isinstance(v, float):
        return f"{v:.3g}"
    return str(v)


def rows_table(rows: list[dict[str, Any]], columns: list[str]) -> str:
    """A Markdown table (:func:`jaxclutter.utils.report.markdown_table`) of ``rows`` (dicts) restricted
    to ``columns``; floats in %.3g, a key a row lacks as "-"."""
    return markdown_table(columns, [[r.get(c) for c in columns] for r in rows], fmt=_cell)


# --- NumPy references ------------------------------------------------------------------------------


def _np_quat_from_rotation(R):
    """Shepperd's method, batched: R (B, 3, 3) -> (B, 4) (w, x, y, z), w >= 0."""
    import numpy as np

    tr = R[:, 0, 0] + R[:, 1, 1] + R[:, 2, 2]
    cands = np.stack([
        np.stack([1 + tr, R[:, 2, 1] - R[:, 1, 2], R[:, 0, 2] - R[:, 2, 0], R[:, 1, 0] - R[:, 0, 1]], -1),
        np.stack([R[:, 2, 1] - R[:, 1, 2], 1 + 2 * R[:, 0, 0] - tr, R[:, 0, 1] + R[:, 1, 0], R[:, 0, 2] + R[:, 2, 0]], -1),
        np.stack([R[:, 0, 2] - R[:, 2, 0], R[:, 0, 1] + R[:, 1, 0], 1 + 2 * R[:, 1, 1] - tr, R[:, 1, 2] + R[:, 2, 1]], -1),
        np.stack([R[:, 1, 0] - R[:, 0, 1], R[:, 0, 2] + R[:, 2, 0], R[:, 1, 2] + R[:, 2, 1], 1 + 2 * R[:, 2, 2] - tr], -1),
    ], 1)  # (B, 4 candidates, 4)
    k = np.argmax(np.stack([tr, R[:, 0, 0], R[:, 1, 1], R[:, 2, 2]], -1), -1)
    quat = cands[np.arange(len(k)), k]
    quat /= np.linalg.norm(quat, axis=-1, keepdims=True)
    return np.where(quat[:, :1] < 0, -quat, quat)


def numpy_clik_rollout(dh: dict[str, Any], q0, goal, task: str, secondary: str, horizon: int,
                       dt: float = 0.01, gain: float = 10.0, gain_ori: float = 10.0,
                       damping: float = 1e-2, k0: float = 1.0, max_joint_step: float = 0.2):
    """The CLIK law of Eq. (2.26)-(2.27) in NumPy, batched over configurations, Python loop over steps.

    ``qd = qd_a + J^T (J J^T + lambda^2 I)^{-1} (K e - J qd_a)``, ``qd_a = k0 dw_m/dq`` with the
    manipulability gradient from the kinematic Hessian, per-step joint-step clipping as in
    jaxclutter. Returns the joint trajectory (T + 1, B, n).
    """
    import numpy as np

    rows = {"pose": slice(0, 6), "position": slice(0, 3), "position2d": slice(0, 2)}[task]
    q = np.array(q0)
    B, n = q.shape
    traj = [q.copy()]
    lo, hi = np.minimum.outer(np.arange(n), np.arange(n)), np.maximum.outer(np.arange(n), np.arange(n))
    lower_tri = (np.arange(n)[None, :] < np.arange(n)[:, None]).astype(q.dtype)  # [i, j]: j < i
    for _ in range(horizon):
        p, R, Jf = numpy_fk.dh_position_and_jacobian(dh, q, dtype=None)
        J = Jf[:, rows]
        if task == "pose":
            quat = _np_quat_from_rotation(R)
            gq = goal[:, 3:]
            w1, v1 = gq[:, :1], gq[:, 1:]
            w2, v2 = quat[:, :1], -quat[:, 1:]
            qe_w = w1 * w2 - np.sum(v1 * v2, -1, keepdims=True)
            qe_v = w1 * v2 + w2 * v1 + np.cross(v1, v2)
            eo = np.where(qe_w < 0, -qe_v, qe_v)
            Ke = np.concatenate([gain * (goal[:, :3] - p), gain_ori * eo], -1)
        elif task == "position":
            Ke = gain * (goal - p)
        else:
            Ke = gain * (goal - p[:, :2])
        A0 = J @ np.swapaxes(J, 1, 2)
        if secondary == "manipulability":
            Z = Jf[:, 3:]  # (B, 3, n)
            Jv = Jf[:, :3]
            Hv = np.cross(Z[:, :, lo], Jv[:, :, hi], axis=1)  # (B, 3, n, n)
            Hw = np.cross(Z[:, :, None, :].repeat(n, 2), Z[:, :, :, None].repeat(n, 3), axis=1) * lower_tri
            H = np.concatenate([Hv, Hw], 1)[:, rows]
            w = np.sqrt(np.linalg.det(A0))  # NaN where det < 0 in float32, like jaxclutter's Cholesky
            M = np.linalg.solve(A0, J)
            qd_a = k0 * w[:, None] * np.einsum("bri,brij->bj", M, H)
        else:
            qd_a = np.zeros_like(q)
        A = A0 + damping**2 * np.eye(J.shape[1], dtype=q.dtype)
        rhs = Ke - np.einsum("brn,bn->br", J, qd_a)
        qd = qd_a + np.einsum("brn,br->bn", J, np.linalg.solve(A, rhs[..., None])[..., 0])
        dq = qd * dt
        peak = np.max(np.abs(dq), -1, keepdims=True)
        dq = dq * np.minimum(1.0, max_joint_step / np.maximum(peak, np.finfo(q.dtype).tiny))
        q = q + dq
        traj.append(q.copy())
    return np.stack(traj)


# --- the benchmark ---------------------------------------------------------------------------------


def _shard(x, mesh, axis: int):
    """Places ``x`` split along ``axis`` over the 1-D host mesh (no-op without a mesh or when the
    size does not divide evenly)."""
    if mesh is None or x.shape[axis] % mesh.devices.size:
        return x  # unsharded (e.g. batch 1): runs on the first device
    import jax
    from jax.sharding import NamedSharding, PartitionSpec as P

    spec = [None] * x.ndim
    spec[axis] = "batch"
    return jax.device_put(x, NamedSharding(mesh, P(*spec)))


def _flat_outputs(outs) -> tuple:
    """(p (3,), R (3, 3), J (6, n)) as a flat tuple of 12 + 6 n scalars (row-major)."""
    return tuple(x for o in outs for x in o.reshape(-1))


def bench_fk_jacobian(cfg: BenchConfig, robot, log, mesh=None) -> list[dict[str, Any]]:
    """FK + Jacobian rows for one robot at every batch size (see module docstring)."""
    import jax
    import jax.numpy as jnp
    import numpy as np

    from jaxclutter.kinematics import position_and_jacobian
    from jaxclutter.core.chain import jacobian_from_axes, joint_axes
    from jaxclutter.testing import dh_reference as D

    n = robot.n
    dh = numpy_fk.dh_table(robot)
    rng = np.random.default_rng(cfg.seed)
    rows: list[dict[str, Any]] = []
    sync = jax.block_until_ready
    arm = D.dh_arm(robot)

    def variant(unroll):
        """position_and_jacobian with an explicit scan unroll (None: the library default)."""
        def f(q):
            if unroll == "python":  # the pre-optimisation code path: Python-unrolled DH frames
                frames = D.chain_frames(arm, q)
                e = frames[-1]
                z = jnp.stack([f.z for f in frames[:-1]])
                p = jnp.stack([f.p for f in frames[:-1]])
                return e.p, jnp.stack([e.x, e.y, e.z], axis=1), jacobian_from_axes(z, p, e.p)
            end, z, p = joint_axes(robot, q, unroll=unroll)
            return end.p, jnp.stack([end.x, end.y, end.z], axis=1), jacobian_from_axes(z, p, end.p)
        return f

    impls: list[tuple[str, Callable, int, int]] = [  # name, single-instance fn, in_axis, out_axis
        ("jaxclutter", lambda q: position_and_jacobian(robot, q), 0, 0),
        ("dh-frozen", lambda q: D.position_and_jacobian(arm, q), 0, 0),
    ]
    if cfg.variants:
        impls += [
            ("jaxclutter-soa", lambda q: position_and_jacobian(robot, q), 1, -1),
            ("python-unrolled", variant("python"), 0, 0),
            ("python-unrolled-soa", variant("python"), 1, -1),
            ("scan-rolled", variant(1), 0, 0),
            ("scan-rolled-soa", variant(1), 1, -1),
            # The 12 + 6 n numbers per configuration as that many separate (B,) arrays: lets XLA
            # emit one multi-output kernel instead of a (6, n, B) stack.
            ("jaxclutter-soa-tuple", lambda q: _flat_outputs(position_and_jacobian(robot, q)), 1, 0),
        ]
    pk_chain = pin_model = None
    urdf = None
    if cfg.competitors:
        from jaxclutter.urdf import to_urdf

        urdf = to_urdf(robot)
    if cfg.competitors and robot.name in cfg.pk_robots:
        try:
            import torch
            import pytorch_kinematics as pk
        except ImportError as err:
            log(f"  pytorch-kinematics unavailable: {err}")
        else:
            pk_device = "cuda" if cfg.gpu_only and torch.cuda.is_available() else "cpu"
            pk_chain = pk.build_serial_chain_from_urdf(urdf.encode(), "ee_link").to(
                dtype=torch.float32, device=pk_device)
            pk_fn = lambda th: pk_chain.jacobian_tensor(th, ret_eef_pose=True)  # noqa: E731
            # Its fastest mode: torch.compile with dynamic=True (one compilation for every batch
            # size; per-size compilation was no faster here and costs 10-40 s each on 2 cores). On
            # CPU, inductor bakes the OpenMP thread count into the kernels, so one compiled function
            # per thread count; on a loaded 2-core machine 1 thread was up to 4x faster than 2.
            pk_threads = (1,) if pk_device == "cuda" else tuple(sorted({1, os.cpu_count() or 1}))
            pk_compiled = {t: torch.compile(pk_fn, fullgraph=True, dynamic=True) for t in pk_threads}
            pk_sync = torch.cuda.synchronize if pk_device == "cuda" else (lambda: None)
    if cfg.competitors and not cfg.gpu_only:
        try:
            import pinocchio as pin

            pin_model = pin.buildModelFromXML(urdf)
            pin_data = pin_model.createData()
            pin_fid = pin_model.getFrameId("ee_link")
        except ImportError as err:  # optional dependency of the test extras
            log(f"  pinocchio unavailable: {err}")

    for B in cfg.sizes:
        q_np = rng.uniform(-np.pi, np.pi, (B, n)).astype(np.float32)
        row: dict[str, Any] = dict(robot=robot.name, n=n, batch=B)
        timers: dict[str, Callable[[], float]] = {}  # name -> one timing sample [s]
        ref = None
        for name, fn, in_ax, out_ax in impls:
            if name not in ("jaxclutter", "dh-frozen") and B < 4_000_000 and cfg.gpu_only:
                continue  # layout variants only where they matter (large batch)
            x = jnp.asarray(q_np if in_ax == 0 else q_np.T.copy())
            x = _shard(x, mesh, 0 if in_ax == 0 else 1)
            compiled, row[f"{name}_compile_s"] = compile_time(jax.vmap(fn, in_axes=in_ax, out_axes=out_ax), x)
            out = compiled(x)
            if ref is None:
                ref = [np.asarray(o) for o in out]
            else:  # every variant must give the same numbers (up to layout)
                if name.endswith("-tuple"):
                    got = np.stack([np.asarray(o) for o in out], axis=1)  # (B, 12 + 6 n)
                    want = np.concatenate([r.reshape(B, -1) for r in ref], axis=1)
                    row[f"{name}_maxdiff"] = float(np.max(np.abs(got - want)))
                else:
                    got = [np.asarray(o) if in_ax == 0 else np.moveaxis(np.asarray(o), -1, 0) for o in out]
                    row[f"{name}_maxdiff"] = max(float(np.max(np.abs(a - b))) for a, b in zip(ref, got))
            del out
            timers[name] = (lambda c, x: lambda: median_time(lambda: c(x), cfg.repeats, cfg.min_sample_s, sync))(
                compiled, x)
        if B <= cfg.numpy_max_batch:
            p, R, J = numpy_fk.dh_position_and_jacobian(dh, q_np, dtype=None)
            row["numpy_maxdiff"] = max(float(np.max(np.abs(a - b))) for a, b in zip(ref, (p, R, J)))
            timers["numpy"] = lambda: median_time(lambda: numpy_fk.dh_position_and_jacobian(dh, q_np, dtype=None), cfg.repeats,
                                                  cfg.min_sample_s)
        if pk_chain is not None and B <= cfg.pk_max_batch:
            th = torch.from_numpy(q_np).to(pk_device)
            reps = cfg.repeats if B < 100_000 or pk_device == "cuda" else 3  # seconds per call on CPU

            def pk_timer(fn):
                def call():
                    out = fn(th)
                    pk_sync()
                    return out

                def timer():
                    with torch.no_grad():
                        return median_time(call, reps, cfg.min_sample_s)
                return timer

            plain = lambda t: pk_chain.jacobian(t, ret_eef_pose=True)  # noqa: E731
            for nt in pk_threads:
                torch.set_num_threads(nt)
                with torch.no_grad():
                    # first call at this size (compiles)
                    (J_pk, T_pk), row[f"pk-compiled-t{nt}_compile_s"] = timed(pk_compiled[nt], th,
                                                                              sync=lambda _: pk_sync())
                    row["pk_maxdiff"] = float(max(np.max(np.abs(J_pk.cpu().numpy() - ref[2])),
                                                  np.max(np.abs(T_pk[:, :3, 3].cpu().numpy() - ref[0]))))
                    del J_pk, T_pk
                timers[f"pk-compiled-t{nt}"] = (lambda nt: lambda: (torch.set_num_threads(nt),
                                                                    pk_timer(pk_compiled[nt])())[1])(nt)
                timers[f"pk-plain-t{nt}"] = (lambda nt: lambda: (torch.set_num_threads(nt),
                                                                 pk_timer(plain)())[1])(nt)
        if pin_model is not None and B <= cfg.pinocchio_max_batch:
            qs64 = q_np.astype(np.float64)

            def pin_loop():
                out = np.empty((B, 6, n))
                for b in range(B):
                    pin.computeJointJacobians(pin_model, pin_data, qs64[b])
                    pin.updateFramePlacements(pin_model, pin_data)
                    out[b] = pin.getFrameJacobian(pin_model, pin_data, pin_fid, pin.LOCAL_WORLD_ALIGNED)
                    _ = pin_data.oMf[pin_fid].homogeneous
                return out

            row["pin_maxdiff"] = float(np.max(np.abs(pin_loop() - ref[2])))
            timers["pinocchio"] = lambda: median_time(pin_loop, 3, cfg.min_sample_s)
        # Interleaved rounds: on a shared machine, load changes affect every implementation alike.
        for name, secs in interleaved(timers, cfg.rounds).items():
            row[name] = throughput(B, secs)
        for mode in ("pk-compiled", "pk-plain"):  # report each mode at its best thread count
            best = max((k for k in row if k.startswith(mode + "-t") and not k.endswith("_s")),
                       key=lambda k: row[k], default=None)
            if best is not None:
                row[mode], row[mode + "_threads"] = row[best], int(best.rsplit("-t", 1)[1])
        for other in ("dh-frozen", "pk-compiled", "pk-plain", "pinocchio", "numpy"):
            if other in row:
                row[f"x_{other}"] = row["jaxclutter"] / row[other]
        rows.append(row)
        log("  " + " ".join(f"{k}={format_rate(v) if isinstance(v, float) and 'maxdiff' not in k else v}"
                            for k, v in row.items() if not k.endswith("_s")))
    return rows


CLIK_CASES = (("jaco2", "pose", "none"), ("jaco2", "pose", "manipulability"), ("planar3", "position2d", "none"),
              ("planar3", "position2d", "manipulability"))


def clik_inputs(robot, task: str, B: int, seed: int):
    """Reachable goals (FK of random configurations) and start configurations near them, float32.

    Returns:
      q0: (B, n) starts [rad]. goal: (B, m) goals of ``task`` (m = 7, 3 or 2; pose: [p; quat (w, x, y, z)]).
    """
    import numpy as np

    dh = numpy_fk.dh_table(robot)
    rng = np.random.default_rng(seed)
    n = robot.n
    q_goal = rng.uniform(-1.0, 1.0, (B, n)).astype(np.float32)
    q0 = (q_goal + rng.normal(0.0, 0.3, (B, n))).astype(np.float32)
    p, R, _ = numpy_fk.dh_position_and_jacobian(dh, q_goal, dtype=None)
    if task == "pose":
        goal = np.concatenate([p, _np_quat_from_rotation(R)], -1).astype(np.float32)
    elif task == "position":
        goal = p
    else:
        goal = p[:, :2].copy()
    return q0, goal


def bench_clik(cfg: BenchConfig, robots_by_name: dict, log, mesh=None, save=None,
               rows: list | None = None) -> list[dict[str, Any]]:
    """CLIK iterations/s rows (see module docstring), appended to ``rows``; ``save()`` after each."""
    import jax
    import jax.numpy as jnp
    import numpy as np

    from jaxclutter.ik import CLIKConfig, clik_rollout

    rows = [] if rows is None else rows
    batches = cfg.clik_gpu_batches or (cfg.clik_batch,)
    for rname, task, secondary in CLIK_CASES:
        if rname not in robots_by_name:
            continue
        robot = robots_by_name[rname]
        ccfg = CLIKConfig(horizon=cfg.clik_horizon, task=task, secondary=secondary)
        f = jax.vmap(clik_rollout, in_axes=(None, 0, 0, None))
        for B in batches:
            q0, goal = clik_inputs(robot, task, B, cfg.seed)
            x0, g = _shard(jnp.asarray(q0), mesh, 0), _shard(jnp.asarray(goal), mesh, 0)
            compiled, t_compile = compile_time(f, robot, x0, g, ccfg)
            row: dict[str, Any] = dict(robot=rname, task=task, secondary=secondary, batch=B,
                                       horizon=cfg.clik_horizon, compile_s=t_compile)
            out = compiled(robot, x0, g, ccfg)
            row["reached_frac"] = float(np.mean(np.asarray(out.reached)))
            t = median_time(lambda: compiled(robot, x0, g, ccfg), max(3, cfg.repeats // 2), cfg.min_sample_s,
                            jax.block_until_ready)
            row["jaxclutter_it_s"] = throughput(B * cfg.clik_horizon, t)
            # The batched entry point with backend="auto" (lane-wise scan on CPU, Pallas kernel on GPU
            # for n > 3 or manipulability, else vmap): same outputs, timed the same way.
            from jaxclutter import backends
            from jaxclutter.ik import clik_rollout_batch

            row["batched_backend"] = backends.auto_backend("clik", concrete=backends.is_concrete(robot, ccfg),
                                                           n=robot.n, secondary=ccfg.secondary)
            cb, _ = compile_time(lambda a, b: clik_rollout_batch(robot, a, b, ccfg), x0, g)
            ob = cb(x0, g)
            qb, qv = np.asarray(ob.q), np.asarray(out.q)
            okb = np.all(np.isfinite(qb), axis=(1, 2)) & np.all(np.isfinite(qv), axis=(1, 2))
            row["batched_maxdiff_q_vs_vmap"] = float(np.max(np.abs(qb[okb] - qv[okb]))) if okb.any() else None
            row["batched_reached_agree"] = float(np.mean(np.asarray(ob.reached) == np.asarray(out.reached)))
            del ob, qb, qv
            tb = median_time(lambda: cb(x0, g), max(3, cfg.repeats // 2), cfg.min_sample_s, jax.block_until_ready)
            row["batched_it_s"] = throughput(B * cfg.clik_horizon, tb)
            nb = min(B, cfg.numpy_clik_batch)
            dh = numpy_fk.dh_table(robot)
            traj = numpy_clik_rollout(dh, q0[:nb], goal[:nb], task, secondary, cfg.clik_horizon)
            # float32 Cholesky/det of J J^T can fail at near-singular configurations (NaN in both
            # implementations): compare where both are finite, and count the others.
            qj = np.asarray(out.q)
            row["jaxclutter_nonfinite_frac"] = float(np.mean(~np.all(np.isfinite(qj), axis=(1, 2))))
            traj = np.moveaxis(traj, 0, 1)
            ok = np.all(np.isfinite(traj), axis=(1, 2)) & np.all(np.isfinite(qj[:nb]), axis=(1, 2))
            row["numpy_nonfinite"] = int(np.sum(~np.all(np.isfinite(traj), axis=(1, 2))))
            row["numpy_maxdiff_q"] = float(np.max(np.abs(traj[ok] - qj[:nb][ok]))) if ok.any() else None
            del qj
            t = median_time(lambda: numpy_clik_rollout(dh, q0[:nb], goal[:nb], task, secondary, cfg.clik_horizon),
                            3, 0.0)
            row["numpy_batch"] = nb
            row["numpy_it_s"] = throughput(nb * cfg.clik_horizon, t)
            row["x_numpy"] = row["jaxclutter_it_s"] / row["numpy_it_s"]
            row["x_batched_numpy"] = row["batched_it_s"] / row["numpy_it_s"]
            rows.append(row)
            log("  " + " ".join(f"{k}={format_rate(v) if k.endswith('it_s') else v}" for k, v in row.items()))
            del out, x0, g
            if save is not None:
                save()
    return rows


def set_host_devices(count: int) -> None:
    """Splits the CPU into ``count`` XLA host devices (one per core), for :func:`run`'s ``host_devices``.

    Must run before JAX executes its first operation (the backend reads it once).

    Raises:
      ValueError: when ``count`` < 1 or JAX's backend has already started.
    """
    import jax

    if count < 1:
        raise ValueError(f"host devices must be >= 1, got {count}")
    try:
        jax.config.update("jax_num_cpu_devices", count)
    except RuntimeError as err:
        raise ValueError(f"cannot split the CPU into {count} host devices: JAX has already started ({err})") from None


def run(cfg: BenchConfig, out: str | os.PathLike, host_devices: int = 0, progress: Progress = silent) -> dict[str, Any]:
    """Runs the benchmark; writes its JSON (``utils.report.write_metrics``) to ``result_path(out)``
    and a Markdown table beside it (same name, ``.md``) after every section; when ``out`` is a folder,
    also its ``report.md`` / ``report.html`` (``write_report``) at the end.

    Args:
      cfg: the settings. out: the JSON path, or a folder for ``<folder>/bench_kinematics.json``.
      host_devices: > 1 splits each batch over that many XLA host devices (after :func:`set_host_devices`);
        ignored where JAX's default backend is not the CPU.
      progress: status lines, one per row (:class:`jaxclutter.utils.report.Progress`).

    Returns:
      {"fk_jacobian": rows, "clik": rows, "path": the JSON written, ...}.
    """
    import jax
    import jax.numpy as jnp

    from jaxclutter import robots

    log = silent if progress is None else progress
    path = result_path(out, "bench_kinematics")
    mesh = None
    if jax.default_backend() != "cpu":
        host_devices = 0  # the split is over CPU cores: nothing to split on an accelerator
    if host_devices > 1:
        from jaxclutter.parallel import make_mesh

        mesh = make_mesh(host_devices)
    info = machine()
    log(f"device: {info['device_kind']} ({info['backend']}, {len(info['devices'])} device(s)), "
        f"jax {info['versions']['jax']}, {info['cpu_count']} CPU cores, load {info['loadavg']}")
    rb = {name: getattr(robots, name)(jnp.float32) for name in cfg.robots}
    result: dict[str, Any] = dict(host_devices=host_devices, command=" ".join(sys.argv),
                                  loadavg_start=info["loadavg"], fk_jacobian=[], clik=[])

    def save():  # after every section, so a run cut short still leaves its rows
        write_metrics(path, result, config=cfg)
        atomic_write_text(path.with_suffix(".md"), f"# {TITLE}\n\n" + render_markdown(result, machine()))

    for name, robot in rb.items():
        log(f"FK + Jacobian, {name} (n = {robot.n}):")
        result["fk_jacobian"] += bench_fk_jacobian(cfg, robot, log, mesh)
        save()
    log("CLIK:")
    bench_clik(cfg, rb, log, mesh, save, rows=result["clik"])
    save()
    if Path(out).suffix != ".json":  # a run folder of its own: its report page too
        write_report(path.parent, TITLE, render_markdown(result, machine()))
    result["path"] = str(path)
    return result


def render_markdown(result: dict[str, Any], mach: dict[str, Any]) -> str:
    """The Markdown body (no title) of a :func:`run` result: the machine ``mach`` (``utils.bench.machine()``)
    and the tables."""
    fk_cols = [c for c in ("robot", "batch", "jaxclutter", "dh-frozen", "x_dh-frozen", "jaxclutter-soa", "python-unrolled",
                           "python-unrolled-soa", "scan-rolled", "scan-rolled-soa", "jaxclutter-soa-tuple", "pk-compiled",
                           "pk-compiled_threads", "pk-plain", "pinocchio", "numpy", "x_pk-compiled", "x_pk-plain", "x_pinocchio",
                           "x_numpy", "jaxclutter_compile_s")
               if any(c in r for r in result["fk_jacobian"])]
    clik_cols = ["robot", "task", "secondary", "batch", "horizon", "jaxclutter_it_s", "batched_backend",
                 "batched_it_s", "numpy_it_s", "numpy_batch", "x_numpy", "x_batched_numpy", "reached_frac",
                 "batched_maxdiff_q_vs_vmap", "batched_reached_agree", "jaxclutter_nonfinite_frac", "compile_s",
                 "numpy_maxdiff_q"]
    d = mach
    return "\n\n".join([
        f"Device: {d['device_kind']} ({d['backend']}, {len(d['devices'])} device(s)), "
        f"jax {d['versions']['jax']}, {d['cpu_count']} CPU cores ({d['cpu']}), batch split over "
        f"{max(1, result['host_devices'])} XLA device(s), load average {result['loadavg_start']} -> {d['loadavg']}.\n"
        f"Command: `{result['command']}`",
        "## FK + Jacobian, configs/s (x_*: jaxclutter / other)\n\n"
        "Per config: p (3), R (3, 3), J (6, n) float32 written, q (n) read.\n\n"
        + rows_table(result["fk_jacobian"], fk_cols),
        "## CLIK, iterations/s = batch * horizon / time\n\n" + rows_table(result["clik"], clik_cols),
    ]) + "\n"
