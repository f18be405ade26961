"""Monotonicity of the motion-planner oracle alone (no plan-reuse repair), counted on scenes.

For every scene: (S, S + {j}, obj) triples whose base query is feasible; a violation is obj feasible
after S and unfeasible after S + {j} (``jaxclutter.planning.monotonicity``). The oracle runs with
``monotone=False``, so the repair that would hide a violation is off. Three samplings of the base
queries, each counted apart: "uniform" (|S| uniform in 0..N_o-1), "small" (|S| in 0..N_o/2, where
most obstacles still stand) and "search" (every feasible query the exact lazy search asks on the
scene, with the weighted objective: the states a plan is made of).

    python experiments/planning_monotonicity.py --pairs 300 --out results/planning/monotonicity_bundled.json
    python experiments/planning_monotonicity.py --pairs 300 --no-fixed-routes --out results/planning/monotonicity_bundled_rrt_only.json
    python experiments/planning_monotonicity.py --pairs 5 --scenes thesis_5 --out /tmp/mono.json   # seconds
    python experiments/planning_monotonicity.py --generated 20 --seeds 3 --pairs 60 --out ...      # generated shelves
"""

import argparse
import time

import numpy as np

from jaxclutter.planning import feasibility_oracle, load_scenario, scenario_names
from jaxclutter.planning.baselines import exact
from jaxclutter.planning.monotonicity import pairs_from, random_pairs, rate_upper_bound
from jaxclutter.utils.report import write_metrics


MODES = ("uniform", "small", "search")


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", required=True)
    ap.add_argument("--pairs", type=int, default=150, help="tested pairs per scene (base query feasible)")
    ap.add_argument("--scenes", nargs="*", default=None, help="bundled names or files (default: every bundled one)")
    ap.add_argument("--generated", type=int, nargs="*", default=(), help="also generated shelves of these sizes")
    ap.add_argument("--seeds", type=int, default=3, help="generated shelves per size (seeds 0..seeds-1)")
    ap.add_argument("--seed", type=int, default=0, help="seed of the triple draws")
    ap.add_argument("--planner-seed", type=int, default=0, help="the oracle's planner seed")
    ap.add_argument("--budget", type=int, default=None, help="attempts per query (default: the oracle's)")
    ap.add_argument("--no-fixed-routes", action="store_true",
                    help="the oracle without its relocation-independent routes (RRT attempts only)")
    args = ap.parse_args()
    scenes = [load_scenario(s) for s in (args.scenes if args.scenes else scenario_names())]
    if args.generated:
        from jaxclutter.planning.generator import generate_scene

        scenes += [generate_scene(n, s) for n in args.generated for s in range(args.seeds)]
    kw = {} if args.budget is None else {"budget": args.budget}
    kw["fixed_routes"] = not args.no_fixed_routes
    per: dict = {}
    totals = {m: [0, 0] for m in MODES}
    for sc in scenes:
        orc = feasibility_oracle(sc, seed=args.planner_seed, monotone=False, **kw)
        per[sc.name] = {"n_obstacles": sc.n_obstacles}
        for k, mode in enumerate(MODES):
            rng = np.random.default_rng([args.seed, k])
            t0, q0 = time.perf_counter(), orc.stats["unique_queries"]
            if mode == "search":
                asked = []

                def recording(rel, obj):
                    asked.append((rel, obj))
                    return orc(rel, obj)

                exact(recording, sc.n_obstacles, weights=sc.weights)
                res = pairs_from(orc, sc.n_objects, asked, rng)
            else:
                res = random_pairs(orc, sc.n_objects, args.pairs, rng,
                                   max_size=None if mode == "uniform" else sc.n_obstacles // 2)
            res.update(unique_queries=orc.stats["unique_queries"] - q0, wall_s=time.perf_counter() - t0)
            per[sc.name][mode] = res
            totals[mode][0] += res["pairs"]
            totals[mode][1] += res["violations"]
            print(f"{sc.name} {mode}: {res['violations']} violations in {res['pairs']} pairs "
                  f"({res['unique_queries']} queries, {res['wall_s']:.0f} s)", flush=True)
    n_all, bad_all = sum(t[0] for t in totals.values()), sum(t[1] for t in totals.values())
    out = {"pairs": n_all, "violations": bad_all, "rate": bad_all / n_all if n_all else float("nan"),
           "rate_upper95": rate_upper_bound(bad_all, n_all),
           "per_mode": {m: {"pairs": t[0], "violations": t[1], "rate": t[1] / t[0] if t[0] else float("nan"),
                            "rate_upper95": rate_upper_bound(t[1], t[0])} for m, t in totals.items()},
           "per_scene": per,
           "oracle": {"monotone": False, "planner_seed": args.planner_seed, "fixed_routes": kw["fixed_routes"],
                      "budget": feasibility_oracle.__kwdefaults__["budget"] if args.budget is None else args.budget}}
    write_metrics(args.out, out, config=vars(args))
    print(f"total: {bad_all} violations in {n_all} pairs (rate {out['rate']:.4f}, "
          f"95% upper {out['rate_upper95']:.4f}); per mode {out['per_mode']}")


if __name__ == "__main__":
    main()
