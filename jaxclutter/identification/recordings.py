"""Recordings of joint positions and torques: files, the Kinova joint convention, filtering (thesis 2.1.9).

Host-side NumPy/SciPy.

Files (SI units, the robot model's DH joint angles of Table 2.1 unless ``convention="kinova"``):

* CSV with a header ``t,q1..qn,tau1..taun`` and optionally ``qd1..qdn,qdd1..qddn`` (then nothing is
  differentiated), one sample per row;
* NPZ with arrays ``t (T,)``, ``q (T, n)``, ``tau (T, n)`` and optionally ``qd``, ``qdd``.

Kinova convention (Jaco2 only): the manufacturer's joint angles and torques, as its ROS driver
publishes them on ``joint_states`` (the URDF joint angles [rad] and joint torques [N m]). The map to
the DH model is the URDF->DH joint map of :func:`jaxclutter.robots.jaco2_urdf_to_dh`,
``q_DH = s q_K + o`` with ``s`` in {-1, +1} per joint, so ``qd_DH = s qd_K``, ``qdd_DH = s qdd_K`` and,
because the power ``tau qd`` does not depend on the convention, ``tau_DH = s tau_K``
(:func:`kinova_to_dh`, inverse :func:`dh_to_kinova`).

Bad data raises one ``ValueError`` naming the file and the row (CSV: the line number, header = 1;
NPZ: the sample index) or ``FileNotFoundError``.
"""

from __future__ import annotations

import csv
import dataclasses
from pathlib import Path

import numpy as np

CONVENTIONS = ("dh", "kinova")
# Relative spread of the sampling interval accepted by the zero-phase filter (uniform sampling).
DT_RTOL = 0.05


@dataclasses.dataclass(frozen=True)
class Recording:
    """Samples of one run of the arm (DH convention, SI units).

    Attributes:
      t: (T,) time [s], strictly increasing. q: (T, n) [rad]. tau: (T, n) [N m].
      qd, qdd: (T, n) [rad/s, rad/s^2] or None (then differentiated from filtered q).
      source: file name or a label, for messages.
    """

    t: np.ndarray
    q: np.ndarray
    tau: np.ndarray
    qd: np.ndarray | None = None
    qdd: np.ndarray | None = None
    source: str = "recording"


@dataclasses.dataclass(frozen=True)
class Samples:
    """Identification samples after filtering and differentiation (all (T, n) except t)."""

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    tau: np.ndarray
    source: str = "samples"


def kinova_to_dh(q, tau, qd=None, qdd=None, robot_name: str = "jaco2"):
    """Manufacturer (URDF / ROS) joint angles and torques -> DH model convention (module docstring).

    Returns:
      (q, tau, qd, qdd) in DH convention (qd, qdd None where given None).
    """
    from jaxclutter.robots import jaco2_urdf_to_dh

    if robot_name != "jaco2":
        raise ValueError(f"convention 'kinova' is defined for robot 'jaco2' only, got '{robot_name}'")
    s, o = jaco2_urdf_to_dh()
    f = lambda x: None if x is None else s * np.asarray(x, float)  # noqa: E731
    return s * np.asarray(q, float) + o, f(tau), f(qd), f(qdd)


def dh_to_kinova(q, tau, qd=None, qdd=None, robot_name: str = "jaco2"):
    """Inverse of :func:`kinova_to_dh` (``q_K = s (q_DH - o)``, ``tau_K = s tau_DH``)."""
    from jaxclutter.robots import jaco2_urdf_to_dh

    if robot_name != "jaco2":
        raise ValueError(f"convention 'kinova' is defined for robot 'jaco2' only, got '{robot_name}'")
    s, o = jaco2_urdf_to_dh()
    f = lambda x: None if x is None else s * np.asarray(x, float)  # noqa: E731
    return s * (np.asarray(q, float) - o), f(tau), f(qd), f(qdd)


def _columns(n: int, with_rates: bool) -> list[str]:
    cols = ["t"] + [f"q{j}" for j in range(1, n + 1)] + [f"tau{j}" for j in range(1, n + 1)]
    if with_rates:
        cols += [f"qd{j}" for j in range(1, n + 1)] + [f"qdd{j}" for j in range(1, n + 1)]
    return cols


