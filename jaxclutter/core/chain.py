"""The chain recursion shared by FK, the Jacobians and the dynamics.

Every serial chain of :class:`~jaxclutter.robot.Robot` is run as one recursion of *step frames*
``N_0 .. N_n`` (module docstring of :mod:`jaxclutter.robot` for the robot's own frames)::

    N_{i+1} = N_i Rz(theta_i) Tr(t_i + s_i e_z) R_i,   theta_i = offset_i + (q_i if revolute),
                                                       s_i = (q_i if prismatic else 0)

where N_i has its z axis along joint i's axis and its origin on that axis, so joint i's axis and a
point on it are the z column and origin of N_i (what the Jacobian needs), the tool frame is
``N_n Rz(end)`` and the link frame i is ``N_{i+1} G_i`` with constant G_i (what the dynamics needs).
A revolute joint turns N_i about its own z, a prismatic one slides along it: any joint axis is
brought onto z by a constant rotation folded into the neighbouring constants. Two forms of the
same recursion (:func:`chain_form`):

* concrete robot (its arrays are not traced): ``R_i = Rx(alpha_i)``, found on the host by writing
  each constant joint-to-joint transform as ``Rz(gamma) Tr(t) Rx(alpha) Rz(beta)`` (z-x-z angles) and
  moving the two z rotations into the neighbouring joint angles. That is standard DH with a y
  offset, a general start frame N_0 and a constant z rotation at the end: a DH table's own
  parameters come back, and a URDF chain costs what a DH chain costs (a few more multiply-adds for
  ``t_y``). Constants within 1e-12 of 0 or +-1 are snapped so the lane-wise code
  (:mod:`jaxclutter.core.lanes`) folds them away at trace time.
* traced robot (a ``jit`` argument, or under ``grad`` / ``vmap`` over robots): ``R_i`` is the general
  3x3 rotation of the transform, computed with ``jnp`` and differentiable in the robot's arrays
  (the z-x-z split is not smooth at parallel axes); ``offset = 0``, no end rotation.

Written as element-wise operations on 3-vectors and scalars, never as 4x4 matrix products: under
``vmap`` this fuses into one kernel instead of many tiny batched matmuls.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax

from jaxclutter.core.trig import sincos
from jaxclutter.robot import Array, Robot

SNAP = 1e-12
"""Constants of a concrete chain within this of 0 or +-1 are set to it (cos(pi/2) = 6e-17 becomes 0)."""


class Frame(NamedTuple):
    """A frame as rotation columns and origin, each (3,) [world frame]."""

    x: Array
    y: Array
    z: Array
    p: Array


class ChainForm(NamedTuple):
    """The step-frame recursion of a robot (module docstring), ready to run.

    Attributes:
      start: (4, 4) N_0 in the world frame.
      offset: (n,) constant joint-angle part of theta_i [rad].
      t: (n, 3) translation of each step [m].
      ca, sa: (n,) cos / sin of alpha_i (concrete form), or None.
      R: (n, 3, 3) step rotations (traced form), or None.
      end: (2,) cos and sin of the final z rotation (tool = N_n Rz(end)), or None for none.
      G: (n, 4, 4) link frame i in N_{i+1}.
      links_at_steps: every G_i is the identity (concrete form only), so the dynamics skip it.
      revolute: (n,) static joint types.
    """

    start: np.ndarray | Array
    offset: np.ndarray | Array
    t: np.ndarray | Array
    ca: np.ndarray | None
    sa: np.ndarray | None
    R: Array | None
    end: np.ndarray | None
    G: np.ndarray | Array
    links_at_steps: bool
    revolute: tuple[bool, ...]

    @property
    def n(self) -> int:
        return len(self.revolute)

    @property
    def all_revolute(self) -> bool:
        return all(self.revolute)


def is_concrete(robot: Robot) -> bool:
    """True when none of the robot's arrays is traced (its constants can be read on the host)."""
    return not any(isinstance(x, jax.core.Tracer) for x in jax.tree_util.tree_leaves(robot))


# --- the host-side (concrete) form -----------------------------------------------------------------


