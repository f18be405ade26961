"""Dynamics chapter of the reproduction: Jaco2 base parameters (thesis Tables 2.2-2.3) and a regressor check.

Fast (well under 30 s on 2 CPU cores): the base parameters by numerical QR, the check
``Y_full pi == rnea`` and ``Y_b pi_b == Y_full pi_full`` on fresh random samples, and the time to build
the stacked regressor of 30,000 samples (5 trajectories x 60 s x 100 Hz).
"""

from __future__ import annotations

from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from jaxclutter import robots
from jaxclutter.dynamics.cli import base_params_report
from jaxclutter.dynamics.regressor import regressor
from jaxclutter.dynamics.rnea import rnea
from jaxclutter.utils.bench import compile_time, jax_time, machine
from jaxclutter.utils.io import atomic_write_json, atomic_write_text


def _regressor_check(bp, n_check: int, n_stack: int) -> dict:
    with jax.enable_x64(True):
        r = robots.jaco2(jnp.float64)
        pi = jnp.asarray(r.inertial).reshape(-1)
        X = jax.random.uniform(jax.random.PRNGKey(123), (3, n_check, 7), jnp.float64, -2.0, 2.0)
        Y = jax.jit(jax.vmap(lambda a, b, c: regressor(r, a, b, c)))(X[0], X[1], X[2])
        tau = jax.jit(jax.vmap(lambda a, b, c: rnea(r, pi, a, b, c)))(X[0], X[1], X[2])
        Y, tau = np.asarray(Y), np.asarray(tau)
    out = {
        "samples": n_check,
        "max_abs_Ypi_minus_rnea_Nm": float(np.max(np.abs(Y @ np.asarray(pi) - tau))),
        "max_abs_Yb_pib_minus_Ypi_Nm": float(np.max(np.abs(bp.base_regressor(Y) @ bp.pi_b(np.asarray(pi)) - tau))),
        "max_abs_tau_Nm": float(np.max(np.abs(tau))),
    }
    r32 = robots.jaco2(jnp.float32)
    Xs = jax.random.uniform(jax.random.PRNGKey(7), (3, n_stack, 7), jnp.float32, -2.0, 2.0)
    f, _ = compile_time(jax.vmap(lambda a, b, c: regressor(r32, a, b, c)), Xs[0], Xs[1], Xs[2])
    stack_s = jax_time(f, Xs[0], Xs[1], Xs[2], repeats=3, min_sample_s=0.0)
    out["stack_samples"] = n_stack
    out["stack_seconds_float32_median"] = stack_s
    return out


def reproduce(outdir: Path, quick: bool = True, progress=None):
    """Chapter entry of ``jaxclutter reproduce``."""
    from jaxclutter.reproduce import ChapterResult

    say = progress or (lambda s: None)
    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    samples = 500 if quick else 2000
    text, bp = base_params_report("jaco2", samples=samples)
    say(f"jaco2 n_b = {bp.n_b} ({bp.n_combinations} combinations)")
    check = _regressor_check(bp, 1000, 30_000)
    say(f"stacked regressor of 30,000 samples: {check['stack_seconds_float32_median']:.3f} s (float32)")
    metrics = {
        "meta": machine(),
        "jaco2": {"n_b": bp.n_b, "n_combinations": bp.n_combinations, "rtol": bp.rtol, "tol": bp.tol,
                  "r_diag_last_kept": float(bp.r_diag[bp.n_b - 1]), "r_diag_first_dropped": float(bp.r_diag[bp.n_b]),
                  "labels": bp.labels, "symbolic": bp.symbolic, "samples": samples},
        "regressor_check": check,
    }
    atomic_write_json(outdir / "metrics.json", metrics)
    atomic_write_text(outdir / "base_parameters_jaco2.md", text + "\n")
    md = (
        f"{text}\n\nRegressor check on {check['samples']} fresh random samples (float64): "
        f"max |Y_full pi - rnea| = {check['max_abs_Ypi_minus_rnea_Nm']:.2e} N m, "
        f"max |Y_b pi_b - rnea| = {check['max_abs_Yb_pib_minus_Ypi_Nm']:.2e} N m "
        f"(torques up to {check['max_abs_tau_Nm']:.2f} N m). Stacked regressor of "
        f"{check['stack_samples']} samples (float32, jit + vmap): {check['stack_seconds_float32_median']:.3f} s.\n"
    )
    summary = [f"jaco2 n_b = {bp.n_b} (thesis: 43)",
               f"30k-sample regressor in {check['stack_seconds_float32_median']:.3f} s; "
               f"Y pi vs rnea {check['max_abs_Ypi_minus_rnea_Nm']:.1e} N m"]
    return ChapterResult("Dynamics, regressor and base parameters (thesis 2.1.2-2.1.7)", md, summary, metrics)
