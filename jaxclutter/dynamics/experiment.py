"""Dynamics chapter: a robot's base parameters (thesis Tables 2.2-2.3) and a regressor check.

Fast (well under 30 s on 2 CPU cores): the base parameters by numerical QR, the check
``Y_full pi == rnea`` and ``Y_b pi_b == Y_full pi_full`` on fresh random samples, and the time to build
the stacked regressor of 30,000 samples (5 trajectories x 60 s x 100 Hz).

:class:`DynamicsConfig` holds the settings (``DynamicsConfig.quick()`` for ``--quick``);
:func:`base_params_report` writes the Table 2.2 / 2.3 analogues of one robot
(``jaxclutter dynamics base-params``); :func:`run` runs the chapter into a folder
(``jaxclutter dynamics run``) and :func:`reproduce` is its entry in ``jaxclutter reproduce``.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from jaxclutter.dynamics.base_params import BaseParameters, base_parameters, combinations_table, \
    identifiability_table
from jaxclutter.dynamics.regressor import regressor
from jaxclutter.dynamics.rnea import rnea
from jaxclutter.kinematics.files import load_robot
from jaxclutter.robot import Robot
from jaxclutter.utils.bench import compile_time, jax_time
from jaxclutter.utils.io import atomic_write_text
from jaxclutter.utils.report import Progress, silent, write_metrics, write_report

TITLE = "Dynamics, regressor and base parameters (thesis 2.1.2-2.1.7)"


@dataclasses.dataclass(frozen=True)
class DynamicsConfig:
    """Settings of the dynamics chapter.

    Attributes:
      robot: bundled robot name (:func:`jaxclutter.kinematics.files.load_robot`).
      samples: random (q, qd, qdd) samples of the base-parameter QR.
      seed: PRNG seed of those samples.
      rtol: rank tolerance relative to the largest |R_jj| of the pivoted QR.
      n_check: fresh random samples of the regressor check (float64).
      n_stack: samples of the timed stacked regressor (float32).
    """

    robot: str = "jaco2"
    samples: int = 2000
    seed: int = 0
    rtol: float = 1e-8
    n_check: int = 1000
    n_stack: int = 30_000

    @classmethod
    def quick(cls) -> "DynamicsConfig":
        """The settings of ``--quick`` and ``reproduce --quick`` (fewer QR samples)."""
        return cls(samples=500)


def base_params_report(robot: Robot, samples: int = 2000, seed: int = 0, rtol: float = 1e-8
                       ) -> tuple[str, BaseParameters]:
    """Markdown text of the Table 2.2 / 2.3 analogues for a robot, and its :class:`BaseParameters`.

    Args:
      robot: a float64 robot (:func:`base_parameters`); its ``inertial`` (if any) gives the value column.
      samples, seed, rtol: as :class:`DynamicsConfig`.

    Returns:
      (markdown, base parameters).
    """
    with jax.enable_x64(True):
        bp = base_parameters(robot, jax.random.PRNGKey(seed), n_samples=samples, rtol=rtol)
    cad = None if robot.inertial is None else bp.pi_b(np.asarray(robot.inertial, float).reshape(-1))
    gap = bp.r_diag[bp.n_b] / bp.r_diag[0] if bp.n_b < bp.r_diag.size else float("nan")
    lines = [
        f"Base parameters of {robot.name} (rigid bodies, link side, DH frames): n_b = {bp.n_b} "
        f"({bp.n_combinations} linear combinations + {bp.n_b - bp.n_combinations} single parameters) "
        f"of {bp.r_diag.size}.",
        f"Numerical QR with column pivoting on {samples} random (q, qd, qdd) samples (seed {seed}): "
        f"rank tolerance {bp.rtol:g} x max|R_jj| = {bp.tol:.3g}; |R_jj| runs from {bp.r_diag[0]:.3g} "
        f"down to {bp.r_diag[bp.n_b - 1]:.3g} (last kept), next {bp.r_diag[min(bp.n_b, bp.r_diag.size - 1)]:.3g} "
        f"(relative {gap:.2g}).",
        "",
        "Identifiability (thesis Table 2.2 analogue):",
        "",
        identifiability_table(bp, robot.n),
        "",
        "Base parameters (thesis Table 2.3 analogue; value = the robot's CAD/URDF parameters mapped by K):",
        "",
        combinations_table(bp, cad),
    ]
    return "\n".join(lines), bp


def _regressor_check(robot_name: str, bp: BaseParameters, n_check: int, n_stack: int) -> dict:
    with jax.enable_x64(True):
        r = load_robot(robot_name, jnp.float64)
        n = r.n
        pi = jnp.asarray(r.inertial).reshape(-1)
        X = jax.random.uniform(jax.random.PRNGKey(123), (3, n_check, n), jnp.float64, -2.0, 2.0)
        Y = jax.jit(jax.vmap(lambda a, b, c: regressor(r, a, b, c)))(X[0], X[1], X[2])
        tau = jax.jit(jax.vmap(lambda a, b, c: rnea(r, pi, a, b, c)))(X[0], X[1], X[2])
        Y, tau = np.asarray(Y), np.asarray(tau)
    out = {
        "samples": n_check,
        "max_abs_Ypi_minus_rnea_Nm": float(np.max(np.abs(Y @ np.asarray(pi) - tau))),
        "max_abs_Yb_pib_minus_Ypi_Nm": float(np.max(np.abs(bp.base_regressor(Y) @ bp.pi_b(np.asarray(pi)) - tau))),
        "max_abs_tau_Nm": float(np.max(np.abs(tau))),
    }
    r32 = load_robot(robot_name, jnp.float32)
    Xs = jax.random.uniform(jax.random.PRNGKey(7), (3, n_stack, n), jnp.float32, -2.0, 2.0)
    f, _ = compile_time(jax.vmap(lambda a, b, c: regressor(r32, a, b, c)), Xs[0], Xs[1], Xs[2])
    stack_s = jax_time(f, Xs[0], Xs[1], Xs[2], repeats=3, min_sample_s=0.0)
    out["stack_samples"] = n_stack
    out["stack_seconds_float32_median"] = stack_s
    return out


def _markdown(text: str, check: dict) -> str:
    return (
        f"{text}\n\nRegressor check on {check['samples']} fresh random samples (float64): "
        f"max |Y_full pi - rnea| = {check['max_abs_Ypi_minus_rnea_Nm']:.2e} N m, "
        f"max |Y_b pi_b - rnea| = {check['max_abs_Yb_pib_minus_Ypi_Nm']:.2e} N m "
        f"(torques up to {check['max_abs_tau_Nm']:.2f} N m). Stacked regressor of "
        f"{check['stack_samples']} samples (float32, jit + vmap): {check['stack_seconds_float32_median']:.3f} s.\n"
    )


def _run(cfg: DynamicsConfig, outdir: Path, progress: Progress) -> tuple[dict, str]:
    say = silent if progress is None else progress
    with jax.enable_x64(True):
        robot = load_robot(cfg.robot, jnp.float64)
    if robot.inertial is None:
        raise ValueError(f"DynamicsConfig.robot {cfg.robot!r} has no inertial parameters to check the regressor on")
    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    text, bp = base_params_report(robot, cfg.samples, cfg.seed, cfg.rtol)
    say(f"{cfg.robot} n_b = {bp.n_b} ({bp.n_combinations} combinations)")
    check = _regressor_check(cfg.robot, bp, cfg.n_check, cfg.n_stack)
    say(f"stacked regressor of {cfg.n_stack:,} samples: {check['stack_seconds_float32_median']:.3f} s (float32)")
    metrics = {
        cfg.robot: {"n_b": bp.n_b, "n_combinations": bp.n_combinations, "rtol": bp.rtol, "tol": bp.tol,
                    "r_diag_last_kept": float(bp.r_diag[bp.n_b - 1]),
                    "r_diag_first_dropped": float(bp.r_diag[bp.n_b]) if bp.n_b < bp.r_diag.size else None,
                    "labels": bp.labels, "symbolic": bp.symbolic, "samples": cfg.samples},
        "regressor_check": check,
    }
    md = _markdown(text, check)
    write_metrics(outdir / "metrics.json", metrics, config=cfg)
    atomic_write_text(outdir / f"base_parameters_{robot.name}.md", text + "\n")  # a file's robot: its name
    write_report(outdir, TITLE, md)
    return metrics, md


def run(cfg: DynamicsConfig, outdir: Path, progress: Progress = silent) -> dict:
    """Runs the chapter into ``outdir`` (metrics.json via ``write_metrics``, base_parameters_<robot>.md,
    report.md / report.html via ``write_report``); returns the metrics.

    Raises:
      ValueError: for a robot that is not bundled or has no inertial parameters.
    """
    return _run(cfg, outdir, progress)[0]


def reproduce(outdir: Path, quick: bool = True, progress: Progress = silent):
    """Chapter entry of ``jaxclutter reproduce``: :func:`run` with ``DynamicsConfig.quick()`` or the defaults."""
    from jaxclutter.utils.report import ChapterResult

    cfg = DynamicsConfig.quick() if quick else DynamicsConfig()
    metrics, md = _run(cfg, outdir, progress)
    check = metrics["regressor_check"]
    summary = [f"{cfg.robot} n_b = {metrics[cfg.robot]['n_b']} (thesis: 43)",
               f"{cfg.n_stack:,}-sample regressor in {check['stack_seconds_float32_median']:.3f} s; "
               f"Y pi vs rnea {check['max_abs_Ypi_minus_rnea_Nm']:.1e} N m"]
    return ChapterResult(TITLE, md, summary, metrics)
