"""Robot models of the thesis, read from the hand-typed tables under ``data/robots``.

* :func:`planar3`: three-link planar arm of ch. 5.2 (1 m links, limits +-120 deg), uniform 1 kg rods
  as inertials (:func:`jaxclutter.dynamics.models.planar3_inertial_dh`).
* :func:`jaco2`: KINOVA Jaco2 7-DoF, DH of Table 2.1, joint limits of the manufacturer's URDF mapped
  into the DH joint angles (:func:`jaco2_urdf_to_dh`), the URDF inertials moved into the DH frames
  (:func:`jaxclutter.dynamics.models.jaco2_inertial_dh`).
"""

from __future__ import annotations

import functools
import json
from pathlib import Path
from typing import Any

import numpy as np

from jaxclutter.robot import Robot
from jaxclutter.utils.data import data_root


def data_dir() -> Path:
    """Folder of the project's data files (:func:`jaxclutter.utils.data.data_root`)."""
    return data_root()


@functools.lru_cache(maxsize=None)
def _load_table(name: str) -> dict[str, Any]:
    path = data_dir() / "robots" / f"{name}.json"
    try:
        return json.loads(path.read_text())
    except FileNotFoundError:
        raise FileNotFoundError(f"robot table {path} is missing") from None
    except json.JSONDecodeError as err:
        raise ValueError(f"robot table {path} is not valid JSON: {err}") from None


def planar3(dtype: Any = None) -> Robot:
    """Three-link planar arm (thesis ch. 5.2): 1 m links, limits +-120 deg, z-axes parallel.

    Args:
      dtype: array dtype (default float32, or float64 when x64 is enabled).
    """
    from jaxclutter.dynamics.models import planar3_inertial_dh  # function-level: models imports this module

    t = _load_table("planar3")
    dh = t["dh"]
    return Robot.from_dh(
        dh["a"], dh["alpha"], dh["d"], dh["offset"],
        np.deg2rad(t["limits_deg"]["lower"]), np.deg2rad(t["limits_deg"]["upper"]),
        inertial=planar3_inertial_dh(), name="planar3", dtype=dtype,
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


def jaco2(dtype: Any = None) -> Robot:
    """KINOVA Jaco2 7-DoF in the standard DH of thesis Table 2.1.

    Joint limits are those of the manufacturer's URDF mapped by :func:`jaco2_urdf_to_dh`: joints 2,
    4 and 6 are limited (joint 2: +-133 deg, joint 4: [30, 330] deg, joint 6: +-115 deg in DH angles),
    joints 1, 3, 5 and 7 are continuous (+-inf).

    Args:
      dtype: array dtype (default float32, or float64 when x64 is enabled).
    """
    t = _load_table("jaco2")
    dh = t["dh"]
    lower, upper = jaco2_limits_dh()
    from jaxclutter.dynamics.models import jaco2_inertial_dh  # function-level: models imports this module

    inertial = jaco2_inertial_dh()
    return Robot.from_dh(
        dh["a"], np.pi * np.asarray(dh["alpha_over_pi"]), dh["d"], dh["offset"], lower, upper,
        inertial=inertial, name="jaco2", dtype=dtype,
    )
