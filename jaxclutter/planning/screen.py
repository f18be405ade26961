"""A learned screen of the oracle's candidate grasps: the chapter-4 checker in the planning loop.

The thesis motivates chapter 4 by the cost of the motion planner's checks in clutter. Here a learned
checker of :mod:`jaxclutter.collision` looks at each candidate grasp of a feasibility query before the
oracle plans it, with the inputs that checker family reads: the depth of the shelf seen by a camera
(:func:`shelf_camera`: in front of the shelf, under its ceiling, looking in and down) and the gripper of
chapter 4 (:func:`~jaxclutter.collision.make_gripper`) placed at the candidate, as the 156 x 156 crops
I_s*, I_g* (Eq. 4.2-4.3, :func:`~jaxclutter.collision.crop_window`), read by the point-cloud checkers as
the merged cloud back-projected from them (Eq. 4.1). A candidate it scores at or above
its threshold is dropped; the others go on to the full check (RRT, STPIK, MuJoCo), so an answer the
screen lets through is still confirmed by MuJoCo: a screen can make a feasible query infeasible (a
wrong rejection, counted by the experiment), never the reverse.

What the checker predicts is not a gripper contact: the oracle's early rejection has already kept only
grasps whose hand is free at the pre-grasp and the grasp. Its label (:func:`grasp_labels`) is the full
check's verdict on the candidate, 1 when every attempt the oracle made on that grasp failed, 0 when one
passed, from the oracle's own attempt log on training scenes (seeds of the caller's choosing, disjoint
from the benchmarked ones).

Depth of a scene with any subset of bottles present: the shelf and each bottle are rendered once per
scene (embree, :class:`~jaxclutter.collision.MeshRaycaster`) and composed per query by the pixel-wise
nearest return (Eq. 4.2's Pi over several surfaces), exact for opaque surfaces.
"""

from __future__ import annotations

import dataclasses
from typing import Callable

import numpy as np

from jaxclutter.collision.camera import Camera, depth_to_points, metres_to_raw, pixel_rays
from jaxclutter.collision.gripper import make_gripper
from jaxclutter.collision.render import MeshRaycaster
from jaxclutter.collision.samples import CROP, crop_window, render_mesh_crop, resample_points
from jaxclutter.planning import motion as mo
from jaxclutter.planning.scene import Scene, Shelf
from jaxclutter.planning.stpik import grasp_rotation

INPUT_KEYS = ("I_s", "I_g", "T_c_g", "crop_uv", "pc")
"""The sample arrays :meth:`ShelfDepth.inputs` returns (those of the chapter-4 datasets)."""

N_POINTS = 512
"""Rows of the merged point cloud PC_c of a candidate (:func:`point_cloud`)."""


def point_cloud(cam: Camera, I_s: np.ndarray, I_g: np.ndarray, crop_uv, n: int = N_POINTS, seed: int = 0) -> np.ndarray:
    """PC_c of Eq. (4.1)/(4.4) from the crops: (n, 4) float32 [x, y, z, source] in the camera frame [m]
    (source 0: scene I_s*, 1: gripper I_g*), resampled to n rows with a fixed seed (deterministic)."""
    u0, v0 = int(crop_uv[0]), int(crop_uv[1])
    pc_s, pc_g = depth_to_points(cam, I_s, u0, v0), depth_to_points(cam, I_g, u0, v0)
    merged = np.concatenate([np.c_[pc_s, np.zeros(len(pc_s))], np.c_[pc_g, np.ones(len(pc_g))]])
    return resample_points(np.random.default_rng(seed), merged, n).astype(np.float32)


