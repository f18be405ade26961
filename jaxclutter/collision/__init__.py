"""Gripper-in-clutter collision datasets (thesis ch. 4.1-4.3): simulated bin, camera, depth, labels.

There is no KUKA cell or real camera here: a simulated bin-picking cell (MuJoCo-settled objects from
13 shape families) and a RealSense-D455-like virtual camera stand in for them.
"""

from jaxclutter.collision.camera import Camera, backproject, depth_to_points, metres_to_raw, pixel_rays, project
from jaxclutter.collision.dataset import GenerationConfig, generate, generate_shard, load_collision_dataset, read_shard
from jaxclutter.collision.gripper import PART_NAMES, Gripper, make_gripper
from jaxclutter.collision.render import MeshRaycaster, ray_triangles_depth, render_depth_jax, transform_triangles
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
from jaxclutter.collision.scene import FAMILIES, SPLITS, TRAIN_FAMILIES, UNSEEN_FAMILIES, BinScene, make_bin_scene, make_shape

__all__ = [
    "Camera", "backproject", "depth_to_points", "metres_to_raw", "pixel_rays", "project",
    "GenerationConfig", "generate", "generate_shard", "load_collision_dataset", "read_shard",
    "PART_NAMES", "Gripper", "make_gripper",
    "MeshRaycaster", "ray_triangles_depth", "render_depth_jax", "transform_triangles",
    "CATEGORIES", "SampleConfig", "SceneContext", "compose_depth", "crop_window", "make_sample",
    "resample_points", "sample_pose",
    "FAMILIES", "SPLITS", "TRAIN_FAMILIES", "UNSEEN_FAMILIES", "BinScene", "make_bin_scene", "make_shape",
]