def _snap(x: np.ndarray) -> np.ndarray:
    x = np.array(x, dtype=np.float64)
    for v in (0.0, 1.0, -1.0):
        x[np.abs(x - v) < SNAP] = v
    return x


def align_z(axis: np.ndarray) -> np.ndarray:
    """(3, 3) rotation A with ``A e_z = axis`` (unit); exact signed permutations for the +-x/y/z axes."""
    a = np.asarray(axis, np.float64)
    a = a / np.linalg.norm(a)
    k = int(np.argmax(np.abs(a)))
    if np.abs(np.delete(a, k)).max() < SNAP:  # a coordinate axis: a signed permutation, no rounding
        s = np.sign(a[k])
        if k == 2:
            return np.eye(3) if s > 0 else np.diag([1.0, -1.0, -1.0])
        if k == 0:  # z -> s x: rotation about y by s pi/2
            return np.array([[0.0, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, 0.0]])
        return np.array([[1.0, 0.0, 0.0], [0.0, 0.0, s], [0.0, -s, 0.0]])  # z -> s y: about x by -s pi/2
    if a[2] < 0:  # rotate onto -a (its z > 0), then flip by Rx(pi)
        return align_z(-a) @ np.diag([1.0, -1.0, -1.0])
    v = np.array([-a[1], a[0], 0.0])
    V = np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])
    return np.eye(3) + V + V @ V / (1.0 + a[2])


def zxz(R: np.ndarray) -> tuple[float, float, float]:
    """Angles (gamma, alpha, beta) with ``R = Rz(gamma) Rx(alpha) Rz(beta)``, |gamma| <= pi/2.

    At alpha = 0 or pi (parallel z axes) only gamma +- beta is defined: gamma = 0 is taken. beta is
    read from ``Rx(-alpha) Rz(-gamma) R`` so the product reproduces R to rounding even when
    gamma is ill-conditioned (alpha near 0 or pi).
    """
    s = np.hypot(R[0, 2], R[1, 2])
    alpha = float(np.arctan2(s, R[2, 2]))
    gamma = float(np.arctan2(R[0, 2], -R[1, 2])) if s > SNAP else 0.0
    if abs(gamma) > 0.5 * np.pi + SNAP:  # Rz(g) Rx(a) = Rz(g -+ pi) Rx(-a) Rz(+-pi): keep |gamma| <= pi/2
        gamma, alpha = gamma - np.copysign(np.pi, gamma), -alpha
    cg, sg, ca, sa = np.cos(gamma), np.sin(gamma), np.cos(alpha), np.sin(alpha)
    Rz_t = np.array([[cg, sg, 0.0], [-sg, cg, 0.0], [0.0, 0.0, 1.0]])
    Rx_t = np.array([[1.0, 0.0, 0.0], [0.0, ca, sa], [0.0, -sa, ca]])
    M = Rx_t @ Rz_t @ R
    beta = float(np.arctan2(M[1, 0], M[0, 0]))
    return gamma, alpha, beta


def _h(R: np.ndarray, p=None) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = R
    if p is not None:
        T[:3, 3] = p
    return T


def _inv(T: np.ndarray) -> np.ndarray:
    R, p = T[:3, :3], T[:3, 3]
    return _h(R.T, -R.T @ p)


def _rz(t: float) -> np.ndarray:
    c, s = np.cos(t), np.sin(t)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _rx(t: float) -> np.ndarray:
    c, s = np.cos(t), np.sin(t)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _pre_joint_transforms(robot: Robot):
    """Host-side constants of the recursion in pre-joint frames K_i (z along joint i's axis):
    K_0 (4, 4), E (n, 4, 4) with K_{i+1} = K_i X_i(q_i) E_{i+1} (E[n-1] ends in the tool) and
    H (n, 4, 4) with link frame i = K_i X_i(q_i) H_i."""
    T = np.asarray(robot.T_parent_joint, np.float64)
    ax = np.asarray(robot.axis, np.float64)
    Tb, Tt = np.asarray(robot.T_base, np.float64), np.asarray(robot.T_tool, np.float64)
    C = np.asarray(robot.T_joint_link, np.float64)
    n = robot.n
    A = [_h(align_z(ax[i])) for i in range(n)]
    K0 = Tb @ T[0] @ A[0]
    E = [A[i].T @ (T[i + 1] @ A[i + 1] if i + 1 < n else Tt) for i in range(n)]
    H = [A[i].T @ C[i] for i in range(n)]
    return K0, np.stack(E), np.stack(H)


