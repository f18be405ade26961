"""Training, evaluation and loading of the learned collision checkers (thesis ch. 4.4-4.5, Table 4.1).

Host-edge code over :mod:`jaxclutter.learn` (the one training engine) and the collision datasets:

* :func:`scene_split`: validation / test splits of a train dataset grouped by scene (no scene
  straddles two splits); models, thresholds and early stopping are chosen on validation only.
* :func:`load_arrays`: only the dataset keys a model reads (plus labels and categories).
* :func:`train_checker`: one model through :func:`jaxclutter.learn.fit` (seeded, resumable).
* :func:`evaluate_checker`: accuracy / precision / recall / F1 of the "colliding" class, accuracy
  per pose category (free far / just clear / graze / colliding) and the majority-class floor.
* :func:`safe_threshold`: the conservative operating point, recall >= 0.99 on validation.
* :func:`load_checker`: ``load_checker(path, which="best") -> Checker``, ``checker(batch) -> (B,)
  collision probabilities`` (for planners, the CLI's ``evaluate`` and the experiments).
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any, Callable

import numpy as np

from jaxclutter.collision.models import make_model, model_spec

LABEL = "collision"
#: the pose categories of the dataset (samples.CATEGORIES order), for per-category accuracy
CATEGORY_NAMES = ("free_far", "just_clear", "colliding", "graze")


def scene_split(scene_index: np.ndarray, fractions=(0.8, 0.1, 0.1), seed: int = 0) -> dict[str, np.ndarray]:
    """Train / val / test sample indices with whole scenes in one split each.

    Args:
      scene_index: (N,) scene id of every sample. fractions: (train, val, test) shares of the scenes
        (each > 0 where the split must exist). seed: shuffles the scenes.

    Returns:
      dict train / val / test -> sorted int64 sample indices (disjoint, covering all samples).
    """
    scene_index = np.asarray(scene_index)
    f = np.asarray(fractions, float)
    if scene_index.ndim != 1 or len(scene_index) == 0:
        raise ValueError(f"scene_index must be a non-empty (N,) array, got shape {scene_index.shape}")
    if f.shape != (3,) or np.any(f < 0) or not np.isclose(f.sum(), 1.0):
        raise ValueError(f"fractions must be 3 non-negative shares summing to 1, got {tuple(fractions)}")
    scenes = np.random.default_rng(seed).permutation(np.unique(scene_index))
    if np.count_nonzero(f) > len(scenes):
        raise ValueError(f"{len(scenes)} scenes cannot fill {np.count_nonzero(f)} splits")
    n_s = len(scenes)
    cuts = np.round(np.cumsum(f)[:2] * n_s).astype(int)
    sizes = np.diff(np.r_[0, cuts, n_s])
    for k in range(3):  # a split with a positive share but no scene takes one from the largest
        if f[k] > 0 and sizes[k] == 0:
            sizes[np.argmax(sizes)] -= 1
            sizes[k] = 1
    cuts = np.cumsum(sizes)[:2]
    parts = np.split(scenes, cuts)
    return {name: np.flatnonzero(np.isin(scene_index, p)) for name, p in zip(("train", "val", "test"), parts)}


def load_arrays(data_dir: str | Path, keys: tuple[str, ...]) -> dict[str, np.ndarray]:
    """The arrays ``keys`` + collision, category, scene_index of every shard of a dataset folder."""
    from jaxclutter.collision.dataset import load_collision_dataset

    return load_collision_dataset(data_dir, keys=tuple(dict.fromkeys(tuple(keys) + (LABEL, "category", "scene_index"))))


def point_subset(n_total: int, n: int | None, seed: int = 0) -> np.ndarray | None:
    """A fixed random subset of n of the n_total point rows (None: all); the clouds are stored with
    scene rows first, so a prefix would drop the gripper."""
    if n is None or n >= n_total:
        return None
    return np.sort(np.random.default_rng(seed).choice(n_total, n, replace=False))


def inputs_of(arrays: dict, name: str, idx: np.ndarray | None = None, points: int | None = None) -> dict[str, np.ndarray]:
    """The batch dict model ``name`` reads (rows ``idx``, default all; at most ``points`` rows of
    each point cloud, a fixed random subset)."""
    spec = model_spec(name)
    missing = [k for k in spec.inputs if k not in arrays]
    if missing:
        raise ValueError(f"model {name!r} needs dataset keys {list(spec.inputs)}; missing {missing}")
    out = {}
    for k in spec.inputs:
        a = arrays[k] if idx is None else arrays[k][idx]
        sub = point_subset(a.shape[1], points // (4 if k == "pc_gripper" else 1) if points else None) \
            if k in ("pc", "pc_gripper") else None
        out[k] = a if sub is None else a[:, sub]
    return out


@dataclasses.dataclass(frozen=True)
class CheckerConfig:
    """A checker's size and training settings.

    Attributes:
      model: name in MODELS. width: channel multiplier. epochs, batch_size, learning_rate,
      patience: :class:`jaxclutter.learn.TrainConfig` fields (early stopping on validation loss).
      seed: parameters, dropout, shuffling and the scene split. fractions: scene split shares.
      points: use a fixed random subset of this many rows of PC_c (a quarter of it of PC_g);
        None: all (the quick path uses fewer to fit the CPU budget).
      eval_batch_size: samples per validation call during training. The engine's default (65,536) suits
        small inputs; a full-width point model's activations for that many clouds of 2,048 points need
        about 94 GiB, more than one GPU has, so checkers validate in chunks of this size (as
        :func:`probabilities` predicts in chunks of 1,024).
    """

    model: str
    width: float = 1.0
    epochs: int = 20
    batch_size: int = 128
    learning_rate: float = 1e-3
    patience: int | None = 5
    seed: int = 0
    fractions: tuple = (0.8, 0.1, 0.1)
    points: int | None = None
    eval_batch_size: int = 1024

    def __post_init__(self):
        model_spec(self.model)

    @staticmethod
    def quick(model: str, **kw) -> "CheckerConfig":
        # A fifth of the scenes for test: at quick sizes a 10 % split is a few scenes, too few for an estimate
        # that holds on a dataset of another seed.
        base = dict(model=model, width=0.25, epochs=6, batch_size=32, learning_rate=3e-3, patience=None, points=256,
                    fractions=(0.7, 0.1, 0.2))
        base.update(kw)
        return CheckerConfig(**base)

    def builder(self) -> Callable:
        return lambda rngs: make_model(self.model, rngs, width=self.width)

    def train_config(self):
        from jaxclutter.learn import TrainConfig

        return TrainConfig(epochs=self.epochs, batch_size=self.batch_size, learning_rate=self.learning_rate,
                           loss="sigmoid_bce", monitor="val_loss", patience=self.patience, seed=self.seed,
                           eval_batch_size=self.eval_batch_size)


def train_checker(cfg: CheckerConfig, arrays: dict, split: dict, ckpt_dir: str | Path | None,
                  progress: Callable | None = None):
    """Trains ``cfg.model`` on ``split["train"]`` with early stopping on ``split["val"]``.

    Returns:
      :class:`jaxclutter.learn.TrainResult` (resumes from ``ckpt_dir`` if it holds this run).
    """
    from jaxclutter.learn import ArrayData, fit

    y = arrays[LABEL].astype(np.float32)
    train = ArrayData(inputs_of(arrays, cfg.model, split["train"], cfg.points), y[split["train"]])
    val = ArrayData(inputs_of(arrays, cfg.model, split["val"], cfg.points), y[split["val"]]) \
        if len(split["val"]) else None
    meta = {"model": cfg.model, "checker": dataclasses.asdict(cfg)}
    return fit(cfg.builder(), train, val, cfg.train_config(), ckpt_dir=ckpt_dir, progress=progress, meta=meta)


def probabilities(model, batch: dict, batch_size: int = 1024) -> np.ndarray:
    """(B,) sigmoid collision probabilities of a trained module (eval mode, chunked)."""
    from jaxclutter.learn import predict

    z = np.asarray(predict(model, batch, batch_size=batch_size), np.float64).reshape(-1)
    return 1.0 / (1.0 + np.exp(-z))


def evaluate_scores(y: np.ndarray, p: np.ndarray, category: np.ndarray | None = None,
                    threshold: float = 0.5) -> dict[str, Any]:
    """Metrics of the colliding class for probabilities ``p`` called colliding where ``p >= threshold``.

    Returns:
      dict with accuracy, precision, recall, f1, n, majority_floor, threshold, confusion (2 x 2,
      row = true), and accuracy_by_category {name: accuracy or None} when ``category`` is given.
    """
    from jaxclutter.learn import classification_metrics

    y = np.asarray(y).astype(int)
    pred = (np.asarray(p) >= threshold).astype(int)
    m = classification_metrics(y, pred, 2)

    def num(v):
        return None if not np.isfinite(v) else float(v)

    out = {"accuracy": num(m.accuracy), "precision": num(m.precision[1]), "recall": num(m.recall[1]),
           "f1": num(m.f1[1]), "n": int(len(y)), "majority_floor": num(m.majority_floor),
           "threshold": float(threshold), "confusion": m.confusion.tolist()}
    if category is not None:
        category = np.asarray(category)
        out["accuracy_by_category"] = {
            c: (float(np.mean(pred[category == k] == y[category == k])) if np.any(category == k) else None)
            for k, c in enumerate(CATEGORY_NAMES)}
    return out


def evaluate_checker(checker: Callable[[dict], np.ndarray], arrays: dict, threshold: float = 0.5) -> dict[str, Any]:
    """:func:`evaluate_scores` of a checker (e.g. :func:`load_checker`'s) on dataset arrays.

    Args:
      checker: ``fn(batch) -> (B,) collision probabilities``. arrays: dataset arrays with the
        checker's inputs, ``collision`` and ``category`` (:func:`load_arrays`). threshold: the
        probability called colliding.
    """
    for k in (LABEL, "category"):
        if k not in arrays:
            raise ValueError(f"arrays must hold {k!r} (load them with load_arrays), got keys {sorted(arrays)}")
    return evaluate_scores(arrays[LABEL], checker(arrays), arrays["category"], threshold)


def safe_threshold(y_val: np.ndarray, p_val: np.ndarray, recall: float = 0.99) -> float:
    """The largest probability threshold reaching ``recall`` of the colliding class on validation."""
    from jaxclutter.learn import threshold_for_recall

    return float(threshold_for_recall(np.asarray(y_val).astype(int), np.asarray(p_val), recall))


def checker_config_of(checkpoint: str | Path) -> CheckerConfig:
    """The :class:`CheckerConfig` stored with a checkpoint of :func:`train_checker`."""
    from jaxclutter.learn import checkpoint_info

    meta = checkpoint_info(checkpoint).meta
    if not isinstance(meta, dict) or "checker" not in meta:
        raise ValueError(f"{checkpoint} is not a collision-checker checkpoint (no 'checker' in its meta)")
    c = dict(meta["checker"])
    c["fractions"] = tuple(c.get("fractions", (0.8, 0.1, 0.1)))
    return CheckerConfig(**c)


class Checker:
    """A trained collision checker: ``checker(batch) -> (B,) collision probabilities``.

    ``batch`` is a dict with (at least) the model's input keys (:attr:`inputs`; dataset arrays with
    leading axis B). Built by :func:`load_checker`.

    Attributes:
      module: the Flax NNX model in eval mode. config: its :class:`CheckerConfig`. model: its name in
      MODELS. inputs: the dataset keys it reads. batch_size: largest chunk sent to the device at once.
      path: the checkpoint folder it was loaded from.
    """

    def __init__(self, module, config: CheckerConfig, path: Path, batch_size: int = 1024):
        self.module, self.config, self.path, self.batch_size = module, config, Path(path), int(batch_size)
        self.model = config.model
        self.inputs = model_spec(config.model).inputs

    def __call__(self, batch: dict) -> np.ndarray:
        return probabilities(self.module, inputs_of(batch, self.model, points=self.config.points), self.batch_size)

    def __repr__(self) -> str:
        return f"Checker(model={self.model!r}, path={str(self.path)!r})"


def checkpoint_of(path: str | Path, model: str | None = None) -> Path:
    """The checkpoint folder named by ``path``: the folder itself, or an entry of a metrics JSON.

    Args:
      path: a checkpoint folder of :func:`train_checker`, or a ``.json`` file holding
        ``"checkpoints": {model: folder}`` (the ``metrics.json`` / ``study.json`` of the
        ``collision_models`` chapter), whose folders are resolved against the JSON file's folder.
      model: which entry of the JSON (may be left out when it holds one).

    Raises:
      ValueError: the JSON has no such entry (the message lists them) or is not a metrics JSON.
      FileNotFoundError: ``path`` does not exist.
    """
    path = Path(path)
    if path.is_dir() or path.suffix != ".json":
        if not path.exists():
            raise FileNotFoundError(f"no checkpoint folder {path}")
        return path
    if not path.is_file():
        raise FileNotFoundError(f"no such file {path}")
    try:
        table = json.loads(path.read_text())["checkpoints"]
        table = {str(k): str(v) for k, v in dict(table).items()}
    except (json.JSONDecodeError, KeyError, TypeError, ValueError) as e:
        raise ValueError(f"{path} is not a metrics JSON with a 'checkpoints' table ({type(e).__name__}: {e})") from None
    if model is None and len(table) == 1:
        model = next(iter(table))
    if model not in table:
        raise ValueError(f"{path} holds checkpoints of {sorted(table)}; "
                         f"{'name one with model' if model is None else f'not of model {model!r}'}")
    return path.parent / table[model]


def load_checker(path: str | Path, which: str = "best", *, model: str | None = None,
                 batch_size: int = 1024) -> Checker:
    """A trained checker of a checkpoint (for planners, evaluation and the CLI).

    Args:
      path: a checkpoint folder written by :func:`train_checker` (``jaxclutter collision train``), or
        a metrics JSON naming checkpoints (see :func:`checkpoint_of`; relative folders are resolved
        against the JSON file's folder).
      which: "best" (the best validation epoch) or "latest".
      model: the model the checkpoint must hold (it also picks the entry of a JSON); None: any.
      batch_size: largest chunk sent to the device at once.

    Returns:
      :class:`Checker`, ``checker(batch) -> (B,) collision probabilities``.

    Raises:
      ValueError: not a collision-checker checkpoint, another model than ``model``, a bad ``which``.
      FileNotFoundError: no checkpoint there.
    """
    from jaxclutter.learn import load_model

    if model is not None:
        model_spec(model)
    ckpt = checkpoint_of(path, model)
    cfg = checker_config_of(ckpt)
    if model is not None and model != cfg.model:
        raise ValueError(f"checkpoint {ckpt} holds model {cfg.model!r}, not {model!r}")
    return Checker(load_model(ckpt, cfg.builder(), which=which), cfg, ckpt, batch_size)
