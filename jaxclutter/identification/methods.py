"""The identification methods of thesis Sec. 2.1.6: CAD, ULS, CLS-1, CLS-2, CLS-3 (Eq. 2.44-2.58).

Host-side: cvxpy problems (Clarabel by default, SCS selectable) on the triangular form of the data
(:class:`~jaxclutter.identification.regressors.LSData`), so the solver sees a (10 n, 10 n) matrix,
never the N n rows of Eq. (2.51). The data term is scaled by ``1 / n_rows`` (a mean squared torque
error [N^2 m^2]), so the regularisation weights below do not depend on the length of a recording.

* **CAD**: the prior, ``pi_CAD`` (the URDF inertials in the DH frames).
* **ULS** (Eq. 2.52): ``min ||tau - Y_b pi_b||^2``; only the base parameters.
* **CLS-1** (Eq. 2.53): full parameters whose base combination is closest to the ULS estimate within
  the box ``pi_LB <= pi_full <= pi_UB`` (:class:`Prior`), plus ``gamma_1 ||pi - pi_CAD||^2`` to pick one
  point of the solution set (the objective only sees ``K pi``).
* **CLS-2** (Eq. 2.54): data fit + ``gamma_2 ||pi - pi_CAD||^2`` s.t. ``Z_i > 0`` (Eq. 2.46), mass and
  first-moment bounds (Eq. 2.49).
* **CLS-3** (Eq. 2.55): data fit + ``gamma_r ||pi - pi_CAD||^2`` s.t. ``E_i > 0`` (2.48), ``V_i > 0``
  (2.56, COM in E_i) and ``tr(E_i Q_i) >= 0`` (2.58, mass inside S_i).

With joint-side terms (:mod:`jaxclutter.identification.model`) the unknowns are ``[pi_links; phi]``:
the link constraints above act on each link's 10 entries, the joint terms are bounded by
``Prior.joint_lower`` / ``joint_upper`` (viscous and Coulomb friction and rotor inertia are >= 0, the
offset is free) and regularised toward ``Prior.joint_cad`` like the links toward ``pi_CAD``.

Strict inequalities use :data:`~jaxclutter.identification.constraints.STRICT_MARGIN`. A solve that
does not end ``optimal`` raises :class:`SolveError` with the solver's status: no fallback.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from jaxclutter.identification.constraints import (
    STRICT_MARGIN,
    com_ellipsoid_map,
    density_row,
    feasibility_map,
    pseudo_inertia_map,
)
from jaxclutter.identification.geometry import Ellipsoid
from jaxclutter.identification.regressors import LSData

METHODS = ("CAD", "ULS", "CLS-1", "CLS-2", "CLS-3")
SOLVERS = ("clarabel", "scs")


class SolveError(ValueError):
    """A convex solve that did not end optimal (message: method, solver, status)."""


@dataclasses.dataclass(frozen=True)
class Regularisation:
    """Weights toward ``pi_CAD`` [N^2 m^2 per unit of parameter^2]; ``0 < gamma << 1`` (thesis).

    The data term is a mean squared torque (~1e-2 .. 1 N^2 m^2 here) and the smallest eigenvalue of
    ``Y_b^T Y_b / n_rows`` of our trajectories is ~1e-3, so 1e-5 moves identifiable directions by
    about 1 % at most while fixing the unidentifiable ones.
    """

    gamma_1: float = 1e-6
    gamma_2: float = 1e-5
    gamma_r: float = 1e-5


@dataclasses.dataclass(frozen=True)
class Prior:
    """What the constrained methods know besides the data (all in the DH frames).

    Attributes:
      pi_cad: (n, 10) CAD parameters. com_regions, link_regions: n ellipsoids E_i, S_i.
      m_lower, m_upper: (n,) mass bounds [kg]. mc_lower, mc_upper: (n, 3) first-moment bounds [kg m].
      lower, upper: (n, 10) CLS-1 box on every parameter.
      joint_cad: (n, k) prior of the joint-side terms (the file's damping, friction, armature; else 0).
      joint_lower, joint_upper: (n, k) their bounds in every method (+-inf: none).
    """

    pi_cad: np.ndarray
    com_regions: list[Ellipsoid]
    link_regions: list[Ellipsoid]
    m_lower: np.ndarray
    m_upper: np.ndarray
    mc_lower: np.ndarray
    mc_upper: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    joint_cad: np.ndarray | None = None
    joint_lower: np.ndarray | None = None
    joint_upper: np.ndarray | None = None

    def __post_init__(self):
        n = self.pi_cad.shape[0]
        for name, fill in (("joint_cad", 0.0), ("joint_lower", -np.inf), ("joint_upper", np.inf)):
            if getattr(self, name) is None:
                object.__setattr__(self, name, np.full((n, 0), fill))
        k = self.joint_cad.shape[1]
        for name in ("joint_cad", "joint_lower", "joint_upper"):
            if np.shape(getattr(self, name)) != (n, k):
                raise ValueError(f"Prior.{name} must have shape ({n}, {k}), got {np.shape(getattr(self, name))}")

    @property
    def k(self) -> int:
        """Joint-side parameters per joint."""
        return int(self.joint_cad.shape[1])

    def cad_vector(self) -> np.ndarray:
        """((10 + k) n,) the prior as one vector ``[pi_links; phi]``."""
        return np.concatenate([self.pi_cad.reshape(-1), self.joint_cad.reshape(-1)])


def make_prior(pi_cad, com_regions, link_regions, mass_range=(0.5, 2.0), joint_cad=None, joint_lower=None,
               joint_upper=None) -> Prior:
    """Bounds from the CAD masses and the link ellipsoids (heuristics of Eq. 2.53-2.54).

    Masses in ``mass_range`` x CAD; first moments ``m c`` with c in the bounding box of S_i and m in
    the mass bounds; CLS-1's inertia entries within what a body inside S_i can have
    (``0 <= l_kk <= m_UB r^2``, ``|l_jk| <= m_UB r^2 / 2``, r the farthest corner of the box).
    ``joint_cad``, ``joint_lower``, ``joint_upper``: (n, k) prior and bounds of the joint-side terms
    (None: no joint terms).
    """
    P = np.asarray(pi_cad, float).reshape(-1, 10)
    n = P.shape[0]
    m_lo, m_hi = mass_range[0] * P[:, 0], mass_range[1] * P[:, 0]
    mc_lo, mc_hi, lower, upper = np.zeros((n, 3)), np.zeros((n, 3)), np.zeros((n, 10)), np.zeros((n, 10))
    for i, S in enumerate(link_regions):
        lo, hi = S.bounding_box()
        cand = np.stack([m_lo[i] * lo, m_hi[i] * lo, m_lo[i] * hi, m_hi[i] * hi])
        mc_lo[i], mc_hi[i] = cand.min(0), cand.max(0)
        r2 = float(np.max(np.maximum(lo**2, hi**2).sum()))
        lower[i] = [m_lo[i], *mc_lo[i], 0.0, -0.5 * m_hi[i] * r2, -0.5 * m_hi[i] * r2, 0.0, -0.5 * m_hi[i] * r2, 0.0]
        upper[i] = [m_hi[i], *mc_hi[i], m_hi[i] * r2, 0.5 * m_hi[i] * r2, 0.5 * m_hi[i] * r2, m_hi[i] * r2,
                    0.5 * m_hi[i] * r2, m_hi[i] * r2]
    return Prior(P, list(com_regions), list(link_regions), m_lo, m_hi, mc_lo, mc_hi, lower, upper,
                 None if joint_cad is None else np.asarray(joint_cad, float),
                 None if joint_lower is None else np.asarray(joint_lower, float),
                 None if joint_upper is None else np.asarray(joint_upper, float))


@dataclasses.dataclass(frozen=True)
class Estimate:
    """One method's output.

    Attributes:
      method: name. pi_full: (n, 10) link parameters or None (ULS). pi_b: (n_b,) base parameters.
      solve_s: wall time of the solve [s]. status: solver status ("optimal"; "closed form" for CAD/ULS).
      solver: solver name or "". pi_joint: (n, k) joint-side parameters (None: ULS; (n, 0) without
        joint terms).
    """

    method: str
    pi_full: np.ndarray | None
    pi_b: np.ndarray
    solve_s: float
    status: str
    solver: str = ""
    pi_joint: np.ndarray | None = None

    def vector(self) -> np.ndarray | None:
        """``[pi_links; phi]`` ((10 + k) n,), or None for a base-only estimate (ULS)."""
        if self.pi_full is None:
            return None
        phi = np.zeros((self.pi_full.shape[0], 0)) if self.pi_joint is None else self.pi_joint
        return np.concatenate([np.asarray(self.pi_full).reshape(-1), np.asarray(phi).reshape(-1)])


def _estimate(method: str, x: np.ndarray, prior: Prior, K: np.ndarray, dt: float, status: str,
              solver: str) -> Estimate:
    n = prior.pi_cad.shape[0]
    return Estimate(method, x[: 10 * n].reshape(n, 10), K @ x, dt, status, solver, x[10 * n:].reshape(n, prior.k))


def cad(prior: Prior, K: np.ndarray) -> Estimate:
    """CAD: the prior itself."""
    return _estimate("CAD", prior.cad_vector(), prior, K, 0.0, "prior", "")


def uls(ls: LSData, base_idx) -> Estimate:
    """ULS (Eq. 2.52) on the triangular form: ``min ||z - R[:, base_idx] pi_b||``."""
    t0 = time.perf_counter()
    Rb = ls.R[:, np.asarray(base_idx)]
    pi_b = np.linalg.lstsq(Rb, ls.z, rcond=None)[0]
    return Estimate("ULS", None, pi_b, time.perf_counter() - t0, "closed form")


def _solve(prob, method: str, solver: str) -> float:
    import cvxpy as cp

    if solver not in SOLVERS:
        raise ValueError(f"solver must be one of {SOLVERS}, got {solver!r}")
    opts = ({"solver": cp.CLARABEL} if solver == "clarabel"
            else {"solver": cp.SCS, "eps_abs": 1e-7, "eps_rel": 1e-7, "max_iters": 50000})
    t0 = time.perf_counter()
    try:
        prob.solve(**opts)
    except cp.error.SolverError as err:
        raise SolveError(f"{method}: solver {solver} failed: {err}") from None
    dt = time.perf_counter() - t0
    if prob.status != cp.OPTIMAL:
        raise SolveError(f"{method}: solver {solver} ended with status '{prob.status}' (no estimate)")
    return dt


def _psd(A: np.ndarray, x, k: int, margin: float):
    import cvxpy as cp

    M = cp.reshape(A @ x, (k, k), order="C")
    return 0.5 * (M + M.T) >> margin * np.eye(k)


def _data_term(ls: LSData, x):
    import cvxpy as cp

    s = 1.0 / np.sqrt(ls.n_rows)
    return cp.sum_squares((s * ls.R) @ x - s * ls.z)


def cls1(pi_b_hat: np.ndarray, K: np.ndarray, prior: Prior, reg: Regularisation = Regularisation(),
         solver: str = "clarabel") -> Estimate:
    """CLS-1 (Eq. 2.53): ``min ||K pi - pi_b_hat||^2 + gamma_1 ||pi - pi_CAD||^2`` within the box."""
    import cvxpy as cp

    p = K.shape[1]
    x = cp.Variable(p)
    cadv = prior.cad_vector()
    obj = cp.sum_squares(K @ x - pi_b_hat) + reg.gamma_1 * cp.sum_squares(x - cadv)
    n = prior.pi_cad.shape[0]
    cons = [x[: 10 * n] >= prior.lower.reshape(-1), x[: 10 * n] <= prior.upper.reshape(-1)] + _joint_bounds(prior, x)
    prob = cp.Problem(cp.Minimize(obj), cons)
    dt = _solve(prob, "CLS-1", solver)
    return _estimate("CLS-1", x.value, prior, K, dt, prob.status, solver)


def _joint_bounds(prior: Prior, x) -> list:
    """cvxpy constraints of the joint-side terms' finite bounds (``x`` the whole vector)."""
    n = prior.pi_cad.shape[0]
    xj = x[10 * n:]
    lo, hi = prior.joint_lower.reshape(-1), prior.joint_upper.reshape(-1)
    cons = []
    for bound, sel, sign in ((lo, np.isfinite(lo), 1), (hi, np.isfinite(hi), -1)):
        idx = np.nonzero(sel)[0]
        if idx.size:
            cons.append(sign * (xj[idx] - bound[idx]) >= 0)
    return cons


def _fit(method: str, ls: LSData, K: np.ndarray, prior: Prior, gamma: float, link_constraints, solver: str) -> Estimate:
    """``min ||z - R pi||^2 / n_rows + gamma ||pi - pi_CAD||^2`` s.t. ``link_constraints(i, x_i)`` per link
    and the joint terms' bounds."""
    import cvxpy as cp

    n = prior.pi_cad.shape[0]
    x = cp.Variable((10 + prior.k) * n)
    cons = [c for i in range(n) for c in link_constraints(i, x[10 * i: 10 * i + 10])] + _joint_bounds(prior, x)
    obj = _data_term(ls, x) + gamma * cp.sum_squares(x - prior.cad_vector())
    prob = cp.Problem(cp.Minimize(obj), cons)
    dt = _solve(prob, method, solver)
    return _estimate(method, x.value, prior, K, dt, prob.status, solver)


def cls2(ls: LSData, K: np.ndarray, prior: Prior, reg: Regularisation = Regularisation(),
         solver: str = "clarabel") -> Estimate:
    """CLS-2 (Eq. 2.54): data fit s.t. ``Z_i > 0``, mass and first-moment bounds, regularised."""
    AZ = feasibility_map()

    def link(i, xi):
        return [_psd(AZ, xi, 6, STRICT_MARGIN), xi[0] >= prior.m_lower[i], xi[0] <= prior.m_upper[i],
                xi[1:4] >= prior.mc_lower[i], xi[1:4] <= prior.mc_upper[i]]

    return _fit("CLS-2", ls, K, prior, reg.gamma_2, link, solver)


def cls3(ls: LSData, K: np.ndarray, prior: Prior, reg: Regularisation = Regularisation(),
         solver: str = "clarabel") -> Estimate:
    """CLS-3 (Eq. 2.55-2.58): data fit + ``gamma_r ||pi - pi_CAD||^2`` s.t. E_i > 0, V_i > 0, tr(E_i Q_i) >= 0."""
    AE = pseudo_inertia_map()

    def link(i, xi):
        return [_psd(AE, xi, 4, STRICT_MARGIN), _psd(com_ellipsoid_map(prior.com_regions[i]), xi, 4, STRICT_MARGIN),
                density_row(prior.link_regions[i]) @ xi >= 0]

    return _fit("CLS-3", ls, K, prior, reg.gamma_r, link, solver)
