"""Samples of the collision datasets (thesis ch. 4.3, Eq. 4.1-4.4, Fig. 4.4-4.6, Alg. 4.2's data steps).

Per scene (host-side, built once): the scene depth I_s from the top camera, an embree ray caster of
the gripper (built once for all scenes), and python-fcl BVHs of every true scene mesh (bin included)
in one broad-phase manager. Per gripper pose eta_ee,d: the gripper depth I_g rendered only inside the
156 x 156 crop window Delta_c (the crop is chosen from the projection of every gripper vertex, so the
whole gripper is inside it and I_g is 0 everywhere outside), the composition I_c = Pi(I_s, I_g) of
Eq. (4.2), point clouds by Eq. (4.1) and the FCL label.

Point clouds (Fig. 4.6): PC_s = back-projection of the I_s crop, PC_g = back-projection of the I_g
crop (the gripper as the camera would see it), both in the camera frame [m]. PC_c = [PC_s, 0; PC_g, 1]
(N x 4) is sampled uniformly without replacement down to N (default 2048) points, or padded to N by
repeating uniformly drawn points (max-pooling networks are unchanged by repeats); the gripper cloud
alone is resampled the same way to N_g (default 512).
"""

from __future__ import annotations

import dataclasses

import fcl
import numpy as np
import trimesh

from jaxclutter.collision.camera import Camera, array_module, depth_to_points, metres_to_raw, pixel_rays, project
from jaxclutter.collision.gripper import TIP_BITS, Gripper
from jaxclutter.collision.render import MeshRaycaster, check_pose
from jaxclutter.collision.scene import BIN_INNER, UNSEEN_FAMILIES, BinScene

CROP = 156
#: pose categories (Alg. 4.2's balanced sampling with the thesis's hard cases)
CATEGORIES = ("free_far", "just_clear", "colliding", "graze")


def compose_depth(I_s, I_g):
    """Eq. (4.2): I_c = Pi(I_s, I_g), the pixel-wise minimum over valid returns (0 = no return).

    Args:
      I_s: (H, W) scene depth. I_g: (H, W) gripper depth (same units; NumPy or JAX).

    Returns:
      (H, W) composed depth: the nearer valid value, 0 where neither has a return.
    """
    xp = array_module(I_s, I_g)
    if I_s.shape != I_g.shape:
        raise ValueError(f"I_s and I_g must have the same shape, got {I_s.shape} and {I_g.shape}")
    take_g = (I_g > 0) & ((I_s <= 0) | (I_g < I_s))
    return xp.where(take_g, I_g, I_s)


def crop_window(cam: Camera, T_c_g, gripper: Gripper, size: int = CROP) -> tuple[int, int]:
    """Delta_c: top-left (u0, v0) of a size x size window containing the whole projected gripper.

    Raises:
      ValueError: if the gripper is behind the camera, too large to fit or leaves the image.
    """
    T_c_g = check_pose("T_c_g", T_c_g)
    p = gripper.mesh.vertices @ T_c_g[:3, :3].T + T_c_g[:3, 3]
    if np.any(p[:, 2] <= cam.z_min):
        raise ValueError("T_c_g puts part of the gripper behind or too close to the camera")
    uv = project(cam, p)
    lo, hi = np.floor(uv.min(axis=0)) - 1, np.ceil(uv.max(axis=0)) + 1
    if np.any(hi - lo + 1 > size):
        raise ValueError(f"T_c_g: the gripper spans {hi - lo + 1} px, more than the {size} px crop")
    if lo[0] < 0 or lo[1] < 0 or hi[0] > cam.width - 1 or hi[1] > cam.height - 1:
        raise ValueError("T_c_g: the gripper leaves the image")
    c = (lo + hi) / 2
    u0 = int(np.clip(np.round(c[0] - size / 2), 0, cam.width - size))
    v0 = int(np.clip(np.round(c[1] - size / 2), 0, cam.height - size))
    return u0, v0


