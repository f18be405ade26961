"""Frozen copy of the standard-DH code the library ran before its robot model became a general chain.

The fixed reference of two things, and nothing else (do not edit it to follow the library):

* the equality tests (``tests/test_robot_model.py``): a chain built by :meth:`jaxclutter.Robot.from_dh`
  must give the FK, Jacobian, link poses, RNEA, mass matrix and regressor this DH recursion gives;
* the speed baseline of ``experiments/bench_kinematics.py`` and ``experiments/bench_robots.py``
  ("today's DH kernel"): the scan-based FK + Jacobian, the vmapped CLIK rollout and the lane-wise
  CLIK rollout of the DH chain, with the same non-kinematic code (task error, damped solve, lane
  arithmetic) as the library, so a timing ratio measures the chain alone.

A :class:`DHArm` holds the DH table as arrays (``A_i = Rz(q_i + offset_i) Tz(d_i) Tx(a_i) Rx(alpha_i)``,
frames 0..n, inertials about DH frame i); :func:`dh_arm` reads it from a robot built from a DH table.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax

from jaxclutter.core import lanes as ln
from jaxclutter.dynamics.regressor import link_columns
from jaxclutter.dynamics.rnea import V3, cross3, dot3
from jaxclutter.core.linalg import cholesky_solve, cholesky_unrolled, spd_solve
from jaxclutter.core.trig import sincos

Array = jax.Array


class DHArm(NamedTuple):
    """A standard-DH chain as arrays (a pytree): a, alpha, d, offset, lower, upper, each (n,)."""

    a: Array
    alpha: Array
    d: Array
    offset: Array
    lower: Array
    upper: Array

    @property
    def n(self) -> int:
        return int(self.a.shape[-1])


def dh_arm(robot, dtype=None) -> DHArm:
    """The DH table of a robot built by ``Robot.from_dh`` (its ``dh`` record) as a :class:`DHArm`."""
    if robot.dh is None or robot.dh.convention != "standard":
        raise ValueError(f"robot '{robot.name}' was not built from a standard DH table")
    dtype = robot.dtype if dtype is None else dtype
    t = robot.dh
    return DHArm(*(jnp.asarray(np.asarray(x, np.float64), dtype) for x in (t.a, t.alpha, t.d, t.offset)),
                 jnp.asarray(robot.lower, dtype), jnp.asarray(robot.upper, dtype))


# --- chain (was jaxclutter/core/chain.py) ----------------------------------------------------------


class Frame(NamedTuple):
    x: Array
    y: Array
    z: Array
    p: Array


def base_frame(dtype) -> Frame:
    e = jnp.eye(3, dtype=dtype)
    return Frame(e[0], e[1], e[2], jnp.zeros(3, dtype))


def dh_step(f: Frame, theta, ca, sa, a, d) -> Frame:
    st, ct = sincos(theta)
    x1 = ct * f.x + st * f.y
    y1 = ct * f.y - st * f.x
    p = f.p + d * f.z + a * x1
    y2 = ca * y1 + sa * f.z
    z2 = ca * f.z - sa * y1
    return Frame(x1, y2, z2, p)


def chain_frames(arm: DHArm, q: Array) -> list[Frame]:
    dtype = q.dtype
    ca, sa = jnp.cos(arm.alpha).astype(dtype), jnp.sin(arm.alpha).astype(dtype)
    theta = q + arm.offset.astype(dtype)
    a, d = arm.a.astype(dtype), arm.d.astype(dtype)
    frames = [base_frame(dtype)]
    for i in range(arm.n):
        frames.append(dh_step(frames[-1], theta[i], ca[i], sa[i], a[i], d[i]))
    return frames


def _dh_step_scalars(f: tuple, ct, st, ca, sa, a, d) -> tuple:
    x, y, z, p = f[0:3], f[3:6], f[6:9], f[9:12]
    x1 = tuple(ct * x[k] + st * y[k] for k in range(3))
    y1 = tuple(ct * y[k] - st * x[k] for k in range(3))
    pn = tuple(p[k] + d * z[k] + a * x1[k] for k in range(3))
    y2 = tuple(ca * y1[k] + sa * z[k] for k in range(3))
    z2 = tuple(ca * z[k] - sa * y1[k] for k in range(3))
    return x1 + y2 + z2 + pn


def joint_axes(arm: DHArm, q: Array, unroll: int | None = None) -> tuple[Frame, Array, Array]:
    """End frame, joint axes z (n, 3) and points p (n, 3): the DH recursion as a ``lax.scan``."""
    dtype = q.dtype
    ca, sa = jnp.cos(arm.alpha).astype(dtype), jnp.sin(arm.alpha).astype(dtype)
    st, ct = sincos(q + arm.offset.astype(dtype))
    a, d = arm.a.astype(dtype), arm.d.astype(dtype)
    one, zero = jnp.ones((), dtype), jnp.zeros((), dtype)
    f0 = (one, zero, zero, zero, one, zero, zero, zero, one, zero, zero, zero)

    def step(f, row):
        return _dh_step_scalars(f, *row), f[6:12]

    unroll = (1 if jax.default_backend() == "cpu" else arm.n) if unroll is None else unroll
    end, zp = lax.scan(step, f0, (ct, st, ca, sa, a, d), unroll=unroll)
    z, p = jnp.stack(zp[:3], axis=1), jnp.stack(zp[3:], axis=1)
    frame = Frame(jnp.stack(end[0:3]), jnp.stack(end[3:6]), jnp.stack(end[6:9]), jnp.stack(end[9:12]))
    return frame, z, p


def cross(u, v):
    return jnp.stack([u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]])


def jacobian_from_axes(z: Array, p: Array, pe: Array) -> Array:
    return jnp.concatenate([cross(z.T, (pe - p).T), z.T])


def jacobian_derivative(z: Array, Jv: Array) -> Array:
    n = z.shape[0]
    i, j = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    lo, hi = np.minimum(i, j).ravel(), np.maximum(i, j).ravel()
    Hv = cross(z[lo].T, Jv[:, hi])
    Hw = cross(z[j.ravel()].T, z[i.ravel()].T) * jnp.asarray((j < i).ravel(), z.dtype)
    return jnp.concatenate([Hv, Hw]).reshape(6, n, n)


def frame_to_matrix(f: Frame) -> Array:
    R = jnp.stack([f.x, f.y, f.z], axis=1)
    top = jnp.concatenate([R, f.p[:, None]], axis=1)
    return jnp.concatenate([top, jnp.array([[0, 0, 0, 1]], dtype=f.p.dtype)], axis=0)


def position_and_jacobian(arm: DHArm, q: Array) -> tuple[Array, Array, Array]:
    """(p (3,), R (3, 3), J (6, n)) of the DH chain (the old ``kinematics.position_and_jacobian``)."""
    end, z, p = joint_axes(arm, q)
    return end.p, jnp.stack([end.x, end.y, end.z], axis=1), jacobian_from_axes(z, p, end.p)


def link_poses(arm: DHArm, q: Array) -> Array:
    """(n + 1, 4, 4) DH frames 0..n."""
    return jnp.stack([frame_to_matrix(f) for f in chain_frames(arm, q)])


# --- dynamics (was jaxclutter/dynamics/rnea.py and regressor.py) ----------------------------------


def to_base(f: Frame, v: V3) -> V3:
    return f.x * v.x + f.y * v.y + f.z * v.z


def _scan_inputs(arm: DHArm, q, qd, qdd) -> tuple:
    dtype = q.dtype
    return (q + arm.offset.astype(dtype), jnp.cos(arm.alpha).astype(dtype), jnp.sin(arm.alpha).astype(dtype),
            arm.a.astype(dtype), arm.d.astype(dtype), qd, qdd)


def _init(g0) -> tuple:
    o, l = jnp.zeros((), g0.dtype), jnp.ones((), g0.dtype)
    zero = V3(o, o, o)
    return (V3(l, o, o), V3(o, l, o), V3(o, o, l), zero, zero, zero, V3(-g0[0], -g0[1], -g0[2]))


def _link_step(carry, x):
    X, Y, Z, p, w, wd, acc = carry
    th, ca, sa, a, d, qd_i, qdd_i = x
    f = dh_step(Frame(X, Y, Z, p), th, ca, sa, a, d)
    wd = wd + Z * qdd_i + cross3(w, Z) * qd_i
    w = w + Z * qd_i
    r = f.p - p
    acc = acc + cross3(wd, r) + cross3(w, cross3(w, r))
    loc = lambda v: V3(dot3(f.x, v), dot3(f.y, v), dot3(f.z, v))  # noqa: E731
    return (f.x, f.y, f.z, f.p, w, wd, acc), Z, p, f, (loc(w), loc(wd), loc(acc))


def _g0(g0, dtype):
    return jnp.asarray((0.0, 0.0, -9.81) if g0 is None else g0, dtype)


def rnea(arm: DHArm, pi_full, q, qd, qdd, g0=None) -> Array:
    """Inverse dynamics of the DH chain, inertials about the DH frames (the old ``dynamics.rnea``)."""
    dtype = q.dtype
    P = jnp.asarray(pi_full).astype(dtype).reshape(arm.n, 10)
    xs = _scan_inputs(arm, q, qd, qdd) + (P,)

    def forward(carry, x):
        carry, z, p, f, (wl, wdl, al) = _link_step(carry, x[:7])
        prm = x[7]
        m, h = prm[0], V3(prm[1], prm[2], prm[3])
        xx, xy, xz, yy, yz, zz = (prm[k] for k in range(4, 10))
        L = lambda v: V3(xx * v.x + xy * v.y + xz * v.z, xy * v.x + yy * v.y + yz * v.z,  # noqa: E731
                          xz * v.x + yz * v.y + zz * v.z)
        fl = al * m + cross3(wdl, h) + cross3(wl, cross3(wl, h))
        nl = L(wdl) + cross3(wl, L(wl)) + cross3(h, al)
        fw = to_base(f, fl)
        nw = to_base(f, nl) + cross3(f.p, fw)
        return carry, (z, p, fw, nw)

    def backward(carry, x):
        F, N = carry
        z, p, fw, nw = x
        F, N = F + fw, N + nw
        return (F, N), dot3(z, N - cross3(p, F))

    _, per_link = lax.scan(forward, _init(_g0(g0, dtype)), xs)
    zero = V3(*jnp.zeros((3,), dtype))
    _, tau = lax.scan(backward, (zero, zero), per_link, reverse=True)
    return tau


def _local(R, v):
    return R[..., 0, :] * v[..., 0:1] + R[..., 1, :] * v[..., 1:2] + R[..., 2, :] * v[..., 2:3]


def _base(R, v):
    return R[..., :, 0] * v[..., None, 0] + R[..., :, 1] * v[..., None, 1] + R[..., :, 2] * v[..., None, 2]


def _frame_poses(arm: DHArm, q):
    dtype = q.dtype

    def step(f, x):
        f = dh_step(f, *x)
        return f, f

    zero = jnp.zeros_like(q)
    _, fs = lax.scan(step, base_frame(dtype), _scan_inputs(arm, q, zero, zero)[:5])
    R = jnp.concatenate([jnp.eye(3, dtype=dtype)[None], jnp.stack([fs.x, fs.y, fs.z], axis=-1)])
    p = jnp.concatenate([jnp.zeros((1, 3), dtype), fs.p])
    return R, p


def mass_matrix(arm: DHArm, pi_full, q) -> Array:
    """M(q) of the DH chain as ``sum_i J_i^T M_i J_i`` (the old ``dynamics.mass_matrix``)."""
    P = jnp.asarray(pi_full).astype(q.dtype).reshape(arm.n, 10)
    R, p = _frame_poses(arm, q)
    n = arm.n
    z, p0 = R[:-1, :, 2], p[:-1]
    R1, p1 = R[1:], p[1:]
    mask = (jnp.arange(n)[None, :] <= jnp.arange(n)[:, None])[..., None]
    lin = jnp.cross(z[None, :, :], p1[:, None, :] - p0[None, :, :])
    Jv = jnp.where(mask, _local(R1[:, None], lin), 0)
    Jw = jnp.where(mask, _local(R1[:, None], jnp.broadcast_to(z[None], (n, n, 3))), 0)
    m, h = P[:, 0], P[:, 1:4]
    L = jnp.stack([jnp.stack([P[:, 4], P[:, 5], P[:, 6]], -1), jnp.stack([P[:, 5], P[:, 7], P[:, 8]], -1),
                   jnp.stack([P[:, 6], P[:, 8], P[:, 9]], -1)], -2)
    Wh = jnp.cross(Jw, h[:, None, :])
    LJw = _base(L[:, None], Jw)
    X = jnp.einsum("ijc,ikc->jk", Jv, Wh)
    return jnp.einsum("i,ijc,ikc->jk", m, Jv, Jv) + X + X.T + jnp.einsum("ijc,ikc->jk", Jw, LJw)


def regressor(arm: DHArm, q, qd, qdd, g0=None) -> Array:
    """Full regressor (n, 10 n) of the DH chain, parameters about the DH frames (the old ``dynamics.regressor``)."""
    dtype, n = q.dtype, arm.n

    def forward(carry, x):
        carry, z, p, f, motion = _link_step(carry, x)
        f_cols, n_cols = link_columns(*motion)
        F = [to_base(f, c) for c in f_cols]
        N = [to_base(f, c) for c in n_cols]
        N0 = [cross3(f.p, F[0])] + [N[k] + cross3(f.p, F[k + 1]) for k in range(3)] + N[3:]
        return carry, (z, cross3(p, z), F, N0)

    _, (u, v, F, N0) = lax.scan(forward, _init(_g0(g0, dtype)), _scan_inputs(arm, q, qd, qdd))
    o = jnp.zeros((), dtype)
    pick = lambda V, i: V3(V.x[i], V.y[i], V.z[i])  # noqa: E731
    rows = []
    for j in range(n):
        uj, vj = pick(u, j), pick(v, j)
        row = []
        for i in range(n):
            if i < j:
                row += [o] * 10
                continue
            for k in range(10):
                e = dot3(uj, pick(N0[k], i))
                row.append(e + dot3(vj, pick(F[k], i)) if k < 4 else e)
        rows.append(jnp.stack(row))
    return jnp.stack(rows)


# --- lane-wise chain (was jaxclutter/core/lanes.py) ------------------------------------------------


class DHConstants(NamedTuple):
    """DH parameters as Python floats (cos/sin of alpha snapped to exact 0 and +-1)."""

    ca: tuple
    sa: tuple
    a: tuple
    d: tuple
    offset: tuple
    lower: tuple
    upper: tuple

    @property
    def n(self) -> int:
        return len(self.a)

    @property
    def revolute(self) -> tuple[bool, ...]:
        return (True,) * len(self.a)


def _snap(x: float) -> float:
    for v in (0.0, 1.0, -1.0):
        if abs(x - v) < 1e-12:
            return v
    return float(x)


def dh_constants(arm: DHArm) -> DHConstants:
    a, alpha, d, off, lo, hi = (np.asarray(x, np.float64) for x in arm)
    return DHConstants(tuple(_snap(np.cos(x)) for x in alpha), tuple(_snap(np.sin(x)) for x in alpha),
                       tuple(float(x) for x in a), tuple(float(x) for x in d), tuple(float(x) for x in off),
                       tuple(float(x) for x in lo), tuple(float(x) for x in hi))


def lanes_dh_step(f: ln.LaneFrame, ct, st, ca: float, sa: float, a: float, d: float) -> ln.LaneFrame:
    mul, add, sub = ln.mul, ln.add, ln.sub
    x1 = tuple(add(mul(ct, f.x[k]), mul(st, f.y[k])) for k in range(3))
    y1 = tuple(sub(mul(ct, f.y[k]), mul(st, f.x[k])) for k in range(3))
    p = tuple(add(add(f.p[k], mul(d, f.z[k])), mul(a, x1[k])) for k in range(3))
    y2 = tuple(add(mul(ca, y1[k]), mul(sa, f.z[k])) for k in range(3))
    z2 = tuple(sub(mul(ca, f.z[k]), mul(sa, y1[k])) for k in range(3))
    return ln.LaneFrame(x1, y2, z2, p)


def lanes_chain(dh: DHConstants, q):
    """DH recursion lane-wise: end frame, axes z[i] and origins p[i] (as the old ``lanes.chain``)."""
    f = ln.LaneFrame((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0), (0.0, 0.0, 0.0))
    zs, ps = [], []
    for i in range(dh.n):
        zs.append(f.z)
        ps.append(f.p)
        st, ct = sincos(ln.add(q[i], dh.offset[i]))
        f = lanes_dh_step(f, ct, st, dh.ca[i], dh.sa[i], dh.a[i], dh.d[i])
    return f, zs, ps


# --- CLIK on the DH chain (the speed baseline; non-kinematic pieces are the library's) -------------


def _clik_kinematics(arm: DHArm, q, cfg, with_grad: bool):
    from jaxclutter.kinematics.redundancy import TASK_ROWS

    end, z, p = joint_axes(arm, q)
    J_full = jacobian_from_axes(z, p, end.p)
    J = J_full[TASK_ROWS[cfg.task]]
    JJt = J @ J.T
    L = cholesky_unrolled(JJt, min_pivot=jnp.finfo(q.dtype).eps * jnp.trace(JJt))
    w_m = jnp.exp(sum(jnp.log(L[i][i]) for i in range(len(L))))
    dw_m = None
    if with_grad:
        H = jacobian_derivative(z, J_full[:3])[TASK_ROWS[cfg.task]]
        M = cholesky_solve(L, J)
        dw_m = w_m * jnp.einsum("ri,rij->j", M, H)
    return end, J, w_m, dw_m


def _joint_limit_grad(arm: DHArm, q):
    lo, hi = arm.lower.astype(q.dtype), arm.upper.astype(q.dtype)
    finite = jnp.isfinite(lo) & jnp.isfinite(hi)
    lo_f, hi_f = jnp.where(finite, lo, -1.0), jnp.where(finite, hi, 1.0)
    rng = jnp.maximum(hi_f - lo_f, jnp.finfo(q.dtype).tiny)
    return jnp.where(finite, -(q - 0.5 * (lo_f + hi_f)) / (arm.n * rng * rng), 0.0)


def clik_step(arm: DHArm, q, goal, cfg):
    """One CLIK step of Eq. (2.27) on the DH chain (the old ``ik.clik._step``)."""
    from jaxclutter.ik.clik import StepInfo, task_error

    end, J, w_m, dw_m = _clik_kinematics(arm, q, cfg, cfg.secondary == "manipulability")
    Ke, pos_err, ori_err = task_error(end, goal, cfg)
    if cfg.secondary == "none":
        qd_a = jnp.zeros_like(q)
    elif cfg.secondary == "joint_limits":
        qd_a = cfg.k0 * _joint_limit_grad(arm, q)
    else:
        qd_a = cfg.k0 * dw_m
    m = J.shape[0]
    A = J @ J.T + (cfg.damping**2) * jnp.eye(m, dtype=q.dtype)
    qd = qd_a + J.T @ spd_solve(A, Ke - J @ qd_a)
    dq = qd * cfg.dt
    peak = jnp.max(jnp.abs(dq))
    dq = dq * jnp.minimum(1.0, cfg.max_joint_step / jnp.maximum(peak, jnp.finfo(q.dtype).tiny))
    return q + dq, StepInfo(pos_err, ori_err, w_m)


def clik_rollout(arm: DHArm, q0, goal, cfg):
    """``cfg.horizon`` CLIK steps on the DH chain: a :class:`~jaxclutter.ik.clik.Rollout` with the same
    per-step diagnostics as the library's (the old ``ik.clik.clik_rollout``)."""
    from jaxclutter.ik.clik import Rollout, check_goal, task_error

    goal = check_goal(goal, cfg, q0.dtype)

    def body(q, _):
        q_next, info = clik_step(arm, q, goal, cfg)
        return q_next, (q, info)

    qT, (qs, infos) = lax.scan(body, q0, None, length=cfg.horizon)
    end, _, w_m, _ = _clik_kinematics(arm, qT, cfg, False)
    _, pe, oe = task_error(end, goal, cfg)
    cat = lambda xs, x: jnp.concatenate([xs, x[None]])  # noqa: E731
    return Rollout(q=cat(qs, qT), pos_err=cat(infos.pos_err, pe), ori_err=cat(infos.ori_err, oe),
                   w_m=cat(infos.w_m, w_m), reached=(pe <= cfg.tol_pos) & (oe <= cfg.tol_ori))


