"""Chapter 5 end to end: labelled data sets, classifiers chosen on validation and scored on held-out
sets, workspace maps and Table 5.2, and optionally the Jaco2, the reachability margins and the gain sweeps.

One :class:`ExperimentConfig` (``.quick()`` for 2 CPU cores) drives three stages, each resumable in its
output folder ``out`` and each a ``jaxclutter workspace`` command:

* :func:`label` (``workspace label``): every data set of the evaluation under ``out/eval``
  (:func:`jaxclutter.workspace.evaluation.build_sets`);
* :func:`train` (``workspace train``): every candidate network trained on them, the selection on
  validation and the held-out reports (``out/eval/ckpt_<name>``, ``out/eval/evaluation.json``), and
  the confusion matrices of the selected network (``confusion_test.png``, ``confusion_uniform.png``);
* :func:`draw_maps` (``workspace map``): rollout and network maps of both thesis start configurations
  (``maps_q0_pos.png``, ``maps_q0_neg.png``, ``maps.npz``) and their Table 5.2 areas (``areas.md``,
  ``maps.json``).

:func:`run` runs the three (and, when configured, :func:`jaxclutter.workspace.extras.run_extras`:
``jaco2_*.png``, ``margins_calibration.png``, ``gains_*.png``) and writes ``metrics.json``;
:func:`reproduce` is the chapter's entry of ``jaxclutter reproduce``. After each stage (CLI) and after
:func:`run`, :func:`write_chapter_report` writes ``report.md`` and ``report.html`` from what the folder
holds so far (:func:`chapter_markdown`).

``metrics.json`` keys of the selected network (chosen on validation only): ``test_accuracy`` (the
clean rare-class-enriched test set), ``uniform_test_accuracy`` (fresh uniform pairs) and
``uniform_test_accuracy_b`` (fresh uniform pairs of another seed), ``macro_recall`` (clean enriched
test), ``thesis_protocol_accuracy`` (resample-then-split test split, the thesis's protocol),
``selected_by`` ("validation") and ``checkpoint`` (its folder, relative to ``out``).
"""

from __future__ import annotations

import dataclasses
import json
import time
from pathlib import Path
from typing import Any, Callable

import numpy as np

from jaxclutter.utils import shards
from jaxclutter.utils.io import atomic_write_bytes, atomic_write_text, npz_bytes
from jaxclutter.utils.report import Progress, markdown_table, silent, write_metrics, write_report
from jaxclutter.workspace.dataset import DatasetConfig
from jaxclutter.workspace.evaluation import (
    SET_NAMES, SUMMARY, Candidate, EvalConfig, build_sets, missing_sets, predict_u, run_evaluation,
)
from jaxclutter.workspace.extras import THESIS_UNION_GAIN, ExtrasConfig, run_extras
from jaxclutter.workspace.maps import MAP_Q0, THESIS_AREAS, area_table_markdown, draw_thesis_maps, plot_confusion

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

MAP_CHUNK = 250_000
"""Goals labelled per call when drawing a map (bounds memory; the classes do not depend on it)."""


@dataclasses.dataclass(frozen=True)
class ExperimentConfig:
    """Sizes of the chapter-5 experiment, shared by ``jaxclutter workspace`` and ``jaxclutter reproduce``.

    Attributes:
      evaluation: data sets and candidate networks (:class:`~jaxclutter.workspace.evaluation.EvalConfig`).
      map_size: goals per side of each planar workspace map.
      extras: also run the Jaco2 (:mod:`~jaxclutter.workspace.jaco2`), margin
        (:mod:`~jaxclutter.workspace.margins`) and gain-sweep parts at these sizes (None: skip them);
        see :func:`jaxclutter.workspace.extras.run_extras`.
    """

    evaluation: EvalConfig = dataclasses.field(default_factory=lambda: EvalConfig(
        train=DatasetConfig(n_uniform=5_000_000, shard_size=250_000, min_per_class=80_000,
                            resample_per_round=800_000),
        n_val_uniform=400_000, n_test_uniform=400_000, n_uniform_test=400_000, candidates=FULL_CANDIDATES))
    map_size: int = 400
    extras: ExtrasConfig | None = None

    def __post_init__(self):
        if not (isinstance(self.map_size, int) and self.map_size >= 1):
            raise ValueError(f"ExperimentConfig.map_size must be a positive int, got {self.map_size!r}")
        if self.extras is not None and not isinstance(self.extras, ExtrasConfig):
            raise ValueError(f"ExperimentConfig.extras must be an ExtrasConfig or None, got {type(self.extras).__name__}")

    @classmethod
    def quick(cls) -> "ExperimentConfig":
        """Minutes on 2 otherwise idle CPU cores: 400,000 training pairs, two small candidates, 100 x 100 maps."""
        return cls(
            evaluation=EvalConfig(
                train=DatasetConfig(n_uniform=400_000, shard_size=200_000, min_per_class=10_000,
                                    resample_per_round=80_000, max_rounds=1),
                n_val_uniform=20_000, n_test_uniform=20_000, n_uniform_test=40_000,
                candidates=QUICK_CANDIDATES),
            map_size=100)

    def to_json(self) -> dict:
        return {"evaluation": self.evaluation.to_json(), "map_size": self.map_size,
                "extras": None if self.extras is None else self.extras.to_json()}