def concrete_form(robot: Robot, snap: bool = True) -> ChainForm:
    """The concrete (DH-like) form of a robot whose arrays are not traced (module docstring).

    Args:
      robot: a concrete robot.
      snap: set constants within :data:`SNAP` of 0 or +-1 to them (False: keep them as computed,
        e.g. cos(pi/2) = 6e-17; see :func:`jaxclutter.core.lanes.chain_constants` for when that is faster).
    """
    K0, E, H = _pre_joint_transforms(robot)
    n = robot.n
    gam, alp, bet, ts = [], [], [], []
    for i in range(n):
        g, a, b = zxz(E[i][:3, :3])
        gam.append(g)
        alp.append(a)
        bet.append(b)
        ts.append(_rz(-g) @ E[i][:3, 3])
    # N_0 = K_0; step i: N_{i+1} = N_i Rz(beta_{i-1}' + q + gamma_i) Tr(t_i) Rx(alpha_i), with
    # N_i = K_i Rz(-beta_{i-1}) (beta_{-1} = 0): the z rotation after each step moves into the next angle.
    prev_beta = [0.0] + bet[:-1]
    offset = np.array([pb + g for pb, g in zip(prev_beta, gam)])
    G = []
    for i in range(n):
        step = _h(_rz(gam[i]) @ _rx(alp[i]), _rz(gam[i]) @ ts[i])  # Rz(gamma) Tr(t) Rx(alpha)
        G.append(_inv(step) @ H[i])  # link frame i = K_i X_i H_i = N_{i+1} step^-1 H_i
    G = np.stack(G)
    eye = np.abs(G - np.eye(4)).max() < SNAP
    cb, sb = np.cos(bet[-1]), np.sin(bet[-1])
    sn = _snap if snap else (lambda x: np.array(x, dtype=np.float64))
    end = None if abs(sb) < SNAP and cb > 0 else sn([cb, sb])
    return ChainForm(
        start=sn(K0), offset=offset, t=sn(np.stack(ts)), ca=sn(np.cos(alp)), sa=sn(np.sin(alp)),
        R=None, end=end, G=np.tile(np.eye(4), (n, 1, 1)) if eye else G, links_at_steps=bool(eye),
        revolute=tuple(bool(r) for r in robot.revolute),
    )


# --- the traced (general) form ---------------------------------------------------------------------


def _align_z_jnp(a: Array) -> Array:
    """``jnp`` twin of :func:`align_z` for a traced axis, smooth away from a = -e_z (each branch
    is evaluated on a safe input, so gradients stay finite)."""
    a = a / jnp.linalg.norm(a)
    flip = a[2] < 0
    b = jnp.where(flip, -a, a)  # b_z >= 0
    v = jnp.stack([-b[1], b[0], jnp.zeros((), a.dtype)])
    V = jnp.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]], a.dtype)
    V = V.at[0, 1].set(-v[2]).at[0, 2].set(v[1]).at[1, 0].set(v[2]).at[1, 2].set(-v[0]).at[2, 0].set(-v[1]).at[2, 1].set(v[0])
    B = jnp.eye(3, dtype=a.dtype) + V + V @ V / (1.0 + b[2])
    return jnp.where(flip, B @ jnp.diag(jnp.array([1.0, -1.0, -1.0], a.dtype)), B)


def _hj(R: Array, p: Array) -> Array:
    top = jnp.concatenate([R, p[:, None]], axis=1)
    return jnp.concatenate([top, jnp.array([[0.0, 0.0, 0.0, 1.0]], R.dtype)], axis=0)


def _inv_j(T: Array) -> Array:
    R, p = T[:3, :3], T[:3, 3]
    return _hj(R.T, -R.T @ p)


