"""An evaluation of the chapter-5 classifier a reviewer can trust, and its training.

Every data set comes from its own seeds, so no test sample and no sibling of one (a Gaussian
resample around it) can sit in training:

* ``train``: :func:`~jaxclutter.workspace.dataset.generate_dataset` with ``seed`` (uniform pairs plus
  rare-class resampling around its own uniform seeds). Its seeded 80/10/10 ``split`` is kept only
  for the thesis protocol: models train on split 0, and split 2 (resampled *then* split, so siblings
  of its samples are in split 0) gives the labelled row ``thesis_protocol_accuracy``, what the
  thesis's 94 % measures.
* ``val``: another dataset generated the same way with ``seed + 1``; every choice (optimizer, epochs
  through the best-validation checkpoint, encoding, width) is made on it, by
  :func:`selection_score` (mean of its uniform part's accuracy and its macro recall).
* ``test`` (clean, rare-class-enriched): a dataset generated with ``seed + 2``: its uniform test pool
  and Gaussian resamples drawn only around seeds of that pool.
* ``uniform`` and ``uniform_b``: fresh uniform pairs with seeds ``seed + 3`` and ``seed + 4``, as a
  user of the network would query it (the second checks that the accuracy holds for another seed).

Per test set :func:`report` gives accuracy, balanced accuracy (macro recall), per-class precision
and recall, support and the majority-class floor; :func:`nn_probe` is the 1-nearest-neighbour
leakage probe (a test set whose samples have near-twins of the same class in training scores high
on it without any learning). :func:`train_classifier` trains one :class:`Candidate` through the
project's training engine :func:`jaxclutter.learn.fit` (checkpoints every epoch, resume, the best
validation epoch kept); :func:`load_predictor` turns a saved classifier into
``predict(q0, goal) -> classes``.
"""

from __future__ import annotations

import dataclasses
import json
import time
from pathlib import Path
from typing import Any, Callable

import numpy as np
from flax import nnx

from jaxclutter import learn
from jaxclutter.utils import shards
from jaxclutter.utils.report import Progress, silent, write_metrics
from jaxclutter.workspace.dataset import (
    ROW_KEYS, DatasetConfig, class_counts, features, generate_dataset, sample_planar3_pairs,
)
from jaxclutter.workspace.labels import N_CLASSES, LabelConfig, label_pairs
from jaxclutter.workspace.networks import ENCODINGS, INPUT_SCALE, Net, encoding_width, n_parameters

NET_KIND = "jaxclutter.workspace.networks.Net"
"""``meta["network"]`` of checkpoints written by :func:`train_candidate`."""


@dataclasses.dataclass(frozen=True)
class Candidate:
    """One classifier to train (and compare with others on validation): its network and training settings.

    Attributes:
      name: label (checkpoint folder ``ckpt_<name>``).
      encoding: a key of :data:`jaxclutter.workspace.networks.ENCODINGS`.
      hidden: the 3 hidden widths.
      optimizer: "adam" or "sgd" (Nesterov momentum 0.9).
      learning_rate: peak of the warm-up cosine schedule.
      epochs: at most this many epochs; the checkpoint of the best validation accuracy is used.
      batch_size: minibatch size.
      seed: initialisation and shuffling seed.
    """

    name: str = "classifier"
    encoding: str = "segment"
    hidden: tuple[int, int, int] = (256, 256, 256)
    optimizer: str = "adam"
    learning_rate: float = 3e-3
    epochs: int = 10
    batch_size: int = 1024
    seed: int = 0

    def __post_init__(self):
        if self.encoding not in ENCODINGS:
            raise ValueError(f"Candidate.encoding must be one of {sorted(ENCODINGS)}, got {self.encoding!r}")
        if len(self.hidden) != 3 or not all(isinstance(h, (int, np.integer)) and h >= 1 for h in self.hidden):
            raise ValueError(f"Candidate.hidden must give 3 positive hidden widths (4 layers), got {self.hidden!r}")
        if self.optimizer not in ("adam", "sgd"):
            raise ValueError(f"Candidate.optimizer must be 'adam' or 'sgd', got {self.optimizer!r}")
        for name in ("epochs", "batch_size"):
            if not (isinstance(getattr(self, name), (int, np.integer)) and getattr(self, name) >= 1):
                raise ValueError(f"Candidate.{name} must be a positive int, got {getattr(self, name)!r}")
        if not self.learning_rate > 0:
            raise ValueError(f"Candidate.learning_rate must be > 0, got {self.learning_rate!r}")

    def train_config(self) -> learn.TrainConfig:
        return learn.TrainConfig(epochs=self.epochs, batch_size=self.batch_size, optimizer=self.optimizer,
                                 learning_rate=self.learning_rate, loss="softmax_ce", monitor="val_accuracy",
                                 seed=self.seed)

    def make_model(self, rngs: nnx.Rngs) -> Net:
        return Net(self.hidden, self.encoding, N_CLASSES, rngs=rngs)

    def to_json(self) -> dict:
        d = dataclasses.asdict(self)
        d["hidden"] = list(self.hidden)
        d["network"] = NET_KIND
        return d

    @staticmethod
    def from_json(d: dict) -> "Candidate":
        d = {k: v for k, v in d.items() if k != "network"}
        d["hidden"] = tuple(d["hidden"])
        return Candidate(**d)


