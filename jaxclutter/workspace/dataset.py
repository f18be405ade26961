"""Dataset of labelled start/goal pairs (thesis 5.2.1): uniform sampling plus rare-class resampling.

Host-side module (file I/O, NumPy sampling); the labels come from
:func:`jaxclutter.workspace.label_pairs`. A dataset folder is a dataset of the project's one shard
format (:mod:`jaxclutter.utils.shards`, kind ``"jaxclutter.workspace/1"``):

* ``manifest.json``: the :class:`DatasetConfig` (with its :class:`LabelConfig`) as ``config``, its
  hash, the sha256 and row count of every shard, the class counts c1..c8 and the complete flag;
* ``shard_00000.npz`` ...: one file per labelling job (row arrays q0, goal, classes), each written
  atomically, so an interrupted run resumes at the first missing shard with the same result. Shards
  ``0 .. ceil(n_uniform / shard_size) - 1`` are the uniform pairs, each later one a resampling round.

The split (0 train, 1 validation, 2 test) is not stored: :func:`make_split` draws it from the seed
and the number of pairs whenever the dataset is loaded.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from jaxclutter.utils import shards
from jaxclutter.utils.report import Progress, silent
from jaxclutter.workspace.labels import N_CLASSES, LabelConfig, label_pairs

Q_LIMIT = float(np.deg2rad(120.0))
"""planar3 joint limit [rad]; q0 is sampled uniformly in [-Q_LIMIT, Q_LIMIT]^3."""
GOAL_EXTENT = 3.0
"""Goals are sampled in [-GOAL_EXTENT, GOAL_EXTENT]^2 [m] (thesis 5.2.1)."""
SPLIT_NAMES = ("train", "val", "test")
KIND = "jaxclutter.workspace/1"
"""The dataset kind in the shared shard format's manifest."""
ROW_KEYS = ("q0", "goal", "classes")


@dataclasses.dataclass(frozen=True)
class DatasetConfig:
    """How a dataset is generated.

    Attributes:
      n_uniform: pairs drawn uniformly (q0 within limits, goal in [-3, 3]^2).
      shard_size: pairs per labelling job / shard file (the resume granularity).
      min_per_class: resample until every class that occurs has at least this many samples.
      resample_per_round: new pairs per resampling round, shared among the rare classes.
      max_rounds: at most this many resampling rounds.
      sigma_q: std of the local perturbation of q0 around a rare sample [rad].
      sigma_goal: std of the local perturbation of the goal around a rare sample [m].
      split: fractions (train, validation, test).
      seed: seed of all sampling and of the split.
      label: the rollout settings.
    """

    n_uniform: int = 1_000_000
    shard_size: int = 250_000
    min_per_class: int = 20_000
    resample_per_round: int = 200_000
    max_rounds: int = 6
    sigma_q: float = 0.05
    sigma_goal: float = 0.05
    split: tuple[float, float, float] = (0.8, 0.1, 0.1)
    seed: int = 0
    label: LabelConfig = dataclasses.field(default_factory=LabelConfig)

    def __post_init__(self):
        for name in ("n_uniform", "shard_size", "resample_per_round"):
            if not (isinstance(getattr(self, name), int) and getattr(self, name) >= 1):
                raise ValueError(f"DatasetConfig.{name} must be a positive int, got {getattr(self, name)!r}")
        if len(self.split) != 3 or min(self.split) <= 0 or abs(sum(self.split) - 1) > 1e-9:
            raise ValueError(f"DatasetConfig.split must be 3 positive fractions summing to 1, got {self.split}")

    @staticmethod
    def quick() -> "DatasetConfig":
        """A few tens of thousands of pairs: about a minute of labelling on 2 CPU cores."""
        return DatasetConfig(n_uniform=40_000, shard_size=20_000, min_per_class=1_000,
                             resample_per_round=10_000, max_rounds=2)

    def to_json(self) -> dict:
        d = dataclasses.asdict(self)
        d["split"] = list(self.split)
        return d

    @staticmethod
    def from_json(d: dict) -> "DatasetConfig":
        d = dict(d)
        d["label"] = LabelConfig(**d["label"])
        d["split"] = tuple(d["split"])
        return DatasetConfig(**d)


def sample_planar3_pairs(rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray]:
    """n uniform start/goal pairs of planar3: q0 (n, 3) uniform within +-120 deg [rad], goal (n, 2) uniform in
    [-3, 3]^2 [m] (thesis 5.2.1)."""
    q0 = rng.uniform(-Q_LIMIT, Q_LIMIT, (n, 3)).astype(np.float32)
    goal = rng.uniform(-GOAL_EXTENT, GOAL_EXTENT, (n, 2)).astype(np.float32)
    return q0, goal


def sample_near(rng: np.random.Generator, q0: np.ndarray, goal: np.ndarray, n: int,
                sigma_q: float, sigma_goal: float) -> tuple[np.ndarray, np.ndarray]:
    """n pairs drawn around random seeds from (q0, goal) with Gaussian noise, clipped to the box."""
    idx = rng.integers(0, len(q0), n)
    q = np.clip(q0[idx] + rng.normal(0, sigma_q, (n, 3)), -Q_LIMIT, Q_LIMIT).astype(np.float32)
    g = np.clip(goal[idx] + rng.normal(0, sigma_goal, (n, 2)), -GOAL_EXTENT, GOAL_EXTENT).astype(np.float32)
    return q, g


def class_counts(classes: np.ndarray) -> np.ndarray:
    """(8,) number of samples per class c1..c8."""
    return np.bincount(np.asarray(classes), minlength=N_CLASSES + 1)[1:]


