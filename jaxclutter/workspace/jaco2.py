"""Chapter 5 on the 7-DoF Jaco2 (thesis conclusion: "extension to full dimensional robotic structures").

The same three algorithms F1/F2/F3 as on the planar arm (:mod:`jaxclutter.workspace.labels`), on
:func:`jaxclutter.robots.jaco2` with the 3-D position task (goal (3,) [m], the 3 x 7 position rows of
the geometric Jacobian), the Jaco2's joint limits (joints 2, 4, 6; the continuous joints 1, 3, 5, 7
are never violated and get no joint-limit gradient) and the threshold :data:`W_MIN` on the
manipulability of the 3 x 7 position Jacobian. ``label_pairs(q0, goal, jaco2_label_config(),
robot=robots.jaco2())`` labels a batch with the lane-wise CLIK scan of :mod:`jaxclutter.ik.batched`.

Host-side helpers here: sampling (:func:`sample_jaco2_pairs`), the goal box, the planar slices of the
workspace drawn as maps (:data:`SLICES`, :func:`slice_goals`) and the Table 5.2 analogue as volume
fractions (:func:`volume_fractions`).
"""

from __future__ import annotations

import dataclasses
from typing import Callable

import numpy as np

from jaxclutter import robots
from jaxclutter.robot import Robot
from jaxclutter.workspace.labels import LabelConfig, label_pairs
from jaxclutter.workspace.maps import areas

W_MIN = 0.01
"""Manipulability threshold of the 3 x 7 position Jacobian [m^3].

How it was chosen: the thesis's 0.1 on planar3 is 3.8 % of the largest position manipulability of
that arm (2.63, over 200,000 uniform in-limit configurations; 0.05 % of them fall below 0.1). The
same fraction of the Jaco2's largest (0.255 over 200,000 uniform configurations, continuous joints
in [-pi, pi]) is 0.0097, rounded to 0.01; 0.16 % of uniform Jaco2 configurations fall below it
(1 % quantile 0.021, median 0.114), so, as on planar3, it excludes only the near-singular arm.
"""

K0_MANIPULABILITY = 30.0
"""k0 of F2 on the Jaco2: |dw_m/dq| is of order 0.1 (w_m ~ 0.1 m^3), so the ascent runs at about
3 rad/s, the rate of planar3's k0 = 3 (its |dw_m/dq| is of order 1)."""
K0_JOINT_LIMITS = 450.0
"""k0 of F3 on the Jaco2: the gradient of Eq. (2.25) is ``-(q - qbar) / (7 (q_M - q_m)^2)``, 1/113 to
1/192 of the offset for the three limited joints, so k0 = 450 centres them at 2.3-4 rad/s per rad,
the rate of planar3's k0 = 150."""

SHOULDER = np.array([0.0, 0.0, 0.2755])
"""Shoulder (joint 2 axis) position [m]: d_1 of Table 2.1 above the base."""
REACH = 1.0
"""Goal box half-width [m]: the largest shoulder-to-end-effector distance over 200,000 uniform
configurations is 0.985 m, so the box SHOULDER +- REACH holds the whole workspace, as [-3, 3]^2 does
for planar3 (which it also overfills: goals outside the reach are class c1)."""

Q0_MAPS = {
    "q0_pos": (0.0, np.pi / 4, 0.0, 2 * np.pi / 3, 0.0, np.pi / 3, 0.0),
    "q0_neg": (0.0, np.pi / 4, 0.0, 2 * np.pi / 3, 0.0, -np.pi / 3, 0.0),
}
"""Fixed starts of the Jaco2 maps [rad], the thesis's device (Fig. 5.3 / 5.6) of flipping the sign of
a late joint: end effector at (-0.66, -0.01, 0.23) m and (-0.78, -0.01, 0.67) m, w_m 0.233 and 0.127."""

SLICES = {
    "xz_y0": (0, 2, 1, 0.0),
    "xy_shoulder": (0, 1, 2, float(SHOULDER[2])),
}
"""Planar slices of the goal box drawn as maps: name -> (first axis, second axis, fixed axis, value [m]).

``xz_y0``: the vertical plane y = 0 through the base axis, which holds both start end-effector
positions (y = -0.01 m); ``xy_shoulder``: the horizontal plane at shoulder height z = 0.2755 m."""


def jaco2_label_config(**overrides) -> LabelConfig:
    """Labelling settings of the Jaco2: :data:`W_MIN`, :data:`K0_MANIPULABILITY`, :data:`K0_JOINT_LIMITS`,
    and the planar arm's horizon, gain, damping, step cap and tolerance (``overrides`` replace any)."""
    cfg = LabelConfig(w_min=W_MIN, k0_manipulability=K0_MANIPULABILITY, k0_joint_limits=K0_JOINT_LIMITS)
    return dataclasses.replace(cfg, **overrides)


