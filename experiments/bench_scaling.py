"""Scaling of workspace labelling and of one training epoch over 1, 2, 4, 8 devices.

Runs the same pure functions sharded with :mod:`jaxclutter.parallel` over the first k devices of
the host and reports throughput and scaling efficiency ``throughput_k / (k * throughput_1)``.

  GPU host:   PYTHONPATH=. python3 experiments/bench_scaling.py --pairs 4000000 --out $OUT/bench_scaling.json
  CPU check:  XLA_FLAGS=--xla_force_host_platform_device_count=8 \
              .venv/bin/python experiments/bench_scaling.py --pairs 20000 --train 65536 --out runs/scaling
(forced host devices share the same cores, so the CPU run checks the code path, not the speed).
"""

from __future__ import annotations

import argparse
import sys

import jax
import numpy as np

from jaxclutter.parallel import make_mesh
from jaxclutter.utils.bench import median_time, result_path, throughput
from jaxclutter.utils.report import markdown_table, write_metrics
from jaxclutter.workspace import label_pairs
from jaxclutter.workspace.evaluation import Candidate, train_classifier


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--pairs", type=int, default=4_000_000, help="start/goal pairs to label per run")
    ap.add_argument("--train", type=int, default=1_048_576, help="training samples for the epoch timing")
    ap.add_argument("--batch", type=int, default=8192, help="global minibatch size")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--out", default="runs/scaling", help="results JSON (a folder: <folder>/bench_scaling.json)")
    args = ap.parse_args()

    rng = np.random.default_rng(0)
    lim = np.deg2rad(120.0)
    q0 = rng.uniform(-lim, lim, (args.pairs, 3)).astype(np.float32)
    goal = rng.uniform(-3.0, 3.0, (args.pairs, 2)).astype(np.float32)
    X = np.concatenate([q0, goal], 1)[: args.train]
    y = rng.integers(1, 9, len(X)).astype(np.int32)

    n_all = jax.device_count()
    counts = [k for k in (1, 2, 4, 8) if k <= n_all]
    rows = []
    for k in counts:
        mesh = make_mesh(k)
        # label_pairs returns host arrays, so a call is finished when it returns (no sync needed)
        t_label = median_time(lambda: label_pairs(q0, goal, mesh=mesh), args.repeats, min_sample_s=0.0)
        # Epoch 1 includes compilation; the steady-state epoch time is the median of the later ones.
        cfg = Candidate("scaling", "kinematic", (256, 256, 256), batch_size=args.batch, epochs=1 + args.repeats)
        hist = train_classifier(cfg, X, y, mesh=mesh).history
        t_epoch = float(np.median(np.diff([h.seconds for h in hist])))
        rows.append({"devices": k, "label_s": t_label, "rollouts_per_s": throughput(3 * args.pairs, t_label),
                     "epoch_s": t_epoch, "train_samples_per_s": throughput(len(X), t_epoch)})
        print(f"{k} device(s): label {t_label:.3f} s ({3 * args.pairs / t_label:.3g} rollouts/s), "
              f"epoch {t_epoch:.3f} s", flush=True)
    base = rows[0]
    for r in rows:
        r["label_efficiency"] = r["rollouts_per_s"] / (r["devices"] * base["rollouts_per_s"])
        r["train_efficiency"] = r["train_samples_per_s"] / (r["devices"] * base["train_samples_per_s"])
    path = write_metrics(result_path(args.out, "bench_scaling"), {"command": " ".join(sys.argv), "rows": rows},
                         config=vars(args))
    print(f"wrote {path}")
    keys = ["devices", "label_s", "rollouts_per_s", "label_efficiency", "epoch_s", "train_samples_per_s",
            "train_efficiency"]
    print(markdown_table(["devices", "label s", "rollouts/s", "eff.", "epoch s", "samples/s", "eff."],
                         [[r[k] for k in keys] for r in rows], fmt=[None, ".3f", ".3g", ".2f", ".3f", ".3g", ".2f"]))


if __name__ == "__main__":
    main()
