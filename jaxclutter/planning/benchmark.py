"""The chapter-3 planning benchmark (thesis Tables 3.1-3.6, Figs. 3.6-3.15) as importable code, host-side.

A *problem* is an oracle with its obstacle count, weights and a name. For each problem and objective
("count": fewest relocations, reward r1; "weight": least total weight Eq. 3.17, reward r2) the exact
baseline gives the optimum and its query count; every Q-Tree setting is trained ``runs`` times from
scratch (seeds 0..runs-1) and summarised by E_ss, MP_q (raw = explored tree edges as the thesis counts,
unique = distinct (set, object) oracle calls), E_1st, the fraction of runs whose read-off sequence is
optimal, the mean optimality gap and the wall time per training.

Entry points: :func:`summarise` (one setting), :func:`variants` (the six policy x search variants),
:func:`sweep` (alpha x gamma), :func:`random_scenes` (seeded scenes grouped by optimal relocation
count), :func:`baseline_rows`, :func:`quick_section` (the reproduction chapter's quick part) and
:func:`cells` (rows for :func:`jaxclutter.utils.report.markdown_table`). Library code: no printing;
``progress`` callbacks (:class:`~jaxclutter.utils.report.Progress`).
"""

from __future__ import annotations

import dataclasses
import math
import statistics
import time
from pathlib import Path
from typing import Any, Callable, Sequence

from jaxclutter.planning import baselines, qtree, synthetic
from jaxclutter.utils.report import Progress, figure, markdown_table, save_figure, silent

VARIANTS = tuple((p, s) for s in ("breadth", "depth") for p in qtree.POLICIES)
ALPHAS = (0.3, 0.5, 1.0)
GAMMAS = (0.9, 0.5, 0.1)
OBJECTIVES = ("count", "weight")
THESIS_METHOD = qtree.QTreeConfig.thesis()
"""The thesis's method: edges start at 0, alpha 0.5, gamma 0.9 for both rewards, eps0 = 1, no pruning or replay."""
FIXED_METHOD = qtree.QTreeConfig()
"""This project's fixed method (optimistic edges, gamma 0.9 / 1.0 for r1 / r2, pruning, replay)."""


@dataclasses.dataclass(frozen=True)
class Problem:
    """A planning problem: the oracle and what the planners need to know.

    Attributes:
      name: label for tables.
      oracle: ``oracle(relocated, obj) -> bool`` (may be shared and cached across trainings).
      n_obstacles: N_o.
      weights: phi_i [kg] per obstacle.
      scene: the shelf scene behind a motion-planner oracle (None for a synthetic one).
    """

    name: str
    oracle: Callable[[frozenset, int], bool]
    n_obstacles: int
    weights: tuple[float, ...]
    scene: Any = None


def synthetic_problem(scene: synthetic.SyntheticScene) -> Problem:
    """A :class:`Problem` on the synthetic oracle of ``scene``."""
    return Problem(scene.name, synthetic.SyntheticOracle(scene), scene.n_obstacles, tuple(scene.weights))


def real_problem(name: str, *, checker: str = "mujoco", seed: int = 0) -> Problem:
    """A :class:`Problem` on the motion-planner oracle of a shipped scenario (``data/scenarios/<name>.json``).

    One cached ``planning.feasibility_oracle`` per problem: trainings that share it pay each (set, object)
    query once in wall time, while :func:`qtree.train` still counts MP_q per training.
    """
    from jaxclutter import planning

    scene = planning.load_scenario(name)
    return Problem(name, planning.feasibility_oracle(scene, checker=checker, seed=seed), scene.n_obstacles,
                   tuple(float(x) for x in scene.weights), scene)


