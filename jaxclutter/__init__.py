"""jaxclutter: batched JAX robotics for manipulation in clutter.

Pure, unjitted, single-instance functions; batch with ``jax.vmap`` and compile with ``jax.jit`` at
the call site. For large batches on a GPU, ``position_and_jacobian_batch`` and ``clik_rollout_batch``
run hand-written Pallas kernels where they were measured faster (and ``vmap`` elsewhere). See :mod:`jaxclutter.robot` for the project-wide conventions.

The chapter subpackages ``jc.dynamics``, ``jc.identification``, ``jc.planning``, ``jc.collision`` and
``jc.workspace`` and the training layer ``jc.learn`` are attributes of the package from the start but
are imported on first access (PEP 562), so that ``import jaxclutter`` stays light; ``jc.kinematics``
and ``jc.ik`` are imported with it.
"""

import importlib

from jaxclutter import ik, kinematics, robots
from jaxclutter.ik import CLIKConfig, Rollout, clik_rollout, clik_rollout_batch, clik_step
from jaxclutter.kinematics import (
    damped_pinv,
    fk,
    fk_and_jacobian,
    jacobian,
    joint_limit_distance,
    link_poses,
    manipulability,
    null_space_projector,
    position_and_jacobian,
    position_and_jacobian_batch,
    quat_error,
    quat_to_rotation,
    rotation_to_quat,
)
from jaxclutter.robot import Robot
from jaxclutter.urdf import to_urdf

__version__ = "0.1.0"

__all__ = [
    "Robot", "robots", "to_urdf", "fk", "fk_and_jacobian", "jacobian", "link_poses",
    "manipulability", "joint_limit_distance", "damped_pinv", "null_space_projector",
    "quat_error", "quat_to_rotation", "rotation_to_quat", "CLIKConfig", "Rollout",
    "clik_rollout", "clik_step", "position_and_jacobian", "position_and_jacobian_batch", "clik_rollout_batch",
    "kinematics", "ik", "dynamics", "identification", "planning", "collision", "workspace", "learn",
]

_LAZY_SUBPACKAGES = ("dynamics", "identification", "planning", "collision", "workspace", "learn")


def __getattr__(name):
    """Import the subpackages of ``_LAZY_SUBPACKAGES`` on first attribute access (PEP 562)."""
    if name in _LAZY_SUBPACKAGES:
        return importlib.import_module(f"jaxclutter.{name}")
    raise AttributeError(f"module 'jaxclutter' has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(__all__))
