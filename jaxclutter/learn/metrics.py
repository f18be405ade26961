"""Classification metrics on the host (NumPy): any number of classes, and ROC tools for binary scores.

Classes are integers ``0 .. K-1``; the confusion matrix has the true class along rows. Quantities
that are undefined (precision of a class never predicted, recall of a class with no sample) are NaN,
never a silent 0.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np


def _labels(name: str, y: Any, n_classes: int) -> np.ndarray:
    y = np.asarray(y)
    if y.ndim != 1:
        raise ValueError(f"{name} must be (N,) class indices, got shape {y.shape}")
    if y.size and not np.issubdtype(y.dtype, np.integer) and not np.issubdtype(y.dtype, np.bool_):
        if not np.all(np.equal(np.mod(y, 1), 0)):
            raise ValueError(f"{name} must hold integer class indices, got dtype {y.dtype} with fractions")
    y = y.astype(np.int64)
    if y.size and (y.min() < 0 or y.max() >= n_classes):
        raise ValueError(f"{name} must hold classes 0..{n_classes - 1}, got range {y.min()}..{y.max()}")
    return y


def confusion_matrix(y_true: Any, y_pred: Any, n_classes: int) -> np.ndarray:
    """Counts C[i, j] of samples of true class i predicted as j.

    Args:
      y_true, y_pred: (N,) integer classes in 0..n_classes-1.
      n_classes: K >= 1.

    Returns:
      C: (K, K) int64.
    """
    if not (isinstance(n_classes, (int, np.integer)) and n_classes >= 1):
        raise ValueError(f"n_classes must be a positive int, got {n_classes!r}")
    t, p = _labels("y_true", y_true, n_classes), _labels("y_pred", y_pred, n_classes)
    if t.shape != p.shape:
        raise ValueError(f"y_true and y_pred must have the same shape, got {t.shape} and {p.shape}")
    C = np.zeros((n_classes, n_classes), np.int64)
    np.add.at(C, (t, p), 1)
    return C


@dataclasses.dataclass(frozen=True, eq=False)
class ClassificationMetrics:
    """Metrics of one labelled prediction set (:func:`classification_metrics`).

    Attributes:
      confusion: (K, K) int64 counts, row = true class, column = predicted class.
      support: (K,) samples per true class; predicted: (K,) predictions per class.
      precision, recall, f1: (K,) per class; NaN where undefined (no prediction / no support).
      accuracy: fraction correct (NaN for no samples).
      balanced_accuracy: macro recall, the mean recall over classes that have samples.
      majority_floor: accuracy of always answering the most frequent true class (the floor a
        classifier must beat on imbalanced data).
    """

    confusion: np.ndarray
    support: np.ndarray
    predicted: np.ndarray
    precision: np.ndarray
    recall: np.ndarray
    f1: np.ndarray
    accuracy: float
    balanced_accuracy: float
    majority_floor: float

    @property
    def n_classes(self) -> int:
        return int(self.confusion.shape[0])

    @property
    def confusion_row_normalised(self) -> np.ndarray:
        """(K, K) rows divided by their support (rows without samples are 0)."""
        s = self.support[:, None]
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(s > 0, self.confusion / np.maximum(s, 1), 0.0)

    def to_json(self) -> dict[str, Any]:
        """Plain lists and floats (NaN stays NaN), for ``atomic_write_json``."""
        d = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        return {k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in d.items()}


def classification_metrics(y_true: Any, y_pred: Any, n_classes: int) -> ClassificationMetrics:
    """Confusion matrix, per-class precision/recall/F1, accuracy, balanced accuracy, majority floor.

    Args:
      y_true: (N,) true classes in 0..n_classes-1.
      y_pred: (N,) predicted classes in 0..n_classes-1.
      n_classes: K.

    Returns:
      :class:`ClassificationMetrics`.
    """
    C = confusion_matrix(y_true, y_pred, n_classes)
    support, predicted = C.sum(1), C.sum(0)
    diag = np.diag(C).astype(np.float64)
    n = int(C.sum())
    with np.errstate(invalid="ignore", divide="ignore"):
        recall = np.where(support > 0, diag / np.maximum(support, 1), np.nan)
        precision = np.where(predicted > 0, diag / np.maximum(predicted, 1), np.nan)
        denom = precision + recall
        f1 = np.where(denom > 0, 2 * precision * recall / np.where(denom > 0, denom, 1.0), 0.0)
        f1 = np.where(np.isnan(precision) | np.isnan(recall), np.nan, f1)
    has = support > 0
    return ClassificationMetrics(
        confusion=C, support=support, predicted=predicted, precision=precision, recall=recall, f1=f1,
        accuracy=float(diag.sum() / n) if n else float("nan"),
        balanced_accuracy=float(recall[has].mean()) if has.any() else float("nan"),
        majority_floor=float(support.max() / n) if n else float("nan"))


def _binary(y_true: Any, scores: Any) -> tuple[np.ndarray, np.ndarray]:
    y, s = np.asarray(y_true), np.asarray(scores, np.float64)
    if y.ndim != 1 or s.shape != y.shape:
        raise ValueError(f"y_true and scores must both be (N,), got {y.shape} and {s.shape}")
    if not np.isin(y, (0, 1)).all():
        raise ValueError("y_true must hold binary labels 0/1 (or bool)")
    if not np.isfinite(s).all():
        raise ValueError("scores contain NaN or inf")
    return y.astype(bool), s


def roc_points(y_true: Any, scores: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """ROC curve of binary scores: a sample is called positive when ``score >= threshold``.

    Args:
      y_true: (N,) labels 0/1 (both classes present).
      scores: (N,) scores, larger = more positive (logits or probabilities).

    Returns:
      (fpr, tpr, thresholds), each (M + 1,) for the M distinct scores: thresholds decreasing, the
      first is ``+inf`` (nothing called positive: fpr = tpr = 0), the last the smallest score
      (everything positive: fpr = tpr = 1).
    """
    y, s = _binary(y_true, scores)
    n_pos, n_neg = int(y.sum()), int((~y).sum())
    if n_pos == 0 or n_neg == 0:
        raise ValueError(f"roc_points needs both classes, got {n_pos} positives and {n_neg} negatives")
    order = np.argsort(-s, kind="stable")
    s_sorted, y_sorted = s[order], y[order]
    tp, fp = np.cumsum(y_sorted), np.cumsum(~y_sorted)
    last = np.r_[np.nonzero(np.diff(s_sorted))[0], len(s_sorted) - 1]  # last index of each distinct score
    fpr = np.r_[0.0, fp[last] / n_neg]
    tpr = np.r_[0.0, tp[last] / n_pos]
    return fpr, tpr, np.r_[np.inf, s_sorted[last]]


def roc_auc(y_true: Any, scores: Any) -> float:
    """Area under :func:`roc_points` (trapezoids; ties count half)."""
    fpr, tpr, _ = roc_points(y_true, scores)
    return float(np.sum(np.diff(fpr) * (tpr[1:] + tpr[:-1]) / 2))


def threshold_for_recall(y_true: Any, scores: Any, recall: float) -> float:
    """The largest threshold whose recall (``score >= threshold`` called positive) reaches ``recall``.

    Args:
      y_true: (N,) labels 0/1 with at least one positive.
      scores: (N,) scores, larger = more positive.
      recall: required recall in (0, 1].

    Returns:
      threshold: one of the scores (calling ``score >= threshold`` positive gives recall >= ``recall``
      and every larger threshold gives less).
    """
    if not 0.0 < float(recall) <= 1.0:
        raise ValueError(f"recall must be in (0, 1], got {recall!r}")
    y, s = _binary(y_true, scores)
    pos = np.sort(s[y])[::-1]
    if pos.size == 0:
        raise ValueError("threshold_for_recall needs at least one positive sample")
    k = int(np.ceil(float(recall) * pos.size - 1e-9))  # positives that must score >= threshold
    return float(pos[max(k, 1) - 1])
