"""Classifier of thesis 5.1.1: a 4-layer tanh MLP from u = [q0; goal] to the 8 classes of Table 5.1.

* :class:`Classifier` (Flax NNX): 4 linear layers (3 hidden + output), tanh, weights drawn as in
  Eq. (5.3), ``W ~ N(0, 1/n_in)`` (the thesis calls it Xavier; in Flax's naming it is LeCun-normal),
  logits whose softmax is Eq. (5.4). The input is always u = [q0; goal] (Eq. 5.2); with
  ``encoding="kinematic"`` the network first appends fixed, parameter-free functions of u (cos/sin
  of the absolute link angles, the current end-effector position and the goal offset from it), so
  the first layer need not learn the arm's forward kinematics. ``encoding="raw"`` is the thesis's
  plain scaled u.
* Loss: negative log-likelihood of the softmax, Eq. (5.5), averaged over the batch.
* :func:`train`: SGD (with momentum) or Adam through the project's one training engine,
  :func:`jaxclutter.learn.fit` (a jitted ``lax.scan`` epoch, orbax checkpoints after every epoch,
  resume from the latest one, the best validation-accuracy checkpoint kept beside it). Classes are
  1..8 here and 0..7 inside the engine.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any, Callable, Sequence

import jax
import jax.numpy as jnp
import numpy as np
from flax import nnx

from jaxclutter import learn
from jaxclutter.workspace.labels import N_CLASSES

INPUT_SCALE = np.array([np.deg2rad(120.0)] * 3 + [3.0, 3.0], np.float32)
"""u is divided by this (joint limit, goal extent) so every input lies in [-1, 1]."""


_List = getattr(nnx, "List", list)  # nnx.List since flax 0.12; a plain list before

ENCODINGS = {"raw": 5, "kinematic": 15}
"""Input encodings and their widths."""


def encode(u: jax.Array, encoding: str) -> jax.Array:
    """Fixed encoding of u (..., 5) = [q0 (3) rad; goal (2) m]: (..., 5) raw or (..., 15) kinematic."""
    x = u / jnp.asarray(INPUT_SCALE, u.dtype)
    if encoding == "raw":
        return x
    phi = jnp.cumsum(u[..., :3], axis=-1)  # absolute link angles of the planar arm
    c, s = jnp.cos(phi), jnp.sin(phi)
    p = jnp.stack([c.sum(-1), s.sum(-1)], axis=-1) / 3.0  # end effector at q0, 1 m links, / reach
    return jnp.concatenate([x, c, s, p, x[..., 3:] - p], axis=-1)


class Classifier(nnx.Module):
    """MLP u (5,) -> logits (8,), Eq. (5.2)-(5.4).

    Args:
      hidden: widths of the 3 hidden layers (4 linear layers in all).
      encoding: "kinematic" (default) or "raw", see the module docstring.
      rngs: NNX random streams (``nnx.Rngs(seed)``).
    """

    def __init__(self, hidden: tuple[int, ...] = (256, 256, 256), encoding: str = "kinematic", *,
                 rngs: nnx.Rngs):
        if encoding not in ENCODINGS:
            raise ValueError(f"encoding must be one of {ENCODINGS}, got {encoding!r}")
        self.encoding = encoding
        init = nnx.initializers.lecun_normal()  # Eq. (5.3): variance 1 / n_in
        sizes = (ENCODINGS[encoding], *hidden, N_CLASSES)
        self.layers = _List([nnx.Linear(a, b, kernel_init=init, rngs=rngs) for a, b in zip(sizes[:-1], sizes[1:])])

    def __call__(self, u: jax.Array) -> jax.Array:
        """u: (..., 5) [q0 rad; goal m] -> (..., 8) logits (class c_i at index i - 1)."""
        x = encode(u, self.encoding)
        for layer in self.layers[:-1]:
            x = jnp.tanh(layer(x))
        return self.layers[-1](x)


def nll_loss(logits: jax.Array, classes: jax.Array) -> jax.Array:
    """Mean NLL of the softmax, Eq. (5.4)-(5.5). logits (B, 8); classes (B,) in 1..8. Returns ()."""
    return learn.softmax_ce(logits, classes - 1).mean()


@dataclasses.dataclass(frozen=True)
class TrainConfig:
    """Training settings.

    Attributes:
      optimizer: "adam" or "sgd" (SGD with Nesterov momentum).
      learning_rate: peak learning rate (cosine decay to 1 % over the run after a 2 % warm-up).
      momentum: SGD momentum.
      batch_size: minibatch size.
      epochs: passes over the training split.
      hidden: hidden widths (3 hidden layers -> 4 layers).
      encoding: input encoding of :class:`Classifier`.
      seed: initialisation and shuffling seed.
    """

    optimizer: str = "adam"
    learning_rate: float = 3e-3
    momentum: float = 0.9
    batch_size: int = 4096
    epochs: int = 60
    hidden: tuple[int, ...] = (256, 256, 256)
    encoding: str = "kinematic"
    seed: int = 0

    def __post_init__(self):
        if self.optimizer not in ("adam", "sgd"):
            raise ValueError(f"TrainConfig.optimizer must be 'adam' or 'sgd', got {self.optimizer!r}")
        if len(self.hidden) != 3:
            raise ValueError(f"TrainConfig.hidden must give 3 hidden widths (4 layers), got {self.hidden}")
        if self.encoding not in ENCODINGS:
            raise ValueError(f"TrainConfig.encoding must be one of {sorted(ENCODINGS)}, got {self.encoding!r}")
        for name in ("batch_size", "epochs"):
            if not (isinstance(getattr(self, name), int) and getattr(self, name) >= 1):
                raise ValueError(f"TrainConfig.{name} must be a positive int, got {getattr(self, name)!r}")
        if not self.learning_rate > 0:
            raise ValueError(f"TrainConfig.learning_rate must be > 0, got {self.learning_rate!r}")

    def to_json(self) -> dict:
        d = dataclasses.asdict(self)
        d["hidden"] = list(self.hidden)
        return d

    def engine_config(self) -> learn.TrainConfig:
        """The :class:`jaxclutter.learn.TrainConfig` of this run (warm-up cosine schedule, NLL loss)."""
        return learn.TrainConfig(epochs=self.epochs, batch_size=self.batch_size, optimizer=self.optimizer,
                                 learning_rate=self.learning_rate, momentum=self.momentum, loss="softmax_ce",
                                 monitor="val_accuracy", seed=self.seed)

    def make_model(self, rngs: nnx.Rngs) -> "Classifier":
        """The :class:`Classifier` of these settings (the ``make_model`` of :func:`jaxclutter.learn.fit`)."""
        return Classifier(self.hidden, self.encoding, rngs=rngs)


def train(cfg: TrainConfig, X_train: np.ndarray, y_train: np.ndarray, X_val: np.ndarray, y_val: np.ndarray,
          ckpt_dir: str | Path | None = None, progress: Callable[[learn.EpochStats], None] | None = None,
          mesh: Any = None) -> learn.TrainResult:
    """Trains a :class:`Classifier` with :func:`jaxclutter.learn.fit`, resuming from ``ckpt_dir``.

    Args:
      cfg: settings.
      X_train: (N, 5) inputs u [rad, m]; y_train: (N,) classes 1..8. X_val, y_val likewise.
      ckpt_dir: checkpoint folder (layout of :mod:`jaxclutter.learn.trainer`); if it holds a run of
        this config the run resumes after its last epoch. None: no checkpoints.
      progress: called after each epoch with its :class:`jaxclutter.learn.EpochStats`.
      mesh: optional ``jax.sharding.Mesh`` (:func:`jaxclutter.parallel.make_mesh`) for data-parallel
        training; the minibatch size must be a multiple of the number of devices. None: one device.

    Returns:
      :class:`jaxclutter.learn.TrainResult`; ``model`` is the network after the last epoch (the
      chapter's results use it), ``best_model`` the one of the best validation accuracy.
    """
    X_train, y_train = np.asarray(X_train, np.float32), np.asarray(y_train, np.int32)
    if X_train.ndim != 2 or X_train.shape[1] != 5 or y_train.shape != (X_train.shape[0],):
        raise ValueError(f"X_train must be (N, 5) and y_train (N,), got {X_train.shape} and {y_train.shape}")
    if not np.isfinite(X_train).all():
        raise ValueError("X_train contains NaN or inf")
    if y_train.min() < 1 or y_train.max() > N_CLASSES:
        raise ValueError(f"y_train must hold classes 1..{N_CLASSES}, got range {y_train.min()}..{y_train.max()}")
    train_data = learn.ArrayData(X_train, y_train - 1)
    val_data = learn.ArrayData(np.asarray(X_val, np.float32), np.asarray(y_val, np.int32) - 1)
    return learn.fit(cfg.make_model, train_data, val_data, cfg.engine_config(), ckpt_dir=ckpt_dir, mesh=mesh,
                     progress=progress, meta=cfg.to_json())


def time_to_target(history: Sequence[learn.EpochStats], target_accuracy: float) -> float | None:
    """Training seconds at which the validation accuracy first reached ``target_accuracy`` (None: never)."""
    return next((h.seconds for h in history if h.val_accuracy >= target_accuracy), None)


def predict_classes(model: Classifier, X: np.ndarray, batch: int = 65536) -> np.ndarray:
    """Classes (N,) int32 in 1..8 of the inputs u (N, 5) [rad, m], in jitted chunks of ``batch``."""
    X = np.asarray(X, np.float32)
    if len(X) == 0:
        return np.empty(0, np.int32)
    return (learn.predict(model, X, batch).argmax(-1) + 1).astype(np.int32)


def load_classifier(ckpt_dir: str | Path, which: str = "latest") -> Classifier:
    """The :class:`Classifier` of a checkpoint folder written by :func:`train` ("latest" or "best")."""
    info = learn.checkpoint_info(ckpt_dir)
    d = dict(info.meta)
    d["hidden"] = tuple(d["hidden"])
    return learn.load_model(ckpt_dir, TrainConfig(**d).make_model, which=which)


def classification_report(y_true: np.ndarray, y_pred: np.ndarray) -> dict[str, Any]:
    """Accuracy, row-normalised confusion matrix (Fig. 5.4) and per-class precision/recall.

    Args:
      y_true, y_pred: (N,) classes 1..8.

    Returns:
      dict: accuracy, balanced_accuracy, confusion (8, 8) counts (row = true class),
      confusion_row_normalised (8, 8), precision (8,), recall (8,), f1 (8,), support (8,),
      majority_floor. Precision/recall of a class with no prediction/support is NaN
      (:func:`jaxclutter.learn.classification_metrics` with classes shifted to 0..7).
    """
    m = learn.classification_metrics(np.asarray(y_true) - 1, np.asarray(y_pred) - 1, N_CLASSES)
    return {"accuracy": m.accuracy if m.support.sum() else 0.0, "balanced_accuracy": m.balanced_accuracy,
            "confusion": m.confusion, "confusion_row_normalised": m.confusion_row_normalised,
            "precision": m.precision, "recall": m.recall, "f1": m.f1, "support": m.support,
            "majority_floor": m.majority_floor}
