"""Tests of jaxclutter.collision (thesis ch. 4.1-4.3) against closed forms, NumPy references and
trimesh's own collision manager."""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import subprocess
import sys

import numpy as np
import pytest
import trimesh

from jaxclutter.collision import (
    CATEGORIES,
    UNSEEN_FAMILIES,
    TRAIN_FAMILIES,
    Camera,
    DataConfig,
    GenerationConfig,
    MeshRaycaster,
    SampleConfig,
    BinScene,
    SceneContext,
    backproject,
    compose_depth,
    crop_window,
    depth_to_points,
    generate,
    generate_shard,
    load_collision_dataset,
    metres_to_raw,
    make_gripper,
    make_sample,
    make_bin_scene,
    pixel_rays,
    read_shard,
    sample_pose,
)
from jaxclutter.collision.scene import make_bin

# embree intersects in float32: ~1e-7 relative at 1 m, so 1e-5 m is loose but well below 1 mm
RENDER_TOL_M = 1e-5
# FCL and trimesh wrap the same FCL distance code; their results agree to float64 rounding
DIST_TOL_M = 1e-6


@pytest.fixture(scope="module")
def cam():
    return Camera.d455()


@pytest.fixture(scope="module")
def gripper():
    return make_gripper()


@pytest.fixture(scope="module")
def ctx(cam, gripper):
    rng = np.random.default_rng(123)
    return SceneContext(make_bin_scene(rng, TRAIN_FAMILIES, n_objects=10, duration=1.0), cam, gripper)


def _box_scene(center, extents):
    box = trimesh.creation.box(extents, trimesh.transformations.translation_matrix(center))
    return BinScene(objects=(box,), families=("box",), poses=np.eye(4)[None], static=make_bin())


def _top_down(p):
    T = np.eye(4)
    T[:3, :3] = np.diag([1.0, -1.0, -1.0])  # approach axis z_g pointing down (-z world)
    T[:3, 3] = p
    return T


def test_backprojection_matches_hand_computed_pixel():
    cam = Camera(fx=400.0, fy=500.0, cx=320.0, cy=240.0, depth_scale=1000.0)
    # Eq. (4.1) by hand: z = 1500/1000 = 1.5; x = (420-320)*1.5/400 = 0.375; y = (140-240)*1.5/500 = -0.3
    np.testing.assert_allclose(backproject(cam, 1500.0, 420.0, 140.0), [0.375, -0.3, 1.5], rtol=0, atol=1e-12)
    img = np.zeros((4, 5), np.uint16)
    img[2, 3] = 1500
    pts = depth_to_points(cam, img, u0=417, v0=138)  # pixel (3, 2) of the window = (420, 140)
    np.testing.assert_allclose(pts, [[0.375, -0.3, 1.5]], atol=1e-12)


def test_render_matches_closed_form_planes(cam):
    # Horizontal plate 0.8 m in front of the camera: every ray's depth is 0.8 m.
    plate = trimesh.creation.box((5.0, 5.0, 0.01), trimesh.transformations.translation_matrix([0, 0, 0.805]))
    rc = MeshRaycaster(plate)
    dirs = pixel_rays(cam, 100, 50, 64, 48)
    np.testing.assert_allclose(rc.depth(np.eye(4), dirs), 0.8, atol=RENDER_TOL_M)
    # Tilted plane n . p = c: depth along a unit-z ray is c / (n . d).
    R = trimesh.transformations.rotation_matrix(0.4, [1, 0, 0])[:3, :3]
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, [0, 0, 1.0]
    z = MeshRaycaster(trimesh.creation.box((6.0, 6.0, 1e-4))).depth(T, dirs)
    n = R[:, 2]
    c = n @ [0, 0, 1.0] - 0.5e-4  # the camera-side face of the 0.1 mm thick plate
    np.testing.assert_allclose(z, c / (dirs @ n), atol=RENDER_TOL_M)


def test_compose_is_pixelwise_min_over_valid_returns():
    rng = np.random.default_rng(0)
    I_s = rng.integers(0, 1000, (30, 40)).astype(np.uint16)
    I_g = rng.integers(0, 1000, (30, 40)).astype(np.uint16)
    I_s[rng.random(I_s.shape) < 0.2] = 0
    I_g[rng.random(I_g.shape) < 0.5] = 0
    ref = np.zeros_like(I_s)
    for idx in np.ndindex(I_s.shape):
        vals = [v for v in (int(I_s[idx]), int(I_g[idx])) if v > 0]
        ref[idx] = min(vals) if vals else 0
    np.testing.assert_array_equal(compose_depth(I_s, I_g), ref)
    import jax.numpy as jnp

    np.testing.assert_array_equal(np.asarray(compose_depth(jnp.asarray(I_s), jnp.asarray(I_g))), ref)


