"""Rigid-body dynamics of DH chains (thesis Sec. 2.1.2 and 2.1.4, Eq. 2.39-2.42).

``tau = M(q) qdd + C(q, qd) qd + g(q)`` at the link side (no rotor inertia, no friction), with the
inertial parameters of each link in its DH frame (module docstring of :mod:`jaxclutter.robot`) and
gravity ``g0 = (0, 0, -9.81)`` m/s^2 in the base frame.

Every function is pure, unjitted and single-instance; batch with ``jax.vmap``.

Forward pass (``lax.scan`` over the links, base frame), for link i rotating about ``z_{i-1}``
through ``p_{i-1}``::

    w_i  = w_{i-1} + qd_i z_{i-1}
    wd_i = wd_{i-1} + qdd_i z_{i-1} + qd_i w_{i-1} x z_{i-1}
    a_i  = a_{i-1} + wd_i x r_i + w_i x (w_i x r_i),   r_i = p_i - p_{i-1},  a_0 = -g0

(``a_i`` is the acceleration of the origin of DH frame i, gravity included). The wrench of link i
about that origin, in frame i, is ``f = m a + wd x h + w x (w x h)``, ``n = L wd + w x (L w) + h x a``
(``h = m c``), linear in ``pi_i``. The backward pass accumulates ``F_i = f_i + F_{i+1}`` and the
subtree moment about the base origin, ``tau_i = z_{i-1} . (N_i - p_{i-1} x F_i)``.

Why a scan and link-vectorised arrays rather than a python-unrolled recursion: unrolled (python loop,
or ``lax.scan(unroll=True)``), XLA fuses the whole chain into element-wise kernels that re-compute
shared sub-expressions in every consumer, which for the 7-link arm compiled slowly and ran RNEA two
orders of magnitude slower under vmap (RESULTS.md, "Dynamics, regressor and base parameters"). The
scan body is compiled once and everything after it is a few array operations over the (n,) or (n, n) link axes.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from jaxclutter.core.chain import Frame, base_frame, dh_step
from jaxclutter.core.linalg import spd_solve
from jaxclutter.robot import Array, Robot, check_q

GRAVITY = (0.0, 0.0, -9.81)


def _local(R: Array, v: Array) -> Array:
    """``R^T v`` for R (..., 3, 3) and v (..., 3), element-wise."""
    return R[..., 0, :] * v[..., 0:1] + R[..., 1, :] * v[..., 1:2] + R[..., 2, :] * v[..., 2:3]


def _base(R: Array, v: Array) -> Array:
    """``R v`` for R (..., 3, 3) and v (..., 3), element-wise."""
    return R[..., :, 0] * v[..., None, 0] + R[..., :, 1] * v[..., None, 1] + R[..., :, 2] * v[..., None, 2]


def check_pi(robot: Robot, pi_full: Array, name: str = "pi_full") -> Array:
    """Checks a (10 n,) parameter vector at trace time.

    Raises:
      ValueError: naming the argument, for a wrong shape or (when concrete) NaN/inf.
    """
    pi_full = jnp.asarray(pi_full)
    if pi_full.shape != (10 * robot.n,):
        raise ValueError(
            f"{name} must have shape ({10 * robot.n},) = 10 parameters x {robot.n} links for robot "
            f"'{robot.name}', got {pi_full.shape}"
        )
    if not isinstance(pi_full, jax.core.Tracer) and not np.all(np.isfinite(np.asarray(pi_full))):
        raise ValueError(f"{name} contains NaN or inf")
    return pi_full


def check_g0(g0, dtype) -> Array:
    """Gravity (3,) [m/s^2, base frame] as an array of ``dtype`` (default :data:`GRAVITY`); ValueError on a bad shape."""
    g0 = jnp.asarray(GRAVITY if g0 is None else g0, dtype)
    if g0.shape != (3,):
        raise ValueError(f"g0 must have shape (3,), got {g0.shape}")
    return g0


def check_state(robot: Robot, q, qd, qdd):
    """Checks (q, qd, qdd), each (n,), and returns them in q's dtype; ValueError names the bad one."""
    q = check_q(robot, q, "q")
    qd = check_q(robot, qd, "qd").astype(q.dtype)
    qdd = check_q(robot, qdd, "qdd").astype(q.dtype)
    return q, qd, qdd


