"""Benchmark of the planning oracle and its collision checkers.

1. Trajectory feasibility checks per second: one batched MJX call against sequential CPU MuJoCo.
2. The CPU oracle's median query time on the 15-obstacle scenario.
3. Our Cartesian RRT-Connect against OMPL's RRTConnect (if the optional extra is installed).

    python experiments/bench_planning.py --smoke --out /tmp/bench_planning_smoke.json  # ~1-2 min on 2 CPU cores (MJX compile)
    python experiments/bench_planning.py --out $OUT/bench_planning.json                   # GPU, < 5 min
    python experiments/bench_planning.py --cpu-oracle --out results/planning/oracle_and_rrt_vs_ompl_cpu_thesis15.json # parts 2-3 only
"""

import argparse

import numpy as np

import jaxclutter as jc
from jaxclutter.planning import compare, load_scenario
from jaxclutter.planning.scene import wall_scene
from jaxclutter.utils.bench import machine, result_path
from jaxclutter.utils.report import write_metrics


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", required=True)
    ap.add_argument("--smoke", action="store_true", help="tiny sizes on the CPU (seconds)")
    ap.add_argument("--cpu-oracle", action="store_true", help="skip MJX: oracle times and OMPL only")
    ap.add_argument("--batch", type=int, default=8192, help="trajectories per MJX call (full mode)")
    args = ap.parse_args()
    scene = load_scenario("thesis_15")
    rng = np.random.default_rng(0)
    out = {"scenario": "thesis_15"}
    if not args.cpu_oracle:
        tscene = load_scenario("thesis_5") if args.smoke else scene  # smoke: fewer pairs to compile
        out["throughput"] = compare.collision_throughput(tscene, 8 if args.smoke else args.batch, jc.robots.jaco2(),
                                                         repeats=1 if args.smoke else 3)
        out["throughput"]["scenario"] = tscene.name
    queries = compare.task_planner_queries(scene, 1 if args.smoke else 40, rng)
    out["oracle_cpu"] = compare.oracle_query_times(scene, queries[:8] if args.smoke else queries)
    try:
        wall = wall_scene(depth=0.06)
        g = np.random.default_rng(1)  # EE states behind the wall (free ones are kept): unsolvable problems
        behind = np.column_stack([g.uniform(-0.3, 0.3, 2000), wall.shelf.front_y + g.uniform(0.18, 0.33, 2000),
                                  np.pi / 2 + g.uniform(-1.05, 1.05, 2000)])
        scenes = [(scene, None)] if args.smoke else [(scene, None), (load_scenario("thesis_10"), None), (wall, behind)]
        per = {s.name: compare.ompl_comparison(s, [(frozenset(), o) for o in range(s.n_objects)],
                                               time_limit=0.05 if args.smoke else 0.5,
                                               max_problems=4 if args.smoke else 80, extra_goals=g) for s, g in scenes}
        rows = [r for v in per.values() for r in v.get("rows", [])]
        out["ompl"] = {"per_scene": per, "problems": len(rows),
                       "agree": float(np.mean([r["ours"] == r["ompl"] for r in rows])),
                       "both_unsolved": int(sum(not r["ours"] and not r["ompl"] for r in rows)),
                       "ours_median_s": float(np.median([r["t_ours_s"] for r in rows])),
                       "ompl_median_s": float(np.median([r["t_ompl_s"] for r in rows]))}
    except ImportError as err:
        out["ompl"] = {"skipped": f"ompl not installed ({err}); pip install 'jaxclutter[planning-ompl]'"}
    write_metrics(result_path(args.out, "bench_planning"), out, config=vars(args))
    summary = {k: {kk: vv for kk, vv in v.items() if kk not in ("rows", "per_scene")} for k, v in out.items()
               if isinstance(v, dict)}
    print(machine()["device_kind"], summary)


if __name__ == "__main__":
    main()
