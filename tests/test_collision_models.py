"""Tests of the learned collision checkers (thesis ch. 4.4-4.5): shapes, point-order invariance,
bad inputs, learning on a separable set through jaxclutter.learn, splits, metrics, load_checker (from a
checkpoint folder or a moved metrics JSON), the mesh baseline and the CLI."""

from __future__ import annotations

import json
import shutil
import sys

import jax
import numpy as np
import pytest
from flax import nnx

from jaxclutter.collision.checkers import (
    CheckerConfig,
    evaluate_checker,
    evaluate_scores,
    inputs_of,
    load_checker,
    probabilities,
    safe_threshold,
    scene_split,
    train_checker,
)
from jaxclutter.collision.models import MODELS, THESIS_MODELS, make_model
from jaxclutter.utils.report import write_metrics

B = 2
# float32 max pooling is exactly order-independent; the sums inside batch norm (eval mode: none)
# and the centroid reorder additions, so outputs agree to float32 rounding
ORDER_TOL = 1e-5


def _batch(rng, b=B, n=64, ng=32):
    img = lambda: rng.integers(600, 1000, (b, 156, 156)).astype(np.uint16)  # noqa: E731
    pc = np.concatenate([rng.normal(0, 0.05, (b, n, 3)) + [0, 0, 0.9], rng.integers(0, 2, (b, n, 1))], -1)
    return {"I_c": img(), "I_s": img(), "I_g": img(), "pc": pc.astype(np.float32),
            "pc_gripper": (rng.normal(0, 0.05, (b, ng, 3)) + [0, 0, 0.85]).astype(np.float32)}


def _apply(model, batch):
    model.eval()
    return np.asarray(nnx.jit(lambda m, x: m(x))(model, batch))


@pytest.mark.parametrize("name", THESIS_MODELS)  # residual_pointnet: tests/test_collision_residuals.py
def test_forward_shapes_and_bad_inputs(name):
    rng = np.random.default_rng(0)
    model = make_model(name, nnx.Rngs(0), width=0.125)
    batch = _batch(rng)
    y = _apply(model, batch)
    assert y.shape == (B,) and np.all(np.isfinite(y))
    for key in MODELS[name].inputs:
        bad = dict(batch)
        if key.startswith("I_"):
            bad[key] = batch[key][:, :150, :150]
            msg = r"\(B, 156, 156\)"
        else:
            w = 4 if key == "pc" else 3
            bad[key] = batch[key][..., :w - 1] if w == 4 else np.concatenate([batch[key], batch[key][..., :1]], -1)
            msg = rf"{key} must have shape \(B, N, {w}\)"
        with pytest.raises(ValueError, match=msg):
            model(bad)
        missing = {k: v for k, v in batch.items() if k != key}
        with pytest.raises(ValueError, match=f"must contain '{key}'"):
            model(missing)


@pytest.mark.parametrize("name", ["pointnet", "fast_pointnet", "mixnet"])
def test_point_networks_ignore_point_order(name):
    rng = np.random.default_rng(1)
    model = make_model(name, nnx.Rngs(1), width=0.125)
    batch = _batch(rng)
    key = "pc_gripper" if name == "mixnet" else "pc"
    perm = dict(batch)
    perm[key] = batch[key][:, rng.permutation(batch[key].shape[1])]
    np.testing.assert_allclose(_apply(model, perm), _apply(model, batch), atol=ORDER_TOL, rtol=ORDER_TOL)


