"""Inverse kinematics: closed-loop IK with null-space objectives (thesis Eq. 2.26-2.27), and the kinematics chapter.

* :mod:`~jaxclutter.ik.clik`: ``clik_rollout`` / ``clik_step`` (pure, single instance), ``CLIKConfig``,
  the goal sizes of each task (``GOAL_SIZE``) and the secondary objectives (``SECONDARY``);
* :mod:`~jaxclutter.ik.batched`: ``clik_rollout_batch`` (Pallas kernel / lane-wise scan / vmap);
* :mod:`~jaxclutter.ik.solve`: IK to a tolerance, ``solve_ik`` (one problem) and ``make_ik_solver`` (a
  compacting batched solver, ``BatchSolveConfig``), ``newton_config``;
* :mod:`~jaxclutter.ik.experiment`: the kinematics chapter (``KinematicsConfig``, ``run``, ``reproduce``;
  ``jaxclutter kinematics run``, ``jaxclutter reproduce``).
"""

from jaxclutter.ik import experiment
from jaxclutter.ik.batched import clik_rollout_batch
from jaxclutter.ik.clik import GOAL_SIZE, SECONDARY, CLIKConfig, Rollout, StepInfo, check_goal, clik_rollout, clik_step
from jaxclutter.ik.experiment import KinematicsConfig
from jaxclutter.ik.solve import BatchSolveConfig, IKSolution, make_ik_solver, newton_config, solve_ik

__all__ = [
    "CLIKConfig", "Rollout", "StepInfo", "clik_rollout", "clik_rollout_batch", "clik_step", "check_goal",
    "GOAL_SIZE", "SECONDARY", "KinematicsConfig", "experiment", "solve_ik", "make_ik_solver", "BatchSolveConfig",
    "IKSolution", "newton_config",
]
