"""Tests of jaxclutter.learn: metrics against hand-computed answers, losses against NumPy formulas,
and the training engine (state, streaming, resume bit for bit, early stopping, checkpoints, errors)."""

import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from flax import nnx

from jaxclutter import learn

LOSS_TOL = 1e-6  # float32 losses of O(1) values against float64 NumPy formulas


# ----------------------------------------------------------------------------------------- metrics
def test_classification_metrics_hand_example():
    # 3 classes, 8 samples. Rows = true class.
    y_true = np.array([0, 0, 0, 1, 1, 2, 2, 2])
    y_pred = np.array([0, 0, 1, 1, 2, 2, 2, 0])
    # C = [[2, 1, 0], [0, 1, 1], [1, 0, 2]]
    m = learn.classification_metrics(y_true, y_pred, 3)
    np.testing.assert_array_equal(m.confusion, [[2, 1, 0], [0, 1, 1], [1, 0, 2]])
    np.testing.assert_array_equal(m.support, [3, 2, 3])
    np.testing.assert_array_equal(m.predicted, [3, 2, 3])
    np.testing.assert_allclose(m.precision, [2 / 3, 1 / 2, 2 / 3])
    np.testing.assert_allclose(m.recall, [2 / 3, 1 / 2, 2 / 3])
    np.testing.assert_allclose(m.f1, [2 / 3, 1 / 2, 2 / 3])
    assert m.accuracy == pytest.approx(5 / 8)
    assert m.balanced_accuracy == pytest.approx((2 / 3 + 1 / 2 + 2 / 3) / 3)
    assert m.majority_floor == pytest.approx(3 / 8)
    np.testing.assert_allclose(m.confusion_row_normalised[1], [0, 0.5, 0.5])
    assert json.loads(json.dumps(m.to_json()))["confusion"][2] == [1, 0, 2]


def test_classification_metrics_undefined_entries_are_nan():
    # Class 1 never occurs and is never predicted; class 2 is predicted but never true.
    y_true = np.array([0, 0, 0, 3])
    y_pred = np.array([0, 2, 0, 3])
    m = learn.classification_metrics(y_true, y_pred, 4)
    assert np.isnan(m.recall[1]) and np.isnan(m.precision[1]) and np.isnan(m.f1[1])
    assert np.isnan(m.recall[2]) and m.precision[2] == 0.0
    assert m.precision[0] == 1.0 and m.recall[0] == pytest.approx(2 / 3)
    assert m.f1[0] == pytest.approx(2 * (2 / 3) / (1 + 2 / 3))
    assert m.balanced_accuracy == pytest.approx((2 / 3 + 1.0) / 2)  # mean over classes with samples
    assert m.majority_floor == pytest.approx(3 / 4)


def test_classification_metrics_bad_input():
    with pytest.raises(ValueError, match=r"y_pred must hold classes 0..2, got range 0..3"):
        learn.classification_metrics([0, 1], [0, 3], 3)
    with pytest.raises(ValueError, match="same shape"):
        learn.classification_metrics([0, 1], [0], 3)
    with pytest.raises(ValueError, match=r"y_true must be \(N,\)"):
        learn.classification_metrics(np.zeros((2, 2), int), np.zeros((2, 2), int), 3)
    with pytest.raises(ValueError, match="n_classes"):
        learn.confusion_matrix([0], [0], 0)


def test_roc_points_hand_example_with_ties():
    y = np.array([1, 0, 1, 1, 0, 0])
    s = np.array([0.9, 0.8, 0.8, 0.4, 0.3, 0.1])
    fpr, tpr, thr = learn.roc_points(y, s)
    # Thresholds inf, 0.9, 0.8 (tie: one pos + one neg enter together), 0.4, 0.3, 0.1.
    np.testing.assert_allclose(thr, [np.inf, 0.9, 0.8, 0.4, 0.3, 0.1])
    np.testing.assert_allclose(tpr, [0, 1 / 3, 2 / 3, 1, 1, 1])
    np.testing.assert_allclose(fpr, [0, 0, 1 / 3, 1 / 3, 2 / 3, 1])
    # AUC against the independent pair count P(s_pos > s_neg) + 0.5 P(tie).
    pos, neg = s[y == 1], s[y == 0]
    pairs = (pos[:, None] > neg[None]).mean() + 0.5 * (pos[:, None] == neg[None]).mean()
    assert learn.roc_auc(y, s) == pytest.approx(pairs)


