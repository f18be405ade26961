"""``jaxclutter planning train|bench|solve ...`` (alias ``plan``): argument parsing only (thesis ch. 3)."""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path


def _config(args):
    from jaxclutter.planning.experiment import PlanningConfig

    return PlanningConfig.quick() if args.quick else PlanningConfig()


def _cmd_train(args) -> int:
    from jaxclutter.planning import benchmark
    from jaxclutter.planning.experiment import train_one
    from jaxclutter.utils.report import tqdm_progress

    cfg = _config(args)
    qcfg = dataclasses.replace(cfg.qtree, policy=args.policy, search=args.search, alpha=args.alpha, gamma=args.gamma)
    prob = benchmark.file_problem(args.scenario, oracle=args.oracle, seed=args.seed)
    with tqdm_progress() as progress:
        m = train_one(prob, qcfg, Path(args.out), objective=args.objective, seed=args.seed, scene=prob.scene,
                      progress=progress)
    ex = m["exact"]
    print(f"{prob.name}: Q-Tree {args.policy}_{args.search[0]} sequence {m['sequence']} cost {m['cost']:.3g} "
          f"(exact optimum {ex['cost']:.3g}: {ex['sequence']}, {ex['unique_queries']} queries)")
    print(f"E_ss {m['E_ss']} (converged {m['converged']}), E_1st {m['E_1st']}, "
          f"MP_q raw {m['MP_q_raw']} unique {m['MP_q_unique']}, tree {m['tree_nodes']} nodes")
    if not ex["solved"]:
        print(f"no relocation sequence frees the target; 'jaxclutter planning solve --scenario {args.scenario}' "
              "says why (objects never graspable, what blocks each, deadlocks)")
    print(f"written to {args.out}")
    return 0


def _cmd_bench(args) -> int:
    from jaxclutter.planning import benchmark
    from jaxclutter.planning.experiment import bench_one
    from jaxclutter.utils.report import tqdm_progress

    prob = benchmark.file_problem(args.scenario, oracle=args.oracle, seed=args.seed)
    with tqdm_progress() as progress:
        md, _ = bench_one(prob, _config(args), Path(args.out), progress=progress)
    print(md)
    print(f"written to {args.out}")
    return 0


def _cmd_solve(args) -> int:
    from jaxclutter.planning import load_scenario, object_name, solve_and_write
    from jaxclutter.planning.planners import resolve
    from jaxclutter.utils.report import tqdm_progress

    scene = load_scenario(args.scenario)
    used = resolve(args.planner)
    print(f"{scene.name}: {scene.n_obstacles} obstacles; task planner {args.planner}"
          + (f" (= {used})" if used != args.planner else ""), flush=True)
    config = dataclasses.replace(_config(args).solve, objective=args.objective)

    with tqdm_progress() as progress:
        plan, files = solve_and_write(scene, args.out, planner=args.planner, config=config,
                                      animation=args.animation, frames=args.frames, progress=progress)

    if plan.feasible:
        print("feasible: " + " -> ".join(object_name(scene, o) for o in plan.sequence)
              + f" ({len(plan.steps)} steps, {sum(st.motion.traj.duration for st in plan.steps):.0f} s of motion; "
              f"task planner {plan.planner})")
    else:
        print(f"no plan (task planner {plan.planner}):")
        for r in plan.reasons:
            print(f"  - {r}")
    print("times [s]: " + ", ".join(f"{k} {v:.1f}" for k, v in plan.times.items()))
    print(f"written to {args.out} ({', '.join(sorted(files))})")
    return 0


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("planning", aliases=["plan"],
                              help="clutter planning (thesis ch. 3): train one Q-Tree or benchmark the task planners")
    sub = p.add_subparsers(dest="plan_command", required=True)
    for name, fn, help_ in (("train", _cmd_train, "train one Q-Tree and compare with the exact optimum"),
                            ("bench", _cmd_bench, "Q-Tree (thesis and fixed) vs baselines, both objectives")):
        s = sub.add_parser(name, help=help_)
        s.add_argument("--scenario", required=True,
                       help="synthetic-5|synthetic-10|synthetic-15, a data/scenarios name (thesis_5) or a JSON file")
        s.add_argument("--oracle", default="mujoco", choices=["mujoco", "synthetic"],
                       help="motion planner (CPU MuJoCo) or the geometric stand-in, for scenario files")
        s.add_argument("--quick", action="store_true", help="the chapter's quick config (fewer episodes / runs)")
        s.add_argument("--seed", type=int, default=0)
        s.add_argument("--out", default=f"runs/plan_{name}", help=f"output folder (default runs/plan_{name})")
        if name == "train":
            s.add_argument("--policy", default="H-eps-G", choices=["LRND", "H-LRND", "H-eps-G"])
            s.add_argument("--search", default="depth", choices=["breadth", "depth"])
            s.add_argument("--objective", default="count", choices=["count", "weight"])
            s.add_argument("--alpha", type=float, default=1.0)
            s.add_argument("--gamma", type=float, default=None)
        s.set_defaults(func=fn)
    s = sub.add_parser("solve", help="a complete relocation plan (sequence, places, timed arm motions, checks, "
                                     "pictures, reasons when there is none)")
    s.add_argument("--scenario", required=True, help="a data/scenarios name (thesis_5) or a scenario JSON file")
    s.add_argument("--out", default="runs/plan_solve", help="output folder (default runs/plan_solve)")
    s.add_argument("--planner", default="auto",
                   help="a task planner of planning.TASK_PLANNERS: auto (default) = bounded, the lazy A* over "
                        "relocated sets with the oracle's geometric bounds (proves the optimum with the fewest "
                        "motion-planner queries measured); or bounded_batch, exact, greedy, qtree, qtree_thesis, "
                        "rnd_b. The command prints which one it used")
    s.add_argument("--objective", default="count", choices=["count", "weight"])
    s.add_argument("--quick", action="store_true", help="the chapter's quick config (fewer side-grasp variants)")
    s.add_argument("--animation", default="auto", choices=["auto", "matplotlib", "none"],
                   help="plan.gif by MuJoCo's renderer where MUJOCO_GL=egl|osmesa works, else matplotlib (auto)")
    s.add_argument("--frames", type=int, default=60, help="frames of the animation (default 60)")
    s.set_defaults(func=_cmd_solve)
