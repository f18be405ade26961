"""Task planners at scale: solved and optimal fractions, unique motion-planner queries and wall time
per planner on 10-30-object shelves, CPU MuJoCo oracle, both objectives (count, weight).

Scenes: the bundled thesis_10 / thesis_15 and, per size, seeded shelves of
:func:`jaxclutter.planning.generator.generate_scene` (seeds 0..S-1; the scenes are cached as scenario
files under --cache). Planners: every name of ``planning.TASK_PLANNERS`` given with --planners.

One oracle per scene is shared by the planners (its answers do not depend on who asks first, see
``planning.oracle``), and each planner is *charged* as if it ran alone: its wall time is its own
computation plus, for every distinct query it asks, the time that query took when it was first
planned, plus the per-object set-up it would have paid (the static reachability check and the
relocation-independent routes of each object it asks about; every object for a planner that builds
the geometric bounds). A planner stops (unsolved) when its charged time passes --time-limit or its
unique queries pass --max-queries.

Optimal: a cost is optimal when it equals the exact search's where that finished, else the proven
optimum of the bounded A* where that finished (its admissible lower bound equals its cost), else the
best admissible lower bound known (the relaxed optimum); each scene records which reference it has.

    nice python experiments/planning_scale.py --sizes 20 30 --seeds 50 --out results/planning/scale_cpu.json
    python experiments/planning_scale.py --sizes 10 --seeds 2 --planners bounded greedy --out /tmp/s.json  # minutes
"""

import argparse
import math
import subprocess
import time
from pathlib import Path

import numpy as np

from jaxclutter.planning import TASK_PLANNERS, Scene, feasibility_oracle, load_scenario
from jaxclutter.planning.bounds import GeometricBounds
from jaxclutter.planning.generator import GeneratorConfig, generate_scene
from jaxclutter.planning.search import relaxed_optimum
from jaxclutter.utils.report import markdown_table, write_metrics

GEOMETRIC = ("bounded", "bounded_batch")
"""Planners that build the geometric bounds (they touch every object's set-up)."""

COST_TOL = 1e-6


class Budget(Exception):
    """A planner ran past its charged time or query limit."""


class SharedOracle:
    """One scene's oracle, its per-key first-planning times and per-object set-up times."""

    def __init__(self, scene: Scene, checker: str, seed: int):
        self.base = feasibility_oracle(scene, checker=checker, seed=seed)
        self.planner = self.base.planner
        self.times: dict = {}
        self.setup: dict[int, float] = {}
        P = self.planner
        for o in range(scene.n_objects):  # set-up of every object, timed once
            t0 = time.perf_counter()
            P.reachable_grasps(o)
            P._fixed_routes(o)
            self.setup[o] = time.perf_counter() - t0

    def answer(self, keys):
        """Answers of (frozenset, obj) keys, planning (and timing) the new ones; returns (answers, seconds spent)."""
        new = [k for k in dict.fromkeys(keys) if k not in self.times]
        t0 = time.perf_counter()
        if self.base.planner.checker_name == "mujoco" or len(new) == 1:
            for k in new:  # on the CPU a batch is a loop: each query timed alone
                t1 = time.perf_counter()
                self.base(*k)
                self.times[k] = time.perf_counter() - t1
        elif new:  # MJX: one batched call, its time shared equally
            self.base.many(new)
            dt = (time.perf_counter() - t0) / len(new)
            self.times.update({k: dt for k in new})
        return [self.base(*k) for k in keys], time.perf_counter() - t0


