"""Sharded, resumable, checksummed collision datasets (thesis Eq. 4.3-4.4; host-side).

The folder ``out/`` is a dataset of the project's one shard format (:mod:`jaxclutter.utils.shards`,
kind ``"jaxclutter.collision/1"``): ``manifest.json`` and ``shard_00000.npz`` ... Each shard holds
``scenes_per_shard`` whole scenes x ``samples_per_scene`` samples (the last shard may be shorter) as
row arrays (the sample arrays of :func:`~jaxclutter.collision.samples.make_sample`, ``scene_index``,
``category``), the extras ``n_objects`` and ``scene_families`` (per scene) and its ``meta`` (config
hash, shard index, seed, camera). Shard ``i`` is generated from ``np.random.SeedSequence([seed, i])``
alone, so the dataset is deterministic given the seed and the order or number of workers does not
matter. Besides the shard format's entries, the manifest holds the seed, split, camera
intrinsics/extrinsics, gripper, point-cloud layout, counts (samples, colliding, free,
fingertip-only, per category) and the class balance. Resume and refusal of corrupt or mismatched
shards are the shard format's. Split samples by scene with
``ShardReader(out).split("scene_index", fractions, seed)``.
"""

from __future__ import annotations

import dataclasses
import functools
import json
from pathlib import Path
import numpy as np

from jaxclutter.collision.camera import Camera
from jaxclutter.collision.gripper import PART_NAMES, make_gripper
from jaxclutter.collision.render import MeshRaycaster
from jaxclutter.collision.samples import CATEGORIES, SampleConfig, SceneContext, make_sample, sample_pose
from jaxclutter.collision.scene import SPLITS, make_bin_scene
from jaxclutter.utils import shards
from jaxclutter.utils.report import Progress, silent

FORMAT = "jaxclutter.collision/1"
"""The dataset kind in the shared shard format's manifest and shard ``meta``."""
_EXTRAS = ("n_objects", "scene_families")
"""Per-shard arrays that are not samples (one entry per scene, a JSON string)."""


