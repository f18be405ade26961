"""URDF export of any chain, so pytorch-kinematics, Pinocchio and MuJoCo load exactly our robot.

Layout of the exported tree (host-side, NumPy), with the robot's own names
(:attr:`~jaxclutter.robot.Robot.link_names`, ``joint_names``, ``tool_name``):

* the base link ``link_names[0]`` is the base frame; when ``T_base`` is not the identity, a root link
  ``world`` and a fixed joint ``world_joint`` (origin ``T_base``) hold it;
* joint i (``revolute`` or ``prismatic``) has parent ``link_names[i]`` and child ``link_names[i + 1]``,
  origin ``T_parent_joint[i]`` and axis ``axis[i]``, so the child link's frame is joint frame i;
* a fixed joint ``<tool_name>_joint`` with origin ``T_tool`` ends in the link ``tool_name`` (none
  when the tool is link n itself: ``tool_name == link_names[-1]`` and ``T_tool`` the identity);
* inertials (when the robot has them, for links with any) are the link-frame parameters re-expressed
  in the joint frame: the URDF inertial frame is put at the centre of mass with the axes of the link
  frame (``T_joint_link``), and the inertia is moved to the centre of mass (parallel-axis theorem);
* unlimited joints are exported with limits of +-:data:`UNLIMITED_RAD` (Pinocchio reads
  ``continuous`` joints with nq != nv); ``effort`` and ``velocity`` are the robot's ``tau_max`` and
  ``qd_max`` where finite, else :data:`UNRATED_EFFORT` / :data:`UNRATED_VELOCITY`; ``damping`` and
  ``friction`` go into ``<dynamics>`` when the robot has them.

:func:`jaxclutter.robots.from_urdf` of the text gives the same robot back (transforms to the 17
printed digits; a DH robot comes back with its inertials about the joint frames and
``T_joint_link`` the identity, which is the same model).
"""

from __future__ import annotations

import numpy as np

from jaxclutter.robot import Robot
from jaxclutter.utils.se3 import matrix_to_rpy

UNLIMITED_RAD = 1e4
UNRATED_EFFORT, UNRATED_VELOCITY = 1000.0, 100.0
"""URDF ``effort`` [N m] and ``velocity`` [rad/s] written for a joint without a finite rating."""


def _fmt(v) -> str:
    return " ".join(f"{float(x):.17g}" for x in np.atleast_1d(v))


def _origin(T: np.ndarray, indent: str) -> str:
    return f'{indent}<origin xyz="{_fmt(T[:3, 3])}" rpy="{_fmt(matrix_to_rpy(T[:3, :3]))}"/>'


def to_urdf(robot: Robot, name: str | None = None) -> str:
    """URDF text of the chain (see module docstring for the layout).

    Args:
      robot: a concrete (not traced) robot.
      name: robot name in the URDF; defaults to ``robot.name``.

    Returns:
      The URDF as a string.
    """
    from jaxclutter.dynamics.inertia import inertia_matrix, inertial_to_com  # on use: ``import jaxclutter`` leaves the dynamics subpackage unloaded

    n = robot.n
    T = np.asarray(robot.T_parent_joint, float)
    axis = np.asarray(robot.axis, float)
    C = np.asarray(robot.T_joint_link, float)
    lo, hi = np.asarray(robot.lower, float), np.asarray(robot.upper, float)
    inert = None if robot.inertial is None else np.asarray(robot.inertial, float)

    def rating(x, default):  # the robot's rating per joint; the default where it has none (None or inf)
        x = np.full(n, np.inf) if x is None else np.asarray(x, float)
        return np.where(np.isfinite(x), x, default)

    effort, velocity = rating(robot.tau_max, UNRATED_EFFORT), rating(robot.qd_max, UNRATED_VELOCITY)
    links = list(robot.link_names) if len(robot.link_names) == n + 1 else ["base_link"] + [f"link_{i + 1}" for i in range(n)]
    joints = list(robot.joint_names) if len(robot.joint_names) == n else [f"joint_{i + 1}" for i in range(n)]
    out = ['<?xml version="1.0"?>', f'<robot name="{name or robot.name}">']
    Tb = np.asarray(robot.T_base, float)
    if np.abs(Tb - np.eye(4)).max() > 0:
        out += ['  <link name="world"/>', '  <joint name="world_joint" type="fixed">', '    <parent link="world"/>',
                f'    <child link="{links[0]}"/>', _origin(Tb, "    "), "  </joint>"]
    out.append(f'  <link name="{links[0]}"/>')
    for i in range(n):
        out.append(f'  <link name="{links[i + 1]}">')
        if inert is not None and np.any(inert[i] != 0):
            if inert[i, 0] > 0:
                m, c, I_c = inertial_to_com(inert[i])
            else:  # a massless link with a rotational inertia about its origin
                m, c, I_c = 0.0, np.zeros(3), inertia_matrix(inert[i])
            out += [
                "    <inertial>",
                _origin(np.block([[C[i][:3, :3], (C[i][:3, :3] @ c + C[i][:3, 3])[:, None]], [np.zeros((1, 3)), np.ones((1, 1))]]),
                        "      "),
                f'      <mass value="{m:.17g}"/>',
                f'      <inertia ixx="{I_c[0, 0]:.17g}" ixy="{I_c[0, 1]:.17g}" ixz="{I_c[0, 2]:.17g}" '
                f'iyy="{I_c[1, 1]:.17g}" iyz="{I_c[1, 2]:.17g}" izz="{I_c[2, 2]:.17g}"/>',
                "    </inertial>",
            ]
        out.append("  </link>")
        lower = lo[i] if np.isfinite(lo[i]) else -UNLIMITED_RAD
        upper = hi[i] if np.isfinite(hi[i]) else UNLIMITED_RAD
        out += [
            f'  <joint name="{joints[i]}" type="{robot.joint_types[i]}">',
            f'    <parent link="{links[i]}"/>',
            f'    <child link="{links[i + 1]}"/>',
            _origin(T[i], "    "),
            f'    <axis xyz="{_fmt(axis[i])}"/>',
            f'    <limit lower="{lower:.17g}" upper="{upper:.17g}" effort="{effort[i]:.17g}" '
            f'velocity="{velocity[i]:.17g}"/>',
        ]
        dyn = {k: getattr(robot, k) for k in ("damping", "friction") if getattr(robot, k) is not None}
        if dyn:
            out.append("    <dynamics " + " ".join(f'{k}="{float(np.asarray(v)[i]):.17g}"' for k, v in dyn.items()) + "/>")
        out.append("  </joint>")
    Tt = np.asarray(robot.T_tool, float)
    if not (robot.tool_name == links[-1] and np.abs(Tt - np.eye(4)).max() == 0):
        tool = robot.tool_name if robot.tool_name not in links else f"{robot.tool_name}_tool"
        out += [
            f'  <link name="{tool}"/>',
            f'  <joint name="{tool}_joint" type="fixed">',
            f'    <parent link="{links[-1]}"/>',
            f'    <child link="{tool}"/>',
            _origin(Tt, "    "),
            "  </joint>",
        ]
    out.append("</robot>")
    return "\n".join(out) + "\n"