def resample_points(rng: np.random.Generator, pts: np.ndarray, n: int) -> np.ndarray:
    """Uniform downsampling without replacement to n rows, or padding by repeating drawn rows."""
    if len(pts) == 0:
        return np.zeros((n, pts.shape[1]), pts.dtype)
    if len(pts) >= n:
        return pts[np.sort(rng.choice(len(pts), n, replace=False))]
    return np.concatenate([pts, pts[rng.integers(0, len(pts), n - len(pts))]])


def convex_pieces(gripper: Gripper) -> tuple[tuple[int, np.ndarray, np.ndarray, np.ndarray], ...]:
    """The gripper as convex pieces for point-in-part tests (gripper frame).

    Returns:
      tuple of (part index into PART_NAMES, (F, 3) outward face normals, (F,) offsets n.x of the
      faces, (V, 3) vertices); a point x is inside the piece iff all normals @ x - offsets <= 0.

    Raises:
      ValueError: if a connected component of a part is not convex (the test would be wrong).
    """
    out = []
    for i, (name, part) in enumerate(gripper.parts):
        for piece in part.split(only_watertight=False):
            if not piece.is_convex:
                raise ValueError(f"gripper part {name!r} has a non-convex piece: containment test needs convex pieces")
            n = np.asarray(piece.face_normals, np.float64)
            out.append((i, n, np.einsum("fj,fj->f", n, piece.triangles[:, 0]), np.asarray(piece.vertices)))
    return tuple(out)


def _bvh(mesh: trimesh.Trimesh) -> fcl.BVHModel:
    m = fcl.BVHModel()
    m.beginModel(len(mesh.vertices), len(mesh.faces))
    m.addSubModel(np.asarray(mesh.vertices, np.float64), np.asarray(mesh.faces, np.int32))
    m.endModel()
    return m


