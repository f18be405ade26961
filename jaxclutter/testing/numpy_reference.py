"""Plain NumPy loop implementation of the three labelling rollouts (host-side, never traced).

An independent reference for :func:`jaxclutter.workspace.label_pairs` (tests) and its competitor
in ``experiments/bench_workspace.py``. It shares no code with the JAX path: the planar arm's
kinematics are written in closed form (``phi_i = q_1 + ... + q_i``), the manipulability gradient
is a central finite difference in float64 and the joint-limit gradient is analytic. The Jaco2
reference (:func:`label_pairs_dh_np`) takes its chain and Jacobian from the package's NumPy DH chain
(:mod:`jaxclutter.kinematics.numpy_fk`), with the same finite-difference and analytic gradients.
"""

from __future__ import annotations

import numpy as np

from jaxclutter.kinematics.numpy_fk import dh_position_and_jacobian as dh_position_and_jacobian_np
from jaxclutter.workspace.labels import LabelConfig

LINKS = np.array([1.0, 1.0, 1.0])
"""planar3 link lengths [m] (thesis 5.2)."""
LIMIT = np.deg2rad(120.0)
"""planar3 joint limits, +-120 deg [rad]."""
FD_STEP = 1e-6
"""Central-difference step for dw_m/dq [rad]: truncation ~1e-12, round-off ~1e-10 in float64."""


