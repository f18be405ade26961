"""Chapter 5 end to end: dataset, SGD and Adam classifiers, workspace maps and Table 5.2.

``run(config, outdir, progress)`` writes into ``outdir``: ``dataset/`` (resumable), ``ckpt_adam/``
and ``ckpt_sgd/`` (orbax), ``maps.npz``, ``metrics.json``, ``areas.md`` and the figures
``maps_q0_pos.png``, ``maps_q0_neg.png``, ``confusion_adam.png``, ``confusion_sgd.png``,
``training.png``. ``reproduce`` is the entry of ``jaxclutter reproduce``.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any, Callable

import numpy as np

from jaxclutter.workspace.dataset import DatasetConfig, features, generate_dataset, sample_uniform
from jaxclutter.workspace.labels import label_pairs
from jaxclutter.workspace.maps import MAP_Q0, THESIS_AREAS, area_table_markdown, draw_thesis_maps, plot_confusion
from jaxclutter.workspace.model import TrainConfig, classification_report, predict_classes, time_to_target, train
from jaxclutter.utils.bench import timed
from jaxclutter.utils.io import atomic_write_bytes, atomic_write_json, atomic_write_text, npz_bytes, run_metadata

Progress = Callable[[str, int, int], None]
"""progress(stage, done, total): stage names a step ("label", "train adam", "map q0_pos" ...)."""


@dataclasses.dataclass(frozen=True)
class ExperimentConfig:
    """Sizes of the chapter-5 experiment.

    Attributes:
      dataset: dataset generation (full: 5 M uniform pairs plus one rare-class resampling round of
        800 k, about 5.8 M samples). Why this size (the classifier was data-limited with 1.25 M
        pairs) and the labelling time: RESULTS.md, chapter 5.
      adam, sgd: the two training runs.
      map_size: goals per side of each workspace map (>= 400 for the full run).
      uniform_test: fresh uniform pairs labelled by rollouts for an unbiased accuracy.
      target_accuracy: validation accuracy whose first-reached time is recorded.
    """

    dataset: DatasetConfig = dataclasses.field(
        default_factory=lambda: DatasetConfig(n_uniform=5_000_000, shard_size=250_000, min_per_class=80_000,
                                              resample_per_round=800_000))
    adam: TrainConfig = dataclasses.field(default_factory=lambda: TrainConfig(
        optimizer="adam", learning_rate=2e-3, epochs=60, batch_size=4096, hidden=(512, 512, 512)))
    sgd: TrainConfig = dataclasses.field(default_factory=lambda: TrainConfig(
        optimizer="sgd", learning_rate=0.2, epochs=60, batch_size=4096, hidden=(512, 512, 512)))
    map_size: int = 400
    uniform_test: int = 100_000
    target_accuracy: float = 0.97

    @staticmethod
    def quick() -> "ExperimentConfig":
        """Minutes on 2 CPU cores: small dataset, short training, 100 x 100 maps."""
        return ExperimentConfig(
            dataset=DatasetConfig.quick(),
            adam=TrainConfig(optimizer="adam", epochs=15, batch_size=256, hidden=(128, 128, 128)),
            sgd=TrainConfig(optimizer="sgd", learning_rate=0.1, epochs=15, batch_size=256,
                            hidden=(128, 128, 128)),
            map_size=100, uniform_test=5_000)

    def to_json(self) -> dict:
        return {"dataset": self.dataset.to_json(), "adam": self.adam.to_json(), "sgd": self.sgd.to_json(),
                "map_size": self.map_size, "uniform_test": self.uniform_test,
                "target_accuracy": self.target_accuracy}


def _report(rep: dict) -> dict:
    return {k: (np.asarray(v).tolist() if hasattr(v, "shape") else v) for k, v in rep.items()}


def run(config: ExperimentConfig, outdir: str | Path, progress: Progress | None = None) -> dict[str, Any]:
    """Runs the whole chapter and returns the metrics (also written to ``outdir/metrics.json``)."""
    say = progress or (lambda *a: None)
    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    timings: dict[str, float] = {}

    data, timings["dataset_s"] = timed(generate_dataset, config.dataset, outdir / "dataset",
                                       progress=lambda s, d, n: say(f"label {s}", d, n))
    X, y, split = features(data["q0"], data["goal"]), data["classes"], data["split"]

    # An unbiased test set: fresh uniform pairs, as a user of the network would query it.
    rng = np.random.default_rng([config.dataset.seed, 10**6])
    uq, ug = sample_uniform(rng, config.uniform_test)
    uy = label_pairs(uq, ug, config.dataset.label)
    Xu = features(uq, ug)

    results: dict[str, Any] = {}
    trained = {}
    for name, tcfg in (("adam", config.adam), ("sgd", config.sgd)):
        r = train(tcfg, X[split == 0], y[split == 0], X[split == 1], y[split == 1],
                  ckpt_dir=outdir / f"ckpt_{name}",
                  progress=lambda row, n=name, e=tcfg.epochs: say(f"train {n}", row.epoch, e))
        p = lambda u, model=r.model: predict_classes(model, u)  # noqa: E731
        rep = classification_report(y[split == 2], p(X[split == 2]))
        rep_u = classification_report(uy, p(Xu))
        trained[name] = p
        results[name] = {
            "test": _report(rep), "uniform_test": _report(rep_u), "history": r.history_json(),
            "train_seconds": r.seconds, "time_to_target_s": time_to_target(r.history, config.target_accuracy),
            "resumed_from": r.resumed_from,
        }
        plot_confusion(rep["confusion_row_normalised"], outdir / f"confusion_{name}.png",
                       f"{name}: test accuracy {rep['accuracy']:.3f} (row-normalised)")

    best = max(("adam", "sgd"), key=lambda k: results[k]["test"]["accuracy"])
    drawn = draw_thesis_maps(config.map_size, config.dataset.label, outdir, predict=trained[best],
                             net_name=f"network ({best})", chunk=config.dataset.shard_size)
    maps, area_rows, t_map = drawn["maps"], drawn["areas"], drawn["rollout_seconds"]
    for key, frac in drawn["agreement"].items():
        results[f"map_agreement_{key}"] = frac
    say("maps", len(MAP_Q0), len(MAP_Q0))
    timings["maps_rollout_s"] = t_map
    atomic_write_bytes(outdir / "maps.npz", npz_bytes(maps, level=6))
    _plot_training(results, outdir / "training.png")
    table = area_table_markdown(area_rows)
    atomic_write_text(outdir / "areas.md", table + "\n")

    metrics = {
        "meta": run_metadata(), "config": config.to_json(),
        "test_accuracy": results[best]["test"]["accuracy"],
        "test_accuracy_adam": results["adam"]["test"]["accuracy"],
        "test_accuracy_sgd": results["sgd"]["test"]["accuracy"],
        "uniform_test_accuracy_adam": results["adam"]["uniform_test"]["accuracy"],
        "uniform_test_accuracy_sgd": results["sgd"]["uniform_test"]["accuracy"],
        "best_optimizer": best,
        "class_counts": data["counts"].tolist(),
        "n_samples": int(len(y)), "resample_rounds": int(data["rounds"]),
        "areas": area_rows, "areas_thesis": dict(THESIS_AREAS),
        "timings": timings, "results": results,
    }
    atomic_write_json(outdir / "metrics.json", metrics)
    return metrics


def _plot_training(results: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 3.6))
    for name in ("adam", "sgd"):
        h = results[name]["history"]
        ep = [r["epoch"] for r in h]
        a.semilogy(ep, [r["loss"] for r in h], label=name)
        b.plot(ep, [r["val_accuracy"] for r in h], label=name)
    a.set_xlabel("epoch")
    a.set_ylabel("training NLL, Eq. (5.5)")
    b.set_xlabel("epoch")
    b.set_ylabel("validation accuracy")
    for ax in (a, b):
        ax.grid(alpha=0.3)
        ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def reproduce(outdir: Path, quick: bool = True, progress: Callable[[str], None] | None = None):
    """Chapter entry of ``jaxclutter reproduce``."""
    from jaxclutter.reproduce import ChapterResult

    cfg = ExperimentConfig.quick() if quick else ExperimentConfig()
    say = progress or (lambda s: None)
    last: dict[str, int] = {}

    def prog(stage, done, total):
        # One line per stage start and end; the CLI's own command draws bars instead.
        if stage not in last or done == total:
            say(f"{stage}: {done}/{total}")
        last[stage] = done

    m = run(cfg, outdir, prog)
    r = m["results"]
    lines = [
        f"{m['n_samples']} labelled pairs ({m['resample_rounds']} rare-class resampling rounds), "
        f"class counts c1..c8 {m['class_counts']}.",
        "",
        "| optimizer | test accuracy | balanced | uniform-test accuracy | train s |",
        "|---|---|---|---|---|",
    ]
    for k in ("adam", "sgd"):
        lines.append(f"| {k} | {r[k]['test']['accuracy']:.4f} | {r[k]['test']['balanced_accuracy']:.4f} "
                     f"| {r[k]['uniform_test']['accuracy']:.4f} | {r[k]['train_seconds']:.1f} |")
    lines += ["", "Table 5.2 (areas normalised by the union):", "", area_table_markdown(m["areas"]), ""]
    for key in MAP_Q0:
        lines.append(f"![maps]({outdir.name}/maps_{key}.png)")
    lines.append(f"\n![confusion]({outdir.name}/confusion_{m['best_optimizer']}.png)")
    md = "\n".join(lines) + "\n"
    a = m["areas"]["q0_pos rollouts"]
    summary = [
        f"test accuracy adam {m['test_accuracy_adam']:.4f}, sgd {m['test_accuracy_sgd']:.4f} (thesis 0.94)",
        f"areas q0=[pi/4,pi/3,pi/3]: F1 {a['no_optimization']:.3f}, F2 {a['manipulability']:.3f}, "
        f"F3 {a['joint_limits']:.3f} (thesis 0.80/0.93/0.82); union gain {100 * a['union_gain_over_best']:.1f} %",
    ]
    return ChapterResult("Chapter 5: learned choice of null-space objective", md, summary, m)