def _frame_poses(robot: Robot, q: Array) -> tuple[Array, Array]:
    """Rotations (n + 1, 3, 3) and origins (n + 1, 3) of DH frames 0..n at q [base frame, m]."""
    dtype = q.dtype

    def step(f: Frame, x):
        f = dh_step(f, *x)
        return f, f

    zero = jnp.zeros_like(q)
    _, fs = jax.lax.scan(step, base_frame(dtype), soa_scan_inputs(robot, q, zero, zero)[:5])
    R = jnp.concatenate([jnp.eye(3, dtype=dtype)[None], jnp.stack([fs.x, fs.y, fs.z], axis=-1)])
    p = jnp.concatenate([jnp.zeros((1, 3), dtype), fs.p])
    return R, p


def _inertia_matrices(P: Array) -> Array:
    """(n, 3, 3) L of the (n, 10) parameters."""
    return jnp.stack([jnp.stack([P[:, 4], P[:, 5], P[:, 6]], -1),
                      jnp.stack([P[:, 5], P[:, 7], P[:, 8]], -1),
                      jnp.stack([P[:, 6], P[:, 8], P[:, 9]], -1)], -2)


class V3(NamedTuple):
    """A 3-vector as three scalars (each (B,) under vmap: contiguous, SIMD-friendly)."""

    x: Array
    y: Array
    z: Array

    def __add__(self, o):  # type: ignore[override]
        return V3(self.x + o.x, self.y + o.y, self.z + o.z)

    def __sub__(self, o):
        return V3(self.x - o.x, self.y - o.y, self.z - o.z)

    def __mul__(self, s):  # type: ignore[override]
        return V3(self.x * s, self.y * s, self.z * s)

    __rmul__ = __mul__


def cross3(u: V3, v: V3) -> V3:
    """Cross product ``u x v`` of two :class:`V3`."""
    return V3(u.y * v.z - u.z * v.y, u.z * v.x - u.x * v.z, u.x * v.y - u.y * v.x)


def dot3(u: V3, v: V3) -> Array:
    """Dot product of two :class:`V3` (a scalar, or (B,) under vmap)."""
    return u.x * v.x + u.y * v.y + u.z * v.z


def to_base(f: Frame, v: V3) -> V3:
    """Base-frame components of a vector given in frame f (``R v``)."""
    return f.x * v.x + f.y * v.y + f.z * v.z


def soa_scan_inputs(robot: Robot, q: Array, qd: Array, qdd: Array) -> tuple:
    """Per-link scan inputs ``(theta, cos alpha, sin alpha, a, d, qd, qdd)``, each (n,)."""
    dtype = q.dtype
    return (q + robot.offset.astype(dtype), jnp.cos(robot.alpha).astype(dtype), jnp.sin(robot.alpha).astype(dtype),
            robot.a.astype(dtype), robot.d.astype(dtype), qd, qdd)


def soa_init(g0: Array) -> tuple:
    """Initial carry of :func:`soa_link_step`: base frame, zero velocities, ``a_0 = -g0``."""
    o, l = jnp.zeros((), g0.dtype), jnp.ones((), g0.dtype)
    zero = V3(o, o, o)
    return (V3(l, o, o), V3(o, l, o), V3(o, o, l), zero, zero, zero, V3(-g0[0], -g0[1], -g0[2]))


def soa_link_step(carry: tuple, x: tuple):
    """One link of the forward Newton-Euler pass (module docstring) on three-scalar vectors.

    Args:
      carry: (x, y, z, p) of DH frame i-1 and (w, wd, a) of link i-1, base frame.
      x: scan inputs of joint i (:func:`soa_scan_inputs`).

    Returns:
      (new carry, z_{i-1}, p_{i-1}, DH frame i, (w, wd, a) of link i in frame i).
    """
    X, Y, Z, p, w, wd, acc = carry
    th, ca, sa, a, d, qd_i, qdd_i = x
    f = dh_step(Frame(X, Y, Z, p), th, ca, sa, a, d)
    wd = wd + Z * qdd_i + cross3(w, Z) * qd_i
    w = w + Z * qd_i
    r = f.p - p
    acc = acc + cross3(wd, r) + cross3(w, cross3(w, r))
    loc = lambda v: V3(dot3(f.x, v), dot3(f.y, v), dot3(f.z, v))  # noqa: E731
    return (f.x, f.y, f.z, f.p, w, wd, acc), Z, p, f, (loc(w), loc(wd), loc(acc))


