"""Learned choice of the null-space objective (thesis ch. 5): workspace labelling and classifier.

* :mod:`~jaxclutter.workspace.labels`: the Table 5.1 labels of start/goal pairs by three CLIK
  rollouts (F1 none, F2 manipulability, F3 joint limits): ``label_pairs`` (batched edge), ``label_pair``
  and ``rollout_ok`` (pure, single instance), the class mapping.
* :mod:`~jaxclutter.workspace.margins`: the signed margin of each algorithm (the labels are their
  signs; one rollout scan gives both), the margin regression's loss and calibration.
* :mod:`~jaxclutter.workspace.dataset`: resumable dataset generation with rare-class resampling.
* :mod:`~jaxclutter.workspace.networks`: the tanh MLP of Eq. (5.2)-(5.4) over raw / kinematic /
  segment / Jaco2 input encodings.
* :mod:`~jaxclutter.workspace.evaluation`: data sets from their own seeds, ``train_classifier``,
  the candidates chosen on validation, held-out reports, ``load_predictor``.
* :mod:`~jaxclutter.workspace.maps`: workspace maps (Fig. 5.3, 5.6) and the areas of Table 5.2.
* :mod:`~jaxclutter.workspace.jaco2`: the chapter on the 7-DoF Jaco2 (``label_pairs(..., robot=jaco2())``),
  its slice maps and volume fractions.
* :mod:`~jaxclutter.workspace.extras`: the Jaco2 classifier, the margin network and the gain sweeps.
* :mod:`~jaxclutter.workspace.experiment`: :class:`ExperimentConfig` and the chapter's stages
  (``label``, ``train``, ``draw_maps``, ``run``, ``reproduce``); :mod:`~jaxclutter.workspace.cli`:
  ``jaxclutter workspace label|train|map``.
"""

from jaxclutter.workspace import (
    dataset,
    evaluation,
    experiment,
    extras,
    jaco2,
    labels,
    maps,
    margins,
    networks,
)
from jaxclutter.workspace.dataset import (
    DatasetConfig,
    features,
    generate_dataset,
    load_workspace_dataset,
    sample_planar3_pairs,
)
from jaxclutter.workspace.evaluation import (
    Candidate,
    EvalConfig,
    build_sets,
    load_predictor,
    predict_u,
    report,
    run_evaluation,
    train_classifier,
)
from jaxclutter.workspace.experiment import ExperimentConfig
from jaxclutter.workspace.extras import ExtrasConfig, run_extras
from jaxclutter.workspace.jaco2 import jaco2_label_config, label_slice, sample_jaco2_pairs, volume_fractions
from jaxclutter.workspace.labels import (
    CLASS_TABLE,
    LabelConfig,
    classes_from_zeta,
    label_pair,
    label_pairs,
    rollout_margins_lanes,
    rollout_ok,
    rollout_ok_lanes,
    zeta_from_classes,
)
from jaxclutter.workspace.maps import MAP_Q0, areas, draw_thesis_maps, grid_goals, label_map, predict_map
from jaxclutter.workspace.margins import calibration, classes_from_margins, margin_loss, margin_pairs
from jaxclutter.workspace.networks import ENCODINGS, Net, n_parameters

__all__ = [
    # modules
    "dataset", "evaluation", "experiment", "extras", "jaco2", "labels", "maps", "margins", "networks",
    # labels and margins
    "CLASS_TABLE", "LabelConfig", "classes_from_zeta", "label_pair", "label_pairs", "rollout_margins_lanes",
    "rollout_ok", "rollout_ok_lanes", "zeta_from_classes",
    "calibration", "classes_from_margins", "margin_loss", "margin_pairs",
    # data sets
    "DatasetConfig", "features", "generate_dataset", "load_workspace_dataset", "sample_planar3_pairs",
    # networks, training, evaluation and the trained model's loader
    "ENCODINGS", "Net", "n_parameters",
    "Candidate", "EvalConfig", "build_sets", "load_predictor", "predict_u", "report", "run_evaluation",
    "train_classifier",
    # maps and Table 5.2
    "MAP_Q0", "areas", "draw_thesis_maps", "grid_goals", "label_map", "predict_map",
    # the Jaco2 and the extras
    "jaco2_label_config", "label_slice", "sample_jaco2_pairs", "volume_fractions", "ExtrasConfig", "run_extras",
    # the chapter's experiment
    "ExperimentConfig",
]
