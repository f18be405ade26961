"""Measurements behind ``experiments/bench_planning.py`` (host-edge code, timing via utils.bench).

* :func:`collision_throughput`: trajectory feasibility checks per second, batched MJX (one vmapped
  call) against sequential CPU MuJoCo, on the waypoints of real plans.
* :func:`oracle_query_times`: the CPU oracle's per-query times over the queries a task planner asks.
* :func:`ompl_comparison`: our Cartesian RRT-Connect against OMPL's RRTConnect on the same EE problems.
"""

from __future__ import annotations

import time

import numpy as np

from jaxclutter.planning import motion as mo
from jaxclutter.planning.collision_check import MjxChecker, MujocoChecker
from jaxclutter.planning.mjcf import mocap_positions
from jaxclutter.planning.oracle import feasibility_oracle
from jaxclutter.planning.scene import Scene
from jaxclutter.utils.bench import median_time, throughput


def task_planner_queries(scene: Scene, n_sets: int, rng: np.random.Generator) -> list[tuple[frozenset, int]]:
    """Queries like a task planner's: every object for the empty set and for random relocated sets."""
    out = [(frozenset(), o) for o in range(scene.n_objects)]
    for _ in range(n_sets):
        k = int(rng.integers(1, scene.n_obstacles + 1))
        rel = frozenset(int(i) for i in rng.choice(scene.n_obstacles, k, replace=False))
        out += [(rel, o) for o in range(scene.n_objects) if o not in rel]
    return out


def oracle_query_times(scene: Scene, queries, seed: int = 0) -> dict:
    """Plans every query once with the CPU oracle; per-query statistics [s]."""
    orc = feasibility_oracle(scene, seed=seed)
    t0 = time.perf_counter()
    ans = orc.many(queries)
    total = time.perf_counter() - t0
    qt = np.array(orc.stats["query_times"])
    return {"queries": len(queries), "unique": orc.stats["unique_queries"], "feasible": int(ans.sum()),
            "median_s": float(np.median(qt)), "mean_s": float(qt.mean()), "p90_s": float(np.quantile(qt, 0.9)),
            "max_s": float(qt.max()), "total_s": total}


def plan_trajectories(scene: Scene, n: int, seed: int = 0):
    """Up to n feasible plans' joint trajectories with their present masks (from the CPU oracle)."""
    orc = feasibility_oracle(scene, seed=seed)
    out = []
    for rel, obj in task_planner_queries(scene, 20, np.random.default_rng(seed)):
        p = orc.plan(rel, obj)
        if p is not None:
            out.append((p.q, orc.planner.present(rel, obj)))
        if len(out) >= n:
            break
    return out


def collision_throughput(scene: Scene, batch: int, robot, seed: int = 0, repeats: int = 3) -> dict:
    """Trajectory checks per second: one MJX call over ``batch`` trajectories vs a CPU MuJoCo loop."""
    trajs = plan_trajectories(scene, 8, seed)
    if not trajs:
        raise ValueError("no feasible plan to take trajectories from")
    W = min(len(q) for q, _ in trajs)
    pick = [trajs[i % len(trajs)] for i in range(batch)]
    q = np.concatenate([t[0][:W] for t in pick])
    mocap = np.concatenate([np.broadcast_to(mocap_positions(scene, t[1]), (W, scene.n_objects, 3)) for t in pick])
    cpu = MujocoChecker(scene, robot)
    t_cpu = median_time(lambda: [cpu.collides(t[0][:W], t[1], stop_early=False) for t in pick[:min(batch, 64)]],
                        repeats=repeats) / min(batch, 64)
    mjx = MjxChecker(scene, robot)
    t0 = time.perf_counter()
    mjx.collides_batch(q, mocap)
    compile_s = time.perf_counter() - t0
    t_mjx = median_time(lambda: mjx.collides_batch(q, mocap), repeats=repeats, min_sample_s=0.0) / batch
    agree = bool(np.array_equal(mjx.collides_batch(q[:W * 4], mocap[:W * 4]),
                                np.concatenate([cpu.collides(t[0][:W], t[1], stop_early=False) for t in pick[:4]])))
    return {"batch_trajectories": batch, "waypoints": W, "configs": int(len(q)),
            "cpu_checks_per_s": throughput(1, t_cpu), "mjx_checks_per_s": throughput(1, t_mjx),
            "cpu_configs_per_s": throughput(W, t_cpu), "mjx_configs_per_s": throughput(W, t_mjx),
            "ratio_mjx_over_cpu": t_cpu / t_mjx, "mjx_compile_s": compile_s, "agree_first4": agree}