def rnea(robot: Robot, pi_full: Array, q: Array, qd: Array, qdd: Array, g0: Array | None = None) -> Array:
    """Inverse dynamics by recursive Newton-Euler, Eq. (2.42).

    Two ``lax.scan`` passes over the links (forward: motion and link wrench; backward: subtree
    wrench and torque) on 3-vectors held as three scalars, so that under ``vmap`` every operation is
    element-wise on contiguous (B,) arrays.

    Args:
      robot: the chain.
      pi_full: (10 n,) inertial parameters, link-major, each in its DH frame (thesis order).
      q, qd, qdd: (n,) joint positions, velocities, accelerations [rad, rad/s, rad/s^2].
      g0: (3,) gravity in the base frame [m/s^2]; default (0, 0, -9.81).

    Returns:
      tau: (n,) joint torques at the link side [N m].

    Raises:
      ValueError: naming the argument, for wrong shapes or non-finite concrete input.
    """
    q, qd, qdd = check_state(robot, q, qd, qdd)
    dtype = q.dtype
    P = check_pi(robot, pi_full).astype(dtype).reshape(robot.n, 10)
    g0 = check_g0(g0, dtype)
    xs = soa_scan_inputs(robot, q, qd, qdd) + (P,)

    def forward(carry, x):
        carry, z, p, f, (wl, wdl, al) = soa_link_step(carry, x[:7])
        prm = x[7]
        m, h = prm[0], V3(prm[1], prm[2], prm[3])
        xx, xy, xz, yy, yz, zz = (prm[k] for k in range(4, 10))
        L = lambda v: V3(xx * v.x + xy * v.y + xz * v.z, xy * v.x + yy * v.y + yz * v.z,  # noqa: E731
                          xz * v.x + yz * v.y + zz * v.z)
        fl = al * m + cross3(wdl, h) + cross3(wl, cross3(wl, h))
        nl = L(wdl) + cross3(wl, L(wl)) + cross3(h, al)
        fw = to_base(f, fl)
        nw = to_base(f, nl) + cross3(f.p, fw)  # about the base origin
        return carry, (z, p, fw, nw)

    def backward(carry, x):
        F, N = carry
        z, p, fw, nw = x
        F, N = F + fw, N + nw
        return (F, N), dot3(z, N - cross3(p, F))  # subtree moment about p_{i-1}, along z_{i-1}

    _, per_link = jax.lax.scan(forward, soa_init(g0), xs)
    zero = V3(*jnp.zeros((3,), dtype))
    _, tau = jax.lax.scan(backward, (zero, zero), per_link, reverse=True)
    return tau


def bias_forces(robot: Robot, pi_full: Array, q: Array, qd: Array, g0: Array | None = None) -> Array:
    """``C(q, qd) qd + g(q)``, Eq. (2.42) with ``qdd = 0``.

    Args:
      robot: the chain. pi_full: (10 n,). q, qd: (n,) [rad, rad/s]. g0: (3,) gravity [m/s^2].

    Returns:
      (n,) [N m].
    """
    q = check_q(robot, q, "q")
    return rnea(robot, pi_full, q, qd, jnp.zeros_like(q), g0)


def gravity(robot: Robot, pi_full: Array, q: Array, g0: Array | None = None) -> Array:
    """Gravity torques ``g(q)`` (Eq. 2.41).

    Args:
      robot: the chain. pi_full: (10 n,). q: (n,) [rad]. g0: (3,) gravity [m/s^2].

    Returns:
      (n,) [N m].
    """
    q = check_q(robot, q, "q")
    z = jnp.zeros_like(q)
    return rnea(robot, pi_full, q, z, z, g0)


