"""``jaxclutter identification`` (alias ``identify``): argument parsing for the identification run of thesis ch. 7.

``--quick`` gives :meth:`IdentificationConfig.quick`, the config of ``jaxclutter reproduce --quick``;
options left out keep the config's values.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys

from jaxclutter.identification.config import ALL_METHODS, IdentificationConfig, parse_methods

_DEFAULT = IdentificationConfig()


def config_from_args(args: argparse.Namespace) -> IdentificationConfig:
    """The :class:`IdentificationConfig` the parsed arguments describe (``--quick``: the quick config)."""
    cfg = IdentificationConfig.quick() if args.quick else IdentificationConfig()
    given = {"robot": args.robot, "data": args.data, "val_data": args.val_data, "id_traj": args.id_traj,
             "val_traj": args.val_traj, "solver": args.solver, "convention": args.convention,
             "cache_dir": args.cache, "urdf": args.urdf, "base_link": args.base_link, "tip_link": args.tip_link,
             "coulomb_width": args.coulomb_width, "truth": args.truth}
    changes = {k: v for k, v in given.items() if v is not None}
    if args.method is not None:
        changes["methods"] = parse_methods(args.method)
    if args.joint_terms is not None:
        changes["joint_terms"] = parse_joint_terms(args.joint_terms)
    if args.cutoff_hz is not None:
        changes["cutoff_hz"] = None if args.cutoff_hz <= 0 else args.cutoff_hz
    if args.no_cross:
        changes["cross"] = False
    cfg = dataclasses.replace(cfg, **changes)
    cfg.check()
    return cfg


def parse_joint_terms(text: str) -> tuple[str, ...]:
    """``"viscous,coulomb"`` / ``"all"`` / ``"none"`` -> a tuple of joint-side terms."""
    from jaxclutter.dynamics.friction import JOINT_TERMS, check_terms

    names = [x.strip().lower() for x in text.split(",") if x.strip()]
    if names == ["all"]:
        return JOINT_TERMS
    if names in (["none"], []):
        return ()
    try:
        return check_terms(names)
    except ValueError:
        raise ValueError(f"--joint-terms: {text!r}; choose a comma list of {','.join(JOINT_TERMS)}, all or none") from None


def _cmd_identify(args: argparse.Namespace) -> int:
    from jaxclutter.identification.experiment import run
    from jaxclutter.identification.report import summary_table
    from jaxclutter.utils.report import tqdm_progress

    cfg = config_from_args(args)
    with tqdm_progress() as progress:
        metrics = run(cfg, args.out, progress)
    print(summary_table(metrics))
    print(f"outputs in {args.out} (report.html, report.md, metrics.json, tables.md, params/<METHOD>.json, "
          "predictions/<METHOD>_val.csv, figures/)")
    for m in metrics["failed"]:
        print(f"jaxclutter {args.command}: {m}: {metrics['methods'][m]['status']}", file=sys.stderr)
    return 1 if metrics["failed"] else 0


def register(subparsers) -> None:
    """Adds ``identification`` (alias ``identify``) to the ``jaxclutter`` command line."""
    p = subparsers.add_parser(
        "identification", aliases=["identify"],
        help="dynamic identification (CAD, ULS, CLS-1/2/3, log-Cholesky CLS-3) of the robot's inertial parameters "
             "from simulated data or a recording (thesis 2.1.5-2.1.10, ch. 7)")
    p.add_argument("--robot", help=f"built-in robot model (default {_DEFAULT.robot})")
    p.add_argument("--urdf", help="URDF of the arm to identify (its inertials are the prior; needs --data)")
    p.add_argument("--base-link", help="URDF link the chain starts from (default: the root)")
    p.add_argument("--tip-link", help="URDF link the chain ends at (default: the single moving tip)")
    p.add_argument("--joint-terms",
                   help="joint-side terms identified with the links: comma list of viscous,coulomb,offset,armature, "
                        "all or none (default: all for --urdf, none for the built-in Jaco2)")
    p.add_argument("--coulomb-width", type=float,
                   help=f"smooth-sign width of the Coulomb term tanh(qd / width) [rad/s] (default {_DEFAULT.coulomb_width})")
    p.add_argument("--truth", help="truth.json of a simulated recording (reports the error to the true parameters)")
    p.add_argument("--id-traj", type=int, help=f"simulated identification trajectory 1..5 (default {_DEFAULT.id_traj})")
    p.add_argument("--val-traj", type=int, help=f"simulated validation trajectory 1..5 (default {_DEFAULT.val_traj})")
    p.add_argument("--method", help=f"comma list of {','.join(ALL_METHODS)} or ALL (default ALL)")
    p.add_argument("--data", help="recording to identify on (CSV t,q1..qn,tau1..taun[,qd..,qdd..], or columns "
                                  "q_<joint> etc. named after the URDF's joints; or NPZ)")
    p.add_argument("--val-data", help="recording to validate on (default: --data)")
    p.add_argument("--convention", choices=("dh", "kinova"),
                   help="joint convention of --data files: the model's DH angles (default) or Kinova's (URDF) "
                        "angles/torques")
    p.add_argument("--solver", choices=("clarabel", "scs"), help=f"conic solver (default {_DEFAULT.solver})")
    p.add_argument("--cutoff-hz", type=float,
                   help=f"Butterworth cut-off [Hz] (<= 0: no filter; default {_DEFAULT.cutoff_hz})")
    p.add_argument("--no-cross", action="store_true", help="skip the 5 x 5 identification/validation table")
    p.add_argument("--cache", help="regressor cache folder (default OUT/cache)")
    p.add_argument("--quick", action="store_true",
                   help=f"the quick config of 'jaxclutter reproduce --quick': {IdentificationConfig.quick().duration_s:.0f} s "
                        f"simulated trajectories instead of {_DEFAULT.duration_s:.0f} s")
    p.add_argument("--out", required=True, help="output folder")
    p.set_defaults(func=_cmd_identify)
