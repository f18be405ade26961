"""Chain kinematics written lane-wise, for hand-written batched kernels.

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

The chain's constants are Python floats taken from a concrete :class:`~jaxclutter.robot.Robot`
(:func:`chain_constants`: the concrete step-frame recursion of :mod:`jaxclutter.core.chain`, a DH
table's own parameters for a DH chain); a traced robot cannot be compiled into a kernel.
"""

from __future__ import annotations

import math
from typing import NamedTuple, Sequence, Union

import jax.numpy as jnp
import numpy as np

from jaxclutter.core.chain import concrete_form, is_concrete
from jaxclutter.core.trig import sincos
from jaxclutter.robot import Array, Robot

Lane = Union[float, Array]
Vec3 = tuple[Lane, Lane, Lane]


class ChainConstants(NamedTuple):
    """The concrete step-frame recursion of a chain (:func:`jaxclutter.core.chain.concrete_form`) as
    Python floats, snapped to exact 0 and +-1 where within 1e-12 (hashable).

    Attributes:
      start: 12 floats, the start frame N_0 (x, y, z columns, then origin).
      offset: per joint, the constant part of theta [rad]. t: per joint (tx, ty, tz) [m].
      ca, sa: cos/sin of alpha per joint. end: (cos, sin) of the final z rotation, or None.
      revolute: per joint, True for revolute, False for prismatic.
      lower, upper: joint limits in q [rad or m] (+-inf where unlimited).
    """

    start: tuple[float, ...]
    offset: tuple[float, ...]
    t: tuple[tuple[float, float, float], ...]
    ca: tuple[float, ...]
    sa: tuple[float, ...]
    end: tuple[float, float] | None
    revolute: tuple[bool, ...]
    lower: tuple[float, ...]
    upper: tuple[float, ...]

    @property
    def n(self) -> int:
        return len(self.offset)


def _snap(x: float) -> float:
    """Rounds values within 1e-12 of 0 or +-1 to them: cos(pi/2) = 6e-17 becomes 0."""
    for v in (0.0, 1.0, -1.0):
        if abs(x - v) < 1e-12:
            return v
    return float(x)


def chain_constants(robot: Robot, snap: bool = True) -> ChainConstants:
    """The lane-wise constants of a concrete robot.

    Args:
      robot: a concrete robot.
      snap: round constants within 1e-12 of 0 or +-1 to them, so the arithmetic on them folds away at
        trace time (the Pallas kernels: fewer register operations). The lane-wise XLA paths pass False:
        XLA:CPU's loop fusion recomputes the shared chain once per output, and the folded graph
        (``cos(pi/2) = 0``) fused into more duplicated work (float32 Jaco2 FK + J: 8,600 against 5,060
        flops per configuration in XLA's cost analysis, and about 1.3x the time).

    Raises:
      ValueError: if the robot's arrays are traced (inside ``jit`` with the robot as an argument).
    """
    if not is_concrete(robot):
        raise ValueError("robot must be concrete (not a traced jit argument) to be compiled into a kernel; "
                         "close over it instead of passing it to jit")
    f = concrete_form(robot, snap)
    S = np.asarray(f.start, np.float64)
    fl = lambda xs: tuple(float(x) for x in xs)  # noqa: E731
    return ChainConstants(
        start=fl(S[:3, 0]) + fl(S[:3, 1]) + fl(S[:3, 2]) + fl(S[:3, 3]), offset=fl(f.offset),
        t=tuple(fl(row) for row in np.asarray(f.t)), ca=fl(f.ca), sa=fl(f.sa),
        end=None if f.end is None else fl(f.end), revolute=tuple(f.revolute),
        lower=fl(np.asarray(robot.lower, np.float64)), upper=fl(np.asarray(robot.upper, np.float64)))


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


def step(f: LaneFrame, ct: Lane, st: Lane, t: Sequence[Lane], ca: float, sa: float) -> LaneFrame:
    """One step ``N Rz(theta) Tr(t) Rx(alpha)`` of the recursion (:func:`jaxclutter.core.chain.step_scalars`), lane-wise."""
    x1 = tuple(add(mul(ct, f.x[k]), mul(st, f.y[k])) for k in range(3))
    y1 = tuple(sub(mul(ct, f.y[k]), mul(st, f.x[k])) for k in range(3))
    p = tuple(total([f.p[k], mul(t[0], x1[k]), mul(t[1], y1[k]), mul(t[2], f.z[k])]) for k in range(3))
    y2 = tuple(add(mul(ca, y1[k]), mul(sa, f.z[k])) for k in range(3))
    z2 = tuple(sub(mul(ca, f.z[k]), mul(sa, y1[k])) for k in range(3))
    return LaneFrame(x1, y2, z2, p)


def chain(cc: ChainConstants, q: Sequence[Lane]) -> tuple[LaneFrame, list[Vec3], list[Vec3]]:
    """The recursion: tool frame plus every joint's axis z[i] and a point p[i] on it (0-based).

    Args:
      cc: constants. q: n lanes of joint positions [rad or m].
    """
    s = cc.start
    f = LaneFrame(s[0:3], s[3:6], s[6:9], s[9:12])
    zs, ps = [], []
    for i in range(cc.n):
        zs.append(f.z)
        ps.append(f.p)
        t = cc.t[i]
        if cc.revolute[i]:
            st, ct = sincos(add(q[i], cc.offset[i]))
        else:  # prismatic: constant angle (folded), the joint slides along z
            st, ct = _snap(math.sin(cc.offset[i])), _snap(math.cos(cc.offset[i]))
            t = (t[0], t[1], add(q[i], t[2]))
        f = step(f, ct, st, t, cc.ca[i], cc.sa[i])
    if cc.end is not None:
        c, sn = cc.end
        f = LaneFrame(tuple(add(mul(c, f.x[k]), mul(sn, f.y[k])) for k in range(3)),
                      tuple(sub(mul(c, f.y[k]), mul(sn, f.x[k])) for k in range(3)), f.z, f.p)
    return f, zs, ps


def jacobian(zs: Sequence[Vec3], ps: Sequence[Vec3], pe: Vec3, revolute: Sequence[bool] | None = None
             ) -> list[list[Lane]]:
    """Geometric Jacobian as 6 rows of n lanes, [linear; angular], Eq. (2.9)-(2.11); a prismatic
    column is ``[z; 0]``."""
    revolute = [True] * len(zs) if revolute is None else revolute
    cols = [cross(z, vsub(pe, p)) + tuple(z) if r else tuple(z) + (0.0, 0.0, 0.0)
            for z, p, r in zip(zs, ps, revolute)]
    return [[c[r] for c in cols] for r in range(6)]


def hessian(zs: Sequence[Vec3], J: Sequence[Sequence[Lane]], rows: int, revolute: Sequence[bool] | None = None
            ) -> list[list[list[Lane]]]:
    """dJ[r][i]/dq_j for the first ``rows`` Jacobian rows (see :func:`jaxclutter.core.chain.jacobian_derivative`).

    Returns:
      H[r][i][j] lanes, r < rows.
    """
    n = len(zs)
    revolute = [True] * n if revolute is None else revolute
    Jv = [tuple(J[r][i] for r in range(3)) for i in range(n)]
    H = [[[0.0] * n for _ in range(n)] for _ in range(rows)]
    zero = (0.0, 0.0, 0.0)
    for i in range(n):
        for j in range(n):
            a, b = min(i, j), max(i, j)
            hv = cross(zs[a], Jv[b]) if revolute[a] else zero
            hw = cross(zs[j], zs[i]) if j < i and revolute[i] and revolute[j] else zero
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