@dataclasses.dataclass(frozen=True)
class EvalConfig:
    """Sizes and seeds of the evaluation (module docstring).

    Attributes:
      train: the training dataset (its ``seed`` is the base seed of all sets).
      n_val_uniform, n_test_uniform: uniform pairs of the validation dataset and of the test pool
        (each then enriched by the same resampling rule as ``train``).
      n_uniform_test: fresh uniform pairs of each of the two uniform test sets.
      candidates: the networks compared on validation.
    """

    train: DatasetConfig = dataclasses.field(default_factory=DatasetConfig)
    n_val_uniform: int = 200_000
    n_test_uniform: int = 200_000
    n_uniform_test: int = 200_000
    candidates: tuple[Candidate, ...] = ()

    def to_json(self) -> dict:
        return {"train": self.train.to_json(), "n_val_uniform": self.n_val_uniform,
                "n_test_uniform": self.n_test_uniform, "n_uniform_test": self.n_uniform_test,
                "candidates": [c.to_json() for c in self.candidates]}

    def heldout_config(self, n_uniform: int, offset: int) -> DatasetConfig:
        """The validation (offset 1) / test-pool (offset 2) dataset: ``train``'s rules, its own seed."""
        scale = n_uniform / self.train.n_uniform
        return dataclasses.replace(
            self.train, n_uniform=n_uniform, seed=self.train.seed + offset,
            shard_size=min(self.train.shard_size, n_uniform),
            min_per_class=max(1, int(self.train.min_per_class * scale)),
            resample_per_round=max(1, int(self.train.resample_per_round * scale)))


UNIFORM_KIND = "jaxclutter.workspace.uniform/1"
"""Shard-format kind of a stored uniform test set (:func:`uniform_set` with a folder)."""
SET_NAMES = ("train", "val", "test", "uniform", "uniform_b")
"""The data sets :func:`build_sets` keeps, one folder each."""
SUMMARY = "evaluation.json"
"""File of :func:`run_evaluation`'s summary in its folder (names the selected checkpoint)."""


def uniform_set(n: int, seed: int, label: LabelConfig, folder: str | Path | None = None) -> dict[str, np.ndarray]:
    """n fresh uniform pairs (own seed) with their rollout classes: q0, goal, classes.

    With ``folder`` the set is kept there (one shard of :mod:`jaxclutter.utils.shards`, kind
    :data:`UNIFORM_KIND`) and read back, checksum verified, by the next call with the same arguments.
    """
    config = {"n": int(n), "seed": int(seed), "label": dataclasses.asdict(label)}
    writer = None if folder is None else shards.ShardWriter(folder, UNIFORM_KIND, config, n_shards=1)
    if writer is not None and writer.has(0):
        return writer.read(0, ROW_KEYS)
    q0, goal = sample_planar3_pairs(np.random.default_rng([seed, 10**6]), n)
    part = {"q0": q0, "goal": goal, "classes": label_pairs(q0, goal, label)}
    if writer is not None:
        counts = class_counts(part["classes"])
        writer.write(0, shards.ShardContent(rows=part, stats={"classes": {f"c{c}": int(k) for c, k in
                                                                          enumerate(counts, start=1)}}))
        writer.finish()
    return part


def missing_sets(folder: str | Path) -> list[str]:
    """Names of :data:`SET_NAMES` not completely labelled under ``folder`` (what :func:`build_sets` would label)."""
    out = []
    for name in SET_NAMES:
        m = Path(folder) / name / shards.MANIFEST
        try:
            complete = m.exists() and bool(json.loads(m.read_text()).get("complete"))
        except json.JSONDecodeError:
            complete = False
        if not complete:
            out.append(name)
    return out


