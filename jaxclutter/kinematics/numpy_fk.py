"""Forward kinematics and the geometric Jacobian of standard-DH chains in NumPy (host side, never traced).

The one NumPy DH implementation of the package: the planner's collision geometry over whole paths
(:mod:`jaxclutter.planning.geometry`), the benchmark's NumPy competitor
(:mod:`jaxclutter.kinematics.benchmark`), chapter 5's NumPy labelling reference and the tests'
NumPy references (:mod:`jaxclutter.testing.kinematics_refs`) all call it. It shares no code with
the JAX recursion of :mod:`jaxclutter.kinematics.forward`, so the two check each other; both are
tested against Pinocchio.

The recursion follows the columns of ``T_0_i`` (frame axes x, y, z and origin p, (..., 3) each)
through ``A_i = Rz(theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i)``, ``theta_i = q_i + offset_i`` (thesis
Table 2.1), vectorised over any leading batch dimensions of q with a Python loop over the joints.

Example::

    >>> import numpy as np
    >>> from jaxclutter import robots
    >>> from jaxclutter.kinematics import numpy_fk
    >>> T = numpy_fk.dh_frames(robots.planar3(), np.zeros((5, 3)))   # (5, 4, 4, 4)
    >>> p, R, J = numpy_fk.dh_position_and_jacobian(robots.planar3(), np.zeros(3))  # (3,), (3, 3), (6, 3)
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

DH_KEYS = ("a", "alpha", "d", "offset")
"""The DH parameters a chain must carry, each (n,) [m, rad, m, rad]."""

__all__ = ["DH_KEYS", "dh_table", "dh_frames", "dh_position_and_jacobian"]


def dh_table(model: Any) -> dict[str, np.ndarray]:
    """The DH parameters of a chain as float64 NumPy arrays.

    Args:
      model: a DH robot (:class:`jaxclutter.Robot`, or any object with attributes ``a``, ``alpha``,
        ``d``, ``offset``) or a mapping with those keys.

    Returns:
      {"a", "alpha", "d", "offset"}: (n,) float64 each [m, rad, m, rad].

    Raises:
      ValueError: when a parameter is missing, not 1-D, of unequal length or not finite.
    """
    get = model.get if isinstance(model, Mapping) else (lambda k: getattr(model, k, None))
    out = {}
    for key in DH_KEYS:
        v = get(key)
        if v is None:
            raise ValueError(f"model must be a DH chain with {DH_KEYS}; {type(model).__name__} has no {key!r}")
        v = np.asarray(v, np.float64)
        if v.ndim != 1 or (out and v.shape != out["a"].shape):
            raise ValueError(f"model's DH parameter {key!r} must be (n,) like 'a', got shape {v.shape}")
        if not np.all(np.isfinite(v)):
            raise ValueError(f"model's DH parameter {key!r} is not finite: {v}")
        out[key] = v
    return out


def _axes(model: Any, q: Any, dtype: Any):
    """Checked inputs and the frames: (dh, q, [(x, y, z, p) of frames 0..n], each (..., 3))."""
    dh = dh_table(model)
    n = dh["a"].shape[0]
    q = np.asarray(q)
    dt = np.dtype(q.dtype if dtype is None and q.dtype in (np.float32, np.float64) else (dtype or np.float64))
    q = q.astype(dt, copy=False)
    if q.ndim < 1 or q.shape[-1] != n:
        raise ValueError(f"q must be (..., n) with n = {n} joints, got shape {q.shape}")
    th = q + dh["offset"].astype(dt)
    ct, st = np.cos(th), np.sin(th)
    ca, sa = np.cos(dh["alpha"]).astype(dt), np.sin(dh["alpha"]).astype(dt)
    a, d = dh["a"].astype(dt), dh["d"].astype(dt)
    batch = q.shape[:-1]
    x = np.zeros(batch + (3,), dt)
    x[..., 0] = 1
    y = np.zeros(batch + (3,), dt)
    y[..., 1] = 1
    z = np.zeros(batch + (3,), dt)
    z[..., 2] = 1
    p = np.zeros(batch + (3,), dt)
    frames = [(x, y, z, p)]
    for i in range(n):
        c, s = ct[..., i:i + 1], st[..., i:i + 1]
        x1 = c * x + s * y  # Rz(theta_i)
        y1 = c * y - s * x
        p = p + d[i] * z + a[i] * x1  # Tz(d_i) Tx(a_i)
        y, z = ca[i] * y1 + sa[i] * z, ca[i] * z - sa[i] * y1  # Rx(alpha_i)
        x = x1
        frames.append((x, y, z, p))
    return dh, q, frames


def dh_frames(model: Any, q: Any, dtype: Any = np.float64) -> np.ndarray:
    """Poses of all DH frames for a batch of configurations (NumPy twin of :func:`jaxclutter.link_poses`).

    Args:
      model: a DH chain (:func:`dh_table`).
      q: (..., n) joint angles [rad].
      dtype: computation and output dtype; default float64, None: q's dtype when it is float32/float64.

    Returns:
      T_0_i: (..., n + 1, 4, 4) poses of DH frames 0 (identity) .. n in the base frame.

    Raises:
      ValueError: for a model that is not a DH chain or q whose last axis is not n.
    """
    _, q, frames = _axes(model, q, dtype)
    T = np.zeros(q.shape[:-1] + (len(frames), 4, 4), q.dtype)
    for i, cols in enumerate(frames):
        for k, col in enumerate(cols):
            T[..., i, :3, k] = col
    T[..., 3, 3] = 1
    return T


def dh_position_and_jacobian(model: Any, q: Any, dtype: Any = np.float64) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """End-effector position, rotation and geometric Jacobian (NumPy twin of
    :func:`jaxclutter.position_and_jacobian`), Eq. (2.8)-(2.11).

    Column i of J is ``[z_{i-1} x (p_n - p_{i-1}); z_{i-1}]``.

    Args:
      model: a DH chain (:func:`dh_table`).
      q: (..., n) joint angles [rad].
      dtype: as in :func:`dh_frames`.

    Returns:
      p: (..., 3) end-effector position [m, base]. R: (..., 3, 3) its rotation [base].
      J: (..., 6, n) [linear; angular] geometric Jacobian [base].

    Raises:
      ValueError: as :func:`dh_frames`.
    """
    _, _, frames = _axes(model, q, dtype)
    x, y, z, p = frames[-1]
    Z = np.stack([f[2] for f in frames[:-1]], axis=-1)  # (..., 3, n)
    P = np.stack([f[3] for f in frames[:-1]], axis=-1)
    Jv = np.cross(Z, p[..., :, None] - P, axis=-2)
    return p, np.stack([x, y, z], axis=-1), np.concatenate([Jv, Z], axis=-2)
