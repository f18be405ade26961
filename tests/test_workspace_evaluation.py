"""The chapter-5 evaluation (jaxclutter.workspace.evaluation / experiment): split disjointness by
construction, reports on hand examples, selection on validation, metrics keys, load_predictor, and the
`jaxclutter workspace` commands training and drawing what the chapter's run does."""

import json

import numpy as np
import pytest

from jaxclutter.workspace.dataset import DatasetConfig
from jaxclutter.workspace import evaluation
from jaxclutter.workspace.evaluation import (Candidate, EvalConfig, build_sets, load_predictor, missing_sets, predict_u,
                                             report, train_candidate, uniform_set)
from jaxclutter.workspace.labels import LabelConfig

SIGMA = 0.05
"""DatasetConfig's default resampling std (q [rad] and goal [m])."""
SIBLING_RADIUS = 6 * SIGMA * np.sqrt(5)
"""A Gaussian resample lies within 6 sigma (per coordinate, 5 coordinates) of its seed."""

TINY = EvalConfig(train=DatasetConfig(n_uniform=4000, shard_size=4000, min_per_class=150, resample_per_round=1200,
                                      max_rounds=1),
                  n_val_uniform=1000, n_test_uniform=2000, n_uniform_test=1000,
                  candidates=(Candidate("a", "segment", (16, 16, 16), epochs=2, batch_size=256),
                              Candidate("b", "raw", (8, 8, 8), epochs=1, batch_size=256)))


@pytest.fixture(scope="module")
def tiny_sets(tmp_path_factory):
    folder = tmp_path_factory.mktemp("eval")
    return folder, build_sets(TINY, folder)


def _u(s):
    return np.concatenate([s["q0"], s["goal"]], axis=1).astype(np.float64)


def test_split_disjointness_by_construction(tiny_sets):
    from scipy.spatial import cKDTree

    _, sets = tiny_sets
    train = _u(sets["train"])
    train_rows = {r.tobytes() for r in train}
    for name in ("val", "test", "uniform", "uniform_b"):
        assert not any(r.tobytes() in train_rows for r in _u(sets[name])), name
    test = _u(sets["test"])
    n_pool = sets["test"]["uniform_rows"]
    pool, siblings = test[:n_pool], test[n_pool:]
    assert len(siblings) > 0  # the enriched set did resample rare classes
    d_pool, _ = cKDTree(pool).query(siblings)
    d_train, _ = cKDTree(train).query(siblings)
    # Every resampled test sample is a sibling of a test-pool seed ...
    assert np.all(d_pool <= SIBLING_RADIUS)
    # ... and none is a sibling of a training sample more than chance allows: their distance to
    # training is that of independent points, several times the sibling distance.
    assert np.median(d_train) > 2 * np.median(d_pool), (np.median(d_train), np.median(d_pool))


def test_report_hand_example():
    r = report(np.array([1, 1, 1, 2, 8]), np.array([1, 1, 2, 2, 1]))
    assert r["accuracy"] == pytest.approx(0.6)
    assert r["majority_floor"] == pytest.approx(0.6)  # c1 alone: 3 of 5
    assert r["recall"][0] == pytest.approx(2 / 3) and r["recall"][1] == 1.0 and r["recall"][7] == 0.0
    assert r["macro_recall"] == pytest.approx((2 / 3 + 1 + 0) / 3)  # classes with support only
    assert r["precision"][1] == pytest.approx(0.5) and r["precision"][2] is None
    assert r["support"] == [3, 1, 0, 0, 0, 0, 0, 1]


