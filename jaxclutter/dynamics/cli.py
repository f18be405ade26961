"""``jaxclutter dynamics base-params|run ...``: argument parsing; the work is in :mod:`jaxclutter.dynamics.experiment`."""

from __future__ import annotations

import argparse
import dataclasses


def _config(args: argparse.Namespace):
    """The chapter's :class:`DynamicsConfig` (``--quick`` or the defaults) with the flags given."""
    from jaxclutter.dynamics.experiment import DynamicsConfig

    cfg = DynamicsConfig.quick() if args.quick else DynamicsConfig()
    given = {k: getattr(args, k) for k in ("robot", "samples", "seed", "rtol") if getattr(args, k, None) is not None}
    return dataclasses.replace(cfg, **given)


def _cmd_base_params(args: argparse.Namespace) -> int:
    import jax
    import jax.numpy as jnp

    from jaxclutter.dynamics.experiment import base_params_report
    from jaxclutter.kinematics.files import load_robot
    from jaxclutter.utils.io import atomic_write_text
    from jaxclutter.utils.report import write_report

    cfg = _config(args)
    with jax.enable_x64(True):
        robot = load_robot(cfg.robot, jnp.float64)
    text, _ = base_params_report(robot, cfg.samples, cfg.seed, cfg.rtol)
    print(text)
    if args.out is not None:
        path = atomic_write_text(f"{args.out}/base_parameters_{robot.name}.md", text + "\n")
        page = write_report(args.out, f"Base parameters of {robot.name}", text + "\n")
        print(f"\nwritten to {path} and {page}")
    return 0


def _cmd_run(args: argparse.Namespace) -> int:
    from jaxclutter.dynamics.experiment import run
    from jaxclutter.utils.report import tqdm_progress

    cfg = _config(args)
    with tqdm_progress() as progress:
        m = run(cfg, args.out, progress)
    print(f"metrics written to {args.out}/metrics.json (n_b = {m[cfg.robot]['n_b']})")
    return 0


def register(subparsers) -> None:
    """Adds ``dynamics base-params`` and ``dynamics run``."""
    p = subparsers.add_parser("dynamics", help="rigid-body dynamics, regressor and base parameters")
    sub = p.add_subparsers(dest="dynamics_command", required=True)
    b = sub.add_parser("base-params", help="base parameters by numerical QR (thesis Tables 2.2-2.3)")
    r = sub.add_parser("run", help="the dynamics chapter (base parameters, regressor check) into --out")
    for s in (b, r):
        s.add_argument("--robot", default=None, help="robot: jaco2 (default), planar3, or a URDF / MJCF file (its one moving chain)")
        s.add_argument("--samples", type=int, default=None,
                       help="random (q, qd, qdd) samples of the QR (default 2000, quick 500)")
        s.add_argument("--seed", type=int, default=None, help="seed of the samples (default 0)")
        s.add_argument("--rtol", type=float, default=None, help="rank tolerance relative to max |R_jj| (default 1e-8)")
        s.add_argument("--quick", action="store_true", help="the quick settings of `jaxclutter reproduce --quick`")
    b.add_argument("--out", default=None, help="also write base_parameters_<robot>.md and report.md/.html into this folder")
    r.add_argument("--out", default="runs/dynamics", help="output folder (default runs/dynamics)")
    b.set_defaults(func=_cmd_base_params)
    r.set_defaults(func=_cmd_run)
