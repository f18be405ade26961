"""``jaxclutter identify``: the identification toolbox of thesis ch. 7 (progress bars, outputs on disk)."""

from __future__ import annotations

import argparse
import sys


def _cmd_identify(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from jaxclutter.identification.toolbox import Config, parse_methods, run_identification

    quick = dict(duration_s=60.0, n_pd=2000, lc_steps=200) if args.quick else {}
    cfg = Config(robot=args.robot, id_traj=args.id_traj, val_traj=args.val_traj, methods=parse_methods(args.method),
                 solver=args.solver, convention=args.convention, cross=not args.no_cross,
                 cutoff_hz=None if args.cutoff_hz <= 0 else args.cutoff_hz, cache_dir=args.cache, **quick)
    cfg.check()
    bars: dict[str, tqdm] = {}

    def progress(stage: str, done: int, total: int) -> None:
        bar = bars.get(stage)
        if bar is None:
            bar = bars[stage] = tqdm(total=total, desc=stage, leave=False, file=sys.stderr)
        bar.update(done - bar.n)
        if done >= total:
            bar.close()

    metrics = run_identification(args.out, cfg, data=args.data, val_data=args.val_data, progress=progress)
    for bar in bars.values():
        bar.close()
    from jaxclutter.identification.report import summary_table

    print(summary_table(metrics))
    print(f"outputs in {args.out} (params/<METHOD>.json, metrics.json, tables.md, figures/)")
    if metrics["failed"]:
        for m in metrics["failed"]:
            print(f"jaxclutter identify: {m}: {metrics['methods'][m]['status']}", file=sys.stderr)
        return 1
    return 0


def register(subparsers) -> None:
    """Adds ``identify`` to the ``jaxclutter`` command line."""
    p = subparsers.add_parser("identify", help="dynamic identification (CAD, ULS, CLS-1/2/3) of the robot's inertial "
                                               "parameters from simulated data or a recording (thesis 2.1.5-2.1.10, ch. 7)")
    p.add_argument("--robot", default="jaco2", help="robot model (jaco2)")
    p.add_argument("--id-traj", type=int, default=4, help="simulated identification trajectory 1..5 (default 4)")
    p.add_argument("--val-traj", type=int, default=3, help="simulated validation trajectory 1..5 (default 3)")
    p.add_argument("--method", default="ALL", help="comma list of CAD,ULS,CLS-1,CLS-2,CLS-3,CLS-3-LC or ALL")
    p.add_argument("--data", help="recording to identify on (CSV t,q1..qn,tau1..taun[,qd..,qdd..] or NPZ)")
    p.add_argument("--val-data", help="recording to validate on (default: --data)")
    p.add_argument("--convention", default="dh", choices=("dh", "kinova"),
                   help="joint convention of --data files: the model's DH angles or Kinova's (URDF) angles/torques")
    p.add_argument("--solver", default="clarabel", choices=("clarabel", "scs"), help="conic solver (default clarabel)")
    p.add_argument("--cutoff-hz", type=float, default=5.0, help="Butterworth cut-off [Hz] (<= 0: no filter)")
    p.add_argument("--no-cross", action="store_true", help="skip the 5 x 5 identification/validation table")
    p.add_argument("--cache", help="regressor cache folder (default OUT/cache)")
    p.add_argument("--quick", action="store_true", help="60 s trajectories, 2,000 M(q) samples (about a minute on 2 cores)")
    p.add_argument("--out", required=True, help="output folder")
    p.set_defaults(func=_cmd_identify)
