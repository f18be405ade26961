"""Solver-free CLS-3: physically consistent by construction through a log-Cholesky pseudo-inertia.

Beyond the thesis (after Rucker and Wensing's log-Cholesky parametrisation). Per link, 10 unconstrained
numbers ``theta_i`` give an upper-triangular ``U_i`` with diagonal ``exp(theta_i[:4])`` and the strict
upper triangle ``theta_i[4:]``; the pseudo-inertia ``E_i = U_i U_i^T`` (Eq. 2.48) is positive definite
for every ``theta``, so Eq. (2.45) and (2.47) hold by construction. The two region constraints of
CLS-3 (COM in E_i, Eq. 2.50; mass in S_i, Eq. 2.58) are not implied and enter as quadratic penalties
on their violation, so the output is checked like every other (``constraints.check_constraints``).

The loss is CLS-3's objective on the triangular data form (``||z - R pi||^2 / n_rows +
gamma_r ||pi - pi_CAD||^2``) plus the penalties; L-BFGS (``optax.lbfgs``) from the CAD parameters,
a fixed number of steps in one ``lax.scan``. Joint-side terms (friction, offset, rotor inertia), when
the model has them, are plain coordinates beside the links' ``theta``; their bounds (friction and
rotor inertia >= 0) enter as the same quadratic penalty. Pure functions; :func:`fit_logchol` jits at the edge.
"""

from __future__ import annotations

import functools
import time

import jax
import jax.numpy as jnp
import numpy as np

from jaxclutter.identification.regressors import LSData

_IU = np.triu_indices(4, 1)
# Weight of the region penalties relative to the mean squared torque [N^2 m^2 per unit^2].
PENALTY = 1e3
# The penalties push the COM level to <= 1 - REGION_MARGIN and tr(E Q) to >= REGION_MARGIN^2, so a
# penalised optimum (which sits a little outside its target) still lies inside the true region.
REGION_MARGIN = 1e-2


def theta_to_pseudo(theta: jax.Array) -> jax.Array:
    """(n, 10) log-Cholesky coordinates -> (n, 4, 4) pseudo-inertias ``U U^T``."""
    n = theta.shape[0]
    U = jnp.zeros((n, 4, 4), theta.dtype)
    U = U.at[:, jnp.arange(4), jnp.arange(4)].set(jnp.exp(theta[:, :4]))
    U = U.at[:, _IU[0], _IU[1]].set(theta[:, 4:])
    return U @ jnp.swapaxes(U, 1, 2)


def pseudo_to_params(E: jax.Array) -> jax.Array:
    """(n, 4, 4) pseudo-inertias -> (n, 10) ``pi_i`` (thesis order)."""
    S = E[:, :3, :3]
    tr = jnp.trace(S, axis1=1, axis2=2)
    L = tr[:, None, None] * jnp.eye(3, dtype=E.dtype) - S
    return jnp.stack([E[:, 3, 3], E[:, 0, 3], E[:, 1, 3], E[:, 2, 3], L[:, 0, 0], L[:, 0, 1], L[:, 0, 2],
                      L[:, 1, 1], L[:, 1, 2], L[:, 2, 2]], axis=1)


def params_to_theta(P: np.ndarray) -> np.ndarray:
    """(n, 10) physically consistent parameters -> (n, 10) log-Cholesky coordinates (NumPy).

    ``E = U U^T`` with U upper triangular: for the reversal ``F``, ``F E F = C C^T`` (Cholesky, C
    lower) and ``U = F C F``.
    """
    from jaxclutter.identification.constraints import pseudo_inertia_map

    A = pseudo_inertia_map()
    F = np.eye(4)[::-1]
    out = []
    for p in np.asarray(P, float):
        E = (A @ p).reshape(4, 4)
        U = F @ np.linalg.cholesky(F @ E @ F) @ F
        out.append(np.concatenate([np.log(np.diag(U)), U[_IU]]))
    return np.stack(out)


def loss(params, Rs, zs, cadv, gamma, Qs, xc, Qh, lo, hi):
    """Scalar loss (module docstring). params: (theta (n, 10), phi (k n,)). Rs, zs: R, z scaled by
    1/sqrt(n_rows). Qs, xc, Qh: (n, 3, 3), (n, 3), (n, 4, 4) COM-ellipsoid shapes, centres and
    link-ellipsoid homogeneous matrices. lo, hi: (k n,) bounds of phi (+-inf: none)."""
    theta, phi = params
    E = theta_to_pseudo(theta)
    P = pseudo_to_params(E)
    pi = jnp.concatenate([P.reshape(-1), phi])
    r = Rs @ pi - zs
    c = P[:, 1:4] / P[:, :1]
    d = c - xc
    com = jnp.einsum("ni,nij,nj->n", d, Qs, d) - (1.0 - REGION_MARGIN)
    dens = jnp.einsum("nij,nji->n", E, Qh) - REGION_MARGIN**2
    pen = jnp.sum(jax.nn.relu(com) ** 2) + jnp.sum(jax.nn.relu(-dens) ** 2)
    pen = pen + jnp.sum(jnp.where(jnp.isfinite(lo), jax.nn.relu(lo - phi), 0.0) ** 2)
    pen = pen + jnp.sum(jnp.where(jnp.isfinite(hi), jax.nn.relu(phi - hi), 0.0) ** 2)
    return r @ r + gamma * jnp.sum((pi - cadv) ** 2) + PENALTY * pen


