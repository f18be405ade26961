"""Learned choice of the null-space objective (thesis ch. 5): workspace labelling and classifier.

* :mod:`~jaxclutter.workspace.labels`: ``label_pairs`` (batched, jitted edge), ``label_pair`` and
  ``rollout_ok`` (pure, single instance), the Table 5.1 class mapping.
* :mod:`~jaxclutter.workspace.dataset`: resumable dataset generation with rare-class resampling.
* :mod:`~jaxclutter.workspace.model`: the Flax NNX MLP of Eq. (5.2)-(5.5), trained by :func:`jaxclutter.learn.fit`.
* :mod:`~jaxclutter.workspace.maps`: workspace maps (Fig. 5.3, 5.6) and the areas of Table 5.2.
* :mod:`~jaxclutter.workspace.experiment`: the whole chapter (``jaxclutter reproduce``);
  :mod:`~jaxclutter.workspace.cli`: ``jaxclutter workspace label|train|map``.
"""

from jaxclutter.workspace.dataset import DatasetConfig, generate_dataset, load_dataset
from jaxclutter.workspace.labels import (
    CLASS_TABLE,
    LabelConfig,
    classes_from_zeta,
    label_pair,
    label_pairs,
    rollout_ok,
    zeta_from_classes,
)
from jaxclutter.workspace.maps import areas, grid_goals, label_map, predict_map
from jaxclutter.workspace.model import (
    Classifier,
    TrainConfig,
    classification_report,
    load_classifier,
    predict_classes,
    time_to_target,
    train,
)

__all__ = [
    "CLASS_TABLE", "LabelConfig", "classes_from_zeta", "label_pair", "label_pairs", "rollout_ok",
    "zeta_from_classes", "DatasetConfig", "generate_dataset", "load_dataset", "areas", "grid_goals",
    "label_map", "predict_map", "Classifier", "TrainConfig", "classification_report", "load_classifier",
    "predict_classes", "time_to_target", "train",
]
