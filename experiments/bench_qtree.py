"""Chapter-3 planning benchmark: Q-Tree variants, the fixed method, baselines, random scenes (thesis Tables 3.1-3.6).

    python experiments/bench_qtree.py --out results/planning/qtree_synthetic_50runs_and_baselines.json
        [--sections default,variants,baselines,random,sweep] [--scenes synthetic-5,...] [--real --scenes thesis_5,...] [--runs 50] [--smoke]

Writes one JSON per call with ``jaxclutter.utils.report.write_metrics`` (re-written after every section,
so a cut-off run keeps what it finished) and the Markdown tables beside it (``.md``).
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from pathlib import Path

from jaxclutter.planning import benchmark as b
from jaxclutter.planning import synthetic
from jaxclutter.utils.io import atomic_write_text
from jaxclutter.utils.report import markdown_table, write_metrics


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", default="results/planning/qtree_synthetic_50runs_and_baselines.json")
    p.add_argument("--sections", default="default,variants,baselines,random,sweep")
    p.add_argument("--scenes", default="synthetic-5,synthetic-10,synthetic-15")
    p.add_argument("--runs", type=int, default=50)
    p.add_argument("--runs15", type=int, default=None, help="runs for scenes with >= 15 obstacles")
    p.add_argument("--random-scenes", type=int, default=100)
    p.add_argument("--random-sizes", default="5,10,15")
    p.add_argument("--sweep-scenes", default="synthetic-5")
    p.add_argument("--random-runs", type=int, default=3, help="trainings per random scene")
    p.add_argument("--methods", default="thesis method,default (fixed),set-keyed ablation",
                   help="rows of the default section")
    p.add_argument("--real", action="store_true",
                   help="scenes = data/scenarios names (e.g. thesis_5,thesis_10) on the CPU MuJoCo oracle, one cached "
                        "oracle shared by all trainings of a scene (MP_q still counted per training)")
    p.add_argument("--smoke", action="store_true", help="2 runs, 3 random scenes, 5 obstacles only")
    a = p.parse_args()
    if a.smoke:
        a.runs, a.random_scenes, a.scenes, a.random_sizes, a.runs15 = 2, 3, "synthetic-5", "5", 2
    sections = a.sections.split(",")
    all_scenes = synthetic.thesis_like_scenes()
    probs = ([b.real_problem(s) for s in a.scenes.split(",")] if a.real
             else [b.synthetic_problem(all_scenes[s]) for s in a.scenes.split(",")])
    out = Path(a.out)
    payload: dict = {"sections": {}, "optimum": {}}
    md: list[str] = []
    t_start = time.perf_counter()

    def runs_for(prob):
        return a.runs15 if (a.runs15 and prob.n_obstacles >= 15) else a.runs

    def save():
        payload["wall_s_total"] = time.perf_counter() - t_start
        write_metrics(out, payload, config=vars(a))
        atomic_write_text(out.with_suffix(".md"), "\n\n".join(md) + "\n")

    opts = {}
    for prob in probs:
        for obj in b.OBJECTIVES:
            opt = b.optimum(prob, obj)
            opts[prob.name, obj] = opt
            payload["optimum"][f"{prob.name}/{obj}"] = {"cost": opt.cost, "sequence": list(opt.sequence),
                                                        "exact_unique_queries": opt.mp_queries.unique}
    def say(stage: str, done: int = 0, total: int = 0) -> None:
        count = f" {done}/{total}" if total else ""
        print(f"[{time.perf_counter() - t_start:7.1f}s] {stage}{count}", flush=True)

    if "default" in sections:
        rows = []
        for prob in probs:
            for obj in b.OBJECTIVES:
                opt = opts[prob.name, obj]
                known = {"thesis method": b.THESIS_METHOD, "default (fixed)": b.FIXED_METHOD,
                         "set-keyed ablation": dataclasses.replace(b.FIXED_METHOD, key="set")}
                for label in a.methods.split(","):
                    say(f"default {prob.name} {obj} {label}")
                    r = b.summarise(prob, obj, opt.cost, runs=runs_for(prob), keep_qbar=True, config=known[label])
                    rows.append({"scene": prob.name, "objective": obj, "method": label,
                                 "exact_unique": opt.mp_queries.unique, **r})
                    payload["sections"]["default"] = rows
                    save()
        md.append("### H-eps-G_d: thesis method vs the fixed defaults\n\n" + markdown_table(*b.cells(
            rows, [("scene", "scene"), ("objective", "objective"), ("method", "method"), ("runs", "runs"),
                   ("optimal_fraction", "optimal"), ("gap", "gap"), ("E_ss", "E_ss"), ("E_1st", "E_1st"),
                   ("MP_q_raw", "MP_q raw"), ("MP_q_unique", "MP_q unique"), ("MP_q_unique_max", "max unique"),
                   ("exact_unique", "exact queries"), ("wall_s", "wall [s]")])))
        figdir = out.parent / "figures"
        b.plot_convergence({f"{r['scene']} {r['objective']} {r['method']}": r["qbar"] for r in rows
                            if r["objective"] == "count"}, figdir / f"{out.stem}_convergence.png",
                           "Qbar_h / Qbar_inf (seed 0)")
        save()
    if "variants" in sections:
        for prob in probs:
            for obj in b.OBJECTIVES:
                for label, m in (("thesis", b.THESIS_METHOD), ("fixed", b.FIXED_METHOD)):
                    rows = b.variants(prob, obj, opts[prob.name, obj].cost, runs=runs_for(prob), method=m, progress=say)
                    payload["sections"][f"variants/{prob.name}/{obj}/{label}"] = rows
                    md.append(f"### Six variants, {prob.name}, {obj}, {label} method "
                              f"(exact: {opts[prob.name, obj].mp_queries.unique} queries)\n\n"
                              + markdown_table(*b.cells(rows, b.VARIANT_COLUMNS)))
                    if obj == "count":
                        b.plot_bars(rows, out.parent / "figures" / f"qtree_bars_{prob.name}_{label}.png",
                                    f"{prob.name}, {label} method")
                    save()
    if "baselines" in sections:
        for prob in probs:
            for obj in b.OBJECTIVES:
                say(f"baselines {prob.name} {obj}")
                opt = opts[prob.name, obj]
                # DQN gets the default Q-Tree's mean unique queries when that section ran, else 2x exact's
                qt = [r for r in payload["sections"].get("default", [])
                      if r["scene"] == prob.name and r["objective"] == obj and r["method"] == "default (fixed)"]
                budget = int(round(qt[0]["MP_q_unique"])) if qt else max(50, 2 * opt.mp_queries.unique)
                rows = b.baseline_rows(prob, obj, opt, runs=a.runs, dqn_budget=budget, dqn_runs=1 if a.smoke else 3)
                payload["sections"][f"baselines/{prob.name}/{obj}"] = rows
                md.append(f"### Baselines, {prob.name}, {obj}\n\n"
                          + markdown_table(*b.cells(rows, b.BASELINE_COLUMNS)))
                save()
    if "random" in sections:
        for obj in b.OBJECTIVES:
            rows = b.random_scenes([int(x) for x in a.random_sizes.split(",")], a.random_scenes,
                                   runs=1 if a.smoke else a.random_runs, objective=obj, progress=say)
            payload["sections"][f"random/{obj}"] = rows
            md.append(f"### Random scenes ({a.random_scenes} per size), {obj}, default Q-Tree\n\n" + markdown_table(*b.cells(
                rows, [("n_obstacles", "N_o"), ("optimal_relocations", "optimal relocations"), ("scenes", "scenes"),
                       ("optimal_fraction", "optimal"), ("all_optimal_scenes", "scenes all-optimal"),
                       ("MP_q_raw", "MP_q raw"), ("MP_q_unique", "MP_q unique"), ("exact_unique", "exact queries"),
                       ("E_ss", "E_ss"), ("wall_s", "wall [s]")])))
            save()
    if "sweep" in sections:
        for name in a.sweep_scenes.split(","):
            prob = b.synthetic_problem(all_scenes[name])
            for obj in b.OBJECTIVES:
                rows = b.sweep(prob, obj, opts.get((prob.name, obj), b.optimum(prob, obj)).cost, runs=a.runs,
                               method=b.THESIS_METHOD, progress=say)
                payload["sections"][f"sweep/{name}/{obj}"] = rows
                md.append(f"### alpha x gamma sweep, {name}, {obj} (thesis method otherwise)\n\n" + markdown_table(*b.cells(
                    rows, [("alpha", "alpha"), ("gamma", "gamma")] + b.VARIANT_COLUMNS)))
                save()
    save()
    say(f"wrote {out}")


if __name__ == "__main__":
    main()
