"""Base (identifiable) parameters by Gautier's numerical QR procedure (thesis Sec. 2.1.4, 2.1.7).

Host-side: samples random (q, qd, qdd), stacks the full regressor ``W`` (N n, 10 n) in float64
(compiled and vmapped here, at the named host edge :func:`sample_regressor_jit`), and

1. takes a QR decomposition of ``W`` with column pivoting; the rank ``n_b`` counts the
   ``|R_jj| > rtol * max |R_jj|`` (the tolerance and the diagonal are reported);
2. picks the base columns readably: an un-pivoted QR of ``W`` with the columns in a preference order
   (inertia entries first, then first moments, then masses; links in order) keeps the columns that are
   independent of the ones before them, the same ``n_b`` of them (checked against step 1), so the
   masses end up inside the linear combinations as in the thesis's Table 2.3;
3. writes every other column as a combination of the base ones, ``W_dep = W_base beta``, so that
   ``Y_full pi_full = Y_b pi_b`` with ``Y_b = Y_full[:, base_idx]`` and ``pi_b = K pi_full``,
   ``K = [I beta]`` (permuted back).

The groups of Table 2.2: a parameter whose column is zero is *not identifiable*; a base parameter that
is alone in its row of K (and in its column) is *identifiable alone*; every other one is
*identifiable in linear combination*. Coefficients are shown as numbers and, where they match a
product of at most two DH lengths, by name (``d_3^2``, ``-d_3 d_4``).
"""

from __future__ import annotations

import dataclasses
import itertools

import jax
import jax.numpy as jnp
import numpy as np

from jaxclutter.dynamics.inertia import full_param_names
from jaxclutter.dynamics.regressor import regressor
from jaxclutter.robot import Robot
from jaxclutter.utils.report import markdown_table

NOT_IDENTIFIABLE, ALONE, COMBINATION = 0, 1, 2
GROUP_NAMES = {NOT_IDENTIFIABLE: "not identifiable", ALONE: "identifiable alone",
               COMBINATION: "identifiable in linear combination"}
# Coefficients below this (relative to 1, the lead's coefficient) are rounding noise of the least squares.
COEF_TOL = 1e-9
# Relative tolerance for naming a coefficient as a product of DH lengths.
NAME_RTOL = 1e-6
# Displayed base-parameter values below this are shown as 0 (the URDF->DH rotation leaves ~1e-17).
VALUE_ZERO = 1e-12


@dataclasses.dataclass(frozen=True)
class BaseParameters:
    """Result of :func:`base_parameters` (host-side NumPy).

    Attributes:
      n_b: number of base parameters.
      rtol: tolerance relative to the largest |R_jj|; tol: the absolute threshold ``rtol * max|R_jj|``.
      r_diag: (10 n,) |R_jj| of the pivoted QR, in pivot order (the rank gap is at index n_b).
      qr_perm: (10 n,) column permutation of the pivoted QR.
      base_idx: (n_b,) columns of ``pi_full`` kept as base (the leads of the combinations).
      perm: (10 n,) ``base_idx`` followed by the other columns.
      K: (n_b, 10 n) with ``pi_b = K @ pi_full`` and ``Y_full == Y_full[:, base_idx] @ K``.
      groups: (10 n,) NOT_IDENTIFIABLE / ALONE / COMBINATION per parameter (Table 2.2).
      names: (10 n) parameter names (``l_2xx``, ``mc_3y``, ``m_4``).
      labels: (n_b) name of each base parameter: ``beta_k`` for combinations, else the parameter name.
      symbolic: (n_b) readable expressions with DH lengths by name; numeric: the same with numbers.
      n_samples: number of random samples behind W.
    """

    n_b: int
    rtol: float
    tol: float
    r_diag: np.ndarray
    qr_perm: np.ndarray
    base_idx: np.ndarray
    perm: np.ndarray
    K: np.ndarray
    groups: np.ndarray
    names: list[str]
    labels: list[str]
    symbolic: list[str]
    numeric: list[str]
    n_samples: int

    def pi_b(self, pi_full) -> np.ndarray:
        """(n_b,) base parameters of a (10 n,) full vector."""
        return self.K @ np.asarray(pi_full)

    def base_regressor(self, Y_full):
        """``Y_b`` (..., n, n_b): the base columns of ``Y_full`` (..., n, 10 n); works on jax arrays."""
        return Y_full[..., self.base_idx]

    @property
    def n_combinations(self) -> int:
        return sum(lab.startswith("beta") for lab in self.labels)