def file_problem(path: str, *, oracle: str = "mujoco", seed: int = 0) -> Problem:
    """A :class:`Problem` from a scenario file or name: "synthetic-5/10/15", a shipped scenario name, or a path.

    Args:
      path: the scene.
      oracle: "mujoco" (the motion planner; CPU MuJoCo) or "synthetic" (the geometric stand-in of
        :mod:`synthetic` on the file's bottle positions).
    """
    sc = synthetic.thesis_like_scenes()
    if path in sc:
        return synthetic_problem(sc[path])
    if oracle not in ("mujoco", "synthetic"):
        raise ValueError(f"oracle must be 'mujoco' or 'synthetic', got {oracle!r}")
    from jaxclutter import planning

    scene = planning.load_scenario(path)
    name = Path(path).stem
    if oracle == "synthetic":
        xy = [tuple(map(float, o)) for o in scene.obstacles] + [tuple(map(float, scene.target))]
        return synthetic_problem(synthetic.make_scene(xy, scene.weights, name=f"{name} (synthetic oracle)",
                                                      radius=float(scene.radius)))
    return Problem(name, planning.feasibility_oracle(scene, seed=seed), scene.n_obstacles,
                   tuple(float(x) for x in scene.weights), scene)


def objective_weights(problem: Problem, objective: str) -> tuple[float, ...] | None:
    """The ``weights`` argument for an objective: None for "count" (r1), the problem's for "weight" (r2)."""
    if objective not in OBJECTIVES:
        raise ValueError(f"objective must be one of {OBJECTIVES}, got {objective!r}")
    return None if objective == "count" else problem.weights


def optimum(problem: Problem, objective: str) -> baselines.PlanResult:
    """The exact baseline's answer (lazy Dijkstra) for an objective."""
    return baselines.exact(problem.oracle, problem.n_obstacles, weights=objective_weights(problem, objective))


def _mean(xs: Sequence[float]) -> float:
    return float(statistics.fmean(xs)) if xs else math.nan


def summarise(problem: Problem, objective: str, opt_cost: float, *, runs: int = 50,
              config: qtree.QTreeConfig = FIXED_METHOD, keep_qbar: bool = False) -> dict[str, Any]:
    """Trains ``runs`` Q-Trees (seeds 0..runs-1) with one :class:`~qtree.QTreeConfig` and summarises them.

    Returns:
      dict with E_ss, MP_q_raw, MP_q_unique (means), E_1st (mean over runs that found the optimum),
      optimal_fraction, gap (mean cost - optimum over solved runs), unsolved (count), wall_s (mean per
      training [s]) and, with ``keep_qbar``, the first run's Qbar_h history.
    """
    w = objective_weights(problem, objective)
    res = []
    t0 = time.perf_counter()
    for seed in range(runs):
        res.append(qtree.train(problem.oracle, problem.n_obstacles, config, weights=w, optimal_cost=opt_cost,
                               seed=seed))
    wall = (time.perf_counter() - t0) / runs
    solved = [r for r in res if r.solved]
    out = {
        "policy": config.policy, "search": config.search, "runs": runs,
        "E_ss": _mean([r.episodes_to_converge for r in res]),
        "converged_fraction": sum(r.converged for r in res) / runs,
        "MP_q_raw": _mean([r.mp_queries.raw for r in res]),
        "MP_q_unique": _mean([r.mp_queries.unique for r in res]),
        "MP_q_unique_max": max(r.mp_queries.unique for r in res),
        "E_1st": _mean([r.first_optimal_episode for r in res if r.first_optimal_episode is not None]),
        "optimal_fraction": sum(abs(r.cost - opt_cost) <= 1e-6 for r in res) / runs,
        "gap": _mean([r.cost - opt_cost for r in solved]),
        "unsolved": runs - len(solved),
        "tree_nodes": _mean([r.tree_nodes for r in res]),
        "wall_s": wall,
        "gamma": res[0].gamma,
        "settings": dataclasses.asdict(config),
    }
    if keep_qbar:
        out["qbar"] = list(res[0].qbar)
    return out


