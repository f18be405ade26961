"""Kinematics of serial DH chains (thesis ch. 2.1.1): FK, Jacobians, orientation, redundancy."""

from jaxclutter.kinematics.batched import position_and_jacobian_batch
from jaxclutter.kinematics.forward import fk, fk_and_jacobian, jacobian, link_poses, position_and_jacobian
from jaxclutter.kinematics.orientation import (
    euler_zyx_to_rotation,
    quat_angle,
    quat_canonical,
    quat_conjugate,
    quat_error,
    quat_multiply,
    quat_to_rotation,
    rotation_to_euler_zyx,
    rotation_to_quat,
)
from jaxclutter.kinematics.redundancy import (
    TASK_ROWS,
    damped_pinv,
    joint_limit_distance,
    joint_limit_grad,
    manipulability,
    manipulability_grad,
    manipulability_of_jacobian,
    null_space_projector,
    task_jacobian,
)

__all__ = [
    "fk", "fk_and_jacobian", "jacobian", "link_poses", "position_and_jacobian", "position_and_jacobian_batch",
    "euler_zyx_to_rotation", "quat_angle", "quat_canonical", "quat_conjugate", "quat_error",
    "quat_multiply", "quat_to_rotation", "rotation_to_euler_zyx", "rotation_to_quat",
    "TASK_ROWS", "damped_pinv", "joint_limit_distance", "joint_limit_grad", "manipulability",
    "manipulability_grad", "manipulability_of_jacobian", "null_space_projector", "task_jacobian",
]