def test_crop_contains_whole_gripper(ctx, cam, gripper):
    rng = np.random.default_rng(1)
    cfg = SampleConfig()
    full_caster = MeshRaycaster(gripper.mesh)
    dirs = pixel_rays(cam)
    for k in range(8):
        T_w_g, (u0, v0) = sample_pose(ctx, rng, CATEGORIES[k % 4], cfg)
        T_c_g = ctx.T_c_w @ T_w_g
        full = full_caster.depth(T_c_g, dirs).reshape(cam.height, cam.width)
        assert (full > 0).sum() > 100
        inside = np.zeros_like(full, bool)
        inside[v0:v0 + cfg.crop, u0:u0 + cfg.crop] = True
        assert not np.any((full > 0) & ~inside), "gripper pixels outside the crop"
        crop = ctx.render_gripper_crop(T_c_g, u0, v0)
        np.testing.assert_array_equal(crop > 0, full[v0:v0 + cfg.crop, u0:u0 + cfg.crop] > 0)


def test_far_above_is_free_and_inside_object_collides(cam, gripper):
    top = 0.06
    scene = _box_scene([0.0, 0.0, top / 2], (0.12, 0.10, top))
    ctx = SceneContext(scene, cam, gripper)
    far = ctx.label(_top_down([0.0, 0.0, 0.6]))  # 0.42 m above the bin's rim
    assert not far["collision"] and far["min_distance"] > 0.3
    # 5 cm above the box: the fingertips' lowest points are at the TCP and the box top is the
    # nearest surface (the bin walls are > 0.19 m away sideways), so d_min = 0.05 m.
    free = ctx.label(_top_down([0.0, 0.0, top + 0.05]))
    assert not free["collision"]
    np.testing.assert_allclose(free["min_distance"], 0.05, atol=DIST_TOL_M)
    inside = ctx.label(_top_down([0.0, 0.0, top / 2]))
    assert inside["collision"] and inside["min_distance"] == 0.0
    graze = ctx.label(_top_down([0.0, 0.0, top - 0.002]))  # fingertips 2 mm into the box top
    assert graze["collision"] and graze["fingertip_only"]


def test_fcl_labels_agree_with_trimesh_collision_manager(ctx, gripper):
    rng = np.random.default_rng(2)
    cfg = SampleConfig()
    mgr = trimesh.collision.CollisionManager()
    for i, m in enumerate(ctx.scene.meshes):
        mgr.add_object(f"s{i}", m)
    n_col = 0
    for k in range(24):
        T_w_g, uv = sample_pose(ctx, rng, CATEGORIES[k % 4], cfg)
        s = make_sample(ctx, T_w_g, rng, cfg, uv)
        ref = mgr.in_collision_single(gripper.mesh, transform=T_w_g)
        assert bool(s["collision"]) == ref
        n_col += ref
        parts_ref = [mgr.in_collision_single(p, transform=T_w_g) for _, p in gripper.parts]
        assert s["parts_mask"] == sum(int(b) << i for i, b in enumerate(parts_ref))
        if not ref:
            np.testing.assert_allclose(s["min_distance"], mgr.min_distance_single(gripper.mesh, transform=T_w_g),
                                       atol=DIST_TOL_M)
    assert 6 <= n_col <= 18  # both classes present (balanced categories)


