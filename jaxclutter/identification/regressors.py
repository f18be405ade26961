"""Stacked regressors reduced to their triangular factor, and a cache of them on disk (Eq. 2.51).

For ``tau_bar = Y_bar pi`` (Eq. 2.51, N samples x n joints rows) every least-squares objective of the
identification depends on the data only through the QR factor: with ``[Y_bar tau_bar] = Q [[R, z], [0, r]]``,

    ||tau_bar - Y_bar pi||^2 = ||z - R pi||^2 + r^2,

so :class:`LSData` keeps the (p, p) upper-triangular ``R``, ``z`` (p,) and ``||tau_bar||^2``
and the solvers never see the N n rows. ``p = 10 n + k n``: the regressor is that of the identified
model (:func:`jaxclutter.identification.model.model_regressor`: links plus ``k`` joint-side terms per
joint; ``k = 0`` is the rigid-body regressor of Eq. 2.42). The base regressor's Gram matrix is
``Y_b^T Y_b = R[:, base_idx]^T R[:, base_idx]`` (Eq. 2.60) and its singular values are those of
``R[:, base_idx]`` (trajectory conditioning, thesis 2.1.9).

The factor is built chunk by chunk (``R`` of the chunk stacked under the previous ``R``), so memory is
one chunk of the regressor. :func:`build_ls_data` caches it as ``<cache>/<key>.npz`` with ``key`` the
SHA-256 of the samples, of the robot and of the joint model (:func:`model_hash`); a change to any gives
a new key.
"""

from __future__ import annotations

import dataclasses
import hashlib
from pathlib import Path
import jax
import jax.numpy as jnp
import numpy as np

from jaxclutter.identification.model import JointModel, model_regressor
from jaxclutter.utils.report import Progress, silent
from jaxclutter.identification.recordings import Samples
from jaxclutter.utils.io import atomic_write_bytes, npz_bytes

# Bumped when the regressor's definition or the cache layout changes (invalidates every entry).
CACHE_VERSION = "ls-v2"
CHUNK = 4096

_batched_regressor = jax.vmap(model_regressor, in_axes=(None, None, 0, 0, 0))
_NO_JOINT_TERMS = JointModel()


@dataclasses.dataclass(frozen=True)
class LSData:
    """A stacked least-squares problem in triangular form (module docstring).

    Attributes:
      R: (p, p) upper triangular, p = 10 n + k n. z: (p,). tau_sq: ||tau_bar||^2 [N^2 m^2].
      n_rows: N n rows behind R. n_samples: N. key: cache key.
    """

    R: np.ndarray
    z: np.ndarray
    tau_sq: float
    n_rows: int
    n_samples: int
    key: str

    def chi2(self, pi_full) -> float:
        """``||tau_bar - Y_bar pi_full||^2`` (Eq. 2.59's chi^2) from the factor alone."""
        r = self.z - self.R @ np.asarray(pi_full, float)
        resid = max(self.tau_sq - float(self.z @ self.z), 0.0)
        return float(r @ r + resid)

    def base_singular_values(self, base_idx) -> np.ndarray:
        """Singular values (n_b,) of the stacked base regressor ``Y_b``."""
        return np.linalg.svd(self.R[:, base_idx], compute_uv=False)


def _robot_digest(robot) -> str:
    """SHA-256 of the robot: its own fingerprint where the model has one, else its DH arrays."""
    if hasattr(robot, "fingerprint"):
        return robot.fingerprint()
    h = hashlib.sha256()
    for arr in (robot.a, robot.alpha, robot.d, robot.offset):
        h.update(np.ascontiguousarray(np.asarray(arr, np.float64)).tobytes())
    return h.hexdigest()


def model_hash(robot, joint: JointModel = _NO_JOINT_TERMS, g0=None) -> str:
    """SHA-256 of what the regressor depends on: the robot, the joint model and gravity."""
    h = hashlib.sha256(CACHE_VERSION.encode())
    h.update(_robot_digest(robot).encode())
    h.update(repr((joint.terms, joint.width)).encode())
    h.update(np.ascontiguousarray(np.asarray((0.0, 0.0, -9.81) if g0 is None else g0, np.float64)).tobytes())
    return h.hexdigest()