def shelf_camera(shelf: Shelf, *, width: int = 320, height: int = 240, f: float = 133.0) -> Camera:
    """The screen's depth camera: in front of the shelf's centre, just under its ceiling, looking at
    the middle of the top board (about 30 degrees down), so it sees the bottles' tops and fronts.

    Args:
      shelf: the cabinet. width, height: image size [px]. f: focal length [px] (a wide view, so a
        156 px crop holds the gripper and the bottles around it).
    """
    s = shelf
    eye = np.array([0.0, s.front_y - 0.30, s.top_z + s.clearance - 0.02])
    look = np.array([0.0, s.front_y + 0.5 * s.depth, s.top_z])
    z = (look - eye) / np.linalg.norm(look - eye)
    x = np.cross(z, [0.0, 0.0, 1.0])
    x /= np.linalg.norm(x)
    T = np.eye(4)
    T[:3, :3] = np.column_stack([x, np.cross(z, x), z])
    T[:3, 3] = eye
    return Camera(width=width, height=height, fx=f, fy=f, cx=width / 2, cy=height / 2,
                  T_w_c=tuple(tuple(float(v) for v in row) for row in T))


def gripper_pose(g: mo.Grasp) -> np.ndarray:
    """(4, 4) world pose of the chapter-4 gripper at a candidate grasp: TCP at the grasp point, z_g
    along the approach, x_g (the closing direction) the EE's y axis (:func:`grasp_rotation`)."""
    R = grasp_rotation(g.yaw if g.kind == "top" else g.grasp[2], g.pitch)
    T = np.eye(4)
    T[:3, :3] = np.column_stack([R[:, 1], -R[:, 0], R[:, 2]])
    T[:3, 3] = [g.grasp[0], g.grasp[1], g.z]
    return T


class ShelfDepth:
    """Depth images of one scene from :func:`shelf_camera`, for any set of bottles present.

    Attributes:
      cam: the camera. z_shelf: (H, W) depth of the cabinet alone [m] (0 = no return). z_obj:
      (N_o+1, H, W) depth of each bottle alone [m].
    """

    def __init__(self, scene: Scene, cam: Camera | None = None):
        import trimesh

        self.scene = scene
        self.cam = shelf_camera(scene.shelf) if cam is None else cam
        T_c_w = np.linalg.inv(self.cam.T_w_c_array)
        rays = pixel_rays(self.cam)
        hw = (self.cam.height, self.cam.width)
        boxes = [trimesh.creation.box(extents=2 * h, transform=trimesh.transformations.translation_matrix(c))
                 for _, c, h in scene.shelf.boxes()]
        self.z_shelf = MeshRaycaster(trimesh.util.concatenate(boxes)).depth(T_c_w, rays).reshape(hw)
        s = scene.shelf
        bottle = MeshRaycaster(trimesh.creation.cylinder(radius=scene.radius, height=s.bottle_height, sections=32))
        zc = s.top_z + 0.5 * s.bottle_height
        side = max(hw)
        z_obj = []
        for x, y in scene.world_xy():  # each bottle only inside its own projection
            T_c_b = T_c_w @ trimesh.transformations.translation_matrix([x, y, zc])
            z_obj.append(render_mesh_crop(self.cam, bottle, T_c_b, 0, 0, side)[:hw[0], :hw[1]] / self.cam.depth_scale)
        self.z_obj = np.stack(z_obj)
        self.gripper = make_gripper()
        self.g_caster = MeshRaycaster(self.gripper.mesh)
        self.T_c_w = T_c_w

    def depth(self, present: np.ndarray) -> np.ndarray:
        """(H, W) raw depth (uint16) of the cabinet with the bottles ``present`` (N_o+1,) bool."""
        present = np.asarray(present, bool)
        if present.shape != (self.scene.n_objects,):
            raise ValueError(f"present must be a ({self.scene.n_objects},) bool mask, got shape {present.shape}")
        z = np.concatenate([self.z_shelf[None], self.z_obj[present]])
        z = np.where(z > 0, z, np.inf).min(axis=0)
        return metres_to_raw(self.cam, np.where(np.isfinite(z), z, 0.0))

    def inputs(self, present: np.ndarray, grasps: list[mo.Grasp]) -> dict[str, np.ndarray]:
        """The checker's batch for candidate grasps with the bottles ``present``: I_s, I_g (G, 156, 156)
        uint16 raw depth crops, T_c_g (G, 4, 4) float32, crop_uv (G, 2) int16, pc (G, N_POINTS, 4) float32."""
        I = self.depth(present)
        out = {k: [] for k in INPUT_KEYS}
        for g in grasps:
            T_c_g = self.T_c_w @ gripper_pose(g)
            u0, v0 = crop_window(self.cam, T_c_g, self.gripper, CROP)
            out["I_s"].append(I[v0:v0 + CROP, u0:u0 + CROP])
            out["I_g"].append(render_mesh_crop(self.cam, self.g_caster, T_c_g, u0, v0, CROP))
            out["T_c_g"].append(T_c_g.astype(np.float32))
            out["crop_uv"].append(np.array([u0, v0], np.int16))
            out["pc"].append(point_cloud(self.cam, out["I_s"][-1], out["I_g"][-1], (u0, v0)))
        if not grasps:
            return {"I_s": np.zeros((0, CROP, CROP), np.uint16), "I_g": np.zeros((0, CROP, CROP), np.uint16),
                    "T_c_g": np.zeros((0, 4, 4), np.float32), "crop_uv": np.zeros((0, 2), np.int16),
                    "pc": np.zeros((0, N_POINTS, 4), np.float32)}
        return {k: np.stack(v) for k, v in out.items()}


