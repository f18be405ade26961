"""Set-based task-priority inverse kinematics (STPIK) tracking Cartesian paths, thesis Eq. (3.2).

The hierarchy of ch. 3.1.1 (Fig. 3.2): joint limits > self-collision > obstacle avoidance > end-effector
pose. The first three are *set-based* tasks [100-102]: a distance sigma_i that must stay above a
threshold. A set-based task joins the hierarchy only when the motion that the end-effector task alone
asks for would take it inside its activation band; it then is an equality task driving sigma_i to the
band's edge (sigma_dot_d = k (d_act - sigma)). The velocity is Eq. (3.2),

    q_dot_K = sum_i (J_i N^A_{i-1})^+ (sigma_dot_{i,d} + K_i sigma_tilde_i - J_i q_dot_{i-1}),

with N^A the null-space projector of the stacked Jacobians of the higher levels (Eq. 2.22), and the
damped pseudo-inverse (Eq. 2.19) in its n x n form ``(A^T A + lambda^2 I)^-1 A^T``; inactive rows are
zero, so shapes stay fixed. The rollout is vectorised NumPy over a batch of candidate paths (host-side:
one call tracks every candidate of a query, or of many queries, with no compilation; a JAX version was
tried and took about 35 s to compile on the 2-core machine).
"""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

import numpy as np

from jaxclutter.planning._stpik_core import activate, limited_step, pinv, tasks
from jaxclutter.planning.geometry import RobotCapsules
from jaxclutter.robot import Robot


@dataclasses.dataclass(frozen=True)
class STPIKConfig:
    """STPIK settings (per-step gains are the fraction of an error removed in one step).

    Attributes:
      substeps: IK steps per path waypoint. gain_pos, gain_ori: K of the EE task [1/step].
      damping: lambda of the damped pseudo-inverses. max_step: largest |dq| per step [rad].
      act_obs, act_self: activation distances of the obstacle / self-collision tasks [m].
      act_joint: activation distance of the joint-limit task [rad]. gain_set: k of the set-based tasks.
      tol_track: largest EE position error along the path [m]. tol_pos, tol_ori: final pose tolerance
        [m, rad]. min_obs, min_self: distances at or below which the check fails [m].
    """

    substeps: int = 2
    gain_pos: float = 0.7
    gain_ori: float = 0.7
    damping: float = 1e-2
    max_step: float = 0.15
    act_obs: float = 0.015
    act_self: float = 0.015
    act_joint: float = 0.05
    gain_set: float = 0.5
    tol_track: float = 0.03
    tol_pos: float = 0.004
    tol_ori: float = 0.04
    min_obs: float = 0.002
    min_self: float = 0.002
    passes: int = 3
    final_steps: int = 4


@dataclasses.dataclass(frozen=True)
class Geometry:
    """The STPIK's collision geometry.

    Attributes:
      caps: robot capsules. bottle_xy: (M, 2) world centres of the bottles [m]. bottle_z: (2,) or
      (M, 2) bottom/top of their axes [m] (one pair for all, or one per bottle). bottle_r: radius [m].
      floor_z: z of the floor the capsules stay above [m] (the top board's upper face).
      front_y: y of the shelf's front edge [m]: the floor is kept where a capsule reaches beyond it.
      floor_xy: (x0, x1, y0, y1) world rectangle of the floor instead (None: everything beyond front_y).
    """

    caps: RobotCapsules
    bottle_xy: np.ndarray
    bottle_z: tuple[float, float] | np.ndarray
    bottle_r: float
    floor_z: float
    front_y: float
    floor_xy: tuple[float, float, float, float] | None = None


class Track(NamedTuple):
    """Result of :func:`stpik_track` for a batch of B paths of W waypoints.

    Attributes:
      q: (B, W, n) joint angles at the end of each waypoint [rad]. pos_err: (B, W) EE position error [m].
      ori_err: (B, W) EE orientation error [rad]. min_obs: (B,) smallest robot-bottle distance met [m].
      min_self: (B,) smallest self distance [m]. joint_ok: (B,) joint limits respected.
      ok: (B,) every STPIK check passed.
    """

    q: np.ndarray
    pos_err: np.ndarray
    ori_err: np.ndarray
    min_obs: np.ndarray
    min_self: np.ndarray
    joint_ok: np.ndarray
    ok: np.ndarray


def stpik_step(robot: Robot, geo: Geometry, present, q, p_d, R_d, cfg: STPIKConfig):
    """One STPIK step (Eq. 3.2) for a batch: q (B, n) -> (q_next (B, n), stats at q)."""
    J_ee, e_ee, levels, stats = tasks(robot, geo, present, q, p_d, R_d, cfg)
    lam = cfg.damping
    dq = np.einsum("bnm,bm->bn", pinv(J_ee, lam), e_ee)
    active = [np.zeros(sig.shape, bool) for _, sig, _ in levels]
    for _ in range(cfg.passes):
        # Activate every set-based task the current solution would push inside its band, re-solve.
        active, grew = activate(levels, active, dq)
        if not grew:
            break
        dq = _solve_active(J_ee, e_ee, levels, active, cfg)
    return limited_step(q, dq, cfg), stats


