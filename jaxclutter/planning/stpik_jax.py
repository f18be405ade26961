"""The STPIK tracker of :mod:`.stpik` compiled with JAX: every step of a path in one call.

:func:`track` is :func:`~jaxclutter.planning.stpik.stpik_track` written as one traced function: a
``lax.while_loop`` over the waypoints (stopping when every path has failed, as the NumPy loop does),
a ``fori_loop`` over each waypoint's substeps, a ``while_loop`` over the activation passes of each
step (stopping when no task joins, batch-wide as in NumPy), and the final settling steps. The task
geometry, the activation test and the step limit are the functions of :mod:`._stpik_core` that the NumPy tracker runs, here with
``jax.numpy`` (one implementation, two array namespaces); the level solve (:func:`_solve_levels`) is
the same recursion written for one loop body. Everything runs in float64, so the two trackers agree
to rounding.

A NumPy step costs about a millisecond of Python and NumPy dispatch whatever the batch; compiled,
a whole path is one call. :class:`CompiledTracker` (host side) sends one path per call, its waypoints
padded to a multiple of ``W_BUCKET`` (never visited) and the bottles to a power of two (the padded
ones absent), so a planner compiles one shape per scene size once per process and reuses it for
every query (a persistent compilation cache, set by the caller, keeps it across processes).
"""

from __future__ import annotations

import dataclasses
import functools

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax

from jaxclutter.planning._stpik_core import activate, limited_step, tasks
from jaxclutter.planning.stpik import Geometry, STPIKConfig, Track
from jaxclutter.robot import Robot

W_BUCKET = 128
"""Waypoint counts are padded up to a multiple of this: one compiled shape serves every path a planner
tracks (the loop visits only the real waypoints, so the padding costs a little memory, no steps)."""


def _spd_solve(A, b):
    """A x = b for a batch of SPD (B, n, n) matrices and right-hand sides (B, n, k) (Cholesky)."""
    return jax.scipy.linalg.cho_solve((jnp.linalg.cholesky(A), True), b)


def _solve_levels(J_ee, e_ee, levels, active, cfg: STPIKConfig):
    """The level solve of :func:`~jaxclutter.planning.stpik.stpik_step`, traced: the same recursion
    (Eq. 3.2), with the set-based levels padded to the same number of rows so that one ``fori_loop`` body serves them
    all (a level with no active task is skipped, as in NumPy; its rows would add exact zeros),
    ``pinv(A) r`` computed as ``(A^T A + lambda^2 I)^-1 (A^T r)`` and the null-space projector
    ``I - (M + lambda^2 I)^-1 M`` as ``lambda^2 (M + lambda^2 I)^-1`` (equal in exact arithmetic)."""
    B, _, n = J_ee.shape
    K = max(J.shape[1] for J, _, _ in levels)
    lam2 = cfg.damping**2
    eye = jnp.eye(n)

    def pad(x):
        return jnp.pad(x, [(0, 0), (0, K - x.shape[1])] + [(0, 0)] * (x.ndim - 2))

    Js = jnp.stack([pad(J * act[..., None]) for (J, _, _), act in zip(levels, active)])
    rs = jnp.stack([pad(jnp.where(act, cfg.gain_set * (d_act - sig), 0.0)) for (_, sig, d_act), act in zip(levels, active)])
    any_act = jnp.stack([jnp.any(act) for act in active])

    def add_task(Jm, r, dq, N):
        """dq + pinv(Jm N) (r - Jm dq)."""
        A = Jm @ N
        At = jnp.swapaxes(A, 1, 2)
        resid = r - jnp.einsum("bkn,bn->bk", Jm, dq)
        return dq + _spd_solve(At @ A + lam2 * eye, jnp.einsum("bnk,bk->bn", At, resid)[..., None])[..., 0]

    def level(k, c):
        def do(c):
            dq, Macc, N = c
            Jm = Js[k]
            dq = add_task(Jm, rs[k], dq, N)
            Macc = Macc + jnp.swapaxes(Jm, 1, 2) @ Jm
            return dq, Macc, lam2 * _spd_solve(Macc + lam2 * eye, jnp.broadcast_to(eye, (B, n, n)))

        return lax.cond(any_act[k], do, lambda c: c, c)

    c0 = (jnp.zeros((B, n)), jnp.zeros((B, n, n)), jnp.broadcast_to(eye, (B, n, n)))
    dq, _, N = lax.fori_loop(0, len(levels), level, c0)
    return add_task(J_ee, e_ee, dq, N)