@pytest.mark.slow
def test_chapter_metrics_keys_selection_and_predictor_and_cli(tmp_path, monkeypatch):
    from jaxclutter.cli import main as cli_main
    from jaxclutter.workspace.experiment import ExperimentConfig, run

    cfg = ExperimentConfig(evaluation=TINY, map_size=12)
    m = run(cfg, tmp_path / "run")
    on_disk = json.loads((tmp_path / "run" / "metrics.json").read_text())
    for key in ("test_accuracy", "uniform_test_accuracy", "macro_recall", "thesis_protocol_accuracy"):
        assert 0.0 <= on_disk[key] <= 1.0, key
    assert on_disk["selected_by"] == "validation"
    cands = m["evaluation"]["candidates"]
    assert m["selected"] == max(cands, key=lambda k: cands[k]["selection_score"])
    assert on_disk["checkpoint"] == f"eval/ckpt_{m['selected']}"
    predict = load_predictor(tmp_path / "run" / on_disk["checkpoint"])
    q0, goal = np.zeros((5, 3)), np.linspace(-2, 2, 10).reshape(5, 2)
    c = predict(q0, goal)
    assert c.shape == (5,) and c.dtype == np.int32 and np.all((c >= 1) & (c <= 8))
    with pytest.raises(ValueError, match=r"goal must have shape \(B, 2\)"):
        predict(q0, np.zeros((5, 3)))
    with pytest.raises(ValueError, match="goal contains NaN"):
        predict(q0, np.full((5, 2), np.nan))

    # `jaxclutter workspace label|train|map` on the same config trains and draws what run() did.
    monkeypatch.setattr(ExperimentConfig, "quick", classmethod(lambda cls: cfg))
    cli_out = tmp_path / "cli"
    assert cli_main(["workspace", "train", "--quick", "--out", str(cli_out)]) == 2  # nothing labelled yet
    for cmd in ("label", "train", "map"):
        assert cli_main(["workspace", cmd, "--quick", "--out", str(cli_out)]) == 0, cmd
    ev = json.loads((cli_out / "eval" / "evaluation.json").read_text())
    assert ev["selected"] == m["selected"] and ev["sizes"] == m["evaluation"]["sizes"]
    for name, cand in cands.items():
        assert ev["candidates"][name]["selection_score"] == cand["selection_score"], name
        assert ev["candidates"][name]["heldout"] == json.loads(json.dumps(cand["heldout"])), name
    with np.load(tmp_path / "run" / "maps.npz") as a, np.load(cli_out / "maps.npz") as b:
        assert sorted(a.files) == sorted(b.files) and any(k.endswith("_network") for k in a.files)
        for k in a.files:
            np.testing.assert_array_equal(a[k], b[k], err_msg=k)
    # Both folders get the chapter's page: every stage's part, the figures embedded.
    for folder in (tmp_path / "run", cli_out):
        md = (folder / "report.md").read_text()
        for part in ("### Data sets", "### Classifiers chosen on validation", "### Workspace maps and Table 5.2",
                     "(maps_q0_pos.png)", "(confusion_uniform.png)"):
            assert part in md, (folder.name, part)
        page = (folder / "report.html").read_text()
        assert page.count("data:image/png;base64,") == 4 and "maps_q0_pos.png" not in page
    assert on_disk["machine"]["cpu_count"] >= 1 and on_disk["config"]["map_size"] == 12


def test_uniform_set_is_kept_and_read_back(tmp_path, monkeypatch):
    label = LabelConfig(horizon=40)
    first = uniform_set(64, 5, label, tmp_path / "u")
    assert missing_sets(tmp_path) == ["train", "val", "test", "uniform", "uniform_b"]  # "u" is none of them

    def no_labelling(*a, **k):
        raise AssertionError("labelled again")

    monkeypatch.setattr(evaluation, "label_pairs", no_labelling)
    again = uniform_set(64, 5, label, tmp_path / "u")
    for k in ("q0", "goal", "classes"):
        np.testing.assert_array_equal(again[k], first[k])
    with pytest.raises(ValueError, match="another config"):
        uniform_set(64, 6, label, tmp_path / "u")


def test_load_predictor_refuses_another_models_checkpoint(tmp_path):
    from flax import nnx

    from jaxclutter import learn

    x, y = np.zeros((8, 5), np.float32), np.zeros(8, np.int32)
    learn.fit(lambda rngs: nnx.Linear(5, 8, rngs=rngs), learn.ArrayData(x, y), None, learn.TrainConfig(epochs=1),
              ckpt_dir=tmp_path / "other", meta={"network": "something.else"})
    with pytest.raises(ValueError, match="no chapter-5 classifier"):
        load_predictor(tmp_path / "other")


def test_load_predictor_equals_trained_model_and_missing_folder(tiny_sets, tmp_path):
    folder, sets = tiny_sets
    c = Candidate("p", "kinematic", (8, 8, 8), epochs=1, batch_size=256)
    model, summary = train_candidate(c, sets, tmp_path)
    u = sets["uniform"]
    predict = load_predictor(tmp_path / summary["checkpoint"])
    np.testing.assert_array_equal(predict(u["q0"], u["goal"]),
                                  predict_u(model, np.concatenate([u["q0"], u["goal"]], axis=1)))
    with pytest.raises(FileNotFoundError, match="no classifier checkpoint"):
        load_predictor(tmp_path / "nothing_here")
