"""Redundancy resolution: pseudo-inverse, null space and secondary objectives (Eq. 2.19-2.25)."""

from __future__ import annotations

import jax
import jax.numpy as jnp

from jaxclutter.kinematics.forward import jacobian
from jaxclutter.core.linalg import spd_logdet, spd_solve
from jaxclutter.robot import Array, Robot, check_q

TASK_ROWS = {"pose": slice(0, 6), "position": slice(0, 3), "position2d": slice(0, 2)}
"""Rows of the geometric Jacobian each task uses: full pose, 3-D position, planar (x, y)."""


def task_jacobian(robot: Robot, q: Array, task: str = "pose") -> Array:
    """Rows of the geometric Jacobian that a task constrains.

    Args:
      robot: the chain. q: (n,) [rad]. task: "pose" (6 rows), "position" (3) or "position2d" (2).

    Returns:
      J_task: (m, n).
    """
    return jacobian(robot, q)[_task_rows(task)]


def _task_rows(task: str) -> slice:
    """Rows of a task, or a ValueError naming the argument for an unknown task."""
    if task not in TASK_ROWS:
        raise ValueError(f"task must be one of {sorted(TASK_ROWS)}, got {task!r}")
    return TASK_ROWS[task]


def damped_pinv(J: Array, damping: float | Array = 0.0) -> Array:
    """Damped right pseudo-inverse ``J^T (J J^T + lambda^2 I)^{-1}``, Eq. (2.19).

    With ``damping = 0`` this is the Moore-Penrose right inverse of a full-row-rank J.

    Args:
      J: (m, n) with m <= n. damping: () lambda [same units as J].

    Returns:
      J_pinv: (n, m).
    """
    J = jnp.asarray(J)
    if J.ndim != 2 or J.shape[0] > J.shape[1]:
        raise ValueError(f"J must be (m, n) with m <= n, got {J.shape}")
    m = J.shape[0]
    A = J @ J.T + (damping**2) * jnp.eye(m, dtype=J.dtype)
    return spd_solve(A, J).T


def null_space_projector(J: Array, damping: float | Array = 0.0) -> Array:
    """Null-space projector ``N = I - J_pinv J`` (Eq. 2.22).

    Args:
      J: (m, n). damping: () lambda of the pseudo-inverse (0 gives an exact projector).

    Returns:
      N: (n, n).
    """
    J = jnp.asarray(J)
    J_pinv = damped_pinv(J, damping)  # checks the shape of J
    return jnp.eye(J.shape[1], dtype=J.dtype) - J_pinv @ J


def manipulability_of_jacobian(J: Array) -> Array:
    """Yoshikawa manipulability ``sqrt(det(J J^T))`` of a Jacobian, Eq. (2.24). Returns ()."""
    A = J @ J.T
    return jnp.exp(0.5 * spd_logdet(A))


def manipulability(robot: Robot, q: Array, task: str = "pose") -> Array:
    """Manipulability w_m(q), Eq. (2.24), of the task Jacobian.

    Args:
      robot: the chain. q: (n,) [rad]. task: which Jacobian rows (see :data:`TASK_ROWS`).

    Returns:
      w_m: () >= 0.
    """
    J = task_jacobian(robot, q, task)
    return jnp.sqrt(jnp.maximum(jnp.linalg.det(J @ J.T), 0.0))


def manipulability_grad(robot: Robot, q: Array, task: str = "pose") -> Array:
    """Gradient of w_m with respect to q (autodiff), the ``q_a`` direction of Eq. (2.23).

    Uses ``w = exp(0.5 logdet(J J^T))`` through an unrolled Cholesky, which is smooth away from
    singularities and cheap under vmap.

    Returns:
      dw_m/dq: (n,).
    """
    rows = _task_rows(task)
    q = check_q(robot, q)

    def w(qq):
        return manipulability_of_jacobian(jacobian(robot, qq)[rows])

    return jax.grad(w)(q)


def joint_limit_distance(robot: Robot, q: Array) -> Array:
    """Joint-limit functional w_jl(q), Eq. (2.25).

    ``w = -1/(2n) sum_i ((q_i - qbar_i) / (q_iM - q_im))^2`` with qbar the mid-range. Joints with
    an infinite limit contribute zero (they have no limit to stay away from). Maximal (0) at the
    middle of the range.

    Args:
      robot: the chain. q: (n,) [rad].

    Returns:
      w_jl: () <= 0.
    """
    q = check_q(robot, q)
    lo, hi = robot.lower.astype(q.dtype), robot.upper.astype(q.dtype)
    finite = jnp.isfinite(lo) & jnp.isfinite(hi)
    lo_f = jnp.where(finite, lo, -1.0)
    hi_f = jnp.where(finite, hi, 1.0)
    mid = 0.5 * (lo_f + hi_f)
    rng = jnp.maximum(hi_f - lo_f, jnp.finfo(q.dtype).tiny)
    r = jnp.where(finite, (q - mid) / rng, 0.0)
    return -jnp.sum(r * r) / (2 * robot.n)


def joint_limit_grad(robot: Robot, q: Array) -> Array:
    """Gradient of :func:`joint_limit_distance`, (n,) [1/rad]."""
    q = check_q(robot, q)
    return jax.grad(lambda qq: joint_limit_distance(robot, qq))(q)
