"""Robots named on a command line and batches of configurations or goals in files (host side, never traced).

The inputs and outputs of ``jaxclutter kinematics fk|ik`` (and the robot of ``jaxclutter dynamics``):

* :func:`load_robot`: a bundled robot by name (:data:`BUNDLED_ROBOTS`) or the chain of a URDF / MJCF
  file (``--base-link`` / ``--tip-link`` pick a sub-chain).
* :func:`read_batch`: a (B, m) float64 array from a ``.npy``, ``.npz`` or ``.csv`` file, checked
  (columns, finite values) with one :class:`ValueError` naming the file.
* :func:`write_batch`: named arrays to ``<stem>.npz`` or ``<stem>.csv`` (one row per batch element,
  a header naming every column), atomically.
"""

from __future__ import annotations

import io
import os
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from jaxclutter.robot import Robot
from jaxclutter.utils.io import atomic_write_bytes, atomic_write_text, npz_bytes

BUNDLED_ROBOTS = ("jaco2", "planar3")
"""Robots that :func:`load_robot` builds by name (``jaxclutter.robots.<name>``)."""

BATCH_SUFFIXES = (".npy", ".npz", ".csv")
"""File kinds :func:`read_batch` reads."""

FORMATS = ("npz", "csv")
"""File kinds :func:`write_batch` writes."""

__all__ = ["BUNDLED_ROBOTS", "ROBOT_FILE_SUFFIXES", "BATCH_SUFFIXES", "FORMATS", "load_robot", "read_batch", "write_batch"]


ROBOT_FILE_SUFFIXES = (".urdf", ".xml", ".mjcf")
"""File kinds :func:`load_robot` reads: a URDF (root ``<robot>``) or an MJCF (root ``<mujoco>``)."""


def load_robot(spec: str, dtype: Any = None, base_link: str | None = None, tip_link: str | None = None) -> Robot:
    """The robot named by ``spec``: one of :data:`BUNDLED_ROBOTS`, or the serial chain of a robot file.

    Args:
      spec: a bundled robot name, or a path to a URDF or MJCF file (:data:`ROBOT_FILE_SUFFIXES`; the
        root element tells which): :func:`jaxclutter.robots.from_urdf` / :func:`~jaxclutter.robots.from_mjcf`.
      dtype: array dtype (default as ``jaxclutter.robots``).
      base_link, tip_link: the chain's first and last link (MJCF: body) of a file; default the root and
        the one moving branch's end. Only for a file.

    Raises:
      ValueError: for an unknown name, a missing or bad file (one line naming it), or base/tip links
        given with a bundled robot.
    """
    from jaxclutter import robots

    path = Path(spec)
    is_file = path.suffix.lower() in ROBOT_FILE_SUFFIXES or os.sep in spec
    if not is_file:
        if spec not in BUNDLED_ROBOTS:
            raise ValueError(f"robot must be one of {', '.join(BUNDLED_ROBOTS)} or a URDF/MJCF file "
                             f"({', '.join(ROBOT_FILE_SUFFIXES)}), got {spec!r}")
        if base_link is not None or tip_link is not None:
            raise ValueError(f"robot {spec!r}: base_link / tip_link pick a chain of a robot file, not of a bundled robot")
        return getattr(robots, spec)(dtype)
    if not path.is_file():
        raise ValueError(f"robot file {spec!r} does not exist")
    with open(path, "rb") as f:
        head = f.read(4096).decode("utf-8", "replace")
    if "<mujoco" in head:
        return robots.from_mjcf(path, base_link, tip_link, dtype=dtype)
    return robots.from_urdf(path, base_link, tip_link, dtype=dtype)