TITLE = "Chapter 5: learned choice of null-space objective"
"""Title of the chapter's report page (and of its section in ``jaxclutter reproduce``'s)."""
MAPS = "maps.json"
"""File of :func:`draw_maps`'s areas and agreement in the output folder."""


def label(config: ExperimentConfig, out: str | Path, progress: Progress = silent) -> dict[str, dict]:
    """Labels (or resumes) every data set of the evaluation under ``out/eval``; returns them
    (:func:`jaxclutter.workspace.evaluation.build_sets`)."""
    return build_sets(config.evaluation, Path(out) / "eval", progress or silent)


def train(config: ExperimentConfig, out: str | Path, progress: Progress = silent, *,
          label_missing: bool = True) -> tuple[dict[str, Any], dict[str, Any]]:
    """Trains every candidate, selects on validation, reports the held-out sets and draws the
    selected network's confusion matrices (Fig. 5.4) into ``out``.

    Args:
      config: the experiment. out: its folder (data sets and checkpoints under ``out/eval``; a run
        there resumes). progress: ``(stage, done, total)``.
      label_missing: label data sets that are not there yet (False: refuse, as ``workspace train``
        does, so that a long labelling never starts unasked).

    Returns:
      (the evaluation summary of :func:`~jaxclutter.workspace.evaluation.run_evaluation`, also in
      ``out/eval/evaluation.json``; name -> best-validation network).

    Raises:
      FileNotFoundError: ``label_missing`` is False and a data set is missing.
    """
    out = Path(out)
    folder = out / "eval"
    if not label_missing:
        missing = missing_sets(folder)
        if missing:
            raise FileNotFoundError(f"no dataset {', '.join(missing)} in {folder}: run "
                                    f"`jaxclutter workspace label --out {out}` (with the same --quick) first")
    ev = run_evaluation(config.evaluation, folder, progress=progress or silent)
    models = ev.pop("_models")
    ev.pop("_sets")
    best = ev["selected"]
    sel = ev["candidates"][best]["heldout"]
    for name in ("test", "uniform"):
        plot_confusion(np.asarray(sel[name]["confusion_row_normalised"]), out / f"confusion_{name}.png",
                       f"{best} on {name}: accuracy {sel[name]['accuracy']:.3f}, macro recall "
                       f"{sel[name]['macro_recall']:.3f}")
    return ev, models


