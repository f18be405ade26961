"""Geometric baselines: thesis Alg. 4.1 (scene point cloud -> ball-pivoting mesh -> FCL collision) and
the height-field check of :mod:`jaxclutter.collision.residuals` (the whole gripper surface against the
scene depth, no reconstruction; :func:`heightfield_study`).

PC_s is the back-projection (Eq. 4.1) of the I_s* crop of a sample; Open3D (the optional extra
``jaxclutter[collision-baseline]``; it needs the Debian package ``libusb-1.0-0``) estimates normals
oriented towards the camera and reconstructs M_s by ball pivoting; python-fcl then tests M_s against
the gripper mesh M_g at the sample's pose T_c_g and, when free, returns d_min. Host-side only.
"""

from __future__ import annotations

import time

import numpy as np

#: gripper surface points of the height-field checker (more points: finer fingertip coverage)
HEIGHTFIELD_POINTS = 8192


def open3d_available() -> bool:
    """Whether Open3D (the optional extra ``collision-baseline``) imports here."""
    try:
        import open3d  # noqa: F401
    except (ImportError, OSError):
        return False
    return True


def _open3d():
    """The Open3D module, or one ImportError that says how to install it."""
    try:
        import open3d
    except (ImportError, OSError) as e:
        raise ImportError("the Alg. 4.1 mesh baseline needs Open3D: pip install 'jaxclutter[collision-baseline]' "
                          f"(on Debian also apt-get install libusb-1.0-0); importing it failed with: {e}") from None
    return open3d


def reconstruct_mesh(points_c: np.ndarray, radii=(0.004, 0.008, 0.016), voxel: float | None = 0.003):
    """Ball-pivoting mesh (trimesh.Trimesh) of a camera-frame point cloud (M, 3) [m].

    Args:
      points_c: scene points in the camera frame [m]. radii: ball radii [m].
      voxel: voxel down-sampling size [m] before the reconstruction (None: all points).

    Raises:
      ImportError: without Open3D (the optional extra ``collision-baseline``).
      ValueError: for fewer than 3 points or a wrong shape.
    """
    import trimesh

    points_c = np.asarray(points_c, np.float64)
    if points_c.ndim != 2 or points_c.shape[1] != 3 or len(points_c) < 3:
        raise ValueError(f"points_c must be (M >= 3, 3), got shape {points_c.shape}")
    o3d = _open3d()
    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points_c))
    if voxel:
        pcd = pcd.voxel_down_sample(voxel)
    pcd.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=4 * max(radii), max_nn=30))
    pcd.orient_normals_towards_camera_location(np.zeros(3))
    mesh = o3d.geometry.TriangleMesh.create_from_point_cloud_ball_pivoting(pcd, o3d.utility.DoubleVector(list(radii)))
    return trimesh.Trimesh(np.asarray(mesh.vertices), np.asarray(mesh.triangles), process=False)


def mesh_check(cam, gripper, I_s: np.ndarray, crop_uv, T_c_g: np.ndarray, **kw) -> dict:
    """Alg. 4.1 for one sample: returns collision, d_min [m], reconstruct_s, check_s [s], faces."""
    import fcl

    from jaxclutter.collision.camera import depth_to_points

    t0 = time.perf_counter()
    mesh = reconstruct_mesh(depth_to_points(cam, I_s, int(crop_uv[0]), int(crop_uv[1])), **kw)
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


def evaluate_mesh_baseline(data_dir, n: int = 50, seed: int = 0) -> dict:
    """Alg. 4.1 on n random samples of a dataset folder: accuracy vs the true labels and times."""
    from jaxclutter.collision.camera import Camera
    from jaxclutter.collision.checkers import evaluate_scores
    from jaxclutter.collision.dataset import load_collision_dataset
    from jaxclutter.collision.gripper import make_gripper

    a = load_collision_dataset(data_dir, keys=("I_s", "crop_uv", "T_c_g", "collision", "category"))
    idx = np.sort(np.random.default_rng(seed).choice(len(a["collision"]), min(n, len(a["collision"])), replace=False))
    cam, g = Camera.d455(), make_gripper()
    rows = [mesh_check(cam, g, a["I_s"][i], a["crop_uv"][i], a["T_c_g"][i]) for i in idx]
    pred = np.array([r["collision"] for r in rows], float)
    m = evaluate_scores(a["collision"][idx], pred, a["category"][idx])
    m.update(reconstruct_s_median=float(np.median([r["reconstruct_s"] for r in rows])),
             check_s_median=float(np.median([r["check_s"] for r in rows])),
             faces_median=float(np.median([r["faces"] for r in rows])))
    return m


