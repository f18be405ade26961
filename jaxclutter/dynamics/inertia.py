"""Inertial parameter vectors: names, frame changes and physical-consistency checks (host-side NumPy).

Per link, the thesis order (Sec. 2.1.4) is
``pi_i = [m, mc_x, mc_y, mc_z, l_xx, l_xy, l_xz, l_yy, l_yz, l_zz]``: mass, first moment ``m c`` and the
inertia ``L_i`` about the origin of DH frame i, all expressed in DH frame i. Pinocchio orders the same
numbers ``[m, mc_x, mc_y, mc_z, I_xx, I_xy, I_yy, I_xz, I_yz, I_zz]`` (:data:`PIN_ORDER`).

Frame changes go through the 4x4 pseudo-inertia ``J = [[Sigma, h], [h^T, m]]`` with
``Sigma = tr(L)/2 I - L`` (the matrix of Eq. 2.48): for ``p_new = T_new_old p_old``,
``J_new = T J_old T^T``, which is linear in ``pi``.
"""

from __future__ import annotations

import numpy as np

PARAM_NAMES: tuple[str, ...] = ("m", "mc_x", "mc_y", "mc_z", "l_xx", "l_xy", "l_xz", "l_yy", "l_yz", "l_zz")
# pinocchio parameter k = ours[PIN_ORDER[k]] (l_xz and l_yy swap places).
PIN_ORDER = np.array([0, 1, 2, 3, 4, 5, 7, 6, 8, 9])


def param_name(k: int, link: int) -> str:
    """Readable name of parameter ``k`` (0..9) of ``link`` (1-based): ``m_4``, ``mc_3y``, ``l_2xx``."""
    base = PARAM_NAMES[k]
    if base == "m":
        return f"m_{link}"
    head, axes = base.split("_")
    return f"{head}_{link}{axes}"


def full_param_names(n: int) -> list[str]:
    """Names of the 10 n entries of ``pi_full``."""
    return [param_name(k, i + 1) for i in range(n) for k in range(10)]


def inertia_matrix(pi_i: np.ndarray) -> np.ndarray:
    """(3, 3) ``L`` of one link's (10,) parameter vector."""
    xx, xy, xz, yy, yz, zz = np.asarray(pi_i, float)[4:10]
    return np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])


def inertial_from_com(m: float, c, I_c) -> np.ndarray:
    """(10,) parameters about a frame from mass, COM and inertia at the COM (Huygens-Steiner, Eq. 2.45).

    Args:
      m: mass [kg]. c: (3,) centre of mass in the frame [m]. I_c: (3, 3) inertia at the COM in the
        frame's axes [kg m^2].
    """
    c = np.asarray(c, float)
    L = np.asarray(I_c, float) + m * (c @ c * np.eye(3) - np.outer(c, c))
    return np.array([m, *(m * c), L[0, 0], L[0, 1], L[0, 2], L[1, 1], L[1, 2], L[2, 2]])