class View:
    """A planner's view of a :class:`SharedOracle`: counts its unique queries and charges their times."""

    def __init__(self, shared: SharedOracle, time_limit: float, max_queries: int, geometric: bool):
        self.shared, self.time_limit, self.max_queries = shared, time_limit, max_queries
        self.planner = shared.planner if geometric else None
        self.mine: set = set()
        self.touched: set[int] = set(range(shared.planner.scene.n_objects)) if geometric else set()
        self.charged = sum(shared.setup[o] for o in self.touched)
        self.inside = 0.0  # real seconds spent planning new keys (not the planner's own work)
        self.t0 = time.perf_counter()

    def _ask(self, keys):
        ans, spent = self.shared.answer(keys)
        self.inside += spent
        for k in keys:
            if k not in self.mine:
                self.mine.add(k)
                self.charged += self.shared.times[k]
            if k[1] not in self.touched:
                self.touched.add(k[1])
                self.charged += self.shared.setup[k[1]]
        own = time.perf_counter() - self.t0 - self.inside
        if own + self.charged > self.time_limit or len(self.mine) > self.max_queries:
            raise Budget
        return ans

    def __call__(self, relocated, obj):
        return self._ask([(frozenset(int(i) for i in relocated), int(obj))])[0]

    def many(self, queries):
        return np.array(self._ask([(frozenset(int(i) for i in r), int(o)) for r, o in queries]), bool)


def scenes_for(size: int, seeds: int, cache: Path) -> list[tuple[Scene, dict]]:
    out = []
    if size in (10, 15):
        sc = load_scenario(f"thesis_{size}")
        out.append((sc, {"source": "bundled", "seed": 0}))
    cfg = GeneratorConfig() if size >= 20 else GeneratorConfig(lb_range=(3, 12))
    for seed in range(seeds):
        path = cache / f"packed_{size}_{seed}.json"
        if path.is_file():
            sc = Scene.load(path)
            info = {"source": "generated", "seed": seed, "cached": True}
        else:
            t0 = time.perf_counter()
            sc, info = generate_scene(size, seed, cfg, return_info=True)
            info.update(source="generated", seed=seed, generate_s=time.perf_counter() - t0)
            sc.save(path)
        out.append((sc, info))
    return out


def run_scene(scene: Scene, info: dict, planners, args) -> dict:
    shared = SharedOracle(scene, args.checker, info.get("seed", 0))
    b = GeometricBounds(shared.planner)
    n = scene.n_obstacles
    row = {"name": scene.name, "n_obstacles": n, **{k: v for k, v in info.items() if k != "closure_queries"},
           "setup_s": sum(shared.setup.values()), "objectives": {}}
    for objective in ("count", "weight"):
        w = None if objective == "count" else tuple(float(x) for x in scene.weights)
        res = {}
        for name in planners:
            view = View(shared, args.time_limit, args.max_queries, name in GEOMETRIC)
            t0 = time.perf_counter()
            try:
                r = TASK_PLANNERS[name](view, n, weights=w, seed=args.planner_seed)
                out = {"solved": bool(r.solved) if hasattr(r, "solved") else math.isfinite(r.cost),
                       "cost": float(r.cost), "sequence": list(r.sequence)}
                if hasattr(r, "optimal"):
                    out.update(proven=bool(r.optimal), lower_bound=float(r.lower_bound), inferred=r.inferred,
                               rejected=r.rejected)
            except Budget:
                out = {"solved": False, "cost": math.inf, "sequence": [], "stopped": True}
            own = time.perf_counter() - t0 - view.inside
            out.update(unique_queries=len(view.mine), wall_s=own + view.charged, own_s=own)
            res[name] = out
        lb = relaxed_optimum(b, w)
        if "exact" in res and res["exact"]["solved"]:
            ref, ref_kind = res["exact"]["cost"], "exact"
        elif any(res.get(p, {}).get("proven") and res[p]["solved"] for p in GEOMETRIC):
            p = next(p for p in GEOMETRIC if res.get(p, {}).get("proven") and res[p]["solved"])
            ref, ref_kind = res[p]["cost"], f"proven by {p} (admissible bound = cost)"
        else:
            ref, ref_kind = lb, "relaxed lower bound"
        for out in res.values():
            out["optimal"] = bool(out["solved"] and out["cost"] <= ref + COST_TOL)
        row["objectives"][objective] = {"reference": ref, "reference_kind": ref_kind, "relaxed_lower_bound": lb,
                                        "planners": res}
    return row