def test_roc_auc_matches_pair_count_on_random_scores():
    rng = np.random.default_rng(3)
    y = rng.integers(0, 2, 300)
    s = np.round(rng.normal(size=300) + y, 1)  # rounded: many ties
    pos, neg = s[y == 1], s[y == 0]
    pairs = (pos[:, None] > neg[None]).mean() + 0.5 * (pos[:, None] == neg[None]).mean()
    assert learn.roc_auc(y, s) == pytest.approx(pairs, abs=1e-12)


def test_threshold_for_recall():
    y = np.array([1, 0, 1, 1, 0, 1, 0])
    s = np.array([0.95, 0.9, 0.7, 0.7, 0.5, 0.2, 0.1])
    # Positive scores sorted: 0.95, 0.7, 0.7, 0.2 (4 positives).
    assert learn.threshold_for_recall(y, s, 0.25) == pytest.approx(0.95)
    assert learn.threshold_for_recall(y, s, 0.5) == pytest.approx(0.7)   # 0.7 gives 3/4 (tie)
    assert learn.threshold_for_recall(y, s, 0.75) == pytest.approx(0.7)
    assert learn.threshold_for_recall(y, s, 1.0) == pytest.approx(0.2)
    # Property: the threshold reaches the recall and the next larger score does not.
    rng = np.random.default_rng(0)
    y2, s2 = rng.integers(0, 2, 200), rng.normal(size=200)
    for r in (0.1, 0.3, 0.9, 0.95, 0.99):
        t = learn.threshold_for_recall(y2, s2, r)
        assert (s2[y2 == 1] >= t).mean() >= r
        above = s2[s2 > t]
        if above.size:
            assert (s2[y2 == 1] >= above.min()).mean() < r
    with pytest.raises(ValueError, match=r"recall must be in \(0, 1\]"):
        learn.threshold_for_recall(y, s, 0.0)
    with pytest.raises(ValueError, match="at least one positive"):
        learn.threshold_for_recall(np.zeros(3, int), s[:3], 0.5)
    with pytest.raises(ValueError, match="both classes"):
        learn.roc_points(np.ones(3, int), s[:3])
    with pytest.raises(ValueError, match="binary labels"):
        learn.roc_points(np.array([0, 2, 1]), s[:3])


# ------------------------------------------------------------------------------------------ losses
def test_losses_against_numpy_formulas():
    rng = np.random.default_rng(1)
    z = rng.normal(size=(6, 4)).astype(np.float32) * 3
    c = np.array([0, 3, 1, 2, 2, 0])
    ref = -(z - np.log(np.exp(z.astype(np.float64)).sum(1, keepdims=True)))[np.arange(6), c]
    np.testing.assert_allclose(np.asarray(learn.softmax_ce(jnp.asarray(z), jnp.asarray(c))), ref, atol=LOSS_TOL)
    zb = np.array([-40.0, -2.0, 0.0, 1.5, 40.0], np.float32)  # large |z|: the stable form stays finite
    yb = np.array([1, 0, 1, 1, 0])
    refb = np.logaddexp(0.0, -zb.astype(np.float64)) * yb + np.logaddexp(0.0, zb.astype(np.float64)) * (1 - yb)
    got = np.asarray(learn.sigmoid_bce(jnp.asarray(zb[:, None]), jnp.asarray(yb)))
    np.testing.assert_allclose(got, refb, rtol=1e-6, atol=LOSS_TOL)
    w = learn.resolve_loss("sigmoid_bce", class_weights=(0.5, 4.0))
    np.testing.assert_allclose(np.asarray(w(jnp.asarray(zb), jnp.asarray(yb))),
                               refb * np.where(yb == 1, 4.0, 0.5), rtol=1e-6, atol=LOSS_TOL)
    with pytest.raises(ValueError, match="loss must be one of"):
        learn.resolve_loss("mse")


