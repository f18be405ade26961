"""Robot models: the thesis's arms (DH tables, URDF <-> DH maps, limits, ratings, inertials) and any
arm from a file.

* :func:`from_urdf` and :func:`from_mjcf` (:mod:`jaxclutter.robot_io`): a serial chain read from a
  URDF or an MJCF file (a sub-chain of a tree picked by its base and tip links).

The thesis's arms are read from the hand-typed tables ``data/robots/<name>.json`` through
:func:`jaxclutter.utils.data.read_json` (host-side NumPy; the models are built once per call).

* :func:`planar3`: three-link planar arm of ch. 5.2 (1 m links, limits +-120 deg), uniform 1 kg rods
  as inertials (:func:`planar3_inertial_dh`). The table has no speed or torque ratings (the thesis
  gives none), so ``qd_max`` and ``tau_max`` are None.
* :func:`jaco2`: KINOVA Jaco2 7-DoF, DH of Table 2.1, joint limits of the manufacturer's URDF mapped
  into the DH joint angles (:func:`jaco2_limits_dh`), the URDF speed ("velocity" [rad/s]) and torque
  ("effort" [N m]) ratings as ``qd_max`` / ``tau_max`` (:func:`jaco2_ratings_dh`), and the URDF
  inertials moved into the DH frames (:func:`jaco2_inertial_dh`).

URDF -> DH for the Jaco2. The URDF joint angles map to the DH angles by
``q_DH = sign * q_URDF + offset`` (:func:`jaco2_urdf_to_dh`; sign [-1, 1, 1, 1, 1, 1, -1], offset
[0, pi, 0, 0, 0, pi, 0]); joint speeds and torques map by the sign alone, so the symmetric ratings
are the same numbers in both conventions. URDF link i and DH frame i are both fixed to link i, so at
matching angles ``T_DHi_URDFi = inv(T_0_DHi(q_DH)) @ T_0_URDFi(q_URDF)`` is the same for every
configuration, up to the few-millimetre mismatch between the two chains (the URDF splits the 0.0098 m
wrist offset over two joints): the rotation part is constant to rounding, the translation moves by at
most a few mm. :func:`jaco2_dh_from_urdf` evaluates it at the DH home pose ``q_DH = 0``
(:func:`jaco2_frame_mismatch` measures the variation). The URDF base frame is DH frame 0.
"""

from __future__ import annotations

import functools
from pathlib import Path
from typing import Any

import numpy as np

from jaxclutter.robot import Robot
from jaxclutter.robot_io import from_mjcf, from_urdf
from jaxclutter.utils.data import data_root, read_json
from jaxclutter.utils.se3 import homogeneous, rot_z, rpy_to_matrix


__all__ = ["from_urdf", "from_mjcf", "planar3", "jaco2", "planar3_inertial_dh", "jaco2_urdf_to_dh",
           "jaco2_limits_dh", "jaco2_ratings_dh", "jaco2_urdf_poses", "jaco2_relative_poses", "jaco2_dh_from_urdf",
           "jaco2_frame_mismatch", "jaco2_urdf_link_inertials", "jaco2_inertial_dh", "data_dir"]


def data_dir() -> Path:
    """Folder of the project's data files (:func:`jaxclutter.utils.data.data_root`)."""
    return data_root()


@functools.lru_cache(maxsize=None)
def _load_table(name: str) -> dict[str, Any]:
    """The parsed table ``data/robots/<name>.json`` (cached; FileNotFoundError / ValueError name the file)."""
    return read_json("robots", f"{name}.json")


# --- planar3 ----------------------------------------------------------------------------------------


def planar3(dtype: Any = None) -> Robot:
    """Three-link planar arm (thesis ch. 5.2): 1 m links, limits +-120 deg, z-axes parallel.

    Args:
      dtype: array dtype (default float32, or float64 when x64 is enabled).
    """
    t = _load_table("planar3")
    dh = t["dh"]
    return Robot.from_dh(
        dh["a"], dh["alpha"], dh["d"], dh["offset"],
        np.deg2rad(t["limits_deg"]["lower"]), np.deg2rad(t["limits_deg"]["upper"]),
        inertial=planar3_inertial_dh(), name="planar3", dtype=dtype,
    )


