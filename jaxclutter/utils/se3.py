"""Host-side (NumPy, float64) rotations and homogeneous transforms for building and exporting models.

The one place for the small SE(3) helpers that robot tables, the URDF export and the inertial maps
need; traced code uses :mod:`jaxclutter.core.chain` and :mod:`jaxclutter.kinematics.orientation`
instead. Conventions as in :mod:`jaxclutter.robot`: ``T_a_b`` (4, 4) is the pose of frame b in frame
a (``p_a = T_a_b @ p_b``); angles in [rad], lengths in [m].
"""

from __future__ import annotations

import numpy as np


def rot_x(a: float) -> np.ndarray:
    """(3, 3) rotation by ``a`` [rad] about x."""
    c, s = np.cos(a), np.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def rot_y(a: float) -> np.ndarray:
    """(3, 3) rotation by ``a`` [rad] about y."""
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def rot_z(a: float) -> np.ndarray:
    """(3, 3) rotation by ``a`` [rad] about z."""
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def rpy_to_matrix(rpy) -> np.ndarray:
    """(3, 3) rotation of URDF roll-pitch-yaw (3,) [rad]: ``R = Rz(yaw) Ry(pitch) Rx(roll)``."""
    r, p, y = rpy
    return rot_z(y) @ rot_y(p) @ rot_x(r)


def matrix_to_rpy(R: np.ndarray) -> np.ndarray:
    """URDF roll-pitch-yaw (3,) [rad] of a rotation, inverse of :func:`rpy_to_matrix` (yaw 0 at pitch +-pi/2)."""
    cp = np.hypot(R[0, 0], R[1, 0])
    if cp > 1e-12:
        return np.array([np.arctan2(R[2, 1], R[2, 2]), np.arctan2(-R[2, 0], cp), np.arctan2(R[1, 0], R[0, 0])])
    return np.array([np.arctan2(-R[1, 2], R[1, 1]), np.arctan2(-R[2, 0], cp), 0.0])


def homogeneous(R: np.ndarray, p) -> np.ndarray:
    """(4, 4) transform of a rotation (3, 3) and a translation (3,) [m]."""
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = p
    return T


def dh_fixed_part(a: float, alpha: float, d: float) -> np.ndarray:
    """(4, 4) ``F = Tz(d) Tx(a) Rx(alpha)``: the joint-independent part of one standard DH transform."""
    return homogeneous(rot_x(alpha), [a, 0.0, d])
