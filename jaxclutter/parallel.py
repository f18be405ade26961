"""Data parallelism over all devices of a host with JAX's own sharding (``Mesh``/``NamedSharding``).

The batch entry points of jaxclutter (workspace labelling, training loops) accept an optional
``mesh``. With ``mesh=None`` they run exactly as before on the default device. With a mesh, the
leading (batch) axis of the inputs is sharded over the mesh's single axis ``"batch"``: per-sample
work (vmapped rollouts) needs no communication and gives bit-identical results; training computes
the gradient of the mean loss over the global batch, which XLA turns into an all-reduce (results
equal the single-device ones within float tolerance, since the reduction order changes).

On CPU, ``XLA_FLAGS=--xla_force_host_platform_device_count=8`` gives 8 host devices for testing.
"""

from __future__ import annotations

from typing import Any, Callable, Sequence

import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec as P

from jaxclutter.utils.report import Progress, silent

BATCH_AXIS = "batch"


def make_mesh(n_devices: int | None = None, devices: Sequence[Any] | None = None) -> Mesh:
    """A 1-D mesh named ``"batch"`` over the first ``n_devices`` devices (default: all).

    Raises:
      ValueError: if more devices are asked for than exist.
    """
    devs = list(jax.devices() if devices is None else devices)
    if n_devices is not None:
        if not 1 <= n_devices <= len(devs):
            raise ValueError(f"n_devices must be in 1..{len(devs)}, got {n_devices}")
        devs = devs[:n_devices]
    return Mesh(np.asarray(devs), (BATCH_AXIS,))


def batch_sharding(mesh: Mesh) -> NamedSharding:
    """Sharding of arrays whose leading axis is the batch."""
    return NamedSharding(mesh, P(BATCH_AXIS))


def replicated(mesh: Mesh) -> NamedSharding:
    """Sharding of arrays held whole on every device (parameters, optimiser state)."""
    return NamedSharding(mesh, P())


def pad_batch(tree: Any, multiple: int) -> tuple[Any, int]:
    """Pads the leading axis of every leaf to a multiple of ``multiple`` by repeating the last row.

    Repeating a real row (instead of zeros) keeps padded entries valid inputs (no NaN from
    degenerate values); callers drop them with the returned original size.

    Returns:
      (padded tree, original batch size).
    """
    leaves = jax.tree_util.tree_leaves(tree)
    if not leaves:
        raise ValueError("pad_batch: empty input")
    b = int(leaves[0].shape[0])
    for leaf in leaves:
        if leaf.shape[0] != b:
            raise ValueError(f"pad_batch: leading axes differ ({leaf.shape[0]} vs {b})")
    pad = (-b) % multiple
    if pad == 0:
        return tree, b

    def _pad(x):
        xp = np if isinstance(x, np.ndarray) else jnp  # host data stays on the host until sharded
        return xp.concatenate([x, xp.repeat(x[-1:], pad, axis=0)], axis=0)

    return jax.tree_util.tree_map(_pad, tree), b


def shard_batch(tree: Any, mesh: Mesh) -> Any:
    """Places every leaf with its leading axis split over the mesh (size must divide evenly)."""
    n = mesh.devices.size
    for leaf in jax.tree_util.tree_leaves(tree):
        if leaf.shape[0] % n:
            raise ValueError(f"shard_batch: batch {leaf.shape[0]} is not a multiple of {n} devices; pad first")
    return jax.device_put(tree, batch_sharding(mesh))


def replicate(tree: Any, mesh: Mesh) -> Any:
    """Places every leaf whole on every device of the mesh."""
    return jax.device_put(tree, replicated(mesh))


def map_batched(fn: Callable[..., Any], *args: Any, mesh: Mesh | None = None, chunk: int | None = None,
                progress: Progress = silent, stage: str = "batch") -> Any:
    """Applies a batched function (already vmapped, typically jitted) over the leading axis.

    Every call of ``fn`` sees the same batch shape (the last chunk is padded by repeating its last
    row, and the padding is dropped from the outputs), so ``fn`` compiles once.

    Args:
      fn: maps arrays with a leading batch axis to outputs with the same leading axis.
      *args: pytrees of arrays with equal leading size B.
      mesh: shard the batch over this mesh (None: default device, unchanged behaviour).
      chunk: process at most this many samples per call (bounds device memory); rounded up to a
        multiple of the mesh size.
      progress: a :class:`~jaxclutter.utils.report.Progress`, called as ``progress(stage, done, B)``
        with the number of samples done after each chunk.
      stage: the stage name given to ``progress``.

    Returns:
      fn's outputs for all B samples, as NumPy arrays (gathered on the host).
    """
    leaves = jax.tree_util.tree_leaves(args)
    if not leaves:
        raise ValueError("map_batched: no inputs")
    b = int(leaves[0].shape[0])
    if chunk is not None and chunk < 1:
        raise ValueError(f"chunk must be >= 1, got {chunk}")
    n_dev = 1 if mesh is None else mesh.devices.size
    step = b if chunk is None or chunk >= b else int(chunk)
    step = -(-step // n_dev) * n_dev
    outs = []
    for start in range(0, b, step):
        part = jax.tree_util.tree_map(lambda x: x[start:start + step], args)
        part, size = pad_batch(part, step)
        if mesh is not None:
            part = shard_batch(part, mesh)
        out = fn(*part)
        outs.append(jax.tree_util.tree_map(lambda y: np.asarray(y)[:size], out))
        progress(stage, min(start + step, b), b)
    return jax.tree_util.tree_map(lambda *ys: np.concatenate(ys, axis=0), *outs)