def ompl_comparison(scene: Scene, queries, time_limit: float, seed: int = 0, max_problems: int = 60,
                    extra_goals: np.ndarray | None = None) -> dict:
    """Our RRT-Connect vs OMPL's RRTConnect (SE(2) state space, the same hand validity checker) on
    the EE problems staging -> pre-grasp of every query's grasps whose pre-grasp pose is free (blocked
    pre-grasps inside the clutter give the unsolvable problems). Ours: ``cfg.rrt_iters`` iterations
    (it first tries the straight line); OMPL: ``time_limit`` seconds. ``extra_goals`` (K, 3) adds EE
    goal states with every object present (e.g. free states behind a wall, unsolvable)."""
    from ompl import base as ob, geometric as og  # optional extra "planning-ompl"

    orc = feasibility_oracle(scene, seed=seed)
    P = orc.planner
    cfg = P.cfg
    rows = []
    problems = []
    for rel, obj in queries:
        present = P.present(rel, obj)
        for g in mo.grasp_candidates(scene, obj, cfg):
            if P.hand.free(g.pregrasp[None], present)[0]:
                problems.append((rel, obj, present, g.pregrasp))
    problems = problems[:max_problems]
    if extra_goals is not None:
        allp = np.ones(scene.n_objects, bool)
        problems += [(frozenset(), -1, allp, g) for g in np.asarray(extra_goals, float)
                     if P.hand.free(g[None], allp)[0]][:10]
    for rel, obj, present, goal in problems:
        t0 = time.perf_counter()
        ours = mo.rrt_connect(P.hand, present, P.start, goal, P.bounds, np.random.default_rng(seed), cfg)
        t_ours = time.perf_counter() - t0
        sp = ob.SE2StateSpace()
        b = ob.RealVectorBounds(2)
        for i in range(2):
            b.setLow(i, float(P.bounds[0, i]))
            b.setHigh(i, float(P.bounds[1, i]))
        sp.setBounds(b)
        ss = og.SimpleSetup(sp)

        def valid(s, present=present):
            yaw = (s.getYaw() - np.pi / 2 + np.pi) % (2 * np.pi) - np.pi + np.pi / 2
            if not P.bounds[0, 2] <= yaw <= P.bounds[1, 2]:
                return False
            return bool(P.hand.free(np.array([[s.getX(), s.getY(), yaw]]), present)[0])

        ss.setStateValidityChecker(valid)
        st, gl = sp.allocState(), sp.allocState()
        for s, v in ((st, P.start), (gl, goal)):
            s.setX(float(v[0]))
            s.setY(float(v[1]))
            s.setYaw(float(v[2]))
        ss.setStartAndGoalStates(st, gl)
        pl = og.RRTConnect(ss.getSpaceInformation())
        pl.setRange(cfg.step)
        ss.setPlanner(pl)
        ss.getSpaceInformation().setStateValidityCheckingResolution(0.01)
        t0 = time.perf_counter()
        ss.solve(time_limit)
        t_ompl = time.perf_counter() - t0
        rows.append({"obj": obj, "relocated": sorted(rel), "ours": ours is not None,
                     "ompl": bool(ss.haveExactSolutionPath()), "t_ours_s": t_ours, "t_ompl_s": t_ompl})
    if not rows:
        return {"problems": 0}
    ours = np.array([r["ours"] for r in rows])
    omp = np.array([r["ompl"] for r in rows])
    return {"problems": len(rows), "agree": float(np.mean(ours == omp)), "ours_solved": int(ours.sum()),
            "ompl_solved": int(omp.sum()), "ours_median_s": float(np.median([r["t_ours_s"] for r in rows])),
            "ompl_median_s": float(np.median([r["t_ompl_s"] for r in rows])), "time_limit_s": time_limit,
            "rows": rows}
