"""DH kinematics written lane-wise, for hand-written batched kernels.

Every scalar of the single-configuration math (:mod:`jaxclutter.core.chain`) becomes a
*lane*: a (L,) vector holding that scalar for L independent configurations, or a Python float
when it is the same for all of them (a DH constant, a zero). Vectors are tuples of lanes and
matrices lists of rows. The helpers fold Python-float zeros and ones away at trace time, so the
base frame, ``a = 0`` links and ``alpha = +-pi/2`` twists cost no arithmetic.

Written this way the same code runs

* inside a Pallas kernel (:mod:`jaxclutter.kinematics.batched`, :mod:`jaxclutter.ik.batched`), one
  block of L configurations per program with every intermediate in registers, which a plain ``vmap`` cannot give on the GPU
  (XLA computes each output element in its own thread and so re-evaluates the chain for each of
  the 6 n Jacobian entries), and
* as ordinary XLA operations on (B,) arrays (the reference the kernel is tested against).

The DH parameters are Python floats taken from a concrete :class:`~jaxclutter.robot.Robot`
(:func:`dh_constants`); a traced robot cannot be compiled into a kernel.
"""

from __future__ import annotations

from typing import NamedTuple, Sequence, Union

import jax
import jax.numpy as jnp
import numpy as np

from jaxclutter.core.trig import sincos
from jaxclutter.robot import Array, Robot

Lane = Union[float, Array]
Vec3 = tuple[Lane, Lane, Lane]


class DHConstants(NamedTuple):
    """DH parameters of a chain as Python floats (cos/sin of alpha snapped to exact 0 and +-1).

    Attributes:
      ca, sa: cos/sin of alpha per joint. a, d, offset: per joint [m, m, rad].
      lower, upper: joint limits in q [rad] (+-inf where unlimited).
    """

    ca: tuple[float, ...]
    sa: tuple[float, ...]
    a: tuple[float, ...]
    d: tuple[float, ...]
    offset: tuple[float, ...]
    lower: tuple[float, ...]
    upper: tuple[float, ...]

    @property
    def n(self) -> int:
        return len(self.a)


def _snap(x: float) -> float:
    """Rounds values within 1e-12 of 0 or +-1 to them: cos(pi/2) = 6e-17 becomes 0."""
    for v in (0.0, 1.0, -1.0):
        if abs(x - v) < 1e-12:
            return v
    return float(x)


def dh_constants(robot: Robot) -> DHConstants:
    """The DH constants of a concrete robot.

    Raises:
      ValueError: if the robot's arrays are traced (inside ``jit`` with the robot as an argument).
    """
    leaves = (robot.a, robot.alpha, robot.d, robot.offset, robot.lower, robot.upper)
    if any(isinstance(x, jax.core.Tracer) for x in leaves):
        raise ValueError("robot must be concrete (not a traced jit argument) to be compiled into a kernel; "
                         "close over it instead of passing it to jit")
    a, alpha, d, off, lo, hi = (np.asarray(x, np.float64) for x in leaves)
    return DHConstants(tuple(_snap(np.cos(x)) for x in alpha), tuple(_snap(np.sin(x)) for x in alpha),
                       tuple(float(x) for x in a), tuple(float(x) for x in d), tuple(float(x) for x in off),
                       tuple(float(x) for x in lo), tuple(float(x) for x in hi))


# --- scalar arithmetic with trace-time constant folding --------------------------------------------


def _is(x: Lane, v: float) -> bool:
    return isinstance(x, (int, float)) and x == v


def mul(a: Lane, b: Lane) -> Lane:
    if _is(a, 0) or _is(b, 0):
        return 0.0
    if _is(a, 1):
        return b
    if _is(b, 1):
        return a
    if _is(a, -1):
        return -b
    if _is(b, -1):
        return -a
    return a * b


def add(a: Lane, b: Lane) -> Lane:
    if _is(a, 0):
        return b
    if _is(b, 0):
        return a
    return a + b


def sub(a: Lane, b: Lane) -> Lane:
    if _is(b, 0):
        return a
    if _is(a, 0):
        return -b
    return a - b


def total(xs: Sequence[Lane]) -> Lane:
    """Sum of lanes (0.0 for none)."""
    s: Lane = 0.0
    for x in xs:
        s = add(s, x)
    return s


def dot(u: Sequence[Lane], v: Sequence[Lane]) -> Lane:
    return total([mul(a, b) for a, b in zip(u, v)])


def cross(u: Vec3, v: Vec3) -> Vec3:
    return (sub(mul(u[1], v[2]), mul(u[2], v[1])), sub(mul(u[2], v[0]), mul(u[0], v[2])),
            sub(mul(u[0], v[1]), mul(u[1], v[0])))


def vsub(u: Sequence[Lane], v: Sequence[Lane]) -> tuple[Lane, ...]:
    return tuple(sub(a, b) for a, b in zip(u, v))


def norm(u: Sequence[Lane]) -> Lane:
    return jnp.sqrt(dot(u, u))


def full(x: Lane, like: Array) -> Array:
    """A lane as an array of ``like``'s shape and dtype (broadcasts Python-float constants)."""
    if isinstance(x, (int, float)):
        return jnp.full(like.shape, x, like.dtype)
    return x.astype(like.dtype)


# --- kinematics -------------------------------------------------------------------------------------


