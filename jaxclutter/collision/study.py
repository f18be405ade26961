"""The learned-collision study (thesis Tables 4.1-4.2): train, evaluate and time the checkers.

Host edge used by the ``collision_models`` chapter (quick) and ``experiments/collision_models.py``
(full size on a GPU): datasets are generated (or reused), every model is trained on the scene-grouped
train split with early stopping on validation, evaluated on train / val / test / test_unseen at
p >= 0.5 and at the conservative threshold (recall >= 0.99 on validation), and timed per query at
batch 1 and at larger batches (compile timed apart) beside python-fcl on prebuilt BVHs answering the
same queries in the same process.
"""

from __future__ import annotations

import time
from pathlib import Path
import numpy as np

from jaxclutter.collision.checkers import (
    CheckerConfig,
    evaluate_scores,
    inputs_of,
    load_arrays,
    probabilities,
    safe_threshold,
    scene_split,
    train_checker,
)
from jaxclutter.collision.config import DataConfig, StudyConfig
from jaxclutter.collision.models import model_spec
from jaxclutter.utils.report import Progress, silent

SAFE_RECALL = 0.99


def make_datasets(data: DataConfig, data_dir: Path, progress: Progress = silent) -> dict[str, Path]:
    """Generates (or resumes) the train and test_unseen datasets under data_dir; their folders."""
    from jaxclutter.collision.dataset import generate_splits

    out = {}
    for split, r in generate_splits(data, data_dir, progress).items():
        progress(f"collision_models: {split} {r['manifest']['counts']['samples']} samples in {r['seconds']:.1f} s")
        out[split] = r["path"]
    return out


class _Budget(Exception):
    pass


def _train_within(ck: CheckerConfig, arrays, split, ckpt: Path, budget_s: float | None, progress: Progress):
    """train_checker, stopped after the epoch that passes budget_s; returns (best module, stats)."""
    from jaxclutter.learn import checkpoint_info, load_model

    t0 = time.perf_counter()

    def on_epoch(e):
        progress(f"  {ck.model} epoch {e.epoch}: loss {e.loss:.4f} val_loss {e.val_loss:.4f} "
                 f"val_acc {e.val_accuracy:.4f} ({e.seconds:.1f} s)")
        if budget_s is not None and time.perf_counter() - t0 > budget_s:
            raise _Budget

    try:
        res = train_checker(ck, arrays, split, ckpt, on_epoch)
        info = {"epochs_run": res.epochs_run, "best_epoch": res.best_epoch, "stopped": "early" if res.stopped_early
                else "epochs"}
    except _Budget:
        ci = checkpoint_info(ckpt)
        info = {"epochs_run": ci.latest_epoch, "best_epoch": ci.best_epoch, "stopped": "budget"}
    info["train_seconds"] = time.perf_counter() - t0
    return load_model(ckpt, ck.builder()), info


def timing_queries(n: int, seed: int, points: int | None = None):
    """n fresh queries (one settled train-family scene, balanced categories): the samples (dataset
    arrays) and the scene context whose prebuilt FCL BVHs answer the same queries."""
    from jaxclutter.collision.camera import Camera
    from jaxclutter.collision.gripper import make_gripper
    from jaxclutter.collision.samples import CATEGORIES, SampleConfig, SceneContext, make_sample, sample_pose
    from jaxclutter.collision.scene import TRAIN_FAMILIES, make_bin_scene

    rng = np.random.default_rng(seed)
    ctx = SceneContext(make_bin_scene(rng, TRAIN_FAMILIES, n_objects=20), Camera.d455(), make_gripper())
    scfg = SampleConfig()
    poses, rows = [], []
    for k in range(n):
        T, uv = sample_pose(ctx, rng, CATEGORIES[k % 4], scfg)
        poses.append(T)
        rows.append({**make_sample(ctx, T, rng, scfg, uv), "category": np.uint8(k % 4)})
    return ctx, poses, {k: np.stack([r[k] for r in rows]) for k in rows[0]}


def time_fcl(ctx, poses) -> float:
    """Median time of one python-fcl gripper-vs-scene query on prebuilt BVHs [s] (setTransform + collide)."""
    from jaxclutter.utils.bench import median_time

    i = [0]

    def one():
        r = ctx.in_collision(poses[i[0] % len(poses)])
        i[0] += 1
        return r

    return median_time(one, repeats=5)


def time_model(module, batch: dict, batches: tuple) -> dict:
    """Per-query time of the jitted eval forward at each batch size (inputs tiled), compile apart [s]
    (:func:`jaxclutter.utils.bench.time_per_query`)."""
    from flax import nnx

    from jaxclutter.utils.bench import time_per_query

    graphdef, state = nnx.split(module)

    def fwd(state, x):
        return nnx.merge(graphdef, state)(x)

    return time_per_query(fwd, (state,), batch, batches)


