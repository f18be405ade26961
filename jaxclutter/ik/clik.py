"""Closed-loop inverse kinematics, Eq. (2.26), with a null-space objective, Eq. (2.27).

One step solves ``qd = J_pinv (K e) + N qd_a`` with the damped pseudo-inverse
``J_pinv = J^T (J J^T + lambda^2 I)^{-1}`` and ``qd_a = k0 dw/dq`` (Eq. 2.23), then integrates
``q <- q + qd dt`` (Eq. 2.15). The null-space term is folded into a single SPD solve::

    qd = qd_a + J^T (J J^T + lambda^2 I)^{-1} (K e - J qd_a)

which equals Eq. (2.27) with ``N = I - J_pinv J`` for any lambda. The goal is fixed (regulation),
so the feed-forward velocities of Eq. (2.26) are zero.

Tasks: "position2d" (planar arm, goal (2,) = (x, y) [m]), "position" (goal (3,) [m]) and "pose"
(goal (7,) = [p (3,) m; quaternion (4,) (w, x, y, z)], orientation error of Eq. 2.26).
"""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax

from jaxclutter.core.chain import Frame, chain_form, jacobian_derivative, jacobian_from_axes, joint_axes
from jaxclutter.core.linalg import cholesky_solve, cholesky_unrolled, spd_solve
from jaxclutter.kinematics.orientation import quat_multiply, quat_conjugate, rotation_to_quat
from jaxclutter.kinematics.redundancy import TASK_ROWS, joint_limit_grad
from jaxclutter.robot import Array, Robot, check_q

SECONDARY = ("none", "manipulability", "joint_limits")
GOAL_SIZE = {"position2d": 2, "position": 3, "pose": 7}


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class CLIKConfig:
    """CLIK settings.

    Attributes:
      dt: integration step of Eq. (2.15) [s]. Default 0.01.
      gain: position gain K_p (K = diag(K_p I, K_o I)) [1/s]. Default 10: the error shrinks by
        (1 - gain dt) = 0.9 per step when far from singularities.
      gain_ori: orientation gain K_o [1/s]. Default 10.
      damping: lambda of the damped pseudo-inverse [m]. Default 1e-2: negligible away from
        singularities, bounds the joint speed near them.
      k0: gain of the secondary objective, Eq. (2.23). Default 1.
      tol_pos: position tolerance for "reached" [m]. Default 1e-3.
      tol_ori: orientation tolerance for "reached" [rad]. Default 1e-3.
      max_joint_step: largest |dq| per step [rad]; the step is scaled down uniformly (direction
        kept) when exceeded. Default 0.2, i.e. 20 rad/s at dt = 0.01.
      horizon: number of steps of a rollout (static). Default 300.
      secondary: "none" (Eq. 2.26), "manipulability" (Eq. 2.24) or "joint_limits" (Eq. 2.25) (static).
      task: "position2d", "position" or "pose" (static).
    """

    dt: float = 0.01
    gain: float = 10.0
    gain_ori: float = 10.0
    damping: float = 1e-2
    k0: float = 1.0
    tol_pos: float = 1e-3
    tol_ori: float = 1e-3
    max_joint_step: float = 0.2
    horizon: int = dataclasses.field(default=300, metadata=dict(static=True))
    secondary: str = dataclasses.field(default="none", metadata=dict(static=True))
    task: str = dataclasses.field(default="pose", metadata=dict(static=True))

    def __post_init__(self):
        if self.secondary not in SECONDARY:
            raise ValueError(f"CLIKConfig.secondary must be one of {SECONDARY}, got {self.secondary!r}")
        if self.task not in GOAL_SIZE:
            raise ValueError(f"CLIKConfig.task must be one of {sorted(GOAL_SIZE)}, got {self.task!r}")
        if not isinstance(self.horizon, int) or self.horizon < 1:
            raise ValueError(f"CLIKConfig.horizon must be a positive int, got {self.horizon!r}")
        for name in ("dt", "gain", "gain_ori", "max_joint_step"):
            v = getattr(self, name)
            if isinstance(v, (int, float)) and not v > 0:
                raise ValueError(f"CLIKConfig.{name} must be > 0, got {v!r}")
        for name in ("damping", "k0", "tol_pos", "tol_ori"):
            v = getattr(self, name)
            if isinstance(v, (int, float)) and not v >= 0:
                raise ValueError(f"CLIKConfig.{name} must be >= 0, got {v!r}")


