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


# --- regions of an arm read from a file (no hand-made ellipsoids) -------------------------------------

# Radius of the default link region around the segment from a link's joint to the next one [m]
# (about the half-width of a 5-10 kg industrial or collaborative arm's links).
DEFAULT_LINK_RADIUS = 0.08
# The prior (the file's inertials) must sit well inside the regions it seeds: its COM at most at this
# level of E_i ((c - x_c)^T Q_s (c - x_c) <= COM_LEVEL) and its mass at most at this mean level of S_i
# (tr(E_i Q_i) >= (1 - MASS_LEVEL) m). Regions are grown until it does (:func:`fit_regions_to_prior`).
COM_LEVEL = 0.5
MASS_LEVEL = 0.7
# E_i is S_i with every semi-axis scaled by this factor (as the Jaco2's ``com_ellipsoid_scale``).
COM_SCALE = 0.6
# Growth factor of one step of :func:`fit_regions_to_prior`, and the most steps.
GROW = 1.1
MAX_GROW_STEPS = 200


def segment_ellipsoid(p_a, p_b, radius: float = DEFAULT_LINK_RADIUS) -> Ellipsoid:
    """The ellipsoid around the segment from ``p_a`` to ``p_b`` (3,) [m]: centred at its midpoint, one
    semi-axis along it of half its length plus ``radius``, the two others ``radius`` (a sphere of
    ``radius`` for a segment shorter than 1 mm)."""
    a, b = np.asarray(p_a, float), np.asarray(p_b, float)
    u = b - a
    L = float(np.linalg.norm(u))
    if L < 1e-3:
        return Ellipsoid.from_axes([radius] * 3, 0.5 * (a + b))
    u = u / L
    v = np.cross(u, [1.0, 0.0, 0.0] if abs(u[0]) < 0.9 else [0.0, 1.0, 0.0])
    v /= np.linalg.norm(v)
    R = np.column_stack([u, v, np.cross(u, v)])
    return Ellipsoid.from_axes([0.5 * L + radius, radius, radius], 0.5 * (a + b), R)


def enclosing_ellipsoid(points, tol: float = 1e-7, max_iter: int = 10000) -> Ellipsoid:
    """Minimum-volume ellipsoid around points (P, 3) [m] (Khachiyan's algorithm to ``tol``, then scaled
    to contain every point); the points must span 3-D (add a margin to flat sets first)."""
    X = np.asarray(points, float)
    if X.ndim != 2 or X.shape[1] != 3 or X.shape[0] < 4:
        raise ValueError(f"points must have shape (P >= 4, 3), got {X.shape}")
    P = X.shape[0]
    Qh = np.column_stack([X, np.ones(P)]).T  # (4, P)
    u = np.full(P, 1.0 / P)
    for _ in range(max_iter):
        V = Qh @ (u[:, None] * Qh.T)
        Mv = np.einsum("ij,ji->i", Qh.T, np.linalg.solve(V, Qh))
        j = int(np.argmax(Mv))
        step = (Mv[j] - 4.0) / (4.0 * (Mv[j] - 1.0))
        new = (1.0 - step) * u
        new[j] += step
        done = np.linalg.norm(new - u) < tol
        u = new
        if done:
            break
    c = X.T @ u
    S = (X - c).T @ (u[:, None] * (X - c))
    E = Ellipsoid(c, np.linalg.inv(S) / 3.0)
    worst = float(np.max(E.level(X)))  # an iterate short of the optimum may leave points a little outside
    return E if worst <= 1.0 else Ellipsoid(c, E.Q_s / worst)


def primitive_points(kind: str, size, T=None) -> np.ndarray:
    """Points (P, 3) whose enclosing ellipsoid contains a URDF collision primitive.

    ``kind``: "box" (size = 3 edge lengths), "cylinder" (radius, length; axis z), "sphere" (radius),
    placed by the 4 x 4 pose ``T`` of its frame (default identity). Boxes give their 8 corners;
    cylinders 16 points on each end circle of radius ``r / cos(pi / 16)`` (the polygon contains the
    circle); spheres the 8 corners of their bounding cube.
    """
    size = np.atleast_1d(np.asarray(size, float))
    if kind == "box":
        h = 0.5 * size
        pts = np.array([[sx * h[0], sy * h[1], sz * h[2]] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
    elif kind == "cylinder":
        r, L = size[0] / np.cos(np.pi / 16), size[1]
        ang = np.linspace(0.0, 2 * np.pi, 16, endpoint=False)
        ring = np.column_stack([r * np.cos(ang), r * np.sin(ang), np.zeros(16)])
        pts = np.vstack([ring + [0, 0, -0.5 * L], ring + [0, 0, 0.5 * L]])
    elif kind == "sphere":
        r = size[0]
        pts = np.array([[sx * r, sy * r, sz * r] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
    else:
        raise ValueError(f"unknown collision primitive {kind!r} (box, cylinder, sphere)")
    if T is not None:
        T = np.asarray(T, float)
        pts = pts @ T[:3, :3].T + T[:3, 3]
    return pts


def _mass_level(pi_i: np.ndarray, S: Ellipsoid) -> float:
    """Mean level ``E_mass[(x - c)^T Q_s (x - c)] = 1 - tr(E_i Q_i) / m`` of the body ``pi_i`` in ``S``."""
    from jaxclutter.dynamics import pseudo_inertia

    return 1.0 - float(np.trace(pseudo_inertia(pi_i) @ S.homogeneous())) / float(pi_i[0])


def fit_regions_to_prior(S: Ellipsoid, pi_i: np.ndarray, com_scale: float = COM_SCALE) -> tuple[Ellipsoid, Ellipsoid, int]:
    """Grows ``S`` about its centre until the prior body ``pi_i`` (10,) sits well inside: its COM at
    level <= :data:`COM_LEVEL` of ``E = S`` scaled by ``com_scale``, its mass at mean level <=
    :data:`MASS_LEVEL` of S.

    Returns:
      (E_i, S_i, growth steps taken). Raises ValueError for a massless prior.
    """
    pi_i = np.asarray(pi_i, float)
    if not pi_i[0] > 0:
        raise ValueError(f"the prior link has mass {pi_i[0]}: regions need a positive mass")
    c = pi_i[1:4] / pi_i[0]
    for step in range(MAX_GROW_STEPS):
        E = S.scaled(com_scale)
        if float(E.level(c)) <= COM_LEVEL and _mass_level(pi_i, S) <= MASS_LEVEL:
            return E, S, step
        S = S.scaled(GROW)
    raise ValueError("the prior link does not fit any grown region (its inertia is not that of a body)")