_batched_regressor = jax.vmap(regressor, in_axes=(None, 0, 0, 0))


def _preference_order(n: int) -> np.ndarray:
    """Column order for the readable choice: inertia entries, then first moments, then masses."""
    idx = lambda ks: [10 * i + k for i in range(n) for k in ks]  # noqa: E731
    return np.array(idx(range(4, 10)) + idx((1, 2, 3)) + idx((0,)))


def random_states(key: jax.Array, n: int, n_samples: int) -> tuple[jax.Array, jax.Array, jax.Array]:
    """The random states of :func:`sample_regressor_jit`: q ~ U[-pi, pi], qd, qdd ~ N(0, 1), each
    (n_samples, n) float64 (call inside ``jax.enable_x64``)."""
    k_q, k_qd, k_qdd = jax.random.split(key, 3)
    shape = (n_samples, n)
    q = jax.random.uniform(k_q, shape, jnp.float64, -jnp.pi, jnp.pi)
    return q, jax.random.normal(k_qd, shape, jnp.float64), jax.random.normal(k_qdd, shape, jnp.float64)


def sample_regressor_jit(robot: Robot, key: jax.Array, n_samples: int) -> np.ndarray:
    """Host edge (the dynamics package's one ``jax.jit``): the stacked float64 regressor at random states.

    Args:
      robot: the chain. key: PRNG key. n_samples: number of random states (:func:`random_states`).

    Returns:
      W: (n_samples n, 10 n) ``jit(vmap(regressor))`` of the states, rows stacked.
    """
    with jax.enable_x64(True):
        r = robot.astype(jnp.float64)
        q, qd, qdd = random_states(key, robot.n, n_samples)
        Y = jax.jit(_batched_regressor)(r, q, qd, qdd)  # same function object: compiled once per robot shape
        return np.asarray(Y).reshape(-1, 10 * robot.n)


def _named_lengths(robot: Robot) -> list[tuple[str, float]]:
    """Lengths that coefficients are named by: the DH ``d_i``, ``a_i`` of a robot built from a DH
    table, else the joint-origin translations ``x_i``, ``y_i``, ``z_i`` (of ``T_parent_joint[i - 1]``)."""
    if robot.dh is not None:
        named = [("d", robot.dh.d), ("a", robot.dh.a)]
    else:
        t = np.asarray(robot.T_parent_joint, float)[:, :3, 3]
        named = [(c, t[:, k]) for k, c in enumerate("xyz")]
    out = []
    for sym, arr in named:
        for i, v in enumerate(np.asarray(arr, float)):
            if abs(v) > 1e-12:
                out.append((f"{sym}_{i + 1}", float(v)))
    return out


def _name_coefficient(c: float, lengths: list[tuple[str, float]]) -> str | None:
    """Signed symbolic form (``"+"``, ``"-"``, ``"- d_3"``, ``"+ d_3^2"``) of c, or None."""
    cands: list[tuple[str, float]] = [("", 1.0)]
    cands += lengths
    cands += [(f"{a}^2", va * va) for a, va in lengths]
    cands += [(f"{a} {b}", va * vb) for (a, va), (b, vb) in itertools.combinations(lengths, 2)]
    cands += [(f"2 {name}", 2 * v) for name, v in cands[1:]]
    for name, v in cands:
        for sign in (1.0, -1.0):
            if abs(c - sign * v) <= NAME_RTOL * abs(v):
                return ("+" if sign > 0 else "-") + (f" {name}" if name else "")
    return None