# ------------------------------------------------------------------------------------------ models
class _MLP(nnx.Module):
    def __init__(self, rngs, n_in=2, n_out=2):
        self.a = nnx.Linear(n_in, 16, rngs=rngs)
        self.b = nnx.Linear(16, n_out, rngs=rngs)

    def __call__(self, x):
        return self.b(jnp.tanh(self.a(x)))


class _Mix(nnx.Module):
    """Two inputs (an image and a point set), BatchNorm statistics and dropout: every kind of state."""

    def __init__(self, rngs):
        self.conv = nnx.Conv(1, 3, (3, 3), rngs=rngs)
        self.pt = nnx.Linear(3, 3, rngs=rngs)
        self.bn = nnx.BatchNorm(6, rngs=rngs)
        self.drop = nnx.Dropout(0.3, rngs=rngs)
        self.out = nnx.Linear(6, 3, rngs=rngs)

    def __call__(self, x):
        a = self.conv(x["image"]).mean(axis=(1, 2))
        b = self.pt(x["points"]).max(axis=1)
        return self.out(self.drop(self.bn(jnp.concatenate([a, b], -1))))


def _blobs(n, seed=0):
    """Two Gaussian blobs in 2-D, labels 0/1 (linearly separable up to a few points)."""
    rng = np.random.default_rng(seed)
    y = rng.integers(0, 2, n)
    x = rng.normal(size=(n, 2)).astype(np.float32) * 0.5 + np.where(y[:, None] == 1, 1.5, -1.5).astype(np.float32)
    return x, y.astype(np.int32)


def _mix_data(n=48, seed=0):
    rng = np.random.default_rng(seed)
    x = {"image": rng.normal(size=(n, 5, 5, 1)).astype(np.float32),
         "points": rng.normal(size=(n, 4, 3)).astype(np.float32)}
    y = ((x["image"].mean((1, 2, 3)) > 0).astype(np.int32) + (x["points"][:, :, 0].mean(1) > 0)).astype(np.int32)
    return x, y


def _state_leaves(model):
    return [np.asarray(a) for a in jax.tree_util.tree_leaves(nnx.state(model))
            if not jnp.issubdtype(jnp.asarray(a).dtype, jax.dtypes.prng_key)]


# ----------------------------------------------------------------------------------------- trainer
def test_fit_learns_blobs_and_returns_a_typed_result():
    x, y = _blobs(512)
    xv, yv = _blobs(256, seed=1)
    cfg = learn.TrainConfig(epochs=5, batch_size=64, learning_rate=2e-2)
    r = learn.fit(_MLP, learn.ArrayData(x, y), learn.ArrayData(xv, yv), cfg)
    assert isinstance(r, learn.TrainResult) and r.epochs_run == 5 and not r.stopped_early
    assert [h.epoch for h in r.history] == [1, 2, 3, 4, 5] and r.resumed_from is None
    assert r.history[-1].loss < 0.5 * r.history[0].loss
    assert r.history[-1].val_accuracy > 0.95  # the blobs are 3 sigma apart
    assert r.latest_checkpoint is None and r.best_checkpoint is None
    pred = learn.predict(r.model, xv, batch_size=100).argmax(-1)
    m = learn.classification_metrics(yv, pred, 2)
    assert m.accuracy == pytest.approx(r.history[-1].val_accuracy)
    assert learn.predict(r.model, xv[:0]).shape == (0, 2)


def test_warmup_cosine_schedule_for_a_single_step_run():
    """One epoch of one batch: the schedule still has a warm-up and a decay step (optax refuses a
    zero-length cosine phase), starts at 0 and ends at the final fraction of the peak rate."""
    cfg = learn.TrainConfig(epochs=1, batch_size=64, learning_rate=1e-2)
    tx = learn.make_optimizer(cfg, steps_per_epoch=1)
    params = {"w": jnp.ones(3)}
    state = tx.init(params)
    updates, _ = tx.update({"w": jnp.ones(3)}, state, params)
    assert np.all(np.isfinite(np.asarray(updates["w"])))
    x, y = _blobs(32)
    r = learn.fit(_MLP, learn.ArrayData(x, y), None, cfg)
    assert r.epochs_run == 1 and np.isfinite(r.history[0].loss)


