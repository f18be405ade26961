"""Collision geometry of the Jaco² (capsules) and NumPy distance helpers (host-side, vectorised).

The capsule table is ``data/planning/jaco2_collision.json`` (radii from the link meshes' bounding
ellipsoids). The DH frames of a batch of configurations come from :func:`jaxclutter.kinematics.numpy_fk.dh_frames`
(re-exported here as :func:`dh_frames`), the package's one NumPy DH chain: in the planner's host-side
loops one NumPy call over a whole path is cheaper than many JAX dispatches.
"""

from __future__ import annotations

import dataclasses
import functools

import numpy as np

from jaxclutter.kinematics.numpy_fk import dh_frames  # noqa: F401  (re-exported: the planner imports it from here)
from jaxclutter.utils.data import read_json


@dataclasses.dataclass(frozen=True)
class RobotCapsules:
    """The robot's capsules.

    Attributes:
      names: capsule names. frame: (C,) DH frame index each capsule is fixed to.
      p0, p1: (C, 3) segment end points in their DH frames [m]. radius: (C,) [m].
      self_pairs: (P, 2) capsule index pairs checked for self-collision.
    """

    names: tuple[str, ...]
    frame: np.ndarray
    p0: np.ndarray
    p1: np.ndarray
    radius: np.ndarray
    self_pairs: np.ndarray

    @property
    def hand(self) -> np.ndarray:
        """Indices of the capsules fixed to the end-effector frame (palm and fingers)."""
        return np.flatnonzero(self.frame == self.frame.max())


@functools.lru_cache(maxsize=1)
def jaco2_capsules() -> RobotCapsules:
    """The Jaco² capsule model read from ``data/planning/jaco2_collision.json``."""
    t = read_json("planning", "jaco2_collision.json")
    caps = t["capsules"]
    names = tuple(c["name"] for c in caps)
    idx = {n: i for i, n in enumerate(names)}
    return RobotCapsules(
        names=names,
        frame=np.array([c["frame"] for c in caps], int),
        p0=np.array([c["from"] for c in caps], float),
        p1=np.array([c["to"] for c in caps], float),
        radius=np.array([c["radius"] for c in caps], float),
        self_pairs=np.array([[idx[a], idx[b]] for a, b in t["self_pairs"]], int),
    )


def capsule_segments(caps: RobotCapsules, T: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World end points of every capsule.

    Args:
      caps: the capsule model. T: (..., n + 1, 4, 4) DH frames (:func:`dh_frames`).

    Returns:
      (a, b): (..., C, 3) segment end points in the base frame [m].
    """
    F = T[..., caps.frame, :, :]
    a = np.einsum("...cij,cj->...ci", F[..., :3, :3], caps.p0) + F[..., :3, 3]
    b = np.einsum("...cij,cj->...ci", F[..., :3, :3], caps.p1) + F[..., :3, 3]
    return a, b


def segment_segment(p1: np.ndarray, q1: np.ndarray, p2: np.ndarray, q2: np.ndarray,
                    eps: float = 1e-12, xp=np) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Closest points of segment pairs [p1, q1] and [p2, q2] (broadcasting; Ericson, RTCD 5.1.9).

    Args:
      p1, q1, p2, q2: (..., 3) end points [m]. xp: the array namespace (NumPy, or ``jax.numpy``
        when traced).

    Returns:
      (distance (...,), closest point on segment 1 (..., 3), on segment 2 (..., 3)).
    """
    d1, d2, r = q1 - p1, q2 - p2, p1 - p2
    a = xp.sum(d1 * d1, -1)
    e = xp.sum(d2 * d2, -1)
    f = xp.sum(d2 * r, -1)
    c = xp.sum(d1 * r, -1)
    b = xp.sum(d1 * d2, -1)
    denom = a * e - b * b
    s = xp.where(denom > eps, xp.clip((b * f - c * e) / xp.maximum(denom, eps), 0.0, 1.0), 0.0)
    t = (b * s + f) / xp.maximum(e, eps)
    s = xp.where(t < 0, xp.clip(-c / xp.maximum(a, eps), 0.0, 1.0), xp.where(t > 1, xp.clip((b - c) / xp.maximum(a, eps), 0.0, 1.0), s))
    t = xp.clip(t, 0.0, 1.0)
    c1 = p1 + s[..., None] * d1
    c2 = p2 + t[..., None] * d2
    return xp.linalg.norm(c1 - c2, axis=-1), c1, c2


def point_segment_2d(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance from points to 2-D segments (broadcasting): p, a, b (..., 2) -> (...,) [m].

    Written per coordinate (the same operations, in the same order, as the vector form
    ``|p - (a + t (b - a))|``, without the (..., 2) temporaries: the hand checker calls it in every
    RRT extension)."""
    abx, aby = b[..., 0] - a[..., 0], b[..., 1] - a[..., 1]
    t = np.clip(((p[..., 0] - a[..., 0]) * abx + (p[..., 1] - a[..., 1]) * aby)
                / np.maximum(abx * abx + aby * aby, 1e-12), 0.0, 1.0)
    dx = p[..., 0] - (a[..., 0] + t * abx)
    dy = p[..., 1] - (a[..., 1] + t * aby)
    return np.sqrt(dx * dx + dy * dy)
