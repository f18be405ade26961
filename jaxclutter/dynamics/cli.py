"""``jaxclutter dynamics ...`` subcommands (host-side: prints tables)."""

from __future__ import annotations

import argparse

ROBOTS = ("jaco2", "planar3")


def _robot(name: str):
    import jax
    import jax.numpy as jnp

    from jaxclutter import robots

    if name not in ROBOTS:
        raise ValueError(f"--robot must be one of {ROBOTS}, got {name!r}")
    with jax.enable_x64(True):
        return getattr(robots, name)(jnp.float64)


def base_params_report(robot_name: str, samples: int = 1000, seed: int = 0, rtol: float = 1e-8) -> tuple[str, object]:
    """Markdown text of the Table 2.2 / 2.3 analogues for a robot, and the :class:`BaseParameters`."""
    import jax
    import numpy as np

    from jaxclutter.dynamics.base_params import base_parameters, combinations_table, identifiability_table

    robot = _robot(robot_name)
    with jax.enable_x64(True):
        bp = base_parameters(robot, jax.random.PRNGKey(seed), n_samples=samples, rtol=rtol)
    cad = None if robot.inertial is None else bp.pi_b(np.asarray(robot.inertial, float).reshape(-1))
    gap = bp.r_diag[bp.n_b] / bp.r_diag[0] if bp.n_b < bp.r_diag.size else float("nan")
    lines = [
        f"Base parameters of {robot_name} (rigid bodies, link side, DH frames): n_b = {bp.n_b} "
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


def _cmd_base_params(args: argparse.Namespace) -> int:
    text, _ = base_params_report(args.robot, args.samples, args.seed, args.rtol)
    print(text)
    return 0


def register(subparsers) -> None:
    """Adds ``dynamics base-params``."""
    p = subparsers.add_parser("dynamics", help="rigid-body dynamics, regressor and base parameters")
    sub = p.add_subparsers(dest="dynamics_command", required=True)
    b = sub.add_parser("base-params", help="base parameters by numerical QR (thesis Tables 2.2-2.3)")
    b.add_argument("--robot", default="jaco2", choices=ROBOTS)
    b.add_argument("--samples", type=int, default=1000, help="random (q, qd, qdd) samples (default 1000)")
    b.add_argument("--seed", type=int, default=0)
    b.add_argument("--rtol", type=float, default=1e-8, help="rank tolerance relative to max |R_jj|")
    b.set_defaults(func=_cmd_base_params)