def draw_maps(config: ExperimentConfig, out: str | Path, predict: Callable[[np.ndarray], np.ndarray] | None = None,
              net_name: str = "network", progress: Progress = silent) -> dict[str, Any]:
    """Maps of both thesis start configurations and their Table 5.2 areas (module docstring's files).

    Args:
      config: ``map_size`` and the rollouts' ``evaluation.train.label``. out: output folder.
      predict: (N, 5) u -> (N,) classes of a network drawn beside the rollouts (None: rollouts only).
      net_name: the network's name in the figure titles. progress: ``(stage, done, total)`` per chunk.

    Returns:
      :func:`jaxclutter.workspace.maps.draw_thesis_maps`'s dict (maps, areas, agreement, rollout_seconds).
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    drawn = draw_thesis_maps(config.map_size, config.evaluation.train.label, out, predict=predict,
                             net_name=net_name, chunk=min(config.map_size ** 2, MAP_CHUNK), progress=progress)
    atomic_write_bytes(out / "maps.npz", npz_bytes(drawn["maps"], level=6))
    atomic_write_text(out / "areas.md", area_table_markdown(drawn["areas"]) + "\n")
    write_metrics(out / MAPS, {"areas": drawn["areas"], "agreement": drawn["agreement"],
                               "network": net_name if predict is not None else None,
                               "rollout_seconds": drawn["rollout_seconds"]},
                  config={"map_size": config.map_size, "label": dataclasses.asdict(config.evaluation.train.label)})
    return drawn


def run(config: ExperimentConfig, out: str | Path, progress: Progress = silent) -> dict[str, Any]:
    """Runs the whole chapter (:func:`label`, :func:`train`, :func:`draw_maps`, the extras), writes
    ``out/metrics.json`` (:func:`jaxclutter.utils.report.write_metrics`: these metrics with the machine and
    the config) and the chapter's report page, and returns the metrics."""
    say = progress or silent
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    ev, models = train(config, out, say)
    best = ev["selected"]
    sel = ev["candidates"][best]["heldout"]
    model = models[best]
    t1 = time.perf_counter()
    drawn = draw_maps(config, out, predict=lambda u: predict_u(model, u), net_name=f"network ({best})")
    say("maps", len(MAP_Q0), len(MAP_Q0))
    metrics = {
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
        metrics["extras"] = run_extras(config.extras, out, progress=say, planar_areas=drawn["areas"])
    metrics["timings"]["total_s"] = time.perf_counter() - t0
    write_metrics(out / "metrics.json", metrics, config=config.to_json())
    write_chapter_report(out)
    return metrics


def candidate_table(ev: dict) -> str:
    """Markdown: one row per candidate of an evaluation summary, its validation score and held-out numbers."""
    header = ["network", "encoding", "width", "optimizer", "params", "val score", "clean test acc",
              "clean test macro recall", "uniform acc", "uniform acc (seed b)", "uniform macro recall",
              "thesis-protocol acc"]
    rows = []
    for name, c in ev["candidates"].items():
        h, cd = c["heldout"], c["candidate"]
        rows.append([f"{name} (selected)" if name == ev["selected"] else name, cd["encoding"], cd["hidden"][0],
                     cd["optimizer"], f"{c['parameters']:,}", c["selection_score"], h["test"]["accuracy"],
                     h["test"]["macro_recall"], h["uniform"]["accuracy"], h["uniform_b"]["accuracy"],
                     h["uniform"]["macro_recall"], h["thesis_test"]["accuracy"]])
    return markdown_table(header, rows, fmt=[None] * 5 + [".4f"] * 7)


def _read(path: Path) -> dict | None:
    return json.loads(path.read_text()) if path.exists() else None


def _recalls(xs) -> str:
    return str([round(x, 2) if x is not None else None for x in xs])


def chapter_markdown(out: str | Path) -> str:
    """The chapter's report text from what ``out`` holds so far: data sets, evaluation, maps, extras.

    Figure links are relative to ``out``. Each part appears once its stage has written its files
    (``eval/<set>/manifest.json``, ``eval/evaluation.json``, ``maps.json``, ``metrics.json``).
    """
    out = Path(out)
    parts: list[str] = []
    rows = []
    for name in SET_NAMES:
        man = _read(out / "eval" / name / shards.MANIFEST)
        if man is not None:
            cls = man["counts"].get("classes", {})
            rows.append([name, man["counts"]["rows"], *(cls.get(f"c{c}") for c in range(1, 9)),
                         "yes" if man["complete"] else "no"])
    if rows:
        parts += ["### Data sets", "",
                  "Labelled start/goal pairs per set and class (c1 = no algorithm succeeds ... c8 = all three; "
                  "Table 5.1), each set from its own seeds. Training uses split 0 of `train`; its split 2 is "
                  "the thesis-protocol test.", "",
                  markdown_table(["set", "pairs", *(f"c{c}" for c in range(1, 9)), "complete"], rows), ""]
    ev = _read(out / "eval" / SUMMARY)
    if ev is not None:
        sel = ev["candidates"][ev["selected"]]["heldout"]
        probe = ev["nn_probe"]
        parts += [
            "### Classifiers chosen on validation", "",
            f"Training {ev['sizes']['train']:,} pairs; validation {ev['sizes']['val']:,}, clean enriched test "
            f"{ev['sizes']['test']:,}, uniform tests {ev['sizes']['uniform']:,} + {ev['sizes']['uniform_b']:,} "
            f"pairs. Selected on validation: **{ev['selected']}** (checkpoint `eval/{ev['checkpoint']}`).", "",
            candidate_table(ev), "",
            f"Majority-class floor: uniform {sel['uniform']['majority_floor']:.3f}, clean enriched test "
            f"{sel['test']['majority_floor']:.3f}. 1-NN probe (leakage): recall c2..c7 on the thesis-protocol "
            f"split {_recalls(probe['thesis_test']['recall'][1:7])}, on the clean test "
            f"{_recalls(probe['test']['recall'][1:7])}.", "",
            "Per-class recall of the selected network, uniform test: "
            + ", ".join(f"c{i + 1} {r:.2f}" for i, r in enumerate(sel["uniform"]["recall"]) if r is not None), "",
        ]
        parts += [f"![confusion matrix, {what}](confusion_{n}.png)"
                  for n, what in (("uniform", "uniform test"), ("test", "clean enriched test"))
                  if (out / f"confusion_{n}.png").exists()] + [""]
    maps = _read(out / MAPS)
    if maps is not None:
        # The JSON's keys come back sorted: columns in the thesis's order, rollouts beside the network.
        order = [f"{k} {what}" for k in MAP_Q0 for what in ("rollouts", "network")]
        cols = {k: maps["areas"][k] for k in order if k in maps["areas"]}
        parts += ["### Workspace maps and Table 5.2", "", "Areas normalised by the union:", "",
                  area_table_markdown({**cols, **maps["areas"]}), ""]
        if maps["agreement"]:
            parts += ["Network map cells equal to the rollouts': " + ", ".join(
                f"{k} {v:.3f}" for k, v in maps["agreement"].items()), ""]
        parts += [f"![maps {k}](maps_{k}.png)" for k in MAP_Q0 if (out / f"maps_{k}.png").exists()] + [""]
    extras = (_read(out / "metrics.json") or {}).get("extras")
    if extras:
        parts += ["### Beyond the thesis: Jaco2, margins, gains", ""]
        if "jaco2" in extras:
            j = extras["jaco2"]
            parts += [f"Jaco2: {j['pairs']:,} pairs labelled at {j['pairs_per_s']:.3g} pairs/s; its classifier's "
                      f"uniform test accuracy {j['uniform_test']['accuracy']:.4f}.", ""]
        if "margins" in extras:
            mg = extras["margins"]
            parts += ["Margin network against the 8-class one (same size and data): class accuracy "
                      f"{mg['margin_classes']['accuracy']:.4f} vs {mg['eight_class']['accuracy']:.4f}; sign accuracy "
                      + ", ".join(f"{k} {v['sign_accuracy']:.3f}" for k, v in mg["calibration"].items()) + ".", ""]
        if "gains" in extras:
            g = extras["gains"]
            one, joint = g["best_single_sweep"], g["best_joint"]
            parts += [f"Gain sweeps: largest union gain {100 * float(one['union_gain_over_best']):.1f} % "
                      f"({one['parameter']} = {one['value']}), both null-space gains jointly "
                      f"{100 * float(joint['union_gain_over_best']):.1f} %; thesis {100 * THESIS_UNION_GAIN:.1f} %.", ""]
        figs = sorted(p.name for p in out.glob("*.png") if p.name.startswith(("jaco2_", "margins_", "gains_")))
        parts += [f"![{f[:-4]}]({f})" for f in figs] + [""]
    if not parts:
        parts = ["Nothing here yet: `jaxclutter workspace label --out DIR` starts the chapter."]
    return "\n".join(parts).strip() + "\n"


def write_chapter_report(out: str | Path) -> Path:
    """``out/report.md`` and the self-contained ``out/report.html`` of :func:`chapter_markdown`."""
    return write_report(out, TITLE, chapter_markdown(out))


def reproduce(outdir: Path, quick: bool = True, progress: Progress = silent):
    """Chapter entry of ``jaxclutter reproduce``: :func:`run` with ``ExperimentConfig.quick()`` or the full sizes."""
    from jaxclutter.reproduce import ChapterResult

    cfg = ExperimentConfig.quick() if quick else ExperimentConfig()
    m = run(cfg, outdir, progress or silent)
    a = m["areas"]["q0_pos rollouts"]
    summary = [
        f"selected {m['selected']} (on validation): uniform accuracy {m['uniform_test_accuracy']:.4f} "
        f"(seed b {m['uniform_test_accuracy_b']:.4f}), clean test {m['test_accuracy']:.4f} / macro recall "
        f"{m['macro_recall']:.4f}, thesis protocol {m['thesis_protocol_accuracy']:.4f} (thesis 0.94)",
        f"areas q0=[pi/4,pi/3,pi/3]: F1 {a['no_optimization']:.3f}, F2 {a['manipulability']:.3f}, "
        f"F3 {a['joint_limits']:.3f} (thesis 0.80/0.93/0.82); union gain {100 * a['union_gain_over_best']:.1f} %",
    ]
    return ChapterResult(TITLE, chapter_markdown(outdir), summary, m)