def summarise(rows: list[dict], planners) -> tuple[dict, str]:
    summary, lines = {}, []
    sizes = sorted({r["n_obstacles"] for r in rows})
    for objective in ("count", "weight"):
        table = []
        for size in sizes:
            rs = [r["objectives"][objective] for r in rows if r["n_obstacles"] == size]
            for name in planners:
                ps = [r["planners"][name] for r in rs]
                q = np.array([p["unique_queries"] for p in ps], float)
                t = np.array([p["wall_s"] for p in ps], float)
                s = {"scenes": len(ps), "solved": float(np.mean([p["solved"] for p in ps])),
                     "optimal": float(np.mean([p["optimal"] for p in ps])),
                     "queries_median": float(np.median(q)), "queries_p90": float(np.percentile(q, 90)),
                     "queries_max": float(q.max()), "queries_all": q.tolist(),
                     "wall_s_median": float(np.median(t)), "wall_s_max": float(t.max())}
                if name != "exact" and "exact" in planners:
                    ratio = [r["planners"]["exact"]["unique_queries"] / max(1, r["planners"][name]["unique_queries"])
                             for r in rs if r["planners"][name]["optimal"]]
                    s["exact_over_this_queries"] = ratio
                    s["exact_over_this_median"] = float(np.median(ratio)) if ratio else math.nan
                summary.setdefault(objective, {}).setdefault(str(size), {})[name] = s
                table.append([size, name, s["scenes"], f"{s['solved']:.2f}", f"{s['optimal']:.2f}",
                              f"{s['queries_median']:.0f} / {s['queries_p90']:.0f} / {s['queries_max']:.0f}",
                              f"{s['wall_s_median']:.1f} / {s['wall_s_max']:.1f}",
                              "" if "exact_over_this_median" not in s else f"{s['exact_over_this_median']:.1f}"])
        lines.append(f"### objective: {objective}\n")
        lines.append(markdown_table(["N_o", "planner", "scenes", "solved", "optimal", "unique queries (median / p90 / max)",
                                     "wall s (median / max)", "exact / this queries (median)"], table))
    return summary, "\n".join(lines)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", required=True)
    ap.add_argument("--sizes", type=int, nargs="+", default=[10, 15, 20, 30])
    ap.add_argument("--seeds", type=int, default=50, help="generated scenes per size (seeds 0..seeds-1)")
    ap.add_argument("--planners", nargs="+", default=["exact", "qtree", "qtree_thesis", "greedy", "rnd_b",
                                                       "bounded", "bounded_batch"])
    ap.add_argument("--time-limit", type=float, default=120.0, help="charged seconds per planner and scene")
    ap.add_argument("--max-queries", type=int, default=3000, help="unique queries per planner and scene")
    ap.add_argument("--checker", default="mujoco", choices=["mujoco", "mjx"])
    ap.add_argument("--planner-seed", type=int, default=0)
    ap.add_argument("--cache", default="runs/planning_scale_scenes", help="generated scenario files")
    args = ap.parse_args()
    bad = [p for p in args.planners if p not in TASK_PLANNERS]
    if bad:
        ap.error(f"unknown planners {bad}; registered: {sorted(TASK_PLANNERS)}")
    cache = Path(args.cache)
    cache.mkdir(parents=True, exist_ok=True)
    load = subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()
    rows = []
    out = Path(args.out)
    for size in args.sizes:
        for sc, info in scenes_for(size, args.seeds, cache):
            t0 = time.perf_counter()
            rows.append(run_scene(sc, info, args.planners, args))
            o = rows[-1]["objectives"]
            print(f"{sc.name} ({time.perf_counter() - t0:.0f} s): " + "; ".join(
                f"{obj}: " + ", ".join(f"{p} {o[obj]['planners'][p]['cost']:.2f}/{o[obj]['planners'][p]['unique_queries']}"
                                        for p in args.planners) for obj in o), flush=True)
            summary, md = summarise(rows, args.planners)
            write_metrics(out, {"uptime_start": load, "uptime_end": subprocess.run(["uptime"], capture_output=True,
                                                                                   text=True).stdout.strip(),
                                "summary": summary, "scenes": rows, "table_md": md}, config=vars(args))
    out.with_suffix(".md").write_text(md + "\n")
    print(md)


if __name__ == "__main__":
    main()