class SceneContext:
    """Everything built once per scene: I_s, FCL BVHs in a broad-phase manager, the gripper's BVHs.

    Args:
      scene: settled scene (must contain at least one mesh). cam: camera. gripper: gripper model.
      rng: optional generator for the camera noise model applied to I_s.
    """

    def __init__(self, scene: BinScene, cam: Camera, gripper: Gripper, g_caster: MeshRaycaster | None = None,
                 rng: np.random.Generator | None = None):
        if scene is None or len(scene.meshes) == 0 or sum(len(m.faces) for m in scene.meshes) == 0:
            raise ValueError("scene is empty: it needs at least one mesh with triangles")
        self.scene, self.cam, self.gripper = scene, cam, gripper
        self.T_w_c = cam.T_w_c_array
        self.T_c_w = np.linalg.inv(self.T_w_c)
        combined = scene.combined()
        self.z_scene = MeshRaycaster(combined).depth(self.T_c_w, pixel_rays(cam)).reshape(cam.height, cam.width)
        self.I_s = metres_to_raw(cam, self.z_scene, rng)
        self.g_caster = g_caster or MeshRaycaster(gripper.mesh)
        self._scene_objs = [fcl.CollisionObject(_bvh(m), fcl.Transform()) for m in scene.meshes]
        self.manager = fcl.DynamicAABBTreeCollisionManager()
        self.manager.registerObjects(self._scene_objs)
        self.manager.setup()
        self._g_all = fcl.CollisionObject(_bvh(gripper.mesh), fcl.Transform())
        self._g_parts = [fcl.CollisionObject(_bvh(p), fcl.Transform()) for _, p in gripper.parts]
        # containment (FCL's mesh-mesh test only sees crossing surfaces): per-mesh AABBs, one
        # vertex per connected surface of every scene mesh, and the gripper as convex pieces
        self._bounds = np.stack([m.bounds for m in scene.meshes])  # (M, 2, 3)
        self._reps = [np.stack([c.vertices[0] for c in m.split(only_watertight=False)]) for m in scene.meshes]
        self._pieces = convex_pieces(gripper)
        self._n_objects = len(scene.objects)
        if self._n_objects > 64:
            raise ValueError(f"scene has {self._n_objects} objects: the hit_objects bit mask holds at most 64")
        self._unseen = np.array([f in UNSEEN_FAMILIES for f in scene.families], bool)
        # visible surface points inside the bin (world frame): targets for pose sampling
        pts_c = depth_to_points(cam, self.I_s)
        pts_w = pts_c @ self.T_w_c[:3, :3].T + self.T_w_c[:3, 3]
        inside = (np.abs(pts_w[:, 0]) < BIN_INNER[0] / 2 - 0.02) & (np.abs(pts_w[:, 1]) < BIN_INNER[1] / 2 - 0.02)
        self.targets_w = pts_w[inside]

    def _collides(self, obj, T_w_g) -> bool:
        obj.setTransform(fcl.Transform(T_w_g[:3, :3], T_w_g[:3, 3]))
        data = fcl.CollisionData(request=fcl.CollisionRequest())
        self.manager.collide(obj, data, fcl.defaultCollisionCallback)
        return bool(data.result.is_collision)

    def in_collision(self, T_w_g) -> bool:
        """Whether the gripper at T_w_g intersects any true scene mesh (FCL, prebuilt BVHs)."""
        return self._collides(self._g_all, check_pose("T_w_g", T_w_g))

    def _candidates(self, T_w_g) -> np.ndarray:
        """Indices of scene meshes whose AABB overlaps the gripper's world AABB."""
        v = self.gripper.mesh.vertices @ T_w_g[:3, :3].T + T_w_g[:3, 3]
        lo, hi = v.min(axis=0), v.max(axis=0)
        b = self._bounds
        return np.flatnonzero(np.all((b[:, 0] <= hi) & (b[:, 1] >= lo), axis=1))

    def _containment(self, T_w_g, cand) -> tuple[int, list[int]]:
        """Gripper parts and scene meshes nested one inside the other, without crossing surfaces.

        With no crossing surfaces every closed surface lies wholly inside or wholly outside the
        other, so one vertex per surface decides: a gripper piece's vertex inside a scene mesh
        (ray parity, trimesh) or a scene surface's vertex inside a convex gripper piece.

        Returns:
          (parts bit mask, indices of the scene meshes involved).
        """
        mask, hits = 0, []
        T_g_w = np.linalg.inv(T_w_g)
        g_reps = np.stack([v[0] for _, _, _, v in self._pieces]) @ T_w_g[:3, :3].T + T_w_g[:3, 3]
        for k in cand:
            reps_g = self._reps[k] @ T_g_w[:3, :3].T + T_g_w[:3, 3]
            g_in = self.scene.meshes[k].contains(g_reps)
            m_in = [bool(np.any(np.all(reps_g @ n.T - d <= 0.0, axis=1))) for _, n, d, _ in self._pieces]
            bits = [i for (i, _, _, _), a, b in zip(self._pieces, g_in, m_in) if a or b]
            if bits:
                hits.append(int(k))
                for i in bits:
                    mask |= 1 << i
        return mask, hits

    def label(self, T_w_g) -> dict:
        """Label of the gripper at world pose T_w_g: FCL (prebuilt BVHs) plus containment.

        A collision is crossing surfaces (FCL) or one body wholly inside the other, either way
        round: a gripper part inside a scene mesh, or a scene mesh inside a gripper part.

        Returns:
          dict with collision (bool), parts_mask (int, bit i = gripper PART_NAMES[i] collides),
          fingertip_only (bool), min_distance (float, >= 0 [m]; 0 when colliding),
          contained (bool: colliding by containment only, FCL saw no crossing surfaces),
          hit_bin (bool: the bin or the table is hit), hit_objects (int, bit k = scene object k
          is hit), hit_seen / hit_unseen (bool: a hit object's family is a training / unseen one).
        """
        T_w_g = check_pose("T_w_g", T_w_g)
        hit = self._collides(self._g_all, T_w_g)
        mask, dist, contained = 0, 0.0, False
        cand = self._candidates(T_w_g)
        if hit:
            for i, obj in enumerate(self._g_parts):
                mask |= int(self._collides(obj, T_w_g)) << i
            req = fcl.CollisionRequest()
            hits = [int(k) for k in cand
                    if fcl.collide(self._g_all, self._scene_objs[k], req, fcl.CollisionResult())]
            c_mask, c_hits = self._containment(T_w_g, cand)
            mask |= c_mask
            hits = sorted(set(hits) | set(c_hits))
        else:
            mask, hits = self._containment(T_w_g, cand)
            contained = hit = bool(hits)
            if not hit:  # _collides has already placed _g_all at T_w_g
                ddata = fcl.DistanceData()
                self.manager.distance(self._g_all, ddata, fcl.defaultDistanceCallback)
                dist = max(float(ddata.result.min_distance), 0.0)
        objs = [k for k in hits if k < self._n_objects]
        return {"collision": hit, "parts_mask": mask,
                "fingertip_only": bool(hit and mask and (mask & ~TIP_BITS) == 0), "min_distance": dist,
                "contained": contained, "hit_bin": any(k >= self._n_objects for k in hits),
                "hit_objects": sum(1 << k for k in objs),
                "hit_seen": bool(any(not self._unseen[k] for k in objs)),
                "hit_unseen": bool(any(self._unseen[k] for k in objs))}

    def render_gripper_crop(self, T_c_g, u0: int, v0: int, size: int = CROP) -> np.ndarray:
        """I_g inside the crop window: (size, size) raw depth (no noise: the virtual camera).

        Rays are cast only inside the projected bounding box of the gripper's vertices (a convex
        hull of the mesh contains its image), the rest of the crop is "no return".
        """
        T_c_g = check_pose("T_c_g", T_c_g)
        p = self.gripper.mesh.vertices @ T_c_g[:3, :3].T + T_c_g[:3, 3]
        uv = project(self.cam, p)
        ua, va = np.maximum(np.floor(uv.min(axis=0)).astype(int) - 1, (u0, v0))
        ub, vb = np.minimum(np.ceil(uv.max(axis=0)).astype(int) + 1, (u0 + size - 1, v0 + size - 1))
        z = np.zeros((size, size))
        if ub >= ua and vb >= va:
            w, h = ub - ua + 1, vb - va + 1
            zz = self.g_caster.depth(T_c_g, pixel_rays(self.cam, ua, va, w, h)).reshape(h, w)
            z[va - v0:va - v0 + h, ua - u0:ua - u0 + w] = zz
        return metres_to_raw(self.cam, z)


