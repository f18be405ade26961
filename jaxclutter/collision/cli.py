"""``jaxclutter collision generate | train | evaluate``: argument parsing for :mod:`.experiment`.

``--quick`` means the chapter's quick configs (``DataConfig.quick()``, ``StudyConfig.quick()``), the
same that ``jaxclutter reproduce --quick`` runs.
"""

from __future__ import annotations

import argparse
import dataclasses


def _cmd_generate(args: argparse.Namespace) -> int:
    from jaxclutter.collision.config import DataConfig
    from jaxclutter.collision.experiment import generate_split
    from jaxclutter.utils.report import tqdm_progress

    cfg = DataConfig.quick() if args.quick else DataConfig()
    if args.workers is not None:
        cfg = dataclasses.replace(cfg, workers=args.workers)
    with tqdm_progress() as progress:
        man = generate_split(cfg, args.split, args.out, samples=args.samples, seed=args.seed, progress=progress)
    c = man["counts"]
    print(f"wrote {c['samples']} samples ({c['colliding']} colliding, {c['free']} free, "
          f"{c['fingertip_only']} fingertip-only) in {man['shards_done']} shards to {args.out}")
    return 0


def _cmd_train(args: argparse.Namespace) -> int:
    from jaxclutter.collision.config import StudyConfig
    from jaxclutter.collision.experiment import train
    from jaxclutter.utils.report import tqdm_progress

    study = (StudyConfig.quick if args.quick else StudyConfig)(seed=args.seed, epochs=args.epochs)
    cfg = study.checker(args.model)
    with tqdm_progress() as progress:
        res = train(cfg, args.data, args.out, progress)
    print(f"trained {cfg.model} for {res.epochs_run} epochs (best {res.best_epoch}) in {res.seconds:.1f} s; "
          f"checkpoint {args.out}")
    return 0


def _cmd_evaluate(args: argparse.Namespace) -> int:
    from pathlib import Path

    from jaxclutter.collision.experiment import evaluate
    from jaxclutter.utils.report import tqdm_progress

    with tqdm_progress() as progress:
        m = evaluate(args.checkpoint, args.data, args.out, model=args.model, which=args.which,
                     threshold=args.threshold, progress=progress)
    print(f"{m['model']} on {args.data}: accuracy {m['accuracy']:.4f} precision {m['precision']} "
          f"recall {m['recall']} f1 {m['f1']} (n = {m['n']}); wrote {Path(args.out) / 'metrics.json'}")
    return 0


def register(subparsers) -> None:
    from jaxclutter.collision.models import MODELS

    p = subparsers.add_parser("collision", help="gripper-in-clutter collision datasets and checkers (thesis ch. 4)")
    sub = p.add_subparsers(dest="collision_command", required=True)
    g = sub.add_parser("generate", help="generate (or resume) a sharded dataset with a manifest")
    g.add_argument("--samples", type=int, default=None,
                   help="samples (default: the split's size, 60000 / 10000; quick 1500 / 500)")
    g.add_argument("--quick", action="store_true", help="the quick chapter's sizes (scenes of 50 samples)")
    g.add_argument("--out", required=True, help="output folder (resumes if it holds this config)")
    g.add_argument("--split", default="train", choices=["train", "test_unseen"],
                   help="train families, or the unseen-object families never used in training")
    g.add_argument("--seed", type=int, default=None, help="the split's seed (default: train 0, test_unseen 1)")
    g.add_argument("--workers", type=int, default=None, help="processes (default: all cores)")
    g.set_defaults(func=_cmd_generate)
    t = sub.add_parser("train", help="train a learned collision checker on a dataset (scene-grouped splits)")
    t.add_argument("--model", required=True, choices=sorted(MODELS))
    t.add_argument("--data", required=True, help="dataset folder of `collision generate`")
    t.add_argument("--out", required=True, help="checkpoint folder (resumes a run of the same config)")
    t.add_argument("--quick", action="store_true", help="small model, few epochs, 256-point clouds")
    t.add_argument("--epochs", type=int, default=None)
    t.add_argument("--seed", type=int, default=0)
    t.set_defaults(func=_cmd_train)
    e = sub.add_parser("evaluate", help="evaluate a checkpoint on any dataset; writes OUT/metrics.json")
    e.add_argument("--model", default=None, choices=sorted(MODELS),
                   help="the model the checkpoint must hold; picks the entry of a metrics JSON")
    e.add_argument("--checkpoint", required=True,
                   help="folder of `collision train --out`, or a metrics.json / study.json naming checkpoints")
    e.add_argument("--which", default="best", choices=["best", "latest"], help="which epoch (default best)")
    e.add_argument("--data", required=True, help="dataset folder")
    e.add_argument("--out", required=True, help="folder for metrics.json and the report")
    e.add_argument("--threshold", type=float, default=0.5, help="probability called colliding (default 0.5)")
    e.set_defaults(func=_cmd_evaluate)
