"""Collision-dataset chapter of the reproduction (thesis ch. 4.1-4.3, Fig. 4.4, 4.5, 4.7).

Generates a quick training set and an unseen-objects test set with the same code path as
``jaxclutter collision generate``, reports speed and class balance, and draws a figure of a few
samples: full camera view with the crop window, the I_s*, I_g*, I_c* crops and the merged point cloud
coloured by source, with the FCL label in each title.
"""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path
from typing import Callable

import numpy as np

from jaxclutter.collision.camera import Camera
from jaxclutter.collision.dataset import GenerationConfig, generate
from jaxclutter.collision.gripper import make_gripper
from jaxclutter.collision.samples import SampleConfig, SceneContext, make_sample, sample_pose
from jaxclutter.collision.scene import SPLITS, make_bin_scene
from jaxclutter.utils.bench import machine, timed
from jaxclutter.utils.io import atomic_write_json


@dataclasses.dataclass(frozen=True)
class ExperimentConfig:
    """Sizes: train / test_unseen samples, workers, seed."""

    train_samples: int = 60_000
    unseen_samples: int = 10_000
    workers: int = 2
    seed: int = 0

    @staticmethod
    def quick() -> "ExperimentConfig":
        return ExperimentConfig(train_samples=1500, unseen_samples=500)