def _separable(n=64, seed=0):
    """Point clouds whose label is whether the gripper points sit below the scene points' top."""
    rng = np.random.default_rng(seed)
    y = np.arange(n) % 2
    scene = rng.normal(0, 0.02, (n, 48, 3)) + [0, 0, 0.9]
    grip = rng.normal(0, 0.02, (n, 16, 3)) + np.where(y[:, None, None], 0.95, 0.8) * np.array([0, 0, 1.0])
    pc = np.concatenate([np.c_[scene.reshape(-1, 3), np.zeros(n * 48)].reshape(n, 48, 4),
                         np.c_[grip.reshape(-1, 3), np.ones(n * 16)].reshape(n, 16, 4)], 1)
    return {"pc": pc.astype(np.float32), "collision": y.astype(np.uint8),
            "category": (2 * y).astype(np.uint8), "scene_index": np.arange(n) // 4}


@pytest.mark.slow
def test_training_reduces_loss_and_load_checker_round_trip(tmp_path):
    arrays = _separable()
    split = scene_split(arrays["scene_index"], (0.75, 0.25, 0.0))
    cfg = CheckerConfig(model="fast_pointnet", width=0.125, epochs=8, batch_size=16, learning_rate=3e-3,
                        patience=None, eval_batch_size=8)
    # validation in chunks smaller than the validation split (a full-width model's memory needs it)
    assert cfg.train_config().eval_batch_size == 8 < len(split["val"])
    res = train_checker(cfg, arrays, split, tmp_path / "ck")
    losses = [e.loss for e in res.history]
    assert losses[-1] < 0.7 * losses[0]
    fn = load_checker(tmp_path / "ck")
    p = fn(arrays)
    assert p.shape == (64,) and np.all((p >= 0) & (p <= 1)) and fn.model == "fast_pointnet"
    assert fn.inputs == ("pc",) and fn.config == cfg
    assert evaluate_scores(arrays["collision"], p)["accuracy"] >= 0.9  # separable by construction
    assert evaluate_checker(fn, arrays)["accuracy"] == evaluate_scores(arrays["collision"], p)["accuracy"]
    with pytest.raises(ValueError, match="arrays must hold 'collision'"):
        evaluate_checker(fn, {"pc": arrays["pc"]})
    # "best" is the best validation epoch's module, "latest" the last epoch's
    np.testing.assert_allclose(p, probabilities(res.best_model, inputs_of(arrays, "fast_pointnet")), atol=1e-6)
    np.testing.assert_allclose(load_checker(tmp_path / "ck", "latest")(arrays),
                               probabilities(res.model, inputs_of(arrays, "fast_pointnet")), atol=1e-6)
    with pytest.raises(ValueError, match="which must be 'best' or 'latest'"):
        load_checker(tmp_path / "ck", "newest")
    with pytest.raises(ValueError, match="holds model 'fast_pointnet', not 'pointnet'"):
        load_checker(tmp_path / "ck", model="pointnet")
    with pytest.raises(FileNotFoundError, match="no checkpoint"):
        load_checker(tmp_path / "nothing")

    # a metrics JSON names the checkpoint relative to its own folder, so the run folder can move
    run = tmp_path / "run"
    shutil.copytree(tmp_path / "ck", run / "checkpoints" / "fast_pointnet")
    write_metrics(run / "metrics.json", {"checkpoints": {"fast_pointnet": run / "checkpoints" / "fast_pointnet"}})
    assert json.loads((run / "metrics.json").read_text())["checkpoints"] == {"fast_pointnet": "checkpoints/fast_pointnet"}
    moved = tmp_path / "elsewhere" / "run"
    shutil.move(str(run), str(moved))
    np.testing.assert_allclose(load_checker(moved / "metrics.json")(arrays), p, atol=1e-6)
    np.testing.assert_allclose(load_checker(moved / "metrics.json", model="fast_pointnet")(arrays), p, atol=1e-6)
    with pytest.raises(ValueError, match=r"holds checkpoints of \['fast_pointnet'\]; not of model 'mixnet'"):
        load_checker(moved / "metrics.json", model="mixnet")
    (moved / "plain.json").write_text(json.dumps({"accuracy": 1.0}))
    with pytest.raises(ValueError, match="not a metrics JSON with a 'checkpoints' table"):
        load_checker(moved / "plain.json")


def test_study_config_quick_trains_the_quick_checkers_and_rejects_bad_fields():
    from jaxclutter.collision import DataConfig, GenerationConfig, StudyConfig

    q = StudyConfig.quick()
    assert q.checker("fast_pointnet") == CheckerConfig.quick("fast_pointnet")
    assert StudyConfig(seed=3, epochs=2).checker("mixnet") == CheckerConfig(model="mixnet", seed=3, epochs=2)
    assert q.data.train_samples < DataConfig().train_samples and set(q.models) <= set(MODELS)
    with pytest.raises(ValueError, match="checker_sizes must be 'full' or 'quick'"):
        StudyConfig(checker_sizes="tiny")
    with pytest.raises(ValueError, match="model must be one of"):
        StudyConfig(models=("teapot",))
    with pytest.raises(ValueError, match="data must be a DataConfig, got GenerationConfig"):
        StudyConfig(data=GenerationConfig())


def test_scene_split_never_straddles():
    scenes = np.repeat(np.arange(37), np.random.default_rng(0).integers(1, 9, 37))
    sp = scene_split(scenes, (0.8, 0.1, 0.1), seed=3)
    allidx = np.concatenate(list(sp.values()))
    assert np.array_equal(np.sort(allidx), np.arange(len(scenes)))
    sets = {k: set(scenes[v]) for k, v in sp.items()}
    assert not (sets["train"] & sets["val"]) and not (sets["train"] & sets["test"]) and not (sets["val"] & sets["test"])
    assert all(len(v) for v in sp.values())
    with pytest.raises(ValueError, match="fractions"):
        scene_split(scenes, (0.5, 0.5, 0.5))


def test_metrics_match_hand_computed_confusion():
    y = np.array([1, 1, 1, 0, 0, 0, 0, 1])
    p = np.array([0.9, 0.6, 0.2, 0.1, 0.7, 0.3, 0.4, 0.8])
    cat = np.array([2, 3, 3, 0, 1, 0, 1, 2])
    m = evaluate_scores(y, p, cat)
    # TP = 3 (0.9, 0.6, 0.8), FN = 1 (0.2), FP = 1 (0.7), TN = 3
    assert m["confusion"] == [[3, 1], [1, 3]]
    assert m["accuracy"] == 6 / 8 and m["precision"] == 3 / 4 and m["recall"] == 3 / 4 and m["f1"] == 3 / 4
    assert m["accuracy_by_category"] == {"free_far": 1.0, "just_clear": 0.5, "colliding": 1.0, "graze": 0.5}
    t = safe_threshold(y, p, 0.99)
    assert t == 0.2 and evaluate_scores(y, p, threshold=t)["recall"] == 1.0


def test_inputs_subset_keeps_gripper_points_and_names_missing_keys():
    arrays = _separable(8)
    sub = inputs_of(arrays, "fast_pointnet", points=16)["pc"]
    assert sub.shape == (8, 16, 4) and 0 < sub[..., 3].mean() < 1
    with pytest.raises(ValueError, match="needs dataset keys"):
        inputs_of({"pc": arrays["pc"]}, "mixnet")


@pytest.mark.skipif(not __import__("jaxclutter.collision.baseline", fromlist=["x"]).open3d_available(),
                    reason="Open3D (extra collision-baseline) not installed")
def test_mesh_baseline_on_a_flat_surface():
    from jaxclutter.collision import Camera, make_gripper
    from jaxclutter.collision.baseline import mesh_check as check

    cam, g = Camera.d455(), make_gripper()
    u0, v0 = 290, 210  # a 60 x 60 window at the image centre: a 0.14 m square of a plane 0.9 m away
    I_s = np.full((60, 60), 900, np.uint16)
    T = np.eye(4)  # approach axis z_g = the camera's viewing axis
    T[:3, 3] = [0.0, 0.0, 0.85]
    free = check(cam, g, I_s, (u0, v0), T)
    assert not free["collision"] and free["faces"] > 0
    np.testing.assert_allclose(free["min_distance"], 0.05, atol=2e-3)  # the plane is 5 cm past the TCP
    T[2, 3] = 0.91
    assert check(cam, g, I_s, (u0, v0), T)["collision"]


def test_mesh_baseline_without_open3d_says_how_to_install_it(monkeypatch):
    from jaxclutter.collision.baseline import open3d_available, reconstruct_mesh

    monkeypatch.setitem(sys.modules, "open3d", None)  # "import open3d" now raises ImportError
    assert not open3d_available()
    with pytest.raises(ImportError, match=r"needs Open3D: pip install 'jaxclutter\[collision-baseline\]'"):
        reconstruct_mesh(np.random.default_rng(0).normal(size=(10, 3)))


@pytest.mark.slow
def test_cli_train_and_evaluate_on_a_generated_dataset(tmp_path):
    from jaxclutter.cli import main
    from jaxclutter.collision import GenerationConfig, StudyConfig, checker_config_of, generate

    generate(GenerationConfig(samples=24, samples_per_scene=4, scenes_per_shard=3, max_objects=4, settle_time=0.5),
             tmp_path / "d")
    assert main(["collision", "train", "--model", "fast_pointnet", "--data", str(tmp_path / "d"), "--quick",
                 "--epochs", "2", "--out", str(tmp_path / "ck")]) == 0
    # --quick is the quick chapter's checker config (with the epochs given)
    assert checker_config_of(tmp_path / "ck") == StudyConfig.quick(epochs=2).checker("fast_pointnet")
    assert (tmp_path / "ck" / "report.html").is_file()
    assert main(["collision", "evaluate", "--checkpoint", str(tmp_path / "ck"), "--which", "latest",
                 "--data", str(tmp_path / "d"), "--out", str(tmp_path / "ev")]) == 0
    m = json.loads((tmp_path / "ev" / "metrics.json").read_text())
    assert m["n"] == 24 and all(isinstance(m[k], (int, float)) for k in ("accuracy", "n"))
    assert m["model"] == "fast_pointnet" and m["checkpoint"] == "../ck" and m["data"] == "../d"
    assert "machine" in m and (tmp_path / "ev" / "report.html").is_file()
    assert main(["collision", "evaluate", "--model", "mixnet", "--checkpoint", str(tmp_path / "ck"),
                 "--data", str(tmp_path / "d"), "--out", str(tmp_path / "ev")]) == 2  # wrong model: one line


def test_scene_split_fills_every_split_with_few_scenes():
    for n in (3, 4, 6, 7):
        sp = scene_split(np.repeat(np.arange(n), 5), (0.8, 0.1, 0.1))
        assert all(len(v) for v in sp.values()), (n, {k: len(v) for k, v in sp.items()})