def variants(problem: Problem, objective: str, opt_cost: float, *, runs: int = 50,
             method: qtree.QTreeConfig = FIXED_METHOD, progress: Progress = silent
             ) -> list[dict[str, Any]]:
    """The six policy x search variants of one method, problem and objective (thesis Tables 3.1-3.3,
    3.4-3.6 rows); ``progress(stage, done, total)`` after each variant."""
    rows = []
    for k, (policy, search) in enumerate(VARIANTS):
        rows.append(summarise(problem, objective, opt_cost, runs=runs,
                              config=dataclasses.replace(method, policy=policy, search=search)))
        progress(f"{problem.name} {objective} variants", k + 1, len(VARIANTS))
    return rows


def sweep(problem: Problem, objective: str, opt_cost: float, *, runs: int = 50,
          method: qtree.QTreeConfig = THESIS_METHOD, alphas: Sequence[float] = ALPHAS,
          gammas: Sequence[float] = GAMMAS, progress: Progress = silent) -> list[dict[str, Any]]:
    """The alpha x gamma parametric analysis (thesis Tables 3.4-3.6) over the six variants of ``method``."""
    rows = []
    for a in alphas:
        for g in gammas:
            for row in variants(problem, objective, opt_cost, runs=runs,
                                method=dataclasses.replace(method, alpha=a, gamma=g), progress=progress):
                rows.append({**row, "alpha": a, "gamma": g})
    return rows


def baseline_rows(problem: Problem, objective: str, opt: baselines.PlanResult, *, runs: int = 50,
                  dqn_budget: int | None = None, dqn_runs: int = 3) -> list[dict[str, Any]]:
    """Exact (lazy and batched), greedy, RND_b (``runs`` seeds) and DQN (``dqn_runs`` seeds) on one problem."""
    w = objective_weights(problem, objective)
    n = problem.n_obstacles

    def row(name, results, t):
        return {"method": name, "runs": len(results),
                "optimal_fraction": sum(abs(r.cost - opt.cost) <= 1e-6 for r in results) / len(results),
                "gap": _mean([r.cost - opt.cost for r in results if r.solved]),
                "MP_q_raw": _mean([r.mp_queries.raw for r in results]),
                "MP_q_unique": _mean([r.mp_queries.unique for r in results]), "wall_s": t / len(results)}

    out = [row("exact (lazy Dijkstra)", [opt], math.nan)]  # opt was computed by the caller: wall not timed here
    t0 = time.perf_counter()
    eager = baselines.exact(problem.oracle, n, weights=w, lazy=False)
    out.append(row("exact (batched frontier)", [eager], time.perf_counter() - t0))
    t0 = time.perf_counter()
    out.append(row("greedy", [baselines.greedy(problem.oracle, n, weights=w)], time.perf_counter() - t0))
    t0 = time.perf_counter()
    rnd = [baselines.rnd_b(problem.oracle, n, weights=w, seed=s) for s in range(runs)]
    out.append(row("RND_b", rnd, time.perf_counter() - t0))
    if dqn_budget is not None and dqn_runs > 0:
        t0 = time.perf_counter()
        dq = [baselines.dqn(problem.oracle, n, weights=w, query_budget=int(dqn_budget), seed=s)
              for s in range(dqn_runs)]
        out.append(row(f"DQN (budget {int(dqn_budget)} unique queries)", dq, time.perf_counter() - t0))
    return out