class LaneFrame(NamedTuple):
    """A frame as rotation columns x, y, z and origin p, each a Vec3 of lanes [base frame]."""

    x: Vec3
    y: Vec3
    z: Vec3
    p: Vec3


BASE = LaneFrame((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0), (0.0, 0.0, 0.0))


def dh_step(f: LaneFrame, ct: Lane, st: Lane, ca: float, sa: float, a: float, d: float) -> LaneFrame:
    """Same arithmetic as :func:`jaxclutter.core.chain.dh_step`, lane-wise."""
    x1 = tuple(add(mul(ct, f.x[k]), mul(st, f.y[k])) for k in range(3))
    y1 = tuple(sub(mul(ct, f.y[k]), mul(st, f.x[k])) for k in range(3))
    p = tuple(add(add(f.p[k], mul(d, f.z[k])), mul(a, x1[k])) for k in range(3))
    y2 = tuple(add(mul(ca, y1[k]), mul(sa, f.z[k])) for k in range(3))
    z2 = tuple(sub(mul(ca, f.z[k]), mul(sa, y1[k])) for k in range(3))
    return LaneFrame(x1, y2, z2, p)


def chain(dh: DHConstants, q: Sequence[Lane]) -> tuple[LaneFrame, list[Vec3], list[Vec3]]:
    """DH recursion: end frame plus every joint's axis z[i] and origin p[i] (frame i, 0-based).

    Args:
      dh: constants. q: n lanes of joint angles [rad].
    """
    f = BASE
    zs, ps = [], []
    for i in range(dh.n):
        zs.append(f.z)
        ps.append(f.p)
        th = add(q[i], dh.offset[i])
        st, ct = sincos(th)
        f = dh_step(f, ct, st, dh.ca[i], dh.sa[i], dh.a[i], dh.d[i])
    return f, zs, ps


def jacobian(zs: Sequence[Vec3], ps: Sequence[Vec3], pe: Vec3) -> list[list[Lane]]:
    """Geometric Jacobian as 6 rows of n lanes, [linear; angular], Eq. (2.9)-(2.11)."""
    cols = [cross(z, vsub(pe, p)) + tuple(z) for z, p in zip(zs, ps)]
    return [[c[r] for c in cols] for r in range(6)]


def hessian(zs: Sequence[Vec3], J: Sequence[Sequence[Lane]], rows: int) -> list[list[list[Lane]]]:
    """dJ[r][i]/dq_j for the first ``rows`` Jacobian rows (see :func:`jaxclutter.core.chain.jacobian_derivative`).

    Returns:
      H[r][i][j] lanes, r < rows.
    """
    n = len(zs)
    Jv = [tuple(J[r][i] for r in range(3)) for i in range(n)]
    H = [[[0.0] * n for _ in range(n)] for _ in range(rows)]
    for i in range(n):
        for j in range(n):
            hv = cross(zs[min(i, j)], Jv[max(i, j)])
            hw = cross(zs[j], zs[i]) if j < i else (0.0, 0.0, 0.0)
            for r in range(rows):
                H[r][i][j] = hv[r] if r < 3 else hw[r - 3]
    return H


def rotation_to_quat(x: Vec3, y: Vec3, z: Vec3) -> tuple[Lane, Lane, Lane, Lane]:
    """Unit quaternion (w, x, y, z), w >= 0, of R = [x y z] by Shepperd's method (as
    :func:`jaxclutter.kinematics.orientation.rotation_to_quat`: first largest pivot wins)."""
    R = [[x[0], y[0], z[0]], [x[1], y[1], z[1]], [x[2], y[2], z[2]]]
    tr = add(add(R[0][0], R[1][1]), R[2][2])
    cand = [
        (1 + tr, R[2][1] - R[1][2], R[0][2] - R[2][0], R[1][0] - R[0][1]),
        (R[2][1] - R[1][2], 1 + 2 * R[0][0] - tr, R[0][1] + R[1][0], R[0][2] + R[2][0]),
        (R[0][2] - R[2][0], R[0][1] + R[1][0], 1 + 2 * R[1][1] - tr, R[1][2] + R[2][1]),
        (R[1][0] - R[0][1], R[0][2] + R[2][0], R[1][2] + R[2][1], 1 + 2 * R[2][2] - tr),
    ]
    piv = [tr, R[0][0], R[1][1], R[2][2]]
    best, qv = piv[0], list(cand[0])
    for k in range(1, 4):
        take = piv[k] > best
        best = jnp.where(take, piv[k], best)
        qv = [jnp.where(take, c, v) for c, v in zip(cand[k], qv)]
    inv = 1.0 / norm(qv)
    sign = jnp.where(qv[0] < 0, -inv, inv)
    return tuple(v * sign for v in qv)  # type: ignore[return-value]


def quat_multiply(a: Sequence[Lane], b: Sequence[Lane]) -> tuple[Lane, Lane, Lane, Lane]:
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return (total([mul(w1, w2), -mul(x1, x2), -mul(y1, y2), -mul(z1, z2)]),
            total([mul(w1, x2), mul(x1, w2), mul(y1, z2), -mul(z1, y2)]),
            total([mul(w1, y2), -mul(x1, z2), mul(y1, w2), mul(z1, x2)]),
            total([mul(w1, z2), mul(x1, y2), -mul(y1, x2), mul(z1, w2)]))