def test_sample_arrays_and_point_clouds(ctx, cam, gripper):
    rng = np.random.default_rng(3)
    cfg = SampleConfig(n_points=1024, n_points_gripper=256)
    T_w_g, uv = sample_pose(ctx, rng, "just_clear", cfg)
    s = make_sample(ctx, T_w_g, rng, cfg, uv)
    assert s["I_s"].shape == s["I_g"].shape == s["I_c"].shape == (156, 156)
    assert s["pc"].shape == (1024, 4) and s["pc_gripper"].shape == (256, 3)
    assert set(np.unique(s["pc"][:, 3])) == {0.0, 1.0}
    # gripper points back in the gripper frame lie on the mesh (1 mm depth quantisation + margin)
    T_g_c = np.linalg.inv(ctx.T_c_w @ T_w_g)
    p_g = s["pc_gripper"] @ T_g_c[:3, :3].T + T_g_c[:3, 3]
    _, dist, _ = trimesh.proximity.closest_point(gripper.mesh, p_g)
    assert dist.max() < 3e-3
    # scene points project into the crop window
    uvp = cam.fx * s["pc"][:, 0] / s["pc"][:, 2] + cam.cx
    assert uvp.min() >= uv[0] - 0.5 and uvp.max() <= uv[0] + 156 - 0.5


def test_jax_renderer_matches_embree(ctx, cam):
    import jax
    import jax.numpy as jnp

    from jaxclutter.collision.render import render_depth_jax, transform_triangles

    mesh = ctx.scene.combined()
    tris_c = transform_triangles(ctx.T_c_w, mesh.triangles)
    dirs = pixel_rays(cam, 250, 170, 48, 40)
    z_ref = MeshRaycaster(mesh).depth(ctx.T_c_w, dirs)
    previous = jax.config.jax_enable_x64
    jax.config.update("jax_enable_x64", False)  # the float32 path, as on the GPU; restored below
    try:
        z = np.asarray(jax.jit(render_depth_jax)(jnp.asarray(tris_c, jnp.float32), jnp.asarray(dirs, jnp.float32)))
    finally:
        jax.config.update("jax_enable_x64", previous)
    both = (z > 0) & (z_ref > 0)
    assert both.mean() > 0.99
    assert np.abs(z - z_ref)[both].max() < RENDER_TOL_M


def _tiny_cfg(**kw):
    base = dict(samples=6, samples_per_scene=3, scenes_per_shard=1, max_objects=3, settle_time=0.5,
                n_points=256, n_points_gripper=64)
    base.update(kw)
    return GenerationConfig(**base)


def test_generation_is_deterministic_and_unseen_split_disjoint():
    cfg = _tiny_cfg(samples=3)
    a, b = generate_shard(cfg, 0), generate_shard(cfg, 0)
    for k in a:
        np.testing.assert_array_equal(a[k], b[k])
    assert not set(TRAIN_FAMILIES) & set(UNSEEN_FAMILIES)
    u = generate_shard(_tiny_cfg(samples=3, split="test_unseen", max_objects=6), 0)
    fams = {f for scene in json.loads(str(u["scene_families"])) for f in scene}
    assert fams and fams <= set(UNSEEN_FAMILIES)


def test_manifest_resume_and_corrupt_shards(tmp_path):
    cfg = _tiny_cfg()
    out = tmp_path / "ds"
    man = generate(cfg, out)
    assert man["complete"] and man["counts"]["samples"] == 6 and man["shards_done"] == 2
    assert man["camera"]["fx"] == 390.0
    data = load_collision_dataset(out)
    assert man["counts"]["free"] == int((data["collision"] == 0).sum())
    assert man["shards"][0]["sha256"] == hashlib.sha256((out / "shard_00000.npz").read_bytes()).hexdigest()
    assert data["I_c"].shape == (6, 156, 156) and data["pc"].shape == (6, 256, 4)
    assert int(data["collision"].sum()) == man["counts"]["colliding"]
    np.testing.assert_array_equal(data["I_c"], compose_depth(data["I_s"], data["I_g"]))
    p0, p1 = out / "shard_00000.npz", out / "shard_00001.npz"
    on_disk = json.loads((out / "manifest.json").read_text())
    assert json.loads(str(read_shard(p0, cfg)["meta"]))["camera"] == on_disk["camera"]
    mtime0, sha1 = os.stat(p0).st_mtime_ns, man["shards"][1]["sha256"]
    p1.unlink()  # interrupted run lost shard 1: resume regenerates it, keeps shard 0
    man2 = generate(cfg, out)
    assert os.stat(p0).st_mtime_ns == mtime0
    assert man2["shards"][1]["sha256"] == sha1  # deterministic regeneration
    p0.write_bytes(p0.read_bytes()[:-100] + b"x" * 100)  # corrupt a finished shard
    with pytest.raises(ValueError, match="shard_00000.npz.*sha256"):
        generate(cfg, out)
    with pytest.raises(ValueError, match="corrupt"):
        read_shard(p0, cfg)
    with pytest.raises(ValueError, match="another config"):
        generate(_tiny_cfg(seed=1), out)
    # a stray shard of another config in a fresh folder (not in its manifest) is refused
    out2 = tmp_path / "ds2"
    out2.mkdir()
    (out2 / "shard_00000.npz").write_bytes(p1.read_bytes())
    with pytest.raises(ValueError, match="config"):
        generate(_tiny_cfg(seed=2), out2)


