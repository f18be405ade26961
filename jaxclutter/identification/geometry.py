"""Link regions of CLS-3 and the simulated "true" Jaco2, moved from the URDF link frames into DH frames.

Host-side NumPy. An ellipsoid ``{x : (x - x_c)^T Q_s (x - x_c) <= 1}`` (Eq. 2.50) is held as its
centre ``x_c`` (3,) and shape ``Q_s = R diag(1 / s^2) R^T`` (3, 3) with semi-axes ``s`` along the
columns of ``R``. Its homogeneous form of Eq. (2.57) is

    Q = [[-Q_s, Q_s x_c], [x_c^T Q_s, 1 - x_c^T Q_s x_c]]   so that  [x; 1]^T Q [x; 1] >= 0 inside.

Frames: ``data/identification/jaco2.json`` types the mesh ellipsoids in the URDF link frames; for
``p_DH = T p_URDF`` (``T = T_DHi_URDFi``) the centre becomes ``R_T x_c + p_T`` and the shape
``R_T Q_s R_T^T`` (:func:`move_ellipsoid`).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from jaxclutter.dynamics import inertial_from_com, transform_inertial
from jaxclutter.utils.data import read_json


@dataclasses.dataclass(frozen=True)
class Ellipsoid:
    """``{x : (x - centre)^T Q_s (x - centre) <= 1}`` in one link frame.

    Attributes:
      centre: (3,) [m]. Q_s: (3, 3) positive definite [1/m^2].
    """

    centre: np.ndarray
    Q_s: np.ndarray

    @staticmethod
    def from_axes(semi_axes, centre, R=None) -> "Ellipsoid":
        """From semi-axes (3,) [m] along the columns of ``R`` (3, 3; default identity) and a centre (3,)."""
        s = np.asarray(semi_axes, float)
        if s.shape != (3,) or not np.all(s > 0):
            raise ValueError(f"semi_axes must be 3 positive lengths, got {s}")
        R = np.eye(3) if R is None else np.asarray(R, float)
        return Ellipsoid(np.asarray(centre, float), R @ np.diag(1.0 / s**2) @ R.T)

    def homogeneous(self) -> np.ndarray:
        """(4, 4) ``Q`` of Eq. (2.57): ``[x; 1]^T Q [x; 1] = 1 - (x - c)^T Q_s (x - c)``."""
        c, S = self.centre, self.Q_s
        Q = np.zeros((4, 4))
        Q[:3, :3] = -S
        Q[:3, 3] = Q[3, :3] = S @ c
        Q[3, 3] = 1.0 - c @ S @ c
        return Q

    def level(self, x) -> np.ndarray:
        """``(x - c)^T Q_s (x - c)`` for points (..., 3): <= 1 inside."""
        d = np.asarray(x, float) - self.centre
        return np.einsum("...i,ij,...j->...", d, self.Q_s, d)

    def scaled(self, factor: float) -> "Ellipsoid":
        """The same centre and axes directions, every semi-axis times ``factor``."""
        return Ellipsoid(self.centre, self.Q_s / factor**2)

    def bounding_box(self) -> tuple[np.ndarray, np.ndarray]:
        """(lower (3,), upper (3,)) of the axis-aligned box around the ellipsoid [m]."""
        half = np.sqrt(np.diag(np.linalg.inv(self.Q_s)))
        return self.centre - half, self.centre + half


def move_ellipsoid(e: Ellipsoid, T_new_old: np.ndarray) -> Ellipsoid:
    """The ellipsoid in frame "new" for ``p_new = T_new_old @ p_old`` (4, 4)."""
    R, p = T_new_old[:3, :3], T_new_old[:3, 3]
    return Ellipsoid(R @ e.centre + p, R @ e.Q_s @ R.T)


def jaco2_dh_from_urdf_frames() -> np.ndarray:
    """(7, 4, 4) ``T_DHi_URDFi``, the pose of URDF link frame i in DH frame i.
    (:func:`jaxclutter.robots.jaco2_dh_from_urdf`).
    """
    from jaxclutter.robots import jaco2_dh_from_urdf

    return jaco2_dh_from_urdf()


def _table() -> dict:
    return read_json("identification", "jaco2.json")


def jaco2_link_ellipsoids_urdf() -> list[Ellipsoid]:
    """The 7 mesh-bounding ellipsoids S_i in the URDF link frames (axis-aligned there)."""
    t = _table()["link_ellipsoids"]
    return [Ellipsoid.from_axes(s, c) for s, c in zip(t["semi_axes_xyz"], t["centre"])]


def jaco2_link_ellipsoids_dh() -> list[Ellipsoid]:
    """The mesh ellipsoids S_i moved into DH frame i (:func:`move_ellipsoid`)."""
    T = jaco2_dh_from_urdf_frames()
    return [move_ellipsoid(e, Ti) for e, Ti in zip(jaco2_link_ellipsoids_urdf(), T)]


def jaco2_com_ellipsoids_dh() -> list[Ellipsoid]:
    """CLS-3's centre-of-mass regions E_i (Eq. 2.50): S_i scaled by ``com_ellipsoid_scale``, DH frames."""
    f = float(_table()["com_ellipsoid_scale"]["value"])
    return [e.scaled(f) for e in jaco2_link_ellipsoids_dh()]


