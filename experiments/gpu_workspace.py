"""One GPU run for chapter 5 at full size, a single call on one H100 (about 5 minutes):

* ``bench``: planar3 ``label_pairs`` throughput on 1 M pairs against the NumPy loop (bench_workspace);
* ``planar``: the full-size held-out evaluation (5.8 M training pairs, validation, clean enriched test,
  two uniform test sets, six candidate networks chosen on validation), maps and Table 5.2;
* ``jaco2``: 1 M Jaco2 pairs labelled (timed apart from compilation), its classifier, slice maps and
  volume fractions; ``margins``: the margin network against the 8-class one; ``gains``: the k0 / K
  sweeps of Table 5.2 (all three through ``ExtrasConfig``).

    python experiments/gpu_workspace.py --out $OUT/workspace        # the GPU run
    python experiments/gpu_workspace.py --smoke --out /tmp/ws_smoke  # tiny sizes: a CPU check (compilation-bound)
    python experiments/gpu_workspace.py --cpu-extras --parts jaco2,margins,gains --out runs/ws_extras_cpu
        # (its gpu_workspace.json is results/workspace/jaco2_margins_gains_cpu.json)

Writes ``<out>/gpu_workspace.json`` (``jaxclutter.utils.report.write_metrics``; rewritten after each
part, so a run cut short keeps what finished) and the figures beside it.
"""

from __future__ import annotations

import argparse
import dataclasses
import shutil
import sys
import time
from pathlib import Path

from bench_workspace import bench

from jaxclutter.utils.report import write_metrics
from jaxclutter.workspace.dataset import DatasetConfig
from jaxclutter.workspace.evaluation import Candidate, EvalConfig
from jaxclutter.workspace.experiment import FULL_CANDIDATES, ExperimentConfig, run
from jaxclutter.workspace.extras import ExtrasConfig

PARTS = ("bench", "planar", "jaco2", "margins", "gains")
FIGURES = ("maps_q0_pos.png", "maps_q0_neg.png", "confusion_uniform.png", "confusion_test.png", "areas.md",
           "jaco2_maps_q0_pos.png", "jaco2_maps_q0_neg.png", "margins_calibration.png",
           "gains_k0_manipulability.png", "gains_k0_joint_limits.png", "gains_gain.png", "report.md", "report.html")


def gpu_config(epochs: int) -> ExperimentConfig:
    """Full sizes, the candidates trained ``epochs`` epochs (40 keeps the whole run near 5 minutes)."""
    cands = tuple(dataclasses.replace(c, epochs=epochs) for c in FULL_CANDIDATES)
    base = ExperimentConfig()
    return dataclasses.replace(base, evaluation=dataclasses.replace(base.evaluation, candidates=cands),
                               extras=ExtrasConfig())


def smoke_config() -> ExperimentConfig:
    tiny = Candidate("segment_adam", "segment", (16, 16, 16), epochs=1, batch_size=256)
    return ExperimentConfig(
        evaluation=EvalConfig(train=DatasetConfig(n_uniform=3000, shard_size=3000, min_per_class=100,
                                                  resample_per_round=600, max_rounds=1),
                              n_val_uniform=1000, n_test_uniform=1000, n_uniform_test=1000,
                              candidates=(tiny, dataclasses.replace(tiny, name="raw_adam", encoding="raw"))),
        map_size=20, extras=ExtrasConfig.smoke())


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", required=True, help="output folder (JSON and figures)")
    ap.add_argument("--smoke", action="store_true", help="tiny sizes, seconds on a CPU")
    ap.add_argument("--parts", default=",".join(PARTS), help=f"comma-separated subset of {PARTS}")
    ap.add_argument("--cpu-extras", action="store_true",
                    help="the jaco2/margins/gains parts at ExtrasConfig.cpu() sizes (2-core CPU, minutes)")
    ap.add_argument("--epochs", type=int, default=40, help="epochs of each full-size candidate")
    ap.add_argument("--work", default="/tmp/gpu_workspace_work", help="scratch folder (data sets, checkpoints)")
    args = ap.parse_args(argv)
    parts = [p for p in args.parts.split(",") if p]
    bad = sorted(set(parts) - set(PARTS))
    if bad:
        raise SystemExit(f"--parts: unknown {bad}; choose from {PARTS}")
    out, work = Path(args.out), Path(args.work)
    out.mkdir(parents=True, exist_ok=True)
    if work.exists():
        shutil.rmtree(work)  # a fresh run: the datasets' config checks refuse mixed sizes
    cfg = smoke_config() if args.smoke else gpu_config(args.epochs)
    ex = ExtrasConfig.cpu() if args.cpu_extras else cfg.extras
    ex = dataclasses.replace(ex, jaco2_pairs=ex.jaco2_pairs if "jaco2" in parts else 0,
                             margin_pairs=ex.margin_pairs if "margins" in parts else 0,
                             gains_map=ex.gains_map if "gains" in parts else 0)
    cfg = dataclasses.replace(cfg, extras=ex)
    t0 = time.perf_counter()
    payload: dict = {"parts": parts, "smoke": args.smoke}

    def say(stage, done=0, total=0):
        if stage.startswith("train") and done % 10 and done != total:
            return
        print(f"[{time.perf_counter() - t0:.0f}s] {stage}: {done}/{total}", flush=True)

    def save():
        payload["wall_s"] = time.perf_counter() - t0
        write_metrics(out / "gpu_workspace.json", payload, config=cfg.to_json())

    if "bench" in parts:
        payload["bench"] = bench(2_000 if args.smoke else 1_000_000, np_pairs=5 if args.smoke else 30, repeats=3)
        b = payload["bench"]
        print(f"[{time.perf_counter() - t0:.0f}s] planar bench: 1M pairs in "
              f"{b['jax_seconds'] * 1e6 / b['config']['pairs']:.2f} s, agree {b['numpy_agrees_on_subset']}", flush=True)
        save()
    if "planar" in parts:
        m = run(cfg, work, progress=say)
        payload.update({k: m[k] for k in ("test_accuracy", "uniform_test_accuracy", "uniform_test_accuracy_b",
                                          "macro_recall", "uniform_macro_recall", "majority_floor_uniform",
                                          "majority_floor_test", "thesis_protocol_accuracy", "selected_by",
                                          "selected", "checkpoint", "areas", "map_agreement", "timings")})
        payload["evaluation"] = m["evaluation"]
        payload["extras"] = m.get("extras")
    elif any(p in parts for p in ("jaco2", "margins", "gains")):
        from jaxclutter.workspace.extras import run_extras

        work.mkdir(parents=True, exist_ok=True)
        payload["extras"] = run_extras(cfg.extras, work, progress=say)
    save()
    for name in FIGURES:
        if (work / name).exists():
            shutil.copy(work / name, out / name)
    summary = {k: payload[k] for k in ("selected", "uniform_test_accuracy", "uniform_test_accuracy_b",
                                       "test_accuracy", "macro_recall", "thesis_protocol_accuracy") if k in payload}
    print(f"summary {summary}")
    j = (payload.get("extras") or {}).get("jaco2")
    if j:
        print(f"jaco2: {j['pairs']} pairs labelled in {j['labels_seconds']:.2f} s ({j['pairs_per_s']:.3g} pairs/s; "
              f"first call {j['first_call_seconds']:.1f} s), uniform test accuracy {j['uniform_test']['accuracy']:.4f}")
    print(f"wall {payload['wall_s']:.0f} s -> {out / 'gpu_workspace.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