@dataclasses.dataclass(frozen=True)
class GenerationConfig:
    """What decides a dataset's content (everything in here is hashed into the manifest).

    Attributes:
      samples: total samples N_s. split: "train" or "test_unseen" (shape families never in train).
      seed: root seed. samples_per_scene, scenes_per_shard: sharding.
      min_objects, max_objects: objects per bin. settle_time: MuJoCo settling time [s].
      n_points, n_points_gripper, max_tilt, crop: see SampleConfig. noise_std_1m: camera noise.
      opening: gripper opening [m].
    """

    samples: int = 60_000
    split: str = "train"
    seed: int = 0
    samples_per_scene: int = 200
    scenes_per_shard: int = 5
    min_objects: int = 1
    max_objects: int = 30
    settle_time: float = 1.5
    n_points: int = 2048
    n_points_gripper: int = 512
    max_tilt: float = 0.35
    crop: int = 156
    noise_std_1m: float = 0.0
    opening: float = 0.08

    def __post_init__(self):
        if int(self.samples) != self.samples or self.samples < 1:
            raise ValueError(f"samples must be a positive integer, got {self.samples!r}")
        if self.split not in SPLITS:
            raise ValueError(f"split must be one of {sorted(SPLITS)}, got {self.split!r}")
        for name in ("samples_per_scene", "scenes_per_shard", "n_points", "n_points_gripper", "crop"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)!r}")

    @property
    def shard_size(self) -> int:
        return self.samples_per_scene * self.scenes_per_shard

    @property
    def n_shards(self) -> int:
        return -(-self.samples // self.shard_size)

    def config_hash(self) -> str:
        return shards.config_hash(dataclasses.asdict(self))


def shard_path(out: Path, i: int) -> Path:
    return Path(out) / shards.shard_name(i)


def generate_shard(cfg: GenerationConfig, i: int) -> dict[str, np.ndarray]:
    """Generates shard i in memory (deterministic in (cfg, i)).

    Returns:
      dict of stacked arrays (see make_sample) plus scene_index (S,), category (S,), n_objects per
      scene and the scene families as a JSON string.
    """
    if not 0 <= i < cfg.n_shards:
        raise ValueError(f"shard index i must be in [0, {cfg.n_shards}), got {i}")
    cam = Camera.d455(noise_std_1m=cfg.noise_std_1m)
    gripper = make_gripper(cfg.opening)
    caster = MeshRaycaster(gripper.mesh)
    scfg = SampleConfig(cfg.n_points, cfg.n_points_gripper, cfg.max_tilt, cfg.crop)
    n_here = min(cfg.shard_size, cfg.samples - i * cfg.shard_size)
    rows, scene_idx, cats, fams, nobj = [], [], [], [], []
    scene_rngs = np.random.SeedSequence([cfg.seed, i]).spawn(cfg.scenes_per_shard)
    for j, ss in enumerate(scene_rngs):
        k = min(cfg.samples_per_scene, n_here - j * cfg.samples_per_scene)
        if k <= 0:
            break
        rng = np.random.default_rng(ss)
        scene = make_bin_scene(rng, SPLITS[cfg.split], min_objects=cfg.min_objects, max_objects=cfg.max_objects,
                           duration=cfg.settle_time)
        ctx = SceneContext(scene, cam, gripper, caster, rng)
        fams.append(list(scene.families))
        nobj.append(len(scene.objects))
        # balanced categories, shuffled: half free (far / just clear), half colliding (deep / graze)
        order = rng.permutation(np.arange(k) % len(CATEGORIES))
        for c in order:
            T_w_g, uv = sample_pose(ctx, rng, CATEGORIES[c], scfg)
            rows.append(make_sample(ctx, T_w_g, rng, scfg, uv))
            scene_idx.append(i * cfg.scenes_per_shard + j)
            cats.append(c)
    out = {key: np.stack([r[key] for r in rows]) for key in rows[0]}
    out["scene_index"] = np.asarray(scene_idx, np.int32)
    out["category"] = np.asarray(cats, np.uint8)
    out["n_objects"] = np.asarray(nobj, np.int16)
    out["scene_families"] = np.asarray(json.dumps(fams))
    out["meta"] = np.asarray(json.dumps({"format": FORMAT, "config_hash": cfg.config_hash(), "shard": i,
                                         "seed": cfg.seed, "samples": len(rows), "camera": cam.to_dict()}))
    return out


def _shard_stats(arrays: dict) -> dict:
    col = arrays["collision"].astype(bool)
    cat = arrays["category"]
    return {"samples": int(len(col)), "colliding": int(col.sum()), "free": int((~col).sum()),
            "fingertip_only": int(arrays["fingertip_only"].sum()),
            "contained": int(arrays["contained"].sum()), "hit_bin": int(arrays["hit_bin"].sum()),
            "by_category": {c: int((cat == k).sum()) for k, c in enumerate(CATEGORIES)},
            "colliding_by_category": {c: int(col[cat == k].sum()) for k, c in enumerate(CATEGORIES)}}


def shard_content(cfg: GenerationConfig, i: int) -> shards.ShardContent:
    """Shard ``i`` of :func:`generate_shard` as :class:`jaxclutter.utils.shards.ShardContent`."""
    arrays = generate_shard(cfg, i)
    meta = json.loads(str(arrays.pop("meta")))
    meta.pop("format")
    extras = {k: arrays.pop(k) for k in _EXTRAS}
    return shards.ShardContent(rows=arrays, extras=extras, meta=meta, stats=_shard_stats(arrays))


def read_shard(path: str | Path, cfg: GenerationConfig | None = None) -> dict[str, np.ndarray]:
    """Loads a shard (all arrays, ``meta`` included), refusing a corrupt file or one made with
    another config (ValueError naming the file)."""
    return shards.read_shard(path, kind=FORMAT, cfg_hash=None if cfg is None else cfg.config_hash())


def _info(cfg: GenerationConfig, cam: Camera) -> dict:
    g = make_gripper(cfg.opening)
    return {"seed": cfg.seed, "split": cfg.split, "families": list(SPLITS[cfg.split]),
            "camera": cam.to_dict(), "gripper": {"parts": list(PART_NAMES), "n_faces": g.n_faces,
                                                 "opening": g.opening},
            "depth_units": "raw uint16, z = d / depth_scale metres (Eq. 4.1), 0 = no return",
            "point_cloud": {"frame": "camera (optical)", "N": cfg.n_points, "N_gripper": cfg.n_points_gripper,
                            "columns": ["x", "y", "z", "source (0 scene, 1 gripper)"],
                            "sampling": "uniform without replacement, padded by repeating uniformly drawn points"}}


def _class_balance(counts: dict) -> dict:
    n = counts.get("samples", 0)
    return {"class_balance": {"colliding_fraction": counts.get("colliding", 0) / n if n else None}}


def generate(cfg: GenerationConfig, out: str | Path, workers: int = 1, progress: Progress = silent) -> dict:
    """Writes (or resumes) a dataset into ``out`` and returns its manifest.

    Args:
      cfg: generation config. out: output folder. workers: processes (1 = in this process).
      progress: called as ``progress("collision <split>", samples_done, samples_total)`` after each shard.

    Raises:
      ValueError: the folder holds a dataset of another config, or a corrupt/mismatched shard.
    """
    cam = Camera.d455(noise_std_1m=cfg.noise_std_1m)
    writer = shards.ShardWriter(out, FORMAT, dataclasses.asdict(cfg), n_shards=cfg.n_shards, info=_info(cfg, cam),
                                summary=_class_balance)
    stage = f"collision {cfg.split}"
    return shards.fill(writer, functools.partial(shard_content, cfg), workers=workers,
                       progress=lambda rows, _shards: progress(stage, rows, cfg.samples))


def generate_splits(data, out: str | Path, progress: Progress = silent) -> dict[str, dict]:
    """Generates (or resumes) both datasets of a :class:`~jaxclutter.collision.config.DataConfig`.

    Args:
      data: the DataConfig (sizes, seeds, sharding, workers). out: the folder of ``train/`` and
        ``test_unseen/``. progress: as in :func:`generate`.

    Returns:
      dict "train" / "test_unseen" -> {"path": folder, "manifest": manifest, "seconds": wall time [s]}.
    """
    from jaxclutter.utils.bench import timed

    res = {}
    for split in ("train", "test_unseen"):
        man, dt = timed(generate, data.generation(split), Path(out) / split, data.workers, progress)
        res[split] = {"path": Path(out) / split, "manifest": man, "seconds": dt}
    return res


def load_collision_dataset(path: str | Path, keys: tuple[str, ...] | None = None) -> dict[str, np.ndarray]:
    """Loads every shard of a complete collision dataset (verifying checksums) into concatenated arrays.

    Args:
      path: a dataset folder of :func:`generate`. keys: only these arrays (a model reads a few of
        them); None: all.

    Raises:
      FileNotFoundError: no manifest in ``path``.
      ValueError: an incomplete, corrupt or foreign dataset, or a key it does not hold.
    """
    return shards.ShardReader(path, kind=FORMAT).load(keys)
