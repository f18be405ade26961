"""Learned choice of the null-space objective (thesis ch. 5): workspace labelling and classifier.

* :mod:`~jaxclutter.workspace.labels`: ``label_pairs`` (batched, jitted edge), ``label_pair`` and
  ``rollout_ok`` (pure, single instance), the Table 5.1 class mapping.
* :mod:`~jaxclutter.workspace.dataset`: resumable dataset generation with rare-class resampling.
* :mod:`~jaxclutter.workspace.maps`: workspace maps (Fig. 5.3, 5.6) and the areas of Table 5.2.
* :mod:`~jaxclutter.workspace.evaluation`: held-out test sets from their own seeds, selection on
  validation, per-class reports, ``load_predictor``; :mod:`~jaxclutter.workspace.networks`: the MLP
  over raw / kinematic / segment / Jaco2 encodings.
* :mod:`~jaxclutter.workspace.jaco2`: the 7-DoF Jaco2 (``label_pairs(..., robot=jaco2())``);
  :mod:`~jaxclutter.workspace.margins`: signed reachability margins; :mod:`~jaxclutter.workspace.extras`:
  Jaco2 maps and volumes, the margin network, the gain sweeps.
* :mod:`~jaxclutter.workspace.experiment`: the whole chapter (``jaxclutter reproduce``);
  :mod:`~jaxclutter.workspace.cli`: ``jaxclutter workspace label|train|map``.
"""

from jaxclutter.workspace.dataset import DatasetConfig, generate_dataset, load_workspace_dataset
from jaxclutter.workspace.labels import (
    CLASS_TABLE,
    LabelConfig,
    classes_from_zeta,
    label_pair,
    label_pairs,
    rollout_ok,
    zeta_from_classes,
)
from jaxclutter.workspace.evaluation import load_predictor
from jaxclutter.workspace.maps import areas, grid_goals, label_map, predict_map
from jaxclutter.workspace.margins import classes_from_margins, margin_pairs

__all__ = [
    "CLASS_TABLE", "LabelConfig", "classes_from_zeta", "label_pair", "label_pairs", "rollout_ok",
    "zeta_from_classes", "DatasetConfig", "generate_dataset", "load_workspace_dataset", "areas", "grid_goals",
    "label_map", "predict_map", "load_predictor", "margin_pairs", "classes_from_margins",
]