def heightfield_scorer(n_surface: int = HEIGHTFIELD_POINTS, intrinsics: tuple | None = None,
                       depth_scale: float = 1000.0, chunk: int = 1024):
    """``fn(arrays) -> (B,) height-field scores [m]`` (jitted, chunked) and the jitted batch function.

    Args:
      n_surface: gripper surface points. intrinsics: (fx, fy, cx, cy) (default: Camera.d455()).
      depth_scale: raw units per metre. chunk: samples per device call.
    """
    import jax

    from jaxclutter.collision.residuals import camera_intrinsics, gripper_surface_points, heightfield_scores

    intrinsics = camera_intrinsics() if intrinsics is None else tuple(intrinsics)
    pts = gripper_surface_points(n_surface)
    batch_fn = jax.jit(lambda I_s, T, uv: heightfield_scores(I_s, T, uv, pts, intrinsics, depth_scale))

    def scores(arrays: dict, idx: np.ndarray | None = None) -> np.ndarray:
        n = len(arrays["I_s"]) if idx is None else len(idx)
        out = []
        for a in range(0, n, chunk):
            sel = slice(a, a + chunk) if idx is None else idx[a:a + chunk]
            out.append(np.asarray(batch_fn(arrays["I_s"][sel], arrays["T_c_g"][sel], arrays["crop_uv"][sel])))
        return np.concatenate(out) if out else np.zeros(0, np.float32)

    return scores, batch_fn


def heightfield_study(arrays: dict, split: dict, unseen: dict, queries: dict | None = None,
                      batches: tuple = (1, 256, 1024), n_surface: int = HEIGHTFIELD_POINTS) -> dict:
    """The height-field checker evaluated like the learned ones (tolerances chosen on validation only).

    Args:
      arrays: train-dataset arrays with I_s, T_c_g, crop_uv, collision, category. split: scene-grouped
        train / val / test indices. unseen: the test_unseen arrays. queries: fresh timing queries (the
        study's, answered by FCL in the same run) or None. batches: batch sizes timed. n_surface: points.

    Returns:
      dict: tolerance (max validation accuracy) and safe tolerance (validation recall >= 0.99) [m],
      metrics per split at each (checkers.evaluate_scores), timing per batch size.
    """
    from jaxclutter.collision.checkers import evaluate_scores
    from jaxclutter.utils.bench import time_per_query

    for k in ("I_s", "T_c_g", "crop_uv", "collision"):
        if k not in arrays or k not in unseen:
            raise ValueError(f"the height-field study needs dataset key {k!r} in both datasets")
    t0 = time.perf_counter()
    scores, batch_fn = heightfield_scorer(n_surface)
    sc = {s: scores(arrays, split[s]) for s in ("train", "val", "test")}
    sc["test_unseen"] = scores(unseen)
    score_s = time.perf_counter() - t0
    y = {s: np.asarray(arrays["collision"])[split[s]] for s in ("train", "val", "test")}
    y["test_unseen"] = np.asarray(unseen["collision"])
    cat = {s: np.asarray(arrays["category"])[split[s]] for s in ("train", "val", "test")}
    cat["test_unseen"] = np.asarray(unseen["category"])
    grid = np.arange(-0.005, 0.005 + 1e-9, 0.00025)
    acc = [np.mean((sc["val"] > t) == y["val"]) for t in grid]
    tol = float(grid[int(np.argmax(acc))])
    pos = np.sort(sc["val"][y["val"] == 1])
    safe = float(pos[int(np.floor(0.01 * len(pos)))] - 1e-9) if len(pos) else tol  # >= 99 % of colliding above
    # evaluate_scores thresholds at 0.5: it is given the 0/1 decisions "score above the tolerance"
    out = {"n_surface": int(n_surface), "tolerance_m": tol, "safe_tolerance_m": safe, "score_seconds": score_s,
           "splits": {s: evaluate_scores(y[s], (sc[s] > tol).astype(float), cat[s]) for s in sc},
           "safe": {s: evaluate_scores(y[s], (sc[s] > safe).astype(float)) for s in sc}}
    if queries is not None:
        keys = ("I_s", "T_c_g", "crop_uv")
        out["timing"] = time_per_query(lambda x: batch_fn(*(x[k] for k in keys)), (),
                                       {k: queries[k] for k in keys}, batches)
        q = np.asarray(batch_fn(*(queries[k] for k in keys)))
        out["timing_queries"] = evaluate_scores(queries["collision"], (q > tol).astype(float), queries.get("category"))
    return out