def coriolis(robot: Robot, pi_full: Array, q: Array, qd: Array) -> Array:
    """Coriolis and centrifugal torques ``C(q, qd) qd`` (no gravity).

    Args:
      robot: the chain. pi_full: (10 n,). q, qd: (n,) [rad, rad/s].

    Returns:
      (n,) [N m].
    """
    q = check_q(robot, q, "q")
    return rnea(robot, pi_full, q, qd, jnp.zeros_like(q), jnp.zeros(3, q.dtype))


def link_jacobians(R: Array, p: Array) -> tuple[Array, Array]:
    """Jacobians of the origins of DH frames 1..n, each in its own frame.

    Args:
      R: (n + 1, 3, 3) rotations and p: (n + 1, 3) origins of DH frames 0..n (base frame).

    Returns:
      (Jv, Jw): (n, n, 3) each; ``Jv[i, j]`` is the linear velocity of the origin of frame i + 1 per
      unit ``qd_j`` in frame i + 1, zero for j > i (later joints do not move link i + 1).
    """
    n = R.shape[0] - 1
    z, p0 = R[:-1, :, 2], p[:-1]  # joint axes and points (n, 3)
    R1, p1 = R[1:], p[1:]
    mask = (jnp.arange(n)[None, :] <= jnp.arange(n)[:, None])[..., None]
    lin = jnp.cross(z[None, :, :], p1[:, None, :] - p0[None, :, :])
    Jv = jnp.where(mask, _local(R1[:, None], lin), 0)
    Jw = jnp.where(mask, _local(R1[:, None], jnp.broadcast_to(z[None], (n, n, 3))), 0)
    return Jv, Jw


def mass_matrix(robot: Robot, pi_full: Array, q: Array) -> Array:
    """Joint-space inertia matrix ``M(q)`` (Eq. 2.33) as ``sum_i J_i^T M_i J_i``.

    ``M_i = [[m I, -S(h)], [S(h), L]]`` is the spatial inertia of link i about the origin of DH
    frame i and ``J_i`` the (6, n) Jacobian of that origin, both in frame i (so no inertia is rotated).

    Args:
      robot: the chain. pi_full: (10 n,) inertial parameters. q: (n,) [rad].

    Returns:
      M: (n, n) symmetric [kg m^2]; positive definite for physically consistent parameters.
    """
    q = check_q(robot, q, "q")
    P = check_pi(robot, pi_full).astype(q.dtype).reshape(robot.n, 10)
    Jv, Jw = link_jacobians(*_frame_poses(robot, q))
    m, h, L = P[:, 0], P[:, 1:4], _inertia_matrices(P)
    Wh = jnp.cross(Jw, h[:, None, :])
    LJw = _base(L[:, None], Jw)
    X = jnp.einsum("ijc,ikc->jk", Jv, Wh)
    return (jnp.einsum("i,ijc,ikc->jk", m, Jv, Jv) + X + X.T + jnp.einsum("ijc,ikc->jk", Jw, LJw))


def forward_dynamics(robot: Robot, pi_full: Array, q: Array, qd: Array, tau: Array,
                     g0: Array | None = None) -> Array:
    """Joint accelerations ``qdd = M(q)^-1 (tau - C qd - g)`` (Eq. 2.39), unrolled Cholesky solve.

    Args:
      robot: the chain. pi_full: (10 n,) physically consistent parameters. q, qd, tau: (n,)
        [rad, rad/s, N m]. g0: (3,) gravity [m/s^2].

    Returns:
      qdd: (n,) [rad/s^2].

    Raises:
      ValueError: for wrong shapes, and, when ``pi_full`` is concrete, for a link that is not
        physically consistent (``M`` could then be singular or indefinite).
    """
    from jaxclutter.dynamics.inertia import check_physical

    pi_full = check_pi(robot, pi_full)
    if not isinstance(pi_full, jax.core.Tracer):
        check_physical(np.asarray(pi_full), robot.n, "pi_full")
    q = check_q(robot, q, "q")
    tau = check_q(robot, tau, "tau").astype(q.dtype)
    M = mass_matrix(robot, pi_full, q)
    b = bias_forces(robot, pi_full, q, qd, g0)
    return spd_solve(M, tau - b)