def planar_ee_and_jacobian(q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """End-effector position (2,) [m] and its (2, 3) Jacobian of the planar arm, closed form."""
    phi = np.cumsum(q)
    c, s = LINKS * np.cos(phi), LINKS * np.sin(phi)
    p = np.array([c.sum(), s.sum()])
    # column i: d p / d q_i = sum_{k >= i} l_k [-sin phi_k, cos phi_k]
    J = np.array([[-s[i:].sum() for i in range(3)], [c[i:].sum() for i in range(3)]])
    return p, J


def manipulability_np(q: np.ndarray) -> float:
    """w_m = sqrt(det(J J^T)) of the planar (x, y) Jacobian, Eq. (2.24)."""
    _, J = planar_ee_and_jacobian(q)
    return float(np.sqrt(max(np.linalg.det(J @ J.T), 0.0)))


def manipulability_grad_np(q: np.ndarray) -> np.ndarray:
    """dw_m/dq (3,) by central differences."""
    g = np.zeros(3)
    for i in range(3):
        e = np.zeros(3)
        e[i] = FD_STEP
        g[i] = (manipulability_np(q + e) - manipulability_np(q - e)) / (2 * FD_STEP)
    return g


def joint_limit_grad_np(q: np.ndarray) -> np.ndarray:
    """Gradient of Eq. (2.25) for symmetric +-120 deg limits: ``-(q - 0) / (n (2 LIMIT)^2)``."""
    return -q / (3 * (2 * LIMIT) ** 2)


def rollout_ok_np(q0: np.ndarray, goal: np.ndarray, secondary: str, cfg: LabelConfig) -> bool:
    """One rollout of F1/F2/F3 with the success rule of :func:`jaxclutter.workspace.label_pair`."""
    q = np.array(q0, dtype=np.float64)
    goal = np.asarray(goal, dtype=np.float64)
    ok = True
    err = np.inf
    for t in range(cfg.horizon + 1):
        p, J = planar_ee_and_jacobian(q)
        ep = goal - p
        err = float(np.linalg.norm(ep))
        JJt = J @ J.T
        w_m = np.sqrt(max(np.linalg.det(JJt), 0.0))
        ok = ok and bool(np.all(np.abs(q) <= LIMIT)) and w_m >= cfg.w_min
        if t == cfg.horizon:
            break
        if secondary == "none":
            qd_a = np.zeros(3)
        elif secondary == "manipulability":
            qd_a = cfg.k0_manipulability * manipulability_grad_np(q)
        else:
            qd_a = cfg.k0_joint_limits * joint_limit_grad_np(q)
        A = JJt + cfg.damping**2 * np.eye(2)
        qd = qd_a + J.T @ np.linalg.solve(A, cfg.gain * ep - J @ qd_a)
        dq = qd * cfg.dt
        peak = np.max(np.abs(dq))
        if peak > cfg.max_joint_step:
            dq = dq * (cfg.max_joint_step / peak)
        q = q + dq
    return ok and err <= cfg.tol_pos


def label_pairs_np(q0: np.ndarray, goal: np.ndarray, config: LabelConfig | None = None) -> np.ndarray:
    """Table 5.1 classes (B,) of start/goal pairs, Python loops over samples, algorithms and time."""
    config = LabelConfig() if config is None else config
    out = np.empty(len(q0), np.int32)
    for b in range(len(q0)):
        z = [rollout_ok_np(q0[b], goal[b], sec, config) for sec in ("none", "manipulability", "joint_limits")]
        out[b] = 1 + 4 * z[0] + 2 * z[1] + z[2]
    return out



# --- A general DH chain (the Jaco2) on the 3-D position task -------------------------------------
# Vectorised over the batch of pairs (NumPy arrays (B, ...)); Python loops over time, joints and
# finite-difference directions.


def dh_position_and_jacobian(dh: dict, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """End-effector positions (B, 3) [m] and (B, 3, n) position Jacobians of a standard-DH revolute chain.

    The package's NumPy DH chain (:func:`jaxclutter.kinematics.numpy_fk.dh_position_and_jacobian`,
    float64); column i is ``z_{i-1} x (p_e - p_{i-1})``.

    Args:
      dh: {"a", "alpha", "d", "offset"} (n,) each [m, rad]. q: (B, n) [rad] (or (n,): one pair).
    """
    p, _, J = dh_position_and_jacobian_np(dh, np.atleast_2d(q))
    return p, J[:, :3]


def _w_m_batch(dh: dict, q: np.ndarray) -> np.ndarray:
    _, J = dh_position_and_jacobian(dh, q)
    return np.sqrt(np.maximum(np.linalg.det(J @ np.swapaxes(J, 1, 2)), 0.0))


def rollout_ok_dh_np(dh: dict, lower: np.ndarray, upper: np.ndarray, q0: np.ndarray, goal: np.ndarray,
                     secondary: str, cfg: LabelConfig) -> np.ndarray:
    """F1/F2/F3 rollouts of a batch on the 3-D position task with the success rule of ``label_pair``.

    Joint limits may be infinite (continuous joints: no limit check, no joint-limit gradient).
    dw_m/dq by central differences (:data:`FD_STEP`), the joint-limit gradient of Eq. (2.25) analytic.

    Args:
      q0: (B, n) [rad]. goal: (B, 3) [m].

    Returns:
      (B,) bool.
    """
    q = np.array(q0, dtype=np.float64)
    B, n = q.shape
    goal = np.asarray(goal, dtype=np.float64)
    lower, upper = np.asarray(lower, float), np.asarray(upper, float)
    finite = np.isfinite(lower) & np.isfinite(upper)
    lo_f, hi_f = np.where(finite, lower, 0.0), np.where(finite, upper, 1.0)
    mid, rng2 = 0.5 * (lo_f + hi_f), (hi_f - lo_f) ** 2
    ok = np.ones(B, bool)
    for t in range(cfg.horizon + 1):
        p, J = dh_position_and_jacobian(dh, q)
        ep = goal - p
        err = np.linalg.norm(ep, axis=1)
        JJt = J @ np.swapaxes(J, 1, 2)
        w_m = np.sqrt(np.maximum(np.linalg.det(JJt), 0.0))
        ok &= np.all((q >= lower) & (q <= upper), axis=1) & (w_m >= cfg.w_min)
        if t == cfg.horizon:
            break
        if secondary == "manipulability":
            g = np.zeros((B, n))
            for i in range(n):
                e = np.zeros(n)
                e[i] = FD_STEP
                g[:, i] = (_w_m_batch(dh, q + e) - _w_m_batch(dh, q - e)) / (2 * FD_STEP)
            qd_a = cfg.k0_manipulability * g
        elif secondary == "joint_limits":
            qd_a = cfg.k0_joint_limits * np.where(finite, -(q - mid) / (n * rng2), 0.0)
        else:
            qd_a = np.zeros((B, n))
        A = JJt + cfg.damping**2 * np.eye(3)
        rhs = cfg.gain * ep - np.einsum("bij,bj->bi", J, qd_a)
        dq = (qd_a + np.einsum("bji,bj->bi", J, np.linalg.solve(A, rhs[..., None])[..., 0])) * cfg.dt
        peak = np.max(np.abs(dq), axis=1, keepdims=True)
        dq = np.where(peak > cfg.max_joint_step, dq * (cfg.max_joint_step / np.maximum(peak, 1e-300)), dq)
        q = q + dq
    return ok & (err <= cfg.tol_pos)


def label_pairs_dh_np(dh: dict, lower: np.ndarray, upper: np.ndarray, q0: np.ndarray, goal: np.ndarray,
                      config: LabelConfig) -> np.ndarray:
    """Table 5.1 classes (B,) of 3-D position-task pairs on a DH chain (q0 (B, n) [rad], goal (B, 3) [m])."""
    z = [rollout_ok_dh_np(dh, lower, upper, q0, goal, sec, config)
         for sec in ("none", "manipulability", "joint_limits")]
    return (1 + 4 * z[0] + 2 * z[1] + z[2]).astype(np.int32)
