"""The STPIK's per-step pieces shared by the NumPy tracker (:mod:`.stpik`) and the compiled one
(:mod:`.stpik_jax`): task geometry and Jacobians at q, the activation of set-based tasks, the step
limit. Each takes an array namespace ``xp`` (NumPy, or ``jax.numpy`` when traced), so both trackers
run one implementation.
"""

from __future__ import annotations

import numpy as np

from jaxclutter.planning.geometry import dh_frames, segment_segment


def cross(u: np.ndarray, v: np.ndarray, xp=np) -> np.ndarray:
    """Cross product over the last axis (broadcasting), without np.cross's axis shuffling."""
    u0, u1, u2 = u[..., 0], u[..., 1], u[..., 2]
    v0, v1, v2 = v[..., 0], v[..., 1], v[..., 2]
    return xp.stack([u1 * v2 - u2 * v1, u2 * v0 - u0 * v2, u0 * v1 - u1 * v0], -1)



def point_jacobian(z: np.ndarray, o: np.ndarray, p: np.ndarray, k: np.ndarray, xp=np) -> np.ndarray:
    """Linear Jacobians of points fixed to DH frames k.

    Args:
      z, o: (B, n+1, 3) joint axes / origins. p: (B, K, 3) points. k: (K,) their DH frames.
      xp: the array namespace (NumPy, or ``jax.numpy`` when traced).

    Returns:
      (B, K, 3, n).
    """
    n = z.shape[1] - 1
    cols = cross(z[:, None, :n], p[:, :, None] - o[:, None, :n], xp)  # (B, K, n, 3)
    cols = cols * (np.arange(n)[None, :] < k[:, None])[None, :, :, None]
    return xp.swapaxes(cols, -1, -2)



def pinv(A: np.ndarray, lam: float, xp=np) -> np.ndarray:
    """Batched damped pseudo-inverse (A^T A + lam^2 I)^-1 A^T: (B, m, n) -> (B, n, m)."""
    n = A.shape[-1]
    At = xp.swapaxes(A, -1, -2)
    return xp.linalg.solve(At @ A + lam**2 * np.eye(n), At)



def tasks(robot, geo, present: np.ndarray, q: np.ndarray, p_d: np.ndarray,
           R_d: np.ndarray, cfg, T: np.ndarray | None = None, xp=np, keep=None):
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
    Jv = point_jacobian(z, o, o[:, n:n + 1], np.array([n]), xp)[:, 0]
    J_ee = xp.concatenate([Jv, xp.swapaxes(z[:, :n], 1, 2)], axis=1)
    R = T[:, n, :3, :3]
    e_o = 0.5 * xp.sum(cross(xp.swapaxes(R, 1, 2), xp.swapaxes(R_d, 1, 2), xp), axis=1)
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
    Jp = point_jacobian(z, o, xp.concatenate([pc, low, s1, s2], 1),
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



def activate(levels, active, dq, xp=np):
    """Adds to ``active`` (per level, (B, k) bool) every set-based task that dq (B, n) would push inside
    its band; returns (active, whether any task of the batch joined)."""
    new = [act | (sigma + xp.einsum("bkn,bn->bk", J, dq) < d_act) for (J, sigma, d_act), act in zip(levels, active)]
    grew = xp.any(xp.stack([xp.any(a != b) for a, b in zip(new, active)]))
    return new, (bool(grew) if xp is np else grew)



def limited_step(q, dq, cfg, xp=np):
    """q + dq with dq scaled so that no joint moves more than ``cfg.max_step`` [rad]."""
    scale = xp.minimum(1.0, cfg.max_step / xp.maximum(xp.abs(dq).max(1), 1e-12))
    return q + scale[:, None] * dq