def test_fit_binary_logits_with_balanced_accuracy_monitor():
    x, y = _blobs(256)
    cfg = learn.TrainConfig(epochs=3, batch_size=32, learning_rate=2e-2, loss="sigmoid_bce",
                            monitor="val_balanced_accuracy")
    r = learn.fit(lambda rngs: _MLP(rngs, n_out=1), learn.ArrayData(x, y), learn.ArrayData(x, y), cfg)
    assert r.history[-1].val_balanced_accuracy > 0.95
    scores = learn.predict(r.best_model, x)[:, 0]
    t = learn.threshold_for_recall(y, scores, 0.99)
    assert (scores[y == 1] >= t).mean() >= 0.99


@pytest.mark.slow
@pytest.mark.parametrize("source", ["arrays", "stream"])
def test_resume_continues_bit_identically(tmp_path, source):
    """4 epochs straight == 2 epochs, stop, resume for 2: identical parameters, batch statistics and
    history (a model with BatchNorm, dropout and two inputs)."""
    x, y = _mix_data()
    if source == "arrays":
        train = learn.ArrayData(x, y)
    else:
        train = learn.StreamData(lambda ep: learn.array_batches(x, y, 12, shuffle_seed=ep), steps_per_epoch=4)
    val = learn.ArrayData(x, y)
    cfg = learn.TrainConfig(epochs=4, batch_size=12, learning_rate=1e-2)
    full = learn.fit(_Mix, train, val, cfg, ckpt_dir=tmp_path / "a")

    class Stop(Exception):
        pass

    def stop_after_2(stats):
        if stats.epoch == 2:
            raise Stop

    with pytest.raises(Stop):
        learn.fit(_Mix, train, val, cfg, ckpt_dir=tmp_path / "b", on_epoch=stop_after_2)
    resumed = learn.fit(_Mix, train, val, cfg, ckpt_dir=tmp_path / "b")
    assert resumed.resumed_from == 2 and resumed.epochs_run == 4
    assert [h.loss for h in resumed.history] == [h.loss for h in full.history]
    for a, b in zip(_state_leaves(full.model), _state_leaves(resumed.model), strict=True):
        np.testing.assert_array_equal(a, b)
    bn_var = np.asarray(full.model.bn.var[...])
    assert not np.allclose(bn_var, 1.0)  # the batch statistics did move (the test compares something)
    # Eval mode: dropout off and running statistics, so predictions do not depend on the batch.
    p_all = learn.predict(full.model, x)
    p_one = learn.predict(full.model, jax.tree_util.tree_map(lambda a: a[:1], x))
    np.testing.assert_allclose(p_one[0], p_all[0], rtol=1e-5, atol=1e-6)
    # The checkpoint folder reloads to the same model, and refuses another config.
    loaded = learn.load_model(tmp_path / "b", _Mix, which="latest")
    for a, b in zip(_state_leaves(full.model), _state_leaves(loaded), strict=True):
        np.testing.assert_array_equal(a, b)
    with pytest.raises(ValueError, match="another TrainConfig"):
        learn.fit(_Mix, train, val, learn.TrainConfig(epochs=5, batch_size=12, learning_rate=1e-2),
                  ckpt_dir=tmp_path / "b")


