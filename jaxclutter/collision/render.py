"""Batched depth rendering of triangle meshes from the pinhole camera (thesis Fig. 4.4).

Two back ends with the same conventions (camera optical frame, depth z in metres, 0 = no hit):

* host (CPU): trimesh + embreex ray casting, :class:`MeshRaycaster`, whose BVH is built once per
  mesh; a moving mesh (the gripper) is rendered by moving the rays into the mesh frame instead.
* JAX (GPU or CPU): :func:`ray_triangles_depth`, brute-force Moller-Trumbore over all triangles,
  pure and single-instance (one ray); vmap it over pixels and poses, e.g.
  ``jax.vmap(jax.vmap(ray_triangles_depth, (None, 0, None)), (None, None, 0))``.
  :func:`render_depth_jax` does the pixel vmap with a scan over triangle chunks to bound memory.
"""

from __future__ import annotations

import numpy as np
import trimesh


def check_pose(name: str, T) -> np.ndarray:
    """A (4, 4) pose as a float64 array; ValueError naming ``name`` for a wrong shape or NaN/inf."""
    T = np.asarray(T, dtype=np.float64)
    if T.shape != (4, 4):
        raise ValueError(f"{name} must be a (4, 4) pose, got shape {T.shape}")
    if not np.all(np.isfinite(T)):
        raise ValueError(f"{name} contains NaN or inf")
    return T