def inertial_to_com(pi_i: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    """Inverse of :func:`inertial_from_com`: mass, COM and inertia at the COM of one link's (10,) parameters.

    Args:
      pi_i: (10,) ``[m, mc (3), l_xx, l_xy, l_xz, l_yy, l_yz, l_zz]`` about a frame (thesis order).

    Returns:
      (m [kg], c (3,) [m], I_c (3, 3) [kg m^2]), all in that frame's axes.
    """
    m = float(pi_i[0])
    c = np.asarray(pi_i[1:4], float) / m
    L = inertia_matrix(pi_i)
    I_c = L - m * (c @ c * np.eye(3) - np.outer(c, c))
    return m, c, I_c


def pseudo_inertia(pi_i: np.ndarray) -> np.ndarray:
    """(4, 4) pseudo-inertia ``[[tr(L)/2 I - L, m c], [m c^T, m]]`` of one link (Eq. 2.48's E_i)."""
    pi_i = np.asarray(pi_i, float)
    L = inertia_matrix(pi_i)
    J = np.zeros((4, 4))
    J[:3, :3] = 0.5 * np.trace(L) * np.eye(3) - L
    J[:3, 3] = J[3, :3] = pi_i[1:4]
    J[3, 3] = pi_i[0]
    return J


def from_pseudo_inertia(J: np.ndarray) -> np.ndarray:
    """Inverse of :func:`pseudo_inertia`: (10,) parameters."""
    S = J[:3, :3]
    L = np.trace(S) * np.eye(3) - S
    return np.array([J[3, 3], *J[:3, 3], L[0, 0], L[0, 1], L[0, 2], L[1, 1], L[1, 2], L[2, 2]])


def transform_inertial(pi_i: np.ndarray, T_new_old: np.ndarray) -> np.ndarray:
    """Re-expresses one link's parameters in another body-fixed frame.

    Args:
      pi_i: (10,) parameters about frame "old" (thesis order).
      T_new_old: (4, 4) pose of frame "old" in frame "new" (``p_new = T_new_old @ p_old``).

    Returns:
      (10,) the same body's parameters about frame "new", in its axes.
    """
    T = np.asarray(T_new_old, float)
    if T.shape != (4, 4):
        raise ValueError(f"T_new_old must have shape (4, 4), got {T.shape}")
    return from_pseudo_inertia(T @ pseudo_inertia(pi_i) @ T.T)


def transform_matrix(T_new_old: np.ndarray) -> np.ndarray:
    """(10, 10) matrix P with ``transform_inertial(pi, T) == P @ pi`` (the map is linear)."""
    return np.stack([transform_inertial(e, T_new_old) for e in np.eye(10)], axis=1)


def check_physical(pi_full, n: int, name: str = "pi_full", margin: float = 0.0) -> None:
    """Raises unless every link is physically consistent (Eq. 2.45 and the triangle inequality 2.47).

    Args:
      pi_full: (10 n,) parameters (concrete). n: number of links. name: argument name for the error.
      margin: required positive slack [kg, kg m^2].

    Raises:
      ValueError: naming the argument and the link, for m <= 0, an inertia at the COM that is not
        positive definite, or eigenvalues violating the triangle inequality.
    """
    P = np.asarray(pi_full, float).reshape(n, 10)
    for i, p in enumerate(P):
        if not p[0] > margin:
            raise ValueError(f"{name}: link {i + 1} has non-physical mass m = {p[0]:.6g} (needs m > 0)")
        _, _, I_c = inertial_to_com(p)
        lam = np.linalg.eigvalsh(0.5 * (I_c + I_c.T))
        if not lam[0] > margin:
            raise ValueError(
                f"{name}: link {i + 1} inertia at the centre of mass is not positive definite "
                f"(eigenvalues {lam.tolist()}, Eq. 2.45)"
            )
        if not lam[2] < lam[0] + lam[1] + 1e-12 * lam[2]:
            raise ValueError(
                f"{name}: link {i + 1} principal inertias {lam.tolist()} violate the triangle inequality (Eq. 2.47)"
            )


def is_physical(pi_full, n: int) -> bool:
    """True if :func:`check_physical` passes."""
    try:
        check_physical(pi_full, n)
    except ValueError:
        return False
    return True


def random_physical(rng: np.random.Generator, n: int, mass=(0.2, 3.0), com_radius: float = 0.3) -> np.ndarray:
    """(10 n,) random physically consistent parameters (for tests and benchmarks).

    Masses uniform in ``mass``, COMs in a ball-ish box of ``com_radius``, principal inertias that
    satisfy the triangle inequality, random principal axes.
    """
    out = []
    for _ in range(n):
        m = rng.uniform(*mass)
        c = rng.uniform(-com_radius, com_radius, 3)
        # principal moments from a random point-mass-like distribution: a, b, c >= 0 second moments
        s = rng.uniform(0.001, 0.05, 3) * m
        lam = np.array([s[1] + s[2], s[0] + s[2], s[0] + s[1]])
        Q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        out.append(inertial_from_com(m, c, Q @ np.diag(lam) @ Q.T))
    return np.concatenate(out)
