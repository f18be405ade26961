"""The identified model: rigid links plus joint-side terms, and its base parameters.

The parameter vector of a run is ``pi = [pi_links; phi]``: the (10 n,) link parameters of Eq. (2.42)
(thesis order, link frames) followed by the (k n,) joint-side parameters of
:mod:`jaxclutter.dynamics.friction` (``k = len(terms)`` of viscous, Coulomb with a stated smooth-sign
width, constant offset, rotor inertia, per joint). The torque is

    tau = Y_full(q, qd, qdd) pi_links + Y_joint(qd, qdd) phi = Y(q, qd, qdd) pi      (:func:`model_regressor`)

Base parameters of the extended model (:func:`extend_base`). The rigid-body part comes from
:func:`jaxclutter.dynamics.base_parameters` (Gautier's numerical QR); the joint columns are then
checked, in order, against the span of the rigid base columns and the joint columns kept before
them, on random states: a joint column inside that span (the rotor inertia of a first joint whose
axis is fixed in the world: its column is that of the link inertia about the same axis) is merged
into the base parameters it depends on (``pi_b = K pi``), the others become base parameters of their
own. With no joint terms the result is the rigid-body base parameters unchanged.

Which base parameters a *given trajectory* can identify is another question (its excitation), answered
by :func:`trajectory_identifiability` on that trajectory's data.
"""

from __future__ import annotations

import dataclasses

import jax.numpy as jnp
import numpy as np

from jaxclutter.dynamics import regressor
from jaxclutter.dynamics.friction import JOINT_TERMS, TERM_SYMBOLS, check_terms, joint_regressor, term_names

# Default smooth-sign width of the Coulomb term [rad/s].
COULOMB_WIDTH = 0.05
# Rank tolerance of the joint-column check, relative to the largest |R_jj| (float64, unit-scale columns).
JOINT_RTOL = 1e-8
# Coefficients below this are rounding noise of the least squares (as in the rigid-body base parameters).
COEF_TOL = 1e-9


@dataclasses.dataclass(frozen=True)
class JointModel:
    """Which joint-side terms the model has (hashable: a static argument of the jitted regressor).

    Attributes:
      terms: subset of :data:`~jaxclutter.dynamics.friction.JOINT_TERMS`, canonical order.
      width: smooth-sign width of the Coulomb term [rad/s].
    """

    terms: tuple[str, ...] = ()
    width: float = COULOMB_WIDTH

    def __post_init__(self):
        object.__setattr__(self, "terms", check_terms(self.terms))
        if not float(self.width) > 0:
            raise ValueError(f"coulomb width must be > 0 [rad/s], got {self.width}")
        object.__setattr__(self, "width", float(self.width))

    @property
    def k(self) -> int:
        """Parameters per joint."""
        return len(self.terms)

    def index(self, term: str) -> int:
        """Position of ``term`` among the chosen terms (ValueError if the model lacks it)."""
        if term not in self.terms:
            raise ValueError(f"the model has no {term!r} term (terms: {self.terms})")
        return self.terms.index(term)


def model_regressor(robot, joint: JointModel, q, qd, qdd):
    """(n, 10 n + k n) regressor of links and joint-side terms (module docstring). Pure, single-instance."""
    Y = regressor(robot, q, qd, qdd)
    if joint.k == 0:
        return Y
    return jnp.concatenate([Y, joint_regressor(qd, qdd, joint.terms, joint.width).astype(Y.dtype)], axis=1)


def split(pi, n: int, k: int) -> tuple[np.ndarray, np.ndarray]:
    """(links (n, 10), phi (n, k)) of a (10 n + k n,) vector."""
    pi = np.asarray(pi, float).reshape(-1)
    if pi.shape[0] != (10 + k) * n:
        raise ValueError(f"parameter vector must have {(10 + k) * n} entries (n = {n}, k = {k}), got {pi.shape[0]}")
    return pi[: 10 * n].reshape(n, 10), pi[10 * n:].reshape(n, k)