def data_hash(s: Samples) -> str:
    """SHA-256 of the samples (q, qd, qdd, tau)."""
    h = hashlib.sha256()
    for arr in (s.q, s.qd, s.qdd, s.tau):
        h.update(np.ascontiguousarray(np.asarray(arr, np.float64)).tobytes())
    return h.hexdigest()


def regressor_chunks(robot, q, qd, qdd, chunk: int = CHUNK, joint: JointModel = _NO_JOINT_TERMS):
    """Yields ``(start, stop, Y)``: the stacked model regressor ((stop - start) n, p), float64, of
    consecutive chunks of samples (T, n). Every chunk is padded to ``chunk`` samples so the jitted
    regressor compiles once per chunk size (jitted here, at the edge)."""
    T, n = np.shape(q)
    p = (10 + joint.k) * n
    f = jax.jit(_batched_regressor, static_argnums=1)
    with jax.enable_x64(True):
        for start in range(0, T, chunk):
            stop = min(start + chunk, T)
            pad = chunk - (stop - start)
            arrs = [jnp.asarray(np.pad(np.asarray(x[start:stop], float), ((0, pad), (0, 0)))) for x in (q, qd, qdd)]
            yield start, stop, np.asarray(f(robot, joint, *arrs))[: stop - start].reshape(-1, p)


def stacked_regressor(robot, q, qd, qdd, chunk: int = CHUNK, joint: JointModel = _NO_JOINT_TERMS) -> np.ndarray:
    """(T n, p) stacked model regressor of samples (T, n) in float64 (Eq. 2.51)."""
    return np.concatenate([Y for _, _, Y in regressor_chunks(robot, q, qd, qdd, chunk, joint)])


def factor(robot, s: Samples, chunk: int = CHUNK, progress: Progress = silent, key: str = "",
           stage: str = "regressor", joint: JointModel = _NO_JOINT_TERMS) -> LSData:
    """The triangular form of ``tau_bar = Y_bar pi`` for samples ``s`` (module docstring).

    Args:
      robot: concrete float64 robot. s: samples (T, n). chunk: samples per regressor chunk.
      progress: called as ``progress(stage, samples done, T)``. key: the cache key to record.
      joint: the joint-side terms of the model (default none: the rigid-body regressor).
    """
    import scipy.linalg

    T, n = s.q.shape
    p = (10 + joint.k) * n
    Rz = np.zeros((0, p + 1))
    for start, stop, Y in regressor_chunks(robot, s.q, s.qd, s.qdd, chunk, joint):
        A = np.vstack([Rz, np.column_stack([Y, np.asarray(s.tau[start:stop], float).reshape(-1)])])
        Rz = scipy.linalg.qr(A, mode="r", check_finite=False)[0][: p + 1]
        progress(stage, stop, T)
    tau_sq = float(np.sum(np.asarray(s.tau, float) ** 2))
    return LSData(np.triu(Rz[:p, :p]), Rz[:p, p].copy(), tau_sq, T * n, T, key)


def build_ls_data(robot, s: Samples, cache_dir: str | Path | None = None, progress: Progress = silent,
                  stage: str = "regressor", joint: JointModel = _NO_JOINT_TERMS) -> tuple[LSData, bool]:
    """:func:`factor` through the on-disk cache.

    Args:
      robot: concrete float64 robot. s: samples. cache_dir: folder of ``<key>.npz`` (None: no cache).
      progress, stage: forwarded to :func:`factor` when the factor is built. joint: the joint model.

    Returns:
      (LSData, built): ``built`` is False when the entry came from the cache.
    """
    key = hashlib.sha256((model_hash(robot, joint) + data_hash(s)).encode()).hexdigest()[:32]
    path = None if cache_dir is None else Path(cache_dir) / f"{key}.npz"
    if path is not None and path.is_file():
        z = np.load(path)
        return LSData(z["R"], z["z"], float(z["tau_sq"]), int(z["n_rows"]), int(z["n_samples"]), key), False
    ls = factor(robot, s, progress=progress, key=key, stage=stage, joint=joint)
    if path is not None:
        atomic_write_bytes(path, npz_bytes({"R": ls.R, "z": ls.z, "tau_sq": ls.tau_sq, "n_rows": ls.n_rows,
                                            "n_samples": ls.n_samples}))
    return ls, True
