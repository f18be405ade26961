"""CPU time of one motion-planner query, before and after the oracle's relocation-independent routes and
its first-attempt-alone round, on the same queries; the answers compared.

The queries are those the bounded A* (and, up to 15 obstacles, the exact search) asks with both
objectives. Each oracle is fresh (``monotone=False``) and every query is timed with
``time.process_time`` (this process's CPU time on one core, so the other jobs of a shared machine do
not count). "before" is ``planning/oracle.py`` of an earlier commit (``--before-commit``, read with
``git show`` into a temporary module), "after" the current one.

    python experiments/planning_query_speed.py --out results/planning/query_speed_cpu.json \\
        --scenes thesis_5 thesis_10 thesis_15 runs/planning_scale_scenes/packed_20_0.json
"""

import argparse
import importlib.util
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from jaxclutter.planning import feasibility_oracle, load_scenario
from jaxclutter.planning.baselines import exact
from jaxclutter.planning.search import astar
from jaxclutter.utils.report import write_metrics


def old_oracle_module(commit: str):
    src = subprocess.run(["git", "show", f"{commit}:jaxclutter/planning/oracle.py"], capture_output=True, text=True,
                         check=True).stdout
    path = Path(tempfile.mkdtemp()) / "oracle_before.py"
    path.write_text(src)
    spec = importlib.util.spec_from_file_location("oracle_before", path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules["oracle_before"] = mod
    spec.loader.exec_module(mod)
    return mod


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", required=True)
    ap.add_argument("--scenes", nargs="+", default=["thesis_5", "thesis_10", "thesis_15"])
    ap.add_argument("--before-commit", default="cb84859")
    args = ap.parse_args()
    before = old_oracle_module(args.before_commit)
    out = {}
    for name in args.scenes:
        sc = load_scenario(name)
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
        res = {}
        for label, make in (("before", lambda: before.feasibility_oracle(sc, monotone=False)),
                            ("after", lambda: feasibility_oracle(sc, monotone=False))):
            o = make()
            ans, ts = [], []
            for k in queries:
                t = time.process_time()
                ans.append(bool(o(*k)))
                ts.append(time.process_time() - t)
            ts, a = np.array(ts), np.array(ans)
            res[label] = {"answers": ans, "queries": len(queries), "feasible": int(a.sum()),
                          "feasible_mean_ms": float(ts[a].mean() * 1e3), "feasible_median_ms": float(np.median(ts[a]) * 1e3),
                          "infeasible_mean_ms": float(ts[~a].mean() * 1e3) if (~a).any() else float("nan"),
                          "all_mean_ms": float(ts.mean() * 1e3)}
            print(name, label, {k: v for k, v in res[label].items() if k != "answers"}, flush=True)
        a, b = np.array(res["before"]["answers"]), np.array(res["after"]["answers"])
        res["answers_differ"] = int((a != b).sum())
        res["after_true_before_false"] = int((b & ~a).sum())
        out[sc.name] = res
        write_metrics(args.out, {"uptime": subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip(),
                                 "scenes": out}, config=vars(args))


if __name__ == "__main__":
    main()