def _expressions(K_row: np.ndarray, lead: int, names: list[str], lengths) -> tuple[str, str]:
    """Readable symbolic and numeric forms of one base parameter, terms with equal coefficients grouped."""
    terms = [(j, float(K_row[j])) for j in np.nonzero(K_row)[0]]
    terms.sort(key=lambda t: (t[0] != lead, 0 if abs(abs(t[1]) - 1) < NAME_RTOL else 1, t[0]))
    sym_groups: dict[str, list[str]] = {}
    num_groups: dict[str, list[str]] = {}
    for j, c in terms:
        key = _name_coefficient(c, lengths) or f"{'+' if c > 0 else '-'} {abs(c):.6g}"
        sym_groups.setdefault(key, []).append(names[j])
        num_groups.setdefault(f"{'+' if c > 0 else '-'} {abs(c):.6g}" if abs(abs(c) - 1) > NAME_RTOL
                              else ("+" if c > 0 else "-"), []).append(names[j])

    def render(groups: dict[str, list[str]]) -> str:
        parts = []
        for key, members in groups.items():
            sign, _, coef = key.partition(" ")
            if coef:
                body = f"{coef} ({' + '.join(members)})" if len(members) > 1 else f"{coef} {members[0]}"
                parts.append(f"{sign} {body}")
            else:
                parts.extend(f"{sign} {m}" for m in members)
        s = " ".join(parts)
        return s[2:] if s.startswith("+ ") else "-" + s[2:]

    return render(sym_groups), render(num_groups)


def base_parameters(robot: Robot, key: jax.Array, n_samples: int = 1000, rtol: float = 1e-8, *,
                    W: np.ndarray | None = None) -> BaseParameters:
    """Base parameters of the rigid-body model by Gautier's numerical QR (module docstring).

    Args:
      robot: a concrete float64 robot (its ``inertial`` is not used).
      key: PRNG key for the random samples (same key, same result); unused when ``W`` is given.
      n_samples: random (q, qd, qdd) samples; W has ``n_samples * n`` rows.
      rtol: rank tolerance relative to the largest |R_jj| of the pivoted QR (float64 regressor).
      W: (rows, 10 n) a stacked regressor to use instead of sampling one (``key`` is then unused).

    Returns:
      :class:`BaseParameters`.

    Raises:
      ValueError: for a robot that is not float64, ``n_samples < 10`` (too few rows) or ``rtol`` not
        in (0, 1).
      RuntimeError: if the readable selection does not reproduce the pivoted rank (ill-conditioned
        samples; use more of them).
    """
    n = robot.n
    if robot.dtype != np.float64:
        raise ValueError(
            f"robot must be float64 for base_parameters (got {robot.dtype}): rounding DH values to float32 "
            "(cos(pi/2) = -4e-8) couples parameters weakly and blurs the rank gap; build it with "
            "`with jax.enable_x64(True): robot = robots.jaco2(jnp.float64)`"
        )
    import scipy.linalg  # not at module level: robots.jaco2() imports this package (scipy: +0.18 s)

    if W is None and n_samples * n < 10 * n:
        raise ValueError(f"n_samples must be at least 10 (W needs >= 10 n rows), got {n_samples}")
    if not 0.0 < rtol < 1.0:
        raise ValueError(f"rtol must be in (0, 1), got {rtol}")
    if W is None:
        W = sample_regressor_jit(robot, key, n_samples)
    elif np.shape(W)[1:] != (10 * n,) or np.shape(W)[0] < 10 * n:
        raise ValueError(f"W must have shape (rows, {10 * n}) with rows >= {10 * n}, got {np.shape(W)}")
    else:
        n_samples = np.shape(W)[0] // n
    W = np.asarray(W, np.float64)
    names = full_param_names(n)

    _, R, qr_perm = scipy.linalg.qr(W, mode="economic", pivoting=True)
    r_diag = np.abs(np.diag(R))
    tol = rtol * r_diag[0]
    n_b = int(np.sum(r_diag > tol))

    order = _preference_order(n)
    R2 = scipy.linalg.qr(W[:, order], mode="r")[0]
    indep = np.abs(np.diag(R2)) > tol
    base_idx = np.sort(order[indep])
    if base_idx.size != n_b:
        raise RuntimeError(
            f"base_parameters: pivoted QR gives rank {n_b} but the ordered selection {base_idx.size}; "
            f"increase n_samples (got {n_samples})"
        )
    dep_idx = np.setdiff1d(np.arange(10 * n), base_idx)
    W_b = W[:, base_idx]
    beta = np.linalg.lstsq(W_b, W[:, dep_idx], rcond=None)[0]
    beta[np.abs(beta) < COEF_TOL] = 0.0
    K = np.zeros((n_b, 10 * n))
    K[np.arange(n_b), base_idx] = 1.0
    K[:, dep_idx] = beta

    col_norm = np.linalg.norm(W, axis=0)
    groups = np.full(10 * n, COMBINATION)
    groups[col_norm <= tol] = NOT_IDENTIFIABLE
    nnz_row = (K != 0).sum(axis=1)
    nnz_col = (K != 0).sum(axis=0)
    for k, j in enumerate(base_idx):
        if nnz_row[k] == 1 and nnz_col[j] == 1:
            groups[j] = ALONE
    if np.any(groups[base_idx] == NOT_IDENTIFIABLE):
        raise RuntimeError("base_parameters: a base column has zero norm (inconsistent tolerance)")

    lengths = _named_lengths(robot)
    combos = [k for k in range(n_b) if nnz_row[k] > 1]
    singles = [k for k in range(n_b) if nnz_row[k] == 1]
    # Report combinations first (beta_1..), then the single parameters, each in pi_full order.
    ordering = combos + singles
    labels, symbolic, numeric = [], [], []
    for rank, k in enumerate(ordering):
        s, v = _expressions(K[k], int(base_idx[k]), names, lengths)
        labels.append(f"beta_{rank + 1}" if nnz_row[k] > 1 else names[base_idx[k]])
        symbolic.append(s)
        numeric.append(v)
    ordering = np.array(ordering, int)
    return BaseParameters(
        n_b=n_b, rtol=rtol, tol=float(tol), r_diag=r_diag, qr_perm=qr_perm,
        base_idx=base_idx[ordering], perm=np.concatenate([base_idx[ordering], dep_idx]), K=K[ordering],
        groups=groups, names=names, labels=labels, symbolic=symbolic, numeric=numeric, n_samples=n_samples,
    )