def _frames(robot: Robot, q, keep):
    """DH frames (B, n+1, 4, 4) at q (B, n): the column recursion of :func:`jaxclutter.link_poses` with
    every joint's sin/cos computed once up front and each frame materialised (``keep``) before the next
    reads it (fused, XLA:CPU re-evaluates the chain and the sines once per element of each frame)."""
    B, n = q.shape
    th = q + jnp.asarray(robot.offset, q.dtype)
    ct, st = keep(jnp.cos(th), jnp.sin(th))
    ca, sa = jnp.cos(jnp.asarray(robot.alpha, q.dtype)), jnp.sin(jnp.asarray(robot.alpha, q.dtype))
    a, d = jnp.asarray(robot.a, q.dtype), jnp.asarray(robot.d, q.dtype)
    e = jnp.broadcast_to(jnp.eye(3, dtype=q.dtype), (B, 3, 3))
    x, y, z, p = e[:, 0], e[:, 1], e[:, 2], jnp.zeros((B, 3), q.dtype)
    cols = [(x, y, z, p)]
    for i in range(n):
        c, s = ct[:, i:i + 1], st[:, i:i + 1]
        x1, y1 = c * x + s * y, c * y - s * x
        p = p + d[i] * z + a[i] * x1
        x, y, z = x1, ca[i] * y1 + sa[i] * z, ca[i] * z - sa[i] * y1
        x, y, z, p = keep(x, y, z, p)
        cols.append((x, y, z, p))
    R = jnp.stack([jnp.stack(f[:3], -1) for f in cols], 1)  # (B, n+1, 3, 3)
    P = jnp.stack([f[3] for f in cols], 1)
    top = jnp.concatenate([R, P[..., None]], -1)
    bottom = jnp.broadcast_to(jnp.array([0.0, 0.0, 0.0, 1.0], q.dtype), (B, n + 1, 1, 4))
    return keep(jnp.concatenate([top, bottom], -2))


def _pow2(k: int, lo: int = 1) -> int:
    """The smallest power of two >= max(k, lo)."""
    return max(lo, 1 << (max(k, 1) - 1).bit_length())


