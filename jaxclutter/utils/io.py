"""Atomic file writes (host-side; never traced).

Metrics JSON goes through :func:`jaxclutter.utils.report.write_metrics`, which adds the machine description.
"""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path
from typing import Any

import numpy as np


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> Path:
    """Writes ``data`` to ``path`` atomically (temp file in the same folder, fsync, rename)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path


def npz_bytes(arrays: dict[str, Any], level: int | None = None) -> bytes:
    """The bytes of an ``.npz`` file (readable by ``np.load``) holding ``arrays``.

    Args:
      arrays: name -> array (no object arrays: written without pickle).
      level: None stores the arrays uncompressed (``np.savez``); 1-9 deflates them at that zlib
        level (``np.savez_compressed`` uses 6; 1 is about 3x faster and a little larger).
    """
    import io
    import zipfile

    buf = io.BytesIO()
    mode = zipfile.ZIP_STORED if level is None else zipfile.ZIP_DEFLATED
    with zipfile.ZipFile(buf, "w", compression=mode, compresslevel=level) as zf:
        for key, val in arrays.items():
            with zf.open(f"{key}.npy", "w", force_zip64=True) as f:
                np.lib.format.write_array(f, np.asanyarray(val), allow_pickle=False)
    return buf.getvalue()


def atomic_write_text(path: str | os.PathLike, text: str) -> Path:
    """Atomic text write (UTF-8)."""
    return atomic_write_bytes(path, text.encode("utf-8"))


def _to_jsonable(x: Any) -> Any:
    if isinstance(x, dict):
        return {str(k): _to_jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_to_jsonable(v) for v in x]
    if isinstance(x, (np.generic,)):
        return x.item()
    if hasattr(x, "shape") and hasattr(x, "tolist"):
        return np.asarray(x).tolist()
    if isinstance(x, float) and not np.isfinite(x):
        return str(x)
    return x


def atomic_write_json(path: str | os.PathLike, obj: Any) -> Path:
    """Atomic JSON write; NumPy/JAX arrays and scalars are converted to lists and numbers."""
    return atomic_write_text(path, json.dumps(_to_jsonable(obj), indent=2, sort_keys=True) + "\n")



def run_metadata() -> dict[str, Any]:
    """Alias of :func:`jaxclutter.utils.bench.machine` for callers not yet on
    :func:`jaxclutter.utils.report.write_metrics` (which records it under ``"machine"``); to be removed."""
    from jaxclutter.utils.bench import machine  # bench imports nothing of jaxclutter.utils: no circle

    return machine()