def approach_rotation(rng: np.random.Generator, max_tilt: float) -> np.ndarray:
    """Random gripper orientation R_w_g: approach axis z_g within max_tilt [rad] of straight down."""
    yaw = rng.uniform(-np.pi, np.pi)
    tilt = max_tilt * np.sqrt(rng.uniform())
    az = rng.uniform(-np.pi, np.pi)
    a = np.array([np.sin(tilt) * np.cos(az), np.sin(tilt) * np.sin(az), -np.cos(tilt)])
    ref = np.array([np.cos(yaw), np.sin(yaw), 0.0])
    x = ref - a * (ref @ a)
    x /= np.linalg.norm(x)
    return np.stack([x, np.cross(a, x), a], axis=1)


def pose_to_vec(T) -> np.ndarray:
    """(4, 4) pose -> (7,) [position; quaternion (w, x, y, z), w >= 0]."""
    q = trimesh.transformations.quaternion_from_matrix(T)
    q = q * (1 if q[0] >= 0 else -1)
    return np.concatenate([T[:3, 3], q])


@dataclasses.dataclass(frozen=True)
class SampleConfig:
    """Per-sample settings. n_points: N of PC_c. n_points_gripper: N_g of the gripper cloud.
    max_tilt: max angle of the approach axis from vertical [rad]. crop: Delta_c window [px]."""

    n_points: int = 2048
    n_points_gripper: int = 512
    max_tilt: float = 0.35
    crop: int = CROP