def lane_clik_step(dh: DHConstants, q, goal, task, secondary, g, eps, tiny):
    """One lane-wise CLIK step on the DH chain: the library's step with the DH chain plugged in."""
    from jaxclutter.ik.batched import lane_step

    return lane_step(dh, q, goal, task, secondary, g, eps, tiny, chain=lanes_chain)


def clik_rollout_lanes(dh: DHConstants, q0, goal, cfg):
    """Lane-wise CLIK rollouts of a batch on the DH chain, with the library's per-step diagnostics: a
    :class:`~jaxclutter.ik.clik.Rollout` with q (B, T + 1, n) (the old ``ik.batched._lanes_rollout``)."""
    from jaxclutter.ik.batched import TASK_SIZE, concrete_gains, lane_manipulability, lane_task_error
    from jaxclutter.ik.clik import Rollout, check_goal

    goal = check_goal(goal, cfg, q0.dtype, batch=q0.shape[0])
    g = concrete_gains(cfg)
    fi = jnp.finfo(q0.dtype)
    eps = float(fi.eps)
    gl = [goal[:, k] for k in range(goal.shape[1])]
    like = q0[:, 0]

    def body(qs, _):
        qn, info = lane_clik_step(dh, list(qs), gl, cfg.task, cfg.secondary, g, eps, float(fi.tiny))
        return tuple(ln.full(x, like) for x in qn), (jnp.stack(qs, 1), *(ln.full(x, like) for x in info))

    qT, (qs, pe, oe, wm) = lax.scan(body, tuple(q0[:, i] for i in range(dh.n)), None, length=cfg.horizon)
    end, zs, ps = lanes_chain(dh, list(qT))
    _, w_last = lane_manipulability(ln.jacobian(zs, ps, end.p)[:TASK_SIZE[cfg.task]], eps)
    _, pe_last, oe_last = lane_task_error(end, gl, cfg.task, g)
    last = [ln.full(x, like) for x in (pe_last, oe_last, w_last)]
    cat = lambda xs, x: jnp.concatenate([jnp.moveaxis(xs, 0, 1), x[:, None]], axis=1)  # noqa: E731
    return Rollout(q=cat(qs, jnp.stack(qT, 1)), pos_err=cat(pe, last[0]), ori_err=cat(oe, last[1]),
                   w_m=cat(wm, last[2]), reached=(last[0] <= g.tol_pos) & (last[1] <= g.tol_ori))
