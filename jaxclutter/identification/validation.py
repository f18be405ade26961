"""Validation of an estimate (thesis Sec. 2.1.8): torque errors, standard deviations, M(q) > 0 sampling.

* :func:`errors`: ``varsigma = sqrt(chi^2) / N_s`` and ``varsigma_r = sqrt(chi^2) / ||tau_bar||``
  (Eq. 2.59), chi^2 from the triangular form of the data set at hand.
* :func:`base_std`: ``H = sigma^2 (Y_b^T Y_b)^-1`` with ``sigma^2 = chi^2 / (N_rows - n_b)`` (Eq. 2.60),
  on the base representation for every method (the full estimates through ``pi_b = K pi_full``).
* :func:`predicted_torques` and :func:`joint_errors`: the torques an estimate predicts on a data set
  (``jax.vmap`` of :func:`jaxclutter.dynamics.rnea`; :func:`model_torques` adds the joint-side terms of
  :mod:`jaxclutter.dynamics.friction`) and their error joint by joint (the measured vs predicted
  curves of Figs. 2.6-2.10).
* :func:`pd_fraction`: the share of sampled configurations with ``M(q)`` positive definite
  (``jax.vmap`` of :func:`jaxclutter.dynamics.mass_matrix`, jitted here at the edge). ``M(q)`` depends
  on the parameters only through ``pi_b``, so ULS is tested with :func:`full_from_base` (the base
  values in the base columns, zeros elsewhere), which has the same ``pi_b`` (and the same torques).
  Rotor inertias (the ``armature`` joint term) add ``diag(Ia)`` to ``M(q)``.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from jaxclutter.dynamics import mass_matrix, rnea
from jaxclutter.dynamics.friction import joint_torques
from jaxclutter.identification.regressors import LSData

# Smallest eigenvalue of M(q) counted as positive definite [kg m^2] (float64 round-off of M ~ 1e-15).
PD_TOL = 0.0


def errors(ls: LSData, pi_b: np.ndarray, base_idx) -> dict[str, float]:
    """``{"chi2", "error", "error_rel"}``: Eq. (2.59) for base parameters on a data set."""
    Rb = ls.R[:, np.asarray(base_idx)]
    r = ls.z - Rb @ np.asarray(pi_b, float)
    chi2 = float(r @ r + max(ls.tau_sq - float(ls.z @ ls.z), 0.0))
    return {"chi2": chi2, "error": float(np.sqrt(chi2) / ls.n_samples),
            "error_rel": float(np.sqrt(chi2) / np.sqrt(ls.tau_sq))}


def base_std(ls: LSData, pi_b: np.ndarray, base_idx) -> np.ndarray:
    """(n_b,) standard deviations of the base parameters, Eq. (2.60), on the data set ``ls``."""
    Rb = ls.R[:, np.asarray(base_idx)]
    chi2 = errors(ls, pi_b, base_idx)["chi2"]
    nu = ls.n_rows - Rb.shape[1]
    if nu <= 0:
        raise ValueError(f"Eq. 2.60 needs more rows than base parameters (rows {ls.n_rows}, n_b {Rb.shape[1]})")
    Rinv = np.linalg.pinv(Rb)  # (Y_b^T Y_b)^-1 = R_b^-1 R_b^-T
    return np.sqrt(chi2 / nu * np.sum(Rinv**2, axis=1))


def full_from_base(pi_b: np.ndarray, base_idx, n: int, k: int = 0):
    """Parameters with ``K pi == pi_b`` (base columns = pi_b, others 0): (n, 10) links, and with
    ``k > 0`` joint-side terms per joint the pair ((n, 10), (n, k))."""
    P = np.zeros((10 + k) * n)
    P[np.asarray(base_idx)] = pi_b
    if k == 0:
        return P.reshape(n, 10)
    return P[: 10 * n].reshape(n, 10), P[10 * n:].reshape(n, k)


def sample_configurations(robot, n_samples: int, seed: int) -> np.ndarray:
    """(n_samples, n) q uniform over the full joint range (limits, or [-pi, pi] for continuous joints)."""
    from jaxclutter.identification.trajectories import position_range

    lo, hi = position_range(robot)
    return np.random.default_rng(seed).uniform(lo, hi, size=(n_samples, robot.n))


_batched_rnea = jax.vmap(rnea, in_axes=(None, None, 0, 0, 0))


def predicted_torques(robot, pi_full: np.ndarray, q, qd, qdd) -> np.ndarray:
    """(T, n) rigid-body torques ``Y(q, qd, qdd) pi_full`` of samples (T, n) each, float64 [N m]."""
    with jax.enable_x64(True):
        P = jnp.asarray(np.asarray(pi_full, float).reshape(-1))
        return np.asarray(jax.jit(_batched_rnea)(robot, P, *(jnp.asarray(np.asarray(x, float)) for x in (q, qd, qdd))))


_batched_joint_torques = jax.vmap(joint_torques, in_axes=(None, 0, 0, None, None))


def model_torques(robot, pi_full: np.ndarray, q, qd, qdd, joint=None, pi_joint=None) -> np.ndarray:
    """(T, n) torques of the identified model: rigid bodies (:func:`predicted_torques`) plus the
    joint-side terms ``pi_joint`` (n, k) of ``joint`` (a :class:`~jaxclutter.identification.model.JointModel`;
    None: rigid bodies only) [N m]."""
    tau = predicted_torques(robot, pi_full, q, qd, qdd)
    if joint is None or joint.k == 0:
        return tau
    with jax.enable_x64(True):
        f = jax.jit(_batched_joint_torques, static_argnums=(3, 4))
        return tau + np.asarray(f(jnp.asarray(np.asarray(pi_joint, float)), jnp.asarray(np.asarray(qd, float)),
                                  jnp.asarray(np.asarray(qdd, float)), joint.terms, joint.width))


def joint_errors(tau: np.ndarray, tau_hat: np.ndarray) -> dict[str, list[float]]:
    """Per joint: ``{"rms": sqrt(mean (tau_j - tau_hat_j)^2) [N m], "error_rel": ||tau_j - tau_hat_j|| / ||tau_j||}``
    for measured and predicted torques (T, n); Eq. (2.59)'s relative error restricted to one joint."""
    tau, tau_hat = np.asarray(tau, float), np.asarray(tau_hat, float)
    if tau.shape != tau_hat.shape or tau.ndim != 2:
        raise ValueError(f"tau and tau_hat must both have shape (T, n), got {tau.shape} and {tau_hat.shape}")
    r = tau - tau_hat
    return {"rms": np.sqrt(np.mean(r**2, axis=0)).tolist(),
            "error_rel": (np.linalg.norm(r, axis=0) / np.linalg.norm(tau, axis=0)).tolist()}


