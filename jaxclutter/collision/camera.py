"""Pinhole depth camera (thesis ch. 4.1, Eq. 4.1): intrinsics, extrinsics, back-projection, noise.

Conventions: camera frame is the optical frame (x right, y down, z forward along the optical axis);
pixel (u, v) is column u, row v, with the ray through the pixel centre at integer (u, v). Raw depth
values ``d`` are integers in camera units, ``z = d / d_s`` metres (Eq. 4.1); ``d = 0`` means "no
return", as on a RealSense. The default parameters are RealSense-D455-like at 640 x 480 (values typed
into ``data/collision/d455_640x480.json``); there is no real camera here, this is a simulated stand-in.

Functions here are pure and accept NumPy or JAX arrays (the result follows the input's library), so
the host-side generator and the JAX renderer share them.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from jaxclutter.utils.data import read_json


def array_module(*arrays):
    """NumPy unless any argument is a JAX array (then jax.numpy)."""
    for a in arrays:
        if type(a).__module__.startswith("jax"):
            import jax.numpy as jnp

            return jnp
    return np


@dataclasses.dataclass(frozen=True)
class Camera:
    """Pinhole camera with a depth scale and an optional depth-noise model.

    Attributes:
      width, height: image size [px].
      fx, fy: focal lengths [px]. cx, cy: optical centre [px]. (No skew.)
      depth_scale: d_s of Eq. 4.1 [raw units per metre] (1000: 1 mm per unit).
      z_min, z_max: valid depth range [m]; returns outside become 0 ("no return").
      noise_std_1m: std of Gaussian depth noise at 1 m [m]; grows as z**2 (stereo error model);
        0 disables noise.
      T_w_c: (4, 4) pose of the camera (optical frame) in the world frame (extrinsics).
    """

    width: int = 640
    height: int = 480
    fx: float = 390.0
    fy: float = 390.0
    cx: float = 320.0
    cy: float = 240.0
    depth_scale: float = 1000.0
    z_min: float = 0.2
    z_max: float = 6.0
    noise_std_1m: float = 0.0
    T_w_c: tuple = ((1.0, 0.0, 0.0, 0.0), (0.0, -1.0, 0.0, 0.0), (0.0, 0.0, -1.0, 1.0), (0.0, 0.0, 0.0, 1.0))

    def __post_init__(self):
        validate_camera(self)

    @staticmethod
    def d455(**overrides) -> "Camera":
        """RealSense-D455-like camera from ``data/collision/d455_640x480.json`` (fields overridable)."""
        cfg = read_json("collision", "d455_640x480.json")
        cfg = {k: v for k, v in cfg.items() if not k.startswith("_")}
        cfg["T_w_c"] = tuple(tuple(float(x) for x in row) for row in cfg["T_w_c"])
        cfg.update(overrides)
        return Camera(**cfg)

    @property
    def K(self) -> np.ndarray:
        """(3, 3) intrinsic matrix."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    @property
    def T_w_c_array(self) -> np.ndarray:
        return np.asarray(self.T_w_c, dtype=np.float64)

    def to_dict(self) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        d["K"] = self.K.tolist()
        return d


def validate_camera(cam: Camera) -> None:
    """Raises ValueError naming the offending intrinsic/extrinsic parameter."""
    for name in ("fx", "fy", "depth_scale"):
        v = getattr(cam, name)
        if not (np.isfinite(v) and v > 0):
            raise ValueError(f"camera {name} must be a positive finite number, got {v!r}")
    for name in ("width", "height"):
        v = getattr(cam, name)
        if int(v) != v or v <= 0:
            raise ValueError(f"camera {name} must be a positive integer, got {v!r}")
    if not (0 <= cam.cx <= cam.width and 0 <= cam.cy <= cam.height):
        raise ValueError(f"camera optical centre (cx, cy)=({cam.cx}, {cam.cy}) must lie inside the "
                         f"{cam.width}x{cam.height} image")
    if not (0 < cam.z_min < cam.z_max):
        raise ValueError(f"camera depth range needs 0 < z_min < z_max, got ({cam.z_min}, {cam.z_max})")
    if not (np.isfinite(cam.noise_std_1m) and cam.noise_std_1m >= 0):
        raise ValueError(f"camera noise_std_1m must be >= 0, got {cam.noise_std_1m!r}")
    T = np.asarray(cam.T_w_c, dtype=np.float64)
    if T.shape != (4, 4) or not np.all(np.isfinite(T)):
        raise ValueError(f"camera T_w_c must be a finite (4, 4) pose, got shape {T.shape}")
    R = T[:3, :3]
    if np.abs(R @ R.T - np.eye(3)).max() > 1e-6 or np.linalg.det(R) < 0:
        raise ValueError("camera T_w_c rotation block must be a proper rotation")