def join(links, phi) -> np.ndarray:
    """(10 n + k n,) vector of link parameters (n, 10) and joint parameters (n, k)."""
    return np.concatenate([np.asarray(links, float).reshape(-1), np.asarray(phi, float).reshape(-1)])


@dataclasses.dataclass(frozen=True)
class ExtendedBase:
    """Base parameters of the model with joint terms (module docstring); the rigid-body attributes of
    :class:`jaxclutter.dynamics.BaseParameters` with the same names and meaning, over ``p = (10 + k) n``.

    Attributes:
      rigid: the rigid-body base parameters. joint: the joint model.
      n_b: number of base parameters. base_idx: (n_b,) columns of ``pi`` kept as base.
      K: (n_b, p) with ``pi_b = K pi`` and ``Y == Y[:, base_idx] @ K``.
      names: (p) parameter names. labels, numeric: (n_b) name and numeric expression of each base parameter.
      merged: joint parameters merged into other base parameters (their names).
    """

    rigid: object
    joint: JointModel
    n_b: int
    base_idx: np.ndarray
    K: np.ndarray
    names: list[str]
    labels: list[str]
    numeric: list[str]
    merged: list[str]

    @property
    def n_combinations(self) -> int:
        return sum(lab.startswith("beta") or "+" in lab for lab in self.labels)

    @property
    def joint_base(self) -> list[int]:
        """Positions in ``pi_b`` of the base parameters that are joint terms of their own."""
        p_links = self.rigid.K.shape[1]
        return [k for k, j in enumerate(self.base_idx) if j >= p_links]

    def pi_b(self, pi) -> np.ndarray:
        return self.K @ np.asarray(pi, float).reshape(-1)


def _random_states(robot, n_samples: int, seed: int):
    from jaxclutter.identification.validation import sample_configurations

    rng = np.random.default_rng(seed)
    q = sample_configurations(robot, n_samples, seed)
    return q, rng.normal(size=q.shape), rng.normal(size=q.shape)


def extend_base(bp, robot, joint: JointModel, n_samples: int = 400, seed: int = 0) -> ExtendedBase:
    """The base parameters of links + joint terms from the rigid-body ones ``bp`` (module docstring).

    Args:
      bp: :class:`jaxclutter.dynamics.BaseParameters` of ``robot``. robot: concrete float64 robot.
      joint: the joint model. n_samples, seed: random states of the joint-column check
        (q uniform in the joint range, qd and qdd standard normal: speeds of order 1 rad/s, where the
        smooth sign is far from linear for any width below about 1 rad/s).
    """
    n = robot.n
    p_links = 10 * n
    names = list(bp.names) + term_names(n, joint.terms)
    if joint.k == 0:
        return ExtendedBase(bp, joint, int(bp.n_b), np.asarray(bp.base_idx), np.asarray(bp.K), names,
                            list(bp.labels), list(bp.numeric), [])
    import scipy.linalg

    from jaxclutter.identification.regressors import stacked_regressor

    q, qd, qdd = _random_states(robot, n_samples, seed)
    W = stacked_regressor(robot, q, qd, qdd, joint=joint)
    Wb = W[:, np.asarray(bp.base_idx)]
    Wj = W[:, p_links:]
    cols = np.column_stack([Wb, Wj])
    R = scipy.linalg.qr(cols / np.maximum(np.linalg.norm(cols, axis=0), 1e-300), mode="r")[0]
    d = np.abs(np.diag(R))
    tol = JOINT_RTOL * d.max()
    if np.any(d[: bp.n_b] <= tol):
        raise RuntimeError("extend_base: the rigid base columns are not independent on the sampled states")
    keep_j = np.nonzero(d[bp.n_b:] > tol)[0]
    drop_j = np.nonzero(d[bp.n_b:] <= tol)[0]
    kept = np.column_stack([Wb, Wj[:, keep_j]])
    n_b = kept.shape[1]
    K = np.zeros((n_b, W.shape[1]))
    K[: bp.n_b, :p_links] = bp.K
    K[bp.n_b + np.arange(keep_j.size), p_links + keep_j] = 1.0
    labels, numeric = list(bp.labels), list(bp.numeric)
    jnames = term_names(n, joint.terms)
    labels += [jnames[j] for j in keep_j]
    numeric += [jnames[j] for j in keep_j]
    merged = []
    if drop_j.size:
        beta = np.linalg.lstsq(kept, Wj[:, drop_j], rcond=None)[0]
        beta[np.abs(beta) < COEF_TOL] = 0.0
        resid = np.linalg.norm(kept @ beta - Wj[:, drop_j]) / max(np.linalg.norm(Wj[:, drop_j]), 1e-300)
        if resid > 1e-6:
            raise RuntimeError(f"extend_base: a dependent joint column is not reproduced (relative residual {resid:.2g})")
        for c, j in enumerate(drop_j):
            K[:, p_links + j] = beta[:, c]
            merged.append(jnames[j])
            for k in np.nonzero(beta[:, c])[0]:
                coef = beta[k, c]
                term = jnames[j] if abs(coef - 1) < 1e-9 else f"{coef:.6g} {jnames[j]}"
                numeric[k] = f"{numeric[k]} + {term}"
                if not labels[k].startswith("beta"):
                    labels[k] = f"{labels[k]} + {jnames[j]}"
    base_idx = np.concatenate([np.asarray(bp.base_idx), p_links + keep_j])
    return ExtendedBase(bp, joint, int(n_b), base_idx, K, names, labels, numeric, merged)


