"""Inertial parameters of the project's robots in their DH frames (host-side NumPy).

* :func:`jaco2_inertial_dh`: the manufacturer's URDF ("CAD") inertials of ``data/robots/jaco2.json``
  (``urdf_inertials``) moved into the DH frames of thesis Table 2.1.
* :func:`planar3_inertial_dh`: uniform rods for the 3-link planar arm.

URDF -> DH for the Jaco2. The URDF joint angles map to the DH angles by
``q_DH = sign * q_URDF + offset`` (:func:`jaxclutter.robots.jaco2_urdf_to_dh`; sign
[-1, 1, 1, 1, 1, 1, -1], offset [0, pi, 0, 0, 0, pi, 0]). URDF link i and DH frame i are both fixed
to link i, so at matching angles ``T_DHi_URDFi = inv(T_0_DHi(q_DH)) @ T_0_URDFi(q_URDF)`` is the same
for every configuration, up to the few-millimetre mismatch between the two chains (the URDF splits the
0.0098 m wrist offset over two joints): the rotation part is constant to rounding, the translation
moves by at most a few mm. :func:`jaco2_dh_from_urdf` evaluates it at the DH home pose
``q_DH = 0`` (:func:`jaco2_frame_mismatch` measures the variation). The URDF base frame is DH frame 0.
"""

from __future__ import annotations

import numpy as np

from jaxclutter.dynamics.inertia import inertial_from_com
from jaxclutter.robots import _load_table, jaco2_urdf_to_dh
from jaxclutter.urdf import _rot_x, _rot_z, fixed_part


def _rpy_matrix(rpy) -> np.ndarray:
    r, p, y = rpy
    cp, sp = np.cos(p), np.sin(p)
    Ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    return _rot_z(y) @ Ry @ _rot_x(r)


def _homog(R: np.ndarray, p) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = p
    return T


def jaco2_urdf_poses(q_urdf) -> np.ndarray:
    """Poses of the URDF links 0 (base) .. 7 in the base frame at URDF joint angles ``q_urdf`` (7,).

    Returns:
      T_0_URDFi: (8, 4, 4).
    """
    t = _load_table("jaco2")["urdf_inertials"]
    T = np.eye(4)
    out = [T]
    for xyz, rpy, qi in zip(t["joint_origin_xyz"], t["joint_origin_rpy_over_pi"], np.asarray(q_urdf, float)):
        T = T @ _homog(_rpy_matrix(np.pi * np.asarray(rpy, float)), xyz) @ _homog(_rot_z(qi), np.zeros(3))
        out.append(T)
    return np.stack(out)


def dh_poses(a, alpha, d, offset, q) -> np.ndarray:
    """NumPy DH chain: (n + 1, 4, 4) poses of frames 0..n (``A_i = Rz(q_i + offset_i) F_i``)."""
    T = np.eye(4)
    out = [T]
    for ai, al, di, oi, qi in zip(a, alpha, d, offset, q):
        T = T @ _homog(_rot_z(qi + oi), np.zeros(3)) @ fixed_part(ai, al, di)
        out.append(T)
    return np.stack(out)


def _jaco2_dh_arrays():
    dh = _load_table("jaco2")["dh"]
    return (np.asarray(dh["a"], float), np.pi * np.asarray(dh["alpha_over_pi"], float),
            np.asarray(dh["d"], float), np.asarray(dh["offset"], float))


def jaco2_relative_poses(q_urdf) -> np.ndarray:
    """``T_DHi_URDFi`` (7, 4, 4): pose of URDF link i in DH frame i at matching angles."""
    s, o = jaco2_urdf_to_dh()
    q_dh = s * np.asarray(q_urdf, float) + o
    T_dh = dh_poses(*_jaco2_dh_arrays(), q_dh)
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
    T = jaco2_dh_from_urdf()
    rows = []
    for (m, c, I_c), Ti in zip(jaco2_urdf_link_inertials(), T):
        R, p = Ti[:3, :3], Ti[:3, 3]
        rows.append(inertial_from_com(m, R @ c + p, R @ I_c @ R.T))
    return np.stack(rows)


def planar3_inertial_dh() -> np.ndarray:
    """(3, 10) uniform solid rods (``data/robots/planar3.json``) about the DH frames.

    DH frame i sits at the distal end of rod i with x along the rod, so the COM is at
    ``(-length/2, 0, 0)``; inertia at the COM ``diag(m r^2 / 2, m (3 r^2 + l^2) / 12, same)``.
    """
    rods = _load_table("planar3")["rods"]
    rows = []
    for m, l, r in zip(rods["mass"], rods["length"], rods["radius"]):
        perp = m * (3 * r * r + l * l) / 12.0
        rows.append(inertial_from_com(m, [-0.5 * l, 0.0, 0.0], np.diag([0.5 * m * r * r, perp, perp])))
    return np.stack(rows)