class MeshRaycaster:
    """Embree ray caster for one mesh, built once (host-side).

    Embree (float32, geometry shifted to its own minimum corner for precision) returns the first
    triangle hit by each ray; the distance is then recomputed in float64 from that triangle's plane.

    Args:
      mesh: triangle mesh in its own frame m [m].
    """

    def __init__(self, mesh: trimesh.Trimesh):
        if mesh is None or len(mesh.faces) == 0:
            raise ValueError("mesh must have at least one triangle")
        from embreex import rtcore_scene
        from embreex.mesh_construction import TriangleMesh

        self.mesh = mesh
        v = np.asarray(mesh.vertices, np.float64)
        self._shift = v.min(axis=0)
        self._scene = rtcore_scene.EmbreeScene()
        TriangleMesh(scene=self._scene, vertices=(v - self._shift).astype(np.float32),
                     indices=np.asarray(mesh.faces, np.int32))
        self._v0 = np.asarray(mesh.triangles[:, 0], np.float64)
        self._n = np.asarray(mesh.face_normals, np.float64)

    def first_hit(self, origins_m: np.ndarray, dirs_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Nearest hit of each ray (mesh frame): (P,) triangle index (-1 = miss), (P,) ray parameter t."""
        tri = self._scene.run((origins_m - self._shift).astype(np.float32), dirs_m.astype(np.float32))
        t = np.zeros(len(dirs_m))
        hit = tri >= 0
        if hit.any():
            n, v0 = self._n[tri[hit]], self._v0[tri[hit]]
            o = np.broadcast_to(origins_m, dirs_m.shape)[hit]
            t[hit] = np.einsum("ij,ij->i", n, v0 - o) / np.einsum("ij,ij->i", n, dirs_m[hit])
        return tri, t

    def depth(self, T_c_m, dirs_c: np.ndarray) -> np.ndarray:
        """Depth along camera rays from the camera origin.

        Args:
          T_c_m: (4, 4) pose of the mesh frame in the camera frame.
          dirs_c: (P, 3) ray directions in the camera frame with unit z component (pixel_rays).

        Returns:
          (P,) depth z [m] of the first hit, 0 where a ray misses.
        """
        T_c_m = check_pose("T_c_m", T_c_m)
        R, p = T_c_m[:3, :3], T_c_m[:3, 3]
        o_m = np.broadcast_to(-R.T @ p, dirs_c.shape)
        d_m = dirs_c @ R  # rows: R^T d
        tri, t = self.first_hit(o_m, d_m)
        # the rays have unit z in the camera frame, so depth = t (rigid motions keep t)
        return np.where(tri >= 0, t, 0.0)


def ray_triangles_depth(origin, direction, triangles):
    """Parameter t of the first hit of one ray with a triangle soup (Moller-Trumbore, two-sided).

    Args:
      origin: (3,) ray origin. direction: (3,) ray direction (with unit z: t is then the depth).
      triangles: (F, 3, 3) triangle vertices, same frame.

    Returns:
      () t of the nearest hit with t > 0, 0 if the ray misses every triangle.
    """
    import jax.numpy as jnp

    # Written per component (no broadcasting cross products) so XLA fuses it into one loop.
    ox, oy, oz = origin[0], origin[1], origin[2]
    dx, dy, dz = direction[0], direction[1], direction[2]
    ax, ay, az = triangles[:, 0, 0], triangles[:, 0, 1], triangles[:, 0, 2]
    e1x, e1y, e1z = triangles[:, 1, 0] - ax, triangles[:, 1, 1] - ay, triangles[:, 1, 2] - az
    e2x, e2y, e2z = triangles[:, 2, 0] - ax, triangles[:, 2, 1] - ay, triangles[:, 2, 2] - az
    px, py, pz = dy * e2z - dz * e2y, dz * e2x - dx * e2z, dx * e2y - dy * e2x  # d x e2
    det = e1x * px + e1y * py + e1z * pz
    nx, ny, nz = e1y * e2z - e1z * e2y, e1z * e2x - e1x * e2z, e1x * e2y - e1y * e2x  # e1 x e2
    n_len = jnp.sqrt(nx * nx + ny * ny + nz * nz)
    d_len = jnp.sqrt(dx * dx + dy * dy + dz * dz)
    # det = d . (e1 x e2): skip triangles within ~1e-5 rad of parallel to the ray (edge-on walls),
    # where rounding of det makes u, v and t meaningless; they cover no pixel area.
    ok_det = jnp.abs(det) > 1e-5 * n_len * d_len + jnp.finfo(triangles.dtype).tiny
    inv = jnp.where(ok_det, 1.0 / jnp.where(ok_det, det, 1.0), 0.0)
    tx, ty, tz = ox - ax, oy - ay, oz - az
    u = (tx * px + ty * py + tz * pz) * inv
    qx, qy, qz = ty * e1z - tz * e1y, tz * e1x - tx * e1z, tx * e1y - ty * e1x  # tvec x e1
    v = (dx * qx + dy * qy + dz * qz) * inv
    t = (e2x * qx + e2y * qy + e2z * qz) * inv
    hit = ok_det & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 0)
    big = jnp.asarray(jnp.finfo(triangles.dtype).max, triangles.dtype)
    tmin = jnp.min(jnp.where(hit, t, big))
    return jnp.where(tmin < big, tmin, jnp.zeros((), triangles.dtype))


def render_depth_jax(triangles_c, dirs_c, chunk: int = 256):
    """Depth image of a triangle soup from the camera origin, vmapped over pixels.

    A ``lax.scan`` over chunks of ``chunk`` triangles keeps memory at (P, chunk).

    Args:
      triangles_c: (F, 3, 3) triangles in the camera frame [m].
      dirs_c: (P, 3) ray directions with unit z (``camera.pixel_rays``).
      chunk: triangles per scan step (F is padded with degenerate triangles).

    Returns:
      (P,) depth [m], 0 where no triangle is hit.
    """
    import jax
    import jax.numpy as jnp

    if triangles_c.ndim != 3 or triangles_c.shape[1:] != (3, 3):
        raise ValueError(f"triangles_c must be (F, 3, 3), got shape {triangles_c.shape}")
    if dirs_c.ndim != 2 or dirs_c.shape[1] != 3:
        raise ValueError(f"dirs_c must be (P, 3), got shape {dirs_c.shape}")
    f = triangles_c.shape[0]
    n_chunks = -(-f // chunk)
    tris = jnp.concatenate([triangles_c, jnp.zeros((n_chunks * chunk - f, 3, 3), triangles_c.dtype)])
    tris = tris.reshape(n_chunks, chunk, 3, 3)
    origin = jnp.zeros((3,), triangles_c.dtype)
    per_pixel = jax.vmap(ray_triangles_depth, in_axes=(None, 0, None))

    def step(best, tri_chunk):
        t = per_pixel(origin, dirs_c, tri_chunk)
        t = jnp.where(t > 0, t, jnp.inf)
        return jnp.minimum(best, t), None

    best, _ = jax.lax.scan(step, jnp.full((dirs_c.shape[0],), jnp.inf, triangles_c.dtype), tris)
    return jnp.where(jnp.isfinite(best), best, 0.0)


def transform_triangles(T_a_b, triangles_b):
    """(F, 3, 3) triangles in frame b -> frame a by the (4, 4) pose T_a_b (NumPy or JAX).

    JAX inputs use full float32 precision: on an H100 the default matmul precision (TF32-like)
    moved the gripper by up to 6.7e-4 m and changed hit masks of the GPU crops against embree.
    """
    if isinstance(T_a_b, np.ndarray) and isinstance(triangles_b, np.ndarray):
        return triangles_b @ T_a_b[:3, :3].T + T_a_b[:3, 3]
    import jax
    import jax.numpy as jnp

    return jnp.matmul(triangles_b, T_a_b[:3, :3].T, precision=jax.lax.Precision.HIGHEST) + T_a_b[:3, 3]