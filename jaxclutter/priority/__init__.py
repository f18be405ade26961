"""Learned choice of the null-space objective (thesis ch. 5): workspace labelling and classifier."""

from jaxclutter.priority.labels import (
    CLASS_TABLE,
    LabelConfig,
    classes_from_zeta,
    label_pair,
    label_pairs,
    rollout_ok,
    zeta_from_classes,
)

__all__ = [
    "CLASS_TABLE", "LabelConfig", "classes_from_zeta", "label_pair", "label_pairs", "rollout_ok",
    "zeta_from_classes",
]
