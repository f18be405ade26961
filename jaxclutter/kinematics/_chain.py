"""Column-wise DH chain recursion shared by FK and the Jacobian.

Everything is written as element-wise operations on 3-vectors (columns of the rotation),
never as 4x4 matrix products: under ``vmap`` this fuses into one kernel instead of many tiny
batched matmuls, which is what makes large-batch FK + Jacobian memory-bound.
"""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp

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
    ct, st = jnp.cos(theta), jnp.sin(theta)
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


def frame_to_matrix(f: Frame) -> Array:
    """(4, 4) homogeneous matrix of a frame."""
    R = jnp.stack([f.x, f.y, f.z], axis=1)
    top = jnp.concatenate([R, f.p[:, None]], axis=1)
    bottom = jnp.array([[0, 0, 0, 1]], dtype=f.p.dtype)
    return jnp.concatenate([top, bottom], axis=0)


def cross(u: Array, v: Array) -> Array:
    """Cross product of two (3,) vectors written element-wise (fuses better than jnp.cross)."""
    return jnp.stack(
        [u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]]
    )


def jacobian_from_frames(frames: list[Frame]) -> Array:
    """Geometric Jacobian (6, n) [linear; angular] in the base frame, Eq. (2.9)-(2.11).

    For revolute joint i (1-based), ``J_P,i = z_{i-1} x (p_n - p_{i-1})`` and ``J_O,i = z_{i-1}``.
    """
    pe = frames[-1].p
    cols = []
    for f in frames[:-1]:
        cols.append(jnp.concatenate([cross(f.z, pe - f.p), f.z]))
    return jnp.stack(cols, axis=1)