def build_sets(cfg: EvalConfig, folder: str | Path,
               progress: Progress = silent) -> dict[str, dict[str, np.ndarray]]:
    """Generates (or resumes) every data set of the module docstring under ``folder`` (one folder each,
    :data:`SET_NAMES`).

    Returns:
      {"train", "val", "test", "uniform", "uniform_b", "thesis_test"}: dicts with q0, goal, classes
      (and ``uniform_rows``: how many leading rows are the uniform part, for val and test).
    """
    folder = Path(folder)
    say = progress or silent
    s = cfg.train.seed
    tr = generate_dataset(cfg.train, folder / "train", progress=lambda st, d, n: say(f"label train {st}", d, n))
    va = generate_dataset(cfg.heldout_config(cfg.n_val_uniform, 1), folder / "val",
                          progress=lambda st, d, n: say(f"label val {st}", d, n))
    te = generate_dataset(cfg.heldout_config(cfg.n_test_uniform, 2), folder / "test",
                          progress=lambda st, d, n: say(f"label test {st}", d, n))
    keep = ROW_KEYS
    sets = {
        "train": {k: tr[k][tr["split"] == 0] for k in keep},
        "thesis_test": {k: tr[k][tr["split"] == 2] for k in keep},
        "val": {**{k: va[k] for k in keep}, "uniform_rows": cfg.n_val_uniform},
        "test": {**{k: te[k] for k in keep}, "uniform_rows": cfg.n_test_uniform},
    }
    for name, off in (("uniform", 3), ("uniform_b", 4)):
        sets[name] = uniform_set(cfg.n_uniform_test, s + off, cfg.train.label, folder / name)
        say(f"label {name}", cfg.n_uniform_test, cfg.n_uniform_test)
    return sets


def report(y_true: np.ndarray, y_pred: np.ndarray) -> dict[str, Any]:
    """Accuracy, balanced accuracy (macro recall), per-class precision/recall/support (c1..c8 order)
    and the majority-class floor, as JSON-able values (precision/recall NaN -> None)."""
    m = learn.classification_metrics(np.asarray(y_true) - 1, np.asarray(y_pred) - 1, N_CLASSES)
    fix = lambda a: [None if not np.isfinite(v) else float(v) for v in np.asarray(a, float)]  # noqa: E731
    return {"accuracy": float(m.accuracy), "balanced_accuracy": float(m.balanced_accuracy),
            "macro_recall": float(m.balanced_accuracy), "majority_floor": float(m.majority_floor),
            "precision": fix(m.precision), "recall": fix(m.recall),
            "support": [int(v) for v in m.support], "n": int(len(y_true)),
            "confusion_row_normalised": np.asarray(m.confusion_row_normalised).round(4).tolist()}


def selection_score(val_report_all: dict, val_report_uniform: dict) -> float:
    """The validation criterion: mean of the uniform part's accuracy and the whole set's macro recall."""
    return 0.5 * (val_report_uniform["accuracy"] + val_report_all["macro_recall"])


def predict_u(model: nnx.Module, u: np.ndarray) -> np.ndarray:
    """Classes (N,) int32 in 1..8 of a classifier for inputs u (N, width)."""
    u = np.asarray(u, np.float32)
    if len(u) == 0:
        return np.empty(0, np.int32)
    return (np.asarray(learn.predict(model, u)).argmax(-1) + 1).astype(np.int32)