@dataclasses.dataclass
class ScreenStats:
    """What a screen did: candidates scored, rejected, calls and seconds spent (rendering + checker)."""

    scored: int = 0
    rejected: int = 0
    calls: int = 0
    time_s: float = 0.0
    emptied: int = 0
    """Queries whose every candidate it rejected (answered infeasible without planning)."""


class LearnedScreen:
    """``screen(planner, relocated, obj, grasps) -> grasps``: keeps the grasps the checker scores
    below ``threshold`` (the probability that the full check rejects them), for :attr:`Planner.screen`.

    Args:
      checker: ``checker(batch) -> (B,) probabilities`` (e.g. :func:`jaxclutter.collision.load_checker`
        of a model trained on :func:`grasp_labels`), reading keys of :data:`INPUT_KEYS`.
      threshold: probability at or above which a candidate is dropped, in (0, 1].
      log: None, or a list that every scored candidate appends to: (relocated, obj, grasp, probability).
    """

    def __init__(self, checker: Callable[[dict], np.ndarray], threshold: float, *, log: list | None = None):
        if not (isinstance(threshold, (int, float)) and 0.0 < threshold <= 1.0):
            raise ValueError(f"threshold must be a probability in (0, 1], got {threshold!r}")
        self.checker, self.threshold, self.log = checker, float(threshold), log
        self.stats = ScreenStats()
        self._depth: ShelfDepth | None = None

    def scores(self, planner, relocated: frozenset, obj: int, grasps: list[mo.Grasp]) -> np.ndarray:
        """(G,) probabilities that the full check rejects each candidate grasp."""
        if self._depth is None or self._depth.scene is not planner.scene:
            self._depth = ShelfDepth(planner.scene)
        if not grasps:
            return np.zeros(0)
        return np.asarray(self.checker(self._depth.inputs(planner.present(relocated, obj), grasps)), float)

    def __call__(self, planner, relocated: frozenset, obj: int, grasps: list[mo.Grasp]) -> list[mo.Grasp]:
        import time

        t0 = time.perf_counter()
        p = self.scores(planner, relocated, obj, grasps)
        keep = [g for g, pk in zip(grasps, p) if pk < self.threshold]
        st = self.stats
        st.calls += 1
        st.scored += len(grasps)
        st.rejected += len(grasps) - len(keep)
        st.emptied += bool(grasps) and not keep
        st.time_s += time.perf_counter() - t0
        if self.log is not None:
            self.log.extend((relocated, obj, g, float(pk)) for g, pk in zip(grasps, p))
        return keep


