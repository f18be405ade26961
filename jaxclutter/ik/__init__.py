"""Inverse kinematics: closed-loop IK with null-space objectives (thesis Eq. 2.26-2.27)."""

from jaxclutter.ik.batched import clik_rollout_batch
from jaxclutter.ik.clik import CLIKConfig, Rollout, StepInfo, clik_rollout, clik_step

__all__ = ["CLIKConfig", "Rollout", "StepInfo", "clik_rollout", "clik_rollout_batch", "clik_step"]
