"""The training engine (a host edge: this module compiles with ``jax.jit``).

:func:`fit` trains any Flax NNX module on :class:`~jaxclutter.learn.ArrayData` (one jitted call per
epoch, a ``lax.scan`` over minibatches shuffled on the device) or
:class:`~jaxclutter.learn.StreamData` (one jitted step per host batch, the next batch already on its
way to the device), validates after every epoch, stops early on a monitored metric, and checkpoints.

State. The module is split into its parameters (``nnx.Param``) and the rest (BatchNorm statistics,
dropout RNG streams ...); the step runs the module in train mode and carries both, evaluation runs
it in eval mode (``Module.eval()``: running averages, no dropout).

Checkpoint folder (``ckpt_dir``):

* ``train_config.json``: ``{"train": TrainConfig.to_json(), "meta": meta}``; a folder written with
  another config or meta is refused (no silent mix of two runs).
* ``latest/<epoch>/``: orbax, items ``model`` (params, rest) and ``train`` (optimiser state,
  early-stopping state); written after every epoch, one kept.
* ``best/<epoch>/``: orbax, item ``model`` of the epoch with the best monitored validation value.
* ``history.json``: one :class:`EpochStats` row per finished epoch.

Resume. Epoch ``e`` shuffles with a key that depends only on ``(seed, e)`` and a stream is asked for
``batches(e)``, so a run stopped after any epoch and started again in the same folder continues
bit-identically (same parameters as an uninterrupted run).
"""

from __future__ import annotations

import dataclasses
import functools
import json
import time
from pathlib import Path
from typing import Any, Callable, Iterable, Sequence

import jax
import jax.numpy as jnp
import numpy as np
import optax
from flax import nnx

from jaxclutter.learn.data import ArrayData, StreamData, check_batch
from jaxclutter.learn.losses import LOSSES, n_classes_of, predicted_classes, resolve_loss
from jaxclutter.learn.metrics import classification_metrics
from jaxclutter.parallel import BATCH_AXIS, map_batched, replicate
from jaxclutter.utils.io import atomic_write_json

MONITORS = {"val_loss": "min", "val_accuracy": "max", "val_balanced_accuracy": "max"}
"""Validation metrics early stopping and the best checkpoint can follow, and their direction."""

OPTIMIZERS = ("adam", "adamw", "sgd")
SCHEDULES = ("warmup_cosine", "constant")