def _read_csv(path: Path, n: int) -> dict[str, np.ndarray]:
    with path.open(newline="") as fh:
        reader = csv.reader(fh)
        try:
            header = [h.strip() for h in next(reader)]
        except StopIteration:
            raise ValueError(f"{path}: empty file (expected a header t,q1..q{n},tau1..tau{n})") from None
        known = set(_columns(n, True))
        unknown = [h for h in header if h not in known]
        if unknown:
            joints = sorted({int(h.lstrip("qdtau")) for h in unknown
                             if h.lstrip("qdtau").isdigit() and int(h.lstrip("qdtau")) > n})
            hint = f" (the robot has {n} joints; columns for joint {joints} do not exist)" if joints else ""
            raise ValueError(f"{path}: row 1 (header): unknown column(s) {unknown}{hint}; expected "
                             f"t,q1..q{n},tau1..tau{n} and optionally qd1..qd{n},qdd1..qdd{n}")
        rates = any(h.startswith("qd") for h in header)
        need = _columns(n, rates)
        missing = [c for c in need if c not in header]
        if missing:
            raise ValueError(f"{path}: row 1 (header): missing column(s) {missing} for a {n}-joint robot "
                             f"(got {len(header)} columns: {header})")
        rows = []
        for line, row in enumerate(reader, start=2):
            if not row or all(not x.strip() for x in row):
                continue
            if len(row) != len(header):
                raise ValueError(f"{path}: row {line}: {len(row)} values but the header has {len(header)} columns")
            try:
                vals = [float(x) for x in row]
            except ValueError:
                raise ValueError(f"{path}: row {line}: not a number in {row}") from None
            if not np.all(np.isfinite(vals)):
                bad = [header[k] for k, v in enumerate(vals) if not np.isfinite(v)]
                raise ValueError(f"{path}: row {line}: NaN or inf in column(s) {bad}")
            rows.append(vals)
    data = np.asarray(rows, float).reshape(-1, len(header))
    col = {h: data[:, k] for k, h in enumerate(header)}
    out = {"t": col["t"], "q": np.stack([col[f"q{j}"] for j in range(1, n + 1)], 1),
           "tau": np.stack([col[f"tau{j}"] for j in range(1, n + 1)], 1)}
    if rates:
        out["qd"] = np.stack([col[f"qd{j}"] for j in range(1, n + 1)], 1)
        out["qdd"] = np.stack([col[f"qdd{j}"] for j in range(1, n + 1)], 1)
    out["_row0"] = 2  # first data row's line number
    return out


def _read_npz(path: Path, n: int) -> dict[str, np.ndarray]:
    try:
        z = np.load(path, allow_pickle=False)
    except Exception as err:  # noqa: BLE001 - any unreadable archive is the same user error
        raise ValueError(f"{path}: not a readable NPZ file ({err})") from None
    known = {"t", "q", "tau", "qd", "qdd"}
    unknown = sorted(set(z.files) - known)
    if unknown:
        raise ValueError(f"{path}: unknown array(s) {unknown}; expected t, q, tau and optionally qd, qdd")
    missing = [k for k in ("t", "q", "tau") if k not in z.files]
    if missing:
        raise ValueError(f"{path}: missing array(s) {missing}")
    if ("qd" in z.files) != ("qdd" in z.files):
        raise ValueError(f"{path}: give both qd and qdd or neither")
    out = {k: np.asarray(z[k], float) for k in z.files}
    T = out["t"].shape[0] if out["t"].ndim == 1 else -1
    if out["t"].ndim != 1:
        raise ValueError(f"{path}: t must have shape (T,), got {out['t'].shape}")
    for k in ("q", "tau", "qd", "qdd"):
        if k not in out:
            continue
        a = out[k]
        if a.ndim != 2 or a.shape[1] != n:
            raise ValueError(f"{path}: {k} must have shape (T, {n}) for a {n}-joint robot, got {a.shape}")
        if a.shape[0] != T:
            raise ValueError(f"{path}: unequal lengths: t has {T} samples but {k} has {a.shape[0]} "
                             f"(row {min(T, a.shape[0])} is the first without a partner)")
    for k, a in out.items():
        bad = ~np.isfinite(a.reshape(T, -1)).all(axis=1)
        if bad.any():
            raise ValueError(f"{path}: NaN or inf in {k} at row {int(np.argmax(bad))} (0-based sample index)")
    out["_row0"] = 0
    return out


