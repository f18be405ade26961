"""The collision chapter's runs (thesis ch. 4): two parts, each with its config (:mod:`.config`).

* ``collision_data`` (:class:`DataConfig`, ch. 4.1-4.3, Fig. 4.4, 4.5, 4.7): generates the train and
  unseen-objects test datasets with the code path of ``jaxclutter collision generate``, reports speed
  and class balance, and draws a figure of a few samples: full camera view with the crop window, the
  I_s*, I_g*, I_c* crops and the merged point cloud coloured by source, with the FCL label in each title.
* ``collision_models`` (:class:`StudyConfig`, Tables 4.1-4.2): checkers trained on fresh datasets
  beside the geometric height-field checker (:mod:`.study`).

:func:`run` runs either part into a folder (``metrics.json`` via
:func:`~jaxclutter.utils.report.write_metrics`, figures, ``report.md`` / ``report.html``);
:func:`reproduce` and :func:`reproduce_models` are the two chapters of ``jaxclutter reproduce`` on top
of it. :func:`generate_split`, :func:`train` and :func:`evaluate` are the ``jaxclutter collision``
commands (each also writes its folder's report).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from jaxclutter.collision.config import DataConfig, StudyConfig
from jaxclutter.utils.report import Progress, markdown_table, silent, write_metrics, write_report

__all__ = ["DataConfig", "StudyConfig", "run", "reproduce", "reproduce_models", "plot_samples", "generate_split",
           "train", "evaluate"]

DATA_TITLE = "Collision datasets (thesis ch. 4.1-4.3)"
MODELS_TITLE = "Learned collision checkers (thesis Tables 4.1-4.2)"
FIGURE = "collision_samples.png"


def plot_samples(path: Path, seed: int = 1, n: int = 4) -> list[dict]:
    """Draws n samples of one fresh training scene (Fig. 4.4/4.5/4.7 style) to ``path``."""
    from matplotlib.patches import Rectangle

    from jaxclutter.collision.camera import Camera
    from jaxclutter.collision.gripper import make_gripper
    from jaxclutter.collision.samples import SampleConfig, SceneContext, make_sample, sample_pose
    from jaxclutter.collision.scene import SPLITS, make_bin_scene
    from jaxclutter.utils.report import figure, save_figure

    rng = np.random.default_rng(seed)
    cam, g = Camera.d455(), make_gripper()
    ctx = SceneContext(make_bin_scene(rng, SPLITS["train"], n_objects=20), cam, g)
    cfg = SampleConfig()
    cats = ("colliding", "graze", "just_clear", "free_far")[:n]
    samples = []
    for c in cats:
        T, uv = sample_pose(ctx, rng, c, cfg)
        samples.append(make_sample(ctx, T, rng, cfg, uv))
    fig, axes = figure(n, 5, figsize=(17, 3.4 * n), squeeze=False)
    vmin, vmax = 700, 1020
    for r, s in enumerate(samples):
        u0, v0 = s["crop_uv"]
        lab = ("COLLISION" + (" (fingertip only)" if s["fingertip_only"] else "")) if s["collision"] else \
            f"free, d_min = {1000 * s['min_distance']:.1f} mm"
        ax = axes[r, 0]
        full = ctx.I_s.astype(float).copy()
        full[v0:v0 + cfg.crop, u0:u0 + cfg.crop] = s["I_c"]
        ax.imshow(np.where(full > 0, full, np.nan), cmap="viridis", vmin=vmin, vmax=vmax)
        ax.add_patch(Rectangle((u0, v0), cfg.crop, cfg.crop, fill=False, ec="r", lw=1.5))
        ax.set_title(f"camera 640x480 + crop | {lab}", fontsize=8)
        for k, key in enumerate(("I_s", "I_g", "I_c")):
            ax = axes[r, 1 + k]
            img = s[key].astype(float)
            ax.imshow(np.where(img > 0, img, np.nan), cmap="viridis", vmin=vmin, vmax=vmax)
            ax.set_title(f"{key}* (156x156) | {lab}", fontsize=8)
            ax.axis("off")
        axes[r, 4].remove()
        ax = fig.add_subplot(n, 5, 5 * r + 5, projection="3d")
        pc = s["pc"]
        for src, col in ((0, "tab:gray"), (1, "tab:red")):
            m = pc[:, 3] == src
            ax.scatter(pc[m, 0], pc[m, 1], -pc[m, 2], s=1, c=col, label=["scene", "gripper"][src])
        ax.set_title(f"PC_c N={len(pc)} | {lab}", fontsize=8)
        ax.legend(fontsize=6, markerscale=5)
    fig.tight_layout()
    save_figure(fig, path, dpi=90)
    return [{"collision": int(s["collision"]), "fingertip_only": int(s["fingertip_only"]),
             "min_distance": float(s["min_distance"])} for s in samples]


def run(config: DataConfig | StudyConfig, out: str | Path, progress: Progress = silent) -> dict:
    """Runs one part of the chapter into ``out``: the datasets (a :class:`DataConfig`) or the
    checkers (a :class:`StudyConfig`).

    Writes ``out/metrics.json``, the figures and ``out/report.md`` / ``report.html``.

    Returns:
      the metrics (as in metrics.json, without ``machine`` and ``config``).
    """
    if isinstance(config, DataConfig):
        return _run_data(config, Path(out), progress)
    if isinstance(config, StudyConfig):
        return _run_models(config, Path(out), progress)
    raise ValueError(f"config must be a DataConfig or a StudyConfig, got {type(config).__name__}")


def _run_data(cfg: DataConfig, out: Path, progress: Progress) -> dict:
    from jaxclutter.collision.dataset import generate_splits

    out.mkdir(parents=True, exist_ok=True)
    metrics = {"splits": {}}
    for split, r in generate_splits(cfg, out, progress).items():
        man, dt = r["manifest"], r["seconds"]
        c = man["counts"]
        metrics["splits"][split] = {"samples": c["samples"], "seconds": dt, "samples_per_s": c["samples"] / dt,
                                    "colliding_fraction": man["class_balance"]["colliding_fraction"],
                                    "fingertip_only_fraction": c["fingertip_only"] / c["samples"],
                                    "families": man["families"], "shards": man["shards_done"], "path": r["path"]}
        progress(f"collision {split}: {c['samples']} samples in {dt:.1f} s ({c['samples'] / dt:.1f}/s), "
                 f"colliding {man['class_balance']['colliding_fraction']:.3f}")
    metrics["figure_samples"] = plot_samples(out / FIGURE)
    write_metrics(out / "metrics.json", metrics, config=cfg)
    write_report(out, DATA_TITLE, _data_markdown(metrics))
    return metrics


def _data_markdown(m: dict) -> str:
    rows = [(k, v["samples"], v["samples_per_s"], v["colliding_fraction"], v["fingertip_only_fraction"],
             ", ".join(v["families"])) for k, v in m["splits"].items()]
    table = markdown_table(("split", "samples", "samples/s", "colliding", "fingertip-only", "shape families"), rows,
                           fmt=(None, None, ".1f", ".3f", ".3f", None))
    return ("Simulated bin-picking cell (MuJoCo-settled bin, RealSense-D455-like virtual camera) standing in "
            "for the thesis's KUKA cell and real camera. Labels: python-fcl on the true meshes (bin included).\n\n"
            f"{table}\n\n![samples]({FIGURE})\n")


def _run_models(cfg: StudyConfig, out: Path, progress: Progress) -> dict:
    from jaxclutter.collision.study import run as run_study, summary

    res = run_study(cfg, out, progress=progress)
    m = summary(res)
    m["fcl_us_per_query"] = res["fcl_us_per_query"]
    m["us_per_query_best"] = {k: v["timing"]["us_per_query_best"] for k, v in res["models"].items()}
    write_metrics(out / "metrics.json", m, config=cfg)
    write_report(out, MODELS_TITLE, _models_markdown(m, cfg))
    return m


def _models_markdown(m: dict, cfg: StudyConfig) -> str:
    quick = cfg.checker_sizes == "quick"
    rows = [(k, v["test_accuracy"], v["test_unseen_accuracy"], v["precision"], v["recall"], v["f1"],
             v["threshold_safe"], v["recall_safe"], v["precision_safe"], m["us_per_query_best"][k])
            for k, v in m["models"].items()]
    if "heightfield" in m.get("baselines", {}):
        h = m["baselines"]["heightfield"]
        rows.append((f"height-field check (geometric, tolerance {1e3 * h['tolerance_m']:.2f} mm)", h["test_accuracy"],
                     h["test_unseen_accuracy"], h["precision"], h["recall"], h["f1"],
                     f"{1e3 * h['safe_tolerance_m']:.2f} mm", h["recall_safe"], h["precision_safe"],
                     h["us_per_query"]))
    table = markdown_table(("model", "test acc", "unseen acc", "precision", "recall", "F1", "safe thr", "safe recall",
                            "safe precision", "us/query"), rows, fmt=(None,) + (".3f",) * 8 + (".1f",))
    split_txt = "/".join(f"{round(100 * f)}" for f in cfg.checker(cfg.models[0]).fractions) if cfg.models else ""
    return (f"Learned collision checkers ({'quick: width 0.25, 256-point clouds, ' if quick else ''}"
            f"{cfg.data.train_samples} train samples, scene-grouped {split_txt} split, test_unseen "
            f"{cfg.data.unseen_samples} samples of held-out families). FCL on prebuilt BVHs: "
            f"{m['fcl_us_per_query']:.1f} us/query.\n\n{table}\n")


def reproduce(out: str | Path, quick: bool, progress: Progress = silent):
    """Chapter ``collision_data``: :func:`run` of ``DataConfig.quick()`` or ``DataConfig()``."""
    from jaxclutter.reproduce import ChapterResult

    m = run(DataConfig.quick() if quick else DataConfig(), out, progress)
    summary = [f"{k}: {v['samples']} samples at {v['samples_per_s']:.1f}/s, colliding {v['colliding_fraction']:.3f}"
               for k, v in m["splits"].items()]
    return ChapterResult(title=DATA_TITLE, markdown=_data_markdown(m), summary=summary, metrics=m)


def reproduce_models(out: str | Path, quick: bool, progress: Progress = silent):
    """Chapter ``collision_models``: :func:`run` of ``StudyConfig.quick()`` or ``StudyConfig()``.

    The two best of our measurements: ``residual_pointnet`` (ours) and the thesis's best, Fast-PointNet;
    quick (2-core CPU budget) at width 0.25 and Fast-PointNet on 256-point clouds (MixNet's 156 x 156
    convolution trunk took minutes per epoch on the 2-core CPU even at width 0.25)."""
    from jaxclutter.reproduce import ChapterResult

    cfg = StudyConfig.quick() if quick else StudyConfig()
    m = run(cfg, out, progress)
    summ = [f"{k}: test {v['test_accuracy']:.3f}, unseen {v['test_unseen_accuracy']:.3f}" for k, v in m["models"].items()]
    return ChapterResult(title=MODELS_TITLE, markdown=_models_markdown(m, cfg), summary=summ, metrics=m)


def generate_split(cfg: DataConfig, split: str, out: str | Path, *, samples: int | None = None,
                   seed: int | None = None, progress: Progress = silent) -> dict:
    """``jaxclutter collision generate``: one split of ``cfg`` (``samples``, ``seed``: overrides) into
    ``out`` (resumed if it holds this config), with a ``report.md`` / ``report.html`` of its counts.

    Returns:
      the dataset's manifest.
    """
    from jaxclutter.collision.dataset import generate

    gcfg = cfg.generation(split, samples=samples, seed=seed)
    man = generate(gcfg, out, workers=cfg.workers, progress=progress)
    c = man["counts"]
    rows = [(k, n, c["colliding_by_category"].get(k)) for k, n in c["by_category"].items()]
    write_report(out, f"Collision dataset: {split}, {c['samples']} samples", (
        f"Seed {gcfg.seed}, {man['shards_done']} shards, shape families {', '.join(man['families'])}. "
        f"{c['colliding']} colliding, {c['free']} free, {c['fingertip_only']} fingertip-only "
        f"(colliding fraction {man['class_balance']['colliding_fraction']:.3f}).\n\n"
        + markdown_table(("pose category", "samples", "colliding"), rows) + "\n"))
    return man


def train(cfg, data: str | Path, out: str | Path, progress: Progress = silent):
    """``jaxclutter collision train``: a checker (a
    :class:`~jaxclutter.collision.checkers.CheckerConfig`) on the scene-grouped train split of the
    dataset folder ``data``, early stopping on its validation split; checkpoint (resumed if it holds
    this run) and a report of the epochs in ``out``.

    Returns:
      :class:`jaxclutter.learn.TrainResult`.
    """
    from jaxclutter.collision.checkers import load_arrays, scene_split, train_checker
    from jaxclutter.collision.models import model_spec

    arrays = load_arrays(data, model_spec(cfg.model).inputs)
    split = scene_split(arrays["scene_index"], cfg.fractions, cfg.seed)

    def on_epoch(e) -> None:
        progress(f"{cfg.model} epoch {e.epoch}: loss {e.loss:.4f} val_loss {e.val_loss:.4f} "
                 f"val_accuracy {e.val_accuracy:.4f} ({e.seconds:.1f} s)")

    res = train_checker(cfg, arrays, split, out, on_epoch)
    rows = [(h.epoch, h.loss, h.val_loss, h.val_accuracy, h.seconds) for h in res.history]
    write_report(out, f"Collision checker {cfg.model}", (
        f"{res.epochs_run} epochs (best {res.best_epoch}) on {len(split['train'])} train / {len(split['val'])} "
        f"validation samples of {Path(data).name} (scene-grouped).\n\n"
        + markdown_table(("epoch", "loss", "val loss", "val accuracy", "seconds"), rows) + "\n\n"
        + markdown_table(("setting", "value"), [(k, str(v)) for k, v in dataclasses.asdict(cfg).items()]) + "\n"))
    return res


def evaluate(path: str | Path, data: str | Path, out: str | Path, *, model: str | None = None, which: str = "best",
             threshold: float = 0.5, progress: Progress = silent) -> dict:
    """``jaxclutter collision evaluate``: a checker (a checkpoint folder or a metrics JSON naming
    checkpoints, see :func:`~jaxclutter.collision.checkers.load_checker`) on the dataset folder
    ``data``; writes ``out/metrics.json`` and its report.

    Returns:
      the metrics (:func:`~jaxclutter.collision.checkers.evaluate_scores` with model, checkpoint, data).
    """
    from jaxclutter.collision.checkers import evaluate_checker, load_arrays, load_checker

    checker = load_checker(path, which, model=model)
    progress(f"evaluating {checker.model} ({checker.path}) on {data}")
    m = evaluate_checker(checker, load_arrays(data, checker.inputs), threshold)
    m.update(model=checker.model, which=which, checkpoint=Path(checker.path), data=Path(data))
    out = Path(out)
    write_metrics(out / "metrics.json", m, config=checker.config)
    cats = [(k, v) for k, v in m["accuracy_by_category"].items()]
    write_report(out, f"Collision checker {checker.model} on {Path(data).name}", (
        markdown_table(("accuracy", "precision", "recall", "F1", "majority floor", "threshold", "n"),
                       [(m["accuracy"], m["precision"], m["recall"], m["f1"], m["majority_floor"], m["threshold"],
                         m["n"])], fmt=(".4f",) * 6 + (None,))
        + "\n\n" + markdown_table(("pose category", "accuracy"), cats, fmt=(None, ".4f")) + "\n"))
    return m
