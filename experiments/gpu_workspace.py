"""One GPU run for chapter 5: label 1 M pairs (timed apart from compilation), then the full experiment
(>= 1 M training samples, Adam and SGD, 400 x 400 maps). Writes at most 8 files to $OUT.

    PYTHONUNBUFFERED=1 PYTHONPATH=. python3 experiments/gpu_workspace.py
    WS_SMOKE=1 .venv/bin/python experiments/gpu_workspace.py   # tiny local dry run

Sizes default to ``ExperimentConfig()``; these variables override them for a larger run:
WS_N_UNIFORM, WS_MIN_PER_CLASS, WS_RESAMPLE (pairs per resampling round), WS_EPOCHS, WS_HIDDEN
(e.g. ``1024,1024,1024``), WS_BATCH.
"""

from __future__ import annotations

import dataclasses
import os
import shutil
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_workspace import bench  # noqa: E402

from jaxclutter.workspace.experiment import ExperimentConfig, run  # noqa: E402
from jaxclutter.utils.io import atomic_write_json  # noqa: E402


def sized(cfg: ExperimentConfig, env) -> ExperimentConfig:
    """``cfg`` with the WS_* size overrides of ``env`` applied (see the module docstring)."""
    ds = {k: int(env[v]) for k, v in (("n_uniform", "WS_N_UNIFORM"), ("min_per_class", "WS_MIN_PER_CLASS"),
                                        ("resample_per_round", "WS_RESAMPLE")) if env.get(v)}
    tr = {k: int(env[v]) for k, v in (("epochs", "WS_EPOCHS"), ("batch_size", "WS_BATCH")) if env.get(v)}
    if env.get("WS_HIDDEN"):
        tr["hidden"] = tuple(int(x) for x in env["WS_HIDDEN"].split(","))
    return dataclasses.replace(cfg, dataset=dataclasses.replace(cfg.dataset, **ds),
                               adam=dataclasses.replace(cfg.adam, **tr), sgd=dataclasses.replace(cfg.sgd, **tr))


def main() -> int:
    smoke = os.environ.get("WS_SMOKE") == "1"
    out = Path(os.environ.get("OUT") or "runs/gpu_workspace")
    work = Path(os.environ.get("WS_WORK") or "/tmp/ws_run")
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    b = None if os.environ.get("WS_SKIP_BENCH") == "1" else bench(
        2_000 if smoke else 1_000_000, np_pairs=5 if smoke else 30, repeats=3)
    if b is not None:
        print(f"[{time.perf_counter() - t0:.0f}s] bench: {b['jax_pairs_per_s']:.4g} pairs/s, 1M pairs in "
              f"{b['jax_seconds'] * 1e6 / b['config']['pairs']:.2f} s, compile {b['compile_s']:.1f} s, numpy "
              f"{b['numpy_rollouts_per_s']:.3g} rollouts/s, ratio {b['speedup']:.4g}, agree {b['numpy_agrees_on_subset']}",
              flush=True)
        atomic_write_json(out / "metrics.json", {"bench": b})
    cfg = sized(ExperimentConfig.quick() if smoke else ExperimentConfig(), os.environ)
    print(f"config {cfg.to_json()}", flush=True)

    def say(stage, done, total):
        if stage.startswith("train") and done % 10:
            return
        print(f"[{time.perf_counter() - t0:.0f}s] {stage}: {done}/{total}", flush=True)

    m = run(cfg, work, progress=say)
    m["bench"] = b
    m["wall_s"] = time.perf_counter() - t0
    atomic_write_json(out / "metrics.json", m)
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
