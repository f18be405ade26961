"""Sharded, resumable, checksummed collision datasets (thesis Eq. 4.3-4.4; host-side).

Layout of ``out/``: ``manifest.json`` and ``shard_00000.npz`` ... Each shard holds
``scenes_per_shard`` whole scenes x ``samples_per_scene`` samples (the last shard may be shorter) and
its own metadata (config hash, shard index, seed). Shard ``i`` is generated from
``np.random.SeedSequence([seed, i])`` alone, so the dataset is deterministic given the seed and the
order or number of workers does not matter. The manifest (written atomically after every shard) holds
the config, seed, camera intrinsics/extrinsics, gripper, counts, class balance and the sha256 of every
shard. On a rerun into the same folder finished shards are verified (checksum and metadata) and kept;
a shard whose checksum or metadata does not match refuses with a ValueError naming the file.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from pathlib import Path
from typing import Callable

import numpy as np

from jaxclutter.collision.camera import Camera
from jaxclutter.collision.gripper import PART_NAMES, make_gripper
from jaxclutter.collision.render import MeshRaycaster
from jaxclutter.collision.samples import CATEGORIES, SampleConfig, SceneContext, make_sample, sample_pose
from jaxclutter.collision.scene import SPLITS, make_scene
from jaxclutter.utils.io import atomic_write_bytes, atomic_write_json, npz_bytes

FORMAT = "jaxclutter.collision/1"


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

    @staticmethod
    def quick(**kw) -> "GenerationConfig":
        base = dict(samples=2_000, samples_per_scene=50, scenes_per_shard=4)
        base.update(kw)
        return GenerationConfig(**base)

    @property
    def shard_size(self) -> int:
        return self.samples_per_scene * self.scenes_per_shard

    @property
    def n_shards(self) -> int:
        return -(-self.samples // self.shard_size)

    def config_hash(self) -> str:
        return hashlib.sha256(json.dumps(dataclasses.asdict(self), sort_keys=True).encode()).hexdigest()[:16]


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def shard_path(out: Path, i: int) -> Path:
    return Path(out) / f"shard_{i:05d}.npz"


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
        scene = make_scene(rng, SPLITS[cfg.split], min_objects=cfg.min_objects, max_objects=cfg.max_objects,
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
    return {"samples": int(len(col)), "colliding": int(col.sum()),
            "fingertip_only": int(arrays["fingertip_only"].sum()),
            "contained": int(arrays["contained"].sum()), "hit_bin": int(arrays["hit_bin"].sum()),
            "by_category": {c: int((cat == k).sum()) for k, c in enumerate(CATEGORIES)},
            "colliding_by_category": {c: int(col[cat == k].sum()) for k, c in enumerate(CATEGORIES)}}


def _write_shard(args) -> dict:
    cfg, i, out = args
    arrays = generate_shard(cfg, i)
    path = shard_path(out, i)
    data = npz_bytes(arrays, level=1)  # fast deflate: ~3x faster than savez_compressed
    atomic_write_bytes(path, data)
    return {"index": i, "file": path.name, "sha256": hashlib.sha256(data).hexdigest(), **_shard_stats(arrays)}


def read_shard(path: str | Path, cfg: GenerationConfig | None = None,
               keys: tuple[str, ...] | None = None) -> dict[str, np.ndarray]:
    """Loads a shard (only ``keys`` and its metadata if given), refusing a corrupt file or one made
    with another config (ValueError)."""
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as z:
            missing = sorted(set(keys or ()) - set(z.files))
            arrays = {k: z[k] for k in z.files if keys is None or k in keys or k == "meta"}
        meta = json.loads(str(arrays["meta"]))
    except Exception as err:  # zip/npz/json errors all mean the same thing to the user
        raise ValueError(f"shard {path} is corrupt or not a jaxclutter shard ({type(err).__name__}: {err})") from None
    if missing:
        raise ValueError(f"shard {path} lacks the arrays {missing} (made by an older generator?)")
    if meta.get("format") != FORMAT:
        raise ValueError(f"shard {path} has format {meta.get('format')!r}, expected {FORMAT!r}")
    if cfg is not None and meta.get("config_hash") != cfg.config_hash():
        raise ValueError(f"shard {path} was made with config {meta.get('config_hash')}, "
                         f"not this config {cfg.config_hash()}: use a new --out folder")
    return arrays


def _manifest(cfg: GenerationConfig, cam: Camera, shards: dict, complete: bool) -> dict:
    entries = [shards[i] for i in sorted(shards)]
    n = sum(e["samples"] for e in entries)
    col = sum(e["colliding"] for e in entries)
    g = make_gripper(cfg.opening)
    return {"format": FORMAT, "config": dataclasses.asdict(cfg), "config_hash": cfg.config_hash(),
            "seed": cfg.seed, "split": cfg.split, "families": list(SPLITS[cfg.split]),
            "camera": cam.to_dict(), "gripper": {"parts": list(PART_NAMES), "n_faces": g.n_faces,
                                                 "opening": g.opening},
            "depth_units": "raw uint16, z = d / depth_scale metres (Eq. 4.1), 0 = no return",
            "point_cloud": {"frame": "camera (optical)", "N": cfg.n_points, "N_gripper": cfg.n_points_gripper,
                            "columns": ["x", "y", "z", "source (0 scene, 1 gripper)"],
                            "sampling": "uniform without replacement, padded by repeating uniformly drawn points"},
            "complete": complete, "n_shards": cfg.n_shards, "shards_done": len(entries),
            "counts": {"samples": n, "colliding": col, "free": n - col,
                       "fingertip_only": sum(e["fingertip_only"] for e in entries),
                       "contained": sum(e.get("contained", 0) for e in entries),
                       "hit_bin": sum(e.get("hit_bin", 0) for e in entries)},
            "class_balance": {"colliding_fraction": col / n if n else None},
            "shards": entries}


def generate(cfg: GenerationConfig, out: str | Path, workers: int = 1,
             progress: Callable[[int, int], None] | None = None) -> dict:
    """Writes (or resumes) a dataset into ``out`` and returns its manifest.

    Args:
      cfg: generation config. out: output folder. workers: processes (1 = in this process).
      progress: called as progress(samples_done, samples_total) after each shard.

    Raises:
      ValueError: the folder holds a dataset of another config, or a corrupt/mismatched shard.
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    cam = Camera.d455(noise_std_1m=cfg.noise_std_1m)
    mpath = out / "manifest.json"
    done: dict[int, dict] = {}
    if mpath.exists():
        try:
            old = json.loads(mpath.read_text())
        except json.JSONDecodeError as err:
            raise ValueError(f"manifest {mpath} is corrupt: {err}") from None
        if old.get("config_hash") != cfg.config_hash():
            raise ValueError(f"{out} holds a dataset with another config ({old.get('config_hash')} != "
                             f"{cfg.config_hash()}): use a new --out folder")
        for e in old.get("shards", []):
            p = out / e["file"]
            if not p.exists():
                continue  # lost shard: regenerate it
            if _sha256(p) != e["sha256"]:
                raise ValueError(f"shard {p} does not match its sha256 in {mpath}: corrupt; delete it to regenerate")
            done[int(e["index"])] = e
    for i in range(cfg.n_shards):  # shards written but not yet in the manifest (interrupted run)
        p = shard_path(out, i)
        if i not in done and p.exists():
            arrays = read_shard(p, cfg)
            if json.loads(str(arrays["meta"]))["shard"] != i:
                raise ValueError(f"shard {p} holds another shard index")
            done[i] = {"index": i, "file": p.name, "sha256": _sha256(p), **_shard_stats(arrays)}
    todo = [i for i in range(cfg.n_shards) if i not in done]
    total = cfg.samples
    count = sum(e["samples"] for e in done.values())
    if progress:
        progress(count, total)
    atomic_write_json(mpath, _manifest(cfg, cam, done, not todo))
    jobs = [(cfg, i, out) for i in todo]
    if workers > 1 and len(jobs) > 1:
        import multiprocessing as mp

        ctx = mp.get_context("spawn")
        with ctx.Pool(min(workers, len(jobs))) as pool:
            for e in pool.imap_unordered(_write_shard, jobs):
                done[e["index"]] = e
                count += e["samples"]
                atomic_write_json(mpath, _manifest(cfg, cam, done, len(done) == cfg.n_shards))
                if progress:
                    progress(count, total)
    else:
        for job in jobs:
            e = _write_shard(job)
            done[e["index"]] = e
            count += e["samples"]
            atomic_write_json(mpath, _manifest(cfg, cam, done, len(done) == cfg.n_shards))
            if progress:
                progress(count, total)
    manifest = _manifest(cfg, cam, done, True)
    atomic_write_json(mpath, manifest)
    return manifest


def load_dataset(out: str | Path, keys: tuple[str, ...] | None = None) -> dict[str, np.ndarray]:
    """Loads every shard of a complete dataset (verifying checksums) into concatenated arrays
    (only ``keys`` if given: a model needs a few of the arrays)."""
    out = Path(out)
    mpath = out / "manifest.json"
    if not mpath.exists():
        raise FileNotFoundError(f"no manifest.json in {out}")
    man = json.loads(mpath.read_text())
    cfg = GenerationConfig(**man["config"])
    parts = []
    for e in man["shards"]:
        p = out / e["file"]
        if _sha256(p) != e["sha256"]:
            raise ValueError(f"shard {p} does not match its sha256 in {mpath}")
        parts.append(read_shard(p, cfg, keys))
    keys = [k for k in parts[0] if parts[0][k].ndim >= 1 and k != "n_objects"]
    return {k: np.concatenate([p[k] for p in parts]) for k in keys}