def grasp_labels(attempt_log: list) -> list[tuple[frozenset, int, mo.Grasp, int]]:
    """Per (relocated, obj, grasp) of an oracle's attempt log (:attr:`Planner.attempt_log`): 1 when every
    attempt on that grasp failed the full check, 0 when one passed (first-seen order)."""
    out: dict[tuple, list] = {}
    for rel, obj, g, passed in attempt_log:
        k = (rel, obj, id(g))
        if k not in out:
            out[k] = [rel, obj, g, 1]
        if passed:
            out[k][3] = 0
    return [tuple(v) for v in out.values()]


def random_queries(scene: Scene, n: int, rng: np.random.Generator, max_relocated: int | None = None,
                   planner=None, max_draws: int = 100_000) -> list[tuple[frozenset, int]]:
    """n random distinct (relocated, obj) queries: a relocated set of uniformly drawn size 0..max_relocated
    (obstacles only; default half of them), then an object outside it (an obstacle or the target).

    With ``planner`` (:class:`~jaxclutter.planning.oracle.Planner`) only queries that go on to the
    planner's attempts are kept (:func:`attempted_grasps`): those a screen would see.
    """
    n_o = scene.n_obstacles
    top = n_o // 2 if max_relocated is None else min(int(max_relocated), n_o)
    out: dict = {}
    for _ in range(int(max_draws)):
        if len(out) >= n:
            break
        rel = frozenset(int(i) for i in rng.permutation(n_o)[:rng.integers(0, top + 1)])
        rest = [o for o in range(scene.n_objects) if o not in rel]
        q = (rel, int(rng.choice(rest)))
        if q in out:
            continue
        if planner is not None and not attempted_grasps(planner, *q):
            continue
        out[q] = None
    return list(out)


def attempted_grasps(planner, relocated: frozenset, obj: int) -> list[mo.Grasp]:
    """The candidate grasps a query of ``planner`` goes on to attempt, as :meth:`Planner.plan_many` picks
    them before its screen: they pass the early rejection, are kinematically reachable, and no cached
    relocation-independent route answers the query ([] when one does)."""
    ok = planner.reachable_grasps(obj)
    index = {id(g): k for k, g in enumerate(planner.grasps(obj))}
    grasps = [g for g in planner.candidates(relocated, obj) if ok[index[id(g)]]]
    if not grasps or planner.fixed_plan(relocated, obj, grasps) is not None:
        return []
    return grasps


def screen_dataset(scene: Scene, n_queries: int, rng: np.random.Generator, *, seed: int = 0) -> dict[str, np.ndarray]:
    """Training samples of the screen from one scene: every candidate grasp the oracle attempted on
    ``n_queries`` random queries that pass its early rejection (:func:`random_queries`), with
    :data:`INPUT_KEYS` and ``collision`` (1: the full check rejected it, :func:`grasp_labels`).

    Args:
      scene: a training scene (not one that will be benchmarked). n_queries: queries asked.
      rng: draws the queries. seed: the oracle's seed.

    Returns:
      dict of arrays with leading axis S (samples): INPUT_KEYS, ``collision`` (S,) uint8, ``obj`` (S,)
      int16, ``n_relocated`` (S,) int16.
    """
    from jaxclutter.planning.oracle import feasibility_oracle

    orc = feasibility_oracle(scene, seed=seed, monotone=False)
    orc.planner.attempt_log = log = []
    for rel, obj in random_queries(scene, n_queries, rng, planner=orc.planner):
        orc(rel, obj)
    labels = grasp_labels(log)
    depth = ShelfDepth(scene)
    rows = [depth.inputs(orc.planner.present(rel, obj), [g]) for rel, obj, g, _ in labels]
    out = {k: (np.concatenate([r[k] for r in rows]) if rows else depth.inputs(np.ones(scene.n_objects, bool), [])[k])
           for k in INPUT_KEYS}
    out["collision"] = np.array([y for *_, y in labels], np.uint8)
    out["obj"] = np.array([o for _, o, _, _ in labels], np.int16)
    out["n_relocated"] = np.array([len(r) for r, _, _, _ in labels], np.int16)
    return out
