"""``jaxclutter plan train|bench --scenario FILE [--quick]`` (thesis ch. 3.1.1-3.2: Q-Tree task planner)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path


def _problem(args):
    from jaxclutter.planning.benchmark import file_problem

    return file_problem(args.scenario, oracle=args.oracle, seed=args.seed)


def _cmd_train(args) -> int:
    from jaxclutter.planning import baselines, qtree

    prob = _problem(args)
    w = prob.weights if args.objective == "weight" else None
    opt = baselines.exact(prob.oracle, prob.n_obstacles, weights=w)
    r = qtree.train(prob.oracle, prob.n_obstacles, policy=args.policy, search=args.search, weights=w,
                    alpha=args.alpha, gamma=args.gamma, seed=args.seed, optimal_cost=opt.cost,
                    max_episodes=500 if args.quick else qtree.DEFAULT_MAX_EPISODES)
    print(f"{prob.name}: Q-Tree {args.policy}_{args.search[0]} sequence {list(r.sequence)} cost {r.cost:.3g} "
          f"(exact optimum {opt.cost:.3g}: {list(opt.sequence)}, {opt.mp_queries.unique} queries)")
    print(f"E_ss {r.episodes_to_converge} (converged {r.converged}), E_1st {r.first_optimal_episode}, "
          f"MP_q raw {r.mp_queries.raw} unique {r.mp_queries.unique}, tree {r.tree_nodes} nodes")
    return 0


def _cmd_bench(args) -> int:
    from jaxclutter.planning import benchmark

    prob = _problem(args)
    out = Path(args.out)
    md, metrics = benchmark.quick_section(out, [prob], runs=5 if args.quick else 50,
                                          progress=lambda s: print(s, flush=True))
    out.mkdir(parents=True, exist_ok=True)
    (out / "planning_bench.md").write_text(md)
    (out / "planning_bench.json").write_text(json.dumps(metrics, indent=1, default=float))
    print(md)
    print(f"written to {out}")
    return 0


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("plan", help="Q-Tree task planner (thesis ch. 3): train one planner or benchmark")
    sub = p.add_subparsers(dest="plan_command", required=True)
    for name, fn, help_ in (("train", _cmd_train, "train one Q-Tree and compare with the exact optimum"),
                            ("bench", _cmd_bench, "Q-Tree (thesis and fixed) vs baselines, both objectives")):
        s = sub.add_parser(name, help=help_)
        s.add_argument("--scenario", required=True,
                       help="synthetic-5|synthetic-10|synthetic-15, a data/scenarios name (thesis_5) or a JSON file")
        s.add_argument("--oracle", default="mujoco", choices=["mujoco", "synthetic"],
                       help="motion planner (CPU MuJoCo) or the geometric stand-in, for scenario files")
        s.add_argument("--quick", action="store_true", help="fewer episodes / runs")
        s.add_argument("--seed", type=int, default=0)
        s.add_argument("--out", default="runs/plan")
        if name == "train":
            s.add_argument("--policy", default="H-eps-G", choices=["LRND", "H-LRND", "H-eps-G"])
            s.add_argument("--search", default="depth", choices=["breadth", "depth"])
            s.add_argument("--objective", default="count", choices=["count", "weight"])
            s.add_argument("--alpha", type=float, default=1.0)
            s.add_argument("--gamma", type=float, default=None)
        s.set_defaults(func=fn)
