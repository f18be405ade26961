"""Losses of the training engine: per-sample values, averaged over the batch by the trainer.

A loss is ``loss(outputs, labels) -> (B,)`` (or a scalar). Two are built in and named in
:class:`~jaxclutter.learn.TrainConfig`:

* ``"softmax_ce"``: multi-class, outputs (B, K) logits, labels (B,) integer classes 0..K-1;
  ``-log softmax(logits)[label]``. Predicted class ``argmax``.
* ``"sigmoid_bce"``: binary with logits, outputs (B,) or (B, 1) logits, labels (B,) 0/1;
  ``-[y log sigmoid(z) + (1 - y) log(1 - sigmoid(z))]`` (numerically stable form). Predicted class
  ``z > 0``.

``class_weights`` (one weight per class) multiply each sample's loss by the weight of its label, the
usual answer to class imbalance.
"""

from __future__ import annotations

from typing import Any, Callable, Sequence

import jax
import jax.numpy as jnp
import optax

Loss = Callable[[jax.Array, jax.Array], jax.Array]


def softmax_ce(logits: jax.Array, labels: jax.Array) -> jax.Array:
    """(B, K) logits, (B,) int labels 0..K-1 -> (B,) cross-entropy [nats]."""
    return optax.softmax_cross_entropy_with_integer_labels(logits, labels.astype(jnp.int32))


def sigmoid_bce(logits: jax.Array, labels: jax.Array) -> jax.Array:
    """(B,) or (B, 1) logits, (B,) labels 0/1 -> (B,) binary cross-entropy [nats]."""
    z = logits.reshape(labels.shape[0])
    return optax.sigmoid_binary_cross_entropy(z, labels.astype(z.dtype))


LOSSES: dict[str, Loss] = {"softmax_ce": softmax_ce, "sigmoid_bce": sigmoid_bce}
"""The built-in losses by name."""


def resolve_loss(loss: str | Loss, class_weights: Sequence[float] | None = None) -> Loss:
    """The per-sample loss function for a name of :data:`LOSSES` or a callable, with class weights."""
    if isinstance(loss, str):
        if loss not in LOSSES:
            raise ValueError(f"loss must be one of {sorted(LOSSES)} or a callable, got {loss!r}")
        fn = LOSSES[loss]
    elif callable(loss):
        fn = loss
    else:
        raise ValueError(f"loss must be one of {sorted(LOSSES)} or a callable, got {loss!r}")
    if class_weights is None:
        return fn
    w_host = tuple(float(w) for w in class_weights)

    def weighted(outputs: jax.Array, labels: jax.Array) -> jax.Array:
        w = jnp.asarray(w_host, outputs.dtype)[labels.astype(jnp.int32)]
        return fn(outputs, labels) * w

    return weighted


def predicted_classes(loss: str | Any, outputs: Any) -> Any:
    """Class decisions of a built-in loss's outputs ((N,) int); None for a custom loss."""
    import numpy as np

    outputs = np.asarray(outputs)
    if loss == "softmax_ce":
        return outputs.argmax(-1)
    if loss == "sigmoid_bce":
        return (outputs.reshape(len(outputs)) > 0).astype(np.int64)
    return None


def n_classes_of(loss: str | Any, outputs: Any) -> int | None:
    """Number of classes a built-in loss's outputs decide between; None for a custom loss."""
    if loss == "softmax_ce":
        return int(outputs.shape[-1])
    if loss == "sigmoid_bce":
        return 2
    return None
