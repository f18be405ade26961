"""One training engine (Flax NNX + optax + orbax) and classification metrics for every chapter.

Public API (other chapters code against these names):

Training (:mod:`~jaxclutter.learn.trainer`, the host edge that compiles):
  * ``fit(make_model, train, val, config, *, ckpt_dir=None, mesh=None, on_epoch=None, meta=None)
    -> TrainResult``: ``make_model(nnx.Rngs(config.seed)) -> nnx.Module`` mapping an input pytree to
    outputs; ``train``/``val`` are :class:`ArrayData` or :class:`StreamData` (``val`` may be None).
  * ``TrainConfig`` (epochs, batch_size, optimizer "adam"/"adamw"/"sgd", learning_rate, schedule,
    loss "softmax_ce"/"sigmoid_bce"/callable, class_weights, monitor, patience, min_delta, seed, ...).
  * ``TrainResult`` (model, best_model, history: tuple[EpochStats], best_epoch, epochs_run,
    stopped_early, resumed_from, seconds, latest_checkpoint, best_checkpoint, config) and
    ``EpochStats`` (epoch, loss, val_loss, val_accuracy, val_balanced_accuracy, seconds).
  * ``load_model(ckpt_dir, make_model, *, which="best") -> nnx.Module`` (eval mode);
    ``checkpoint_info(ckpt_dir) -> CheckpointInfo`` (train config, meta, epochs, history).
  * ``predict(model, x, batch_size=65536, *, mesh=None) -> outputs`` (NumPy, eval mode, chunked).
  * ``make_optimizer(config, steps_per_epoch)``, ``epoch_key(seed, epoch)``, ``parameter_leaves(model)``.

Data (:mod:`~jaxclutter.learn.data`):
  * ``ArrayData(x, y)``: in memory, moved to the device once; ``x`` any pytree of arrays with
    leading size N (a dict of images and point sets for a model with several inputs), ``y`` (N,).
  * ``StreamData(batches, steps_per_epoch)``: ``batches(epoch) -> iterable of (x, y)`` from the host
    one batch prefetched to the device.
  * ``shard_stream(reader, inputs, label, batch_size, *, mask=None, seed=0, shards_in_memory=1)
    -> StreamData`` over a :class:`jaxclutter.utils.shards.ShardReader` (the shared dataset format).
  * ``array_batches(x, y, batch_size, *, shuffle_seed=None)``: host batches of in-memory arrays.

Losses (:mod:`~jaxclutter.learn.losses`): ``softmax_ce``, ``sigmoid_bce``, ``LOSSES``, ``resolve_loss``.

Metrics (:mod:`~jaxclutter.learn.metrics`, NumPy, classes 0..K-1):
  * ``classification_metrics(y_true, y_pred, n_classes) -> ClassificationMetrics`` (confusion,
    support, predicted, precision, recall, f1, accuracy, balanced_accuracy, majority_floor,
    confusion_row_normalised, to_json()); ``confusion_matrix(y_true, y_pred, n_classes)``.
  * Binary scores: ``roc_points(y_true, scores) -> (fpr, tpr, thresholds)``, ``roc_auc``,
    ``threshold_for_recall(y_true, scores, recall) -> threshold``.
"""

from jaxclutter.learn.data import ArrayData, StreamData, array_batches, shard_stream
from jaxclutter.learn.losses import LOSSES, resolve_loss, sigmoid_bce, softmax_ce
from jaxclutter.learn.metrics import (
    ClassificationMetrics,
    classification_metrics,
    confusion_matrix,
    roc_auc,
    roc_points,
    threshold_for_recall,
)
from jaxclutter.learn.trainer import (
    MONITORS,
    CheckpointInfo,
    EpochStats,
    TrainConfig,
    TrainResult,
    checkpoint_info,
    epoch_key,
    fit,
    load_model,
    make_optimizer,
    parameter_leaves,
    predict,
)

__all__ = [
    "fit", "TrainConfig", "TrainResult", "EpochStats", "ArrayData", "StreamData", "array_batches", "shard_stream",
    "load_model", "checkpoint_info", "CheckpointInfo", "predict", "make_optimizer", "epoch_key",
    "parameter_leaves", "MONITORS", "LOSSES", "resolve_loss", "softmax_ce", "sigmoid_bce",
    "classification_metrics", "ClassificationMetrics", "confusion_matrix", "roc_points", "roc_auc",
    "threshold_for_recall",
]
