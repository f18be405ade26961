"""Column-wise DH chain recursion shared by FK and the Jacobian.

Everything is written as element-wise operations on 3-vectors (columns of the rotation),
never as 4x4 matrix products: under ``vmap`` this fuses into one kernel instead of many tiny
batched matmuls, which is what makes large-batch FK + Jacobian memory-bound.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax

from jaxclutter.core.trig import sincos
from jaxclutter.robot import Array, Robot


class Frame(NamedTuple):
    """A frame as rotation columns and origin, each (3,) [base frame]."""

    x: Array
    y: Array
    z: Array
    p: Array


def base_frame(dtype) -> Frame:
    """The identity frame in ``dtype``."""
    e = jnp.eye(3, dtype=dtype)
    return Frame(e[0], e[1], e[2], jnp.zeros(3, dtype))


def dh_step(f: Frame, theta: Array, ca: Array, sa: Array, a: Array, d: Array) -> Frame:
    """Applies one DH transform A = Rz(theta) Tz(d) Tx(a) Rx(alpha) to frame ``f``.

    Args:
      f: frame i-1.
      theta: () joint angle incl. offset [rad]; ca, sa: () cos/sin of alpha; a, d: () [m].

    Returns:
      frame i.
    """
    st, ct = sincos(theta)
    x1 = ct * f.x + st * f.y
    y1 = ct * f.y - st * f.x
    p = f.p + d * f.z + a * x1
    y2 = ca * y1 + sa * f.z
    z2 = ca * f.z - sa * y1
    return Frame(x1, y2, z2, p)


def chain_frames(robot: Robot, q: Array) -> list[Frame]:
    """All frames 0..n of the chain at ``q`` (python-unrolled over the static joint count).

    Args:
      robot: the chain. q: (n,) [rad].

    Returns:
      list of n + 1 frames, base first.
    """
    dtype = q.dtype
    ca, sa = jnp.cos(robot.alpha).astype(dtype), jnp.sin(robot.alpha).astype(dtype)
    theta = q + robot.offset.astype(dtype)
    a, d = robot.a.astype(dtype), robot.d.astype(dtype)
    frames = [base_frame(dtype)]
    for i in range(robot.n):
        frames.append(dh_step(frames[-1], theta[i], ca[i], sa[i], a[i], d[i]))
    return frames


def default_unroll(n: int) -> int:
    """How many DH steps :func:`joint_axes` unrolls per ``lax.scan`` iteration.

    CPU: 1 (rolled), which was the faster of the two when the batch is split over several XLA host
    devices. GPU: all n, so the chain fuses into one kernel instead of n launches with the frame
    round-tripping through memory. Timings: RESULTS.md, "Throughput: FK + Jacobian and CLIK".
    """
    return 1 if jax.default_backend() == "cpu" else n


def _dh_step_scalars(f: tuple, ct: Array, st: Array, ca: Array, sa: Array, a: Array, d: Array) -> tuple:
    """:func:`dh_step` on a frame flattened to 12 scalars (x, y, z columns, then p)."""
    x, y, z, p = f[0:3], f[3:6], f[6:9], f[9:12]
    x1 = tuple(ct * x[k] + st * y[k] for k in range(3))
    y1 = tuple(ct * y[k] - st * x[k] for k in range(3))
    pn = tuple(p[k] + d * z[k] + a * x1[k] for k in range(3))
    y2 = tuple(ca * y1[k] + sa * z[k] for k in range(3))
    z2 = tuple(ca * z[k] - sa * y1[k] for k in range(3))
    return x1 + y2 + z2 + pn


def joint_axes(robot: Robot, q: Array, unroll: int | None = None) -> tuple[Frame, Array, Array]:
    """The DH recursion as a ``lax.scan`` over joints: end frame plus every joint's axis and origin.

    Same arithmetic as :func:`chain_frames` (one :func:`dh_step` per joint), with sin/cos of all
    joint angles computed up front (:func:`~jaxclutter.core.trig.sincos`) and the frame
    carried as 12 separate scalars: under ``vmap`` each becomes one contiguous (B,) array, which
    XLA vectorises better than (B, 3) columns on the CPU (RESULTS.md, "Throughput: FK + Jacobian and CLIK").

    Args:
      robot: the chain.
      q: (n,) joint angles [rad].
      unroll: DH steps per scan iteration (static); None picks :func:`default_unroll`.

    Returns:
      (frame n, z (n, 3), p (n, 3)): ``z[i]``, ``p[i]`` are the z-axis and origin of DH frame i,
      i.e. the axis of joint i + 1 (1-based) and a point on it [base frame, m].
    """
    dtype = q.dtype
    ca, sa = jnp.cos(robot.alpha).astype(dtype), jnp.sin(robot.alpha).astype(dtype)
    st, ct = sincos(q + robot.offset.astype(dtype))
    a, d = robot.a.astype(dtype), robot.d.astype(dtype)
    one, zero = jnp.ones((), dtype), jnp.zeros((), dtype)
    f0 = (one, zero, zero, zero, one, zero, zero, zero, one, zero, zero, zero)

    def step(f, row):
        return _dh_step_scalars(f, *row), f[6:12]

    unroll = default_unroll(robot.n) if unroll is None else unroll
    end, zp = lax.scan(step, f0, (ct, st, ca, sa, a, d), unroll=unroll)
    z, p = jnp.stack(zp[:3], axis=1), jnp.stack(zp[3:], axis=1)
    frame = Frame(jnp.stack(end[0:3]), jnp.stack(end[3:6]), jnp.stack(end[6:9]), jnp.stack(end[9:12]))
    return frame, z, p


def jacobian_from_axes(z: Array, p: Array, pe: Array) -> Array:
    """Geometric Jacobian (6, n) [linear; angular] from stacked joint axes, Eq. (2.9)-(2.11).

    Args:
      z: (n, 3) joint axes. p: (n, 3) points on them. pe: (3,) end-effector origin [base frame].
    """
    Jv = cross(z.T, (pe - p).T)  # (3, n)
    return jnp.concatenate([Jv, z.T])


def jacobian_derivative(z: Array, Jv: Array) -> Array:
    """Derivative of the geometric Jacobian with respect to q (the kinematic Hessian).

    For revolute joints i, j (0-based columns): a rotation of joint j moves everything distal to it
    about ``z[j]``, so ``dJ_O,i/dq_j = z_j x z_i`` for j < i (0 otherwise) and
    ``dJ_P,i/dq_j = z_min(i,j) x J_P,max(i,j)`` (symmetric in i, j).

    Args:
      z: (n, 3) joint axes. Jv: (3, n) linear rows of the Jacobian [base frame].

    Returns:
      H: (6, n, n) with ``H[:, i, j] = d J[:, i] / d q_j``.
    """
    n = z.shape[0]
    i, j = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    lo, hi = np.minimum(i, j).ravel(), np.maximum(i, j).ravel()
    Hv = cross(z[lo].T, Jv[:, hi])  # (3, n * n)
    Hw = cross(z[j.ravel()].T, z[i.ravel()].T) * jnp.asarray((j < i).ravel(), z.dtype)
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