def test_cli_generate(tmp_path, capsys):
    from jaxclutter.cli import main

    rc = main(["collision", "generate", "--samples", "3", "--quick", "--out", str(tmp_path / "q"),
               "--workers", "1", "--split", "test_unseen"])
    assert rc == 0
    man = json.loads((tmp_path / "q" / "manifest.json").read_text())
    assert man["counts"]["samples"] == 3 and man["split"] == "test_unseen"
    # --quick is the quick chapter's DataConfig (the same seed and sharding as reproduce --quick)
    want = DataConfig.quick().generation("test_unseen", samples=3)
    assert man["config"] == dataclasses.asdict(want) and man["seed"] == DataConfig().unseen_seed
    assert (tmp_path / "q" / "report.html").is_file()
    assert main(["collision", "generate", "--samples", "0", "--out", str(tmp_path / "z")]) == 2
    assert "samples" in capsys.readouterr().err


def test_data_config_full_size_is_the_generators_default_and_quick_is_small():
    full = DataConfig()
    assert full.generation("train") == GenerationConfig()  # the datasets of `collision generate` at defaults
    assert full.generation("test_unseen") == GenerationConfig(samples=10_000, split="test_unseen", seed=1)
    q = DataConfig.quick().generation("train", seed=7)
    assert q.seed == 7 and q.samples < 5_000 and q.samples % q.samples_per_scene == 0
    assert DataConfig.quick(samples_per_scene=5_000).generation("train").samples_per_scene == q.samples
    with pytest.raises(ValueError, match="train_samples must be a positive integer"):
        DataConfig(train_samples=0)
    with pytest.raises(ValueError, match="split must be 'train' or 'test_unseen'"):
        full.generation("val")


def test_package_face_is_complete_and_light():
    """A fresh interpreter: ``import jaxclutter.collision`` loads neither Flax, Open3D, torch nor
    matplotlib; every name of ``__all__`` resolves, the Flax-dependent ones on first access."""
    code = """if True:
        import sys, jaxclutter.collision as c
        heavy = [m for m in ("flax", "open3d", "torch", "matplotlib") if m in sys.modules]
        assert not heavy, heavy
        assert callable(c.load_checker) and "flax" in sys.modules
        assert set(c.THESIS_MODELS) < set(c.MODELS) and c.models.MODELS is c.MODELS
        missing = [n for n in c.__all__ if not hasattr(c, n)]
        assert not missing, missing
    """
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=False)
    assert out.returncode == 0, out.stderr
    import jaxclutter.collision as c

    with pytest.raises(AttributeError, match="no attribute 'Scene'"):
        c.Scene  # noqa: B018


def test_bad_inputs_raise_clear_errors(ctx, cam, gripper):
    with pytest.raises(ValueError, match="fx"):
        Camera(fx=0.0)
    with pytest.raises(ValueError, match="fy"):
        Camera(fy=-5.0)
    with pytest.raises(ValueError, match="depth_scale"):
        Camera(depth_scale=float("nan"))
    with pytest.raises(ValueError, match="scene is empty"):
        SceneContext(BinScene(objects=(), families=(), poses=np.zeros((0, 4, 4)), static=()), cam, gripper)
    bad = np.eye(4)
    bad[0, 3] = np.nan
    with pytest.raises(ValueError, match="T_w_g.*NaN"):
        make_sample(ctx, bad, np.random.default_rng(0), SampleConfig())
    with pytest.raises(ValueError, match="T_c_g"):
        crop_window(cam, np.eye(4)[:3], gripper)
    with pytest.raises(ValueError, match="families"):
        make_bin_scene(np.random.default_rng(0), ("teapot",))
    with pytest.raises(ValueError, match="split"):
        GenerationConfig(split="val")


