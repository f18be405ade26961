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

from jaxclutter.planning.geometry import RobotCapsules, dh_frames, segment_segment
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


def _cross(u: np.ndarray, v: np.ndarray, xp=np) -> np.ndarray:
    """Cross product over the last axis (broadcasting), without np.cross's axis shuffling."""
    u0, u1, u2 = u[..., 0], u[..., 1], u[..., 2]
    v0, v1, v2 = v[..., 0], v[..., 1], v[..., 2]
    return xp.stack([u1 * v2 - u2 * v1, u2 * v0 - u0 * v2, u0 * v1 - u1 * v0], -1)


def _point_jacobian(z: np.ndarray, o: np.ndarray, p: np.ndarray, k: np.ndarray, xp=np) -> np.ndarray:
    """Linear Jacobians of points fixed to DH frames k.

    Args:
      z, o: (B, n+1, 3) joint axes / origins. p: (B, K, 3) points. k: (K,) their DH frames.
      xp: the array namespace (NumPy, or ``jax.numpy`` when traced).

    Returns:
      (B, K, 3, n).
    """
    n = z.shape[1] - 1
    cols = _cross(z[:, None, :n], p[:, :, None] - o[:, None, :n], xp)  # (B, K, n, 3)
    cols = cols * (np.arange(n)[None, :] < k[:, None])[None, :, :, None]
    return xp.swapaxes(cols, -1, -2)


def _pinv(A: np.ndarray, lam: float, xp=np) -> np.ndarray:
    """Batched damped pseudo-inverse (A^T A + lam^2 I)^-1 A^T: (B, m, n) -> (B, n, m)."""
    n = A.shape[-1]
    At = xp.swapaxes(A, -1, -2)
    return xp.linalg.solve(At @ A + lam**2 * np.eye(n), At)


def _tasks(robot: Robot, geo: Geometry, present: np.ndarray, q: np.ndarray, p_d: np.ndarray,
           R_d: np.ndarray, cfg: STPIKConfig, T: np.ndarray | None = None, xp=np, keep=None):
    """All tasks at q (B, n): EE (J (B, 6, n), error (B, 6)), set-based levels and statistics.

    ``T``: (B, n+1, 4, 4) DH frames at q (None: :func:`dh_frames`); ``xp``: the array namespace
    (NumPy, or ``jax.numpy`` inside the compiled tracker of :mod:`.stpik_jax`); ``keep``: applied to
    the intermediate results that many later terms read (the tracer's fusion barrier; None: identity)."""
    caps = geo.caps
    keep = keep or (lambda *x: x[0] if len(x) == 1 else x)
    T = dh_frames(robot, q) if T is None else T
    z, o = T[..., :3, 2], T[..., :3, 3]
    F = T[:, caps.frame]
    a = xp.einsum("bcij,cj->bci", F[..., :3, :3], caps.p0) + F[..., :3, 3]
    b = xp.einsum("bcij,cj->bci", F[..., :3, :3], caps.p1) + F[..., :3, 3]
    a, b = keep(a, b)
    B, n = q.shape
    Jv = _point_jacobian(z, o, o[:, n:n + 1], np.array([n]), xp)[:, 0]
    J_ee = xp.concatenate([Jv, xp.swapaxes(z[:, :n], 1, 2)], axis=1)
    R = T[:, n, :3, :3]
    e_o = 0.5 * xp.sum(_cross(xp.swapaxes(R, 1, 2), xp.swapaxes(R_d, 1, 2), xp), axis=1)
    e_p = p_d - o[:, n]
    e_ee = xp.concatenate([cfg.gain_pos * e_p, cfg.gain_ori * e_o], axis=1)
    # Obstacle avoidance: every capsule against its closest present bottle.
    M = geo.bottle_xy.shape[0]
    bz = xp.broadcast_to(xp.asarray(geo.bottle_z, float), (M, 2))
    b0 = xp.concatenate([geo.bottle_xy, bz[:, :1]], 1)
    b1 = xp.concatenate([geo.bottle_xy, bz[:, 1:]], 1)
    C = len(caps.names)
    i, j = caps.self_pairs[:, 0], caps.self_pairs[:, 1]
    P = len(i)
    # One closest-point call for all capsule-bottle pairs (B, C*M) and all self pairs (B, P).
    shp = (B, C, M, 3)
    A0 = xp.concatenate([xp.broadcast_to(a[:, :, None], shp).reshape(B, C * M, 3), a[:, i]], 1)
    A1 = xp.concatenate([xp.broadcast_to(b[:, :, None], shp).reshape(B, C * M, 3), b[:, i]], 1)
    B0 = xp.concatenate([xp.broadcast_to(b0[None, None], shp).reshape(B, C * M, 3), a[:, j]], 1)
    B1 = xp.concatenate([xp.broadcast_to(b1[None, None], shp).reshape(B, C * M, 3), b[:, j]], 1)
    dall, call1, call2 = keep(*segment_segment(A0, A1, B0, B1, xp=xp))
    dist = dall[:, :C * M].reshape(B, C, M)
    c1, c2 = call1[:, :C * M].reshape(shp), call2[:, :C * M].reshape(shp)
    ds, s1, s2 = dall[:, C * M:], call1[:, C * M:], call2[:, C * M:]
    dist = xp.where(present[:, None, :], dist - caps.radius[None, :, None] - geo.bottle_r, np.inf)
    if M:
        m = xp.argmin(dist, axis=2)
        bi, ci = np.arange(B)[:, None], np.arange(C)[None]
        d_obs = dist[bi, ci, m]
        pc, pb = c1[bi, ci, m], c2[bi, ci, m]
    else:
        d_obs = xp.full((B, C), np.inf)
        pc = pb = a
    d_obs, pc, pb = keep(xp.where(xp.isfinite(d_obs), d_obs, 1.0), pc, pb)
    nrm = (pc - pb) / xp.maximum(xp.sqrt(xp.sum((pc - pb) ** 2, -1, keepdims=True)), 1e-9)
    # Keep capsules above the top board where they reach into the cabinet (lower end point).
    low = xp.where((a[..., 2] < b[..., 2])[..., None], a, b)
    if geo.floor_xy is None:
        inside = low[..., 1] > geo.front_y - caps.radius
    else:
        x0, x1, y0, y1 = geo.floor_xy
        inside = ((low[..., 0] > x0 - caps.radius) & (low[..., 0] < x1 + caps.radius)
                  & (low[..., 1] > y0 - caps.radius) & (low[..., 1] < y1 + caps.radius))
    d_floor = xp.where(inside, low[..., 2] - caps.radius - geo.floor_z, 1.0)
    # Self-collision pairs.
    d_self = ds - caps.radius[i] - caps.radius[j]
    ns = (s1 - s2) / xp.maximum(xp.sqrt(xp.sum((s1 - s2) ** 2, -1, keepdims=True)), 1e-9)
    # One Jacobian evaluation for every point the rows need.
    Jp = _point_jacobian(z, o, xp.concatenate([pc, low, s1, s2], 1),
                         np.concatenate([caps.frame, caps.frame, caps.frame[i], caps.frame[j]]), xp)
    Jp = keep(Jp)
    J_obs = xp.einsum("bkx,bkxn->bkn", nrm, Jp[:, :C])
    J_floor = Jp[:, C:2 * C, 2]
    J_self = xp.einsum("bkx,bkxn->bkn", ns, Jp[:, 2 * C:2 * C + P] - Jp[:, 2 * C + P:])
    # Joint limits (finite ones): distance to the nearer bound, row pointing away from it.
    lo, hi = xp.asarray(robot.lower, float), xp.asarray(robot.upper, float)
    lim = xp.isfinite(lo) & xp.isfinite(hi)
    dlo = xp.where(lim, q - xp.where(lim, lo, 0), 10.0)
    dhi = xp.where(lim, xp.where(lim, hi, 0) - q, 10.0)
    d_jl = xp.minimum(dlo, dhi)
    J_jl = np.eye(n)[None] * xp.where(dlo < dhi, 1.0, -1.0)[:, :, None]
    levels = [(J_jl, d_jl, cfg.act_joint), (J_self, d_self, cfg.act_self),
              (xp.concatenate([J_obs, J_floor], 1), xp.concatenate([d_obs, d_floor], 1), cfg.act_obs)]
    stats = (xp.linalg.norm(e_p, axis=1), xp.linalg.norm(e_o, axis=1), xp.minimum(d_obs.min(1), d_floor.min(1)), d_self.min(1),
             xp.all(d_jl >= 0, axis=1))
    return J_ee, e_ee, levels, stats


