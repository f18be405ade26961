"""``jaxclutter collision generate | train | evaluate``: datasets (tqdm progress bar), learned checkers."""

from __future__ import annotations

import argparse
import dataclasses
import os


def _cmd_generate(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from jaxclutter.collision.dataset import GenerationConfig, generate

    kw = {"split": args.split, "seed": args.seed}
    if args.samples is not None:
        kw["samples"] = args.samples
    cfg = GenerationConfig.quick(**kw) if args.quick else GenerationConfig(**kw)
    bar = tqdm(total=cfg.samples, unit="sample", desc=f"collision {cfg.split}")

    def progress(done: int, total: int) -> None:
        bar.update(done - bar.n)

    man = generate(cfg, args.out, workers=args.workers, progress=progress)
    bar.close()
    c = man["counts"]
    print(f"wrote {c['samples']} samples ({c['colliding']} colliding, {c['free']} free, "
          f"{c['fingertip_only']} fingertip-only) in {man['shards_done']} shards to {args.out}")
    return 0


def _cmd_train(args: argparse.Namespace) -> int:
    from jaxclutter.collision.checkers import CheckerConfig, load_arrays, model_spec, scene_split, train_checker

    cfg = CheckerConfig.quick(args.model, seed=args.seed) if args.quick else CheckerConfig(model=args.model, seed=args.seed)
    if args.epochs is not None:
        cfg = dataclasses.replace(cfg, epochs=args.epochs)
    arrays = load_arrays(args.data, model_spec(cfg.model).inputs)
    split = scene_split(arrays["scene_index"], cfg.fractions, cfg.seed)

    def progress(e) -> None:
        print(f"epoch {e.epoch}: loss {e.loss:.4f} val_loss {e.val_loss:.4f} val_accuracy {e.val_accuracy:.4f} "
              f"({e.seconds:.1f} s)", flush=True)

    res = train_checker(cfg, arrays, split, args.out, progress)
    print(f"trained {cfg.model} for {res.epochs_run} epochs (best {res.best_epoch}) in {res.seconds:.1f} s; "
          f"checkpoint {args.out}")
    return 0


def _cmd_evaluate(args: argparse.Namespace) -> int:
    from pathlib import Path

    from jaxclutter.collision.checkers import evaluate_scores, inputs_of, load_arrays, load_trained, model_spec
    from jaxclutter.collision.checkers import probabilities, write_metrics

    module, cfg = load_trained(args.checkpoint, args.model)
    arrays = load_arrays(args.data, model_spec(cfg.model).inputs)
    p = probabilities(module, inputs_of(arrays, cfg.model, points=cfg.points))
    m = evaluate_scores(arrays["collision"], p, arrays["category"], args.threshold)
    m.update(model=cfg.model, checkpoint=str(args.checkpoint), data=str(args.data))
    out = Path(args.out)
    write_metrics(out / "metrics.json", m)
    print(f"{cfg.model} on {args.data}: accuracy {m['accuracy']:.4f} precision {m['precision']} "
          f"recall {m['recall']} f1 {m['f1']} (n = {m['n']}); wrote {out / 'metrics.json'}")
    return 0


def register(subparsers) -> None:
    p = subparsers.add_parser("collision", help="gripper-in-clutter collision datasets (thesis ch. 4)")
    sub = p.add_subparsers(dest="collision_command", required=True)
    g = sub.add_parser("generate", help="generate (or resume) a sharded dataset with a manifest")
    g.add_argument("--samples", type=int, default=None, help="samples (default 60000, quick 2000)")
    g.add_argument("--quick", action="store_true", help="quick sizes (fewer samples per scene)")
    g.add_argument("--out", required=True, help="output folder (resumes if it holds this config)")
    g.add_argument("--split", default="train", choices=["train", "test_unseen"],
                   help="train families, or the unseen-object families never used in training")
    g.add_argument("--seed", type=int, default=0)
    g.add_argument("--workers", type=int, default=os.cpu_count() or 1, help="processes (default: all cores)")
    g.set_defaults(func=_cmd_generate)
    from jaxclutter.collision.models import MODELS

    t = sub.add_parser("train", help="train a learned collision checker on a dataset (scene-grouped splits)")
    t.add_argument("--model", required=True, choices=sorted(MODELS))
    t.add_argument("--data", required=True, help="dataset folder of `collision generate`")
    t.add_argument("--out", required=True, help="checkpoint folder (resumes a run of the same config)")
    t.add_argument("--quick", action="store_true", help="small model, few epochs, 256-point clouds")
    t.add_argument("--epochs", type=int, default=None)
    t.add_argument("--seed", type=int, default=0)
    t.set_defaults(func=_cmd_train)
    e = sub.add_parser("evaluate", help="evaluate a checkpoint on any dataset; writes OUT/metrics.json")
    e.add_argument("--model", required=True, choices=sorted(MODELS))
    e.add_argument("--checkpoint", required=True, help="folder of `collision train --out`")
    e.add_argument("--data", required=True, help="dataset folder")
    e.add_argument("--out", required=True, help="folder for metrics.json")
    e.add_argument("--threshold", type=float, default=0.5, help="probability called colliding (default 0.5)")
    e.set_defaults(func=_cmd_evaluate)
