"""Kinematics of serial DH chains (thesis ch. 2.1.1): FK, Jacobians, orientation, redundancy.

* :mod:`~jaxclutter.kinematics.forward`: ``fk``, ``link_poses``, ``jacobian``, ``position_and_jacobian``
  (pure, single instance); :mod:`~jaxclutter.kinematics.batched`: ``position_and_jacobian_batch``;
* :mod:`~jaxclutter.kinematics.orientation`: quaternions and Euler angles;
  :mod:`~jaxclutter.kinematics.redundancy`: damped pseudo-inverse, null space, manipulability, joint limits;
* :mod:`~jaxclutter.kinematics.numpy_fk`: the same chain in NumPy for host-side code (``dh_frames``,
  ``dh_position_and_jacobian``);
* :mod:`~jaxclutter.kinematics.files`: robots by name and batches in files (``jaxclutter kinematics fk|ik``);
* :mod:`~jaxclutter.kinematics.benchmark`: the FK + Jacobian and CLIK benchmark (``BenchConfig``,
  ``jaxclutter kinematics bench``). The kinematics chapter itself is :mod:`jaxclutter.ik.experiment`.
"""

from jaxclutter.kinematics import benchmark, files, numpy_fk
from jaxclutter.kinematics.benchmark import BenchConfig
from jaxclutter.kinematics.batched import position_and_jacobian_batch
from jaxclutter.kinematics.files import load_robot, read_batch, write_batch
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
    "numpy_fk", "files", "benchmark", "BenchConfig", "load_robot", "read_batch", "write_batch",
]
