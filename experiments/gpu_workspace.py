"""One GPU run for chapter 5: label 1 M pairs (timed apart from compilation), then the full experiment
(>= 1 M training samples, Adam and SGD, 400 x 400 maps). Writes at most 8 files to $OUT.

    PYTHONUNBUFFERED=1 PYTHONPATH=. python3 experiments/gpu_workspace.py --out $OUT/gpu_workspace.json
    .venv/bin/python experiments/gpu_workspace.py --smoke --out runs/gpu_ws_smoke   # tiny local dry run

The results JSON (``utils.bench.write_result``: bench, metrics, timings) goes to ``--out`` (a ``.json``
file, or a folder for ``gpu_workspace.json``), the maps and figures beside it.

Sizes default to ``ExperimentConfig()``; these variables override them for a larger run:
WS_N_UNIFORM, WS_MIN_PER_CLASS, WS_RESAMPLE (pairs per resampling round), WS_EPOCHS, WS_HIDDEN
(e.g. ``1024,1024,1024``), WS_BATCH. WS_WORK: folder for the dataset and checkpoints (default: a
fresh temporary folder; name an earlier one to resume there).
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import shutil
import sys
import tempfile
from pathlib import Path

from bench_workspace import bench  # experiments/ is on sys.path: Python puts the script's folder there

from jaxclutter.utils.bench import result_path, stopwatch, write_result
from jaxclutter.workspace.experiment import ExperimentConfig, run


def sized(cfg: ExperimentConfig, env) -> ExperimentConfig:
    """``cfg`` with the WS_* size overrides of ``env`` applied (see the module docstring)."""
    ds = {k: int(env[v]) for k, v in (("n_uniform", "WS_N_UNIFORM"), ("min_per_class", "WS_MIN_PER_CLASS"),
                                        ("resample_per_round", "WS_RESAMPLE")) if env.get(v)}
    tr = {k: int(env[v]) for k, v in (("epochs", "WS_EPOCHS"), ("batch_size", "WS_BATCH")) if env.get(v)}
    if env.get("WS_HIDDEN"):
        tr["hidden"] = tuple(int(x) for x in env["WS_HIDDEN"].split(","))
    return dataclasses.replace(cfg, dataset=dataclasses.replace(cfg.dataset, **ds),
                               adam=dataclasses.replace(cfg.adam, **tr), sgd=dataclasses.replace(cfg.sgd, **tr))


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", default=os.environ.get("OUT") or "runs/gpu_workspace",
                   help="results JSON, or a folder for gpu_workspace.json (figures beside it)")
    p.add_argument("--smoke", action="store_true", default=os.environ.get("WS_SMOKE") == "1",
                   help="tiny sizes (seconds on a CPU)")
    args = p.parse_args(argv)
    smoke = args.smoke
    path = result_path(args.out, "gpu_workspace")
    out = path.parent
    # checkpoints and dataset outside --out (only the figures are copied there); a fresh folder unless
    # WS_WORK names one to resume in
    work = Path(os.environ.get("WS_WORK") or tempfile.mkdtemp(prefix="ws_run_"))
    out.mkdir(parents=True, exist_ok=True)
    elapsed = stopwatch()
    b = None if os.environ.get("WS_SKIP_BENCH") == "1" else bench(
        2_000 if smoke else 1_000_000, np_pairs=5 if smoke else 30, repeats=3)
    if b is not None:
        print(f"[{elapsed():.0f}s] bench: {b['jax_pairs_per_s']:.4g} pairs/s, 1M pairs in "
              f"{b['jax_seconds'] * 1e6 / b['config']['pairs']:.2f} s, compile {b['compile_s']:.1f} s, numpy "
              f"{b['numpy_rollouts_per_s']:.3g} rollouts/s, ratio {b['speedup']:.4g}, agree {b['numpy_agrees_on_subset']}",
              flush=True)
        write_result(path, {"bench": b, "command": " ".join(sys.argv)})
    cfg = sized(ExperimentConfig.quick() if smoke else ExperimentConfig(), os.environ)
    print(f"config {cfg.to_json()}", flush=True)

    def say(stage, done, total):
        if stage.startswith("train") and done % 10:
            return
        print(f"[{elapsed():.0f}s] {stage}: {done}/{total}", flush=True)

    m = run(cfg, work, progress=say)
    m["bench"] = b
    m["wall_s"] = elapsed()
    m["command"] = " ".join(sys.argv)
    write_result(path, m)
    for name in ("maps.npz", "areas.md", "maps_q0_pos.png", "maps_q0_neg.png", "confusion_adam.png",
                 "confusion_sgd.png", "training.png"):
        shutil.copy(work / name, out / name)
    for k in ("adam", "sgd"):
        r = m["results"][k]
        print(f"{k}: test {r['test']['accuracy']:.4f} (balanced {r['test']['balanced_accuracy']:.4f}), uniform test "
              f"{r['uniform_test']['accuracy']:.4f}, train {r['train_seconds']:.1f} s, to target {r['time_to_target_s']}")
    print((work / "areas.md").read_text())
    print(f"timings {m['timings']}, wall {m['wall_s']:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