_batched_mass_matrix = jax.vmap(mass_matrix, in_axes=(None, None, 0))


def min_mass_eigenvalues(robot, pi_full: np.ndarray, q: np.ndarray, armature=None) -> np.ndarray:
    """(B,) smallest eigenvalue of ``M(q) + diag(armature)`` at each of the configurations q (B, n)
    [kg m^2] (``armature`` (n,) rotor inertias, None: none)."""
    with jax.enable_x64(True):
        M = jax.jit(_batched_mass_matrix)(robot, jnp.asarray(np.asarray(pi_full, float).reshape(-1)),
                                          jnp.asarray(q, jnp.float64))
        if armature is not None:
            M = M + jnp.diag(jnp.asarray(np.asarray(armature, float)))
        return np.asarray(jnp.linalg.eigvalsh(M)[:, 0])


def pd_summary(min_eig: np.ndarray) -> dict[str, float]:
    """``{"fraction", "min", "median"}`` of the smallest eigenvalues (B,) of M(q): the share with M(q) > 0."""
    lam = np.asarray(min_eig, float)
    return {"fraction": float(np.mean(lam > PD_TOL)), "min": float(lam.min()), "median": float(np.median(lam))}


def pd_fraction(robot, pi_full: np.ndarray, q: np.ndarray) -> tuple[float, float]:
    """(fraction of q with M(q) > 0, smallest eigenvalue seen [kg m^2])."""
    s = pd_summary(min_mass_eigenvalues(robot, pi_full, q))
    return s["fraction"], s["min"]