def identifiability_table(bp: BaseParameters, n: int) -> str:
    """Markdown analogue of thesis Table 2.2: rows parameters, columns links.

    Cells: ``I`` identifiable alone, ``C`` identifiable in linear combination, ``-`` not identifiable.
    """
    sym = {NOT_IDENTIFIABLE: "-", ALONE: "I", COMBINATION: "C"}
    from jaxclutter.dynamics.inertia import PARAM_NAMES

    g = bp.groups.reshape(n, 10)
    table = markdown_table(["param", *(str(i + 1) for i in range(n))],
                           [[pname, *(sym[int(g[i, k])] for i in range(n))] for k, pname in enumerate(PARAM_NAMES)])
    counts = {name: int(np.sum(bp.groups == code)) for code, name in GROUP_NAMES.items()}
    return (table + "\n\nI = identifiable alone, C = identifiable in linear combination, - = not identifiable. "
            + ", ".join(f"{v} {k}" for k, v in counts.items()) + ".")


def combinations_table(bp: BaseParameters, values: np.ndarray | None = None) -> str:
    """Markdown analogue of thesis Table 2.3 (and the CAD column of Table 2.4 when ``values`` given).

    Args:
      bp: the base parameters. values: optional (n_b,) values of ``pi_b`` (e.g. of the CAD model).
    """
    header = ["base parameter", "combination", "with numbers"]
    rows = [[lab, s, v] for lab, s, v in zip(bp.labels, bp.symbolic, bp.numeric)]
    if values is not None:
        header.append("value")
        for k, row in enumerate(rows):
            row.append(0.0 if abs(values[k]) < VALUE_ZERO else float(values[k]))  # rounding noise of the frame change
    return markdown_table(header, rows, fmt=[str, str, str, ".6g"][:len(header)])