def sampling_box(robot: Robot) -> tuple[np.ndarray, np.ndarray]:
    """(lower, upper) (n,) of the uniform q0 distribution [rad]: the joint limits, [-pi, pi] where continuous."""
    lo, hi = np.asarray(robot.lower, np.float64), np.asarray(robot.upper, np.float64)
    return np.where(np.isfinite(lo), lo, -np.pi), np.where(np.isfinite(hi), hi, np.pi)


def sample_jaco2_pairs(rng: np.random.Generator, n: int,
                       robot: Robot | None = None) -> tuple[np.ndarray, np.ndarray]:
    """n uniform start/goal pairs of the Jaco2: q0 (n, 7) uniform in :func:`sampling_box` [rad], goal (n, 3) uniform in SHOULDER +- REACH [m]."""
    robot = robots.jaco2() if robot is None else robot
    lo, hi = sampling_box(robot)
    q0 = rng.uniform(lo, hi, (n, robot.n)).astype(np.float32)
    goal = rng.uniform(SHOULDER - REACH, SHOULDER + REACH, (n, 3)).astype(np.float32)
    return q0, goal


def slice_goals(n: int, name: str) -> np.ndarray:
    """(n * n, 3) goals on an n x n grid of cell centres of slice ``name`` (:data:`SLICES`) [m].

    Row i of the reshaped (n, n) map is the i-th value of the second axis (increasing), column j the
    j-th of the first.
    """
    if name not in SLICES:
        raise ValueError(f"slice must be one of {sorted(SLICES)}, got {name!r}")
    if not (isinstance(n, (int, np.integer)) and n >= 1):
        raise ValueError(f"grid size n must be a positive int, got {n!r}")
    a, b, c, v = SLICES[name]
    h = 2 * REACH / n
    t = (np.arange(n) + 0.5) * h - REACH
    A, B = np.meshgrid(SHOULDER[a] + t, SHOULDER[b] + t)
    g = np.empty((n * n, 3))
    g[:, a], g[:, b], g[:, c] = A.ravel(), B.ravel(), v
    return g.astype(np.float32)


def label_slice(q0, n: int, name: str, config: LabelConfig | None = None, robot: Robot | None = None,
                chunk: int | None = None) -> np.ndarray:
    """(n, n) Table 5.1 classes of slice ``name`` for the fixed start q0 (7,) [rad], by rollouts."""
    robot = robots.jaco2() if robot is None else robot
    config = jaco2_label_config() if config is None else config
    q0 = np.asarray(q0, np.float32)
    if q0.shape != (robot.n,):
        raise ValueError(f"q0 must have shape ({robot.n},) [rad] for robot '{robot.name}', got {q0.shape}")
    goals = slice_goals(n, name)
    return label_pairs(np.broadcast_to(q0, (len(goals), robot.n)), goals, config, robot=robot,
                       chunk=chunk).reshape(n, n)


def volume_fractions(q0, n_goals: int, seed: int = 0, config: LabelConfig | None = None,
                     robot: Robot | None = None, chunk: int | None = None,
                     label: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None) -> dict[str, float]:
    """Table 5.2 analogue for one start: the volume of each region normalised by the union's.

    Monte Carlo over ``n_goals`` goals drawn uniformly in the goal box (seeded), so each fraction has
    a standard error of at most ``0.5 / sqrt(n_union)``; ``union_m3`` is the union's volume [m^3].

    Args:
      q0: (7,) start [rad]. n_goals: goals drawn. seed: their seed. config, robot: labelling settings.
      label: optional ``(q0 (B, 7), goal (B, 3)) -> classes`` replacing the rollouts (e.g. a network).

    Returns:
      :func:`jaxclutter.workspace.maps.areas` of the sampled classes, plus n_goals and union_m3.
    """
    robot = robots.jaco2() if robot is None else robot
    config = jaco2_label_config() if config is None else config
    q0 = np.asarray(q0, np.float32)
    if q0.shape != (robot.n,):
        raise ValueError(f"q0 must have shape ({robot.n},) [rad] for robot '{robot.name}', got {q0.shape}")
    rng = np.random.default_rng([seed, 7])
    goals = rng.uniform(SHOULDER - REACH, SHOULDER + REACH, (n_goals, 3)).astype(np.float32)
    Q = np.broadcast_to(q0, (n_goals, robot.n))
    c = (label(Q, goals) if label is not None
         else label_pairs(Q, goals, config, robot=robot, chunk=chunk))
    out = areas(c, cell_area=(2 * REACH) ** 3 / n_goals)
    out["union_m3"] = out.pop("union_m2")
    out["n_goals"] = int(n_goals)
    return out