def trajectory_identifiability(ls, bp: ExtendedBase, pi_b=None, rtol: float = 1e-6) -> dict:
    """Which base parameters one trajectory's data identify.

    On the data's triangular form ``R`` (:class:`~jaxclutter.identification.regressors.LSData`), the base
    columns ``R[:, base_idx]`` (same Gram matrix as the stacked base regressor) are scaled to unit norm
    and decomposed by a pivoted QR: a column whose pivot falls below ``rtol`` times the largest is not
    identifiable on this trajectory (it is, within ``rtol``, a combination of the others here).

    Args:
      ls: the trajectory's data. bp: the model's base parameters. pi_b: (n_b,) an estimate, for the
        relative standard deviations of Eq. (2.60). rtol: rank tolerance.

    Returns:
      ``{"identifiable": [bool] (n_b), "not_identifiable": [labels], "scaled_cond": float,
      "joint_terms": {label: {"identifiable", "std", "rel_std"}}}`` (joint terms of their own only;
      ``std``/``rel_std`` None without ``pi_b``).
    """
    import scipy.linalg

    from jaxclutter.identification.validation import base_std

    Rb = ls.R[:, np.asarray(bp.base_idx)]
    norms = np.linalg.norm(Rb, axis=0)
    ok_norm = norms > 0
    Rs = Rb / np.where(ok_norm, norms, 1.0)
    _, Rq, perm = scipy.linalg.qr(Rs, mode="economic", pivoting=True)
    d = np.abs(np.diag(Rq))
    good = np.zeros(bp.n_b, bool)
    good[perm[d > rtol * d.max()]] = True
    good &= ok_norm
    sv = np.linalg.svd(Rs, compute_uv=False)
    std = base_std(ls, pi_b, bp.base_idx) if pi_b is not None else None
    joint = {}
    for k in bp.joint_base:
        entry = {"identifiable": bool(good[k]), "std": None, "rel_std": None}
        if std is not None:
            entry["std"] = float(std[k])
            entry["rel_std"] = float(std[k] / abs(pi_b[k])) if pi_b[k] != 0 else None
        joint[bp.labels[k]] = entry
    return {"identifiable": good.tolist(), "not_identifiable": [bp.labels[k] for k in np.nonzero(~good)[0]],
            "scaled_cond": float(sv[0] / sv[-1]) if sv[-1] > 0 else float("inf"), "joint_terms": joint}


__all__ = ["COULOMB_WIDTH", "JOINT_TERMS", "TERM_SYMBOLS", "JointModel", "ExtendedBase", "model_regressor",
           "extend_base", "trajectory_identifiability", "split", "join"]
