"""Tests of the scene-depth residuals (jaxclutter.collision.residuals), the height-field checker and the
residual_pointnet model: a NumPy loop reference, closed forms on a flat scene, FCL labels on real samples."""

from __future__ import annotations

import json

import numpy as np
import pytest
from flax import nnx

from jaxclutter.collision import CATEGORIES, TRAIN_FAMILIES, Camera, SampleConfig, SceneContext, make_gripper, make_sample
from jaxclutter.collision import make_bin_scene, sample_pose
from jaxclutter.collision.baseline import heightfield_scorer
from jaxclutter.collision.models import make_model
from jaxclutter.collision.residuals import camera_intrinsics, depth_residuals, gripper_surface_points, heightfield_scores

CAM = Camera.d455()
K = (CAM.fx, CAM.fy, CAM.cx, CAM.cy)
# float32 transforms and projections against a float64 loop: well below a millimetre
RES_TOL_M = 1e-5


def _pose(p, yaw=0.0):
    """Gripper pose in the camera frame: approach axis along +z_c (looking away from the camera)."""
    c, s = np.cos(yaw), np.sin(yaw)
    T = np.eye(4)
    T[:3, :3] = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])
    T[:3, 3] = p
    return T


def _crop_for(T, pts):
    p = pts @ T[:3, :3].T + T[:3, 3]
    u = CAM.fx * p[:, 0] / p[:, 2] + CAM.cx
    v = CAM.fy * p[:, 1] / p[:, 2] + CAM.cy
    return np.array([int(np.floor((u.min() + u.max()) / 2)) - 78, int(np.floor((v.min() + v.max()) / 2)) - 78])


def test_surface_points_cover_every_part_and_are_deterministic():
    pts = gripper_surface_points(512)
    assert pts.shape == (512, 3) and pts.dtype == np.float32
    np.testing.assert_array_equal(pts, gripper_surface_points(512))
    g = make_gripper()
    for name, part in g.parts:  # every part (fingertips included) holds some of the points
        d = np.abs(part.nearest.signed_distance(pts.astype(np.float64)))
        assert np.sum(d < 1e-4) >= 5, name
    with pytest.raises(ValueError, match="positive integer"):
        gripper_surface_points(0)


def test_residuals_match_a_numpy_loop():
    rng = np.random.default_rng(0)
    pts = gripper_surface_points(64)
    B = 3
    Ts = np.stack([_pose([rng.uniform(-0.05, 0.05), rng.uniform(-0.05, 0.05), 0.8], rng.uniform(-3, 3))
                   for _ in range(B)])
    uv = np.stack([_crop_for(T, pts) for T in Ts])
    I_s = rng.integers(700, 950, (B, 156, 156)).astype(np.uint16)
    I_s[:, :10] = 0  # some pixels without a return
    r, valid = depth_residuals(I_s, Ts.astype(np.float32), uv, pts, K, patch=1)
    r, valid = np.asarray(r), np.asarray(valid)
    for b in range(B):
        for m in range(0, 64, 7):
            p = Ts[b, :3, :3] @ pts[m] + Ts[b, :3, 3]
            u0 = int(np.round(CAM.fx * p[0] / p[2] + CAM.cx)) - uv[b, 0]
            v0 = int(np.round(CAM.fy * p[1] / p[2] + CAM.cy)) - uv[b, 1]
            k = 0
            for dv in (-1, 0, 1):
                for du in (-1, 0, 1):
                    u, v = u0 + du, v0 + dv
                    ok = 0 <= u < 156 and 0 <= v < 156 and I_s[b, v, u] > 0
                    assert valid[b, m, k] == float(ok)
                    if ok:
                        assert abs(r[b, m, k] - (p[2] - I_s[b, v, u] / 1000.0)) < RES_TOL_M
                    k += 1


def test_heightfield_on_a_flat_scene_is_the_deepest_point_minus_the_floor():
    pts = gripper_surface_points(256)
    for depth_mm, gap in ((900, 0.005), (900, -0.003)):
        # the gripper's deepest point (largest z_c) sits gap in front of a flat surface at depth_mm
        z_tip = depth_mm / 1000.0 - gap
        T = _pose([0.0, 0.0, 0.0])
        T[2, 3] = z_tip - (pts @ T[:3, :3].T)[:, 2].max()
        uv = _crop_for(T, pts)
        I_s = np.full((1, 156, 156), depth_mm, np.uint16)
        s = float(np.asarray(heightfield_scores(I_s, T[None].astype(np.float32), uv[None], pts, K))[0])
        assert abs(s - (-gap)) < RES_TOL_M
    with pytest.raises(ValueError, match="T_c_g must have shape"):
        heightfield_scores(I_s, np.eye(4)[None, :3], uv[None], pts, K)


