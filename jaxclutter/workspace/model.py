"""Classifier of thesis 5.1.1: a 4-layer tanh MLP from u = [q0; goal] to the 8 classes of Table 5.1.

* :class:`Classifier` (Flax NNX): 4 linear layers (3 hidden + output), tanh, weights drawn as in
  Eq. (5.3), ``W ~ N(0, 1/n_in)`` (the thesis calls it Xavier; in Flax's naming it is LeCun-normal),
  logits whose softmax is Eq. (5.4). The input is always u = [q0; goal] (Eq. 5.2); with
  ``encoding="kinematic"`` the network first appends fixed, parameter-free functions of u (cos/sin
  of the absolute link angles, the current end-effector position and the goal offset from it), so
  the first layer need not learn the arm's forward kinematics. ``encoding="raw"`` is the thesis's
  plain scaled u.
* Loss: negative log-likelihood of the softmax, Eq. (5.5), averaged over the batch.
* :func:`train`: SGD (with momentum) or Adam through optax; one jitted call runs a whole epoch as a
  ``lax.scan`` over minibatches; orbax checkpoints after every epoch, and a run resumes from the
  latest checkpoint in its folder.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import time
from pathlib import Path
from typing import Any, Callable

import jax
import jax.numpy as jnp
import numpy as np
import optax
from flax import nnx

from jaxclutter.parallel import map_batched
from jaxclutter.workspace.labels import N_CLASSES
from jaxclutter.utils.io import atomic_write_json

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
    return optax.softmax_cross_entropy_with_integer_labels(logits, classes - 1).mean()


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


def make_optimizer(cfg: TrainConfig, steps_per_epoch: int) -> optax.GradientTransformation:
    """optax SGD or Adam with a warm-up + cosine learning-rate schedule."""
    total = max(cfg.epochs * steps_per_epoch, 1)
    sched = optax.warmup_cosine_decay_schedule(0.0, cfg.learning_rate, max(total // 50, 1), total,
                                               end_value=cfg.learning_rate * 0.01)
    if cfg.optimizer == "adam":
        return optax.adam(sched)
    return optax.sgd(sched, momentum=cfg.momentum, nesterov=True)


def make_epoch_fn(graphdef, tx: optax.GradientTransformation, batch_size: int, mesh: Any = None):
    """Jitted epoch: (params, opt_state, X (N, 5), y (N,), key) -> (params, opt_state, mean loss).

    With a ``mesh`` (data parallel, :mod:`jaxclutter.parallel`) the caller replicates params, optimiser
    state and data; each minibatch is constrained to be split over the mesh's batch axis, so every
    device computes the gradient of its slice and XLA all-reduces the mean.
    """
    if mesh is not None:
        from jax.sharding import NamedSharding, PartitionSpec as P

        from jaxclutter.parallel import BATCH_AXIS

        x_spec = NamedSharding(mesh, P(None, BATCH_AXIS, None))
        y_spec = NamedSharding(mesh, P(None, BATCH_AXIS))

    def loss_fn(params, xb, yb):
        return nll_loss(nnx.merge(graphdef, params)(xb), yb)

    def step(carry, batch):
        params, opt_state = carry
        loss, grads = jax.value_and_grad(loss_fn)(params, *batch)
        updates, opt_state = tx.update(grads, opt_state, params)
        return (optax.apply_updates(params, updates), opt_state), loss

    @jax.jit
    def epoch(params, opt_state, X, y, key):
        n_steps = X.shape[0] // batch_size
        perm = jax.random.permutation(key, X.shape[0])[: n_steps * batch_size]
        xb = X[perm].reshape(n_steps, batch_size, X.shape[1])
        yb = y[perm].reshape(n_steps, batch_size)
        if mesh is not None:
            xb = jax.lax.with_sharding_constraint(xb, x_spec)
            yb = jax.lax.with_sharding_constraint(yb, y_spec)
        (params, opt_state), losses = jax.lax.scan(step, (params, opt_state), (xb, yb))
        return params, opt_state, losses.mean()

    return epoch


def make_predict_fn(graphdef, batch: int = 65536):
    """Host helper: (params, X (N, 5)) -> classes (N,) int32 in 1..8, in jitted chunks."""
    fn = jax.jit(lambda params, x: jnp.argmax(nnx.merge(graphdef, params)(x), axis=-1).astype(jnp.int32) + 1)

    def predict(params, X):
        X = np.asarray(X, np.float32)
        if len(X) == 0:
            return np.empty(0, np.int32)
        return map_batched(functools.partial(fn, params), X, chunk=batch)

    return predict


def _checkpoint_manager(ckpt_dir: Path):
    import orbax.checkpoint as ocp

    return ocp.CheckpointManager(ckpt_dir.resolve(), options=ocp.CheckpointManagerOptions(max_to_keep=2, create=True))


def train(cfg: TrainConfig, X_train: np.ndarray, y_train: np.ndarray, X_val: np.ndarray, y_val: np.ndarray,
          ckpt_dir: str | Path | None = None, target_accuracy: float | None = None,
          progress: Callable[[dict], None] | None = None, mesh: Any = None) -> dict[str, Any]:
    """Trains a :class:`Classifier`, checkpointing every epoch and resuming from ``ckpt_dir``.

    Args:
      cfg: settings.
      X_train: (N, 5) inputs u [rad, m]; y_train: (N,) classes 1..8. X_val, y_val likewise.
      ckpt_dir: orbax checkpoint folder; if it holds a checkpoint of this config the run resumes
        after its last epoch. None: no checkpoints.
      target_accuracy: record the wall time at which validation accuracy first reaches this.
      progress: called after each epoch with the history row.
      mesh: optional ``jax.sharding.Mesh`` (:func:`jaxclutter.parallel.make_mesh`) for data-parallel
        training; the minibatch size must be a multiple of the number of devices. None: one device.

    Returns:
      dict with "graphdef", "params", "history" (list of per-epoch rows: epoch, loss, val_accuracy,
      seconds), "seconds" (training wall time of this call), "time_to_target" (s or None),
      "resumed_from" (epoch or None) and "config".
    """
    X_train, y_train = np.asarray(X_train, np.float32), np.asarray(y_train, np.int32)
    if X_train.ndim != 2 or X_train.shape[1] != 5 or y_train.shape != (X_train.shape[0],):
        raise ValueError(f"X_train must be (N, 5) and y_train (N,), got {X_train.shape} and {y_train.shape}")
    if not np.isfinite(X_train).all():
        raise ValueError("X_train contains NaN or inf")
    if y_train.min() < 1 or y_train.max() > N_CLASSES:
        raise ValueError(f"y_train must hold classes 1..{N_CLASSES}, got range {y_train.min()}..{y_train.max()}")
    batch = min(cfg.batch_size, len(X_train))
    n_dev = 1 if mesh is None else mesh.devices.size
    if batch % n_dev:
        raise ValueError(f"batch size {batch} must be a multiple of the {n_dev} devices of the mesh")
    steps = len(X_train) // batch
    model = Classifier(cfg.hidden, cfg.encoding, rngs=nnx.Rngs(cfg.seed))
    graphdef, params = nnx.split(model)
    tx = make_optimizer(cfg, steps)
    opt_state = tx.init(params)
    epoch_fn = make_epoch_fn(graphdef, tx, batch, mesh)
    predict = make_predict_fn(graphdef)
    key = jax.random.PRNGKey(cfg.seed)
    history: list[dict] = []
    start_epoch, resumed = 0, None
    mngr = None
    if ckpt_dir is not None:
        ckpt_dir = Path(ckpt_dir)
        ckpt_dir.mkdir(parents=True, exist_ok=True)
        cfg_path = ckpt_dir / "train_config.json"
        if cfg_path.exists() and json.loads(cfg_path.read_text()) != cfg.to_json():
            raise ValueError(f"{ckpt_dir} holds checkpoints of another TrainConfig; use a fresh folder")
        atomic_write_json(cfg_path, cfg.to_json())
        mngr = _checkpoint_manager(ckpt_dir)
        latest = mngr.latest_step()
        if latest is not None:
            import orbax.checkpoint as ocp

            abstract = {"params": params, "opt_state": opt_state, "key": key}
            restored = mngr.restore(latest, args=ocp.args.StandardRestore(abstract))
            params, opt_state, key = restored["params"], restored["opt_state"], restored["key"]
            hist_path = ckpt_dir / "history.json"
            history = json.loads(hist_path.read_text()) if hist_path.exists() else []
            history = [h for h in history if h["epoch"] <= latest]
            start_epoch, resumed = latest, latest
    Xd, yd = jnp.asarray(X_train), jnp.asarray(y_train)
    if mesh is not None:
        from jaxclutter.parallel import replicate

        params, opt_state, Xd, yd = replicate((params, opt_state, Xd, yd), mesh)
    t0 = time.perf_counter()
    time_to_target = None
    for ep in range(start_epoch, cfg.epochs):
        key, k_ep = jax.random.split(key)
        params, opt_state, loss = epoch_fn(params, opt_state, Xd, yd, k_ep)
        val_acc = float(np.mean(predict(params, X_val) == np.asarray(y_val))) if len(X_val) else float("nan")
        row = {"epoch": ep + 1, "loss": float(loss), "val_accuracy": val_acc,
               "seconds": time.perf_counter() - t0}
        history.append(row)
        if target_accuracy is not None and time_to_target is None and val_acc >= target_accuracy:
            time_to_target = row["seconds"]
        if mngr is not None:
            import orbax.checkpoint as ocp

            mngr.save(ep + 1, args=ocp.args.StandardSave({"params": params, "opt_state": opt_state, "key": key}))
            mngr.wait_until_finished()
            atomic_write_json(ckpt_dir / "history.json", history)
        if progress:
            progress(row)
    if mngr is not None:
        mngr.close()
    return {"graphdef": graphdef, "params": params, "history": history, "seconds": time.perf_counter() - t0,
            "time_to_target": time_to_target, "resumed_from": resumed, "config": cfg.to_json()}


def load_classifier(ckpt_dir: str | Path) -> tuple[Any, Any]:
    """(graphdef, params) of the latest checkpoint in ``ckpt_dir`` (written by :func:`train`)."""
    import orbax.checkpoint as ocp

    ckpt_dir = Path(ckpt_dir)
    cfg_path = ckpt_dir / "train_config.json"
    if not cfg_path.exists():
        raise FileNotFoundError(f"no classifier checkpoint in {ckpt_dir} (train_config.json missing)")
    d = json.loads(cfg_path.read_text())
    d["hidden"] = tuple(d["hidden"])
    cfg = TrainConfig(**d)
    graphdef, params = nnx.split(Classifier(cfg.hidden, cfg.encoding, rngs=nnx.Rngs(cfg.seed)))
    mngr = _checkpoint_manager(ckpt_dir)
    latest = mngr.latest_step()
    if latest is None:
        raise FileNotFoundError(f"no classifier checkpoint in {ckpt_dir}")
    tx = make_optimizer(cfg, 1)
    abstract = {"params": params, "opt_state": tx.init(params), "key": jax.random.PRNGKey(0)}
    restored = mngr.restore(latest, args=ocp.args.StandardRestore(abstract))
    mngr.close()
    return graphdef, restored["params"]


def classification_report(y_true: np.ndarray, y_pred: np.ndarray) -> dict[str, Any]:
    """Accuracy, row-normalised confusion matrix (Fig. 5.4) and per-class precision/recall.

    Args:
      y_true, y_pred: (N,) classes 1..8.

    Returns:
      dict: accuracy, balanced_accuracy, confusion (8, 8) counts (row = true class),
      confusion_row_normalised (8, 8), precision (8,), recall (8,), support (8,). Precision/recall of
      a class with no prediction/support is NaN.
    """
    y_true, y_pred = np.asarray(y_true), np.asarray(y_pred)
    C = np.zeros((N_CLASSES, N_CLASSES), np.int64)
    np.add.at(C, (y_true - 1, y_pred - 1), 1)
    support = C.sum(1)
    predicted = C.sum(0)
    diag = np.diag(C).astype(float)
    with np.errstate(invalid="ignore", divide="ignore"):
        recall = np.where(support > 0, diag / support, np.nan)
        precision = np.where(predicted > 0, diag / predicted, np.nan)
        row = np.where(support[:, None] > 0, C / support[:, None], 0.0)
    return {"accuracy": float(diag.sum() / max(C.sum(), 1)),
            "balanced_accuracy": float(np.nanmean(recall)),
            "confusion": C, "confusion_row_normalised": row,
            "precision": precision, "recall": recall, "support": support}
