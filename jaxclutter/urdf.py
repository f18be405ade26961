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
  ``continuous`` joints with nq != nv).
"""

from __future__ import annotations

import numpy as np

from jaxclutter.robot import Robot

UNLIMITED_RAD = 1e4


def _rot_x(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def _rot_z(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def _rpy(R: np.ndarray) -> np.ndarray:
    """URDF roll-pitch-yaw (R = Rz(y) Ry(p) Rx(r)) of a rotation matrix."""
    cp = np.hypot(R[0, 0], R[1, 0])
    if cp > 1e-12:
        return np.array([np.arctan2(R[2, 1], R[2, 2]), np.arctan2(-R[2, 0], cp), np.arctan2(R[1, 0], R[0, 0])])
    return np.array([np.arctan2(-R[1, 2], R[1, 1]), np.arctan2(-R[2, 0], cp), 0.0])


def _fmt(v) -> str:
    return " ".join(f"{float(x):.17g}" for x in np.atleast_1d(v))


def fixed_part(a: float, alpha: float, d: float) -> np.ndarray:
    """(4, 4) F = Tz(d) Tx(a) Rx(alpha) of one DH row."""
    T = np.eye(4)
    T[:3, :3] = _rot_x(alpha)
    T[:3, 3] = [a, 0.0, d]
    return T


def inertial_to_com(pi_i: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    """Splits ``[m, mc (3), l_xx, l_xy, l_xz, l_yy, l_yz, l_zz]`` into mass, COM and inertia at the COM.

    Returns:
      (m [kg], c (3,) [m], I_c (3, 3) [kg m^2]), all in the link's DH frame.
    """
    m = float(pi_i[0])
    c = np.asarray(pi_i[1:4], float) / m
    xx, xy, xz, yy, yz, zz = pi_i[4:10]
    L = np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]], float)
    I_c = L - m * (c @ c * np.eye(3) - np.outer(c, c))
    return m, c, I_c


def to_urdf(robot: Robot, name: str | None = None) -> str:
    """URDF text of the chain (see module docstring for the frame layout).

    Args:
      robot: a concrete (not traced) robot.
      name: robot name in the URDF; defaults to ``robot.name``.

    Returns:
      The URDF as a string.
    """
    a, alpha, d, off = (np.asarray(x, float) for x in (robot.a, robot.alpha, robot.d, robot.offset))
    lo, hi = np.asarray(robot.lower, float), np.asarray(robot.upper, float)
    inert = None if robot.inertial is None else np.asarray(robot.inertial, float)
    n = robot.n
    out = [f'<?xml version="1.0"?>', f'<robot name="{name or robot.name}">', '  <link name="base_link"/>']
    F_prev = np.eye(4)
    for i in range(n):
        T = F_prev.copy()
        T[:3, :3] = F_prev[:3, :3] @ _rot_z(off[i])
        parent = "base_link" if i == 0 else f"link_{i}"
        lower = lo[i] if np.isfinite(lo[i]) else -UNLIMITED_RAD
        upper = hi[i] if np.isfinite(hi[i]) else UNLIMITED_RAD
        out.append(f'  <link name="link_{i + 1}">')
        if inert is not None:
            m, c, I_c = inertial_to_com(inert[i])
            F = fixed_part(a[i], alpha[i], d[i])
            c_link = F[:3, :3] @ c + F[:3, 3]
            out += [
                "    <inertial>",
                f'      <origin xyz="{_fmt(c_link)}" rpy="{_fmt(_rpy(F[:3, :3]))}"/>',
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
            f'    <origin xyz="{_fmt(T[:3, 3])}" rpy="{_fmt(_rpy(T[:3, :3]))}"/>',
            '    <axis xyz="0 0 1"/>',
            f'    <limit lower="{lower:.17g}" upper="{upper:.17g}" effort="1000" velocity="100"/>',
            "  </joint>",
        ]
        F_prev = fixed_part(a[i], alpha[i], d[i])
    out += [
        '  <link name="ee_link"/>',
        '  <joint name="joint_ee" type="fixed">',
        f'    <parent link="link_{n}"/>',
        '    <child link="ee_link"/>',
        f'    <origin xyz="{_fmt(F_prev[:3, 3])}" rpy="{_fmt(_rpy(F_prev[:3, :3]))}"/>',
        "  </joint>",
        "</robot>",
    ]
    return "\n".join(out) + "\n"
