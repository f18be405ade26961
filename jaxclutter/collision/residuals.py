"""Scene-depth residuals at the gripper's own surface (a 2.5-D view of the collision question).

The top camera sees the scene's upper surfaces: along every pixel ray the space in front of the
measured depth is free and the space behind it is occupied or hidden. A gripper pose is then judged by
where its whole surface lies relative to that height field, not only the part the camera would see
(I_g, PC_g show only the gripper's upper side; its fingertips are hidden below it). For fixed sample
points P of the gripper surface (gripper frame) and a pose T_c_g:

    p = R P + t (camera frame),  (u, v) = nearest pixel of the pinhole projection of p inside the crop,
    r = z(p) - I_s(u, v) / d_s   [m]   (> 0: the surface point lies behind the seen scene surface).

Two users share it: :func:`heightfield_scores` (the geometric height-field checker: collision iff
max r > tolerance, the tolerance chosen on validation; see ``baseline.heightfield_study``) and the
``residual_pointnet`` model of :mod:`jaxclutter.collision.models` (a PointNet over the points with their
residuals in a small pixel neighbourhood). Pure JAX; batch axis first; float32.
"""

from __future__ import annotations

import functools

import jax.numpy as jnp
import numpy as np

#: default number of gripper surface sample points
N_SURFACE = 2048


@functools.lru_cache(maxsize=8)
def gripper_surface_points(n: int = N_SURFACE, seed: int = 0, opening: float = 0.08) -> np.ndarray:
    """(n, 3) float32 points spread evenly over the gripper mesh's surface (gripper frame [m]), deterministic.

    4 n area-weighted random samples (seeded) thinned to n by farthest-point sampling, so that thin
    parts (the fingertips) are covered as densely as the palm.
    """
    import trimesh

    from jaxclutter.collision.gripper import make_gripper

    if int(n) != n or n < 1:
        raise ValueError(f"n must be a positive integer, got {n!r}")
    cand, _ = trimesh.sample.sample_surface(make_gripper(opening=opening).mesh, 4 * int(n), seed=seed)
    cand = np.asarray(cand, np.float32)
    keep = np.zeros(int(n), np.int64)
    d = np.sum((cand - cand[0]) ** 2, axis=1)
    for i in range(1, int(n)):
        keep[i] = int(np.argmax(d))
        np.minimum(d, np.sum((cand - cand[keep[i]]) ** 2, axis=1), out=d)
    pts = cand[keep]
    pts.setflags(write=False)
    return pts


def camera_intrinsics(cam=None) -> tuple[float, float, float, float]:
    """(fx, fy, cx, cy) [px] of ``cam``, a :class:`~jaxclutter.collision.camera.Camera` (default: the
    dataset camera, Camera.d455()); TypeError for anything else."""
    from jaxclutter.collision.camera import Camera

    if cam is None:
        cam = Camera.d455()
    if not isinstance(cam, Camera):
        raise TypeError(f"cam must be a jaxclutter.collision.Camera, got {type(cam).__name__}")
    return (float(cam.fx), float(cam.fy), float(cam.cx), float(cam.cy))


def _check(I_s, T_c_g, crop_uv):
    if I_s.ndim != 3 or I_s.shape[1] != I_s.shape[2]:
        raise ValueError(f"I_s must be a (B, crop, crop) depth crop, got shape {tuple(I_s.shape)}")
    if T_c_g.shape != (I_s.shape[0], 4, 4):
        raise ValueError(f"T_c_g must have shape ({I_s.shape[0]}, 4, 4), got {tuple(T_c_g.shape)}")
    if crop_uv.shape != (I_s.shape[0], 2):
        raise ValueError(f"crop_uv must have shape ({I_s.shape[0]}, 2), got {tuple(crop_uv.shape)}")


def depth_residuals(I_s, T_c_g, crop_uv, points, intrinsics, depth_scale: float = 1000.0, patch: int = 1):
    """Residuals of gripper surface points against the scene depth in a (2 patch + 1)^2 neighbourhood.

    Args:
      I_s: (B, C, C) raw scene depth crop (0 = no return). T_c_g: (B, 4, 4) gripper pose in the camera
        frame. crop_uv: (B, 2) top-left pixel (u0, v0) of the crop. points: (M, 3) gripper-frame points.
      intrinsics: (fx, fy, cx, cy) [px]. depth_scale: raw units per metre. patch: neighbourhood radius [px].

    Returns:
      (r, valid): r (B, M, K) residuals z(p) - z_scene [m] over the K = (2 patch + 1)^2 pixels (0 where
      not valid); valid (B, M, K) float (pixel inside the crop with a return, point in front of the camera).
    """
    I_s, T_c_g, crop_uv = jnp.asarray(I_s), jnp.asarray(T_c_g, jnp.float32), jnp.asarray(crop_uv)
    _check(I_s, T_c_g, crop_uv)
    fx, fy, cx, cy = intrinsics
    c = I_s.shape[1]
    pts = jnp.asarray(points, jnp.float32)
    p = jnp.einsum("bij,mj->bmi", T_c_g[:, :3, :3], pts) + T_c_g[:, None, :3, 3]
    z = p[..., 2]
    front = z > 1e-3
    zs = jnp.where(front, z, 1.0)
    u = jnp.round(fx * p[..., 0] / zs + cx).astype(jnp.int32) - crop_uv[:, None, 0].astype(jnp.int32)
    v = jnp.round(fy * p[..., 1] / zs + cy).astype(jnp.int32) - crop_uv[:, None, 1].astype(jnp.int32)
    offs = jnp.arange(-patch, patch + 1)
    du, dv = jnp.meshgrid(offs, offs, indexing="xy")
    uu = u[..., None] + du.reshape(-1)  # (B, M, K)
    vv = v[..., None] + dv.reshape(-1)
    inside = (uu >= 0) & (uu < c) & (vv >= 0) & (vv < c) & front[..., None]
    flat = I_s.reshape(I_s.shape[0], -1)
    idx = jnp.clip(vv, 0, c - 1) * c + jnp.clip(uu, 0, c - 1)
    d = jnp.take_along_axis(flat, idx.reshape(idx.shape[0], -1), axis=1).reshape(idx.shape)
    d = d.astype(jnp.float32) / depth_scale
    valid = inside & (d > 0)
    r = jnp.where(valid, z[..., None] - d, 0.0)
    return r, valid.astype(jnp.float32)


def heightfield_scores(I_s, T_c_g, crop_uv, points, intrinsics, depth_scale: float = 1000.0):
    """(B,) largest residual of any gripper surface point behind the seen scene surface [m].

    The height-field checker calls a pose colliding when the score exceeds a tolerance (about 0 m);
    -1 where no point projects onto a valid pixel.
    """
    r, valid = depth_residuals(I_s, T_c_g, crop_uv, points, intrinsics, depth_scale, patch=0)
    return jnp.where(valid > 0, r, -1.0).max(axis=(1, 2))