def planar3_inertial_dh() -> np.ndarray:
    """(3, 10) uniform solid rods (``data/robots/planar3.json``) about the DH frames.

    DH frame i sits at the distal end of rod i with x along the rod, so the COM is at
    ``(-length/2, 0, 0)``; inertia at the COM ``diag(m r^2 / 2, m (3 r^2 + l^2) / 12, same)``.
    """
    from jaxclutter.dynamics.inertia import inertial_from_com  # on use: ``import jaxclutter`` leaves the dynamics subpackage unloaded

    rods = _load_table("planar3")["rods"]
    rows = []
    for m, l, r in zip(rods["mass"], rods["length"], rods["radius"]):
        perp = m * (3 * r * r + l * l) / 12.0
        rows.append(inertial_from_com(m, [-0.5 * l, 0.0, 0.0], np.diag([0.5 * m * r * r, perp, perp])))
    return np.stack(rows)


# --- jaco2: joint maps, limits and ratings ----------------------------------------------------------


def jaco2(dtype: Any = None) -> Robot:
    """KINOVA Jaco2 7-DoF in the standard DH of thesis Table 2.1.

    Joint limits are those of the manufacturer's URDF mapped by :func:`jaco2_urdf_to_dh`: joints 2,
    4 and 6 are limited (joint 2: +-133 deg, joint 4: [30, 330] deg, joint 6: +-115 deg in DH angles),
    joints 1, 3, 5 and 7 are continuous (+-inf). ``qd_max`` [rad/s] and ``tau_max`` [N m] are the
    URDF's velocity and effort ratings (:func:`jaco2_ratings_dh`).

    Args:
      dtype: array dtype (default float32, or float64 when x64 is enabled).
    """
    dh = _load_table("jaco2")["dh"]
    lower, upper = jaco2_limits_dh()
    qd_max, tau_max = jaco2_ratings_dh()
    return Robot.from_dh(
        dh["a"], np.pi * np.asarray(dh["alpha_over_pi"]), dh["d"], dh["offset"], lower, upper,
        inertial=jaco2_inertial_dh(), name="jaco2", dtype=dtype, qd_max=qd_max, tau_max=tau_max,
    )


def jaco2_urdf_to_dh() -> tuple[np.ndarray, np.ndarray]:
    """Joint mapping ``q_DH = sign * q_URDF + offset`` between the URDF and Table 2.1.

    Returns:
      (sign (7,), offset (7,) [rad]).
    """
    m = _load_table("jaco2")["urdf_to_dh"]
    return np.asarray(m["sign"], float), np.pi * np.asarray(m["offset_over_pi"], float)


def _map_limits(lo_u: float | None, hi_u: float | None, s: float, o: float) -> tuple[float, float]:
    """Maps one URDF limit interval into DH angles and shifts it by 2 pi k so its centre is in (-pi, pi]."""
    if lo_u is None or hi_u is None:
        return -np.inf, np.inf
    a, b = s * lo_u + o, s * hi_u + o
    lo, hi = min(a, b), max(a, b)
    mid = 0.5 * (lo + hi)
    k = np.round(mid / (2 * np.pi))
    shift = -2 * np.pi * k
    if mid + shift <= -np.pi:
        shift += 2 * np.pi
    return lo + shift, hi + shift


def jaco2_limits_dh() -> tuple[np.ndarray, np.ndarray]:
    """Joint limits of the Jaco2 in DH angles (continuous joints unlimited), each (7,) [rad]."""
    t = _load_table("jaco2")["urdf_joints"]
    s, o = jaco2_urdf_to_dh()
    lims = [_map_limits(lo, hi, si, oi) for lo, hi, si, oi in zip(t["lower"], t["upper"], s, o)]
    return np.array([x[0] for x in lims]), np.array([x[1] for x in lims])


def jaco2_ratings_dh() -> tuple[np.ndarray, np.ndarray]:
    """Speed and torque ratings of the Jaco2 joints, ``|qd_i| <= qd_max_i``, ``|tau_i| <= tau_max_i``.

    The URDF's ``velocity`` and ``effort`` (``data/robots/jaco2.json``, ``urdf_joints``); the DH map
    only flips signs, so the symmetric bounds are the same numbers for the DH joints.

    Returns:
      (qd_max (7,) [rad/s], tau_max (7,) [N m]).
    """
    t = _load_table("jaco2")["urdf_joints"]
    return np.asarray(t["velocity"], float), np.asarray(t["effort"], float)


