"""Geometric baseline, thesis Alg. 4.1: scene point cloud -> ball-pivoting mesh -> FCL collision.

PC_s is the back-projection (Eq. 4.1) of the I_s* crop of a sample; Open3D (the optional extra
``jaxclutter[collision-baseline]``; it needs the Debian package ``libusb-1.0-0``) estimates normals
oriented towards the camera and reconstructs M_s by ball pivoting; python-fcl then tests M_s against
the gripper mesh M_g at the sample's pose T_c_g and, when free, returns d_min. Host-side only.
"""

from __future__ import annotations

import time

import numpy as np


def open3d_available() -> bool:
    try:
        import open3d  # noqa: F401
    except (ImportError, OSError):
        return False
    return True


def reconstruct(points_c: np.ndarray, radii=(0.004, 0.008, 0.016), voxel: float | None = 0.003):
    """Ball-pivoting mesh (trimesh.Trimesh) of a camera-frame point cloud (M, 3) [m].

    Args:
      points_c: scene points in the camera frame [m]. radii: ball radii [m].
      voxel: voxel down-sampling size [m] before the reconstruction (None: all points).

    Raises:
      ImportError: without Open3D (the optional extra ``collision-baseline``).
      ValueError: for fewer than 3 points or a wrong shape.
    """
    import open3d as o3d
    import trimesh

    points_c = np.asarray(points_c, np.float64)
    if points_c.ndim != 2 or points_c.shape[1] != 3 or len(points_c) < 3:
        raise ValueError(f"points_c must be (M >= 3, 3), got shape {points_c.shape}")
    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points_c))
    if voxel:
        pcd = pcd.voxel_down_sample(voxel)
    pcd.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=4 * max(radii), max_nn=30))
    pcd.orient_normals_towards_camera_location(np.zeros(3))
    mesh = o3d.geometry.TriangleMesh.create_from_point_cloud_ball_pivoting(pcd, o3d.utility.DoubleVector(list(radii)))
    return trimesh.Trimesh(np.asarray(mesh.vertices), np.asarray(mesh.triangles), process=False)


def check(cam, gripper, I_s: np.ndarray, crop_uv, T_c_g: np.ndarray, **kw) -> dict:
    """Alg. 4.1 for one sample: returns collision, d_min [m], reconstruct_s, check_s [s], faces."""
    import fcl

    from jaxclutter.collision.camera import depth_to_points

    t0 = time.perf_counter()
    mesh = reconstruct(depth_to_points(cam, I_s, int(crop_uv[0]), int(crop_uv[1])), **kw)
    t1 = time.perf_counter()
    if len(mesh.faces) == 0:
        return {"collision": False, "min_distance": float("inf"), "reconstruct_s": t1 - t0, "check_s": 0.0, "faces": 0}

    def obj(m, T):
        b = fcl.BVHModel()
        b.beginModel(len(m.vertices), len(m.faces))
        b.addSubModel(np.asarray(m.vertices, np.float64), np.asarray(m.faces, np.int32))
        b.endModel()
        T = np.asarray(T, np.float64)
        return fcl.CollisionObject(b, fcl.Transform(T[:3, :3], T[:3, 3]))

    s, g = obj(mesh, np.eye(4)), obj(gripper.mesh, T_c_g)
    hit = fcl.collide(s, g, fcl.CollisionRequest(), fcl.CollisionResult()) > 0
    d = 0.0
    if not hit:
        res = fcl.DistanceResult()
        d = max(float(fcl.distance(s, g, fcl.DistanceRequest(), res)), 0.0)
    return {"collision": bool(hit), "min_distance": d, "reconstruct_s": t1 - t0,
            "check_s": time.perf_counter() - t1, "faces": int(len(mesh.faces))}


def evaluate_baseline(data_dir, n: int = 50, seed: int = 0) -> dict:
    """Alg. 4.1 on n random samples of a dataset folder: accuracy vs the true labels and times."""
    from jaxclutter.collision.camera import Camera
    from jaxclutter.collision.checkers import evaluate_scores
    from jaxclutter.collision.dataset import load_dataset
    from jaxclutter.collision.gripper import make_gripper

    a = load_dataset(data_dir, keys=("I_s", "crop_uv", "T_c_g", "collision", "category"))
    idx = np.sort(np.random.default_rng(seed).choice(len(a["collision"]), min(n, len(a["collision"])), replace=False))
    cam, g = Camera.d455(), make_gripper()
    rows = [check(cam, g, a["I_s"][i], a["crop_uv"][i], a["T_c_g"][i]) for i in idx]
    pred = np.array([r["collision"] for r in rows], float)
    m = evaluate_scores(a["collision"][idx], pred, a["category"][idx])
    m.update(reconstruct_s_median=float(np.median([r["reconstruct_s"] for r in rows])),
             check_s_median=float(np.median([r["check_s"] for r in rows])),
             faces_median=float(np.median([r["faces"] for r in rows])))
    return m
