"""The planning chapter (thesis ch. 3): its config, ``run`` and ``reproduce``, and one Q-Tree training
with its outputs (``jaxclutter planning train``).

``run`` draws the bundled shelf scenes like Fig. 3.5 / 3.16 with a planned reach, relocates them with
the greedy planner on the CPU feasibility oracle (Fig. 3.2) and records the oracle's statistics, then
runs the Q-Tree benchmark (:func:`~jaxclutter.planning.benchmark.quick_section`).
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path
from typing import Any

import numpy as np

from jaxclutter.planning import baselines, benchmark, qtree
from jaxclutter.planning.figures import draw_scene
from jaxclutter.planning.oracle import feasibility_oracle
from jaxclutter.planning.scene import Scene, load_scenario, object_name
from jaxclutter.planning.solve import SolveConfig, solve_and_write
from jaxclutter.utils.report import Progress, markdown_table, silent, write_metrics, write_report

SCENARIOS = ("thesis_5", "thesis_10", "thesis_15")


@dataclasses.dataclass(frozen=True)
class PlanningConfig:
    """The planning chapter's knobs (the CLI's ``--quick`` and ``reproduce --quick`` both use :meth:`quick`).

    Attributes:
      scenarios: bundled scenes drawn and relocated greedily on the CPU oracle.
      runs: Q-Tree trainings (seeds 0..runs-1) per benchmark row.
      qtree: the Q-Tree method of ``planning train`` and of the benchmark's "default" rows.
      oracle_seed: seed of the motion planner's sampling.
      solve: the settings of complete plans (``planning solve``, :func:`~jaxclutter.planning.solve`).
      solve_scenarios: bundled scenes the chapter writes complete plans of.
    """

    scenarios: tuple[str, ...] = SCENARIOS
    runs: int = 50
    qtree: qtree.QTreeConfig = qtree.QTreeConfig()
    oracle_seed: int = 0
    solve: SolveConfig = SolveConfig()
    solve_scenarios: tuple[str, ...] = ("thesis_5", "thesis_15")

    def __post_init__(self) -> None:
        if isinstance(self.runs, bool) or not isinstance(self.runs, int) or self.runs < 1:
            raise ValueError(f"runs must be an int >= 1, got {self.runs!r}")

    @classmethod
    def quick(cls, **changes) -> "PlanningConfig":
        """10 trainings per row, E_max = 500, the quick grasp set and one complete plan (thesis_5)."""
        return cls(**{"runs": 10, "qtree": qtree.QTreeConfig.quick(), "solve": SolveConfig.quick(),
                      "solve_scenarios": ("thesis_5",), **changes})


def _greedy(orc, scene: Scene) -> tuple[list[int], list[frozenset]]:
    """Relocates feasible obstacles (lightest first) until the target is feasible: one solution."""
    rel: frozenset = frozenset()
    order = []
    while not orc(rel, scene.n_obstacles):
        free = [o for o in range(scene.n_obstacles) if o not in rel and orc(rel, o)]
        if not free:
            return order, []
        o = min(free, key=lambda i: scene.weights[i])
        order.append(o)
        rel = rel | {o}
    return order, [rel]


TITLE = "Clutter planning: shelf scenes, feasibility oracle, Q-Tree and complete plans (thesis ch. 3)"


def run(config: PlanningConfig, out: Path, progress: Progress = silent) -> dict[str, Any]:
    """Runs the chapter into ``out`` (pictures, complete plans, ``metrics.json``, ``report.md`` and
    ``report.html``) and returns the metrics.

    Returns:
      dict with ``scenarios`` (per bundled scene: feasible objects at the start, the greedy order,
      oracle statistics, wall time), ``qtree`` (the benchmark's metrics) and ``markdown`` (the
      chapter's text: tables and figure links relative to the report folder).
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    metrics: dict = {"scenarios": {}}
    lines = ["Shelf scenes (thesis Fig. 3.5/3.16 style; target red, obstacles darker = heavier) and the "
             "CPU feasibility oracle of Fig. 3.2 (Cartesian RRT-Connect, STPIK check, MuJoCo collision check).", "",
             "| scenario | obstacles | feasible at start | greedy solution (lightest feasible first) | unique queries | median query [ms] | total [s] |",
             "|---|---|---|---|---|---|---|"]
    for k, name in enumerate(config.scenarios):
        sc = load_scenario(name)
        orc = feasibility_oracle(sc, seed=config.oracle_seed)
        t0 = time.perf_counter()
        start = [o for o in range(sc.n_objects) if orc(frozenset(), o)]
        order, _ = _greedy(orc, sc)
        dt = time.perf_counter() - t0
        st = orc.stats
        med = 1e3 * float(np.median(st["query_times"]))
        seq = " -> ".join(object_name(sc, o) for o in order) + " -> T"
        metrics["scenarios"][name] = {"n_obstacles": sc.n_obstacles, "feasible_at_start": start,
                                      "greedy_order": order, "unique_queries": st["unique_queries"],
                                      "raw_queries": st["raw_queries"], "median_query_ms": med, "time_s": dt}
        lines.append(f"| {name} | {sc.n_obstacles} | {', '.join(object_name(sc, o) for o in start)} | {seq} | "
                     f"{st['unique_queries']} | {med:.1f} | {dt:.1f} |")
        first = next((orc.plan(frozenset(), o) for o in start), None)
        draw_scene(sc, out / f"{name}.png", plan=first, robot=orc.planner.robot,
                   title=f"{name}: planned reach of {object_name(sc, first.obj)}" if first else name)
        progress(f"planning: {name}: {len(start)} feasible at start, greedy {seq}, "
                 f"{st['unique_queries']} queries, {dt:.1f} s", k + 1, len(config.scenarios))
    lines += ["", *[f"![{n}]({out.name}/{n}.png)" for n in config.scenarios], ""]
    md, qm = benchmark.quick_section(out, runs=config.runs, progress=progress)
    lines += ["", "### Q-Tree task planner", "", md]
    metrics["qtree"] = qm
    metrics["plans"] = {}
    if config.solve_scenarios:
        lines += ["", "### Complete relocation plans (planning solve)", "",
                  "| scenario | feasible | sequence | relocations | motion [s] | plan time [s] | re-simulation |",
                  "|---|---|---|---|---|---|---|"]
    for name in config.solve_scenarios:
        sc = load_scenario(name)
        plan, _ = solve_and_write(sc, out / f"plan_{name}", config=config.solve, frames=30, progress=progress)
        rs = plan.checks.get("resim", {})
        metrics["plans"][name] = {"feasible": plan.feasible, "sequence": list(plan.sequence), "times_s": plan.times,
                                  "motion_s": sum(st.motion.traj.duration for st in plan.steps),
                                  "resim_ok": rs.get("ok"), "reasons": list(plan.reasons),
                                  "folder": f"plan_{name}"}
        seq = " -> ".join(object_name(sc, o) for o in plan.sequence) or "-"
        lines.append(f"| {name} | {plan.feasible} | {seq} | {max(0, len(plan.sequence) - 1)} | "
                     f"{metrics['plans'][name]['motion_s']:.0f} | {plan.times['total']:.1f} | "
                     f"{'clean' if rs.get('ok') else rs.get('problem', '-')} |")
        if plan.steps:
            lines.append(f"\n![{name} step 1]({out.name}/plan_{name}/step_1.png)\n")
    write_metrics(out / "metrics.json", metrics, config=config)
    write_report(out, TITLE, "\n".join(lines).replace(f"]({out.name}/", "]("))
    metrics["markdown"] = "\n".join(lines)
    return metrics


def reproduce(out: Path, quick: bool = True, progress: Progress = silent):
    """The chapter entry of ``jaxclutter reproduce``: :func:`run` with :meth:`PlanningConfig.quick` or the full config."""
    from jaxclutter.reproduce import ChapterResult

    m = run(PlanningConfig.quick() if quick else PlanningConfig(), out, progress)
    md = m.pop("markdown")
    summary = [f"{n}: greedy {v['greedy_order']} -> T, {v['unique_queries']} oracle queries"
               for n, v in m["scenarios"].items()]
    return ChapterResult(title=TITLE, markdown=md, summary=summary, metrics=m)


def train_one(problem: benchmark.Problem, config: qtree.QTreeConfig, out: Path | None, *, objective: str = "count",
              seed: int = 0, scene: Scene | None = None, progress: Progress = silent) -> dict[str, Any]:
    """One Q-Tree training against the exact optimum (``jaxclutter planning train``).

    With ``out``: writes ``out/train.json`` (the sequence, its cost, the exact optimum, E_ss, E_1st,
    MP_q, the tree's size; the Q-Tree config under ``config``), ``out/train.png`` (Qbar_h / Qbar_inf
    and the relocation order drawn on the scene) and ``out/report.md`` / ``report.html``.

    Args:
      problem: the oracle and its scene's counts. config: the Q-Tree method. out: folder or None.
      objective: "count" or "weight". seed: the policy's seed. scene: the shelf scene drawn (None for
        a synthetic problem: its discs are drawn). progress: a Progress callback.

    Returns:
      the metrics written to ``train.json``.
    """
    w = benchmark.objective_weights(problem, objective)
    t0 = time.perf_counter()
    opt = baselines.exact(problem.oracle, problem.n_obstacles, weights=w)
    t_exact = time.perf_counter() - t0
    t0 = time.perf_counter()
    r = qtree.train(problem.oracle, problem.n_obstacles, config, weights=w, seed=seed, optimal_cost=opt.cost,
                    progress=progress)
    t_qtree = time.perf_counter() - t0
    metrics = {
        "problem": problem.name, "objective": objective, "seed": seed,
        "sequence": list(r.sequence), "cost": r.cost, "solved": r.solved,
        "optimal": r.solved and abs(r.cost - opt.cost) <= qtree.COST_TOL,
        "exact": {"sequence": list(opt.sequence), "cost": opt.cost, "solved": opt.solved,
                  "unique_queries": opt.mp_queries.unique, "wall_s": t_exact},
        "E_ss": r.episodes_to_converge, "converged": r.converged, "E_1st": r.first_optimal_episode,
        "MP_q_raw": r.mp_queries.raw, "MP_q_unique": r.mp_queries.unique, "tree_nodes": r.tree_nodes,
        "tree_edges": r.tree_edges, "gamma": r.gamma, "wall_s": t_qtree, "qbar": list(r.qbar),
    }
    if out is not None:
        from jaxclutter.planning.figures import draw_training

        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        metrics["figure"] = draw_training(problem, r, opt, out / "train.png", scene=scene)
        write_metrics(out / "train.json", metrics, config=config)
        seq = " -> ".join(str(o) for o in r.sequence) or "-"
        rows = [["Q-Tree", seq, r.cost, r.mp_queries.unique, r.episodes_to_converge, r.first_optimal_episode],
                ["exact", " -> ".join(str(o) for o in opt.sequence) or "-", opt.cost, opt.mp_queries.unique, None, None]]
        write_report(out, f"Q-Tree training: {problem.name}",
                     f"Objective {objective}, policy {config.policy}, {config.search} search, seed {seed}.\n\n"
                     + markdown_table(["planner", "sequence", "cost", "unique queries", "E_ss", "E_1st"], rows)
                     + "\n\n![training](train.png)\n")
    return metrics
