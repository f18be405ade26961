"""Plain NumPy loop implementation of the three labelling rollouts (host-side, never traced).

An independent reference for :func:`jaxclutter.workspace.label_pairs` (tests) and its competitor
in ``experiments/bench_workspace.py``. It shares no code with the JAX path: the planar arm's
kinematics are written in closed form (``phi_i = q_1 + ... + q_i``), the manipulability gradient
is a central finite difference in float64 and the joint-limit gradient is analytic.
"""

from __future__ import annotations

import numpy as np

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