def traced_form(robot: Robot) -> ChainForm:
    """The general form (module docstring), in ``jnp`` and differentiable in the robot's arrays."""
    n = robot.n
    A = [_hj(_align_z_jnp(robot.axis[i]), jnp.zeros(3, robot.dtype)) for i in range(n)]
    K0 = robot.T_base @ robot.T_parent_joint[0] @ A[0]
    E = [_inv_j(A[i]) @ (robot.T_parent_joint[i + 1] @ A[i + 1] if i + 1 < n else robot.T_tool) for i in range(n)]
    G = [_inv_j(E[i]) @ _inv_j(A[i]) @ robot.T_joint_link[i] for i in range(n)]
    E = jnp.stack(E)
    return ChainForm(start=K0, offset=jnp.zeros(n, robot.dtype), t=E[:, :3, 3], ca=None, sa=None, R=E[:, :3, :3],
                     end=None, G=jnp.stack(G), links_at_steps=False, revolute=tuple(bool(r) for r in robot.revolute))


def chain_form(robot: Robot) -> ChainForm:
    """:func:`concrete_form` for a concrete robot, :func:`traced_form` otherwise."""
    return concrete_form(robot) if is_concrete(robot) else traced_form(robot)


# --- the recursion ---------------------------------------------------------------------------------


def step_inputs(form: ChainForm, q: Array) -> tuple:
    """Per-joint scan inputs (ct, st, tx, ty, tz, rotation...) of the recursion at q, each (n,) or (n, 3, 3).

    A translation component that is zero at every joint of a concrete chain is None (left out of the
    arithmetic: a DH table with all ``a_i = 0``, such as the Jaco2's, does no ``t_x`` products)."""
    dtype = q.dtype
    rev = np.asarray(form.revolute)
    off = jnp.asarray(form.offset, dtype)
    theta = q + off if form.all_revolute else jnp.where(rev, q, 0.0) + off
    st, ct = sincos(theta)
    keep = [bool(np.any(form.t[:, k] != 0)) for k in range(3)] if isinstance(form.t, np.ndarray) else [True] * 3
    t = jnp.asarray(form.t, dtype)
    tx, ty, tz = (t[:, k] if keep[k] else None for k in range(3))
    if not form.all_revolute:
        tz = t[:, 2] + jnp.where(rev, 0.0, q)
    rot = ((jnp.asarray(form.ca, dtype), jnp.asarray(form.sa, dtype)) if form.R is None
           else (jnp.asarray(form.R, dtype),))
    return (ct, st, tx, ty, tz) + rot


def _shift(p, terms):
    """``p + sum(t * v)`` over the terms whose coefficient t is not None."""
    for t, v in terms:
        if t is not None:
            p = p + t * v
    return p


def step_scalars(f: tuple, ct, st, tx, ty, tz, *rot) -> tuple:
    """One step on a frame flattened to 12 scalars (x, y, z columns, then p); ``rot`` is (ca, sa)
    of ``Rx(alpha)`` or one (3, 3) rotation; a None translation component is zero."""
    x, y, z, p = f[0:3], f[3:6], f[6:9], f[9:12]
    x1 = tuple(ct * x[k] + st * y[k] for k in range(3))
    y1 = tuple(ct * y[k] - st * x[k] for k in range(3))
    pn = tuple(_shift(p[k], ((tx, x1[k]), (ty, y1[k]), (tz, z[k]))) for k in range(3))
    if len(rot) == 2:
        ca, sa = rot
        y2 = tuple(ca * y1[k] + sa * z[k] for k in range(3))
        z2 = tuple(ca * z[k] - sa * y1[k] for k in range(3))
        return x1 + y2 + z2 + pn
    (Rm,) = rot
    cols = tuple(tuple(Rm[0, c] * x1[k] + Rm[1, c] * y1[k] + Rm[2, c] * z[k] for k in range(3)) for c in range(3))
    return cols[0] + cols[1] + cols[2] + pn


def start_scalars(form: ChainForm, dtype) -> tuple:
    """N_0 as 12 scalars (x, y, z columns, then p)."""
    S = jnp.asarray(form.start, dtype)
    return tuple(S[k, c] for c in range(3) for k in range(3)) + tuple(S[k, 3] for k in range(3))


