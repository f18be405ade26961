"""Direct kinematics and the geometric Jacobian (thesis Eq. 2.8-2.12)."""

from __future__ import annotations

import jax.numpy as jnp

from jaxclutter.core.chain import chain_frames, frame_to_matrix, jacobian_from_axes, joint_axes
from jaxclutter.robot import Array, Robot, check_q


def fk(robot: Robot, q: Array) -> Array:
    """Base-to-end-effector pose, Eq. (2.8).

    Args:
      robot: the chain.
      q: (n,) joint angles [rad].

    Returns:
      T_0_n: (4, 4) pose of the end effector (DH frame n) in the base frame.
    """
    q = check_q(robot, q)
    return frame_to_matrix(joint_axes(robot, q)[0])


def link_poses(robot: Robot, q: Array) -> Array:
    """Poses of all DH frames.

    Args:
      robot: the chain. q: (n,) [rad].

    Returns:
      T_0_i: (n + 1, 4, 4), frame 0 (identity) to frame n, in the base frame.
    """
    q = check_q(robot, q)
    return jnp.stack([frame_to_matrix(f) for f in chain_frames(robot, q)])


def jacobian(robot: Robot, q: Array) -> Array:
    """Geometric Jacobian, analytic, Eq. (2.9)-(2.11).

    Args:
      robot: the chain. q: (n,) [rad].

    Returns:
      J: (6, n), rows [linear; angular], base frame, end-effector point = origin of frame n.
    """
    q = check_q(robot, q)
    end, z, p = joint_axes(robot, q)
    return jacobian_from_axes(z, p, end.p)


def fk_and_jacobian(robot: Robot, q: Array) -> tuple[Array, Array]:
    """End-effector pose and Jacobian in one pass (shares the chain recursion).

    Args:
      robot: the chain. q: (n,) [rad].

    Returns:
      (T_0_n (4, 4), J (6, n)).
    """
    q = check_q(robot, q)
    end, z, p = joint_axes(robot, q)
    return frame_to_matrix(end), jacobian_from_axes(z, p, end.p)


def position_and_jacobian(robot: Robot, q: Array) -> tuple[Array, Array, Array]:
    """End-effector position, rotation and Jacobian without forming 4x4 matrices.

    Args:
      robot: the chain. q: (n,) [rad].

    Returns:
      (p (3,) [m], R_0_n (3, 3), J (6, n)).
    """
    q = check_q(robot, q)
    end, z, p = joint_axes(robot, q)
    return end.p, jnp.stack([end.x, end.y, end.z], axis=1), jacobian_from_axes(z, p, end.p)
