"""Rigid-body dynamics of serial chains (thesis Sec. 2.1.2 and 2.1.4, Eq. 2.39-2.42).

``tau = M(q) qdd + C(q, qd) qd + g(q)`` at the link side (no rotor inertia, no friction: the robot's
``armature``, ``damping`` and ``friction`` are not used here), with the inertial parameters of each
link about its link frame (module docstring of :mod:`jaxclutter.robot`) and gravity
``g0 = (0, 0, -9.81)`` m/s^2 in the world frame.

Every function is pure, unjitted and single-instance; batch with ``jax.vmap``.

Forward pass (``lax.scan`` over the joints, world frame), on the step frames N_i of
:mod:`jaxclutter.core.chain` (joint i turns about, or slides along, ``z_i`` through ``p_i``, the z
axis and origin of N_i)::

    revolute:  w_i = w_{i-1} + qd_i z_i,   wd_i = wd_{i-1} + qdd_i z_i + qd_i w_{i-1} x z_i
    prismatic: w_i = w_{i-1},              wd_i = wd_{i-1}
    a_{i+1} = a_i + wd_i x r + w_i x (w_i x r)  [+ 2 qd_i w_i x z_i + qdd_i z_i, prismatic],
              r = p_{i+1} - p_i,  a_0 = -g0

(``a_i`` is the acceleration of the origin of N_i, gravity included; the link frame's origin is
reached from N_{i+1} by the same rigid-body rule). The wrench of link i about its link-frame origin,
in that frame, is ``f = m a + wd x h + w x (w x h)``, ``n = L wd + w x (L w) + h x a`` (``h = m c``),
linear in ``pi_i``. The backward pass sums ``F_i = f_i + F_{i+1}`` and the subtree moment about the
world origin (reverse cumulative sums over the links: one scan fewer, which more than halved the
time of one call); ``tau_i = z_i . (N_i - p_i x F_i)`` (revolute) or ``z_i . F_i`` (prismatic).

On one configuration (no ``vmap``) the same quantities are computed in spatial form about the world
origin instead (:func:`_rnea_links`), and ``M(q)`` by the composite-rigid-body algorithm in that
form (:func:`mass_matrix`).

Why a scan and link-vectorised arrays rather than a python-unrolled recursion: unrolled (python loop,
or ``lax.scan(unroll=True)``), XLA fuses the whole chain into element-wise kernels that re-compute
shared sub-expressions in every consumer, which for the 7-link arm compiled slowly and ran RNEA two
orders of magnitude slower under vmap. The scan body is compiled once and everything after it is a
few array operations over the (n,) or (n, n) link axes.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax.custom_batching import custom_vmap

from jaxclutter.core.chain import (ChainForm, chain_form, is_concrete, link_frames, start_scalars, step_frames, step_inputs,
                                   step_scalars)
from jaxclutter.core.linalg import spd_solve
from jaxclutter.robot import Array, Robot, check_q

GRAVITY = (0.0, 0.0, -9.81)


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
    """Gravity (3,) [m/s^2, world frame] as an array of ``dtype`` (default :data:`GRAVITY`); ValueError on a bad shape."""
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


def to_base(f: "LinkFrame", v: V3) -> V3:
    """World-frame components of a vector given in frame f (``R v``)."""
    return f.x * v.x + f.y * v.y + f.z * v.z


class LinkFrame(NamedTuple):
    """A frame as columns x, y, z and origin p, each a :class:`V3` [world frame]."""

    x: V3
    y: V3
    z: V3
    p: V3


def _flat(f: LinkFrame) -> tuple:
    return tuple(f.x) + tuple(f.y) + tuple(f.z) + tuple(f.p)


def _unflat(t: tuple) -> LinkFrame:
    return LinkFrame(V3(*t[0:3]), V3(*t[3:6]), V3(*t[6:9]), V3(*t[9:12]))


def motion_inputs(form: ChainForm, q: Array, qd: Array, qdd: Array) -> dict:
    """Per-joint scan inputs of :func:`motion_step`: the chain step, qd, qdd, and (when needed) the
    prismatic mask and the link-frame offsets G."""
    dtype = q.dtype
    return dict(step=step_inputs(form, q), qd=qd, qdd=qdd,
                pri=None if form.all_revolute else jnp.asarray(~np.asarray(form.revolute), dtype),
                G=None if form.links_at_steps else jnp.asarray(form.G, dtype))


def motion_init(form: ChainForm, g0: Array) -> tuple:
    """Initial carry of :func:`motion_step`: N_0, zero velocities, ``a_0 = -g0``."""
    o = jnp.zeros((), g0.dtype)
    zero = V3(o, o, o)
    return (_unflat(start_scalars(form, g0.dtype)), zero, zero, V3(-g0[0], -g0[1], -g0[2]))


def motion_step(carry: tuple, x: dict):
    """One joint of the forward Newton-Euler pass (module docstring) on three-scalar vectors.

    Args:
      carry: (N_i, w, wd, a at the origin of N_i), world frame.
      x: scan inputs of joint i (:func:`motion_inputs`).

    Returns:
      (new carry, z_i, p_i, link frame i, (w, wd, a) of link i at its link-frame origin, in its axes).
    """
    f, w, wd, acc = carry
    qd_i, qdd_i, pri = x["qd"], x["qdd"], x["pri"]
    Z, p = f.z, f.p
    rot = cross3(w, Z) * qd_i
    if pri is None:
        wd = wd + Z * qdd_i + rot
        w = w + Z * qd_i
    else:
        rev = 1 - pri
        wd = wd + (Z * qdd_i + rot) * rev
        w = w + Z * (qd_i * rev)
    nf = _unflat(step_scalars(_flat(f), *x["step"]))
    r = nf.p - p
    acc = acc + cross3(wd, r) + cross3(w, cross3(w, r))
    if pri is not None:
        acc = acc + (rot * 2 + Z * qdd_i) * pri
    link, acc_l = nf, acc
    if x["G"] is not None:
        G = x["G"]
        col = lambda c: to_base(nf, V3(G[0, c], G[1, c], G[2, c]))  # noqa: E731
        rG = col(3)
        link = LinkFrame(col(0), col(1), col(2), nf.p + rG)
        acc_l = acc + cross3(wd, rG) + cross3(w, cross3(w, rG))
    loc = lambda v: V3(dot3(link.x, v), dot3(link.y, v), dot3(link.z, v))  # noqa: E731
    return (nf, w, wd, acc), Z, p, link, (loc(w), loc(wd), loc(acc_l))


def _link_wrench(prm: tuple, wl: V3, wdl: V3, al: V3) -> tuple[V3, V3]:
    """Force and moment ``(f, n)`` of a link about its link-frame origin, in its axes (module
    docstring), from its 10 parameters (scalars, or (n,) arrays for all links at once)."""
    m, h = prm[0], V3(prm[1], prm[2], prm[3])
    xx, xy, xz, yy, yz, zz = prm[4:10]
    L = lambda v: V3(xx * v.x + xy * v.y + xz * v.z, xy * v.x + yy * v.y + yz * v.z,  # noqa: E731
                      xz * v.x + yz * v.y + zz * v.z)
    return al * m + cross3(wdl, h) + cross3(wl, cross3(wl, h)), L(wdl) + cross3(wl, L(wl)) + cross3(h, al)


def _joint_torques(form: ChainForm, z: V3, p: V3, fw: V3, nw: V3) -> Array:
    """The backward pass: subtree sums ``F_i = sum_{k >= i} f_k`` and ``N_i`` (reverse cumulative sums
    over the links, (n,) fields), then ``z_i . (N_i - p_i x F_i)`` (revolute) or ``z_i . F_i``."""
    tail = lambda v: V3(*(jnp.cumsum(c[::-1])[::-1] for c in v))  # noqa: E731
    F, N = tail(fw), tail(nw)
    moment = dot3(z, N - cross3(p, F))  # subtree moment about p_i, along z_i
    if form.all_revolute:
        return moment
    return jnp.where(np.asarray(form.revolute), moment, dot3(z, F))


def _rnea_scan(form: ChainForm, P: Array, q: Array, qd: Array, qdd: Array, g0: Array) -> Array:
    """RNEA with the forward pass as one ``lax.scan`` on three-scalar vectors (fastest under ``vmap``)."""
    xs = dict(motion=motion_inputs(form, q, qd, qdd), P=P)

    def forward(carry, x):
        carry, z, p, f, (wl, wdl, al) = motion_step(carry, x["motion"])
        fl, nl = _link_wrench(tuple(x["P"][k] for k in range(10)), wl, wdl, al)
        fw = to_base(f, fl)
        return carry, (z, p, fw, to_base(f, nl) + cross3(f.p, fw))  # moment about the world origin

    _, (z, p, fw, nw) = jax.lax.scan(forward, motion_init(form, g0), xs)
    return _joint_torques(form, z, p, fw, nw)


def _rows(x: Array) -> tuple[Array, Array, Array]:
    """The three columns of an (n, 3) array."""
    return x[:, 0], x[:, 1], x[:, 2]


def _cross_n(u: Array, v: Array) -> Array:
    """Row-wise cross product of (n, 3) arrays, element-wise (fuses; ``jnp.cross`` does not always)."""
    ux, uy, uz = _rows(u)
    vx, vy, vz = _rows(v)
    return jnp.stack([uy * vz - uz * vy, uz * vx - ux * vz, ux * vy - uy * vx], axis=1)


def _rot(R: Array, v: Array) -> Array:
    """``R v`` row-wise for R (n, 3, 3) and v (n, 3)."""
    return R[:, :, 0] * v[:, 0:1] + R[:, :, 1] * v[:, 1:2] + R[:, :, 2] * v[:, 2:3]


def _rot_t(R: Array, v: Array) -> Array:
    """``R^T v`` row-wise for R (n, 3, 3) and v (n, 3)."""
    return R[:, 0, :] * v[:, 0:1] + R[:, 1, :] * v[:, 1:2] + R[:, 2, :] * v[:, 2:3]


class _Spatial(NamedTuple):
    """What the spatial (world-frame Plucker, about the world origin) forms of RNEA and CRBA share.

    Attributes:
      w, v: (n, 3) angular and linear parts of the joint motion axes ``s_i``: ``(z_i, p_i x z_i)``
        for a revolute joint, ``(0, z_i)`` for a prismatic one [world frame, about the origin].
      R, p: (n, 3, 3), (n, 3) link frames [world frame].
    """

    w: Array
    v: Array
    R: Array
    p: Array


def _spatial_axes(form: ChainForm, q: Array) -> _Spatial:
    """Joint motion axes and link frames at q (one scan of the step frames, then (n, 3) arrays)."""
    R, pos = step_frames(None, q, form)
    RL, pL = link_frames(form, R, pos)
    z, p0 = R[:-1, :, 2], pos[:-1]
    w, v = z, _cross_n(p0, z)
    if not form.all_revolute:
        rev = np.asarray(form.revolute)[:, None]
        w, v = jnp.where(rev, z, 0.0), jnp.where(rev, v, z)
    return _Spatial(w, v, RL, pL)


def _inertia_apply(sp: _Spatial, P: Array, w: Array, v: Array) -> tuple[Array, Array]:
    """Spatial momentum ``(n_O, f)`` of every link for a spatial motion ``(w, v_O)`` per link, all
    about the world origin: the link's 10 parameters act in its own frame on the velocity of its
    frame origin ``v_O + w x p``."""
    wl = _rot_t(sp.R, w)
    vl = _rot_t(sp.R, v + _cross_n(w, sp.p))
    m, h = P[:, 0:1], P[:, 1:4]
    xx, xy, xz, yy, yz, zz = (P[:, k] for k in range(4, 10))
    wx, wy, wz = _rows(wl)
    Lw = jnp.stack([xx * wx + xy * wy + xz * wz, xy * wx + yy * wy + yz * wz, xz * wx + yz * wy + zz * wz], axis=1)
    f = _rot(sp.R, m * vl - _cross_n(h, wl))
    n = _rot(sp.R, Lw + _cross_n(h, vl)) + _cross_n(sp.p, f)
    return n, f


def _rnea_links(form: ChainForm, P: Array, q: Array, qd: Array, qdd: Array, g0: Array) -> Array:
    """RNEA in spatial form over all links at once (fastest for one configuration): after one scan of
    the step frames, link velocities and accelerations are cumulative sums of the joint motions
    (``V_i = sum_{j <= i} s_j qd_j``, ``A_i = A_0 + sum_{j <= i} s_j qdd_j + V_j x s_j qd_j``,
    ``A_0 = (0, -g0)``), the link wrenches ``f_i = I_i A_i + V_i x* I_i V_i`` and
    ``tau_j = s_j . sum_{i >= j} f_i`` (a reverse cumulative sum)."""
    sp = _spatial_axes(form, q)
    sw, sv = sp.w * qd[:, None], sp.v * qd[:, None]
    V = jnp.cumsum(jnp.concatenate([sw, sv], axis=1), axis=0)
    Vw, Vv = V[:, :3], V[:, 3:]
    dA = jnp.concatenate([sp.w * qdd[:, None] + _cross_n(Vw, sw),
                          sp.v * qdd[:, None] + _cross_n(Vw, sv) + _cross_n(Vv, sw)], axis=1)
    A = jnp.cumsum(dA, axis=0)
    Aw, Av = A[:, :3], A[:, 3:] - g0[None, :]
    n_a, f_a = _inertia_apply(sp, P, Aw, Av)
    n_v, f_v = _inertia_apply(sp, P, Vw, Vv)
    f = jnp.concatenate([n_a + _cross_n(Vw, n_v) + _cross_n(Vv, f_v), f_a + _cross_n(Vw, f_v)], axis=1)
    F = jnp.cumsum(f[::-1], axis=0)[::-1]
    return jnp.sum(sp.w * F[:, :3] + sp.v * F[:, 3:], axis=1)


def _rnea_dispatch(form: ChainForm):
    """RNEA on the chain ``form`` (its constants closed over, so they fold at trace time): the
    link-vectorised form on one configuration, the scan form under ``vmap`` and for derivatives."""

    @jax.custom_jvp
    @custom_vmap
    def f(P, q, qd, qdd, g0):
        return _rnea_links(form, P, q, qd, qdd, g0)

    @f.def_vmap
    def f_vmap(axis_size, in_batched, P, q, qd, qdd, g0):
        axes = tuple(0 if b else None for b in in_batched)
        return jax.vmap(lambda *a: _rnea_scan(form, *a), in_axes=axes)(P, q, qd, qdd, g0), True

    @f.defjvp
    def f_jvp(primals, tangents):
        return jax.jvp(lambda *a: _rnea_scan(form, *a), primals, tangents)

    return f


def rnea(robot: Robot, pi_full: Array, q: Array, qd: Array, qdd: Array, g0: Array | None = None) -> Array:
    """Inverse dynamics by recursive Newton-Euler, Eq. (2.42).

    Two implementations of the same recursion, picked by how the function is transformed
    (``jax.custom_batching.custom_vmap``): under ``vmap`` the forward pass is one ``lax.scan`` on
    3-vectors held as three scalars, so every operation is element-wise on contiguous (B,) arrays;
    called on one configuration, the spatial form over all links at once (:func:`_rnea_links`: one
    scan of the frames, then cumulative sums of (n, 6) arrays), which has far fewer, larger
    operations. Both take the chain's constants as trace-time constants (the concrete
    :func:`~jaxclutter.core.chain.chain_form`). Derivatives (``jvp``, ``grad``) and a traced robot
    (a ``jit`` argument, ``vmap`` over robots) go through the scan form.

    Args:
      robot: the chain.
      pi_full: (10 n,) inertial parameters, link-major, each about its link frame (thesis order).
      q, qd, qdd: (n,) joint positions, velocities, accelerations [rad or m, /s, /s^2].
      g0: (3,) gravity in the world frame [m/s^2]; default (0, 0, -9.81).

    Returns:
      tau: (n,) joint torques [N m] (forces [N] for prismatic joints) at the link side.

    Raises:
      ValueError: naming the argument, for wrong shapes or non-finite concrete input.
    """
    q, qd, qdd = check_state(robot, q, qd, qdd)
    dtype = q.dtype
    P = check_pi(robot, pi_full).astype(dtype).reshape(robot.n, 10)
    g0 = check_g0(g0, dtype)
    form = chain_form(robot)
    if not is_concrete(robot):  # traced robot (differentiated or batched over robots): the scan form
        return _rnea_scan(form, P, q, qd, qdd, g0)
    return _rnea_dispatch(form)(P, q, qd, qdd, g0)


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


def _world_inertias(sp: _Spatial, P: Array) -> tuple[Array, Array, Array]:
    """Every link's inertia about the world origin in world axes: mass (n,), first moment ``m c``
    (n, 3) and rotational inertia (n, 3, 3), ``I_O = R L R^T - m S(p)^2 - S(p) S(Rh) - S(Rh) S(p)``."""
    m, R, p = P[:, 0], sp.R, sp.p
    c = m[:, None] * p + _rot(R, P[:, 1:4])
    L = _inertia_matrices(P)
    RL = jnp.stack([_rot(R, L[:, :, k]) for k in range(3)], axis=2)  # R L
    RLRt = jnp.stack([_rot(RL, R[:, k, :]) for k in range(3)], axis=2)  # (R L) R^T
    # -m S(p)^2 - S(p) S(Rh) - S(Rh) S(p) = (2 p.(Rh) + m |p|^2) I - (p (Rh)^T + (Rh) p^T + m p p^T)
    rh = c - m[:, None] * p
    s = 2.0 * jnp.sum(p * rh, axis=1) + m * jnp.sum(p * p, axis=1)
    outer = p[:, :, None] * rh[:, None, :] + rh[:, :, None] * p[:, None, :] + m[:, None, None] * p[:, :, None] * p[:, None, :]
    I = RLRt + s[:, None, None] * jnp.eye(3, dtype=P.dtype) - outer
    return m, c, I


def mass_matrix(robot: Robot, pi_full: Array, q: Array) -> Array:
    """Joint-space inertia matrix ``M(q)`` (Eq. 2.33) by the composite-rigid-body algorithm.

    In spatial form about the world origin (world axes): the composite inertia ``I^c_k = sum_{i >= k} I_i``
    of the links that joint k carries (a reverse cumulative sum of every link's mass, first moment and
    rotational inertia about the origin), then ``M[j, k] = s_j . I^c_k s_k`` for ``j <= k`` with the
    joint motion axes ``s`` (the symmetric half by transposition).

    Args:
      robot: the chain. pi_full: (10 n,) inertial parameters. q: (n,) [rad or m].

    Returns:
      M: (n, n) symmetric [kg m^2, kg for prismatic rows/columns]; positive definite for
      physically consistent parameters.
    """
    q = check_q(robot, q, "q")
    P = check_pi(robot, pi_full).astype(q.dtype).reshape(robot.n, 10)
    form = chain_form(robot)
    sp = _spatial_axes(form, q)
    m, c, I = _world_inertias(sp, P)
    n = robot.n
    # one reverse cumulative sum of (m, c, I) per link: the composite bodies
    Xc = jnp.cumsum(jnp.concatenate([m[:, None], c, I.reshape(n, 9)], axis=1)[::-1], axis=0)[::-1]
    m, c, I = Xc[:, 0:1], Xc[:, 1:4], Xc[:, 4:].reshape(n, 3, 3)
    # momentum of the composite body k moving along s_k: (I_O w + c x v, m v - c x w)
    F = jnp.concatenate([_rot(I, sp.w) + _cross_n(c, sp.v), m * sp.v - _cross_n(c, sp.w)], axis=1)
    K = jnp.concatenate([sp.w, sp.v], axis=1) @ F.T  # K[j, k] = s_j . I^c_k s_k
    upper = np.arange(robot.n)[:, None] <= np.arange(robot.n)[None, :]
    return jnp.where(upper, K, K.T)


def forward_dynamics(robot: Robot, pi_full: Array, q: Array, qd: Array, tau: Array,
                     g0: Array | None = None) -> Array:
    """Joint accelerations ``qdd = M(q)^-1 (tau - C qd - g)`` (Eq. 2.39), unrolled Cholesky solve.

    Args:
      robot: the chain. pi_full: (10 n,) physically consistent parameters. q, qd, tau: (n,)
        [rad or m, /s, N m or N]. g0: (3,) gravity [m/s^2].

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