@dataclasses.dataclass(frozen=True)
class TrainConfig:
    """Settings of :func:`fit` (the model's own settings travel in ``fit(meta=...)``).

    Attributes:
      epochs: passes over the training data (at most; early stopping may end sooner).
      batch_size: minibatch size for :class:`ArrayData` (capped at N; a remainder is dropped each
        epoch). A :class:`StreamData` brings its own batches.
      optimizer: "adam", "adamw" (decoupled ``weight_decay``) or "sgd" (Nesterov ``momentum``).
      learning_rate: peak learning rate.
      schedule: "warmup_cosine" (linear warm-up over ``warmup_fraction`` of all steps from 0, then
        cosine decay to ``final_lr_fraction * learning_rate``) or "constant".
      warmup_fraction, final_lr_fraction: of the warm-up cosine schedule.
      momentum: SGD momentum. weight_decay: AdamW decay.
      grad_clip: clip gradients to this global norm first (None: no clipping).
      loss: "softmax_ce" (multi-class, integer labels 0..K-1), "sigmoid_bce" (binary with logits,
        labels 0/1) or a callable ``loss(outputs, labels) -> (B,)``.
      class_weights: per-class weight of each sample's loss (None: all 1).
      monitor: "val_loss", "val_accuracy" or "val_balanced_accuracy" (accuracies need a built-in loss).
      patience: stop after this many epochs without improvement of ``monitor`` (None: never).
      min_delta: smallest change of ``monitor`` that counts as improvement.
      eval_batch_size: samples per validation / prediction call.
      seed: model initialisation (``nnx.Rngs(seed)``) and shuffling.
    """

    epochs: int = 10
    batch_size: int = 256
    optimizer: str = "adam"
    learning_rate: float = 1e-3
    schedule: str = "warmup_cosine"
    warmup_fraction: float = 0.02
    final_lr_fraction: float = 0.01
    momentum: float = 0.9
    weight_decay: float = 1e-4
    grad_clip: float | None = None
    loss: str | Callable[[jax.Array, jax.Array], jax.Array] = "softmax_ce"
    class_weights: tuple[float, ...] | None = None
    monitor: str = "val_loss"
    patience: int | None = None
    min_delta: float = 0.0
    eval_batch_size: int = 65536
    seed: int = 0

    def __post_init__(self):
        for name in ("epochs", "batch_size", "eval_batch_size"):
            v = getattr(self, name)
            if not (isinstance(v, (int, np.integer)) and v >= 1):
                raise ValueError(f"TrainConfig.{name} must be a positive int, got {v!r}")
        if self.optimizer not in OPTIMIZERS:
            raise ValueError(f"TrainConfig.optimizer must be one of {OPTIMIZERS}, got {self.optimizer!r}")
        if self.schedule not in SCHEDULES:
            raise ValueError(f"TrainConfig.schedule must be one of {SCHEDULES}, got {self.schedule!r}")
        if not self.learning_rate > 0:
            raise ValueError(f"TrainConfig.learning_rate must be > 0, got {self.learning_rate!r}")
        if not (isinstance(self.loss, str) and self.loss in LOSSES) and not callable(self.loss):
            raise ValueError(f"TrainConfig.loss must be one of {sorted(LOSSES)} or a callable, got {self.loss!r}")
        if self.monitor not in MONITORS:
            raise ValueError(f"TrainConfig.monitor must be one of {sorted(MONITORS)}, got {self.monitor!r}")
        if self.monitor != "val_loss" and not isinstance(self.loss, str):
            raise ValueError(f"TrainConfig.monitor={self.monitor!r} needs a built-in loss; a custom loss "
                             "has no class decision, monitor 'val_loss'")
        if self.patience is not None and not (isinstance(self.patience, (int, np.integer)) and self.patience >= 1):
            raise ValueError(f"TrainConfig.patience must be None or a positive int, got {self.patience!r}")
        if self.grad_clip is not None and not self.grad_clip > 0:
            raise ValueError(f"TrainConfig.grad_clip must be None or > 0, got {self.grad_clip!r}")
        if self.class_weights is not None:
            object.__setattr__(self, "class_weights", tuple(float(w) for w in self.class_weights))

    def to_json(self) -> dict[str, Any]:
        """JSON form (a callable loss by its qualified name)."""
        d = dataclasses.asdict(self)
        if not isinstance(self.loss, str):
            d["loss"] = f"{getattr(self.loss, '__module__', '?')}.{getattr(self.loss, '__qualname__', repr(self.loss))}"
        if self.class_weights is not None:
            d["class_weights"] = list(self.class_weights)
        return d