def random_scenes(sizes: Sequence[int] = (5, 10, 15), scenes: int = 100, *, runs: int = 5, objective: str = "count",
                  seed0: int = 1000, config: qtree.QTreeConfig = FIXED_METHOD,
                  progress: Progress = silent) -> list[dict[str, Any]]:
    """Seeded random synthetic scenes per size, a Q-Tree (``config``) ``runs`` times each, grouped by optimum.

    Returns:
      one row per (size, optimal number of relocations): scenes, optimal fraction over all runs, mean
      MP_q (raw / unique), the exact baseline's mean unique queries, mean E_ss.
    """
    groups: dict[tuple[int, int], list[dict[str, Any]]] = {}
    for n in sizes:
        for k in range(scenes):
            progress(f"random scenes n={n} ({objective})", k, scenes)
            prob = synthetic_problem(synthetic.random_scene(n, seed0 + k))
            opt = optimum(prob, objective)
            count_opt = optimum(prob, "count").cost
            s = summarise(prob, objective, opt.cost, runs=runs, config=config)
            groups.setdefault((n, int(count_opt)), []).append({**s, "exact_unique": opt.mp_queries.unique})
    rows = []
    for (n, m), g in sorted(groups.items()):
        rows.append({"n_obstacles": n, "optimal_relocations": m, "scenes": len(g),
                     "optimal_fraction": _mean([x["optimal_fraction"] for x in g]),
                     "all_optimal_scenes": sum(x["optimal_fraction"] == 1.0 for x in g),
                     "MP_q_raw": _mean([x["MP_q_raw"] for x in g]), "MP_q_unique": _mean([x["MP_q_unique"] for x in g]),
                     "exact_unique": _mean([x["exact_unique"] for x in g]), "E_ss": _mean([x["E_ss"] for x in g]),
                     "wall_s": _mean([x["wall_s"] for x in g])})
    return rows


def cells(rows: Sequence[dict[str, Any]], columns: Sequence[tuple[Any, str]]) -> tuple[list[str], list[list[Any]]]:
    """(header, rows of cells) for :func:`jaxclutter.utils.report.markdown_table` from dict rows and
    (key, header) columns; a key may be a callable of the row."""
    return ([h for _, h in columns],
            [[k(r) if callable(k) else r.get(k, "") for k, _ in columns] for r in rows])


VARIANT_COLUMNS = [
    (lambda r: f"{r['policy']}_{r['search'][0]}", "variant"), ("E_ss", "E_ss"), ("MP_q_raw", "MP_q raw"),
    ("MP_q_unique", "MP_q unique"), ("E_1st", "E_1st"), ("optimal_fraction", "optimal"), ("gap", "gap"),
    ("wall_s", "wall [s]"),
]
BASELINE_COLUMNS = [("method", "method"), ("optimal_fraction", "optimal"), ("gap", "gap"),
                    ("MP_q_raw", "queries raw"), ("MP_q_unique", "queries unique"), ("wall_s", "wall [s]")]


def plot_convergence(histories: dict[str, Sequence[float]], path: Path, title: str) -> Path:
    """Qbar_h / Qbar_inf against the episode h (thesis Fig. 3.9), one line per label."""
    fig, ax = figure(figsize=(6, 3.5))
    for label, q in histories.items():
        if q and q[-1] != 0:
            ax.plot(range(1, len(q) + 1), [x / q[-1] for x in q], label=label, lw=1)
    ax.set_xlabel("episode h")
    ax.set_ylabel("Qbar_h / Qbar_inf")
    ax.set_title(title)
    ax.legend(fontsize=7)
    fig.tight_layout()
    return save_figure(fig, path)


def plot_bars(rows: Sequence[dict[str, Any]], path: Path, title: str) -> Path:
    """Bar charts of E_ss, MP_q (unique) and E_1st per variant (thesis Figs. 3.6, 3.7, 3.13)."""
    labels = [f"{r['policy']}_{r['search'][0]}" for r in rows]
    fig, axes = figure(1, 3, figsize=(10, 3.2))
    for ax, key in zip(axes, ("E_ss", "MP_q_unique", "E_1st")):
        ax.bar(range(len(rows)), [0 if math.isnan(r[key]) else r[key] for r in rows])
        ax.set_xticks(range(len(rows)), labels, rotation=60, fontsize=7)
        ax.set_title(key, fontsize=9)
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    return save_figure(fig, path)


def default_quick_problems(real: bool = True) -> list[Problem]:
    """The quick benchmark's problems: synthetic-5, synthetic-10 and, where the motion-planner oracle
    imports (``planning.feasibility_oracle``), the 5-obstacle scenario ``thesis_5`` on CPU MuJoCo."""
    sc = synthetic.thesis_like_scenes()
    probs = [synthetic_problem(sc["synthetic-5"]), synthetic_problem(sc["synthetic-10"])]
    if real:
        try:
            probs.append(real_problem("thesis_5"))
        except (ImportError, AttributeError, FileNotFoundError, ValueError):
            pass  # no real oracle in this checkout: synthetic only
    return probs


