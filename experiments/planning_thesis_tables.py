"""Thesis Tables 3.1-3.6 with the thesis's own method on the real oracle, our numbers beside the thesis's.

The method is ``QTreeConfig.thesis()``: edges start at 0, alpha 0.5, gamma 0.9, eps0 = 1, eps_min = 1e-4,
no pruning or replay, and Algorithm 3.1's convergence test as written (stop after the first episode
with |Qbar_h - Qbar_{h-1}| <= beta, Eq. 3.6-3.7; beta is not given in the thesis: --beta). Three
policies (LRND, H-LRND, H-eps-G) x two searches (breadth, depth) on our scenes thesis_5 / thesis_10 /
thesis_15 with the CPU MuJoCo oracle (one cached oracle per scene, so MP_q is counted per training
while each query is planned once).

* Table 3.1: thesis_5, identical objects (reward r1, Eq. 3.16), breadth only, E_max = 5000.
* Tables 3.2-3.3: thesis_10 / thesis_15, different weights (r2, Eq. 3.18), breadth only.
* Tables 3.4-3.6: the [alpha, gamma] = [0.5, 0.9] block, r2, breadth and depth; E_max = 10000 for
  LRND / H-LRND and, for H-eps-G, the largest E_ss of LRND on that scene and search (thesis 3.2).

E_ss: episodes to converge; MP_q: motion-planning queries as the thesis counts them (one per explored
tree edge, ``mp_queries.raw``; distinct (set, object) queries beside); E_1st: first episode reaching the
exact optimum (mean over the runs that reach it).

    nice python experiments/planning_thesis_tables.py --runs 10 --out results/planning/thesis_tables_real_oracle.json
"""

import argparse
import dataclasses
import statistics
import time

from jaxclutter.planning import baselines, feasibility_oracle, load_scenario, qtree
from jaxclutter.utils.report import markdown_table, write_metrics

# The thesis's numbers (E_ss, MP_q, E_1st), Tables 3.1-3.3 and the [0.5, 0.9] blocks of Tables 3.4-3.6.
THESIS = {
    "3.1": {"LRND_b": (144, 42, 20), "H-LRND_b": (119, 37, 18), "H-eps-G_b": (115, 34, 16)},
    "3.2": {"LRND_b": (1079, 236, 96), "H-LRND_b": (1007, 218, 77), "H-eps-G_b": (717, 188, 74)},
    "3.3": {"LRND_b": (3496, 665, 181), "H-LRND_b": (2868, 588, 160), "H-eps-G_b": (1189, 331, 156)},
    "3.4": {"LRND_b": (355, 84, 52), "H-LRND_b": (344, 74, 31), "H-eps-G_b": (229, 64, 34),
            "LRND_d": (291, 84, 22), "H-LRND_d": (272, 70, 12), "H-eps-G_d": (271, 70, 14)},
    "3.5": {"LRND_b": (1275, 622, 451), "H-LRND_b": (1211, 598, 414), "H-eps-G_b": (853, 491, 411),
            "LRND_d": (647, 622, 15), "H-LRND_d": (594, 598, 19), "H-eps-G_d": (468, 585, 15)},
    "3.6": {"LRND_b": (4050, 1670, 1040), "H-LRND_b": (3985, 1599, 963), "H-eps-G_b": (2397, 1299, 984),
            "LRND_d": (1590, 1675, 14), "H-LRND_d": (1562, 1606, 10), "H-eps-G_d": (906, 1572, 13)},
}
TABLES = {"3.1": ("thesis_5", "count", ("breadth",)), "3.2": ("thesis_10", "weight", ("breadth",)),
          "3.3": ("thesis_15", "weight", ("breadth",)), "3.4": ("thesis_5", "weight", ("breadth", "depth")),
          "3.5": ("thesis_10", "weight", ("breadth", "depth")), "3.6": ("thesis_15", "weight", ("breadth", "depth"))}