@dataclasses.dataclass(frozen=True)
class EpochStats:
    """One row of the training history.

    Attributes:
      epoch: 1-based epoch number.
      loss: mean training loss over the epoch's steps.
      val_loss, val_accuracy, val_balanced_accuracy: on the validation data after the epoch (NaN
        without validation data; accuracies NaN for a custom loss).
      seconds: wall time since the start of training, summed over resumed calls [s].
    """

    epoch: int
    loss: float
    val_loss: float
    val_accuracy: float
    val_balanced_accuracy: float
    seconds: float

    def to_json(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


@dataclasses.dataclass(frozen=True, eq=False)
class TrainResult:
    """What :func:`fit` returns.

    Attributes:
      model: the module after the last epoch run (eval mode).
      best_model: the module of ``best_epoch`` (eval mode); ``model`` itself without validation data.
      history: one :class:`EpochStats` per finished epoch (earlier calls' rows included on resume).
      best_epoch: epoch of the best monitored validation value (None without validation data).
      epochs_run: epochs finished in all (<= config.epochs; fewer after early stopping).
      stopped_early: True when patience ended the run.
      resumed_from: the epoch a resumed run continued after (None: started fresh).
      seconds: wall time of this call [s].
      latest_checkpoint, best_checkpoint: orbax step folders (None without ``ckpt_dir``).
      config: the settings.
    """

    model: nnx.Module
    best_model: nnx.Module
    history: tuple[EpochStats, ...]
    best_epoch: int | None
    epochs_run: int
    stopped_early: bool
    resumed_from: int | None
    seconds: float
    latest_checkpoint: Path | None
    best_checkpoint: Path | None
    config: TrainConfig

    def history_json(self) -> list[dict[str, Any]]:
        return [h.to_json() for h in self.history]


def make_optimizer(config: TrainConfig, steps_per_epoch: int) -> optax.GradientTransformation:
    """optax optimiser of ``config`` for a run of ``config.epochs * steps_per_epoch`` steps."""
    total = max(config.epochs * steps_per_epoch, 1)
    if config.schedule == "warmup_cosine":
        # At least one warm-up and one decay step: optax refuses a zero-length cosine phase, which a
        # run of a single step (one epoch of one batch) would otherwise ask for.
        total = max(total, 2)
        warmup = min(max(int(total * config.warmup_fraction), 1), total - 1)
        lr = optax.warmup_cosine_decay_schedule(
            0.0, config.learning_rate, warmup, total,
            end_value=config.learning_rate * config.final_lr_fraction)
    else:
        lr = config.learning_rate
    if config.optimizer == "adam":
        tx = optax.adam(lr)
    elif config.optimizer == "adamw":
        tx = optax.adamw(lr, weight_decay=config.weight_decay)
    else:
        tx = optax.sgd(lr, momentum=config.momentum, nesterov=True)
    if config.grad_clip is not None:
        tx = optax.chain(optax.clip_by_global_norm(config.grad_clip), tx)
    return tx


def _split(model: nnx.Module):
    return nnx.split(model, nnx.Param, ...)


def _forward(graphdef, params, rest, x, train: bool):
    """Runs the module in train or eval mode; returns (outputs, the module's new non-param state)."""
    m = nnx.merge(graphdef, params, rest, copy=True)
    if train:
        m.train()
    else:
        m.eval()
    out = m(x)
    return out, _split(m)[2]


@functools.partial(jax.jit, static_argnums=0)
def _eval_outputs(graphdef, params, rest, x):
    return _forward(graphdef, params, rest, x, train=False)[0]


def _make_step(graphdef, tx, loss_fn, mesh):
    def step(params, rest, opt_state, xb, yb):
        if mesh is not None:
            from jax.sharding import NamedSharding, PartitionSpec as P

            spec = NamedSharding(mesh, P(BATCH_AXIS))
            xb, yb = jax.lax.with_sharding_constraint((xb, yb), spec)

        def objective(p):
            out, new_rest = _forward(graphdef, p, rest, xb, train=True)
            return jnp.mean(loss_fn(out, yb)), new_rest

        (loss, rest), grads = jax.value_and_grad(objective, has_aux=True)(params)
        updates, opt_state = tx.update(grads, opt_state, params)
        return optax.apply_updates(params, updates), rest, opt_state, loss

    return step


def _make_array_epoch(step, batch_size: int):
    @jax.jit
    def epoch(params, rest, opt_state, x, y, key):
        n = y.shape[0]
        n_steps = n // batch_size
        idx = jax.random.permutation(key, n)[: n_steps * batch_size].reshape(n_steps, batch_size)

        def body(carry, ib):
            p, r, o = carry
            xb = jax.tree_util.tree_map(lambda a: a[ib], x)
            p, r, o, loss = step(p, r, o, xb, y[ib])
            return (p, r, o), loss

        (params, rest, opt_state), losses = jax.lax.scan(body, (params, rest, opt_state), idx)
        return params, rest, opt_state, losses.mean()

    return epoch


def epoch_key(seed: int, epoch: int) -> jax.Array:
    """Shuffling key of 0-based ``epoch``: the ``epoch``-th split of ``PRNGKey(seed)`` (resume-safe)."""
    key = jax.random.PRNGKey(seed)
    for _ in range(epoch + 1):
        key, k_ep = jax.random.split(key)
    return k_ep


def _on_device(tree, mesh):
    if mesh is None:
        return jax.device_put(tree)
    from jaxclutter.parallel import batch_sharding

    return jax.device_put(tree, batch_sharding(mesh))


def _prefetched(batches: Iterable[Any], limit: int, mesh) -> Iterable[Any]:
    """Yields at most ``limit`` batches, each already put on the device, one batch ahead."""
    it = iter(batches)
    ahead = None
    for _ in range(limit):
        host = next(it, None)
        if host is None:
            break
        nxt = _on_device(host, mesh)
        if ahead is not None:
            yield ahead
        ahead = nxt
    if ahead is not None:
        yield ahead


def _outputs_and_labels(graphdef, params, rest, data, batch_size: int, mesh) -> tuple[np.ndarray, np.ndarray]:
    fn = functools.partial(_eval_outputs, graphdef, params, rest)
    if isinstance(data, ArrayData):
        return map_batched(fn, data.x, mesh=mesh, chunk=batch_size), np.asarray(data.y)
    outs, labels = [], []
    for xb, yb in data.batches(0):
        outs.append(map_batched(fn, xb, mesh=mesh, chunk=batch_size))
        labels.append(np.asarray(yb))
    if not outs:
        raise ValueError("validation StreamData yielded no batches")
    return np.concatenate(outs), np.concatenate(labels)


def _validate(graphdef, params, rest, data, config: TrainConfig, loss_fn, mesh) -> tuple[float, float, float]:
    if data is None or (isinstance(data, ArrayData) and len(data) == 0):
        return float("nan"), float("nan"), float("nan")
    out, y = _outputs_and_labels(graphdef, params, rest, data, config.eval_batch_size, mesh)
    if len(y) == 0:
        return float("nan"), float("nan"), float("nan")
    val_loss = float(jnp.mean(loss_fn(jnp.asarray(out), jnp.asarray(y))))
    pred = predicted_classes(config.loss, out)
    if pred is None:
        return val_loss, float("nan"), float("nan")
    m = classification_metrics(np.asarray(y).astype(np.int64), pred, n_classes_of(config.loss, out))
    return val_loss, m.accuracy, m.balanced_accuracy


def _improved(value: float, best: float, mode: str, min_delta: float) -> bool:
    if np.isnan(value):
        return False
    if np.isnan(best):
        return True
    return value < best - min_delta if mode == "min" else value > best + min_delta


def _manager(path: Path):
    import orbax.checkpoint as ocp

    return ocp.CheckpointManager(path.resolve(), options=ocp.CheckpointManagerOptions(max_to_keep=1, create=True))


def _config_record(config: TrainConfig, meta: Any) -> dict[str, Any]:
    return json.loads(json.dumps({"train": config.to_json(), "meta": meta}))


def _train_state_json(best_value, best_epoch, bad_epochs, stopped) -> dict[str, np.ndarray]:
    return {"best_value": np.asarray(best_value, np.float64), "best_epoch": np.asarray(best_epoch, np.int64),
            "bad_epochs": np.asarray(bad_epochs, np.int64), "stopped": np.asarray(int(stopped), np.int64)}


def _model_of(graphdef, params, rest) -> nnx.Module:
    m = nnx.merge(graphdef, params, rest, copy=True)
    m.eval()
    return m


def fit(make_model: Callable[[nnx.Rngs], nnx.Module], train: ArrayData | StreamData,
        val: ArrayData | StreamData | None, config: TrainConfig, *, ckpt_dir: str | Path | None = None,
        mesh: Any = None, on_epoch: Callable[[EpochStats], None] | None = None, meta: Any = None) -> TrainResult:
    """Trains ``make_model(nnx.Rngs(config.seed))`` and returns a :class:`TrainResult`.

    Args:
      make_model: builds the module from its random streams (called once; again by :func:`load_model`).
        The module maps an input pytree (leading batch axis) to outputs the loss accepts.
      train: training data, :class:`ArrayData` (on the device) or :class:`StreamData` (streamed).
      val: validation data evaluated after every epoch (None: no validation, no best checkpoint and
        no early stopping).
      config: :class:`TrainConfig`.
      ckpt_dir: checkpoint folder (module docstring); a run there resumes after its latest epoch.
        None: nothing written.
      mesh: ``jax.sharding.Mesh`` of :func:`jaxclutter.parallel.make_mesh` for data-parallel
        training (state replicated, every batch split over the mesh's axis; batch sizes must be
        multiples of the device count). None: the default device.
      on_epoch: called with each epoch's :class:`EpochStats` after its checkpoint is written (a hook with
        the epoch's numbers, not a :class:`~jaxclutter.utils.report.Progress`).
      meta: JSON-able description of the model (its settings), stored with the checkpoints and
        required to match on resume; read it back with :func:`checkpoint_info`.

    Returns:
      :class:`TrainResult`.
    """
    if not isinstance(train, (ArrayData, StreamData)):
        raise ValueError(f"train must be ArrayData or StreamData, got {type(train).__name__}")
    if val is not None and not isinstance(val, (ArrayData, StreamData)):
        raise ValueError(f"val must be ArrayData, StreamData or None, got {type(val).__name__}")
    if config.patience is not None and val is None:
        raise ValueError("TrainConfig.patience needs validation data (val is None)")
    n_dev = 1 if mesh is None else int(mesh.devices.size)
    if isinstance(train, ArrayData):
        batch = min(config.batch_size, len(train))
        if batch % n_dev:
            raise ValueError(f"batch size {batch} must be a multiple of the {n_dev} devices of the mesh")
        steps = len(train) // batch
    else:
        steps = train.steps_per_epoch
    loss_fn = resolve_loss(config.loss, config.class_weights)
    mode = MONITORS[config.monitor]

    model = make_model(nnx.Rngs(config.seed))
    if not isinstance(model, nnx.Module):
        raise ValueError(f"make_model must return a flax.nnx.Module, got {type(model).__name__}")
    graphdef, params, rest = _split(model)
    tx = make_optimizer(config, steps)
    opt_state = tx.init(params)
    best_params, best_rest = params, rest
    best_value, best_epoch, bad_epochs, stopped = float("nan"), 0, 0, False
    history: list[EpochStats] = []
    start, resumed = 0, None
    latest_mgr = best_mgr = None
    if ckpt_dir is not None:
        import orbax.checkpoint as ocp

        ckpt_dir = Path(ckpt_dir)
        if ckpt_dir.exists() and not ckpt_dir.is_dir():
            raise ValueError(f"ckpt_dir {ckpt_dir} exists and is not a folder")
        ckpt_dir.mkdir(parents=True, exist_ok=True)
        record = _config_record(config, meta)
        cfg_path = ckpt_dir / "train_config.json"
        if cfg_path.exists() and json.loads(cfg_path.read_text()) != record:
            raise ValueError(f"{ckpt_dir} holds checkpoints of another TrainConfig or model "
                             f"({cfg_path.name} differs); use a fresh folder")
        atomic_write_json(cfg_path, record)
        latest_mgr, best_mgr = _manager(ckpt_dir / "latest"), _manager(ckpt_dir / "best")
        latest = latest_mgr.latest_step()
        if latest is not None:
            target = ocp.args.Composite(
                model=ocp.args.StandardRestore({"params": params, "rest": rest}),
                train=ocp.args.StandardRestore({"opt_state": opt_state,
                                                **_train_state_json(0.0, 0, 0, False)}))
            got = latest_mgr.restore(latest, args=target)
            params, rest = got["model"]["params"], got["model"]["rest"]
            opt_state = got["train"]["opt_state"]
            t = got["train"]
            best_value, best_epoch = float(t["best_value"]), int(t["best_epoch"])
            bad_epochs, stopped = int(t["bad_epochs"]), bool(int(t["stopped"]))
            best_params, best_rest = params, rest
            if best_epoch and best_epoch != latest and best_epoch in best_mgr.all_steps():
                b = best_mgr.restore(best_epoch, args=ocp.args.Composite(
                    model=ocp.args.StandardRestore({"params": params, "rest": rest})))
                best_params, best_rest = b["model"]["params"], b["model"]["rest"]
            hist_path = ckpt_dir / "history.json"
            rows = json.loads(hist_path.read_text()) if hist_path.exists() else []
            history = [EpochStats(**r) for r in rows if r["epoch"] <= latest]
            start, resumed = int(latest), int(latest)

    step = _make_step(graphdef, tx, loss_fn, mesh)
    if isinstance(train, ArrayData):
        epoch_fn = _make_array_epoch(step, batch)
        xd, yd = train.x, train.y
        xd, yd = (jax.device_put((xd, yd)) if mesh is None else replicate((xd, yd), mesh))
    else:
        step_fn = jax.jit(step)
    if mesh is not None:
        params, rest, opt_state = replicate((params, rest, opt_state), mesh)
        best_params, best_rest = replicate((best_params, best_rest), mesh)

    t0 = time.perf_counter()
    seconds_before = history[-1].seconds if history else 0.0
    try:
        for ep in range(start, config.epochs):
            if stopped:
                break
            if isinstance(train, ArrayData):
                params, rest, opt_state, loss = epoch_fn(params, rest, opt_state, xd, yd, epoch_key(config.seed, ep))
                loss = float(loss)
            else:
                total, count, pending = jnp.zeros(()), 0, None
                for xb, yb in _prefetched(train.batches(ep), train.steps_per_epoch, mesh):
                    if count == 0:
                        check_batch(xb, yb, "StreamData batch")
                    params, rest, opt_state, l_b = step_fn(params, rest, opt_state, xb, yb)
                    total, count = total + l_b, count + 1
                    if pending is not None:
                        pending.block_until_ready()  # bound the dispatch queue to ~2 batches
                    pending = l_b
                if count == 0:
                    raise ValueError(f"StreamData.batches({ep}) yielded no batches")
                loss = float(total) / count
            v_loss, v_acc, v_bal = _validate(graphdef, params, rest, val, config, loss_fn, mesh)
            stats = EpochStats(ep + 1, loss, v_loss, v_acc, v_bal, seconds_before + time.perf_counter() - t0)
            history.append(stats)
            value = {"val_loss": v_loss, "val_accuracy": v_acc, "val_balanced_accuracy": v_bal}[config.monitor]
            is_best = val is not None and _improved(value, best_value, mode, config.min_delta)
            if is_best:
                best_value, best_epoch, bad_epochs = value, ep + 1, 0
                best_params, best_rest = params, rest
            elif val is not None:
                bad_epochs += 1
            stopped = config.patience is not None and bad_epochs >= config.patience
            if latest_mgr is not None:
                import orbax.checkpoint as ocp

                if is_best:
                    if ep + 1 in best_mgr.all_steps():  # left by a run stopped before its latest save
                        best_mgr.delete(ep + 1)
                    best_mgr.save(ep + 1, args=ocp.args.Composite(
                        model=ocp.args.StandardSave({"params": params, "rest": rest})))
                    best_mgr.wait_until_finished()
                latest_mgr.save(ep + 1, args=ocp.args.Composite(
                    model=ocp.args.StandardSave({"params": params, "rest": rest}),
                    train=ocp.args.StandardSave({"opt_state": opt_state,
                                                 **_train_state_json(best_value, best_epoch, bad_epochs, stopped)})))
                latest_mgr.wait_until_finished()
                atomic_write_json(ckpt_dir / "history.json", [h.to_json() for h in history])
            if on_epoch is not None:
                on_epoch(stats)
    finally:
        if latest_mgr is not None:
            latest_mgr.close()
            best_mgr.close()
    final = _model_of(graphdef, params, rest)
    has_best = val is not None and best_epoch > 0
    best = _model_of(graphdef, best_params, best_rest) if has_best else final
    epochs_run = history[-1].epoch if history else 0
    return TrainResult(
        model=final, best_model=best, history=tuple(history), best_epoch=best_epoch if has_best else None,
        epochs_run=epochs_run, stopped_early=bool(stopped and epochs_run < config.epochs), resumed_from=resumed,
        seconds=time.perf_counter() - t0,
        latest_checkpoint=(ckpt_dir / "latest" / str(epochs_run)).resolve() if ckpt_dir is not None and epochs_run else None,
        best_checkpoint=(ckpt_dir / "best" / str(best_epoch)).resolve() if ckpt_dir is not None and has_best else None,
        config=config)


@dataclasses.dataclass(frozen=True)
class CheckpointInfo:
    """What a checkpoint folder of :func:`fit` holds (:func:`checkpoint_info`).

    Attributes:
      train: the TrainConfig as JSON. meta: the ``meta`` given to :func:`fit`.
      latest_epoch: last finished epoch (None: none yet). best_epoch: epoch of the best checkpoint.
      history: the rows of ``history.json``.
    """

    train: dict[str, Any]
    meta: Any
    latest_epoch: int | None
    best_epoch: int | None
    history: tuple[dict[str, Any], ...]


def _steps(path: Path) -> list[int]:
    return sorted(int(p.name) for p in path.iterdir() if p.name.isdigit()) if path.is_dir() else []


def checkpoint_info(ckpt_dir: str | Path) -> CheckpointInfo:
    """Reads a checkpoint folder's config, meta, epochs and history (no arrays are loaded)."""
    ckpt_dir = Path(ckpt_dir)
    cfg_path = ckpt_dir / "train_config.json"
    if not cfg_path.exists():
        raise FileNotFoundError(f"no checkpoint in {ckpt_dir} (train_config.json missing)")
    try:
        record = json.loads(cfg_path.read_text())
        train, meta = record["train"], record["meta"]
    except (json.JSONDecodeError, KeyError, TypeError) as e:
        raise ValueError(f"{cfg_path} is not a checkpoint record of jaxclutter.learn.fit ({e})") from None
    latest, best = _steps(ckpt_dir / "latest"), _steps(ckpt_dir / "best")
    hist_path = ckpt_dir / "history.json"
    history = tuple(json.loads(hist_path.read_text())) if hist_path.exists() else ()
    return CheckpointInfo(train, meta, latest[-1] if latest else None, best[-1] if best else None, history)


def load_model(ckpt_dir: str | Path, make_model: Callable[[nnx.Rngs], nnx.Module], *,
               which: str = "best") -> nnx.Module:
    """The module of a checkpoint folder written by :func:`fit`, in eval mode.

    Args:
      ckpt_dir: the folder given to :func:`fit`.
      make_model: the same builder :func:`fit` was given (it is called with the run's seed).
      which: "best" (the best checkpoint, or the latest where none was kept) or "latest".
    """
    import orbax.checkpoint as ocp

    if which not in ("best", "latest"):
        raise ValueError(f"which must be 'best' or 'latest', got {which!r}")
    info = checkpoint_info(ckpt_dir)
    ckpt_dir = Path(ckpt_dir)
    sub, step = ("best", info.best_epoch) if which == "best" and info.best_epoch is not None else \
        ("latest", info.latest_epoch)
    if step is None:
        raise FileNotFoundError(f"no finished epoch in {ckpt_dir} (latest/ is empty)")
    graphdef, params, rest = _split(make_model(nnx.Rngs(int(info.train["seed"]))))
    mgr = _manager(ckpt_dir / sub)
    try:
        got = mgr.restore(step, args=ocp.args.Composite(
            model=ocp.args.StandardRestore({"params": params, "rest": rest})))
    finally:
        mgr.close()
    return _model_of(graphdef, got["model"]["params"], got["model"]["rest"])


def predict(model: nnx.Module, x: Any, batch_size: int = 65536, *, mesh: Any = None) -> Any:
    """The module's outputs (eval mode) for inputs ``x`` (pytree, leading axis N), as NumPy.

    Compiles once per module structure and chunk shape (the last chunk is padded), so repeated calls
    on a model are cheap.
    """
    if not (isinstance(batch_size, (int, np.integer)) and batch_size >= 1):
        raise ValueError(f"batch_size must be a positive int, got {batch_size!r}")
    graphdef, params, rest = _split(model)
    leaves = jax.tree_util.tree_leaves(x)
    if not leaves:
        raise ValueError("predict: inputs x hold no arrays")
    if int(np.shape(leaves[0])[0]) == 0:
        probe = jax.eval_shape(functools.partial(_eval_outputs, graphdef, params, rest),
                               jax.tree_util.tree_map(lambda a: jax.ShapeDtypeStruct((1, *np.shape(a)[1:]),
                                                                                     a.dtype), x))
        return jax.tree_util.tree_map(lambda s: np.empty((0, *s.shape[1:]), s.dtype), probe)
    return map_batched(functools.partial(_eval_outputs, graphdef, params, rest), x, mesh=mesh, chunk=batch_size)


def parameter_leaves(model: nnx.Module) -> Sequence[np.ndarray]:
    """The module's parameter arrays as NumPy, in a fixed order (for comparisons in tests)."""
    return [np.asarray(a) for a in jax.tree_util.tree_leaves(_split(model)[1])]
