"""Chapter 5 end to end (second edition, issue 16): held-out evaluation, maps, Table 5.2, and optionally
the Jaco2, the reachability margins and the gain sweeps.

``run(config, outdir, progress)`` writes into ``outdir``: ``eval/`` (the data sets and one checkpoint
folder per candidate network, :mod:`jaxclutter.workspace.evaluation`), ``maps.npz``, ``areas.md``,
``metrics.json`` and the figures ``maps_q0_pos.png``, ``maps_q0_neg.png``, ``confusion_uniform.png``,
``confusion_test.png`` (and, when configured, ``jaco2_*.png``, ``margins_calibration.png``,
``gains_*.png``). ``reproduce`` is the entry of ``jaxclutter reproduce``.

``metrics.json`` keys of the selected network (chosen on validation only): ``test_accuracy`` (the
clean rare-class-enriched test set), ``uniform_test_accuracy`` (fresh uniform pairs) and
``uniform_test_accuracy_b`` (fresh uniform pairs of another seed), ``macro_recall`` (clean enriched
test), ``thesis_protocol_accuracy`` (resample-then-split test split, the thesis's protocol),
``selected_by`` ("validation") and ``checkpoint`` (its folder, relative to ``outdir``).
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path
from typing import Any, Callable

import numpy as np

from jaxclutter.utils.io import atomic_write_bytes, atomic_write_json, atomic_write_text, npz_bytes, run_metadata
from jaxclutter.workspace.dataset import DatasetConfig
from jaxclutter.workspace.evaluation import Candidate, EvalConfig, predict_u, run_evaluation
from jaxclutter.workspace.model import TrainConfig
from jaxclutter.workspace.maps import MAP_Q0, THESIS_AREAS, area_table_markdown, draw_thesis_maps, plot_confusion

Progress = Callable[[str, int, int], None]
"""progress(stage, done, total): stage names a step ("label train uniform", "train seg256", "map q0_pos" ...)."""

FULL_CANDIDATES = (
    Candidate("segment_full_adam", "segment", (512, 512, 512), "adam", 2e-3, 60, 4096),
    Candidate("segment_full_sgd", "segment", (512, 512, 512), "sgd", 0.2, 60, 4096),
    Candidate("kinematic_full_adam", "kinematic", (512, 512, 512), "adam", 2e-3, 60, 4096),
    Candidate("raw_full_adam", "raw", (512, 512, 512), "adam", 2e-3, 60, 4096),
    Candidate("kinematic_thesis_adam", "kinematic", (128, 128, 128), "adam", 3e-3, 60, 4096),
    Candidate("raw_thesis_adam", "raw", (128, 128, 128), "adam", 3e-3, 60, 4096),
)
"""Full-size candidates: encodings segment / kinematic / raw (the thesis's u), full width 512 and the
thesis-like width 128 (the thesis gives 4 layers but no widths), Adam and SGD."""

QUICK_CANDIDATES = (
    Candidate("segment_adam", "segment", (256, 256, 256), "adam", 3e-3, 15, 1024),
    Candidate("raw_thesis_adam", "raw", (128, 128, 128), "adam", 3e-3, 3, 1024),
)
"""Quick candidates (2 CPU cores): the feature network and the thesis's raw-input network."""


@dataclasses.dataclass(frozen=True)
class ExperimentConfig:
    """Sizes of the chapter-5 experiment.

    Attributes:
      evaluation: data sets and candidate networks (:class:`~jaxclutter.workspace.evaluation.EvalConfig`).
      map_size: goals per side of each planar workspace map.
      adam, sgd: the first edition's two classifiers, trained by ``jaxclutter workspace train``
        (:func:`jaxclutter.workspace.model.train`; the chapter's evaluation uses ``evaluation``).
      extras: also run the Jaco2 (:mod:`~jaxclutter.workspace.jaco2`), margin
        (:mod:`~jaxclutter.workspace.margins`) and gain (:mod:`~jaxclutter.workspace.gains`) parts
        at these sizes (None: skip them); see :func:`jaxclutter.workspace.extras.run_extras`.
    """

    evaluation: EvalConfig = dataclasses.field(default_factory=lambda: EvalConfig(
        train=DatasetConfig(n_uniform=5_000_000, shard_size=250_000, min_per_class=80_000,
                            resample_per_round=800_000),
        n_val_uniform=400_000, n_test_uniform=400_000, n_uniform_test=400_000, candidates=FULL_CANDIDATES))
    map_size: int = 400
    extras: Any = None
    adam: TrainConfig = dataclasses.field(default_factory=lambda: TrainConfig(
        optimizer="adam", learning_rate=2e-3, epochs=60, batch_size=4096, hidden=(512, 512, 512)))
    sgd: TrainConfig = dataclasses.field(default_factory=lambda: TrainConfig(
        optimizer="sgd", learning_rate=0.2, epochs=60, batch_size=4096, hidden=(512, 512, 512)))

    @property
    def dataset(self) -> DatasetConfig:
        """The training dataset's settings (``jaxclutter workspace label`` generates it)."""
        return self.evaluation.train

    @staticmethod
    def quick() -> "ExperimentConfig":
        """About a minute on 2 otherwise idle CPU cores (RESULTS.md gives the measured time)."""
        return ExperimentConfig(
            evaluation=EvalConfig(
                train=DatasetConfig(n_uniform=400_000, shard_size=200_000, min_per_class=10_000,
                                    resample_per_round=80_000, max_rounds=1),
                n_val_uniform=20_000, n_test_uniform=20_000, n_uniform_test=40_000,
                candidates=QUICK_CANDIDATES),
            map_size=100,
            adam=TrainConfig(optimizer="adam", epochs=15, batch_size=256, hidden=(128, 128, 128)),
            sgd=TrainConfig(optimizer="sgd", learning_rate=0.1, epochs=15, batch_size=256, hidden=(128, 128, 128)))

    def to_json(self) -> dict:
        return {"evaluation": self.evaluation.to_json(), "map_size": self.map_size,
                "extras": None if self.extras is None else self.extras.to_json()}


def run(config: ExperimentConfig, outdir: str | Path, progress: Progress | None = None) -> dict[str, Any]:
    """Runs the whole chapter and returns the metrics (also written to ``outdir/metrics.json``)."""
    say = progress or (lambda *a: None)
    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    ev = run_evaluation(config.evaluation, outdir / "eval", progress=say)
    models, sets = ev.pop("_models"), ev.pop("_sets")
    best = ev["selected"]
    sel = ev["candidates"][best]["heldout"]
    model = models[best]
    for name in ("test", "uniform"):
        plot_confusion(np.asarray(sel[name]["confusion_row_normalised"]), outdir / f"confusion_{name}.png",
                       f"{best} on {name}: accuracy {sel[name]['accuracy']:.3f}, macro recall "
                       f"{sel[name]['macro_recall']:.3f}")
    t1 = time.perf_counter()
    drawn = draw_thesis_maps(config.map_size, config.evaluation.train.label, outdir,
                             predict=lambda u: predict_u(model, u), net_name=f"network ({best})",
                             chunk=min(config.map_size ** 2, 250_000))
    say("maps", len(MAP_Q0), len(MAP_Q0))
    atomic_write_bytes(outdir / "maps.npz", npz_bytes(drawn["maps"], level=6))
    atomic_write_text(outdir / "areas.md", area_table_markdown(drawn["areas"]) + "\n")
    metrics = {
        "meta": run_metadata(), "config": config.to_json(),
        "test_accuracy": sel["test"]["accuracy"],
        "uniform_test_accuracy": sel["uniform"]["accuracy"],
        "uniform_test_accuracy_b": sel["uniform_b"]["accuracy"],
        "macro_recall": sel["test"]["macro_recall"],
        "uniform_macro_recall": sel["uniform"]["macro_recall"],
        "majority_floor_uniform": sel["uniform"]["majority_floor"],
        "majority_floor_test": sel["test"]["majority_floor"],
        "thesis_protocol_accuracy": sel["thesis_test"]["accuracy"],
        "selected_by": ev["selected_by"], "selected": best,
        "checkpoint": f"eval/{ev['checkpoint']}",
        "evaluation": ev,
        "areas": drawn["areas"], "areas_thesis": dict(THESIS_AREAS),
        "map_agreement": drawn["agreement"],
        "timings": {"evaluation_s": ev["seconds"], "label_s": ev["label_seconds"],
                    "maps_s": time.perf_counter() - t1},
    }
    if config.extras is not None:
        from jaxclutter.workspace.extras import run_extras

        metrics["extras"] = run_extras(config.extras, outdir, progress=say,
                                       planar_areas=drawn["areas"])
    metrics["timings"]["total_s"] = time.perf_counter() - t0
    atomic_write_json(outdir / "metrics.json", metrics)
    return metrics


def candidate_table(m: dict) -> str:
    """Markdown: one row per candidate with its validation score and held-out numbers."""
    lines = ["| network | encoding | width | optimizer | params | val score | clean test acc | clean test "
             "macro recall | uniform acc | uniform acc (seed b) | uniform macro recall | thesis-protocol acc |",
             "|---" * 12 + "|"]
    for name, c in m["evaluation"]["candidates"].items():
        h, cd = c["heldout"], c["candidate"]
        mark = " (selected)" if name == m["selected"] else ""
        lines.append(f"| {name}{mark} | {cd['encoding']} | {cd['hidden'][0]} | {cd['optimizer']} | "
                     f"{c['parameters']:,} | {c['selection_score']:.4f} | {h['test']['accuracy']:.4f} | "
                     f"{h['test']['macro_recall']:.4f} | {h['uniform']['accuracy']:.4f} | "
                     f"{h['uniform_b']['accuracy']:.4f} | {h['uniform']['macro_recall']:.4f} | "
                     f"{h['thesis_test']['accuracy']:.4f} |")
    return "\n".join(lines)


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
    ev = m["evaluation"]
    sel = ev["candidates"][m["selected"]]["heldout"]
    probe = ev["nn_probe"]
    lines = [
        f"Held-out evaluation: training {ev['sizes']['train']:,} pairs; validation {ev['sizes']['val']:,}, "
        f"clean enriched test {ev['sizes']['test']:,}, uniform tests {ev['sizes']['uniform']:,} + "
        f"{ev['sizes']['uniform_b']:,} pairs, each from its own seeds. Selected on validation: "
        f"**{m['selected']}**.", "",
        candidate_table(m), "",
        f"Majority-class floor: uniform {m['majority_floor_uniform']:.3f}, clean enriched test "
        f"{m['majority_floor_test']:.3f}. 1-NN probe (leakage): recall c2..c7 on the thesis-protocol split "
        f"{[round(x, 2) if x is not None else None for x in probe['thesis_test']['recall'][1:7]]}, on the clean "
        f"test {[round(x, 2) if x is not None else None for x in probe['test']['recall'][1:7]]}.", "",
        "Per-class recall of the selected network, uniform test: "
        + ", ".join(f"c{i + 1} {r:.2f}" for i, r in enumerate(sel['uniform']['recall']) if r is not None), "",
        "Table 5.2 (areas normalised by the union):", "", area_table_markdown(m["areas"]), "",
    ]
    for key in MAP_Q0:
        lines.append(f"![maps]({outdir.name}/maps_{key}.png)")
    lines.append(f"\n![confusion]({outdir.name}/confusion_uniform.png)")
    a = m["areas"]["q0_pos rollouts"]
    summary = [
        f"selected {m['selected']} (on validation): uniform accuracy {m['uniform_test_accuracy']:.4f} "
        f"(seed b {m['uniform_test_accuracy_b']:.4f}), clean test {m['test_accuracy']:.4f} / macro recall "
        f"{m['macro_recall']:.4f}, thesis protocol {m['thesis_protocol_accuracy']:.4f} (thesis 0.94)",
        f"areas q0=[pi/4,pi/3,pi/3]: F1 {a['no_optimization']:.3f}, F2 {a['manipulability']:.3f}, "
        f"F3 {a['joint_limits']:.3f} (thesis 0.80/0.93/0.82); union gain {100 * a['union_gain_over_best']:.1f} %",
    ]
    return ChapterResult("Chapter 5: learned choice of null-space objective", "\n".join(lines) + "\n", summary, m)