def _run(theta0, args, steps: int):
    import optax

    opt = optax.lbfgs()
    f = lambda th: loss(th, *args)  # noqa: E731
    vg = optax.value_and_grad_from_state(f)

    def step(carry, _):
        th, state = carry
        value, grad = vg(th, state=state)
        updates, state = opt.update(grad, state, th, value=value, grad=grad, value_fn=f)
        return (optax.apply_updates(th, updates), state), value

    (th, _), values = jax.lax.scan(step, (theta0, opt.init(theta0)), None, length=steps)
    return th, values


@functools.lru_cache(maxsize=1)
def jitted_run():
    """Host edge: ``jax.jit`` of :func:`_run` (compiled on first use, not at import)."""
    return jax.jit(_run, static_argnames="steps")


def fit_logchol(ls: LSData, pi_cad: np.ndarray, com_regions, link_regions, gamma_r: float = 1e-5,
                steps: int = 300, joint_cad=None, joint_lower=None, joint_upper=None) -> tuple[np.ndarray, dict]:
    """Log-Cholesky CLS-3 (module docstring), float64.

    Args:
      ls: data in triangular form. pi_cad: (n, 10) start and regularisation target.
      com_regions, link_regions: n ellipsoids each. gamma_r: regularisation. steps: L-BFGS steps.
      joint_cad, joint_lower, joint_upper: (n, k) start / target and bounds of the joint-side terms
        (None: none; the data's ``R`` must then be (10 n, 10 n)).

    Returns:
      (pi_full (n, 10), info ``{"solve_s", "first_call_s", "loss_first", "loss_last", "steps",
      "pi_joint"}``); ``pi_joint`` (n, k) holds the joint-side terms; ``solve_s`` is the time of a
      compiled run, ``first_call_s`` that of the first call (with the compilation when it is the
      process's first fit of this size).
    """
    P0 = np.asarray(pi_cad, float).reshape(-1, 10)
    n = P0.shape[0]
    phi0 = np.zeros((n, 0)) if joint_cad is None else np.asarray(joint_cad, float).reshape(n, -1)
    k = phi0.shape[1]
    lo = np.full((n, k), -np.inf) if joint_lower is None else np.asarray(joint_lower, float)
    hi = np.full((n, k), np.inf) if joint_upper is None else np.asarray(joint_upper, float)
    if ls.R.shape[0] != (10 + k) * n:
        raise ValueError(f"ls has {ls.R.shape[0]} parameters but the prior {(10 + k) * n} (n = {n}, k = {k})")
    s = 1.0 / np.sqrt(ls.n_rows)
    with jax.enable_x64(True):
        args = (jnp.asarray(s * ls.R), jnp.asarray(s * ls.z), jnp.asarray(np.concatenate([P0.reshape(-1), phi0.reshape(-1)])),
                jnp.asarray(gamma_r, jnp.float64),
                jnp.asarray(np.stack([e.Q_s for e in com_regions])), jnp.asarray(np.stack([e.centre for e in com_regions])),
                jnp.asarray(np.stack([e.homogeneous() for e in link_regions])),
                jnp.asarray(lo.reshape(-1)), jnp.asarray(hi.reshape(-1)))
        x0 = (jnp.asarray(params_to_theta(P0)), jnp.asarray(np.clip(phi0, lo, hi).reshape(-1)))
        t0 = time.perf_counter()
        x, values = jax.block_until_ready(jitted_run()(x0, args, steps=steps))
        t1 = time.perf_counter()
        x, values = jax.block_until_ready(jitted_run()(x0, args, steps=steps))
        t2 = time.perf_counter()
        P = np.asarray(pseudo_to_params(theta_to_pseudo(x[0])))
        phi = np.asarray(x[1]).reshape(n, k)
    values = np.asarray(values)
    return P, {"solve_s": t2 - t1, "first_call_s": t1 - t0, "loss_first": float(values[0]),
               "loss_last": float(values[-1]), "steps": steps, "pi_joint": phi}
