"""The learned checker in the planning loop: a screen of the oracle's candidate grasps, against the pure
MuJoCo oracle on the same scenes.

1. Data (seeds disjoint from every benchmarked scene): ``random_scene(n, seed)`` shelves (n = 10-14,
   seeds 1000+ for training, 2000+ for validation); on each, random queries that go on to the motion
   planner's attempts (:func:`jaxclutter.planning.screen.random_queries`); every attempted candidate grasp
   becomes a sample with the chapter-4 inputs (I_s*, I_g* from :func:`~jaxclutter.planning.screen.shelf_camera`,
   the chapter-4 gripper at the grasp) and the full check's verdict (1: every attempt on it failed).
2. A chapter-4 checker (``fast_pointnet``, thesis 4.4.3, on PC_c: the crops back-projected, 512 points)
   trained on it with ``collision.train_checker`` (the image models were too slow to train on the shared
   2-core CPU: no epoch of ``fcnn2d`` at width 0.25 finished in 8 minutes at load 9-11).
3. The threshold on validation scenes only: the lowest probability at which at most ``max_wrong`` of
   the validation candidates that the full check accepted would be dropped.
4. Benchmark, per scene (thesis_10, thesis_15 and ``random_scene(12, seed)`` shelves, seeds 3000+) and
   task planner, both objectives on one fresh oracle: the pure oracle and the screened one, wall time,
   unique queries, costs; on the pure run's attempted candidates, how many the full check rejected and
   how many of those (and of the accepted ones: wrong rejections) the screen drops.

    python experiments/planning_learned_screen.py --out results/planning/learned_screen.json
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import subprocess
import time
from pathlib import Path

import numpy as np

from jaxclutter.planning import feasibility_oracle, load_scenario, random_scene, task_planner
from jaxclutter.planning import screen as scr
from jaxclutter.planning.scene import Shelf
from jaxclutter.utils.report import write_metrics


@dataclasses.dataclass(frozen=True)
class Config:
    train_scenes: int = 24
    val_scenes: int = 6
    queries: int = 40
    sizes: tuple = (10, 11, 12, 13, 14)
    train_seed0: int = 1000
    val_seed0: int = 2000
    test_seed0: int = 3000
    test_generated: int = 3
    test_size: int = 12
    model: str = "fast_pointnet"
    width: float = 0.25
    epochs: int = 20
    batch_size: int = 32
    learning_rate: float = 3e-3
    max_wrong: float = 0.0
    planners: tuple = ("auto", "exact")
    work: str = "runs/planning_learned_screen"


def load_avg() -> list[float]:
    return [float(v) for v in os.getloadavg()]


def scene_set(cfg: Config, seed0: int, count: int):
    return [random_scene(cfg.sizes[i % len(cfg.sizes)], seed0 + i) for i in range(count)]


def with_points(d: dict) -> dict:
    """Adds PC_c (from the stored crops) to a dataset written before it held one."""
    if "pc" not in d:
        cam = scr.shelf_camera(Shelf())
        d["pc"] = np.stack([scr.point_cloud(cam, a, b, uv) for a, b, uv in zip(d["I_s"], d["I_g"], d["crop_uv"])])
    return d


def dataset(cfg: Config, split: str, seed0: int, count: int, work: Path) -> dict:
    path = work / f"data_{split}.npz"
    if path.exists():
        return with_points(dict(np.load(path)))
    parts = []
    for i, sc in enumerate(scene_set(cfg, seed0, count)):
        t0 = time.perf_counter()
        d = scr.screen_dataset(sc, cfg.queries, np.random.default_rng([seed0 + i, 7]))
        d["scene_index"] = np.full(len(d["collision"]), seed0 + i, np.int32)
        parts.append(d)
        print(f"{split} scene {seed0 + i} ({sc.n_obstacles} obstacles): {len(d['collision'])} samples, "
              f"{d['collision'].mean() if len(d['collision']) else float('nan'):.2f} rejected, "
              f"{time.perf_counter() - t0:.1f} s, load {load_avg()[0]:.1f}", flush=True)
    out = {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}
    np.savez(path, **out)
    return out


def train(cfg: Config, tr: dict, va: dict, work: Path):
    from jaxclutter.collision import CheckerConfig, load_checker, train_checker

    ckpt = work / "checkpoint"
    arrays = {k: np.concatenate([tr[k], va[k]]) for k in ("I_s", "I_g", "pc", "collision", "scene_index")}
    split = {"train": np.arange(len(tr["collision"])),
             "val": np.arange(len(tr["collision"]), len(arrays["collision"])), "test": np.zeros(0, int)}
    cc = CheckerConfig(model=cfg.model, width=cfg.width, epochs=cfg.epochs, batch_size=cfg.batch_size,
                       learning_rate=cfg.learning_rate, patience=None, eval_batch_size=64)
    t0 = time.perf_counter()
    res = train_checker(cc, arrays, split, ckpt, progress=lambda s: print(f"epoch {s}", flush=True))
    train_s = time.perf_counter() - t0
    return load_checker(ckpt, "best", batch_size=8), {"train_s": train_s, "checkpoint": ckpt,
                                                      "checker_config": dataclasses.asdict(cc)}, res


def pick_threshold(p: np.ndarray, y: np.ndarray, max_wrong: float) -> float:
    """The lowest threshold (drop if p >= thr) that drops at most max_wrong of the accepted (y == 0)."""
    ok = np.sort(p[y == 0])
    if not len(ok):
        return 1.0
    k = int(np.floor(max_wrong * len(ok)))  # this many accepted candidates may lie at or above
    thr = ok[len(ok) - 1 - k] if k < len(ok) else 0.0
    return float(min(1.0, np.nextafter(thr, 1.0)))


def rates(p: np.ndarray, y: np.ndarray, thr: float) -> dict:
    drop = p >= thr
    return {"candidates": int(len(y)), "rejected_by_full_check": int(y.sum()),
            "screen_drops_of_those": int((drop & (y == 1)).sum()),
            "fraction_screened": float((drop & (y == 1)).sum() / max(y.sum(), 1)),
            "wrong_rejections": int((drop & (y == 0)).sum()), "accepted_by_full_check": int((y == 0).sum())}


def run_scene(sc, planner: str, screen_fn) -> dict:
    """Both objectives on one fresh oracle (pure if screen_fn is None)."""
    screen = screen_fn() if screen_fn else None
    orc = feasibility_oracle(sc, screen=screen)
    orc.planner.attempt_log = log = []
    t0, c0 = time.perf_counter(), time.process_time()
    out = {}
    for label, w in (("count", None), ("weight", sc.weights)):
        r = task_planner(planner)(orc, sc.n_obstacles, weights=w)
        out[label] = {"cost": float(r.cost), "sequence": [int(v) for v in getattr(r, "sequence", ())]}
    out["wall_s"] = time.perf_counter() - t0
    out["cpu_s"] = time.process_time() - c0
    out["unique_queries"] = orc.stats["unique_queries"]
    out["feasible_queries"] = orc.stats["feasible"]
    out["answers"] = {f"{sorted(k[1])}|{k[0]}": v is not None for k, v in orc._cache.items()}
    out["load"] = load_avg()
    if screen is not None:
        out["screen"] = dataclasses.asdict(screen.stats)
    return out, orc, log


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", required=True)
    ap.add_argument("--work", default=Config.work)
    ap.add_argument("--epochs", type=int, default=Config.epochs)
    ap.add_argument("--planners", nargs="+", default=list(Config.planners))
    ap.add_argument("--test-generated", type=int, default=Config.test_generated)
    args = ap.parse_args()
    cfg = Config(work=args.work, epochs=args.epochs, planners=tuple(args.planners), test_generated=args.test_generated)
    work = Path(cfg.work)
    work.mkdir(parents=True, exist_ok=True)
    uptime = {"start": subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()}

    t0 = time.perf_counter()
    tr = dataset(cfg, "train", cfg.train_seed0, cfg.train_scenes, work)
    va = dataset(cfg, "val", cfg.val_seed0, cfg.val_scenes, work)
    data_s = time.perf_counter() - t0
    checker, train_info, res = train(cfg, tr, va, work)
    p_tr = checker({k: tr[k] for k in scr.INPUT_KEYS})
    p_va = checker({k: va[k] for k in scr.INPUT_KEYS})
    thr = pick_threshold(p_va, va["collision"], cfg.max_wrong)
    uptime["after_training"] = subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()
    print(f"threshold {thr:.4f}; val {rates(p_va, va['collision'], thr)}", flush=True)

    # warm the checker's compiled chunk before anything is timed
    t1 = time.perf_counter()
    checker({k: va[k][:1] for k in scr.INPUT_KEYS})
    warm_s = time.perf_counter() - t1

    tests = [load_scenario("thesis_10"), load_scenario("thesis_15")]
    tests += [random_scene(cfg.test_size, cfg.test_seed0 + i) for i in range(cfg.test_generated)]
    rows = []
    for sc in tests:
        for planner in cfg.planners:
            pure, orc, log = run_scene(sc, planner, None)
            scr_log: list = []
            screened, _, _ = run_scene(sc, planner, lambda: scr.LearnedScreen(checker, thr, log=scr_log))
            # the screen's verdict on the candidates the pure oracle attempted (same queries, not timed)
            lab = scr.grasp_labels(log)
            depth = scr.ShelfDepth(sc)
            batch = [depth.inputs(orc.planner.present(r, o), [g]) for r, o, g, _ in lab]
            y = np.array([v for *_, v in lab], int)
            p = np.concatenate([checker(b) for b in batch]) if batch else np.zeros(0)
            diff = [k for k in pure["answers"] if k in screened["answers"] and pure["answers"][k] != screened["answers"][k]]
            row = {"scene": sc.name, "n_obstacles": sc.n_obstacles, "planner": planner,
                   "pure": {k: v for k, v in pure.items() if k != "answers"},
                   "screened": {k: v for k, v in screened.items() if k != "answers"},
                   "speedup_wall": pure["wall_s"] / screened["wall_s"],
                   "speedup_cpu": pure["cpu_s"] / screened["cpu_s"],
                   "candidates_on_pure_queries": rates(p, y, thr),
                   "answers_differ": diff,
                   "cost_changed": {o: [pure[o]["cost"], screened[o]["cost"]] for o in ("count", "weight")
                                    if pure[o]["cost"] != screened[o]["cost"]},
                   "cost_worse": any(screened[o]["cost"] > pure[o]["cost"] + 1e-9 for o in ("count", "weight"))}
            rows.append(row)
            print(json.dumps({k: row[k] for k in ("scene", "planner", "speedup_wall", "candidates_on_pure_queries",
                                                  "answers_differ", "cost_changed")}), flush=True)
            print(f"  pure {pure['wall_s']:.1f} s {pure['unique_queries']} q; screened {screened['wall_s']:.1f} s "
                  f"{screened['unique_queries']} q, screen {screened['screen']}", flush=True)

    summary = {}
    for planner in cfg.planners:
        rs = [r for r in rows if r["planner"] == planner]
        c = {k: sum(r["candidates_on_pure_queries"][k] for r in rs)
             for k in ("candidates", "rejected_by_full_check", "screen_drops_of_those", "wrong_rejections",
                       "accepted_by_full_check")}
        solved = [r for r in rs if np.isfinite(r["pure"]["count"]["cost"])]
        summary[planner] = {
            "scenes": len(rs), "solved_scenes": len(solved),
            "pure_wall_s_per_solved_scene": float(np.mean([r["pure"]["wall_s"] for r in solved])),
            "screened_wall_s_per_solved_scene": float(np.mean([r["screened"]["wall_s"] for r in solved])),
            "pure_cpu_s_per_solved_scene": float(np.mean([r["pure"]["cpu_s"] for r in solved])),
            "screened_cpu_s_per_solved_scene": float(np.mean([r["screened"]["cpu_s"] for r in solved])),
            "pure_unique_queries": int(sum(r["pure"]["unique_queries"] for r in rs)),
            "screened_unique_queries": int(sum(r["screened"]["unique_queries"] for r in rs)),
            "screen_scored": int(sum(r["screened"]["screen"]["scored"] for r in rs)),
            "screen_rejected": int(sum(r["screened"]["screen"]["rejected"] for r in rs)),
            "screen_time_s": float(sum(r["screened"]["screen"]["time_s"] for r in rs)),
            **c, "fraction_screened": c["screen_drops_of_those"] / max(c["rejected_by_full_check"], 1),
            "answers_differ": int(sum(len(r["answers_differ"]) for r in rs)),
            "plans_cost_changed": int(sum(bool(r["cost_changed"]) for r in rs)),
            "plans_cost_worse": int(sum(r["cost_worse"] for r in rs)),
        }
        s = summary[planner]
        s["speedup_wall_per_solved_scene"] = s["pure_wall_s_per_solved_scene"] / s["screened_wall_s_per_solved_scene"]
        s["speedup_cpu_per_solved_scene"] = s["pure_cpu_s_per_solved_scene"] / s["screened_cpu_s_per_solved_scene"]
        s["goals"] = {"screens_half_of_rejected": s["fraction_screened"] >= 0.5,
                      "wall_time_1_5x": s["speedup_wall_per_solved_scene"] >= 1.5,
                      "no_cost_worse": s["plans_cost_worse"] == 0,
                      "not_pass_all": s["screen_rejected"] > 0}
        print(planner, json.dumps(s), flush=True)
    uptime["end"] = subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()
    metrics = {
        "screen": {"model": cfg.model, "trained_on": (
            f"{cfg.train_scenes} random_scene shelves (N_o in {list(cfg.sizes)}, seeds {cfg.train_seed0}.."
            f"{cfg.train_seed0 + cfg.train_scenes - 1}), {cfg.queries} random queries each that reach the motion "
            "planner's attempts; label = full check (RRT, STPIK, MuJoCo) rejected every attempt on the grasp; "
            "inputs PC_c (512 x 4, from the 156 x 156 crops I_s*, I_g*) of shelf_camera with the chapter-4 gripper at the grasp"),
            "validation": f"{cfg.val_scenes} random_scene shelves, seeds {cfg.val_seed0}..{cfg.val_seed0 + cfg.val_scenes - 1}",
            "test_seeds": [cfg.test_seed0 + i for i in range(cfg.test_generated)],
            "train_samples": int(len(tr["collision"])), "train_rejected_fraction": float(tr["collision"].mean()),
            "val_samples": int(len(va["collision"])), "val_rejected_fraction": float(va["collision"].mean()),
            "threshold": thr, "max_wrong_on_val": cfg.max_wrong,
            "train_rates": rates(p_tr, tr["collision"], thr), "val_rates": rates(p_va, va["collision"], thr),
            "best_epoch": int(getattr(res, "best_epoch", -1)) if hasattr(res, "best_epoch") else None,
            "data_s": data_s, "warm_s": warm_s, **train_info},
        "summary": summary, "rows": rows, "uptime": uptime,
    }
    write_metrics(args.out, metrics, config=cfg)
    print("wrote", args.out)


if __name__ == "__main__":
    main()