def quick_section(outdir: Path, problems: Sequence[Problem] | None = None, *, runs: int = 10,
                  progress: Progress = silent) -> tuple[str, dict[str, Any]]:
    """The reproduction chapter's quick planning benchmark (about 15 s on 2 idle cores for the default).

    For each problem (default :func:`default_quick_problems`: synthetic 5 and 10 obstacles, plus the
    5-obstacle scenario on the real oracle when present) and both objectives: the exact optimum, the
    thesis-faithful H-eps-G_d (zero-initialised edges, gamma 0.9) and this project's default Q-Tree,
    ``runs`` trainings each, plus greedy and RND_b. Writes ``outdir/planning_convergence.png``.

    Returns:
      (markdown, metrics): a Markdown section body (its figure linked as ``<outdir.name>/...``, i.e.
      relative to the report folder, as chapters do) and a JSON-able metrics dict.
    """
    outdir = Path(outdir)
    if problems is None:
        problems = default_quick_problems()
    say = progress
    metrics: dict[str, Any] = {"runs": runs, "problems": {}}
    rows = []
    histories = {}
    for prob in problems:
        pm = {}
        for objective in OBJECTIVES:
            say(f"quick planning: {prob.name} {objective}")
            opt = optimum(prob, objective)
            thesis = summarise(prob, objective, opt.cost, runs=runs, keep_qbar=True, config=THESIS_METHOD)
            fixed = summarise(prob, objective, opt.cost, runs=runs, keep_qbar=True, config=FIXED_METHOD)
            by_set = summarise(prob, objective, opt.cost, runs=runs,
                               config=dataclasses.replace(FIXED_METHOD, key="set"))
            base = baseline_rows(prob, objective, opt, runs=runs)
            histories[f"{prob.name} {objective} default"] = fixed.pop("qbar")
            thesis.pop("qbar")
            pm[objective] = {"optimum": opt.cost, "optimal_sequence": list(opt.sequence),
                             "exact_queries": opt.mp_queries.unique, "thesis_method": thesis, "default": fixed,
                             "set_keyed": by_set, "baselines": base}
            for label, r in (("Q-Tree thesis (q0=0, gamma 0.9)", thesis), ("Q-Tree default", fixed),
                             ("Q-Tree set-keyed ablation", by_set)):
                rows.append({"problem": prob.name, "objective": objective, "method": label, **r})
            for b in base:
                rows.append({"problem": prob.name, "objective": objective, **b, "E_ss": math.nan, "E_1st": math.nan})
        metrics["problems"][prob.name] = pm
    cols = [("problem", "scene"), ("objective", "objective"), ("method", "method"), ("optimal_fraction", "optimal"),
            ("gap", "gap"), ("MP_q_raw", "MP_q raw"), ("MP_q_unique", "MP_q unique"), ("E_ss", "E_ss"),
            ("E_1st", "E_1st"), ("wall_s", "wall [s]")]
    plot_convergence(histories, outdir / "planning_convergence.png", "default Q-Tree H-eps-G_d (seed 0)")
    md = ("Q-Tree (thesis Algorithm 3.1) against the exact optimum (Dijkstra over relocated sets). "
          f"{runs} trainings per row; \"optimal\" = fraction of runs whose read-off sequence reaches the "
          "exact optimum of the objective (count: fewest relocations, reward r1; weight: least total weight "
          "Eq. 3.17, reward r2). MP_q raw = explored tree edges (the thesis's count), unique = distinct "
          "(relocated set, object) oracle calls.\n\n" + markdown_table(*cells(rows, cols)) +
          f"\n\n![convergence]({outdir.name}/planning_convergence.png)\n")
    return md, metrics
