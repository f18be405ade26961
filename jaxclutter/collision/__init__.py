"""Gripper-in-clutter collision detection (thesis ch. 4): simulated datasets and learned checkers.

There is no KUKA cell or real camera here: a simulated bin-picking cell (MuJoCo-settled objects from
13 shape families) and a RealSense-D455-like virtual camera stand in for them.

* the datasets (ch. 4.1-4.3): :class:`BinScene` / :func:`make_bin_scene`, :class:`Camera`, the gripper,
  samples (:func:`sample_pose`, :func:`make_sample`), sharded generation (:func:`generate`,
  :func:`load_collision_dataset`);
* the learned checkers (ch. 4.4-4.5, Tables 4.1-4.2): the model zoo (:mod:`.models`, :data:`MODELS`,
  :data:`THESIS_MODELS`), training and evaluation (:mod:`.checkers`), :func:`load_checker` for planners,
  the scene-depth residuals (:mod:`.residuals`), the geometric baselines (:mod:`.baseline`: the
  height-field check and Alg. 4.1's mesh check, which needs the optional Open3D), the study (:mod:`.study`);
* the chapter: :class:`DataConfig` / :class:`StudyConfig` (each with ``quick()``) and
  :mod:`.experiment` (``run``, ``reproduce``).

The modules that need Flax (:mod:`.models`, :mod:`.checkers`, :mod:`.study`) and their names are
imported on first access (PEP 562), so that ``import jaxclutter.collision`` stays light.
"""

import importlib

from jaxclutter.collision import baseline, config, experiment, residuals
from jaxclutter.collision.baseline import (
    evaluate_mesh_baseline,
    heightfield_scorer,
    heightfield_study,
    mesh_check,
    open3d_available,
    reconstruct_mesh,
)
from jaxclutter.collision.camera import Camera, backproject, depth_to_points, metres_to_raw, pixel_rays, project
from jaxclutter.collision.config import DataConfig, StudyConfig
from jaxclutter.collision.dataset import (
    GenerationConfig,
    generate,
    generate_shard,
    generate_splits,
    load_collision_dataset,
    read_shard,
)
from jaxclutter.collision.gripper import PART_NAMES, Gripper, make_gripper
from jaxclutter.collision.render import MeshRaycaster, ray_triangles_depth, render_depth_jax, transform_triangles
from jaxclutter.collision.residuals import camera_intrinsics, depth_residuals, gripper_surface_points, heightfield_scores
from jaxclutter.collision.samples import (
    CATEGORIES,
    SampleConfig,
    SceneContext,
    compose_depth,
    crop_window,
    make_sample,
    resample_points,
    sample_pose,
)
from jaxclutter.collision.scene import (
    FAMILIES,
    SPLITS,
    TRAIN_FAMILIES,
    UNSEEN_FAMILIES,
    BinScene,
    make_bin,
    make_bin_scene,
    make_shape,
)

#: name -> module of the names imported on first access (they need Flax)
_LAZY = {
    "models": None, "checkers": None, "study": None,
    **{n: "models" for n in ("MODELS", "THESIS_MODELS", "ModelSpec", "make_model", "model_spec")},
    **{n: "checkers" for n in ("Checker", "CheckerConfig", "load_checker", "checkpoint_of", "checker_config_of",
                               "train_checker", "evaluate_checker", "evaluate_scores", "safe_threshold",
                               "scene_split", "load_arrays", "inputs_of", "probabilities")},
}

__all__ = [
    # datasets
    "Camera", "backproject", "depth_to_points", "metres_to_raw", "pixel_rays", "project",
    "GenerationConfig", "generate", "generate_shard", "generate_splits", "load_collision_dataset", "read_shard",
    "PART_NAMES", "Gripper", "make_gripper",
    "MeshRaycaster", "ray_triangles_depth", "render_depth_jax", "transform_triangles",
    "CATEGORIES", "SampleConfig", "SceneContext", "compose_depth", "crop_window", "make_sample",
    "resample_points", "sample_pose",
    "FAMILIES", "SPLITS", "TRAIN_FAMILIES", "UNSEEN_FAMILIES", "BinScene", "make_bin", "make_bin_scene", "make_shape",
    # checkers, residuals, baselines
    *_LAZY,
    "residuals", "camera_intrinsics", "depth_residuals", "gripper_surface_points", "heightfield_scores",
    "baseline", "heightfield_scorer", "heightfield_study", "mesh_check", "reconstruct_mesh", "evaluate_mesh_baseline",
    "open3d_available",
    # the chapter
    "config", "DataConfig", "StudyConfig", "experiment",
]


def __getattr__(name):
    """Imports the Flax-dependent modules of ``_LAZY`` (and their names) on first access (PEP 562)."""
    if name not in _LAZY:
        raise AttributeError(f"module 'jaxclutter.collision' has no attribute {name!r}")
    module = importlib.import_module(f"jaxclutter.collision.{_LAZY[name] or name}")
    return module if _LAZY[name] is None else getattr(module, name)


def __dir__():
    return sorted(set(globals()) | set(__all__))