def train_classifier(c: Candidate, u_train: np.ndarray, y_train: np.ndarray, u_val: np.ndarray | None = None,
                     y_val: np.ndarray | None = None, *, ckpt_dir: str | Path | None = None,
                     progress: Progress = silent, mesh: Any = None) -> learn.TrainResult:
    """Trains the classifier of ``c`` with :func:`jaxclutter.learn.fit`, resuming from ``ckpt_dir``.

    Args:
      c: network and training settings.
      u_train: (N, width) inputs u = [q0; goal] [rad, m] (width 5 on planar3, 10 for a Jaco2 encoding);
        y_train: (N,) classes 1..8. u_val, y_val: the same for validation (None: no validation, so
        no best-epoch checkpoint).
      ckpt_dir: checkpoint folder (layout of :mod:`jaxclutter.learn.trainer`, ``c`` stored as its
        meta, read back by :func:`load_predictor`); a run of the same settings there resumes after its
        last epoch. None: no checkpoints.
      progress: ``progress(f"train {c.name}", epoch, c.epochs)`` after each epoch (its checkpoint written).
      mesh: optional ``jax.sharding.Mesh`` (:func:`jaxclutter.parallel.make_mesh`) for data-parallel
        training; the minibatch size must be a multiple of the number of devices. None: one device.

    Returns:
      :class:`jaxclutter.learn.TrainResult`: ``best_model`` (best validation accuracy), ``model``
      (last epoch), history.

    Raises:
      ValueError: inputs not (N, width) or not finite, classes outside 1..8 or not (N,).
    """
    width = encoding_width(c.encoding)[0]
    data = []
    for name, u, y in (("u_train", u_train, y_train), ("u_val", u_val, y_val)):
        if u is None and y is None and name == "u_val":
            data.append(None)
            continue
        u, y = np.asarray(u, np.float32), np.asarray(y, np.int32)
        if u.ndim != 2 or u.shape[1] != width or y.shape != (u.shape[0],):
            raise ValueError(f"{name} must be (N, {width}) for encoding {c.encoding!r} and its classes (N,), "
                             f"got {u.shape} and {y.shape}")
        if not np.isfinite(u).all():
            raise ValueError(f"{name} contains NaN or inf")
        if len(y) and (y.min() < 1 or y.max() > N_CLASSES):
            raise ValueError(f"classes of {name} must be 1..{N_CLASSES}, got range {y.min()}..{y.max()}")
        data.append(learn.ArrayData(u, y - 1))
    return learn.fit(c.make_model, data[0], data[1], c.train_config(), ckpt_dir=ckpt_dir, mesh=mesh,
                     progress=lambda h: (progress or silent)(f"train {c.name}", h.epoch, c.epochs), meta=c.to_json())


def train_candidate(c: Candidate, sets: dict, folder: Path,
                    progress: Progress = silent) -> tuple[nnx.Module, dict]:
    """Trains one candidate on ``sets["train"]`` with validation on ``sets["val"]``; returns the
    best-validation model and its summary (validation reports, score, history, seconds)."""
    tr, va = sets["train"], sets["val"]
    r = train_classifier(c, features(tr["q0"], tr["goal"]), tr["classes"], features(va["q0"], va["goal"]),
                         va["classes"], ckpt_dir=folder / f"ckpt_{c.name}", progress=progress)
    model = r.best_model
    pv = predict_u(model, features(va["q0"], va["goal"]))
    n_u = va["uniform_rows"]
    rep_all, rep_u = report(va["classes"], pv), report(va["classes"][:n_u], pv[:n_u])
    return model, {"candidate": c.to_json(), "val": rep_all, "val_uniform": rep_u,
                   "selection_score": selection_score(rep_all, rep_u), "best_epoch": r.best_epoch,
                   "history": r.history_json(), "train_seconds": r.seconds, "parameters": n_parameters(model),
                   "checkpoint": f"ckpt_{c.name}"}


def evaluate(model: nnx.Module, sets: dict) -> dict[str, dict]:
    """:func:`report` of a classifier on every held-out set (test, uniform, uniform_b, thesis_test)."""
    out = {}
    for name in ("test", "uniform", "uniform_b", "thesis_test"):
        s = sets[name]
        out[name] = report(s["classes"], predict_u(model, features(s["q0"], s["goal"])))
    return out


def nn_probe(train: dict, test: dict, max_test: int = 50_000) -> dict[str, Any]:
    """1-nearest-neighbour classifier from the training set (u scaled to [-1, 1]) on a test set.

    A leaky split (siblings of test samples in training) shows as a high 1-NN recall on the rare
    classes and a small median distance to the nearest training sample.

    Returns:
      dict: accuracy, recall (8,), median_nn_distance (scaled units), n.
    """
    from scipy.spatial import cKDTree

    Xtr = features(train["q0"], train["goal"]) / INPUT_SCALE
    Xte = features(test["q0"][:max_test], test["goal"][:max_test]) / INPUT_SCALE
    d, i = cKDTree(Xtr).query(Xte, k=1)
    r = report(test["classes"][:max_test], train["classes"][i])
    return {"accuracy": r["accuracy"], "recall": r["recall"], "median_nn_distance": float(np.median(d)),
            "n": int(len(Xte))}