def test_settled_objects_rest_inside_the_bin():
    from jaxclutter.collision.scene import BIN_HEIGHT, BIN_INNER, FAMILIES

    scene = make_bin_scene(np.random.default_rng(7), FAMILIES, n_objects=12, duration=1.5)
    assert len(scene.objects) >= 10  # at most a couple may leave the bin over a wall
    for m in scene.objects:
        lo, hi = m.bounds
        assert lo[2] > -3e-3, "object sank through the floor"  # soft contacts penetrate ~mm
        assert np.all(np.maximum(np.abs(lo[:2]), np.abs(hi[:2])) < np.array(BIN_INNER) / 2 + 3e-3), "outside walls"
        assert hi[2] < BIN_HEIGHT + 0.1
    # dropped objects fell: the highest one is far below the top drop height (0.08 + 0.09 m)
    assert max(m.bounds[1][2] for m in scene.objects) < 0.15


def test_depth_noise_model_and_quantisation():
    cam = Camera.d455(noise_std_1m=0.002)
    z = np.full(200_000, 1.5)
    z[:1000] = 0.0  # no return stays no return
    d = metres_to_raw(cam, z, np.random.default_rng(0)).astype(float)
    assert np.all(d[:1000] == 0)
    # sigma(z) = noise_std_1m * z**2 = 4.5 mm at 1.5 m, plus 1 mm rounding (std 1/sqrt(12) mm)
    expected = np.hypot(0.002 * 1.5**2 * 1000, 1 / np.sqrt(12))
    assert abs(d[1000:].std() - expected) < 0.05 * expected
    assert abs(d[1000:].mean() - 1500) < 0.1
    np.testing.assert_array_equal(metres_to_raw(Camera.d455(), np.array([0.1, 0.5004, 7.0])), [0, 500, 0])


def _planted(cam, gripper, obj, family="box"):
    return SceneContext(BinScene(objects=(obj,), families=(family,), poses=np.eye(4)[None], static=make_bin()),
                        cam, gripper)


def test_containment_counts_as_collision_both_ways(cam, gripper):
    T = _top_down([0.0, 0.0, 0.5])  # 0.32 m above the rim: only the planted object is near
    palm_c = (T @ np.array([0.0, 0.0, -0.085, 1.0]))[:3]  # palm box centre (gripper.py)
    tiny = trimesh.creation.box((0.01,) * 3, trimesh.transformations.translation_matrix(palm_c))
    ctx = _planted(cam, gripper, tiny, "torus")
    assert not ctx.in_collision(T)  # FCL alone sees no crossing surfaces: the old label was "free"
    lab = ctx.label(T)
    assert lab["collision"] and lab["contained"] and lab["min_distance"] == 0.0
    assert lab["parts_mask"] == 1 and not lab["fingertip_only"]  # bit 0 = palm
    assert lab["hit_objects"] == 1 and lab["hit_unseen"] and not lab["hit_seen"] and not lab["hit_bin"]
    # the other way round: the whole gripper inside a large box
    big = trimesh.creation.box((0.4, 0.4, 0.4), trimesh.transformations.translation_matrix([0, 0, 0.6]))
    ctx = _planted(cam, gripper, big)
    assert not ctx.in_collision(T)
    lab = ctx.label(T)
    assert lab["collision"] and lab["contained"] and lab["parts_mask"] == 0b11111 and lab["hit_seen"]
    # 1 cm beside the palm (outside it): free, distance to the palm's side face
    beside = trimesh.creation.box((0.01,) * 3, trimesh.transformations.translation_matrix(
        palm_c + [0.0, 0.045 / 2 + 0.005 + 0.01, 0.0]))
    lab = _planted(cam, gripper, beside).label(T)
    assert not lab["collision"] and not lab["contained"] and lab["hit_objects"] == 0
    np.testing.assert_allclose(lab["min_distance"], 0.01, atol=DIST_TOL_M)


def test_hits_name_the_bin_or_the_object(cam, gripper):
    top = 0.06
    ctx = SceneContext(_box_scene([0.0, 0.0, top / 2], (0.12, 0.10, top)), cam, gripper)
    on_box = ctx.label(_top_down([0.0, 0.0, top - 0.002]))
    assert on_box["hit_objects"] == 1 and on_box["hit_seen"] and not on_box["hit_bin"] and not on_box["contained"]
    floor = ctx.label(_top_down([0.2, 0.0, -0.003]))  # fingertips 3 mm into the bin floor, beside the box
    assert floor["collision"] and floor["hit_bin"] and floor["hit_objects"] == 0
