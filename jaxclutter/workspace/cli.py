"""``jaxclutter workspace label|train|map [--quick] --out DIR`` (thesis ch. 5): the stages of
:mod:`jaxclutter.workspace.experiment`, on the same :class:`~jaxclutter.workspace.experiment.ExperimentConfig`
that ``jaxclutter reproduce`` uses, with tqdm bars; each command ends by rewriting ``OUT/report.md`` and
``OUT/report.html`` with what the folder holds."""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path


def _config(args):
    from jaxclutter.workspace.experiment import ExperimentConfig

    cfg = ExperimentConfig.quick() if args.quick else ExperimentConfig()
    if getattr(args, "size", None) is not None:
        cfg = dataclasses.replace(cfg, map_size=args.size)
    return cfg


def _cmd_label(args) -> int:
    from jaxclutter.utils.report import tqdm_progress
    from jaxclutter.workspace import experiment

    with tqdm_progress() as progress:
        sets = experiment.label(_config(args), args.out, progress=progress)
    page = experiment.write_chapter_report(args.out)
    sizes = ", ".join(f"{k} {len(v['classes']):,}" for k, v in sets.items())
    print(f"labelled pairs: {sizes} -> {Path(args.out) / 'eval'}; report {page}")
    return 0


def _cmd_train(args) -> int:
    from jaxclutter.utils.report import tqdm_progress
    from jaxclutter.workspace import experiment

    with tqdm_progress() as progress:
        ev, _ = experiment.train(_config(args), args.out, progress=progress, label_missing=False)
    page = experiment.write_chapter_report(args.out)
    print(experiment.candidate_table(ev))
    print(f"selected on validation: {ev['selected']} -> {Path(args.out) / 'eval' / ev['checkpoint']}; report {page}")
    return 0


def _cmd_map(args) -> int:
    from jaxclutter.utils.report import tqdm_progress
    from jaxclutter.workspace import experiment
    from jaxclutter.workspace.evaluation import load_predictor, selected_checkpoint
    from jaxclutter.workspace.maps import area_table_markdown

    cfg = _config(args)
    ckpt = selected_checkpoint(Path(args.out) / "eval")
    predict = net_name = None
    if ckpt is not None:
        net = load_predictor(ckpt)
        predict, net_name = (lambda u: net(u[:, :3], u[:, 3:])), f"network ({ckpt.name[len('ckpt_'):]})"
    with tqdm_progress() as progress:
        drawn = experiment.draw_maps(cfg, args.out, predict=predict, net_name=net_name or "network",
                                     progress=progress)
    page = experiment.write_chapter_report(args.out)
    print(area_table_markdown(drawn["areas"]))
    print(f"maps written to {args.out}/maps_*.png" + ("" if predict else " (no trained network there: rollout maps only)")
          + f"; report {page}")
    return 0


def register(subparsers: argparse._SubParsersAction) -> None:
    """Adds ``workspace label|train|map``."""
    p = subparsers.add_parser("workspace", help="thesis ch. 5: workspace labelling, classifier, maps")
    sub = p.add_subparsers(dest="workspace_command", required=True)
    for name, fn, help_ in (
        ("label", _cmd_label, "label every data set of the evaluation (resumable) into OUT/eval"),
        ("train", _cmd_train, "train the candidate networks on OUT/eval, select on validation, report held-out "
                              "sets (resumes from OUT/eval/ckpt_*)"),
        ("map", _cmd_map, "workspace maps and the Table 5.2 areas for the thesis start configurations "
                          "(with the network `train` selected, if OUT holds one)"),
    ):
        s = sub.add_parser(name, help=help_)
        s.add_argument("--quick", action="store_true", help="small sizes (minutes on 2 CPU cores)")
        s.add_argument("--out", required=True, help="output folder")
        if name == "map":
            s.add_argument("--size", type=int, default=None, help="grid points per side (default 400; quick 100)")
        s.set_defaults(func=fn)
