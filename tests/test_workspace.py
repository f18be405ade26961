"""Tests of jaxclutter.workspace (thesis ch. 5): labelling, dataset, classifier training, maps, CLI.

References: a plain NumPy loop implementation with closed-form planar kinematics and a
finite-difference manipulability gradient (``jaxclutter.testing.numpy_reference``), hand-worked
class tables and area counts. Sizes are tiny; the whole file runs in about a minute on 2 CPU cores.
"""

import json

import jax.numpy as jnp
import numpy as np
import pytest

from jaxclutter import robots
from jaxclutter.cli import main as cli_main
from jaxclutter.workspace import CLASS_TABLE, LabelConfig, classes_from_zeta, label_pairs, zeta_from_classes
from jaxclutter.workspace.dataset import DatasetConfig, features, generate_dataset, load_workspace_dataset
from jaxclutter.workspace.maps import REGIONS, areas, grid_goals, label_map
from jaxclutter.workspace.evaluation import Candidate, load_predictor, predict_u, report, train_classifier
from jaxclutter.testing.numpy_reference import label_pairs_np, planar_ee_and_jacobian

LIMIT = np.deg2rad(120.0)
N_REF = 240
"""Pairs checked against the NumPy reference (about 10 s of NumPy loops)."""


def _reference_pairs(n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Half uniform goals in [-3, 3]^2, half reachable goals (FK of another in-limit q), float64."""
    rng = np.random.default_rng(seed)
    q0 = rng.uniform(-LIMIT, LIMIT, (n, 3))
    goal = rng.uniform(-3, 3, (n, 2))
    q_goal = rng.uniform(-LIMIT, LIMIT, (n // 2, 3))
    goal[: n // 2] = [planar_ee_and_jacobian(q)[0] for q in q_goal]
    return q0, goal


def test_label_pairs_matches_numpy_reference():
    q0, goal = _reference_pairs(N_REF, seed=3)
    ours = label_pairs(q0, goal)
    ref = label_pairs_np(q0, goal)
    assert ours.shape == (N_REF,) and ours.dtype == np.int32
    # The sample must exercise the comparison: several classes, not only "all fail"/"all succeed".
    assert len(np.unique(ref)) >= 4, np.bincount(ref)
    np.testing.assert_array_equal(ours, ref)


def test_label_pairs_float32_matches_float64_on_most_pairs():
    q0, goal = _reference_pairs(64, seed=4)
    c64 = label_pairs(q0, goal)
    c32 = label_pairs(q0.astype(np.float32), goal.astype(np.float32))
    # float32 round-off can flip a pair that grazes a threshold; it must stay rare.
    assert np.mean(c32 == c64) >= 0.95


def test_far_goal_is_class_1():
    rng = np.random.default_rng(0)
    q0 = rng.uniform(-LIMIT, LIMIT, (6, 3))
    goal = np.array([[3.0, 3.0], [-3.0, 2.9], [2.2, -2.2], [-2.5, -2.5], [3.0, 0.5], [0.3, -3.0]])
    assert np.all(np.linalg.norm(goal, axis=1) > 3.0)
    np.testing.assert_array_equal(label_pairs(q0, goal), np.ones(6, np.int32))


def test_goal_at_current_end_effector_from_safe_q0_is_class_8():
    # Mid-range joints, well-conditioned (w_m >= 0.5): no algorithm can leave the safe set.
    q0 = np.array([[0.3, 0.8, 0.7], [-0.5, 1.0, 0.6], [1.0, -0.9, -0.8], [0.0, 1.2, -0.5]])
    goal = np.array([planar_ee_and_jacobian(q)[0] for q in q0])
    w_m = [np.sqrt(np.linalg.det(J @ J.T)) for J in (planar_ee_and_jacobian(q)[1] for q in q0)]
    assert min(w_m) > 0.5
    np.testing.assert_array_equal(label_pairs(q0, goal), np.full(4, 8, np.int32))


def test_start_outside_the_constraints_is_class_1():
    # Joint 2 beyond +120 deg, and a stretched (singular, w_m = 0) arm: violated at step 0.
    q0 = np.array([[0.0, np.deg2rad(125.0), 0.0], [0.0, 0.0, 0.0]])
    goal = np.array([planar_ee_and_jacobian(q)[0] for q in q0])
    np.testing.assert_array_equal(label_pairs(q0, goal), [1, 1])


def test_table_5_1_mapping():
    for c, z in CLASS_TABLE.items():
        assert int(classes_from_zeta(jnp.array(z))) == c
        assert tuple(np.asarray(zeta_from_classes(c)).tolist()) == z
    all_z = np.array(list(CLASS_TABLE.values()))
    np.testing.assert_array_equal(classes_from_zeta(all_z), np.arange(1, 9))
    np.testing.assert_array_equal(classes_from_zeta(all_z.astype(bool)), np.arange(1, 9))
    # Table 5.2 regions are the classes with the matching bit set.
    for k, bit in (("no_optimization", 0), ("manipulability", 1), ("joint_limits", 2)):
        assert REGIONS[k] == tuple(c for c, z in CLASS_TABLE.items() if z[bit])


@pytest.mark.parametrize(
    "q0, goal, match",
    [
        (np.zeros((4, 2)), np.zeros((4, 2)), r"q0 must have shape \(B, 3\)"),
        (np.zeros(3), np.zeros(2), r"q0 must have shape \(B, 3\)"),
        (np.zeros((4, 3)), np.zeros((4, 3)), r"goal must have shape \(B, 2\)"),
        (np.zeros((4, 3)), np.zeros((5, 2)), "same batch size"),
        (np.zeros((0, 3)), np.zeros((0, 2)), "empty"),
        (np.array([[0.0, np.nan, 0.0]]), np.zeros((1, 2)), "q0 contains NaN"),
        (np.zeros((2, 3)), np.array([[0.0, 1.0], [np.inf, 0.0]]), "goal contains NaN or inf in 1 row"),
    ],
)
def test_label_pairs_bad_inputs(q0, goal, match):
    with pytest.raises(ValueError, match=match):
        label_pairs(q0, goal)


def test_label_config_and_classes_bad_inputs():
    with pytest.raises(ValueError, match="horizon"):
        LabelConfig(horizon=0)
    with pytest.raises(ValueError, match="tol_pos"):
        LabelConfig(tol_pos=-1.0)
    with pytest.raises(ValueError, match="config must be a LabelConfig"):
        label_pairs(np.zeros((1, 3)), np.zeros((1, 2)), config={"horizon": 10})
    with pytest.raises(ValueError, match=r"zeta must have shape \(\.\.\., 3\)"):
        classes_from_zeta(np.zeros((4, 2)))
    with pytest.raises(ValueError, match="classes must be"):
        areas(np.array([0, 3]))
    with pytest.raises(ValueError, match="optimizer"):
        Candidate(optimizer="rmsprop")
    with pytest.raises(ValueError, match="3 positive hidden widths"):
        Candidate(hidden=(16, 16))
    with pytest.raises(ValueError, match="encoding"):
        Candidate(encoding="polar")
    with pytest.raises(ValueError, match="epochs"):
        Candidate(epochs=0)


def test_single_instance_label_pair_equals_batched():
    from jaxclutter.workspace import label_pair

    q0, goal = _reference_pairs(4, seed=6)
    robot = robots.planar3(jnp.float64)
    single = [int(label_pair(robot, q, g)) for q, g in zip(q0, goal)]
    np.testing.assert_array_equal(single, label_pairs(q0, goal))


def test_chunked_labelling_equals_one_batch():
    q0, goal = _reference_pairs(20, seed=5)
    seen = []
    np.testing.assert_array_equal(label_pairs(q0, goal, chunk=8, progress=seen.append), label_pairs(q0, goal))
    assert seen == [8, 16, 20]


TINY = DatasetConfig(n_uniform=400, shard_size=200, min_per_class=30, resample_per_round=120, max_rounds=2,
                     label=LabelConfig(horizon=120))


@pytest.fixture(scope="module")
def tiny_dataset(tmp_path_factory):
    out = tmp_path_factory.mktemp("ds")
    return out, generate_dataset(TINY, out)


def test_dataset_resampling_resume_and_split(tiny_dataset, tmp_path):
    out, data = tiny_dataset
    n = len(data["classes"])
    assert n > TINY.n_uniform  # at least one resampling round ran
    assert data["rounds"] >= 1
    np.testing.assert_array_equal(data["counts"], np.bincount(data["classes"], minlength=9)[1:])
    assert np.all(np.abs(data["q0"]) <= LIMIT + 1e-6) and np.all(np.abs(data["goal"]) <= 3.0)
    np.testing.assert_array_equal(np.bincount(data["split"], minlength=3), [round(0.8 * n), round(0.1 * n),
                                                                            n - round(0.8 * n) - round(0.1 * n)])
    # The labels on disk are the labels of the pairs on disk.
    idx = np.arange(0, n, max(n // 40, 1))
    cfg = TINY.label
    np.testing.assert_array_equal(label_pairs(data["q0"][idx], data["goal"][idx], cfg), data["classes"][idx])
    # Resume: remove the last shard; regenerating gives the same dataset.
    shard_files = sorted(out.glob("shard_*.npz"))
    assert len(shard_files) == 2 + data["rounds"]  # 400 uniform pairs in shards of 200, then the rounds
    shard_files[-1].unlink()
    again = generate_dataset(TINY, out)
    for k in ("q0", "goal", "classes", "split"):
        np.testing.assert_array_equal(again[k], data[k])
    loaded = load_workspace_dataset(out)
    for k in ("q0", "goal", "classes", "split", "counts", "rounds"):
        np.testing.assert_array_equal(loaded[k], data[k])
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["complete"] and manifest["config"] == json.loads(json.dumps(TINY.to_json()))
    assert [manifest["counts"]["classes"][f"c{c}"] for c in range(1, 9)] == data["counts"].tolist()


def test_dataset_bad_folder(tiny_dataset, tmp_path):
    out, _ = tiny_dataset
    with pytest.raises(ValueError, match="another config"):
        generate_dataset(DatasetConfig(n_uniform=401, shard_size=200, label=TINY.label), out)
    with pytest.raises(FileNotFoundError, match="no dataset"):
        load_workspace_dataset(tmp_path / "nothing")
    import shutil

    bad = tmp_path / "bad"
    shutil.copytree(out, bad)
    p0 = bad / "shard_00000.npz"
    p0.write_bytes(p0.read_bytes()[:-64] + b"x" * 64)
    with pytest.raises(ValueError, match=r"shard_00000.npz does not match its sha256"):
        load_workspace_dataset(bad)
    with pytest.raises(ValueError, match=r"shard_00000.npz does not match its sha256"):
        generate_dataset(TINY, bad)
    (bad / "manifest.json").write_text("not json")
    with pytest.raises(ValueError, match="corrupt"):
        load_workspace_dataset(bad)


def _tiny_xy(tiny_dataset):
    _, data = tiny_dataset
    return features(data["q0"], data["goal"]), data["classes"]


def test_training_reduces_the_loss(tiny_dataset):
    X, y = _tiny_xy(tiny_dataset)
    for opt, lr in (("adam", 3e-3), ("sgd", 0.1)):
        c = Candidate("t", "kinematic", (32, 32, 32), opt, lr, epochs=12, batch_size=64)
        r = train_classifier(c, X, y, X[:50], y[:50])
        losses = [h.loss for h in r.history]
        assert len(losses) == 12
        assert losses[-1] < 0.8 * losses[0], (opt, losses)
    pred = predict_u(r.model, X)
    assert pred.shape == y.shape and pred.min() >= 1 and pred.max() <= 8


class _Crash(Exception):
    pass


def test_checkpoint_resume_matches_uninterrupted_run(tiny_dataset, tmp_path):
    X, y = _tiny_xy(tiny_dataset)
    cfg = Candidate("r", "kinematic", (16, 16, 16), epochs=4, batch_size=64)
    full = train_classifier(cfg, X, y, X[:20], y[:20], ckpt_dir=tmp_path / "a")

    def crash(stage, done=0, total=0):
        assert (stage, total) == ("train r", 4)
        if done == 2:
            raise _Crash

    with pytest.raises(_Crash):
        train_classifier(cfg, X, y, X[:20], y[:20], ckpt_dir=tmp_path / "b", progress=crash)
    resumed = train_classifier(cfg, X, y, X[:20], y[:20], ckpt_dir=tmp_path / "b")
    assert resumed.resumed_from == 2
    assert [h.epoch for h in resumed.history] == [1, 2, 3, 4]
    assert resumed.history[-1].loss == pytest.approx(full.history[-1].loss, rel=1e-5)
    from jaxclutter.learn import parameter_leaves

    for pa, pb in zip(parameter_leaves(full.model), parameter_leaves(resumed.model), strict=True):
        np.testing.assert_allclose(pa, pb, rtol=1e-5, atol=1e-6)
    # The loader rebuilds the same networks from the folder (the Candidate travels as the run's meta).
    for which, model in (("latest", full.model), ("best", full.best_model)):
        got = load_predictor(tmp_path / "a", which=which)(X[:, :3], X[:, 3:])
        np.testing.assert_array_equal(got, predict_u(model, X))
    with pytest.raises(ValueError, match="another TrainConfig"):
        train_classifier(Candidate("r", "kinematic", (16, 16, 16), epochs=5, batch_size=64), X, y, X[:20], y[:20],
                         ckpt_dir=tmp_path / "b")


def test_train_bad_inputs(tiny_dataset):
    X, y = _tiny_xy(tiny_dataset)
    cfg = Candidate(epochs=1, hidden=(8, 8, 8))
    with pytest.raises(ValueError, match=r"u_train must be \(N, 5\)"):
        train_classifier(cfg, X[:, :4], y, X, y)
    with pytest.raises(ValueError, match=r"u_val must be \(N, 5\)"):
        train_classifier(cfg, X, y, X, y[:3])
    Xn = X.copy()
    Xn[3, 1] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        train_classifier(cfg, Xn, y, X, y)
    with pytest.raises(ValueError, match="must be 1..8"):
        train_classifier(cfg, X, y - 1, X, y)


def test_report_confusion_hand_example():
    y_true = np.array([1, 1, 1, 8, 8, 5])
    y_pred = np.array([1, 1, 8, 8, 5, 5])
    rep = report(y_true, y_pred)
    assert rep["accuracy"] == pytest.approx(4 / 6)
    C = np.array(rep["confusion_row_normalised"])
    np.testing.assert_allclose(C[0, [0, 7]], [2 / 3, 1 / 3], atol=1e-4)  # rounded to 4 decimals
    assert C[7, 4] == 0.5 and C[7, 7] == 0.5 and C[4, 4] == 1.0
    assert rep["recall"][0] == pytest.approx(2 / 3) and rep["precision"][0] == pytest.approx(1.0)
    assert rep["precision"][4] == pytest.approx(0.5) and rep["recall"][4] == pytest.approx(1.0)
    assert rep["recall"][1] is None and rep["support"] == [3, 0, 0, 0, 1, 0, 0, 2]
    assert rep["balanced_accuracy"] == pytest.approx((2 / 3 + 1 + 0.5) / 3)


def test_grid_goals_layout():
    g = grid_goals(4)
    assert g.shape == (16, 2)
    np.testing.assert_allclose(g[:4, 0], [-2.25, -0.75, 0.75, 2.25])  # x varies along a row
    np.testing.assert_allclose(g[:4, 1], -2.25)
    np.testing.assert_allclose(g.reshape(4, 4, 2)[:, 0, 1], [-2.25, -0.75, 0.75, 2.25])  # y along rows
    with pytest.raises(ValueError, match="positive int"):
        grid_goals(0)


def test_areas_hand_example():
    # 10 cells: 3 x c1 (outside), c8, c8, c5, c3, c2, c4, c7 -> union 7 cells.
    m = np.array([1, 1, 1, 8, 8, 5, 3, 2, 4, 7])
    a = areas(m, cell_area=0.5)
    # F1: c5..c8 -> 8, 8, 5, 7 = 4; F2: c3, c4, c7, c8 -> 8, 8, 3, 4, 7 = 5; F3: c2, c4, c6, c8 -> 8, 8, 2, 4 = 4
    assert a["no_optimization"] == pytest.approx(4 / 7)
    assert a["manipulability"] == pytest.approx(5 / 7)
    assert a["joint_limits"] == pytest.approx(4 / 7)
    assert a["union"] == pytest.approx(1.0)
    assert a["union_gain_over_best"] == pytest.approx(7 / 5 - 1)
    assert a["union_m2"] == pytest.approx(3.5)
    assert np.isnan(areas(np.ones(5, int))["union"])


def test_label_map_on_tiny_grid_matches_label_pairs():
    q0 = (np.pi / 4, np.pi / 3, np.pi / 3)
    m = label_map(q0, 6)
    assert m.shape == (6, 6)
    g = grid_goals(6)
    np.testing.assert_array_equal(m.ravel(), label_pairs(np.tile(np.float32(q0), (36, 1)), g))
    # Map orientation, built independently of grid_goals: row i is y = c[i], column j is x = c[j].
    c = -3.0 + 1.0 * (np.arange(6) + 0.5)
    for i in (1, 4):
        row_goals = np.stack([c, np.full(6, c[i])], axis=1).astype(np.float32)
        np.testing.assert_array_equal(m[i], label_pairs(np.tile(np.float32(q0), (6, 1)), row_goals))
    assert not np.array_equal(m[1], m[4]) or not np.array_equal(m[:, 1], m[:, 4])  # the map is not constant
    # Corners of the [-3, 3]^2 grid (|goal| = 3.5 m) are out of reach.
    assert m[0, 0] == m[0, -1] == m[-1, 0] == m[-1, -1] == 1
    with pytest.raises(ValueError, match=r"q0 must have shape \(3,\)"):
        label_map((0.0, 1.0), 6)


def test_cli_workspace_map(tmp_path, capsys):
    assert cli_main(["workspace", "map", "--out", str(tmp_path), "--size", "5"]) == 0
    assert (tmp_path / "maps_q0_pos.png").stat().st_size > 0
    assert (tmp_path / "maps_q0_neg.png").stat().st_size > 0
    assert "no_optimization" in (tmp_path / "areas.md").read_text()
    assert cli_main(["workspace", "train", "--out", str(tmp_path / "none")]) == 2
    assert "no dataset" in capsys.readouterr().err


def test_planar3_is_the_reference_robot():
    # The NumPy reference hard-codes 1 m links and +-120 deg: keep it in step with data/robots.
    r = robots.planar3(jnp.float64)
    np.testing.assert_allclose(np.asarray(r.a), 1.0)
    np.testing.assert_allclose(np.asarray(r.upper), LIMIT)
    np.testing.assert_allclose(np.asarray(r.lower), -LIMIT)


def test_lanes_labeller_equals_vmap_labeller():
    """The CPU labeller (lane-wise) and vmap of label_pair give the same classes, float64 and float32."""
    import functools

    from jaxclutter.workspace.labels import LabelConfig, jitted_lanes_labeller, jitted_vmap_labeller

    cfg = LabelConfig()
    for dt, (q0, goal) in ((np.float64, _reference_pairs(60, seed=8)),
                           (np.float32, [x.astype(np.float32) for x in _reference_pairs(200, seed=9)])):
        a = np.asarray(jitted_lanes_labeller(cfg, np.dtype(dt))(q0, goal))
        b = np.asarray(functools.partial(jitted_vmap_labeller(cfg), robots.planar3(dt))(q0, goal))
        assert len(np.unique(b)) >= 3
        np.testing.assert_array_equal(a, b)


def test_public_face_lists_every_chapter_part():
    import jaxclutter.workspace as ws

    missing = [n for n in ws.__all__ if not hasattr(ws, n)]
    assert not missing, missing
    assert len(set(ws.__all__)) == len(ws.__all__)
    for name in ("label_pairs", "margin_pairs", "generate_dataset", "load_workspace_dataset", "Net",
                 "train_classifier", "load_predictor", "draw_thesis_maps", "run_extras", "ExperimentConfig",
                 "experiment", "evaluation"):
        assert name in ws.__all__, name
    assert ws.ExperimentConfig.quick().map_size < ws.ExperimentConfig().map_size
