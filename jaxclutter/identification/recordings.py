"""Recordings of joint positions and torques: files, the Kinova joint convention, filtering (thesis 2.1.9).

Host-side NumPy/SciPy.

Files (SI units, the robot model's joint variables: the DH joint angles of Table 2.1 for the built-in
Jaco2 unless ``convention="kinova"``, the URDF's joint positions for a URDF arm):

* CSV with a header ``t,q1..qn,tau1..taun`` and optionally ``qd1..qdn,qdd1..qddn`` (then nothing is
  differentiated), one sample per row, in any column order. Joints may be named instead of numbered,
  ``q_<joint>``, ``tau_<joint>``, ``qd_<joint>``, ``qdd_<joint>`` with the model's joint names (a URDF's
  ``<joint name>``): the columns are matched to the model's joints by name;
* NPZ with arrays ``t (T,)``, ``q (T, n)``, ``tau (T, n)`` and optionally ``qd``, ``qdd``.

Time stamps must increase strictly (a row at or before its predecessor is an error naming it); they
need not be uniform: :func:`preprocess` handles real logs (below).

Velocity and acceleration from positions (:func:`preprocess`), the documented step:

1. *Repeated rows*: a row whose q and tau equal the previous row's (a logger that wrote the last state
   again under a new stamp) is dropped; it carries no new measurement and its stamp is not the time of
   the values.
2. *Segments*: a stamp interval above :data:`GAP_FACTOR` times the median interval (dropped samples
   too many to interpolate) splits the recording; each segment is processed alone and segments
   shorter than :data:`MIN_SEGMENT` samples are dropped.
3. *Uniform grid*: each segment is resampled by linear interpolation (q and tau) onto a grid of the
   median interval, so jittered stamps and short gaps (a few dropped samples) are absorbed; the stamps
   are taken as the true sample times.
4. *Filter*: q and tau through a zero-phase (``filtfilt``) Butterworth low-pass of order ``order``
   (2, the thesis's) at ``cutoff_hz`` on the grid.
5. *Differentiate*: ``qd`` and ``qdd`` as second-order central differences of the filtered q on the
   grid (``np.gradient``: exact for quadratics), then everything is interpolated back to the time
   stamps of the kept input rows.
6. *Trim*: ``trim`` grid samples at each segment end are left out (filter and difference edge effects).

The output :class:`Samples` has one sample per kept input row (``rows``: their indices), so results
can be written against the input's own time stamps.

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
# A stamp interval above this many median intervals splits the recording into segments.
GAP_FACTOR = 10.0
# Segments with fewer samples than this (after the repeated rows are dropped) are left out.
MIN_SEGMENT = 30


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
    """Identification samples after filtering and differentiation (all (T, n) except t and rows).

    Attributes:
      rows: (T,) index of each sample's row in the input recording (None: not from a recording).
      info: what the preprocessing did (counts of repeated rows, segments, trimmed rows; the grid).
    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    tau: np.ndarray
    source: str = "samples"
    rows: np.ndarray | None = None
    info: dict | None = None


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


_KINDS = ("qdd", "qd", "tau", "q")


def _column_key(h: str, n: int, joint_names) -> str | None:
    """The numbered name (``q3``) of a header cell ``q3`` or ``q_<joint>``, or None if it is neither."""
    if h == "t":
        return h
    for kind in _KINDS:
        if h.startswith(kind):
            rest = h[len(kind):]
            if rest.isdigit() and 1 <= int(rest) <= n:
                return h
            if rest.startswith("_") and joint_names and rest[1:] in joint_names:
                return f"{kind}{list(joint_names).index(rest[1:]) + 1}"
    return None