def pixel_rays(cam: Camera, u0: int = 0, v0: int = 0, width: int | None = None,
               height: int | None = None) -> np.ndarray:
    """Unnormalised ray directions through pixel centres, scaled so that z = 1.

    Args:
      cam: camera. u0, v0: top-left pixel of the window. width, height: window size (default: image).

    Returns:
      dirs: (height*width, 3) directions [(u - cx)/fx, (v - cy)/fy, 1] in the camera frame, row-major
        (v slowest); a hit at parameter t along a direction has depth z = t.
    """
    w = cam.width if width is None else width
    h = cam.height if height is None else height
    u, v = np.meshgrid(np.arange(u0, u0 + w, dtype=np.float64), np.arange(v0, v0 + h, dtype=np.float64))
    return np.stack([(u.ravel() - cam.cx) / cam.fx, (v.ravel() - cam.cy) / cam.fy,
                     np.ones(u.size)], axis=1)


def backproject(cam: Camera, d, u, v):
    """Eq. (4.1): raw depth d at pixel (u, v) -> point in the camera frame.

    Args:
      cam: camera. d: (...) raw depth [units]. u, v: (...) pixel coordinates [px].

    Returns:
      (..., 3) points [x, y, z] in the camera frame [m].
    """
    xp = array_module(d, u, v)
    z = xp.asarray(d) / cam.depth_scale
    x = (xp.asarray(u) - cam.cx) * z / cam.fx
    y = (xp.asarray(v) - cam.cy) * z / cam.fy
    return xp.stack([x, y, z], axis=-1)


def depth_to_points(cam: Camera, depth_raw, u0: int = 0, v0: int = 0):
    """Back-projects every valid pixel (d > 0) of a (window of a) raw depth image by Eq. (4.1).

    Args:
      cam: camera. depth_raw: (H, W) raw depth [units], 0 = no return. u0, v0: window offset [px].

    Returns:
      (M, 3) camera-frame points [m] of the M valid pixels, row-major order (host-side: M varies).
    """
    depth_raw = np.asarray(depth_raw)
    if depth_raw.ndim != 2:
        raise ValueError(f"depth_raw must be (H, W), got shape {depth_raw.shape}")
    v, u = np.nonzero(depth_raw > 0)
    return backproject(cam, depth_raw[v, u].astype(np.float64), u + u0, v + v0)


def project(cam: Camera, p_c):
    """Pinhole projection of camera-frame points: (..., 3) -> (..., 2) pixel coordinates (u, v)."""
    xp = array_module(p_c)
    p_c = xp.asarray(p_c)
    return xp.stack([cam.fx * p_c[..., 0] / p_c[..., 2] + cam.cx,
                     cam.fy * p_c[..., 1] / p_c[..., 2] + cam.cy], axis=-1)


def metres_to_raw(cam: Camera, z, rng: np.random.Generator | None = None) -> np.ndarray:
    """Metric depth (0 = no hit) -> raw uint16 depth, with the optional noise model and range limits.

    Args:
      cam: camera. z: (...) depth [m], 0 where there is no hit.
      rng: noise generator; noise is applied only when given and ``cam.noise_std_1m > 0``.

    Returns:
      (...) uint16 raw depth, d = round(z * d_s); 0 outside [z_min, z_max] or where z == 0.
    """
    z = np.asarray(z, dtype=np.float64)
    if rng is not None and cam.noise_std_1m > 0:
        z = np.where(z > 0, z + rng.standard_normal(z.shape) * cam.noise_std_1m * z**2, 0.0)
    valid = (z >= cam.z_min) & (z <= cam.z_max)
    d = np.where(valid, np.rint(z * cam.depth_scale), 0.0)
    return np.clip(d, 0, np.iinfo(np.uint16).max).astype(np.uint16)
