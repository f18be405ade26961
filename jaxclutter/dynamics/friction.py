"""Joint-side torques the rigid-body model leaves out: friction, a constant offset, rotor inertia.

Per joint j (``qd_j`` [rad/s or m/s], ``qdd_j`` [rad/s^2 or m/s^2]), with parameters ``phi_j``:

    tau_joint_j = fv_j qd_j + fc_j tanh(qd_j / width) + off_j + Ia_j qdd_j

* ``viscous`` ``fv`` [N m s/rad]: viscous friction;
* ``coulomb`` ``fc`` [N m]: dry (Coulomb) friction with a smooth sign ``tanh(qd / width)``; ``width``
  [rad/s] is the speed at which the smooth sign reaches tanh(1) = 0.76 of its full value (a
  modelling choice stated by the caller, not identified);
* ``offset`` ``off`` [N m]: a constant torque (torque-sensor or current offset, an unmodelled
  constant load);
* ``armature`` ``Ia`` [kg m^2]: rotor inertia reflected to the joint (``Ia = I_rotor r^2`` for gear
  ratio r), MuJoCo's ``armature``; it adds ``diag(Ia)`` to ``M(q)``.

Every term is linear in its parameter, so the joint-side torques add ``len(terms)`` columns per joint
to the regressor: :func:`joint_regressor` gives them, laid out per joint (``phi = [phi_1, ..., phi_n]``,
``phi_j`` the chosen terms of joint j in the order of :data:`JOINT_TERMS`), block diagonal.
Pure single-instance functions; batch with ``jax.vmap``.
"""

from __future__ import annotations

import jax.numpy as jnp

from jaxclutter.robot import Array

JOINT_TERMS = ("viscous", "coulomb", "offset", "armature")
# Units of each term's parameter (revolute joints; prismatic: N s/m, N, N, kg).
TERM_UNITS = {"viscous": "N m s/rad", "coulomb": "N m", "offset": "N m", "armature": "kg m^2"}
# Short symbols for parameter names (``fv_3``, ``Ia_1``).
TERM_SYMBOLS = {"viscous": "fv", "coulomb": "fc", "offset": "off", "armature": "Ia"}


def check_terms(terms) -> tuple[str, ...]:
    """The terms as a tuple in the canonical order of :data:`JOINT_TERMS` (ValueError naming unknown ones)."""
    terms = tuple(terms)
    bad = [t for t in terms if t not in JOINT_TERMS]
    if bad or len(set(terms)) != len(terms):
        raise ValueError(f"joint terms must be distinct names from {JOINT_TERMS}, got {list(terms)}")
    return tuple(t for t in JOINT_TERMS if t in terms)


def _check(qd, qdd, width):
    qd, qdd = jnp.asarray(qd), jnp.asarray(qdd)
    if qd.ndim != 1 or qd.shape != qdd.shape:
        raise ValueError(f"qd and qdd must both have shape (n,), got {qd.shape} and {qdd.shape}")
    if isinstance(width, (int, float)) and not width > 0:
        raise ValueError(f"width must be > 0 [rad/s], got {width}")
    return qd, qdd


def joint_term_columns(qd: Array, qdd: Array, terms=JOINT_TERMS, width: float = 0.05) -> Array:
    """(n, k) the value of each term per unit parameter: ``[qd, tanh(qd / width), 1, qdd]`` (chosen ``terms``).

    Args:
      qd, qdd: (n,) joint velocities and accelerations. terms: subset of :data:`JOINT_TERMS`.
      width: smooth-sign width of the Coulomb term [rad/s].
    """
    qd, qdd = _check(qd, qdd, width)
    cols = {"viscous": qd, "coulomb": jnp.tanh(qd / width), "offset": jnp.ones_like(qd), "armature": qdd}
    terms = check_terms(terms)
    if not terms:
        return jnp.zeros(qd.shape + (0,), qd.dtype)
    return jnp.stack([cols[t] for t in terms], axis=-1)


def joint_regressor(qd: Array, qdd: Array, terms=JOINT_TERMS, width: float = 0.05) -> Array:
    """(n, k n) regressor of the joint-side torques: ``tau_joint = Y_joint @ phi`` (module docstring).

    Column ``k j + t`` is term ``t`` of joint j; row j has non-zeros only in joint j's block.

    Args:
      qd, qdd: (n,) joint velocities and accelerations. terms: subset of :data:`JOINT_TERMS`
        (canonical order). width: smooth-sign width [rad/s].
    """
    C = joint_term_columns(qd, qdd, terms, width)
    n, k = C.shape
    return (jnp.eye(n, dtype=C.dtype)[:, :, None] * C[None, :, :]).reshape(n, n * k)


def joint_torques(phi: Array, qd: Array, qdd: Array, terms=JOINT_TERMS, width: float = 0.05) -> Array:
    """(n,) joint-side torques ``sum_t phi[j, t] column_t(qd_j, qdd_j)`` [N m].

    Args:
      phi: (n, k) parameters of the chosen terms per joint (units in :data:`TERM_UNITS`).
      qd, qdd: (n,). terms, width: as :func:`joint_regressor`.
    """
    C = joint_term_columns(qd, qdd, terms, width)
    phi = jnp.asarray(phi, C.dtype)
    if phi.shape != C.shape:
        raise ValueError(f"phi must have shape {C.shape} (joints, terms {check_terms(terms)}), got {phi.shape}")
    return jnp.sum(phi * C, axis=-1)


def term_names(n: int, terms=JOINT_TERMS) -> list[str]:
    """(k n) parameter names in regressor order: ``fv_1, fc_1, off_1, Ia_1, fv_2, ...``."""
    terms = check_terms(terms)
    return [f"{TERM_SYMBOLS[t]}_{j + 1}" for j in range(n) for t in terms]