def frame_of(f: tuple) -> Frame:
    """A :class:`Frame` of 12 scalars (or of 12 stacked arrays)."""
    return Frame(jnp.stack(f[0:3]), jnp.stack(f[3:6]), jnp.stack(f[6:9]), jnp.stack(f[9:12]))


def end_frame(form: ChainForm, f: Frame) -> Frame:
    """The tool frame ``N_n Rz(end)`` from N_n."""
    if form.end is None:
        return f
    c, s = form.end
    return Frame(c * f.x + s * f.y, c * f.y - s * f.x, f.z, f.p)


def default_unroll(n: int) -> int:
    """How many steps :func:`joint_axes` unrolls per ``lax.scan`` iteration.

    CPU: 1 (rolled), which was the faster of the two when the batch is split over several XLA host
    devices. GPU: all n, so the chain fuses into one kernel instead of n launches with the frame
    round-tripping through memory.
    """
    return 1 if jax.default_backend() == "cpu" else n


def joint_axes(robot: Robot, q: Array, unroll: int | None = None, form: ChainForm | None = None
               ) -> tuple[Frame, Array, Array]:
    """The recursion as a ``lax.scan`` over joints: tool frame plus every joint's axis and a point on it.

    The frame is carried as 12 separate scalars: under ``vmap`` each becomes one contiguous (B,)
    array, which XLA vectorises better than (B, 3) columns on the CPU.

    Args:
      robot: the chain.
      q: (n,) joint positions [rad or m].
      unroll: steps per scan iteration (static); None picks :func:`default_unroll`.
      form: the robot's :func:`chain_form` if already at hand.

    Returns:
      (tool frame, z (n, 3), p (n, 3)): ``z[i]``, ``p[i]`` are the axis of joint i + 1 (1-based) and
      a point on it [world frame].
    """
    form = chain_form(robot) if form is None else form
    dtype = q.dtype

    def step(f, row):
        return step_scalars(f, *row), f[6:12]

    unroll = default_unroll(robot.n) if unroll is None else unroll
    end, zp = lax.scan(step, start_scalars(form, dtype), step_inputs(form, q), unroll=unroll)
    z, p = jnp.stack(zp[:3], axis=1), jnp.stack(zp[3:], axis=1)
    return end_frame(form, frame_of(end)), z, p


def step_vectors(f: Frame, ct, st, tx, ty, tz, *rot) -> Frame:
    """:func:`step_scalars` on a frame of (3,) columns (fewer, larger operations: faster for one
    configuration and for the dynamics' (n, 3) link arrays)."""
    x1 = ct * f.x + st * f.y
    y1 = ct * f.y - st * f.x
    p = _shift(f.p, ((tx, x1), (ty, y1), (tz, f.z)))
    if len(rot) == 2:
        ca, sa = rot
        return Frame(x1, ca * y1 + sa * f.z, ca * f.z - sa * y1, p)
    (Rm,) = rot
    col = lambda c: Rm[0, c] * x1 + Rm[1, c] * y1 + Rm[2, c] * f.z  # noqa: E731
    return Frame(col(0), col(1), col(2), p)


def step_frames(robot: Robot, q: Array, form: ChainForm | None = None) -> tuple[Array, Array]:
    """Rotations (n + 1, 3, 3) and origins (n + 1, 3) of the step frames N_0 .. N_n at q [world frame].

    The scan carries the frame as one (12,) array (x, y, z columns, then p): each step is one fused
    kernel and one row written, which is what one configuration's time is made of."""
    form = chain_form(robot) if form is None else form
    dtype = q.dtype
    S = jnp.asarray(form.start, dtype)
    f0 = jnp.concatenate([S[:3, 0], S[:3, 1], S[:3, 2], S[:3, 3]])

    def step(f, row):
        g = step_vectors(Frame(f[0:3], f[3:6], f[6:9], f[9:12]), *row)
        f = jnp.concatenate([g.x, g.y, g.z, g.p])
        return f, f

    _, fs = lax.scan(step, f0, step_inputs(form, q))
    R = jnp.concatenate([S[None, :3, :3], fs[:, :9].reshape(-1, 3, 3).transpose(0, 2, 1)])
    return R, jnp.concatenate([S[None, :3, 3], fs[:, 9:]])


