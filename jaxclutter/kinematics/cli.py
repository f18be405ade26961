"""``jaxclutter kinematics fk|ik|bench|run ...``: argument parsing; the work is in the library.

* ``fk --robot R [--base-link L --tip-link L] --q FILE --out DIR``: end-effector pose T (4, 4) and geometric Jacobian J (6, n) of
  every configuration (row) of FILE, written to ``DIR/fk.npz`` (or ``fk.csv``).
* ``ik --robot R --goals FILE [--q0 FILE] --out DIR``: batched CLIK (:func:`jaxclutter.clik_rollout_batch`)
  to every goal of FILE; writes the final q, ``reached`` and the final errors to ``DIR/ik.npz`` (or ``.csv``).
* ``bench [--quick] --out DIR``: the FK + Jacobian and CLIK benchmark (:mod:`jaxclutter.kinematics.benchmark`).
* ``run [--quick] --out DIR``: the kinematics chapter (:mod:`jaxclutter.ik.experiment`).

Files (:func:`jaxclutter.kinematics.files.read_batch`): ``.npy``, ``.npz`` or ``.csv``, one row per
configuration or goal. Computations run in float64, compiled here at the edge.
"""

from __future__ import annotations

import argparse
import dataclasses

ROBOT_HELP = "robot: jaco2 or planar3 (bundled models), or a URDF / MJCF file (.urdf, .xml)"
GOAL_HELP = ("goals, one per row: 2 columns (x, y) [m], 3 (x, y, z) [m] or 7 (x, y, z, qw, qx, qy, qz) "
             "[m, unit quaternion]; the column count picks the task unless --task is given")


def _cmd_fk(args: argparse.Namespace) -> int:
    import jax
    import jax.numpy as jnp

    from jaxclutter.kinematics.files import load_robot, read_batch, write_batch
    from jaxclutter.kinematics.forward import fk_and_jacobian

    with jax.enable_x64(True):
        robot = load_robot(args.robot, jnp.float64, args.base_link, args.tip_link)
        q = read_batch(args.q, robot.n, "--q", key="q")
        T, J = jax.jit(jax.vmap(lambda x: fk_and_jacobian(robot, x)))(jnp.asarray(q))
    path = write_batch(args.out, "fk", {"q": q, "T": T, "J": J}, args.format)
    print(f"FK and Jacobian of {q.shape[0]} configurations of {robot.name} written to {path}")
    return 0


def _cmd_ik(args: argparse.Namespace) -> int:
    import jax
    import jax.numpy as jnp
    import numpy as np

    from jaxclutter.ik import GOAL_SIZE, CLIKConfig, clik_rollout_batch
    from jaxclutter.ik.experiment import sample_within_limits
    from jaxclutter.kinematics.files import load_robot, read_batch, write_batch

    with jax.enable_x64(True):
        robot = load_robot(args.robot, jnp.float64, args.base_link, args.tip_link)
        sizes = tuple(GOAL_SIZE.values()) if args.task is None else GOAL_SIZE[args.task]
        goal = read_batch(args.goals, sizes, "--goals", key="goals")
        task = args.task or {m: t for t, m in GOAL_SIZE.items()}[goal.shape[1]]
        B = goal.shape[0]
        if args.q0 is None:
            q0 = np.asarray(sample_within_limits(jax.random.PRNGKey(args.seed), robot, B))
        else:
            q0 = read_batch(args.q0, robot.n, "--q0", key="q0")
            if q0.shape[0] not in (1, B):
                raise ValueError(f"--q0 {args.q0}: {q0.shape[0]} rows, expected 1 (the start of every goal) "
                                 f"or {B} (one per goal of --goals)")
            q0 = np.broadcast_to(q0, (B, robot.n))
        cfg = CLIKConfig(task=task, secondary=args.secondary, horizon=args.horizon)

        def final(a, b):
            r = clik_rollout_batch(robot, a, b, cfg)
            return r.q[:, -1], r.reached, r.pos_err[:, -1], r.ori_err[:, -1]

        q, reached, pos_err, ori_err = jax.jit(final)(jnp.asarray(q0), jnp.asarray(goal))
    out = {"q": q, "reached": reached, "pos_err": pos_err, "ori_err": ori_err, "q0": q0, "goal": goal}
    path = write_batch(args.out, "ik", out, args.format)
    print(f"{task} CLIK of {robot.name} ({args.secondary}, {args.horizon} steps): reached "
          f"{int(np.sum(reached))} of {B} goals; written to {path}")
    return 0