def stpik_step(robot: Robot, geo: Geometry, present, q, p_d, R_d, cfg: STPIKConfig):
    """One STPIK step (Eq. 3.2) for a batch: q (B, n) -> (q_next (B, n), stats at q)."""
    J_ee, e_ee, levels, stats = _tasks(robot, geo, present, q, p_d, R_d, cfg)
    lam = cfg.damping
    dq = np.einsum("bnm,bm->bn", _pinv(J_ee, lam), e_ee)
    active = [np.zeros(sig.shape, bool) for _, sig, _ in levels]
    for _ in range(cfg.passes):
        # Activate every set-based task the current solution would push inside its band, re-solve.
        active, grew = _activate(levels, active, dq)
        if not grew:
            break
        dq = _solve_active(J_ee, e_ee, levels, active, cfg)
    return _limited_step(q, dq, cfg), stats


def _activate(levels, active, dq, xp=np):
    """Adds to ``active`` (per level, (B, k) bool) every set-based task that dq (B, n) would push inside
    its band; returns (active, whether any task of the batch joined)."""
    new = [act | (sigma + xp.einsum("bkn,bn->bk", J, dq) < d_act) for (J, sigma, d_act), act in zip(levels, active)]
    grew = xp.any(xp.stack([xp.any(a != b) for a, b in zip(new, active)]))
    return new, (bool(grew) if xp is np else grew)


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
        dq = dq + np.einsum("bnk,bk->bn", _pinv(Jm @ N, lam), resid)
        Macc = Macc + np.swapaxes(Jm, 1, 2) @ Jm
        N = eye - np.linalg.solve(Macc + lam**2 * eye, Macc)
    resid = e_ee - np.einsum("bkn,bn->bk", J_ee, dq)
    return dq + np.einsum("bnk,bk->bn", _pinv(J_ee @ N, lam), resid)


def _limited_step(q, dq, cfg: STPIKConfig, xp=np):
    """q + dq with dq scaled so that no joint moves more than ``cfg.max_step`` [rad]."""
    scale = xp.minimum(1.0, cfg.max_step / xp.maximum(xp.abs(dq).max(1), 1e-12))
    return q + scale[:, None] * dq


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
    _, _, _, (pe[:, -1], oe[:, -1], do, dsf, jl) = _tasks(robot, geo, present, q, path_p[:, -1], path_R[:, -1], cfg)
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