def _solve_active(J_ee, e_ee, levels, active, cfg: STPIKConfig):
    """Eq. (3.2) with the given active set-based tasks, then the EE task in their null space: dq (B, n)."""
    lam = cfg.damping
    B, _, n = J_ee.shape
    eye = np.eye(n)
    dq = np.zeros((B, n))
    Macc = np.zeros((B, n, n))
    N = np.broadcast_to(eye, (B, n, n))
    for (J, sigma, d_act), act in zip(levels, active):
        if not act.any():
            continue
        Jm = J * act[..., None]
        target = np.where(act, cfg.gain_set * (d_act - sigma), 0.0)
        resid = target - np.einsum("bkn,bn->bk", Jm, dq)
        dq = dq + np.einsum("bnk,bk->bn", pinv(Jm @ N, lam), resid)
        Macc = Macc + np.swapaxes(Jm, 1, 2) @ Jm
        N = eye - np.linalg.solve(Macc + lam**2 * eye, Macc)
    resid = e_ee - np.einsum("bkn,bn->bk", J_ee, dq)
    return dq + np.einsum("bnk,bk->bn", pinv(J_ee @ N, lam), resid)


def stpik_track(robot: Robot, geo: Geometry, present: np.ndarray, q0: np.ndarray, path_p: np.ndarray,
                path_R: np.ndarray, cfg: STPIKConfig = STPIKConfig()) -> Track:
    """Tracks a batch of Cartesian paths with STPIK and checks them (the STPIK-check of Fig. 3.2).

    Args:
      robot: the chain. geo: collision geometry. present: (B, M) bool, bottles still in the clutter.
      q0: (B, n) start configurations [rad]. path_p: (B, W, 3) EE positions [m]. path_R: (B, W, 3, 3)
        EE rotations (base frame). cfg: settings.

    Returns:
      Track: joint angles per waypoint, errors, distances and the verdict ``ok`` (joint limits kept,
      no self or obstacle distance at or below its minimum, EE error within ``tol_track`` on the way
      and the final pose within ``tol_pos`` / ``tol_ori``).
    """
    q = np.array(q0, float)
    B, W = path_p.shape[:2]
    qs = np.empty((B, W, q.shape[1]))
    pe, oe = np.empty((B, W)), np.empty((B, W))
    mo, ms, jok = np.full(B, np.inf), np.full(B, np.inf), np.ones(B, bool)
    alive = np.ones(B, bool)
    for w in range(W):
        for k in range(cfg.substeps):
            q, (pe_w, oe_w, do, dsf, jl) = stpik_step(robot, geo, present, q, path_p[:, w], path_R[:, w], cfg)
            mo, ms, jok = np.minimum(mo, do), np.minimum(ms, dsf), jok & jl
        # errors before the waypoint's last step (a conservative tracking error)
        qs[:, w], pe[:, w], oe[:, w] = q, pe_w, oe_w
        alive = jok & (mo > cfg.min_obs) & (ms > cfg.min_self) & (pe[:, :w + 1].max(1) <= cfg.tol_track)
        if not alive.any() and w < W - 1:  # every path already failed: stop early
            qs[:, w + 1:], pe[:, w + 1:], oe[:, w + 1:] = q[:, None], np.inf, np.inf
            return Track(qs, pe, oe, mo, ms, jok, np.zeros(B, bool))
    for _ in range(cfg.final_steps):  # settle on the grasp pose
        q, (_, _, do, dsf, jl) = stpik_step(robot, geo, present, q, path_p[:, -1], path_R[:, -1], cfg)
        mo, ms, jok = np.minimum(mo, do), np.minimum(ms, dsf), jok & jl
    qs[:, -1] = q
    # final errors at the configuration reached
    _, _, _, (pe[:, -1], oe[:, -1], do, dsf, jl) = tasks(robot, geo, present, q, path_p[:, -1], path_R[:, -1], cfg)
    ok = (jok & (mo > cfg.min_obs) & (ms > cfg.min_self) & (pe.max(1) <= cfg.tol_track)
          & (pe[:, -1] <= cfg.tol_pos) & (oe[:, -1] <= cfg.tol_ori))
    return Track(qs, pe, oe, mo, ms, jok, ok)


def grasp_rotation(psi: np.ndarray, pitch: np.ndarray = 0.0) -> np.ndarray:
    """EE rotations of a hand approaching along yaw psi, tilted down by pitch (0: a side grasp,
    :func:`side_grasp_rotation`; pi/2: a top grasp, approach straight down).

    The approach axis z = (cos(pitch) cos(psi), cos(pitch) sin(psi), -sin(pitch)); x is the side
    grasp's "down" axis turned with it (x = (sin(pitch) cos(psi), sin(pitch) sin(psi), -cos(pitch)),
    so the fingers stay on either side of the object); y = z x x.

    Args:
      psi: (...,) approach yaw [rad]. pitch: (...,) downward tilt of the approach [rad].

    Returns:
      R: (..., 3, 3) columns (x, y, z) of DH frame n in the base frame.
    """
    psi, pitch = np.broadcast_arrays(np.asarray(psi, float), np.asarray(pitch, float))
    cp, sp = np.cos(pitch), np.sin(pitch)
    zc = np.stack([cp * np.cos(psi), cp * np.sin(psi), -sp], -1)
    xc = np.stack([sp * np.cos(psi), sp * np.sin(psi), -cp], -1)
    yc = np.cross(zc, xc)
    return np.stack([xc, yc, zc], -1)


def side_grasp_rotation(psi: np.ndarray) -> np.ndarray:
    """EE rotations of side grasps: z (approach) horizontal at yaw psi, x down, y = z x x.

    Args:
      psi: (...,) approach yaw in the base frame [rad] (pi/2 = straight into the shelf, +y).

    Returns:
      R: (..., 3, 3) columns (x, y, z) of DH frame n in the base frame.
    """
    psi = np.asarray(psi, float)
    zc = np.stack([np.cos(psi), np.sin(psi), np.zeros_like(psi)], -1)
    xc = np.broadcast_to(np.array([0.0, 0.0, -1.0]), zc.shape)
    yc = np.cross(zc, xc)
    return np.stack([xc, yc, zc], -1)
