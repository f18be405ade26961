"""Does the quick chapter's test accuracy hold on datasets generated with other seeds?

Evaluates every checkpoint of a ``collision_models`` chapter folder (and its height-field checker at the
tolerance chosen there on validation) on fresh train-family datasets generated with the given seeds, and
writes each model's quick test accuracy beside the fresh ones (target: within 3 points).

    jaxclutter reproduce --quick --only collision_models --out runs/rp
    python experiments/collision_fresh_seeds.py --chapter runs/rp/collision_models --seeds 7,8 \
        --data-root runs/collision_fresh --out results/collision/models_quick_fresh_seeds.json
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

import numpy as np

from jaxclutter.collision.baseline import heightfield_scorer
from jaxclutter.collision.checkers import evaluate_checker, evaluate_scores, load_arrays, load_checker, model_spec
from jaxclutter.collision.config import DataConfig
from jaxclutter.collision.dataset import generate
from jaxclutter.utils.bench import result_path
from jaxclutter.utils.report import write_metrics

TOLERANCE_POINTS = 3.0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--chapter", required=True, help="a collision_models chapter folder (study.json, checkpoints/)")
    ap.add_argument("--seeds", default="7,8")
    ap.add_argument("--samples", type=int, default=2000)
    ap.add_argument("--data-root", required=True, help="where the fresh datasets are generated (or resumed)")
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--out", required=True)
    args = ap.parse_args(argv)
    chapter = Path(args.chapter)
    study_path = chapter / "study.json"
    if not study_path.is_file():
        raise SystemExit(f"{study_path} not found: --chapter must be a collision_models chapter folder")
    study = json.loads(study_path.read_text())
    seeds = [int(s) for s in args.seeds.split(",") if s]
    trained = {name: load_checker(study_path, model=name) for name in study["checkpoints"]}
    hf = study.get("heightfield")
    scores = heightfield_scorer(hf["n_surface"])[0] if hf else None
    keys = [k for n in study["models"] for k in model_spec(n).inputs] + (["I_s", "T_c_g", "crop_uv"] if hf else [])
    rows = {}
    for seed in seeds:
        data = Path(args.data_root) / f"seed{seed}"
        generate(DataConfig.quick().generation("train", samples=args.samples, seed=seed), data, workers=args.workers)
        arrays = load_arrays(data, tuple(dict.fromkeys(keys)))
        per = {}
        for name, checker in trained.items():
            per[name] = evaluate_checker(checker, arrays)
        if hf:
            per["heightfield"] = evaluate_scores(arrays["collision"], (scores(arrays) > hf["tolerance_m"]).astype(float),
                                                 arrays["category"])
        rows[f"seed{seed}"] = per
    quick = {n: m["splits"]["test"]["accuracy"] for n, m in study["models"].items()}
    if hf:
        quick["heightfield"] = hf["splits"]["test"]["accuracy"]
    delta = {n: [100 * (rows[s][n]["accuracy"] - q) for s in rows] for n, q in quick.items()}
    out = {"quick_test_accuracy": quick, "fresh": rows, "delta_points": delta,
           "holds_within_points": TOLERANCE_POINTS,
           "holds": {n: bool(np.all(np.abs(d) <= TOLERANCE_POINTS)) for n, d in delta.items()}}
    path = write_metrics(result_path(args.out, "collision_fresh_seeds"), out, config=vars(args))
    for n, q in quick.items():
        print(f"{n:18s} quick test {q:.4f} | fresh " + " ".join(f"{rows[s][n]['accuracy']:.4f}" for s in rows)
              + f" | holds: {out['holds'][n]}")
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
