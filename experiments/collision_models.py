"""Learned collision checkers at full size (thesis Tables 4.1-4.2): all six models on one GPU.

Generates the 60k train set and the 10k test_unseen set (host cores), trains each model for
``--epochs`` (cosine schedule; early stopping on the scene-grouped validation split; ``--budget`` an
optional wall-time guard), evaluates train / val / test / test_unseen, the conservative threshold
(recall >= 0.99 on validation) and times every model per query at batch 1 and larger batches (compile
apart) beside python-fcl on prebuilt BVHs for the same fresh queries. Writes
``--out/collision_models.json`` (utils.report.write_metrics) and the checkpoints under ``--out/run``.

  python experiments/collision_models.py --smoke --out runs/cm_smoke          # seconds-minutes, CPU
  python experiments/collision_models.py --out $OUT/cm --workers 16 --budget 150  # one H100
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

from jaxclutter.collision.config import DataConfig, StudyConfig
from jaxclutter.collision.models import MODELS
from jaxclutter.collision.study import run
from jaxclutter.utils.report import tqdm_progress, write_metrics


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", required=True)
    ap.add_argument("--smoke", action="store_true", help="tiny sizes: checks the pipeline in a CPU run")
    ap.add_argument("--models", default=",".join(MODELS), help="comma-separated names")
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--budget", type=float, default=None,
                    help="guard on each model's training wall time [s] (default none); a cut leaves the cosine "
                         "schedule undecayed, so size --epochs to the time you have instead")
    ap.add_argument("--train-samples", type=int, default=60_000)
    ap.add_argument("--unseen-samples", type=int, default=10_000)
    ap.add_argument("--width", type=float, default=None, help="channel multiplier of every model (default 1.0)")
    ap.add_argument("--points", type=int, default=None, help="rows of PC_c used (default all 2048)")
    ap.add_argument("--epochs", type=int, default=18,
                    help="epochs per model: the length of the cosine schedule (early stopping may end it sooner)")
    ap.add_argument("--batches", default="1,256,1024", help="comma-separated batch sizes timed per query")
    ap.add_argument("--noise-std", type=float, default=0.0,
                    help="camera depth-noise std at 1 m [m] of both datasets (grows as z**2; 0: clean depth)")
    ap.add_argument("--data", default=None, help="folder holding train/ and test_unseen/ (default: generate)")
    ap.add_argument("--baseline", type=int, default=0,
                    help="also run the Alg. 4.1 mesh baseline on this many test_unseen samples (needs Open3D)")
    args = ap.parse_args(argv)
    models = tuple(m for m in args.models.split(",") if m)
    if args.smoke:
        sizes = DataConfig(train_samples=120, unseen_samples=40, samples_per_scene=20, scenes_per_shard=4,
                           workers=min(args.workers, 2))
        cfg = StudyConfig(models=models, data=sizes, checker_sizes="quick", epochs=1, width=0.125, points=128,
                          batches=(1, 8), timing_queries=8)
    else:
        sizes = DataConfig(train_samples=args.train_samples, unseen_samples=args.unseen_samples, workers=args.workers,
                           noise_std_1m=args.noise_std)
        cfg = StudyConfig(models=models, data=sizes, budget_s=args.budget, epochs=args.epochs,
                          batches=tuple(int(b) for b in args.batches.split(",")), timing_queries=256,
                          width=args.width, points=args.points)
    out = Path(args.out)
    data = None if args.data is None else {"train": Path(args.data) / "train",
                                           "test_unseen": Path(args.data) / "test_unseen"}
    t0 = time.perf_counter()
    with tqdm_progress() as progress:
        res = run(cfg, out / "run", data=data, progress=progress)
    if args.baseline:
        from jaxclutter.collision.baseline import evaluate_mesh_baseline, open3d_available

        res["baseline"] = (evaluate_mesh_baseline(res["datasets"]["test_unseen"], n=args.baseline)
                           if open3d_available() else "not run: Open3D not installed")
        print(f"mesh baseline (Alg. 4.1): {res['baseline']}")
    res["total_s"] = time.perf_counter() - t0
    # the study's result carries its own config (asdict of cfg): written as the JSON's config
    path = write_metrics(out / "collision_models.json", res, config=res.pop("config", cfg))
    for name, m in res["models"].items():
        s, t = m["splits"], m["timing"]
        print(f"{name:14s} train {s['train']['accuracy']:.4f} val {s['val']['accuracy']:.4f} "
              f"test {s['test']['accuracy']:.4f} unseen {s['test_unseen']['accuracy']:.4f} "
              f"safe thr {m['safe']['threshold']:.3f} recall {m['safe']['test']['recall']:.4f} "
              f"prec {m['safe']['test']['precision']:.4f} | {t['us_per_query_batch1']:.1f} us @1, "
              f"{t['us_per_query_best']:.2f} us @{t['best_batch']} (FCL {res['fcl_us_per_query']:.1f} us)")
    print(f"wrote {path} in {res['total_s']:.1f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