def track(robot: Robot, geo: Geometry, present, q0, path_p, path_R, n_way, cfg: STPIKConfig):
    """Traced twin of :func:`~jaxclutter.planning.stpik.stpik_track` (call it under float64).

    Args:
      robot: the chain. geo: collision geometry (arrays may be traced; ``caps`` concrete).
      present: (B, M) bool. q0: (B, n) [rad]. path_p: (B, W, 3) [m]. path_R: (B, W, 3, 3).
      n_way: () int, waypoints actually tracked (<= W; later ones are padding and never visited).
      cfg: settings (static).

    Returns:
      (q (B, W, n), pos_err (B, W), ori_err (B, W), min_obs (B,), min_self (B,), joint_ok (B,), ok (B,));
      entries at and beyond ``n_way`` are padding.
    """
    B, W = path_p.shape[:2]
    n = q0.shape[1]

    def keep(*x):  # materialise results that many terms read (XLA would recompute them per element)
        return lax.optimization_barrier(x[0] if len(x) == 1 else x)

    def terms(q, p_d, R_d):
        T = _frames(robot, q, keep)
        return tasks(robot, geo, present, q, p_d, R_d, cfg, T=T, xp=jnp, keep=keep)

    def step(q, p_d, R_d):
        J_ee, e_ee, levels, stats = terms(q, p_d, R_d)
        Jt = jnp.swapaxes(J_ee, 1, 2)
        dq0 = _spd_solve(Jt @ J_ee + cfg.damping**2 * jnp.eye(n), jnp.einsum("bnk,bk->bn", Jt, e_ee)[..., None])[..., 0]
        active0 = tuple(jnp.zeros(sig.shape, bool) for _, sig, _ in levels)

        def cond(c):
            k, _, _, grew = c
            return (k < cfg.passes) & grew

        def body(c):
            k, dq, active, _ = c
            active, grew = activate(levels, list(active), dq, jnp)
            dq = lax.cond(grew, lambda: _solve_levels(J_ee, e_ee, levels, active, cfg), lambda: dq)
            return k + 1, dq, tuple(active), grew

        _, dq, _, _ = lax.while_loop(cond, body, (0, dq0, active0, jnp.array(True)))
        return limited_step(q, dq, cfg, jnp), stats

    inf = jnp.full((B,), jnp.inf)
    z = jnp.zeros((B, W))

    def way_cond(c):
        w, alive = c[0], c[-1]
        return (w < n_way) & jnp.any(alive)

    def way_body(c):
        w, q, qs, pe, oe, mo, ms, jok, pe_max, _ = c
        p_d, R_d = path_p[:, w], path_R[:, w]

        def sub(_, s):
            q, mo, ms, jok, _, _ = s
            q, (pe_w, oe_w, do, dsf, jl) = step(q, p_d, R_d)
            return q, jnp.minimum(mo, do), jnp.minimum(ms, dsf), jok & jl, pe_w, oe_w

        q, mo, ms, jok, pe_w, oe_w = lax.fori_loop(0, cfg.substeps, sub, (q, mo, ms, jok, inf, inf))
        qs, pe, oe = qs.at[:, w].set(q), pe.at[:, w].set(pe_w), oe.at[:, w].set(oe_w)
        pe_max = jnp.maximum(pe_max, pe_w)
        alive = jok & (mo > cfg.min_obs) & (ms > cfg.min_self) & (pe_max <= cfg.tol_track)
        return w + 1, q, qs, pe, oe, mo, ms, jok, pe_max, alive

    c0 = (jnp.array(0), q0, jnp.zeros((B, W, n)), z, z, inf, inf, jnp.ones(B, bool), jnp.zeros(B),
          jnp.ones(B, bool))
    w, q, qs, pe, oe, mo, ms, jok, _, _ = lax.while_loop(way_cond, way_body, c0)
    idx = jnp.arange(W)
    last = n_way - 1

    def early(_):  # every path failed before the last waypoint (NumPy's early return)
        after = idx[None] >= w
        return (jnp.where(after[..., None], q[:, None], qs), jnp.where(after, jnp.inf, pe),
                jnp.where(after, jnp.inf, oe), mo, ms, jok, jnp.zeros(B, bool))

    def finish(_):
        p_d, R_d = path_p[:, last], path_R[:, last]

        def settle(_, s):
            q, mo, ms, jok = s
            q, (_, _, do, dsf, jl) = step(q, p_d, R_d)
            return q, jnp.minimum(mo, do), jnp.minimum(ms, dsf), jok & jl

        qf, mof, msf, jokf = lax.fori_loop(0, cfg.final_steps, settle, (q, mo, ms, jok))
        pe_f, oe_f = terms(qf, p_d, R_d)[3][:2]
        qs2, pe2, oe2 = qs.at[:, last].set(qf), pe.at[:, last].set(pe_f), oe.at[:, last].set(oe_f)
        pe_all = jnp.max(jnp.where(idx[None] < n_way, pe2, -jnp.inf), axis=1)
        ok = (jokf & (mof > cfg.min_obs) & (msf > cfg.min_self) & (pe_all <= cfg.tol_track)
              & (pe_f <= cfg.tol_pos) & (oe_f <= cfg.tol_ori))
        return qs2, pe2, oe2, mof, msf, jokf, ok

    return lax.cond(w < n_way, early, finish, None)


@functools.lru_cache(maxsize=None)
def _compiled(caps_key, cfg: STPIKConfig, floor_box: bool):
    """The jitted :func:`track` for one capsule model, configuration and floor kind (host-edge)."""
    caps = _CAPS[caps_key]

    def f(robot, bottle_xy, bottle_z, bottle_r, floor_z, front_y, floor_xy, present, q0, path_p, path_R, n_way):
        geo = Geometry(caps, bottle_xy, bottle_z, bottle_r, floor_z, front_y,
                       tuple(floor_xy[k] for k in range(4)) if floor_box else None)
        return track(robot, geo, present, q0, path_p, path_R, n_way, cfg)

    return jax.jit(f)


