"""Direct kinematics and the geometric Jacobian (thesis Eq. 2.8-2.12) of any serial chain."""

from __future__ import annotations

import jax.numpy as jnp

from jaxclutter.core.chain import chain_form, frame_to_matrix, jacobian_from_axes, joint_axes, link_frames, step_frames
from jaxclutter.robot import Array, Robot, check_q


def fk(robot: Robot, q: Array) -> Array:
    """World-to-tool pose, Eq. (2.8).

    Args:
      robot: the chain.
      q: (n,) joint positions [rad or m].

    Returns:
      T_world_tool: (4, 4) pose of the tool frame (DH frame n for a DH table) in the world frame.
    """
    q = check_q(robot, q)
    return frame_to_matrix(joint_axes(robot, q)[0])


def link_poses(robot: Robot, q: Array) -> Array:
    """Poses of the base frame and of every link frame (the frames of the inertial parameters).

    Args:
      robot: the chain. q: (n,) [rad or m].

    Returns:
      T_world_i: (n + 1, 4, 4): the base frame, then link frames 1..n in the world frame (for a DH
      table: DH frames 0..n, frame n being the end effector; for a URDF: the base link and the child
      link of every joint).
    """
    q = check_q(robot, q)
    form = chain_form(robot)
    R, p = link_frames(form, *step_frames(robot, q, form))
    top = jnp.concatenate([R, p[:, :, None]], axis=2)
    bottom = jnp.broadcast_to(jnp.array([0, 0, 0, 1], q.dtype), (robot.n, 1, 4))
    return jnp.concatenate([robot.T_base.astype(q.dtype)[None], jnp.concatenate([top, bottom], axis=1)])


def jacobian(robot: Robot, q: Array) -> Array:
    """Geometric Jacobian, analytic, Eq. (2.9)-(2.11).

    Args:
      robot: the chain. q: (n,) [rad or m].

    Returns:
      J: (6, n), rows [linear; angular], world frame, reference point = origin of the tool frame.
    """
    return fk_and_jacobian(robot, q)[1]


def fk_and_jacobian(robot: Robot, q: Array) -> tuple[Array, Array]:
    """Tool pose and Jacobian in one pass (shares the chain recursion).

    Args:
      robot: the chain. q: (n,) [rad or m].

    Returns:
      (T_world_tool (4, 4), J (6, n)).
    """
    q = check_q(robot, q)
    end, z, p = joint_axes(robot, q)
    return frame_to_matrix(end), jacobian_from_axes(z, p, end.p, tuple(robot.revolute))


def position_and_jacobian(robot: Robot, q: Array) -> tuple[Array, Array, Array]:
    """Tool position, rotation and Jacobian without forming 4x4 matrices.

    Args:
      robot: the chain. q: (n,) [rad or m].

    Returns:
      (p (3,) [m], R_world_tool (3, 3), J (6, n)).
    """
    q = check_q(robot, q)
    end, z, p = joint_axes(robot, q)
    return end.p, jnp.stack([end.x, end.y, end.z], axis=1), jacobian_from_axes(z, p, end.p, tuple(robot.revolute))
