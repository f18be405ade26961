"""``jaxclutter collision generate``: writes a sharded collision dataset with a tqdm progress bar."""

from __future__ import annotations

import argparse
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