def _rot_xy(ax_deg: float, ay_deg: float) -> np.ndarray:
    a, b = np.deg2rad(ax_deg), np.deg2rad(ay_deg)
    Rx = np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])
    Ry = np.array([[np.cos(b), 0, np.sin(b)], [0, 1, 0], [-np.sin(b), 0, np.cos(b)]])
    return Ry @ Rx


def solid_ellipsoid_inertia(m: float, semi_axes) -> np.ndarray:
    """(3, 3) inertia at the centre of a uniform solid ellipsoid, principal axes [kg m^2]."""
    a, b, c = np.asarray(semi_axes, float)
    return m / 5.0 * np.diag([b * b + c * c, a * a + c * c, a * a + b * b])


def jaco2_true_inertial_urdf() -> np.ndarray:
    """(7, 10) inertial parameters of the simulated "true" Jaco2 about the URDF link frames.

    See ``simulated_truth`` in ``data/identification/jaco2.json``: masses scaled to the 6.18 kg spec
    sheet, each link a tilted uniform solid ellipsoid inside its mesh ellipsoid plus a point mass, so
    the body is physically consistent and inside S_i by construction, with non-zero products of
    inertia and lateral COM offsets that the URDF prior does not have.
    """
    t = _table()
    st = t["simulated_truth"]
    mesh = t["link_ellipsoids"]
    urdf_mass = np.asarray(read_json("robots", "jaco2.json")["urdf_inertials"]["mass"], float)
    mass = urdf_mass.copy()
    mass[:6] *= st["link_mass_scale_1_6"]
    mass[6] = t["spec_sheet"]["total_mass"] - mass[:6].sum()
    rows = []
    for i in range(7):
        m_body = st["body_fraction"] * mass[i]
        m_pt = mass[i] - m_body
        centre = np.asarray(mesh["centre"][i], float)
        c_body = centre + np.asarray(st["com_shift"][i], float)
        c_pt = centre + np.asarray(st["motor_offset"][i], float)
        R = _rot_xy(*st["tilt_deg"][i])
        I_body = R @ solid_ellipsoid_inertia(m_body, st["body_axis_scale"] * np.asarray(mesh["semi_axes_xyz"][i]))
        I_body = I_body @ R.T
        pi = inertial_from_com(m_body, c_body, I_body) + inertial_from_com(m_pt, c_pt, np.zeros((3, 3)))
        rows.append(pi)
    return np.stack(rows)


def jaco2_true_inertial_dh() -> np.ndarray:
    """(7, 10) :func:`jaco2_true_inertial_urdf` moved into the DH frames (same transform as the prior)."""
    T = jaco2_dh_from_urdf_frames()
    return np.stack([transform_inertial(p, Ti) for p, Ti in zip(jaco2_true_inertial_urdf(), T)])
