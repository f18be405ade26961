"""The collision chapter's knobs: one frozen config per part, each with ``quick()``.

* :class:`DataConfig` (part ``collision_data``, thesis ch. 4.1-4.3): the train and test_unseen
  datasets; ``jaxclutter collision generate`` builds its split's :class:`GenerationConfig` from it.
* :class:`StudyConfig` (part ``collision_models``, Tables 4.1-4.2): which checkers are trained on
  which datasets (a :class:`DataConfig`), how they are timed, the height-field baseline;
  ``jaxclutter collision train`` takes its :class:`~jaxclutter.collision.checkers.CheckerConfig` from it.

``reproduce`` (quick or full) and the CLI's ``--quick`` read the same ``quick()``.
"""

from __future__ import annotations

import dataclasses
import os

from jaxclutter.collision.dataset import GenerationConfig


def _cpu_count() -> int:
    return os.cpu_count() or 1


@dataclasses.dataclass(frozen=True)
class DataConfig:
    """The two datasets of a run: the train families and the unseen-object families.

    The full size is the thesis's (60,000 + 10,000 samples); with the seeds and the sharding it
    decides the content, so two runs of one config hold identical datasets.

    Attributes:
      train_samples, unseen_samples: samples of the train and test_unseen splits.
      seed, unseen_seed: root seeds of the train and test_unseen datasets.
      samples_per_scene, scenes_per_shard: sharding (:class:`GenerationConfig`).
      workers: generator processes (the content does not depend on it; default: all cores).
      noise_std_1m: the camera's depth-noise std at 1 m [m] (growing as z**2, :class:`~.camera.Camera`);
        0: clean depth.
    """

    train_samples: int = 60_000
    unseen_samples: int = 10_000
    seed: int = 0
    unseen_seed: int = 1
    samples_per_scene: int = 200
    scenes_per_shard: int = 5
    workers: int = dataclasses.field(default_factory=_cpu_count)
    noise_std_1m: float = 0.0

    def __post_init__(self):
        for name in ("train_samples", "unseen_samples", "samples_per_scene", "scenes_per_shard", "workers"):
            v = getattr(self, name)
            if int(v) != v or v < 1:
                raise ValueError(f"{name} must be a positive integer, got {v!r}")
        if not (float(self.noise_std_1m) >= 0.0 and float(self.noise_std_1m) < float("inf")):
            raise ValueError(f"noise_std_1m must be a finite number >= 0, got {self.noise_std_1m!r}")

    @classmethod
    def quick(cls, **kw) -> "DataConfig":
        """Minutes on 2 CPU cores: 1,500 + 500 samples in scenes of 50."""
        base = dict(train_samples=1_500, unseen_samples=500, samples_per_scene=50, scenes_per_shard=4)
        base.update(kw)
        return cls(**base)

    def generation(self, split: str, *, samples: int | None = None, seed: int | None = None) -> GenerationConfig:
        """The :class:`GenerationConfig` of split "train" or "test_unseen" (``samples``, ``seed``:
        overrides of that split's size and seed)."""
        if split not in ("train", "test_unseen"):
            raise ValueError(f"split must be 'train' or 'test_unseen', got {split!r}")
        train = split == "train"
        n = int(samples if samples is not None else self.train_samples if train else self.unseen_samples)
        s = int(seed if seed is not None else self.seed if train else self.unseen_seed)
        return GenerationConfig(samples=n, split=split, seed=s, samples_per_scene=min(self.samples_per_scene, n),
                                scenes_per_shard=self.scenes_per_shard, noise_std_1m=float(self.noise_std_1m))


@dataclasses.dataclass(frozen=True)
class StudyConfig:
    """The learned-checker study: train, evaluate and time checkers (thesis Tables 4.1-4.2).

    Attributes:
      models: names in MODELS. data: the train and test_unseen datasets.
      seed: training seed (parameters, dropout, shuffling) and the scene-grouped split.
      checker_sizes: "full" (:class:`CheckerConfig` defaults) or "quick" (``CheckerConfig.quick``:
        width 0.25, 6 epochs, 256-point clouds, a 70/10/20 scene split).
      epochs: override (None: the sizes' epochs). budget_s: optional wall-time guard per model's
        training [s] (stops after the epoch that passes it; the cosine schedule is then undecayed).
      batches: batch sizes timed per query. timing_queries: fresh queries timed against FCL.
      width, points: override the checkers' width and point count (None: the sizes').
      heightfield: also evaluate and time the geometric height-field checker
        (``baseline.heightfield_study``) on heightfield_points gripper surface points.
    """

    models: tuple = ("residual_pointnet", "fast_pointnet")
    data: DataConfig = dataclasses.field(default_factory=DataConfig)
    seed: int = 0
    checker_sizes: str = "full"
    epochs: int | None = None
    budget_s: float | None = None
    batches: tuple = (1, 256, 4096)
    timing_queries: int = 64
    width: float | None = None
    points: int | None = None
    heightfield: bool = True
    heightfield_points: int = 8192

    def __post_init__(self):
        if self.checker_sizes not in ("full", "quick"):
            raise ValueError(f"checker_sizes must be 'full' or 'quick', got {self.checker_sizes!r}")
        if not isinstance(self.data, DataConfig):
            raise ValueError(f"data must be a DataConfig, got {type(self.data).__name__}")
        from jaxclutter.collision.models import model_spec

        for name in self.models:
            model_spec(name)

    @classmethod
    def quick(cls, **kw) -> "StudyConfig":
        """Minutes on 2 CPU cores: ``residual_pointnet`` (ours) and Fast-PointNet at quick sizes on
        3,000 + 1,000 samples in scenes of 25."""
        base = dict(data=DataConfig.quick(train_samples=3_000, unseen_samples=1_000, samples_per_scene=25),
                    checker_sizes="quick", batches=(1, 256), timing_queries=32)
        base.update(kw)
        return cls(**base)

    def checker(self, name: str):
        """The :class:`~jaxclutter.collision.checkers.CheckerConfig` of model ``name`` in this study."""
        from jaxclutter.collision.checkers import CheckerConfig

        cfg = CheckerConfig.quick(name, seed=self.seed) if self.checker_sizes == "quick" else \
            CheckerConfig(model=name, seed=self.seed)
        over = {k: v for k, v in (("epochs", self.epochs), ("width", self.width), ("points", self.points))
                if v is not None}
        return dataclasses.replace(cfg, **over)
