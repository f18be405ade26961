"""Training data for :func:`jaxclutter.learn.fit`: arrays that fit on the device, or a host stream.

Inputs are any pytree of arrays with a common leading sample axis: one (N, D) array, a dict of
(N, H, W, C) images and (N, P, C) point sets (a model with two inputs receives the dict), ...
Labels are (N,) (integer classes, or 0/1 for a binary loss).
"""

from __future__ import annotations

import dataclasses
from typing import Any, Callable, Iterable, Sequence

import jax
import numpy as np

Batch = tuple[Any, Any]
"""(inputs pytree with leading axis B, labels (B,))."""


def _leaf_name(path) -> str:
    return "x" + "".join(f"[{getattr(k, 'key', getattr(k, 'idx', k))!r}]" for k in path)


def check_batch(x: Any, y: Any, what: str = "data") -> int:
    """Checks that every leaf of ``x`` and ``y`` shares the leading size and floats are finite.

    Returns:
      N, the number of samples.
    """
    leaves = jax.tree_util.tree_leaves_with_path(x)
    if not leaves:
        raise ValueError(f"{what}: inputs x hold no arrays")
    y_shape = np.shape(y)
    if len(y_shape) < 1:
        raise ValueError(f"{what}: labels y must be (N,), got shape {y_shape}")
    n = int(y_shape[0])
    for path, leaf in leaves:
        shape = np.shape(leaf)
        if len(shape) < 1 or shape[0] != n:
            raise ValueError(f"{what}: {_leaf_name(path)} has shape {shape}, expected leading size {n} (of y)")
        dtype = np.dtype(getattr(leaf, "dtype", np.asarray(leaf).dtype))
        if np.issubdtype(dtype, np.floating) and not np.isfinite(np.asarray(leaf)).all():
            raise ValueError(f"{what}: {_leaf_name(path)} contains NaN or inf")
    return n


@dataclasses.dataclass(frozen=True, eq=False)
class ArrayData:
    """A data set held whole in memory (moved to the device once; shuffled there every epoch).

    Attributes:
      x: inputs, a pytree of arrays with leading size N.
      y: (N,) labels.
    """

    x: Any
    y: Any

    def __post_init__(self):
        check_batch(self.x, self.y, "ArrayData")

    def __len__(self) -> int:
        return int(np.shape(self.y)[0])


@dataclasses.dataclass(frozen=True, eq=False)
class StreamData:
    """A data set streamed from the host batch by batch (for sets larger than device memory).

    Attributes:
      batches: ``batches(epoch) -> iterable of (x, y)`` with epoch = 0, 1, ...; each x a pytree with
        leading size B. It must be deterministic in ``epoch`` (e.g. a reader shuffled with
        ``seed + epoch``) for a resumed run to continue bit-identically. Keep B fixed (a different
        last batch compiles one more step). The trainer moves one batch ahead to the device while
        the current one trains.
      steps_per_epoch: batches per epoch (sets the learning-rate schedule); training takes at most
        this many batches of each epoch's iterable.
    """

    batches: Callable[[int], Iterable[Batch]]
    steps_per_epoch: int

    def __post_init__(self):
        if not callable(self.batches):
            raise ValueError("StreamData.batches must be a callable epoch -> iterable of (x, y)")
        if not (isinstance(self.steps_per_epoch, (int, np.integer)) and self.steps_per_epoch >= 1):
            raise ValueError(f"StreamData.steps_per_epoch must be a positive int, got {self.steps_per_epoch!r}")


Data = ArrayData | StreamData


def array_batches(x: Any, y: Any, batch_size: int, *, shuffle_seed: int | None = None) -> Iterable[Batch]:
    """Host-side batches of in-memory arrays (last partial batch dropped), optionally shuffled.

    A convenience to build a :class:`StreamData` over NumPy arrays (tests, memory-mapped files).
    """
    n = check_batch(x, y, "array_batches")
    order = np.arange(n) if shuffle_seed is None else np.random.default_rng(shuffle_seed).permutation(n)
    for s in range(0, n - batch_size + 1, batch_size):
        idx = np.sort(order[s:s + batch_size]) if shuffle_seed is None else order[s:s + batch_size]
        yield jax.tree_util.tree_map(lambda a: np.asarray(a)[idx], x), np.asarray(y)[idx]


def shard_stream(reader: Any, inputs: str | Sequence[str], label: str, batch_size: int, *, mask: Any = None,
                 seed: int = 0, shards_in_memory: int = 1) -> StreamData:
    """:class:`StreamData` over a sharded dataset (:class:`jaxclutter.utils.shards.ShardReader`).

    Args:
      reader: the open dataset.
      inputs: one row-array name (x is that array) or several (x is a dict of them).
      label: the row array of labels.
      batch_size: rows per batch (a last partial batch is dropped).
      mask: (N,) bool rows to use (e.g. ``reader.split("scene_index", fractions, seed) == 0``).
      seed: epoch ``e`` is shuffled with ``seed + e`` (deterministic, so resume is bit-identical).
      shards_in_memory: shards mixed before batching.
    """
    names = [inputs] if isinstance(inputs, str) else list(inputs)
    steps = reader.count(mask) // batch_size
    if steps < 1:
        raise ValueError(f"shard_stream: {reader.count(mask)} rows make no batch of {batch_size}")

    def batches(epoch: int) -> Iterable[Batch]:
        for b in reader.stream([*names, label], batch_size, seed=seed + epoch, mask=mask,
                               shards_in_memory=shards_in_memory):
            yield (b[names[0]] if isinstance(inputs, str) else {k: b[k] for k in names}), b[label]

    return StreamData(batches, steps)
