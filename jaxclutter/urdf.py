"""URDF export of a DH chain, so pytorch-kinematics, Pinocchio and MuJoCo load exactly our robot.

Layout of the exported tree (host-side, NumPy):

* ``base_link`` is DH frame 0.
* Joint ``joint_i`` (revolute, axis z) has parent ``link_{i-1}`` and child ``link_i``; its origin is
  ``F_{i-1} Rz(offset_i)`` where ``F_i = Tz(d_i) Tx(a_i) Rx(alpha_i)`` is the fixed part of A_i
  (F_0 = I, ``link_0`` = ``base_link``). So ``link_i`` is DH frame i-1 turned by theta_i, and DH frame
  i is ``link_i`` followed by F_i.
* A fixed joint ``joint_ee`` with origin F_n ends in ``ee_link`` = DH frame n (the end effector).
* Inertials (when the robot has them) are the DH-frame parameters of link i re-expressed in
  ``link_i``: the URDF inertial frame is put at the centre of mass with the axes of DH frame i, and
  the inertia is moved to the centre of mass with the parallel-axis theorem.
* Unlimited joints are exported as revolute joints with limits of +-1e4 rad (Pinocchio reads
  ``continuous`` joints with nq != nv). ``effort`` and ``velocity`` are the robot's ``tau_max`` and
  ``qd_max`` where it has them, else :data:`UNRATED_EFFORT` / :data:`UNRATED_VELOCITY`.
"""

from __future__ import annotations

import numpy as np

from jaxclutter.robot import Robot
from jaxclutter.utils.se3 import dh_fixed_part, matrix_to_rpy, rot_z

UNLIMITED_RAD = 1e4
UNRATED_EFFORT, UNRATED_VELOCITY = 1000.0, 100.0
"""URDF ``effort`` [N m] and ``velocity`` [rad/s] written for a robot without ``tau_max`` / ``qd_max``."""


def _fmt(v) -> str:
    return " ".join(f"{float(x):.17g}" for x in np.atleast_1d(v))


def to_urdf(robot: Robot, name: str | None = None) -> str:
    """URDF text of the chain (see module docstring for the frame layout).

    Args:
      robot: a concrete (not traced) robot.
      name: robot name in the URDF; defaults to ``robot.name``.

    Returns:
      The URDF as a string.
    """
    from jaxclutter.dynamics.inertia import inertial_to_com  # on use: ``import jaxclutter`` leaves the dynamics subpackage unloaded

    a, alpha, d, off = (np.asarray(x, float) for x in (robot.a, robot.alpha, robot.d, robot.offset))
    lo, hi = np.asarray(robot.lower, float), np.asarray(robot.upper, float)
    inert = None if robot.inertial is None else np.asarray(robot.inertial, float)
    def rating(x, default):  # the robot's rating per joint; the default where it has none (None or inf)
        x = np.full(robot.n, np.inf) if x is None else np.asarray(x, float)
        return np.where(np.isfinite(x), x, default)

    effort, velocity = rating(robot.tau_max, UNRATED_EFFORT), rating(robot.qd_max, UNRATED_VELOCITY)
    n = robot.n
    out = [f'<?xml version="1.0"?>', f'<robot name="{name or robot.name}">', '  <link name="base_link"/>']
    F_prev = np.eye(4)
    for i in range(n):
        T = F_prev.copy()
        T[:3, :3] = F_prev[:3, :3] @ rot_z(off[i])
        parent = "base_link" if i == 0 else f"link_{i}"
        lower = lo[i] if np.isfinite(lo[i]) else -UNLIMITED_RAD
        upper = hi[i] if np.isfinite(hi[i]) else UNLIMITED_RAD
        out.append(f'  <link name="link_{i + 1}">')
        if inert is not None:
            m, c, I_c = inertial_to_com(inert[i])
            F = dh_fixed_part(a[i], alpha[i], d[i])
            c_link = F[:3, :3] @ c + F[:3, 3]
            out += [
                "    <inertial>",
                f'      <origin xyz="{_fmt(c_link)}" rpy="{_fmt(matrix_to_rpy(F[:3, :3]))}"/>',
                f'      <mass value="{m:.17g}"/>',
                f'      <inertia ixx="{I_c[0, 0]:.17g}" ixy="{I_c[0, 1]:.17g}" ixz="{I_c[0, 2]:.17g}" '
                f'iyy="{I_c[1, 1]:.17g}" iyz="{I_c[1, 2]:.17g}" izz="{I_c[2, 2]:.17g}"/>',
                "    </inertial>",
            ]
        out.append("  </link>")
        out += [
            f'  <joint name="joint_{i + 1}" type="revolute">',
            f'    <parent link="{parent}"/>',
            f'    <child link="link_{i + 1}"/>',
            f'    <origin xyz="{_fmt(T[:3, 3])}" rpy="{_fmt(matrix_to_rpy(T[:3, :3]))}"/>',
            '    <axis xyz="0 0 1"/>',
            f'    <limit lower="{lower:.17g}" upper="{upper:.17g}" effort="{effort[i]:.17g}" '
            f'velocity="{velocity[i]:.17g}"/>',
            "  </joint>",
        ]
        F_prev = dh_fixed_part(a[i], alpha[i], d[i])
    out += [
        '  <link name="ee_link"/>',
        '  <joint name="joint_ee" type="fixed">',
        f'    <parent link="link_{n}"/>',
        '    <child link="ee_link"/>',
        f'    <origin xyz="{_fmt(F_prev[:3, 3])}" rpy="{_fmt(matrix_to_rpy(F_prev[:3, :3]))}"/>',
        "  </joint>",
        "</robot>",
    ]
    return "\n".join(out) + "\n"
