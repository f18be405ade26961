"""Solvable fraction of random shelves: 15 and 20 bottles at 1, 2 and 3 cm gaps (thesis ch. 3 scenes).

For each (bottles, gap) ``--scenes`` seeded shelves are drawn with ``planning.sample_scene`` (the target
towards the back, 60 % of the bottles clustered around it, every gap at least ``gap``) on two shelves:
the default cabinet (0.32 m clearance: side grasps only) and a low open shelf (0.9 m clearance: top
grasps too). Per shelf it records

* ``fits``: the physical criterion, ``planning.diagnose.fit_solvable`` (the target and every object in
  front of it have a grasp the open hand fits, from the side or from above, once the objects in front
  of them are gone);
* ``sequence``: whether the task planner's oracle (the solve grasp set) frees the target (the target is
  in the reachable set R*), with the oracle's queries and time;
* ``plan``: for the first ``--plans`` shelves per cell with a sequence, whether ``planning.solve``
  returns a complete plan that re-simulates cleanly, and its time.

    python experiments/planning_solvable.py --out results/planning/solvable_fraction.json            # ~1 h on 2 cores
    python experiments/planning_solvable.py --scenes 2 --plans 0 --out /tmp/solvable_smoke.json      # smoke
"""

from __future__ import annotations

import argparse
import dataclasses
import subprocess
import time

import numpy as np

from jaxclutter.planning import sample_scene, solve
from jaxclutter.planning.diagnose import fit_solvable, reachable_set
from jaxclutter.planning.oracle import feasibility_oracle
from jaxclutter.planning.scene import PlaceArea, Shelf
from jaxclutter.planning.solve import SolveConfig
from jaxclutter.utils.report import write_metrics

SHELVES = {
    "cabinet": (Shelf(), None),
    "open_low": (Shelf(depth=0.3, clearance=0.9, front_y=0.45, top_z=-0.12, bottom_z=-0.5),
                 PlaceArea("side_table", (0.4, 0.55), (-0.55, -0.35), 0.0)),
}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="results/planning/solvable_fraction.json")
    ap.add_argument("--sizes", default="15,20")
    ap.add_argument("--gaps", default="0.01,0.02,0.03")
    ap.add_argument("--shelves", default="cabinet,open_low")
    ap.add_argument("--scenes", type=int, default=10, help="shelves per (size, gap, shelf)")
    ap.add_argument("--plans", type=int, default=2, help="complete plans per cell (of the shelves with a sequence)")
    ap.add_argument("--seed", type=int, default=2024)
    ap.add_argument("--max-tries", type=int, default=40000, help="bottle placement tries of sample_scene")
    a = ap.parse_args()
    cfg = SolveConfig()
    rows, cells = [], []
    t_start = time.perf_counter()
    payload = {"uptime_start": subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()}
    for shelf_name in a.shelves.split(","):
        shelf, place = SHELVES[shelf_name]
        for n in (int(x) for x in a.sizes.split(",")):
            for gap in (float(x) for x in a.gaps.split(",")):
                cell = {"shelf": shelf_name, "n": n, "gap": gap, "scenes": 0, "fits": 0, "sequence": 0,
                        "plans_tried": 0, "plans": 0}
                rng = np.random.default_rng([a.seed, n, int(round(1000 * gap)), len(shelf_name)])
                for k in range(a.scenes):
                    try:
                        sc = sample_scene(n, rng, shelf=shelf, min_gap=gap, name=f"{shelf_name}_{n}_{gap}_{k}",
                                          max_tries=a.max_tries)
                    except ValueError:  # the bottles did not fit at this gap: counted as not drawn
                        cell["not_drawn"] = cell.get("not_drawn", 0) + 1
                        continue
                    sc = dataclasses.replace(sc, place=place)
                    t0 = time.perf_counter()
                    orc = feasibility_oracle(sc, seed=cfg.seed, budget=cfg.budget, cfg=cfg.grasps, stpik=cfg.stpik)
                    R = reachable_set(orc, sc.n_objects, sc.n_obstacles)
                    t_seq = time.perf_counter() - t0
                    row = {"shelf": shelf_name, "n": n, "gap": gap, "scene": k, "fits": fit_solvable(orc.planner),
                           "sequence": sc.n_obstacles in R, "graspable_at_start": int(sum(
                               orc(frozenset(), o) for o in range(sc.n_objects))), "reachable": len(R),
                           "queries": orc.stats["unique_queries"], "sequence_s": t_seq, "scene_file": sc.to_dict()}
                    if row["sequence"] and cell["plans_tried"] < a.plans:
                        t0 = time.perf_counter()
                        plan = solve(sc, config=cfg)
                        row.update(plan=plan.feasible, plan_s=time.perf_counter() - t0, plan_times=plan.times,
                                   plan_reasons=list(plan.reasons), relocations=len(plan.sequence) - 1 if plan.sequence else None)
                        cell["plans_tried"] += 1
                        cell["plans"] += int(plan.feasible)
                    rows.append(row)
                    cell["scenes"] += 1
                    cell["fits"] += int(row["fits"])
                    cell["sequence"] += int(row["sequence"])
                    cell["fits_and_sequence"] = cell.get("fits_and_sequence", 0) + int(row["fits"] and row["sequence"])
                    print(f"[{time.perf_counter() - t_start:7.1f}s] {shelf_name} n={n} gap={gap} #{k}: fits {row['fits']}, "
                          f"sequence {row['sequence']} ({row['graspable_at_start']} graspable at start, |R*| "
                          f"{row['reachable']}, {t_seq:.1f} s)" + (f", plan {row['plan']}" if "plan" in row else ""),
                          flush=True)
                cells.append(cell)
                payload.update(cells=cells, rows=rows, wall_s=time.perf_counter() - t_start)
                write_metrics(a.out, payload, config=vars(a))
    payload["uptime_end"] = subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()
    write_metrics(a.out, payload, config=vars(a))
    for c in cells:
        print(f"{c['shelf']:9s} n={c['n']} gap={c['gap']}: fits {c['fits']}/{c['scenes']}, sequence {c['sequence']}/"
              f"{c['scenes']}, complete plans {c['plans']}/{c['plans_tried']}")


if __name__ == "__main__":
    main()