def _cmd_bench(args: argparse.Namespace) -> int:
    import os

    from jaxclutter.kinematics import benchmark
    from jaxclutter.utils.report import tqdm_progress

    host_devices = (os.cpu_count() or 1) if args.host_devices is None else args.host_devices
    if host_devices > 1:
        benchmark.set_host_devices(host_devices)
    cfg = benchmark.BenchConfig.quick() if args.quick else benchmark.BenchConfig()
    if args.skip_competitors:
        cfg = dataclasses.replace(cfg, competitors=False)
    with tqdm_progress() as progress:
        result = benchmark.run(cfg, args.out, host_devices, progress)
    print(f"wrote {result['path']} and its .md")
    return 0


def _cmd_run(args: argparse.Namespace) -> int:
    from jaxclutter.ik.experiment import KinematicsConfig, run
    from jaxclutter.utils.report import tqdm_progress

    cfg = KinematicsConfig.quick() if args.quick else KinematicsConfig()
    if args.seed is not None:
        cfg = dataclasses.replace(cfg, seed=args.seed)
    with tqdm_progress() as progress:
        run(cfg, args.out, progress)
    print(f"metrics, figures and report written to {args.out}")
    return 0


def register(subparsers) -> None:
    """Adds ``kinematics fk|ik|bench|run``."""
    from jaxclutter.ik.clik import GOAL_SIZE, SECONDARY
    from jaxclutter.kinematics.files import FORMATS

    p = subparsers.add_parser("kinematics", help="FK / Jacobian / CLIK of a batch from a file, the benchmark, "
                                                 "the chapter (thesis ch. 2.1.1)")
    sub = p.add_subparsers(dest="kinematics_command", required=True)
    f = sub.add_parser("fk", help="pose T and Jacobian J of every configuration in a file")
    f.add_argument("--robot", required=True, help=ROBOT_HELP)
    f.add_argument("--q", required=True, help="joint configurations [rad], one per row, n columns (.npy/.npz/.csv)")
    i = sub.add_parser("ik", help="batched CLIK to every goal in a file")
    i.add_argument("--robot", required=True, help=ROBOT_HELP)
    i.add_argument("--goals", required=True, help=GOAL_HELP + " (.npy/.npz/.csv)")
    i.add_argument("--q0", default=None, help="start configurations [rad]: one row for all goals or one per goal "
                                              "(default: random inside the limits, --seed)")
    i.add_argument("--task", default=None, choices=sorted(GOAL_SIZE), help="CLIK task (default: from the columns)")
    i.add_argument("--secondary", default="none", choices=SECONDARY, help="null-space objective (default none)")
    i.add_argument("--horizon", type=int, default=300, help="CLIK steps (default 300, dt 0.01 s)")
    i.add_argument("--seed", type=int, default=0, help="seed of the random starts (default 0)")
    for s in (f, i):
        s.add_argument("--base-link", default=None, help="a robot file's first link of the chain (default its root)")
        s.add_argument("--tip-link", default=None, help="a robot file's last link of the chain (default the end of its "
                                                        "one moving branch)")
        s.add_argument("--out", required=True, help="output folder")
        s.add_argument("--format", default="npz", choices=FORMATS, help="output file kind (default npz)")
    b = sub.add_parser("bench", help="FK + Jacobian and CLIK throughput against pytorch-kinematics, Pinocchio, NumPy")
    b.add_argument("--quick", action="store_true", help="small sizes, few repeats (smoke run)")
    b.add_argument("--skip-competitors", action="store_true", help="no pytorch-kinematics / Pinocchio")
    b.add_argument("--host-devices", type=int, default=None,
                   help="split each batch over this many XLA CPU devices (default: one per core; 1: no split)")
    b.add_argument("--out", default="runs/bench", help="output folder of bench_kinematics.json and .md (default runs/bench)")
    r = sub.add_parser("run", help="the kinematics chapter: batched CLIK on planar3 and Jaco2, figures")
    r.add_argument("--quick", action="store_true", help="the sizes of `jaxclutter reproduce --quick`")
    r.add_argument("--seed", type=int, default=None, help="PRNG seed (default 0)")
    r.add_argument("--out", default="runs/kinematics", help="output folder (default runs/kinematics)")
    b.set_defaults(func=_cmd_bench)
    f.set_defaults(func=_cmd_fk)
    i.set_defaults(func=_cmd_ik)
    r.set_defaults(func=_cmd_run)