def link_frames(form: ChainForm, R: Array, p: Array) -> tuple[Array, Array]:
    """Link frames i = N_{i+1} G_i from the step frames (R (n + 1, 3, 3), p (n + 1, 3)): (R_L, p_L), (n, ...)."""
    R1, p1 = R[1:], p[1:]
    if form.links_at_steps:
        return R1, p1
    G = jnp.asarray(form.G, R.dtype)  # element-wise products: fuse with their consumers (a matmul does not)
    col = lambda c: R1[:, :, 0] * G[:, None, 0, c] + R1[:, :, 1] * G[:, None, 1, c] + R1[:, :, 2] * G[:, None, 2, c]  # noqa: E731
    return jnp.stack([col(0), col(1), col(2)], axis=2), p1 + col(3)


def jacobian_from_axes(z: Array, p: Array, pe: Array, revolute: tuple[bool, ...] | None = None) -> Array:
    """Geometric Jacobian (6, n) [linear; angular] from stacked joint axes, Eq. (2.9)-(2.11).

    Revolute column ``[z x (pe - p); z]``, prismatic column ``[z; 0]``.

    Args:
      z: (n, 3) joint axes. p: (n, 3) points on them. pe: (3,) end-effector origin [world frame].
      revolute: (n,) static joint types (all revolute if None).
    """
    Jv = cross(z.T, (pe - p).T)  # (3, n)
    if revolute is None or all(revolute):
        return jnp.concatenate([Jv, z.T])
    rev = np.asarray(revolute)
    return jnp.concatenate([jnp.where(rev, Jv, z.T), jnp.where(rev, z.T, 0.0)])


def jacobian_derivative(z: Array, Jv: Array, revolute: tuple[bool, ...] | None = None) -> Array:
    """Derivative of the geometric Jacobian with respect to q (the kinematic Hessian).

    For joints i, j (0-based columns), with a = min(i, j), b = max(i, j):
    ``dJ_P,i/dq_j = z_a x J_P,b`` when joint a is revolute, else 0 (a revolute joint j < i turns the
    distal axis and lever; j >= i moves the end point by J_P,j; prismatic joints only translate), and
    ``dJ_O,i/dq_j = z_j x z_i`` for j < i when both are revolute, else 0.

    Args:
      z: (n, 3) joint axes. Jv: (3, n) linear rows of the Jacobian [world frame].
      revolute: (n,) static joint types (all revolute if None).

    Returns:
      H: (6, n, n) with ``H[:, i, j] = d J[:, i] / d q_j``.
    """
    n = z.shape[0]
    rev = np.ones(n, bool) if revolute is None else np.asarray(revolute, bool)
    i, j = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    lo, hi = np.minimum(i, j).ravel(), np.maximum(i, j).ravel()
    Hv = cross(z[lo].T, Jv[:, hi])  # (3, n * n)
    if not rev.all():
        Hv = Hv * jnp.asarray(rev[lo], z.dtype)
    w_mask = ((j < i) & rev[i] & rev[j]).ravel()
    Hw = cross(z[j.ravel()].T, z[i.ravel()].T) * jnp.asarray(w_mask, z.dtype)
    return jnp.concatenate([Hv, Hw]).reshape(6, n, n)


def frame_to_matrix(f: Frame) -> Array:
    """(4, 4) homogeneous matrix of a frame."""
    R = jnp.stack([f.x, f.y, f.z], axis=1)
    top = jnp.concatenate([R, f.p[:, None]], axis=1)
    bottom = jnp.array([[0, 0, 0, 1]], dtype=f.p.dtype)
    return jnp.concatenate([top, bottom], axis=0)


def cross(u: Array, v: Array) -> Array:
    """Cross product of (3, ...) vectors along axis 0, written element-wise (fuses better than jnp.cross)."""
    return jnp.stack(
        [u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]]
    )
