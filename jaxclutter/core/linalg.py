"""Small dense linear algebra unrolled over static sizes.

Batched tiny solves (``jnp.linalg.solve`` on (B, 6, 6)) go through cuSOLVER/LAPACK batched
kernels that are far slower than the arithmetic they do. For the SPD systems of damped least
squares (m <= 6) an unrolled Cholesky is a few dozen fused element-wise operations.
"""

from __future__ import annotations

import jax.numpy as jnp

from jaxclutter.robot import Array


def cholesky_unrolled(A, min_pivot: float | Array | None = None) -> list[list[Array]]:
    """Lower Cholesky factor of an SPD (m, m) matrix as nested lists of scalars (unrolled).

    ``A`` is an (m, m) array or m rows of m scalars; a scalar may also be a (L,) lane of L
    independent matrices (:mod:`jaxclutter.core.lanes`), since only element-wise arithmetic is
    used. ``min_pivot`` (optional) floors every pivot before its square root, so a positive
    semi-definite matrix whose rounding makes a pivot <= 0 (e.g. ``J J^T`` at a singular
    configuration in float32) gives a finite factor instead of NaN.
    """
    m = len(A)
    L: list[list[Array]] = [[None] * m for _ in range(m)]  # type: ignore[list-item]
    for j in range(m):
        s = A[j][j]
        for k in range(j):
            s = s - L[j][k] * L[j][k]
        if min_pivot is not None:
            s = jnp.maximum(s, min_pivot)
        ljj = jnp.sqrt(s)
        L[j][j] = ljj
        inv = 1.0 / ljj
        for i in range(j + 1, m):
            s = A[i][j]
            for k in range(j):
                s = s - L[i][k] * L[j][k]
            L[i][j] = s * inv
    return L


def solve_unrolled(L: list[list[Array]], b) -> list[Array]:
    """Solves ``L L^T x = b`` given the factor of :func:`cholesky_unrolled`; b has m rows (an (m,) or
    (m, k) array, or m scalars / lanes). Returns the m rows of x as a list."""
    m = len(L)
    y = []
    for i in range(m):
        s = b[i]
        for k in range(i):
            s = s - L[i][k] * y[k]
        y.append(s / L[i][i])
    x = [None] * m
    for i in reversed(range(m)):
        s = y[i]
        for k in range(i + 1, m):
            s = s - L[k][i] * x[k]
        x[i] = s / L[i][i]
    return x


def cholesky_solve(L: list[list[Array]], b: Array) -> Array:
    """Solves ``L L^T x = b`` given the unrolled factor of :func:`cholesky_unrolled`.

    Args:
      L: lower factor of an (m, m) SPD matrix (nested lists of scalars).
      b: (m,) or (m, k).

    Returns:
      x: same shape as b.
    """
    return jnp.stack(solve_unrolled(L, b))


def spd_solve_unrolled(A, b) -> list[Array]:
    """``A x = b`` for SPD ``A`` with m <= 2 in closed form, else by Cholesky; rows of x as a list.

    Same operand types as :func:`cholesky_unrolled` and :func:`solve_unrolled`.
    """
    m = len(A)
    if m == 1:
        return [b[0] / A[0][0]]
    if m == 2:
        det = A[0][0] * A[1][1] - A[0][1] * A[1][0]
        return [(A[1][1] * b[0] - A[0][1] * b[1]) / det, (A[0][0] * b[1] - A[1][0] * b[0]) / det]
    return solve_unrolled(cholesky_unrolled(A), b)


def spd_solve(A: Array, b: Array) -> Array:
    """Solves ``A x = b`` for SPD ``A`` (m, m) and ``b`` (m,) or (m, k), unrolled Cholesky.

    Args:
      A: (m, m) symmetric positive definite (e.g. ``J J^T + lambda^2 I``).
      b: (m,) or (m, k).

    Returns:
      x: same shape as b.
    """
    return jnp.stack(spd_solve_unrolled(A, b))


def spd_logdet(A: Array) -> Array:
    """log det of an SPD (m, m) matrix via the unrolled Cholesky factor."""
    m = A.shape[0]
    if m == 1:
        return jnp.log(A[0, 0])
    if m == 2:
        return jnp.log(A[0, 0] * A[1, 1] - A[0, 1] * A[1, 0])
    L = cholesky_unrolled(A)
    return 2 * sum(jnp.log(L[i][i]) for i in range(m))
