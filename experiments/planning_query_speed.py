"""CPU time of one motion-planner query: the planner of an earlier commit ("before", NumPy STPIK), this
one with the NumPy STPIK tracker ("numpy") and with the compiled JAX one ("jax"), on the same
queries; the answers compared.

The queries are those the bounded A* (and, up to 15 obstacles, the exact search) asks with both
objectives (recorded once with the NumPy oracle, cached under ``--queries``). For each oracle, a
throwaway copy first answers the first ``--warmup`` queries (the JAX tracker compiles there, once per
scene size, and XLA:CPU finishes some kernels on their first run; ``warmup_s``, with the oracle's
construction ``setup_s``, is reported apart); then a fresh oracle (``monotone=False``) answers every
query in order, each timed with ``time.process_time`` (this process's CPU time, so other jobs of a
shared machine count only through the caches they share); the STPIK's own share is timed the same
way. A persistent compilation cache under ``--jax-cache`` lets later runs load the compiled tracker.
"before" is the planner (``planning/{geometry,stpik,motion,oracle}.py``) of ``--before-commit``,
read with ``git show`` into temporary modules. Run it on one core, with XLA on one thread::

    XLA_FLAGS="--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1" taskset -c 0 \\
        python experiments/planning_query_speed.py --out results/planning/query_speed.json \\
        --scenes thesis_5 thesis_10 thesis_15 runs/planning_scale_scenes/packed_20_0.json

(``runs/planning_scale_scenes/packed_20_0.json`` is written by ``experiments/planning_scale.py``, or by
``--generate packed_20_0``.)
"""

import argparse
import importlib.util
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from jaxclutter.planning import feasibility_oracle, load_scenario
from jaxclutter.planning.baselines import exact
from jaxclutter.planning.search import astar
from jaxclutter.planning.stpik_jax import W_BUCKET
from jaxclutter.utils.report import write_metrics


def uptime() -> str:
    return subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()


def old_oracle_module(commit: str):
    """The planner of ``commit`` as modules: its ``planning/{geometry,stpik,motion,oracle}.py`` read with
    ``git show``, each importing the others of that commit (the rest of the package is this checkout's)."""
    folder = Path(tempfile.mkdtemp())
    rewrite = {"from jaxclutter.planning.geometry import": "from geometry_before import",
               "from jaxclutter.planning.stpik import": "from stpik_before import",
               "from jaxclutter.planning import motion as mo": "import motion_before as mo"}
    for name in ("geometry", "stpik", "motion", "oracle"):
        src = subprocess.run(["git", "show", f"{commit}:jaxclutter/planning/{name}.py"], capture_output=True,
                             text=True, check=True).stdout
        for old, new in rewrite.items():
            src = src.replace(old, new)
        path = folder / f"{name}_before.py"
        path.write_text(src)
        spec = importlib.util.spec_from_file_location(f"{name}_before", path)
        mod = importlib.util.module_from_spec(spec)
        sys.modules[f"{name}_before"] = mod
        spec.loader.exec_module(mod)
    return mod


def recorded_queries(sc, cache: Path) -> list[tuple[frozenset, int]]:
    """The unique queries of the bounded A* (and the exact search up to 15 obstacles), both objectives."""
    path = cache / f"{sc.name}.json"
    if path.exists():
        return [(frozenset(r), o) for r, o in json.loads(path.read_text())]
    asked = []
    orc = feasibility_oracle(sc)

    def record(rel, obj):
        asked.append((frozenset(rel), obj))
        return orc(rel, obj)

    for w in (None, sc.weights):
        astar(record, sc.n_obstacles, weights=w)
        if sc.n_obstacles <= 15:
            exact(record, sc.n_obstacles, weights=w)
    queries = list(dict.fromkeys(asked))
    cache.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps([[sorted(r), o] for r, o in queries]))
    return queries


def summary(ts: np.ndarray) -> dict:
    """Mean and distribution of per-query times [ms]."""
    if not len(ts):
        return {"n": 0}
    ms = ts * 1e3
    return {"n": int(len(ms)), "mean_ms": float(ms.mean()), "median_ms": float(np.median(ms)),
            "p90_ms": float(np.percentile(ms, 90)), "p99_ms": float(np.percentile(ms, 99)), "max_ms": float(ms.max()),
            "total_s": float(ts.sum())}