def plot_samples(path: Path, seed: int = 1, n: int = 4) -> list[dict]:
    """Draws n samples of one fresh training scene (Fig. 4.4/4.5/4.7 style) to ``path``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rng = np.random.default_rng(seed)
    cam, g = Camera.d455(), make_gripper()
    ctx = SceneContext(make_bin_scene(rng, SPLITS["train"], n_objects=20), cam, g)
    cfg = SampleConfig()
    cats = ("colliding", "graze", "just_clear", "free_far")[:n]
    samples = []
    for c in cats:
        T, uv = sample_pose(ctx, rng, c, cfg)
        samples.append(make_sample(ctx, T, rng, cfg, uv))
    fig = plt.figure(figsize=(17, 3.4 * n))
    vmin, vmax = 700, 1020
    for r, s in enumerate(samples):
        u0, v0 = s["crop_uv"]
        lab = ("COLLISION" + (" (fingertip only)" if s["fingertip_only"] else "")) if s["collision"] else \
            f"free, d_min = {1000 * s['min_distance']:.1f} mm"
        ax = fig.add_subplot(n, 5, 5 * r + 1)
        full = ctx.I_s.astype(float).copy()
        full[v0:v0 + cfg.crop, u0:u0 + cfg.crop] = s["I_c"]
        ax.imshow(np.where(full > 0, full, np.nan), cmap="viridis", vmin=vmin, vmax=vmax)
        ax.add_patch(plt.Rectangle((u0, v0), cfg.crop, cfg.crop, fill=False, ec="r", lw=1.5))
        ax.set_title(f"camera 640x480 + crop | {lab}", fontsize=8)
        for k, key in enumerate(("I_s", "I_g", "I_c")):
            ax = fig.add_subplot(n, 5, 5 * r + 2 + k)
            img = s[key].astype(float)
            ax.imshow(np.where(img > 0, img, np.nan), cmap="viridis", vmin=vmin, vmax=vmax)
            ax.set_title(f"{key}* (156x156) | {lab}", fontsize=8)
            ax.axis("off")
        ax = fig.add_subplot(n, 5, 5 * r + 5, projection="3d")
        pc = s["pc"]
        for src, col in ((0, "tab:gray"), (1, "tab:red")):
            m = pc[:, 3] == src
            ax.scatter(pc[m, 0], pc[m, 1], -pc[m, 2], s=1, c=col, label=["scene", "gripper"][src])
        ax.set_title(f"PC_c N={len(pc)} | {lab}", fontsize=8)
        ax.legend(fontsize=6, markerscale=5)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return [{"collision": int(s["collision"]), "fingertip_only": int(s["fingertip_only"]),
             "min_distance": float(s["min_distance"])} for s in samples]


def run(cfg: ExperimentConfig, outdir: Path, progress: Callable[[str], None] | None = None) -> dict:
    """Generates both splits into outdir/{train,test_unseen}, the figure, and metrics.json."""
    say = progress or (lambda s: None)
    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    metrics = {"config": dataclasses.asdict(cfg), "meta": machine(), "splits": {}}
    for split, n in (("train", cfg.train_samples), ("test_unseen", cfg.unseen_samples)):
        gcfg = GenerationConfig(samples=n, split=split, seed=cfg.seed + (split != "train"),
                                samples_per_scene=50 if n < 5000 else 100, scenes_per_shard=4)
        man, dt = timed(generate, gcfg, outdir / split, workers=cfg.workers)
        c = man["counts"]
        metrics["splits"][split] = {"samples": c["samples"], "seconds": dt, "samples_per_s": c["samples"] / dt,
                                    "colliding_fraction": man["class_balance"]["colliding_fraction"],
                                    "fingertip_only_fraction": c["fingertip_only"] / c["samples"],
                                    "families": man["families"], "shards": man["shards_done"]}
        say(f"collision {split}: {c['samples']} samples in {dt:.1f} s ({c['samples'] / dt:.1f}/s), "
            f"colliding {man['class_balance']['colliding_fraction']:.3f}")
    metrics["figure_samples"] = plot_samples(outdir / "collision_samples.png")
    atomic_write_json(outdir / "metrics.json", metrics)
    return metrics


def reproduce(outdir: Path, quick: bool, progress=None):
    from jaxclutter.reproduce import ChapterResult

    cfg = ExperimentConfig.quick() if quick else ExperimentConfig()
    m = run(cfg, outdir, progress)
    rows = "\n".join(
        f"| {k} | {v['samples']} | {v['samples_per_s']:.1f} | {v['colliding_fraction']:.3f} | "
        f"{v['fingertip_only_fraction']:.3f} | {', '.join(v['families'])} |" for k, v in m["splits"].items())
    md = ("Simulated bin-picking cell (MuJoCo-settled bin, RealSense-D455-like virtual camera) standing in "
          "for the thesis's KUKA cell and real camera. Labels: python-fcl on the true meshes (bin included).\n\n"
          "| split | samples | samples/s | colliding | fingertip-only | shape families |\n|---|---|---|---|---|---|\n"
          f"{rows}\n\n![samples](collision_data/collision_samples.png)\n")
    summary = [f"{k}: {v['samples']} samples at {v['samples_per_s']:.1f}/s, colliding {v['colliding_fraction']:.3f}"
               for k, v in m["splits"].items()]
    return ChapterResult(title="Collision datasets (thesis ch. 4.1-4.3)", markdown=md, summary=summary, metrics=m)


def reproduce_models(outdir: Path, quick: bool, progress=None):
    """Chapter ``collision_models`` (thesis Tables 4.1-4.2): two checkers trained on a fresh dataset,
    beside the geometric height-field checker (tolerance chosen on validation).

    The two best of our measurements: ``residual_pointnet`` (ours) and the thesis's best, Fast-PointNet;
    quick (2-core CPU budget) at width 0.25 and Fast-PointNet on 256-point clouds (MixNet's 156 x 156
    convolution trunk took minutes per epoch on the 2-core CPU even at width 0.25)."""
    from jaxclutter.collision.study import StudyConfig, run as run_study, summary
    from jaxclutter.reproduce import ChapterResult

    outdir = Path(outdir)
    cfg = StudyConfig(models=("residual_pointnet", "fast_pointnet"), train_samples=3000, unseen_samples=1000,
                      samples_per_scene=25, quick=True, batches=(1, 256), timing_queries=32) if quick else \
        StudyConfig(models=("residual_pointnet", "fast_pointnet"), workers=os.cpu_count() or 2)
    res = run_study(cfg, outdir, progress=progress)
    m = summary(res)
    atomic_write_json(outdir / "metrics.json", m)
    rows = "\n".join(
        f"| {k} | {v['test_accuracy']:.3f} | {v['test_unseen_accuracy']:.3f} | {v['precision']:.3f} | "
        f"{v['recall']:.3f} | {v['f1']:.3f} | {v['threshold_safe']:.3f} | {v['recall_safe']:.3f} | "
        f"{v['precision_safe']:.3f} | {res['models'][k]['timing']['us_per_query_best']:.1f} |"
        for k, v in m["models"].items())
    if "heightfield" in m.get("baselines", {}):
        h = m["baselines"]["heightfield"]
        rows += (f"\n| height-field check (geometric, tolerance {1e3 * h['tolerance_m']:.2f} mm) | {h['test_accuracy']:.3f} | "
                 f"{h['test_unseen_accuracy']:.3f} | {h['precision']:.3f} | {h['recall']:.3f} | {h['f1']:.3f} | "
                 f"{1e3 * h['safe_tolerance_m']:.2f} mm | {h['recall_safe']:.3f} | {h['precision_safe']:.3f} | "
                 f"{h['us_per_query']:.1f} |")
    split_txt = "/".join(f"{round(100 * f)}" for f in cfg.checker(cfg.models[0]).fractions)
    md = (f"Learned collision checkers ({'quick: width 0.25, 256-point clouds, ' if quick else ''}"
          f"{cfg.train_samples} train samples, scene-grouped {split_txt} split, test_unseen {cfg.unseen_samples} "
          f"samples of held-out families). FCL on prebuilt BVHs: {res['fcl_us_per_query']:.1f} us/query.\n\n"
          "| model | test acc | unseen acc | precision | recall | F1 | safe thr | safe recall | safe precision "
          "| us/query |\n|---|---|---|---|---|---|---|---|---|---|\n" + rows + "\n")
    summ = [f"{k}: test {v['test_accuracy']:.3f}, unseen {v['test_unseen_accuracy']:.3f}" for k, v in m["models"].items()]
    return ChapterResult(title="Learned collision checkers (thesis Tables 4.1-4.2)", markdown=md, summary=summ,
                         metrics=m)