def run_evaluation(cfg: EvalConfig, folder: str | Path,
                   progress: Progress = silent) -> dict[str, Any]:
    """Builds the sets, trains every candidate, selects on validation, reports the held-out sets.

    Every step resumes from ``folder``: the data sets (:func:`build_sets`), each candidate's
    checkpoints (``ckpt_<name>``); the summary is also written to ``folder/evaluation.json``
    (:func:`selected_checkpoint` reads it).

    Returns:
      dict: ``candidates`` (per name: validation summary and held-out reports), ``selected`` (name),
      ``selected_by`` ("validation"), ``checkpoint`` (``ckpt_<name>``, relative to ``folder``),
      ``nn_probe`` (thesis_test and test), ``class_counts`` and timings; and, not in the file,
      ``_models`` (name -> best-validation network) and ``_sets`` (:func:`build_sets`).
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    say = progress or silent
    t0 = time.perf_counter()
    sets = build_sets(cfg, folder, progress)
    t_label = time.perf_counter() - t0
    if not cfg.candidates:
        raise ValueError("EvalConfig.candidates is empty: nothing to train")
    cands, models = {}, {}
    for c in cfg.candidates:
        model, summary = train_candidate(c, sets, folder, progress=say)
        summary["heldout"] = evaluate(model, sets)
        cands[c.name], models[c.name] = summary, model
    best = max(cands, key=lambda k: cands[k]["selection_score"])
    probe = {k: nn_probe(sets["train"], sets[k]) for k in ("thesis_test", "test", "uniform")}
    summary = {"candidates": cands, "selected": best, "selected_by": "validation",
               "checkpoint": cands[best]["checkpoint"], "nn_probe": probe,
               "sizes": {k: int(len(v["classes"])) for k, v in sets.items()},
               "class_counts_train": np.bincount(sets["train"]["classes"], minlength=N_CLASSES + 1)[1:].tolist(),
               "label_seconds": t_label, "seconds": time.perf_counter() - t0}
    write_metrics(folder / SUMMARY, summary, config=cfg.to_json())
    return {**summary, "_models": models, "_sets": sets}


def selected_checkpoint(folder: str | Path) -> Path | None:
    """The checkpoint folder of the network :func:`run_evaluation` selected in ``folder`` (None: no summary there)."""
    path = Path(folder) / SUMMARY
    if not path.exists():
        return None
    return Path(folder) / json.loads(path.read_text())["checkpoint"]


def load_predictor(checkpoint: str | Path, which: str = "best") -> Callable[[Any, Any], np.ndarray]:
    """``predict(q0, goal) -> classes (B,) int32 in 1..8`` of a saved chapter-5 classifier.

    Args:
      checkpoint: a checkpoint folder of :func:`train_classifier` (``ckpt_<name>`` of the chapter's
        evaluation, of ``jaxclutter workspace train`` or of the Jaco2 classifier).
      which: "best" (best validation epoch) or "latest".

    The returned function checks its inputs like :func:`~jaxclutter.workspace.labels.label_pairs`:
    q0 (B, 3) [rad] and goal (B, 2) [m] on planar3, (B, 7) and (B, 3) for a Jaco2 network.

    Raises:
      FileNotFoundError: no checkpoint in the folder.
      ValueError: the folder holds a checkpoint of another model, or ``which`` is neither "best" nor "latest".
    """
    from jaxclutter.workspace.labels import check_pairs

    path = Path(checkpoint)
    if not (path / "train_config.json").exists():
        raise FileNotFoundError(f"no classifier checkpoint in {path} (train_config.json missing)")
    meta = json.loads((path / "train_config.json").read_text()).get("meta") or {}
    if not (isinstance(meta, dict) and meta.get("network") == NET_KIND):
        raise ValueError(f"{path} holds no chapter-5 classifier (its meta names no {NET_KIND}); "
                         "checkpoints of jaxclutter.workspace.train_classifier are loaded here")
    c = Candidate.from_json(meta)
    model = learn.load_model(path, c.make_model, which=which)
    width = encoding_width(c.encoding)[0]
    n, m = (3, 2) if width == 5 else (7, 3)
    name = "planar3" if width == 5 else "jaco2"

    def predict(q0, goal) -> np.ndarray:
        q0, goal = check_pairs(q0, goal, n, m, name)
        return predict_u(model, np.concatenate([q0, goal], axis=1).astype(np.float32))

    return predict