def run_tracker(sc, queries, tracker: str, before=None, warm: int = 100) -> dict:
    def make():
        if before:
            return before.feasibility_oracle(sc, monotone=False)
        return feasibility_oracle(sc, monotone=False, tracker=tracker)

    # Warm-up on a throwaway oracle: the first ``warm`` queries, so that every compiled kernel (XLA:CPU
    # finishes some on their first run) and the host caches are ready; reported, not timed per query.
    t0 = time.process_time()
    w = make()
    for k in queries[:warm]:
        w(*k)
    warmup_s = time.process_time() - t0
    t0 = time.process_time()
    o = make()
    setup = time.process_time() - t0
    pl = o.planner
    spent = [0.0]

    def timer(inner):
        def timed(*a, **k):
            t = time.process_time()
            r = inner(*a, **k)
            spent[0] += time.process_time() - t
            return r
        return timed

    if before:  # the old planner calls the module's stpik_track
        before.stpik_track = timer(before.stpik_track)
    else:
        inner = pl.track
        pl.track = timer(inner)
    ans, ts, st = [], [], []
    for k in queries:
        spent[0] = 0.0
        t = time.process_time()
        ans.append(bool(o(*k)))
        ts.append(time.process_time() - t)
        st.append(spent[0])
    ts, st, a = np.array(ts), np.array(st), np.array(ans)
    out = {"answers": ans, "queries": len(queries), "feasible": int(a.sum()), "setup_s": setup, "warmup_s": warmup_s,
           "feasible_time": summary(ts[a]), "rejected_time": summary(ts[~a]), "all_time": summary(ts),
           "feasible_stpik_mean_ms": float(st[a].mean() * 1e3) if a.any() else float("nan"),
           "rejected_stpik_mean_ms": float(st[~a].mean() * 1e3) if (~a).any() else float("nan")}
    if tracker == "jax":
        out["compiled_shapes"] = sorted(inner.shapes)
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", required=True)
    ap.add_argument("--scenes", nargs="+", default=["thesis_5", "thesis_10", "thesis_15"])
    ap.add_argument("--queries", default="runs/planning_query_speed", help="cache of the recorded queries")
    ap.add_argument("--jax-cache", default="runs/jax_compilation_cache", help="persistent XLA cache ('' = none)")
    ap.add_argument("--warmup", type=int, default=100, help="queries a throwaway oracle answers first")
    ap.add_argument("--before-commit", default="main", help="commit whose oracle.py is the baseline")
    ap.add_argument("--generate", nargs="*", default=[], help="packed_<N>_<seed> scenes to write under "
                    "runs/planning_scale_scenes first")
    args = ap.parse_args()
    if args.jax_cache:
        import jax

        jax.config.update("jax_compilation_cache_dir", args.jax_cache)
        jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
    for name in args.generate:
        from jaxclutter.planning.generator import generate_scene

        n, seed = (int(x) for x in name.split("_")[1:])
        path = Path("runs/planning_scale_scenes") / f"{name}.json"
        if not path.exists():
            path.parent.mkdir(parents=True, exist_ok=True)
            generate_scene(n, seed).save(path)
    env = {"uptime_start": uptime(), "before_commit_hash": subprocess.run(
               ["git", "rev-parse", args.before_commit], capture_output=True, text=True, check=True).stdout.strip(), "XLA_FLAGS": os.environ.get("XLA_FLAGS", ""),
           "cpu_affinity": sorted(os.sched_getaffinity(0))}
    out = {}
    for name in args.scenes:
        sc = load_scenario(name)
        queries = recorded_queries(sc, Path(args.queries))
        res = {"before": run_tracker(sc, queries, "numpy", old_oracle_module(args.before_commit), warm=args.warmup)}
        for label in ("numpy", "jax"):
            res[label] = run_tracker(sc, queries, label, warm=args.warmup)
        for label in ("before", "numpy", "jax"):
            r = res[label]
            print(sc.name, label, {k: v for k, v in r.items() if k != "answers"}, flush=True)
        a, b, c = (np.array(res[k]["answers"]) for k in ("numpy", "jax", "before"))
        res["answers_differ"] = int((a != b).sum())
        res["answers_differ_numpy_vs_before"] = int((a != c).sum())
        res["answers_differ_jax_vs_before"] = int((b != c).sum())
        for k in ("numpy", "before"):
            res[f"feasible_mean_speedup_vs_{k}"] = res[k]["feasible_time"]["mean_ms"] / res["jax"]["feasible_time"]["mean_ms"]
        out[sc.name] = res
        write_metrics(args.out, {**env, "uptime_end": uptime(), "scenes": out}, config=vars(args))


if __name__ == "__main__":
    main()