class StepInfo(NamedTuple):
    """Diagnostics of the configuration a step started from.

    Attributes:
      pos_err: () norm of the position error [m].
      ori_err: () orientation error angle [rad] (0 for position tasks).
      w_m: () manipulability of the task Jacobian, Eq. (2.24).
    """

    pos_err: Array
    ori_err: Array
    w_m: Array


class Rollout(NamedTuple):
    """Result of :func:`clik_rollout`.

    Attributes:
      q: (T + 1, n) joint trajectory, q[0] = q0 [rad].
      pos_err: (T + 1,) position-error norm along the trajectory [m].
      ori_err: (T + 1,) orientation-error angle [rad] (zeros for position tasks).
      w_m: (T + 1,) manipulability of the task Jacobian.
      reached: () bool, final errors within tol_pos and tol_ori.
    """

    q: Array
    pos_err: Array
    ori_err: Array
    w_m: Array
    reached: Array


def check_goal(goal: Array, cfg: CLIKConfig, dtype, batch: int | None = None) -> Array:
    """Checks the goal shape for the configured task and normalises pose goals' quaternions.

    Args:
      goal: (m,) one goal, or (batch, m) when ``batch`` is given.
      cfg: settings (``cfg.task`` fixes m). dtype: dtype of the result.
      batch: number of goals of a batch, or None for a single goal.

    Raises:
      ValueError: wrong shape, NaN/inf, or (pose task) a zero quaternion, when concrete.
    """
    goal = jnp.asarray(goal)
    m = GOAL_SIZE[cfg.task]
    shape = (m,) if batch is None else (batch, m)
    if goal.shape != shape:
        raise ValueError(f"goal must have shape {shape} for task {cfg.task!r}, got {goal.shape}")
    if not isinstance(goal, jax.core.Tracer):
        # NumPy, not jnp: a concrete goal closed over inside jit must not become a traced bool.
        rows = np.asarray(goal).reshape(-1, m)
        bad = ~np.isfinite(rows).all(axis=1)
        if bad.any():
            raise ValueError(f"goal contains NaN or inf: {goal}" if batch is None else
                             f"goal contains NaN or inf in {int(bad.sum())} of {batch} rows, first at row {int(np.argmax(bad))}")
        if cfg.task == "pose" and not (np.linalg.norm(rows[:, 3:], axis=1) > 0).all():
            raise ValueError("goal quaternions (entries 3:7) must be nonzero")
    goal = goal.astype(dtype)
    if cfg.task == "pose":
        quat = goal[..., 3:] / jnp.linalg.norm(goal[..., 3:], axis=-1, keepdims=True)
        goal = jnp.concatenate([goal[..., :3], quat], axis=-1)
    return goal


def task_error(e: Frame, goal: Array, cfg: CLIKConfig) -> tuple[Array, Array, Array]:
    """(gain-weighted error (m,), position-error norm, orientation angle) at the tool frame ``e``
    (anything with columns ``x``, ``y``, ``z`` and origin ``p``, (3,) each)."""
    if cfg.task == "position2d":
        ep = goal - e.p[:2]
        return cfg.gain * ep, jnp.linalg.norm(ep), jnp.zeros((), ep.dtype)
    if cfg.task == "position":
        ep = goal - e.p
        return cfg.gain * ep, jnp.linalg.norm(ep), jnp.zeros((), ep.dtype)
    ep = goal[:3] - e.p
    quat = rotation_to_quat(jnp.stack([e.x, e.y, e.z], axis=1))
    qe = quat_multiply(goal[3:], quat_conjugate(quat))
    eo = jnp.where(qe[0] < 0, -qe[1:], qe[1:])
    angle = 2 * jnp.arctan2(jnp.linalg.norm(eo), jnp.abs(qe[0]))
    return jnp.concatenate([cfg.gain * ep, cfg.gain_ori * eo]), jnp.linalg.norm(ep), angle


class _Kinematics(NamedTuple):
    """What a step needs at q: end frame, task Jacobian (m, n), manipulability and its gradient."""

    end: Frame
    J: Array
    w_m: Array
    dw_m: Array | None