_CAPS: dict = {}


def _caps_key(caps) -> tuple:
    key = (caps.names, caps.frame.tobytes(), caps.p0.tobytes(), caps.p1.tobytes(), caps.radius.tobytes(),
           caps.self_pairs.tobytes())
    _CAPS.setdefault(key, caps)
    return key


@dataclasses.dataclass
class CompiledTracker:
    """Host-side front of :func:`track` with the contract of :func:`~jaxclutter.planning.stpik.stpik_track`.

    Each path of a batch is tracked by its own call (one path per call is the cheapest compiled shape
    on a CPU, and a path that fails stops alone); the NumPy tracker couples a batch only through its
    shared stopping tests, which change no path's result. Waypoints are padded to a multiple of
    ``W_BUCKET`` and bottles to a power of two (module docstring). Compiled functions are shared by
    every tracker of the process with the same capsules, configuration and floor kind; ``shapes``
    holds the (waypoints, bottles) shapes this tracker has sent.
    """
    shapes: set = dataclasses.field(default_factory=set)

    def __call__(self, robot: Robot, geo: Geometry, present: np.ndarray, q0: np.ndarray, path_p: np.ndarray,
                 path_R: np.ndarray, cfg: STPIKConfig = STPIKConfig()) -> Track:
        """Same arguments and result as :func:`~jaxclutter.planning.stpik.stpik_track` (entries of a
        path after the waypoint where it failed may differ: they are no part of the verdict)."""

        present = np.asarray(present)
        q0, path_p, path_R = (np.asarray(x, float) for x in (q0, path_p, path_R))
        if q0.ndim != 2 or path_p.ndim != 3 or path_p.shape[-1] != 3 or path_R.shape != path_p.shape + (3,):
            raise ValueError("stpik tracker needs q0 (B, n), path_p (B, W, 3) and path_R (B, W, 3, 3); got "
                             f"{q0.shape}, {path_p.shape}, {path_R.shape}")
        B, W = path_p.shape[:2]
        M = np.asarray(geo.bottle_xy).shape[0]
        if q0.shape != (B, robot.n) or present.shape != (B, M) or present.dtype != bool or W < 1 or M < 1:
            raise ValueError(f"stpik tracker: q0 {q0.shape} and present {present.shape} ({present.dtype}) must be "
                             f"({B}, {robot.n}) and ({B}, {M}) bool for {B} paths of {W} waypoints and {M} bottles")
        if not (np.all(np.isfinite(q0)) and np.all(np.isfinite(path_p)) and np.all(np.isfinite(path_R))):
            raise ValueError("stpik tracker: q0, path_p and path_R must be finite")
        Wp, Mp = W_BUCKET * -(-W // W_BUCKET), _pow2(M, 8)
        ways = np.minimum(np.arange(Wp), W - 1)
        pres = np.zeros((B, Mp), bool)
        pres[:, :M] = present
        xy = np.zeros((Mp, 2))
        xy[:M] = geo.bottle_xy
        bz = np.broadcast_to(np.asarray(geo.bottle_z, float), (M, 2))[np.minimum(np.arange(Mp), M - 1)]
        floor = np.zeros(4) if geo.floor_xy is None else np.asarray(geo.floor_xy, float)
        fn = _compiled(_caps_key(geo.caps), cfg, geo.floor_xy is not None)
        self.shapes.add((Wp, Mp))
        outs = []
        with jax.enable_x64(True):
            for b in range(B):
                out = fn(robot, xy, bz, float(geo.bottle_r), float(geo.floor_z), float(geo.front_y), floor,
                         pres[b:b + 1], q0[b:b + 1], path_p[b:b + 1, ways], path_R[b:b + 1, ways], np.int64(W))
                outs.append([np.asarray(x) for x in out])
        q, pe, oe, mo, ms, jok, ok = (np.concatenate(x) for x in zip(*outs))
        return Track(q[:, :W], pe[:, :W], oe[:, :W], mo, ms, jok, ok)