@pytest.mark.slow
def test_heightfield_agrees_with_fcl_labels_on_real_samples():
    rng = np.random.default_rng(5)
    ctx = SceneContext(make_bin_scene(rng, TRAIN_FAMILIES, n_objects=10, duration=1.0), CAM, make_gripper())
    scfg = SampleConfig()
    rows = []
    for k in range(48):
        T, uv = sample_pose(ctx, rng, CATEGORIES[k % 4], scfg)
        rows.append({**make_sample(ctx, T, rng, scfg, uv), "category": k % 4})
    arrays = {k: np.stack([r[k] for r in rows]) for k in ("I_s", "T_c_g", "crop_uv", "collision", "category")}
    scores, _ = heightfield_scorer(4096)
    pred = scores(arrays) > -0.00075
    y = arrays["collision"].astype(bool)
    far_or_deep = np.isin(arrays["category"], [CATEGORIES.index("free_far"), CATEGORIES.index("colliding")])
    assert np.mean(pred[far_or_deep] == y[far_or_deep]) >= 0.95  # measured: 0.99 on 6,000 training samples
    assert np.mean(pred == y) >= 0.85  # millimetre cases included; measured 0.96 on 6,000


def test_residual_pointnet_shapes_and_bad_inputs():
    rng = np.random.default_rng(2)
    pts = gripper_surface_points(2048)
    Ts = np.stack([_pose([0.0, 0.0, 0.8]), _pose([0.02, -0.01, 0.82], 1.0)]).astype(np.float32)
    batch = {"I_s": rng.integers(700, 950, (2, 156, 156)).astype(np.uint16), "T_c_g": Ts,
             "crop_uv": np.stack([_crop_for(T, pts) for T in Ts]).astype(np.int16)}
    model = make_model("residual_pointnet", nnx.Rngs(0), width=0.125)
    model.eval()
    y = np.asarray(nnx.jit(lambda m, x: m(x))(model, batch))
    assert y.shape == (2,) and np.all(np.isfinite(y))
    with pytest.raises(ValueError, match=r"I_s must have shape \(B, 156, 156\)"):
        model({**batch, "I_s": batch["I_s"][:, :150, :150]})
    with pytest.raises(ValueError, match="T_c_g must be"):
        model({**batch, "T_c_g": Ts[:1]})
    with pytest.raises(ValueError, match="must contain I_s, T_c_g and crop_uv"):
        model({k: v for k, v in batch.items() if k != "crop_uv"})


@pytest.mark.slow
def test_study_runs_end_to_end_with_the_heightfield_baseline(tmp_path):
    from jaxclutter.collision import DataConfig, StudyConfig, load_checker
    from jaxclutter.collision.experiment import run

    data = DataConfig(train_samples=120, unseen_samples=40, samples_per_scene=20, scenes_per_shard=4, workers=1)
    cfg = StudyConfig(models=("residual_pointnet",), data=data, checker_sizes="quick", epochs=1, width=0.125,
                      batches=(1, 8), timing_queries=8, heightfield_points=1024)
    m = run(cfg, tmp_path)
    res = json.loads((tmp_path / "study.json").read_text())
    h = res["heightfield"]
    assert set(h["splits"]) == {"train", "val", "test", "test_unseen"}
    assert -0.005 <= h["tolerance_m"] <= 0.005 and h["timing"]["us_per_query_best"] > 0
    # the geometric check beats the majority class on the held-out families (measured 0.98 at 1,000 samples)
    assert h["splits"]["test_unseen"]["accuracy"] > h["splits"]["test_unseen"]["majority_floor"] + 0.15
    assert h["safe"]["val"]["recall"] >= 0.99
    assert set(m["models"]) == {"residual_pointnet"} and "heightfield" in m["baselines"]
    # folders in the JSON are relative to it; the checker loads from the chapter's metrics.json
    on_disk = json.loads((tmp_path / "metrics.json").read_text())
    assert on_disk["checkpoints"] == res["checkpoints"] == {"residual_pointnet": "checkpoints/residual_pointnet"}
    assert res["datasets"] == {"train": "data/train", "test_unseen": "data/test_unseen"}
    assert on_disk["config"]["data"]["train_samples"] == 120 and "machine" in on_disk
    assert load_checker(tmp_path / "metrics.json").model == "residual_pointnet"
    assert (tmp_path / "report.html").is_file() and "residual_pointnet" in (tmp_path / "report.md").read_text()
    with pytest.raises(ValueError, match="config must be a DataConfig or a StudyConfig"):
        run(data.generation("train"), tmp_path)


def test_camera_intrinsics_of_the_dataset_camera_and_a_custom_one():
    assert camera_intrinsics() == (CAM.fx, CAM.fy, CAM.cx, CAM.cy) == K
    assert camera_intrinsics(Camera(fx=500.0, fy=510.0, cx=300.0, cy=200.0)) == (500.0, 510.0, 300.0, 200.0)
    with pytest.raises(TypeError, match="cam must be a jaxclutter.collision.Camera, got tuple"):
        camera_intrinsics(K)