def _load_csv(path: Path) -> np.ndarray:
    """Comma-separated numbers, ``#`` comments, an optional first line of column names."""
    text = path.read_text()
    lines = [ln for ln in text.splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
    if lines:
        try:
            [float(x) for x in lines[0].split(",")]
        except ValueError:  # a header of column names
            lines = lines[1:]
    if not lines:
        return np.zeros((0, 0))
    return np.loadtxt(io.StringIO("\n".join(lines)), delimiter=",", ndmin=2, dtype=np.float64)


def read_batch(path: str | os.PathLike, columns: int | tuple[int, ...], what: str = "file",
               key: str | None = None) -> np.ndarray:
    """A checked batch of rows from a file.

    Args:
      path: a ``.npy`` (one 2-D array), ``.npz`` (one array, or the one named ``key``) or ``.csv``
        file (rows of comma-separated numbers, optionally a header line) [any units].
      columns: the number of columns each row must have, or the accepted numbers.
      what: how the error messages name the file (e.g. ``"--q"``).
      key: the array to take from an ``.npz`` holding several.

    Returns:
      (B, m) float64, B >= 1, every entry finite; a single row (m,) in the file gives (1, m).

    Raises:
      ValueError: naming ``what`` and the file, for a missing or unreadable file, an unknown suffix,
        no rows, the wrong number of columns, non-numeric or non-finite entries.
    """
    path = Path(path)
    accepted = (columns,) if isinstance(columns, int) else tuple(columns)
    where = f"{what} {path}"
    suffix = path.suffix.lower()
    if suffix not in BATCH_SUFFIXES:
        raise ValueError(f"{where}: unknown file kind {suffix or '(no suffix)'!r}; expected one of "
                         f"{', '.join(BATCH_SUFFIXES)}")
    if not path.is_file():
        raise ValueError(f"{where}: no such file")
    try:
        if suffix == ".csv":
            arr = _load_csv(path)
        elif suffix == ".npy":
            arr = np.load(path, allow_pickle=False)
        else:
            with np.load(path, allow_pickle=False) as z:
                names = list(z.files)
                if key is not None and key in names:
                    arr = z[key]
                elif len(names) == 1:
                    arr = z[names[0]]
                else:
                    raise ValueError(f"holds arrays {names}; expected one array"
                                     + (f" or one named {key!r}" if key else ""))
    except (ValueError, OSError, EOFError, zipfile.BadZipFile) as err:
        raise ValueError(f"{where}: cannot read it: {err}") from None
    arr = np.asarray(arr)
    if arr.dtype.kind not in "biuf":
        raise ValueError(f"{where}: expected numbers, got an array of dtype {arr.dtype}")
    if arr.ndim == 1 and arr.size in accepted:
        arr = arr[None, :]
    want = " or ".join(str(c) for c in accepted)
    if arr.ndim != 2:
        raise ValueError(f"{where}: expected a 2-D array of rows with {want} columns, got shape {arr.shape}")
    if arr.shape[0] == 0:
        raise ValueError(f"{where}: no rows")
    if arr.shape[1] not in accepted:
        raise ValueError(f"{where}: rows have {arr.shape[1]} columns, expected {want}")
    arr = arr.astype(np.float64)
    bad = ~np.isfinite(arr).all(axis=1)
    if bad.any():
        raise ValueError(f"{where}: {int(bad.sum())} of {arr.shape[0]} rows hold NaN or inf, first row "
                         f"{int(np.argmax(bad))}")
    return arr


def _column_names(name: str, shape: tuple[int, ...]) -> list[str]:
    if not shape:
        return [name]
    return [name + "_" + "_".join(str(i + 1) for i in idx) for idx in np.ndindex(*shape)]


def write_batch(out_dir: str | os.PathLike, stem: str, arrays: dict[str, Any], fmt: str = "npz") -> Path:
    """Writes arrays that share a leading batch axis to ``out_dir/<stem>.<fmt>`` atomically.

    Args:
      out_dir: folder (created). stem: file name without suffix.
      arrays: name -> (B, ...) array, the same B for all.
      fmt: "npz" (the arrays as they are) or "csv" (one row per batch element; a header with a
        column per entry, e.g. ``J_2_3`` for ``J[:, 1, 2]``; booleans as 0/1).

    Returns:
      the path written.
    """
    if fmt not in FORMATS:
        raise ValueError(f"format must be one of {FORMATS}, got {fmt!r}")
    arrays = {k: np.asarray(v) for k, v in arrays.items()}
    sizes = {v.shape[0] if v.ndim else None for v in arrays.values()}
    if len(sizes) != 1 or None in sizes:
        raise ValueError(f"arrays must share a leading batch axis, got shapes "
                         f"{ {k: v.shape for k, v in arrays.items()} }")
    path = Path(out_dir) / f"{stem}.{fmt}"
    if fmt == "npz":
        return atomic_write_bytes(path, npz_bytes(arrays))
    header = sum((_column_names(k, v.shape[1:]) for k, v in arrays.items()), [])
    table = np.concatenate([v.reshape(v.shape[0], -1).astype(np.float64) for v in arrays.values()], axis=1)
    buf = io.StringIO()
    np.savetxt(buf, table, delimiter=",", header=",".join(header), comments="", fmt="%.17g")
    return atomic_write_text(path, buf.getvalue())