def _read_csv(path: Path, n: int, joint_names=None) -> dict[str, np.ndarray]:
    with path.open(newline="") as fh:
        reader = csv.reader(fh)
        try:
            header = [h.strip() for h in next(reader)]
        except StopIteration:
            raise ValueError(f"{path}: empty file (expected a header t,q1..q{n},tau1..tau{n})") from None
        keys = [_column_key(h, n, joint_names) for h in header]
        unknown = [h for h, k in zip(header, keys) if k is None]
        if unknown:
            joints = sorted({int(h.lstrip("qdtau")) for h in unknown
                             if h.lstrip("qdtau").isdigit() and int(h.lstrip("qdtau")) > n})
            hint = f" (the robot has {n} joints; columns for joint {joints} do not exist)" if joints else ""
            named = (f" or named q_<joint> etc. with the joints {list(joint_names)}" if joint_names else "")
            raise ValueError(f"{path}: row 1 (header): unknown column(s) {unknown}{hint}; expected "
                             f"t,q1..q{n},tau1..tau{n} and optionally qd1..qd{n},qdd1..qdd{n}{named}")
        twice = sorted({k for k in keys if keys.count(k) > 1})
        if twice:
            raise ValueError(f"{path}: row 1 (header): more than one column for {twice}")
        header_names, header = header, keys
        rates = any(h.startswith("qd") for h in header)
        need = _columns(n, rates)
        missing = [c for c in need if c not in header]
        if missing:
            raise ValueError(f"{path}: row 1 (header): missing column(s) {missing} for a {n}-joint robot "
                             f"(got {len(header)} columns: {header_names})")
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
                bad = [header_names[k] for k, v in enumerate(vals) if not np.isfinite(v)]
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


def load_recording(path, n: int, n_min: int, convention: str = "dh", robot_name: str = "jaco2",
                   joint_names=None) -> Recording:
    """Reads a CSV or NPZ recording (module docstring) and checks it.

    Args:
      path: file (.csv or .npz). n: joints of the robot model. n_min: fewest samples accepted (the
        number of base parameters). convention: "dh" (the model's) or "kinova" (Jaco2 manufacturer).
      robot_name: for the Kinova map. joint_names: (n,) the model's joint names, for CSV columns
        named ``q_<joint>`` (None: numbered columns only).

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
        d = _read_csv(path, n, joint_names)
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
    q, tau, qd, qdd = d["q"], d["tau"], d.get("qd"), d.get("qdd")
    if convention == "kinova":
        q, tau, qd, qdd = kinova_to_dh(q, tau, qd, qdd, robot_name)
    return Recording(t, q, tau, qd, qdd, source=str(path))


def save_recording(path, rec: Recording, convention: str = "dh", robot_name: str = "jaco2",
                   joint_names=None) -> Path:
    """Writes a recording as CSV or NPZ (by suffix), in the given convention (the inverse of loading);
    CSV columns are named ``q_<joint>`` etc. when ``joint_names`` (n,) are given, else numbered."""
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
        header = _columns(n, qd is not None)
        if joint_names is not None:
            names = list(joint_names)
            header = ["t"] + [f"{kind}_{names[int(h[len(kind):]) - 1]}" for h in header[1:]
                              for kind in [next(k for k in _KINDS if h.startswith(k) and h[len(k):].isdigit())]]
        np.savetxt(path, np.hstack(cols), delimiter=",", header=",".join(header), comments="", fmt="%.17g")
    return path


def repeated_rows(rec: Recording) -> np.ndarray:
    """(T,) bool: rows whose q and tau (and qd, qdd when given) equal the previous row's."""
    X = np.hstack([x for x in (rec.q, rec.tau, rec.qd, rec.qdd) if x is not None])
    out = np.zeros(X.shape[0], bool)
    out[1:] = np.all(X[1:] == X[:-1], axis=1)
    return out


def segments(t: np.ndarray, gap_factor: float = GAP_FACTOR) -> list[np.ndarray]:
    """Index arrays of the runs of ``t`` (T,) between intervals above ``gap_factor`` x the median."""
    dt = np.diff(t)
    if dt.size == 0:
        return [np.arange(t.shape[0])]
    cuts = np.nonzero(dt > gap_factor * np.median(dt))[0] + 1
    return np.split(np.arange(t.shape[0]), cuts)