def test_early_stopping_keeps_the_best_checkpoint(tmp_path):
    x, y = _blobs(128)
    # min_delta no change can reach: epoch 1 is the best, then 2 epochs without improvement stop it.
    cfg = learn.TrainConfig(epochs=10, batch_size=32, learning_rate=1e-2, patience=2, min_delta=1e9)
    r = learn.fit(_MLP, learn.ArrayData(x, y), learn.ArrayData(x, y), cfg, ckpt_dir=tmp_path)
    assert r.stopped_early and r.epochs_run == 3 and r.best_epoch == 1
    assert r.best_checkpoint.name == "1" and r.latest_checkpoint.name == "3"
    info = learn.checkpoint_info(tmp_path)
    assert (info.latest_epoch, info.best_epoch, len(info.history)) == (3, 1, 3)
    best = learn.load_model(tmp_path, _MLP)
    latest = learn.load_model(tmp_path, _MLP, which="latest")
    for a, b in zip(learn.parameter_leaves(best), learn.parameter_leaves(r.best_model), strict=True):
        np.testing.assert_array_equal(a, b)
    for a, b in zip(learn.parameter_leaves(latest), learn.parameter_leaves(r.model), strict=True):
        np.testing.assert_array_equal(a, b)
    assert any(not np.array_equal(a, b) for a, b in
               zip(learn.parameter_leaves(best), learn.parameter_leaves(latest)))
    # Calling again after the stop trains nothing more and reports the same run.
    again = learn.fit(_MLP, learn.ArrayData(x, y), learn.ArrayData(x, y), cfg, ckpt_dir=tmp_path)
    assert again.resumed_from == 3 and again.epochs_run == 3 and again.best_epoch == 1


def test_fit_bad_inputs(tmp_path):
    x, y = _blobs(64)
    cfg = learn.TrainConfig(epochs=1, batch_size=16)
    with pytest.raises(ValueError, match=r"x\['points'\] has shape \(3, 2\), expected leading size 4"):
        learn.ArrayData({"image": np.zeros((4, 2)), "points": np.zeros((3, 2))}, np.zeros(4))
    xn = x.copy()
    xn[5, 0] = np.nan
    with pytest.raises(ValueError, match="NaN or inf"):
        learn.ArrayData(xn, y)
    with pytest.raises(ValueError, match="patience needs validation data"):
        learn.fit(_MLP, learn.ArrayData(x, y), None, learn.TrainConfig(patience=2))
    with pytest.raises(ValueError, match="TrainConfig.optimizer"):
        learn.TrainConfig(optimizer="lbfgs")
    with pytest.raises(ValueError, match="needs a built-in loss"):
        learn.TrainConfig(loss=lambda z, t: z.sum(), monitor="val_accuracy")
    with pytest.raises(ValueError, match="steps_per_epoch"):
        learn.StreamData(lambda ep: iter(()), 0)
    with pytest.raises(ValueError, match="yielded no batches"):
        learn.fit(_MLP, learn.StreamData(lambda ep: iter(()), 2), None, cfg)
    (tmp_path / "file").write_text("x")
    with pytest.raises(ValueError, match="not a folder"):
        learn.fit(_MLP, learn.ArrayData(x, y), None, cfg, ckpt_dir=tmp_path / "file")
    with pytest.raises(FileNotFoundError, match="train_config.json missing"):
        learn.load_model(tmp_path / "nothing", _MLP)


def test_fit_streams_from_a_sharded_dataset_split_by_scene(tmp_path):
    """Train from the shared shard format without loading it whole; validation on other scenes."""
    from jaxclutter.utils import shards

    x, y = _blobs(240)
    writer = shards.ShardWriter(tmp_path, "test.blobs/1", {"n": 240}, n_shards=4)
    for i in range(4):
        rows = slice(60 * i, 60 * (i + 1))
        writer.write(i, shards.ShardContent(rows={"x": x[rows], "y": y[rows],
                                                  "scene": np.arange(60 * i, 60 * (i + 1)) // 12}))
    writer.finish()
    reader = shards.ShardReader(tmp_path)
    split = reader.split("scene", (0.75, 0.25), seed=0)
    train = learn.shard_stream(reader, "x", "y", 16, mask=split == 0, seed=1)
    assert train.steps_per_epoch == int((split == 0).sum()) // 16
    val_rows = reader.load(["x", "y"])
    val = learn.ArrayData(val_rows["x"][split == 1], val_rows["y"][split == 1])
    r = learn.fit(_MLP, train, val, learn.TrainConfig(epochs=2, learning_rate=2e-2))
    assert r.history[-1].val_accuracy > 0.9
    with pytest.raises(ValueError, match="make no batch"):
        learn.shard_stream(reader, ["x"], "y", 10_000)