def _class_stats(classes: np.ndarray) -> dict[str, dict[str, int]]:
    return {"classes": {f"c{c}": int(n) for c, n in enumerate(class_counts(classes), start=1)}}


def n_uniform_shards(config: DatasetConfig) -> int:
    """Shards of the uniform pairs (round 0); every later shard is one resampling round."""
    return -(-config.n_uniform // config.shard_size)


def generate_dataset(config: DatasetConfig, outdir: str | Path,
                     progress: Progress = silent) -> dict[str, np.ndarray]:
    """Generates (or resumes) a dataset in ``outdir`` and returns it.

    Round 0 labels ``n_uniform`` uniform pairs in shards; each following round resamples around the
    classes that have fewer than ``min_per_class`` samples (thesis 5.2.1: "denser local sampling
    around the region of interest"), until none is rare or ``max_rounds`` is reached. Each shard is
    seeded by ``(seed, shard index)``, so a resumed run gives the same dataset as an uninterrupted one.

    Args:
      config: what to generate.
      outdir: dataset folder (created).
      progress: called as ``progress(stage, done, total)`` with stage "uniform" or "resample r".

    Returns:
      dict with q0 (N, 3) float32 [rad], goal (N, 2) float32 [m], classes (N,) int32 in 1..8,
      split (N,) int8 (0 train, 1 val, 2 test), counts (8,) and rounds ().
    """
    writer = shards.ShardWriter(outdir, KIND, config.to_json())
    say = progress or silent
    parts: list[dict[str, np.ndarray]] = []
    index = 0

    def job(make_pairs, stage):
        nonlocal index
        if writer.has(index):
            part = writer.read(index, ROW_KEYS)
        else:
            q0, goal = make_pairs(np.random.default_rng([config.seed, index]))
            part = {"q0": q0, "goal": goal, "classes": label_pairs(q0, goal, config.label).astype(np.int32)}
            writer.write(index, shards.ShardContent(rows=part, stats=_class_stats(part["classes"])))
        parts.append(part)
        index += 1
        return part

    n_shards = n_uniform_shards(config)
    for s in range(n_shards):
        n = min(config.shard_size, config.n_uniform - s * config.shard_size)
        job(lambda rng, n=n: sample_planar3_pairs(rng, n), "uniform")
        say("uniform", min((s + 1) * config.shard_size, config.n_uniform), config.n_uniform)

    rounds = 0
    for r in range(config.max_rounds):
        classes = np.concatenate([p["classes"] for p in parts])
        counts = class_counts(classes)
        rare = [c for c in range(1, N_CLASSES + 1) if 0 < counts[c - 1] < config.min_per_class]
        if not rare:
            break
        q0_all = np.concatenate([p["q0"] for p in parts])
        goal_all = np.concatenate([p["goal"] for p in parts])
        per = config.resample_per_round // len(rare)

        def make(rng, rare=rare, per=per):
            qs, gs = [], []
            for c in rare:
                sel = classes == c
                q, g = sample_near(rng, q0_all[sel], goal_all[sel], per, config.sigma_q, config.sigma_goal)
                qs.append(q)
                gs.append(g)
            return np.concatenate(qs), np.concatenate(gs)

        job(make, f"resample {r + 1}")
        rounds = r + 1
        say(f"resample {r + 1}", r + 1, config.max_rounds)

    if len(writer.done) > index:
        raise ValueError(f"{outdir} holds {len(writer.done)} shards, but this config makes {index}: "
                         "use a fresh --out folder")
    writer.finish()
    return _assemble({k: np.concatenate([p[k] for p in parts]) for k in ROW_KEYS}, config, rounds)


def _assemble(data: dict[str, np.ndarray], config: DatasetConfig, rounds: int) -> dict[str, np.ndarray]:
    data["split"] = make_split(len(data["classes"]), config.split, config.seed)
    data["counts"] = class_counts(data["classes"])
    data["rounds"] = np.int32(rounds)
    return data


def make_split(n: int, fractions: tuple[float, float, float], seed: int) -> np.ndarray:
    """(n,) int8 split labels (0 train, 1 val, 2 test) from a seeded permutation."""
    perm = np.random.default_rng([seed, 2**31 - 1]).permutation(n)
    split = np.zeros(n, np.int8)
    n_tr = int(round(fractions[0] * n))
    n_va = int(round(fractions[1] * n))
    split[perm[n_tr:n_tr + n_va]] = 1
    split[perm[n_tr + n_va:]] = 2
    return split


def load_workspace_dataset(outdir: str | Path) -> dict[str, np.ndarray]:
    """Reads a complete dataset folder (checksums verified); the same dict as :func:`generate_dataset`."""
    if not (Path(outdir) / shards.MANIFEST).exists():
        raise FileNotFoundError(f"no dataset at {outdir} ({shards.MANIFEST} missing); `jaxclutter workspace "
                                "label --out OUT` writes the chapter's data sets to OUT/eval/<name>")
    reader = shards.ShardReader(outdir, kind=KIND)
    config = DatasetConfig.from_json(reader.config)
    rounds = len(reader.entries) - n_uniform_shards(config)
    return _assemble(reader.load(ROW_KEYS), config, rounds)


def features(q0: np.ndarray, goal: np.ndarray) -> np.ndarray:
    """Network input u = [q0; goal], Eq. (5.2): (N, 5) float32."""
    return np.concatenate([np.asarray(q0, np.float32), np.asarray(goal, np.float32)], axis=1)