def mean(xs):
    return float(statistics.fmean(xs)) if xs else float("nan")


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", required=True)
    ap.add_argument("--runs", type=int, default=10, help="trainings per row (seeds 0..runs-1; the thesis: 50)")
    ap.add_argument("--beta", type=float, default=qtree.DEFAULT_BETA)
    ap.add_argument("--tables", nargs="+", default=list(TABLES))
    args = ap.parse_args()
    oracles, optimum, payload, md = {}, {}, {"tables": {}}, []
    for table in args.tables:
        name, objective, searches = TABLES[table]
        if name not in oracles:
            oracles[name] = (load_scenario(name), feasibility_oracle(load_scenario(name)))
        sc, orc = oracles[name]
        w = None if objective == "count" else tuple(float(x) for x in sc.weights)
        if (name, objective) not in optimum:
            optimum[name, objective] = baselines.exact(orc, sc.n_obstacles, weights=w).cost
        opt = optimum[name, objective]
        rows, lrnd_ess = [], {}
        for search in searches:
            for policy in qtree.POLICIES:
                e_max = 5000 if table == "3.1" else 10000
                if table in ("3.4", "3.5", "3.6") and policy == "H-eps-G":
                    e_max = max(1, int(round(lrnd_ess[search])))
                cfg = qtree.QTreeConfig.thesis(policy=policy, search=search, beta=args.beta, max_episodes=e_max)
                t0 = time.perf_counter()
                res = [qtree.train(orc, sc.n_obstacles, cfg, weights=w, optimal_cost=opt, seed=s) for s in range(args.runs)]
                ess = [r.episodes_to_converge for r in res]
                if policy == "LRND":
                    lrnd_ess[search] = max(ess)
                key = f"{policy}_{search[0]}"
                ours = {"E_ss": mean(ess), "MP_q": mean([r.mp_queries.raw for r in res]),
                        "MP_q_unique": mean([r.mp_queries.unique for r in res]),
                        "E_1st": mean([r.first_optimal_episode for r in res if r.first_optimal_episode is not None]),
                        "reached_optimum": sum(r.first_optimal_episode is not None for r in res) / len(res),
                        "read_off_optimal": sum(abs(r.cost - opt) <= 1e-6 for r in res) / len(res),
                        "converged": sum(r.converged for r in res) / len(res), "E_max": e_max,
                        "wall_s_per_run": (time.perf_counter() - t0) / len(res)}
                th = THESIS[table][key]
                rows.append({"variant": key, "ours": ours, "thesis": dict(zip(("E_ss", "MP_q", "E_1st"), th))})
                print(f"Table {table} {name} {key}: ours E_ss {ours['E_ss']:.0f} MP_q {ours['MP_q']:.0f} "
                      f"E_1st {ours['E_1st']:.0f} | thesis {th}", flush=True)
        payload["tables"][table] = {"scene": name, "objective": objective, "optimum": opt, "rows": rows}
        md.append(f"### Table {table}: {name}, {objective} (optimum {opt:g}), alpha 0.5, gamma 0.9, {args.runs} runs\n")
        md.append(markdown_table(
            ["variant", "E_ss ours", "E_ss thesis", "MP_q ours (unique)", "MP_q thesis", "E_1st ours", "E_1st thesis",
             "reached optimum", "read-off optimal", "converged"],
            [[r["variant"], f"{r['ours']['E_ss']:.0f}", r["thesis"]["E_ss"],
              f"{r['ours']['MP_q']:.0f} ({r['ours']['MP_q_unique']:.0f})", r["thesis"]["MP_q"],
              f"{r['ours']['E_1st']:.0f}", r["thesis"]["E_1st"], f"{r['ours']['reached_optimum']:.2f}",
              f"{r['ours']['read_off_optimal']:.2f}", f"{r['ours']['converged']:.2f}"] for r in rows]))
        write_metrics(args.out, {**payload, "table_md": "\n".join(md)}, config=vars(args))
    print("\n".join(md))


if __name__ == "__main__":
    main()
