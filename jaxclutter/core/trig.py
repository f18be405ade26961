"""sin and cos of joint angles together, by one quadrant reduction and two short polynomials.

XLA:CPU's ``sin``/``cos`` are far dearer than the element-wise arithmetic around them and dominated
the CPU time of batched FK + Jacobian (one pair per joint; RESULTS.md, "Throughput: FK + Jacobian and
CLIK"). This version vectorises like any other fused element-wise code:

1. k = nearest integer to x / (pi/2); r = x - k pi/2 with pi/2 split into three parts (Cody-Waite), so each
   product k * part is exact and r is accurate for |x| below about 5e4 rad (float32) or 8e5 rad
   (float64), i.e. hundreds to thousands of turns; beyond that the result degrades gradually.
2. Taylor polynomials in r on [-pi/4, pi/4], truncated below the dtype's rounding: float32 up
   to r^9 / r^10 (truncation < 3e-9), float64 up to r^17 / r^18 (< 1e-19).
3. The quadrant k mod 4 swaps and negates the two.

Measured against float64 NumPy on [-6, 6]: max error 7e-8 in float32 (XLA's own: 3e-8), and
round-off level in float64 (tests/test_kinematics.py).
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from jaxclutter.robot import Array

# pi/2 = A + B + C, A and B with trailing zero bits so that k * A and k * B are exact.
_SPLIT = {
    np.dtype(np.float32): (np.float32(1.5703125), np.float32(4.837512969970703125e-4),
                           np.float32(np.pi / 2 - 1.5703125 - 4.837512969970703125e-4)),
    np.dtype(np.float64): (1.57079632673412561417e+00, 6.07710050630396597660e-11,
                           2.02226624879595063154e-21),
}
_TERMS = {np.dtype(np.float32): 5, np.dtype(np.float64): 9}


def _coefficients(n: int, first: int) -> list[float]:
    """Taylor coefficients (-1)^k / (2k + first)! for k = 0..n-1 (first = 1: sin, 0: cos)."""
    out, f = [], 1.0
    for k in range(2 * n + first + 1):
        if k > 0:
            f *= k
        if k >= first and (k - first) % 2 == 0:
            out.append((-1.0) ** ((k - first) // 2) / f)
    return out[:n]


def sincos(x: Array) -> tuple[Array, Array]:
    """(sin x, cos x) element-wise for float32/float64 arrays (other dtypes: jnp.sin, jnp.cos)."""
    dt = np.dtype(x.dtype)
    if dt not in _SPLIT:
        return jnp.sin(x), jnp.cos(x)
    a, b, c = _SPLIT[dt]
    k = jnp.floor(x * dt.type(2 / np.pi) + dt.type(0.5))  # round(); Pallas Triton has no round
    r = ((x - k * a) - k * b) - k * c
    r2 = r * r
    n = _TERMS[dt]

    def horner(coef):
        acc = jnp.full_like(r2, coef[-1])
        for co in reversed(coef[:-1]):
            acc = acc * r2 + dt.type(co)
        return acc

    s = r * horner(_coefficients(n, 1))
    co = horner(_coefficients(n + 1, 0))
    quad = k.astype(jnp.int32) & 3
    swap = (quad & 1) == 1
    sin = jnp.where(swap, co, s)
    cos = jnp.where(swap, s, co)
    sin = jnp.where(quad >= 2, -sin, sin)
    cos = jnp.where((quad == 1) | (quad == 2), -cos, cos)
    return sin, cos
