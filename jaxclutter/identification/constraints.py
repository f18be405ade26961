"""The physical constraints of thesis Sec. 2.1.5 as linear maps of one link's parameters, and checks.

Every constraint matrix is linear in ``pi_i = [m, mc_x, mc_y, mc_z, l_xx, l_xy, l_xz, l_yy, l_yz, l_zz]``
(DH frame i), so one (k*k, 10) map serves both the cvxpy problems (``A @ x`` reshaped) and the NumPy
checks of the outputs (Table 2.6, checked on every estimate, never assumed):

* :func:`feasibility_map`: ``Z_i = [[m I_3, S(h)^T], [S(h), L_i]]`` (Eq. 2.46; ``Z_i > 0`` <=> Eq. 2.45);
* :func:`pseudo_inertia_map`: ``E_i = [[tr(L)/2 I - L, h], [h^T, m]]`` (Eq. 2.48; ``E_i > 0`` <=>
  Eq. 2.45 and the triangle inequality 2.47);
* :func:`com_ellipsoid_map`: ``V_i = [[m, (h - m x_c)^T], [h - m x_c, m Q_s^-1]]`` (Eq. 2.56; for
  m > 0, ``V_i >= 0`` <=> the COM ``h / m`` lies in the ellipsoid of Eq. 2.50 — the thesis prints the
  lower-right block as ``m Q_s``; with Eq. 2.50's ``Q_s`` the Schur complement needs ``Q_s^-1``);
* :func:`density_row`: ``tr(E_i Q_i)`` (Eq. 2.57-2.58, S-density: mass inside the link ellipsoid).

Strict inequalities ``X > 0`` are imposed as ``X >= STRICT_MARGIN I`` (the solvers work with closed
sets); the checks below call a matrix positive definite when its smallest eigenvalue exceeds
``CHECK_TOL`` (negative: solver round-off of a constraint imposed with margin passes).
"""

from __future__ import annotations

import numpy as np

from jaxclutter.identification.geometry import Ellipsoid

# Margin for strict inequalities in the SDPs [kg, kg m^2]: the thinnest true link has principal
# second moments ~5e-5 kg m^2, so 1e-6 keeps the true parameters feasible.
STRICT_MARGIN = 1e-6
# Eigenvalue (and linear constraint) tolerance of the checks: solver round-off, well below the margin.
CHECK_TOL = -1e-9
# Relative tolerance on the bound checks (Eq. 2.49 and CLS-1's bounds).
BOUND_RTOL = 1e-7


def _basis() -> np.ndarray:
    return np.eye(10)


def _L(p: np.ndarray) -> np.ndarray:
    xx, xy, xz, yy, yz, zz = p[4:10]
    return np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])


def _skew(v) -> np.ndarray:
    x, y, z = v
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def _Z(p: np.ndarray) -> np.ndarray:
    S = _skew(p[1:4])
    return np.block([[p[0] * np.eye(3), S.T], [S, _L(p)]])


def _E(p: np.ndarray) -> np.ndarray:
    from jaxclutter.dynamics import pseudo_inertia

    return pseudo_inertia(p)


def _map(fn, k: int) -> np.ndarray:
    return np.stack([fn(e).reshape(k * k) for e in _basis()], axis=1)


def feasibility_map() -> np.ndarray:
    """(36, 10) map ``vec(Z_i) = A pi_i`` (Eq. 2.46, row-major)."""
    return _map(_Z, 6)


def pseudo_inertia_map() -> np.ndarray:
    """(16, 10) map ``vec(E_i) = A pi_i`` (Eq. 2.48, row-major)."""
    return _map(_E, 4)


def com_ellipsoid_map(ell: Ellipsoid) -> np.ndarray:
    """(16, 10) map ``vec(V_i) = A pi_i`` (Eq. 2.56 with ``Q_s^-1``, module docstring)."""
    Qinv = np.linalg.inv(ell.Q_s)
    xc = ell.centre

    def V(p):
        m, h = p[0], p[1:4]
        out = np.zeros((4, 4))
        out[0, 0] = m
        out[0, 1:] = out[1:, 0] = h - m * xc
        out[1:, 1:] = m * Qinv
        return out

    return _map(V, 4)


def density_row(ell: Ellipsoid) -> np.ndarray:
    """(10,) row with ``tr(E_i Q_i) = row @ pi_i`` (Eq. 2.58)."""
    Q = ell.homogeneous()
    return np.array([np.trace(_E(e) @ Q) for e in _basis()])


def _min_eig(A: np.ndarray, p: np.ndarray, k: int) -> float:
    M = (A @ p).reshape(k, k)
    return float(np.linalg.eigvalsh(0.5 * (M + M.T))[0])


def check_constraints(pi_full, com_regions: list[Ellipsoid], link_regions: list[Ellipsoid],
                      mc_lower=None, mc_upper=None) -> dict[str, dict]:
    """Checks the constraints of Table 2.6 on one estimate (each link).

    Args:
      pi_full: (n, 10) or (10 n,) parameters in the DH frames.
      com_regions: n COM ellipsoids E_i (Eq. 2.50). link_regions: n link ellipsoids S_i (Eq. 2.57).
      mc_lower, mc_upper: (n, 3) first-moment box of Eq. (2.49), or None to skip that check.

    Returns:
      ``{name: {"ok": bool, "worst": float, "per_link": [float]}}`` for ``eq2_45`` (min eig of Z_i),
      ``eq2_47`` (min eig of E_i: consistency incl. the triangle inequality), ``eq2_49`` (smallest
      slack to the box), ``eq2_50`` (1 - COM level in E_i), ``eq2_58`` (tr(E_i Q_i)). A check passes
      when its worst value is above :data:`CHECK_TOL` (box: above ``-BOUND_RTOL`` x the box size).
    """
    P = np.asarray(pi_full, float).reshape(-1, 10)
    n = P.shape[0]
    if not n == len(com_regions) == len(link_regions):
        raise ValueError(f"pi_full has {n} links but {len(com_regions)} COM and {len(link_regions)} link regions")
    AZ, AE = feasibility_map(), pseudo_inertia_map()
    res: dict[str, list[float]] = {"eq2_45": [], "eq2_47": [], "eq2_50": [], "eq2_58": []}
    for i, p in enumerate(P):
        res["eq2_45"].append(_min_eig(AZ, p, 6))
        res["eq2_47"].append(_min_eig(AE, p, 4))
        c = p[1:4] / p[0] if p[0] > 0 else np.full(3, np.inf)
        res["eq2_50"].append(float(1.0 - com_regions[i].level(c)) if p[0] > 0 else -np.inf)
        res["eq2_58"].append(float(density_row(link_regions[i]) @ p))
    out = {k: {"ok": bool(min(v) > CHECK_TOL), "worst": float(min(v)), "per_link": v} for k, v in res.items()}
    if mc_lower is not None:
        lo, hi = np.asarray(mc_lower, float), np.asarray(mc_upper, float)
        tol = BOUND_RTOL * np.maximum(hi - lo, 1e-12)
        slack = np.minimum(P[:, 1:4] - lo + tol, hi - P[:, 1:4] + tol).min(axis=1)
        out["eq2_49"] = {"ok": bool(slack.min() >= 0), "worst": float(slack.min()), "per_link": slack.tolist()}
    return out