def run(cfg: StudyConfig, outdir: Path, data: dict[str, Path] | None = None, progress: Progress = silent) -> dict:
    """Runs the study into outdir (datasets under outdir/data unless ``data`` names them).

    Writes ``outdir/study.json`` (:func:`jaxclutter.utils.report.write_metrics`, after every model:
    the folders in it are relative to outdir) and the checkpoints under ``outdir/checkpoints/<model>``.

    Returns:
      dict models -> {name: metrics per split, safe operating point, timing}, checkpoints and
      datasets (Paths), fcl timing, seconds per stage.
    """
    import jax

    from jaxclutter.utils.report import write_metrics

    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    stages = {}
    t0 = time.perf_counter()
    data = data or make_datasets(cfg.data, outdir / "data", progress)
    stages["datasets_s"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    ctx, poses, qbatch = timing_queries(cfg.timing_queries, cfg.seed + 100)
    fcl_s = time_fcl(ctx, poses)
    stages["timing_queries_s"] = time.perf_counter() - t0
    result = {"backend": jax.default_backend(), "fcl_us_per_query": 1e6 * fcl_s, "models": {}, "checkpoints": {},
              "datasets": {k: Path(v) for k, v in data.items()}}
    hf_keys = ("I_s", "T_c_g", "crop_uv") if cfg.heightfield else ()
    keys = tuple(dict.fromkeys([k for name in cfg.models for k in model_spec(name).inputs] + list(hf_keys)))
    t0 = time.perf_counter()
    arrays = load_arrays(data["train"], keys)  # once for all models
    unseen = load_arrays(data["test_unseen"], keys)
    stages["load_s"] = time.perf_counter() - t0
    if cfg.heightfield:
        from jaxclutter.collision.baseline import heightfield_study

        t0 = time.perf_counter()
        split = scene_split(arrays["scene_index"], cfg.checker(cfg.models[0] if cfg.models else "fast_pointnet").fractions,
                            cfg.seed)
        result["heightfield"] = heightfield_study(arrays, split, unseen, qbatch, cfg.batches,
                                                  cfg.heightfield_points)
        result["heightfield"]["fcl_us_per_query"] = 1e6 * fcl_s
        stages["heightfield_s"] = time.perf_counter() - t0
        h = result["heightfield"]
        progress(f"collision_models: height-field checker test acc {h['splits']['test']['accuracy']:.4f} unseen "
                 f"{h['splits']['test_unseen']['accuracy']:.4f} (tolerance {1e3 * h['tolerance_m']:.2f} mm)")
        write_metrics(outdir / "study.json", result, config=cfg)
    for name in cfg.models:
        t0 = time.perf_counter()
        ck = cfg.checker(name)
        split = scene_split(arrays["scene_index"], ck.fractions, ck.seed)
        ckpt = outdir / "checkpoints" / name
        module, info = _train_within(ck, arrays, split, ckpt, cfg.budget_s, progress)
        m = {"train": info, "splits": {}}
        probs = {}
        for s in ("train", "val", "test"):
            probs[s] = probabilities(module, inputs_of(arrays, name, split[s], ck.points))
            m["splits"][s] = evaluate_scores(arrays["collision"][split[s]], probs[s], arrays["category"][split[s]])
        probs["test_unseen"] = probabilities(module, inputs_of(unseen, name, None, ck.points))
        m["splits"]["test_unseen"] = evaluate_scores(unseen["collision"], probs["test_unseen"], unseen["category"])
        thr = safe_threshold(arrays["collision"][split["val"]], probs["val"], SAFE_RECALL)
        m["safe"] = {"threshold": thr, "recall_target": SAFE_RECALL,
                     **{s: evaluate_scores(arrays["collision"][split[s]], probs[s], threshold=thr) for s in ("val", "test")},
                     "test_unseen": evaluate_scores(unseen["collision"], probs["test_unseen"], threshold=thr)}
        qin = inputs_of(qbatch, name, None, ck.points)
        m["timing"] = time_model(module, qin, cfg.batches)
        m["timing"]["fcl_us_per_query"] = 1e6 * fcl_s
        p_q = probabilities(module, qin)
        m["timing_queries"] = evaluate_scores(qbatch["collision"], p_q, qbatch["category"])
        m["seconds"] = time.perf_counter() - t0
        result["models"][name] = m
        result["checkpoints"][name] = ckpt
        progress(f"collision_models: {name} test acc {m['splits']['test']['accuracy']:.4f} unseen "
                 f"{m['splits']['test_unseen']['accuracy']:.4f}, {m['timing']['us_per_query_best']:.1f} us/query "
                 f"(FCL {1e6 * fcl_s:.1f}) in {m['seconds']:.1f} s")
        write_metrics(outdir / "study.json", result, config=cfg)
    result["stages"] = stages
    write_metrics(outdir / "study.json", result, config=cfg)
    return result


def summary(result: dict) -> dict:
    """The chapter's metrics.json: ``{"models": {name: {test_accuracy, ...}}, "checkpoints": ...}``."""
    models = {}
    for name, m in result["models"].items():
        s = m["splits"]
        models[name] = {"test_accuracy": s["test"]["accuracy"], "test_unseen_accuracy": s["test_unseen"]["accuracy"],
                        "precision": s["test"]["precision"], "recall": s["test"]["recall"], "f1": s["test"]["f1"],
                        "threshold_safe": m["safe"]["threshold"], "recall_safe": m["safe"]["test"]["recall"],
                        "precision_safe": m["safe"]["test"]["precision"],
                        "us_per_query_cpu": m["timing"]["us_per_query_best"] if result["backend"] == "cpu" else None}
    out = {"models": models, "checkpoints": dict(result["checkpoints"])}
    if "heightfield" in result:
        h = result["heightfield"]
        s = h["splits"]
        out["baselines"] = {"heightfield": {
            "test_accuracy": s["test"]["accuracy"], "test_unseen_accuracy": s["test_unseen"]["accuracy"],
            "precision": s["test"]["precision"], "recall": s["test"]["recall"], "f1": s["test"]["f1"],
            "tolerance_m": h["tolerance_m"], "safe_tolerance_m": h["safe_tolerance_m"],
            "recall_safe": h["safe"]["test"]["recall"], "precision_safe": h["safe"]["test"]["precision"],
            "us_per_query": h["timing"]["us_per_query_best"] if "timing" in h else None}}
    return out