def preprocess(rec: Recording, cutoff_hz: float | None = 5.0, order: int = 2, trim: int | None = None) -> Samples:
    """Velocities and accelerations from positions, with filtering (module docstring, steps 1-6).

    Args:
      rec: the recording (strictly increasing stamps, possibly jittered, with repeated rows and gaps).
      cutoff_hz: low-pass cut-off [Hz] of q and tau; None: no filtering (resampling and differences only).
      order: Butterworth order. trim: grid samples dropped at each segment end; default
        ``min(50, segment length // 20)``.

    Returns:
      :class:`Samples` at the kept input rows (``rows``); ``qd``, ``qdd`` from the filtered q unless
      the recording has them (then they are taken as given, at the kept rows). ``info``: counts of
      repeated rows, segments kept/dropped, trimmed rows, the grid interval.

    Raises:
      ValueError: nothing left (every segment too short), or a cut-off at or above the grid's Nyquist rate.
    """
    from scipy import signal

    T = rec.t.shape[0]
    rep = repeated_rows(rec)
    keep = np.nonzero(~rep)[0]
    t = rec.t[keep]
    h = float(np.median(np.diff(t))) if t.shape[0] > 1 else 1.0
    fs = 1.0 / h
    if cutoff_hz is not None and not 0 < cutoff_hz < fs / 2:
        raise ValueError(f"cutoff_hz must be in (0, fs/2 = {fs / 2:g}) Hz for a recording sampled every {h:.6g} s, "
                         f"got {cutoff_hz}")
    ba = None if cutoff_hz is None else signal.butter(order, cutoff_hz, btype="low", fs=fs)
    rates = rec.qd is not None
    parts, dropped, trimmed = [], 0, 0
    for seg in segments(t):
        if seg.size < MIN_SEGMENT:
            dropped += 1
            continue
        ts = t[seg]
        m = int(np.floor((ts[-1] - ts[0]) / h + 1e-9)) + 1
        grid = ts[0] + h * np.arange(m)
        rows = keep[seg]
        interp = lambda X, x=ts, g=grid: np.stack([np.interp(g, x, X[:, j]) for j in range(X.shape[1])], 1)  # noqa: E731
        qg, taug = interp(rec.q[rows]), interp(rec.tau[rows])
        if ba is not None and m > 3 * max(len(ba[0]), len(ba[1])):
            qg, taug = signal.filtfilt(*ba, qg, axis=0), signal.filtfilt(*ba, taug, axis=0)
        elif ba is not None:
            dropped += 1
            continue
        back = lambda X, g=grid, x=ts: np.stack([np.interp(x, g, X[:, j]) for j in range(X.shape[1])], 1)  # noqa: E731
        if rates:
            qd, qdd = rec.qd[rows], rec.qdd[rows]
        else:
            qdg = np.gradient(qg, h, axis=0)
            qd, qdd = back(qdg), back(np.gradient(qdg, h, axis=0))
        k = min(50, m // 20) if trim is None else trim
        inside = (ts >= grid[0] + k * h - 1e-12 * h) & (ts <= grid[-1] - k * h + 1e-12 * h)
        trimmed += int(np.sum(~inside))
        parts.append((ts[inside], back(qg)[inside], qd[inside], qdd[inside], back(taug)[inside], rows[inside]))
    if not parts:
        raise ValueError(f"{rec.source}: no segment of at least {MIN_SEGMENT} samples left to identify on "
                         f"({int(rep.sum())} repeated rows dropped, gaps above {GAP_FACTOR:g} x the median interval split it)")
    cat = lambda k: np.concatenate([p[k] for p in parts])  # noqa: E731
    info = {"input_rows": int(T), "repeated_rows": int(rep.sum()), "segments": len(parts), "segments_dropped": dropped,
            "trimmed_rows": trimmed, "kept_rows": int(sum(p[0].size for p in parts)), "grid_interval_s": h,
            "cutoff_hz": cutoff_hz, "order": order}
    return Samples(cat(0), cat(1), cat(2), cat(3), cat(4), source=rec.source, rows=cat(5), info=info)
