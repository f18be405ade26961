"""``jaxclutter workspace label|train|map [--quick] --out DIR`` (thesis ch. 5), with tqdm bars."""

from __future__ import annotations

import argparse
from pathlib import Path


class _Bars:
    """progress(stage, done, total) -> one tqdm bar per stage (CLI layer only)."""

    def __init__(self):
        self.bars = {}

    def __call__(self, stage: str, done: int, total: int) -> None:
        from tqdm import tqdm

        bar = self.bars.get(stage)
        if bar is None:
            bar = self.bars[stage] = tqdm(total=total, desc=stage, unit="", leave=True)
        bar.total = total
        bar.update(done - bar.n)
        if done >= total:
            bar.close()

    def close(self):
        for b in self.bars.values():
            b.close()


def _config(args):
    from jaxclutter.workspace.experiment import ExperimentConfig

    return ExperimentConfig.quick() if args.quick else ExperimentConfig()


def _cmd_label(args) -> int:
    from jaxclutter.workspace.dataset import generate_dataset

    cfg = _config(args)
    bars = _Bars()
    data = generate_dataset(cfg.dataset, Path(args.out) / "dataset",
                            progress=lambda s, d, n: bars(f"label {s}", d, n))
    bars.close()
    print(f"{len(data['classes'])} pairs, class counts c1..c8 {data['counts'].tolist()} -> {args.out}/dataset")
    return 0


def _cmd_train(args) -> int:
    from jaxclutter.workspace.dataset import features, load_dataset
    from jaxclutter.workspace.model import classification_report, predict_classes, train

    cfg = _config(args)
    data = load_dataset(Path(args.out) / "dataset")
    X, y, s = features(data["q0"], data["goal"]), data["classes"], data["split"]
    for tcfg in (cfg.adam, cfg.sgd):
        if args.optimizer not in ("both", tcfg.optimizer):
            continue
        bars = _Bars()
        r = train(tcfg, X[s == 0], y[s == 0], X[s == 1], y[s == 1],
                  ckpt_dir=Path(args.out) / f"ckpt_{tcfg.optimizer}",
                  progress=lambda row, t=tcfg: bars(f"train {t.optimizer}", row.epoch, t.epochs))
        bars.close()
        rep = classification_report(y[s == 2], predict_classes(r.model, X[s == 2]))
        resumed = f" (resumed after epoch {r.resumed_from})" if r.resumed_from else ""
        print(f"{tcfg.optimizer}: test accuracy {rep['accuracy']:.4f}, balanced {rep['balanced_accuracy']:.4f}, "
              f"{r.seconds:.1f} s{resumed}")
    return 0


def _cmd_map(args) -> int:
    from jaxclutter.workspace.maps import area_table_markdown, draw_thesis_maps
    from jaxclutter.workspace.model import load_classifier, predict_classes
    from jaxclutter.utils.io import atomic_write_text

    cfg = _config(args)
    out = Path(args.out)
    n = cfg.map_size if args.size is None else args.size
    net = ckpt = None
    names = ("adam", "sgd") if args.optimizer == "both" else (args.optimizer,)
    found = [out / f"ckpt_{k}" for k in names if (out / f"ckpt_{k}" / "train_config.json").exists()]
    if found:
        ckpt = found[0]
        model = load_classifier(ckpt)
        net = lambda u: predict_classes(model, u)  # noqa: E731
    bars = _Bars()
    rows = draw_thesis_maps(n, cfg.dataset.label, out, predict=net, net_name=f"network ({ckpt.name[5:]})"
                            if net is not None else "network", chunk=min(n * n, 65536), progress=bars)["areas"]
    bars.close()
    table = area_table_markdown(rows)
    atomic_write_text(out / "areas.md", table + "\n")
    print(table)
    print(f"maps written to {out}/maps_*.png" + ("" if net else " (no checkpoint found: rollout maps only)"))
    return 0


def register(subparsers: argparse._SubParsersAction) -> None:
    """Adds ``workspace label|train|map``."""
    p = subparsers.add_parser("workspace", help="thesis ch. 5: workspace labelling, classifier, maps")
    sub = p.add_subparsers(dest="workspace_command", required=True)
    for name, fn, help_ in (
        ("label", _cmd_label, "generate the labelled dataset (resumable) into OUT/dataset"),
        ("train", _cmd_train, "train the classifier(s) on OUT/dataset (resumes from OUT/ckpt_*)"),
        ("map", _cmd_map, "workspace maps and the Table 5.2 areas for the thesis start configurations"),
    ):
        s = sub.add_parser(name, help=help_)
        s.add_argument("--quick", action="store_true", help="small sizes (minutes on 2 CPU cores)")
        s.add_argument("--out", required=True, help="output folder")
        if name in ("train", "map"):
            s.add_argument("--optimizer", choices=("both", "adam", "sgd"), default="both",
                           help="which classifier to train / draw (map: 'both' uses adam, else sgd)")
        if name == "map":
            s.add_argument("--size", type=int, default=None, help="grid points per side (default 400; quick 100)")
        s.set_defaults(func=fn)