def _kinematics(robot: Robot, q: Array, cfg: CLIKConfig, with_grad: bool) -> _Kinematics:
    """One pass of the chain recursion, then w_m = sqrt(det(J J^T)), Eq. (2.24), and (optionally) its
    analytic gradient ``dw_m/dq_j = w_m <(J J^T)^{-1} J, dJ/dq_j>`` from the kinematic Hessian."""
    form = chain_form(robot)
    end, z, p = joint_axes(robot, q, form=form)
    J_full = jacobian_from_axes(z, p, end.p, form.revolute)
    J = J_full[TASK_ROWS[cfg.task]]
    JJt = J @ J.T
    # J J^T is only semi-definite at singularities; rounding can then make a pivot negative
    # (NaN in about 2 % of float32 Jaco2 pose rollouts with the manipulability objective).
    L = cholesky_unrolled(JJt, min_pivot=jnp.finfo(q.dtype).eps * jnp.trace(JJt))
    w_m = jnp.exp(sum(jnp.log(L[i][i]) for i in range(len(L))))
    dw_m = None
    if with_grad:
        H = jacobian_derivative(z, J_full[:3], form.revolute)[TASK_ROWS[cfg.task]]  # (m, n, n)
        M = cholesky_solve(L, J)  # (J J^T)^{-1} J, (m, n)
        dw_m = w_m * jnp.einsum("ri,rij->j", M, H)
    return _Kinematics(end, J, w_m, dw_m)


def _secondary_velocity(robot: Robot, q: Array, kin: _Kinematics, cfg: CLIKConfig) -> Array:
    """qd_a = k0 dw/dq, Eq. (2.23), for the configured objective."""
    if cfg.secondary == "none":
        return jnp.zeros_like(q)
    if cfg.secondary == "joint_limits":
        return cfg.k0 * joint_limit_grad(robot, q)
    return cfg.k0 * kin.dw_m


def clik_step(robot: Robot, q: Array, goal: Array, cfg: CLIKConfig) -> tuple[Array, StepInfo]:
    """One CLIK step, Eq. (2.27) (Eq. 2.26 when ``cfg.secondary == "none"``).

    Args:
      robot: the chain.
      q: (n,) current joints [rad or m].
      goal: (m,) task goal, see module docstring.
      cfg: settings.

    Returns:
      (q_next (n,), StepInfo of q).
    """
    q = check_q(robot, q)
    goal = check_goal(goal, cfg, q.dtype)
    return _step(robot, q, goal, cfg)


def _step(robot: Robot, q: Array, goal: Array, cfg: CLIKConfig) -> tuple[Array, StepInfo]:
    kin = _kinematics(robot, q, cfg, with_grad=cfg.secondary == "manipulability")
    J = kin.J
    Ke, pos_err, ori_err = task_error(kin.end, goal, cfg)
    qd_a = _secondary_velocity(robot, q, kin, cfg)
    m = J.shape[0]
    A = J @ J.T + (cfg.damping**2) * jnp.eye(m, dtype=q.dtype)
    qd = qd_a + J.T @ spd_solve(A, Ke - J @ qd_a)
    dq = qd * cfg.dt
    peak = jnp.max(jnp.abs(dq))
    dq = dq * jnp.minimum(1.0, cfg.max_joint_step / jnp.maximum(peak, jnp.finfo(q.dtype).tiny))
    return q + dq, StepInfo(pos_err, ori_err, kin.w_m)


def _evaluate(robot: Robot, q: Array, goal: Array, cfg: CLIKConfig) -> StepInfo:
    kin = _kinematics(robot, q, cfg, with_grad=False)
    _, pos_err, ori_err = task_error(kin.end, goal, cfg)
    return StepInfo(pos_err, ori_err, kin.w_m)


def clik_rollout(robot: Robot, q0: Array, goal: Array, cfg: CLIKConfig | None = None) -> Rollout:
    """Runs ``cfg.horizon`` CLIK steps from q0 towards a fixed goal with ``lax.scan``.

    Args:
      robot: the chain.
      q0: (n,) start [rad].
      goal: (m,) task goal (module docstring).
      cfg: settings; defaults to ``CLIKConfig()``.

    Returns:
      Rollout with the joint trajectory, the errors and the manipulability along it, and whether
      the goal was reached within tolerance at the end.
    """
    cfg = CLIKConfig() if cfg is None else cfg
    q0 = check_q(robot, q0, "q0")
    goal = check_goal(goal, cfg, q0.dtype)

    def body(q, _):
        q_next, info = _step(robot, q, goal, cfg)
        return q_next, (q, info)

    qT, (qs, infos) = lax.scan(body, q0, None, length=cfg.horizon)
    last = _evaluate(robot, qT, goal, cfg)
    cat = lambda xs, x: jnp.concatenate([xs, x[None]])  # noqa: E731
    reached = (last.pos_err <= cfg.tol_pos) & (last.ori_err <= cfg.tol_ori)
    return Rollout(
        q=cat(qs, qT),
        pos_err=cat(infos.pos_err, last.pos_err),
        ori_err=cat(infos.ori_err, last.ori_err),
        w_m=cat(infos.w_m, last.w_m),
        reached=reached,
    )