# --- jaco2: URDF frames and inertials ---------------------------------------------------------------


def jaco2_urdf_poses(q_urdf) -> np.ndarray:
    """Poses of the URDF links 0 (base) .. 7 in the base frame at URDF joint angles ``q_urdf`` (7,).

    Returns:
      T_0_URDFi: (8, 4, 4).
    """
    t = _load_table("jaco2")["urdf_inertials"]
    T = np.eye(4)
    out = [T]
    for xyz, rpy, qi in zip(t["joint_origin_xyz"], t["joint_origin_rpy_over_pi"], np.asarray(q_urdf, float)):
        T = T @ homogeneous(rpy_to_matrix(np.pi * np.asarray(rpy, float)), xyz) @ homogeneous(rot_z(qi), np.zeros(3))
        out.append(T)
    return np.stack(out)


def _jaco2_dh_arrays():
    dh = _load_table("jaco2")["dh"]
    return (np.asarray(dh["a"], float), np.pi * np.asarray(dh["alpha_over_pi"], float),
            np.asarray(dh["d"], float), np.asarray(dh["offset"], float))


def jaco2_relative_poses(q_urdf) -> np.ndarray:
    """``T_DHi_URDFi`` (7, 4, 4): pose of URDF link i in DH frame i at matching angles."""
    from jaxclutter.kinematics.numpy_fk import dh_frames  # the one NumPy DH chain (imported when used)

    s, o = jaco2_urdf_to_dh()
    q_dh = s * np.asarray(q_urdf, float) + o
    T_dh = dh_frames(dict(zip(("a", "alpha", "d", "offset"), _jaco2_dh_arrays())), q_dh)
    T_u = jaco2_urdf_poses(q_urdf)
    return np.stack([np.linalg.inv(T_dh[i]) @ T_u[i] for i in range(1, 8)])


def jaco2_dh_from_urdf() -> np.ndarray:
    """(7, 4, 4) constant ``T_DHi_URDFi`` evaluated at the DH home pose ``q_DH = 0``."""
    s, o = jaco2_urdf_to_dh()
    q_urdf = (np.zeros(7) - o) / s
    return jaco2_relative_poses(q_urdf)


def jaco2_frame_mismatch(q_urdf_batch) -> tuple[float, float]:
    """How far ``T_DHi_URDFi`` moves over configurations (it is constant for identical chains).

    Args:
      q_urdf_batch: (B, 7) URDF joint angles.

    Returns:
      (max rotation-matrix entry difference, max translation difference [m]) against the home pose.
    """
    ref = jaco2_dh_from_urdf()
    dR, dp = 0.0, 0.0
    for q in np.asarray(q_urdf_batch, float):
        T = jaco2_relative_poses(q)
        dR = max(dR, float(np.max(np.abs(T[:, :3, :3] - ref[:, :3, :3]))))
        dp = max(dp, float(np.max(np.linalg.norm(T[:, :3, 3] - ref[:, :3, 3], axis=-1))))
    return dR, dp


def jaco2_urdf_link_inertials() -> list[tuple[float, np.ndarray, np.ndarray]]:
    """Per link (mass [kg], COM (3,) [m], inertia at the COM (3, 3) [kg m^2]) in the URDF link frames."""
    t = _load_table("jaco2")["urdf_inertials"]
    return [(float(m), np.asarray(c, float), np.diag(np.asarray(I, float)))
            for m, c, I in zip(t["mass"], t["com"], t["inertia_diag_at_com"])]


def jaco2_inertial_dh() -> np.ndarray:
    """(7, 10) URDF inertials of the Jaco2 about the DH frames (thesis order, see module docstring)."""
    from jaxclutter.dynamics.inertia import inertial_from_com  # on use: ``import jaxclutter`` leaves the dynamics subpackage unloaded

    T = jaco2_dh_from_urdf()
    rows = []
    for (m, c, I_c), Ti in zip(jaco2_urdf_link_inertials(), T):
        R, p = Ti[:3, :3], Ti[:3, 3]
        rows.append(inertial_from_com(m, R @ c + p, R @ I_c @ R.T))
    return np.stack(rows)