def load_recording(path, n: int, n_min: int, convention: str = "dh", robot_name: str = "jaco2") -> Recording:
    """Reads a CSV or NPZ recording (module docstring) and checks it.

    Args:
      path: file (.csv or .npz). n: joints of the robot model. n_min: fewest samples accepted (the
        number of base parameters). convention: "dh" (the model's) or "kinova" (Jaco2 manufacturer).
      robot_name: for the Kinova map.

    Returns:
      :class:`Recording` in DH convention.

    Raises:
      FileNotFoundError: missing file. ValueError: naming the file and row, for NaN rows, unequal
        lengths, non-increasing time, too few samples, a wrong joint count or unknown columns.
    """
    path = Path(path)
    if convention not in CONVENTIONS:
        raise ValueError(f"convention must be one of {CONVENTIONS}, got {convention!r}")
    if not path.is_file():
        raise FileNotFoundError(f"recording {path} does not exist")
    suffix = path.suffix.lower()
    if suffix == ".csv":
        d = _read_csv(path, n)
    elif suffix == ".npz":
        d = _read_npz(path, n)
    else:
        raise ValueError(f"{path}: unknown recording format {suffix!r} (expected .csv or .npz)")
    row0 = d.pop("_row0")
    t = d["t"]
    if t.shape[0] < n_min:
        raise ValueError(f"{path}: {t.shape[0]} samples, fewer than the {n_min} base parameters to identify")
    dt = np.diff(t)
    if np.any(dt <= 0):
        k = int(np.argmax(dt <= 0)) + 1
        raise ValueError(f"{path}: row {k + row0}: time does not increase (t = {t[k]:.6g} after {t[k - 1]:.6g})")
    med = np.median(dt)
    off = np.abs(dt - med) > DT_RTOL * med
    if np.any(off):
        k = int(np.argmax(off)) + 1
        raise ValueError(f"{path}: row {k + row0}: sampling interval {dt[k - 1]:.6g} s differs from the median "
                         f"{med:.6g} s by more than {DT_RTOL:.0%} (the zero-phase filter needs uniform sampling)")
    q, tau, qd, qdd = d["q"], d["tau"], d.get("qd"), d.get("qdd")
    if convention == "kinova":
        q, tau, qd, qdd = kinova_to_dh(q, tau, qd, qdd, robot_name)
    return Recording(t, q, tau, qd, qdd, source=str(path))


def save_recording(path, rec: Recording, convention: str = "dh", robot_name: str = "jaco2") -> Path:
    """Writes a recording as CSV or NPZ (by suffix), in the given convention (the inverse of loading)."""
    path = Path(path)
    q, tau, qd, qdd = rec.q, rec.tau, rec.qd, rec.qdd
    if convention == "kinova":
        q, tau, qd, qdd = dh_to_kinova(q, tau, qd, qdd, robot_name)
    n = q.shape[1]
    path.parent.mkdir(parents=True, exist_ok=True)
    if path.suffix.lower() == ".npz":
        arrays = {"t": rec.t, "q": q, "tau": tau}
        if qd is not None:
            arrays.update(qd=qd, qdd=qdd)
        np.savez(path, **arrays)
    else:
        cols = [rec.t[:, None], q, tau] + ([qd, qdd] if qd is not None else [])
        np.savetxt(path, np.hstack(cols), delimiter=",", header=",".join(_columns(n, qd is not None)),
                   comments="", fmt="%.17g")
    return path


def butter_filtfilt(x: np.ndarray, fs: float, cutoff_hz: float, order: int = 2) -> np.ndarray:
    """Zero-phase Butterworth low-pass along axis 0 (``scipy.signal.filtfilt``)."""
    from scipy import signal

    if not 0 < cutoff_hz < fs / 2:
        raise ValueError(f"cutoff_hz must be in (0, fs/2 = {fs / 2:g}) Hz, got {cutoff_hz}")
    b, a = signal.butter(order, cutoff_hz, btype="low", fs=fs)
    return signal.filtfilt(b, a, x, axis=0)


def preprocess(rec: Recording, cutoff_hz: float | None = 5.0, order: int = 2, trim: int | None = None) -> Samples:
    """Filters q and tau (2nd-order zero-phase Butterworth, thesis 2.1.9) and differentiates q.

    Args:
      rec: the recording. cutoff_hz: low-pass cut-off [Hz]; None: no filtering.
      order: Butterworth order. trim: samples dropped at each end (edge effects of the filter and the
        differences); default ``min(50, T // 20)``.

    Returns:
      :class:`Samples`: qd, qdd from central differences of the filtered q (``np.gradient``) unless
      the recording has them.
    """
    T = rec.t.shape[0]
    fs = 1.0 / float(np.median(np.diff(rec.t)))
    filt = (lambda x: x) if cutoff_hz is None else (lambda x: butter_filtfilt(x, fs, cutoff_hz, order))  # noqa: E731
    q, tau = filt(rec.q), filt(rec.tau)
    if rec.qd is None:
        qd = np.gradient(q, rec.t, axis=0)
        qdd = np.gradient(qd, rec.t, axis=0)
    else:
        qd, qdd = rec.qd, rec.qdd
    k = min(50, T // 20) if trim is None else trim
    sl = slice(k, T - k)
    return Samples(rec.t[sl], q[sl], qd[sl], qdd[sl], tau[sl], source=rec.source)
