"""Complete relocation plans of the bundled scenarios, with per-stage times (``planning.solve``).

Solves every scenario of ``data/scenarios`` (or ``--scenarios``) with the full solve config on the CPU
and records, per scenario: feasible or not, the sequence, the relocations, the task planner's oracle
queries, the seconds per stage (task sequence, step motions, re-simulation, total), the planner's and
the re-simulation's checks (collision-free, speed / torque ratios to the limits), and the reasons when
there is no plan. ``uptime`` is recorded before and after (the machine is shared: time at a quiet moment).

    python experiments/planning_solve_times.py --out results/planning/solve_times.json [--plans runs/plans]
"""

from __future__ import annotations

import argparse
import dataclasses
import subprocess
import time

from jaxclutter.planning import load_scenario, object_name, scenario_names, solve, solve_and_write
from jaxclutter.planning.solve import SolveConfig
from jaxclutter.utils.report import write_metrics


def _uptime() -> str:
    return subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="results/planning/solve_times.json")
    ap.add_argument("--scenarios", default=",".join(scenario_names()))
    ap.add_argument("--plans", default=None, help="also write each plan's files into PLANS/<scenario>/")
    ap.add_argument("--repeats", type=int, default=1, help="solves per scenario (times: the fastest, and all)")
    a = ap.parse_args()
    payload = {"uptime_before": _uptime(), "scenarios": {}}
    for name in a.scenarios.split(","):
        sc = load_scenario(name)
        runs = []
        for _ in range(a.repeats):
            t0 = time.perf_counter()
            if a.plans:
                plan, _ = solve_and_write(sc, f"{a.plans}/{name}", config=SolveConfig(), frames=40)
            else:
                plan = solve(sc, config=SolveConfig())
            runs.append((time.perf_counter() - t0, plan))
        wall, plan = min(runs, key=lambda r: r[0])
        payload["scenarios"][name] = {
            "n_obstacles": sc.n_obstacles, "feasible": plan.feasible, "planner": plan.planner,
            "sequence": [object_name(sc, o) for o in plan.sequence],
            "relocations": max(0, len(plan.sequence) - 1), "oracle_queries": plan.queries,
            "times_s": plan.times, "wall_s": wall, "wall_s_all": [r[0] for r in runs],
            "motion_s": sum(st.motion.traj.duration for st in plan.steps),
            "grasps": [plan_step.motion.grasp.kind for plan_step in plan.steps],
            "checks": plan.checks, "reasons": list(plan.reasons), "replans": list(plan.replans),
        }
        print(f"{name}: feasible {plan.feasible}, {' -> '.join(payload['scenarios'][name]['sequence']) or '-'}, "
              f"times " + ", ".join(f"{k} {v:.1f}" for k, v in plan.times.items()) + f" s; {_uptime()}", flush=True)
        write_metrics(a.out, payload, config={"solve": dataclasses.asdict(SolveConfig()), **vars(a)})
    payload["uptime_after"] = _uptime()
    write_metrics(a.out, payload, config={"solve": dataclasses.asdict(SolveConfig()), **vars(a)})


if __name__ == "__main__":
    main()