def sample_pose(ctx: SceneContext, rng: np.random.Generator, category: str, cfg: SampleConfig,
                max_tries: int = 50) -> tuple[np.ndarray, tuple[int, int]]:
    """Draws a gripper pose of one category (see CATEGORIES) over a visible point of the bin.

    The contact offset s* along the approach axis is found by bisection on FCL collision checks
    (14 halvings, 0.03 mm); then free_far = s* + U(1, 10) cm, just_clear = s* + U(0.5, 5) mm,
    colliding = s* - U(0.5, 4) cm, graze = s* - U(0.5, 4) mm (mostly fingertip-only contacts).

    Returns:
      T_w_g (4, 4) world pose, (u0, v0) crop window.
    """
    for _ in range(max_tries):
        R = approach_rotation(rng, cfg.max_tilt)
        target = ctx.targets_w[rng.integers(len(ctx.targets_w))] if len(ctx.targets_w) else np.zeros(3)
        a = R[:, 2]

        def at(s):
            T = np.eye(4)
            T[:3, :3], T[:3, 3] = R, target - s * a
            return T

        lo, hi = -0.06, 0.25
        if ctx.in_collision(at(hi)):
            continue
        for _ in range(14):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if ctx.in_collision(at(mid)) else (lo, mid)
        s_star = hi
        off = {"free_far": rng.uniform(0.01, 0.10), "just_clear": rng.uniform(0.0005, 0.005),
               "colliding": -rng.uniform(0.005, 0.04), "graze": -rng.uniform(0.0005, 0.004)}[category]
        T_w_g = at(s_star + off)
        try:
            uv = crop_window(ctx.cam, ctx.T_c_w @ T_w_g, ctx.gripper, cfg.crop)
        except ValueError:
            continue
        return T_w_g, uv
    raise RuntimeError(f"no valid {category} pose found in {max_tries} tries")


def make_sample(ctx: SceneContext, T_w_g, rng: np.random.Generator, cfg: SampleConfig,
                uv: tuple[int, int] | None = None) -> dict:
    """One sample of D_depth and D_pointcloud (Eq. 4.3, 4.4) with its FCL label.

    Args:
      ctx: scene context. T_w_g: (4, 4) desired gripper pose eta_ee,d in the world frame.
      rng: generator for point resampling. cfg: sizes. uv: crop window (default: crop_window).

    Returns:
      dict of arrays: I_c, I_s, I_g (crop, crop) uint16 raw depth; pc (N, 4) float32 merged cloud
      [x, y, z, source] (camera frame, source 0 scene / 1 gripper); pc_gripper (N_g, 3) float32;
      crop_uv (2,) int16; pose (7,) world [p; quat wxyz]; T_c_g (4, 4); label fields.
    """
    T_w_g = check_pose("T_w_g", T_w_g)
    T_c_g = ctx.T_c_w @ T_w_g
    u0, v0 = crop_window(ctx.cam, T_c_g, ctx.gripper, cfg.crop) if uv is None else uv
    c = cfg.crop
    I_s = ctx.I_s[v0:v0 + c, u0:u0 + c]
    I_g = ctx.render_gripper_crop(T_c_g, u0, v0, c)
    I_c = compose_depth(I_s, I_g)
    pc_s = depth_to_points(ctx.cam, I_s, u0, v0)
    pc_g = depth_to_points(ctx.cam, I_g, u0, v0)
    merged = np.concatenate([np.c_[pc_s, np.zeros(len(pc_s))], np.c_[pc_g, np.ones(len(pc_g))]])
    lab = ctx.label(T_w_g)
    return {"I_c": I_c, "I_s": I_s, "I_g": I_g,
            "pc": resample_points(rng, merged, cfg.n_points).astype(np.float32),
            "pc_gripper": resample_points(rng, pc_g, cfg.n_points_gripper).astype(np.float32),
            "crop_uv": np.array([u0, v0], np.int16), "pose": pose_to_vec(T_w_g).astype(np.float32),
            "T_c_g": T_c_g.astype(np.float32), "collision": np.uint8(lab["collision"]),
            "parts_mask": np.uint8(lab["parts_mask"]), "fingertip_only": np.uint8(lab["fingertip_only"]),
            "min_distance": np.float32(lab["min_distance"]), "contained": np.uint8(lab["contained"]),
            "hit_bin": np.uint8(lab["hit_bin"]), "hit_objects": np.uint64(lab["hit_objects"]),
            "hit_seen": np.uint8(lab["hit_seen"]), "hit_unseen": np.uint8(lab["hit_unseen"])}
