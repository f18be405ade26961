"""Learned collision checkers in Flax NNX (thesis ch. 4.4.2-4.4.4, Fig. 4.8-4.12, Alg. 4.2).

Every model maps a batch dict of dataset arrays (leading batch axis B) to (B,) collision logits
(sigmoid > 0.5 = colliding) and reads only the keys in its ``inputs``:

* ``fcnn1d`` (Fig. 4.8): I_c* (156 x 156, 1 channel). Four blocks of three 3x3 convolutions (batch
  norm, ReLU) + 2x2 max pooling + dropout, then a 1x1 convolution to one logit per cell; the
  sample's logit is the max over cells (a collision anywhere in the crop is a collision).
* ``fcnn2d`` (Fig. 4.9): the same network on I_s*, I_g* as two channels.
* ``resnet18`` (Fig. 4.10): ResNet18 (basic blocks 2-2-2-2, 64-128-256-512 channels at width 1),
  not pretrained, on I_s*, I_g* as two channels, global average pool, one logit.
* ``pointnet`` (Fig. 4.11): PointNet on PC_c (N x 4: x, y, z, source): input T-Net (3 x 3 on xyz),
  shared MLP to 64 features, feature T-Net (64 x 64), shared MLP to 1024 features, max pool over
  points, fully connected 512-256 with dropout, one logit.
* ``fast_pointnet`` (thesis 4.4.3): the same without both T-Nets (the camera is fixed).
* ``mixnet`` (Fig. 4.12, Alg. 4.2 ``MixNet(I_s, PC_g)``): convolutional features of the scene depth
  I_s* concatenated with Fast-PointNet features of the gripper cloud PC_g (N_g x 3), MLP, one logit.
* ``residual_pointnet`` (ours, beyond the thesis): a Fast-PointNet over fixed sample points of the
  whole gripper surface (not only the part the camera sees), each with its scene-depth residuals in a
  3 x 3 pixel neighbourhood (:mod:`jaxclutter.collision.residuals`); reads I_s*, T_c_g and crop_uv.

Inputs are the dataset's own arrays: depth crops as raw uint16 (``z = d / depth_scale`` metres,
Eq. 4.1, 0 = no return), scaled to metres inside the model; point clouds in the camera frame [m],
centred inside the model on the gripper points' centroid (source = 1 rows of PC_c, all of PC_g:
an order-independent shift) and expressed in units of ``point_unit`` metres. For MixNet the scene
depth is taken relative to the same centroid's depth, with a second channel marking valid pixels.

``width`` scales every layer's channels (1.0 = the sizes above; the quick path uses less).
"""

from __future__ import annotations

import dataclasses
from typing import Callable

import jax
import jax.numpy as jnp
from flax import nnx

from jaxclutter.collision.residuals import camera_intrinsics, depth_residuals, gripper_surface_points

#: raw depth units per metre of the dataset camera (Camera.d455, d_s of Eq. 4.1)
DEPTH_SCALE = 1000.0
IMAGE_SIZE = 156
#: batch-norm running-average momentum: 0.9 (not Flax's 0.99) so that short quick runs of a few
#: hundred steps leave usable running statistics for eval mode
BN_MOMENTUM = 0.9


def _depth_m(batch: dict, key: str, size: int, depth_scale: float) -> jax.Array:
    """(B, size, size) raw depth -> (B, size, size) float32 metres, with a clear shape error."""
    if key not in batch:
        raise ValueError(f"batch must contain {key!r} (a (B, {size}, {size}) depth crop), got keys {sorted(batch)}")
    x = batch[key]
    if x.ndim != 3 or tuple(x.shape[1:]) != (size, size):
        raise ValueError(f"{key} must have shape (B, {size}, {size}), got {tuple(x.shape)}")
    return jnp.asarray(x).astype(jnp.float32) / depth_scale


def _points(batch: dict, key: str, width: int) -> jax.Array:
    if key not in batch:
        raise ValueError(f"batch must contain {key!r} (a (B, N, {width}) point cloud), got keys {sorted(batch)}")
    x = batch[key]
    if x.ndim != 3 or x.shape[2] != width or x.shape[1] < 1:
        raise ValueError(f"{key} must have shape (B, N, {width}), got {tuple(x.shape)}")
    return jnp.asarray(x).astype(jnp.float32)


def _ch(c: int, width: float) -> int:
    return max(4, int(round(c * width)))


class ConvBN(nnx.Module):
    """Convolution + batch norm + ReLU (NHWC)."""

    def __init__(self, cin: int, cout: int, kernel: int, rngs: nnx.Rngs, stride: int = 1, relu: bool = True):
        self.conv = nnx.Conv(cin, cout, (kernel, kernel), strides=(stride, stride), padding="SAME",
                             use_bias=False, rngs=rngs)
        self.bn = nnx.BatchNorm(cout, momentum=BN_MOMENTUM, rngs=rngs)
        self.relu = relu

    def __call__(self, x):
        x = self.bn(self.conv(x))
        return jax.nn.relu(x) if self.relu else x


class ConvBlock(nnx.Module):
    """Thesis FCNN block: three 3x3 convolutions, 2x2 max pooling, dropout."""

    def __init__(self, cin: int, cout: int, dropout: float, rngs: nnx.Rngs):
        self.convs = nnx.List([ConvBN(cin if i == 0 else cout, cout, 3, rngs) for i in range(3)])
        self.drop = nnx.Dropout(dropout, rngs=rngs)

    def __call__(self, x):
        for c in self.convs:
            x = c(x)
        return self.drop(nnx.max_pool(x, (2, 2), strides=(2, 2)))


class ConvTrunk(nnx.Module):
    """Four ConvBlocks (channels 16-32-64-128 x width): (B, H, W, C) -> (B, H/16, W/16, C')."""

    def __init__(self, cin: int, width: float, dropout: float, rngs: nnx.Rngs):
        chans = [_ch(c, width) for c in (16, 32, 64, 128)]
        self.blocks = nnx.List([ConvBlock(a, b, dropout, rngs) for a, b in zip([cin] + chans[:-1], chans)])
        self.out_channels = chans[-1]

    def __call__(self, x):
        for b in self.blocks:
            x = b(x)
        return x


class FCNN(nnx.Module):
    """Fully convolutional classifier of 156 x 156 depth crops (Fig. 4.8 / 4.9).

    Args:
      inputs: batch keys stacked as channels (("I_c",) for FCNN-1D, ("I_s", "I_g") for FCNN-2D).
      rngs: random streams (params, dropout). width: channel multiplier. dropout: rate per block.
    """

    def __init__(self, inputs: tuple[str, ...], rngs: nnx.Rngs, width: float = 1.0, dropout: float = 0.1,
                 image_size: int = IMAGE_SIZE, depth_scale: float = DEPTH_SCALE):
        self.inputs, self.image_size, self.depth_scale = tuple(inputs), image_size, depth_scale
        self.trunk = ConvTrunk(len(inputs), width, dropout, rngs)
        self.head = nnx.Conv(self.trunk.out_channels, 1, (1, 1), rngs=rngs)

    def __call__(self, batch: dict) -> jax.Array:
        x = jnp.stack([_depth_m(batch, k, self.image_size, self.depth_scale) for k in self.inputs], axis=-1)
        y = self.head(self.trunk(x))  # (B, h, w, 1) logit per cell
        return y.max(axis=(1, 2, 3))


class BasicBlock(nnx.Module):
    """ResNet basic block: two 3x3 convolutions with a shortcut (1x1 projection when shapes change)."""

    def __init__(self, cin: int, cout: int, stride: int, rngs: nnx.Rngs):
        self.c1 = ConvBN(cin, cout, 3, rngs, stride=stride)
        self.c2 = ConvBN(cout, cout, 3, rngs, relu=False)
        self.proj = ConvBN(cin, cout, 1, rngs, stride=stride, relu=False) if (stride != 1 or cin != cout) else None

    def __call__(self, x):
        s = x if self.proj is None else self.proj(x)
        return jax.nn.relu(self.c2(self.c1(x)) + s)


class ResNet18(nnx.Module):
    """ResNet18 on I_s*, I_g* (156 x 156 x 2), not pretrained (Fig. 4.10)."""

    def __init__(self, rngs: nnx.Rngs, width: float = 1.0, inputs: tuple[str, ...] = ("I_s", "I_g"),
                 image_size: int = IMAGE_SIZE, depth_scale: float = DEPTH_SCALE):
        self.inputs, self.image_size, self.depth_scale = tuple(inputs), image_size, depth_scale
        c = [_ch(k, width) for k in (64, 128, 256, 512)]
        self.stem = ConvBN(len(inputs), c[0], 7, rngs, stride=2)
        blocks, cin = [], c[0]
        for i, cout in enumerate(c):
            blocks += [BasicBlock(cin, cout, 1 if i == 0 else 2, rngs), BasicBlock(cout, cout, 1, rngs)]
            cin = cout
        self.blocks = nnx.List(blocks)
        self.fc = nnx.Linear(c[-1], 1, rngs=rngs)

    def __call__(self, batch: dict) -> jax.Array:
        x = jnp.stack([_depth_m(batch, k, self.image_size, self.depth_scale) for k in self.inputs], axis=-1)
        x = nnx.max_pool(self.stem(x), (3, 3), strides=(2, 2), padding="SAME")
        for b in self.blocks:
            x = b(x)
        return self.fc(x.mean(axis=(1, 2)))[:, 0]


class SharedMLP(nnx.Module):
    """Per-point dense layers (1x1 convolutions) with batch norm and ReLU: (B, N, a) -> (B, N, b)."""

    def __init__(self, sizes: list[int], rngs: nnx.Rngs):
        self.lin = nnx.List([nnx.Linear(a, b, rngs=rngs) for a, b in zip(sizes[:-1], sizes[1:])])
        self.bn = nnx.List([nnx.BatchNorm(b, momentum=BN_MOMENTUM, rngs=rngs) for b in sizes[1:]])

    def __call__(self, x):
        for lin, bn in zip(self.lin, self.bn):
            x = jax.nn.relu(bn(lin(x)))
        return x


class MLPHead(nnx.Module):
    """Fully connected layers with batch norm, ReLU and dropout, then a linear output of size ``out``."""

    def __init__(self, sizes: list[int], out: int, dropout: float, rngs: nnx.Rngs):
        self.mlp = SharedMLP(sizes, rngs)
        self.drop = nnx.Dropout(dropout, rngs=rngs)
        self.out = nnx.Linear(sizes[-1], out, rngs=rngs)

    def __call__(self, x):
        return self.out(self.drop(self.mlp(x)))


class TNet(nnx.Module):
    """PointNet's T-Net: predicts a k x k transform (initialised at the identity) from a point set."""

    def __init__(self, k: int, width: float, rngs: nnx.Rngs):
        self.k = k
        self.feat = SharedMLP([k, _ch(64, width), _ch(128, width), _ch(1024, width)], rngs)
        self.fc = SharedMLP([_ch(1024, width), _ch(512, width), _ch(256, width)], rngs)
        self.out = nnx.Linear(_ch(256, width), k * k, kernel_init=nnx.initializers.zeros, rngs=rngs)

    def __call__(self, x):  # (B, N, k) -> (B, k, k)
        g = self.out(self.fc(self.feat(x).max(axis=1)))
        return g.reshape(-1, self.k, self.k) + jnp.eye(self.k, dtype=g.dtype)


def _centred(p: jax.Array, weights: jax.Array, unit: float) -> jax.Array:
    """Shifts xyz by the weighted centroid (order-independent) and expresses them in ``unit`` metres."""
    w = weights[..., None]
    c = (p * w).sum(axis=1, keepdims=True) / jnp.maximum(w.sum(axis=1, keepdims=True), 1.0)
    return (p - c) / unit, c


class PointNet(nnx.Module):
    """PointNet classifier of PC_c (B, N, 4) (Fig. 4.11); ``tnet=False`` is Fast-PointNet.

    Args:
      rngs: random streams. tnet: use the input and feature T-Nets. width: channel multiplier.
      dropout: rate before the output layer. point_unit: length unit of the centred points [m].
    """

    def __init__(self, rngs: nnx.Rngs, tnet: bool = True, width: float = 1.0, dropout: float = 0.3,
                 point_unit: float = 0.1, key: str = "pc"):
        self.key, self.point_unit = key, point_unit
        c64, c128, c1024 = _ch(64, width), _ch(128, width), _ch(1024, width)
        self.t_in = TNet(3, width, rngs) if tnet else None
        self.t_feat = TNet(c64, width, rngs) if tnet else None
        self.mlp1 = SharedMLP([4, c64, c64], rngs)
        self.mlp2 = SharedMLP([c64, c128, c1024], rngs)
        self.head = MLPHead([c1024, _ch(512, width), _ch(256, width)], 1, dropout, rngs)

    def features(self, pc: jax.Array) -> jax.Array:
        """(B, N, 4) [x, y, z, source] -> (B, C) global max-pooled features."""
        xyz, _ = _centred(pc[..., :3], pc[..., 3], self.point_unit)
        if self.t_in is not None:
            xyz = jnp.einsum("bni,bij->bnj", xyz, self.t_in(xyz))
        f = self.mlp1(jnp.concatenate([xyz, pc[..., 3:]], axis=-1))
        if self.t_feat is not None:
            f = jnp.einsum("bni,bij->bnj", f, self.t_feat(f))
        return self.mlp2(f).max(axis=1)

    def __call__(self, batch: dict) -> jax.Array:
        return self.head(self.features(_points(batch, self.key, 4)))[:, 0]


class MixNet(nnx.Module):
    """Scene depth I_s* features + gripper cloud PC_g features (Fig. 4.12).

    The depth branch is the FCNN trunk on [I_s* - z_g, valid] (z_g the gripper centroid's depth)
    max-pooled over cells; the point branch is Fast-PointNet's shared MLP on the centred PC_g.
    """

    def __init__(self, rngs: nnx.Rngs, width: float = 1.0, dropout: float = 0.3, point_unit: float = 0.1,
                 image_size: int = IMAGE_SIZE, depth_scale: float = DEPTH_SCALE):
        self.image_size, self.depth_scale, self.point_unit = image_size, depth_scale, point_unit
        self.trunk = ConvTrunk(2, width, 0.1, rngs)
        c64, c128, c1024 = _ch(64, width), _ch(128, width), _ch(1024, width)
        self.points = SharedMLP([3, c64, c64, c128, c1024], rngs)
        self.head = MLPHead([self.trunk.out_channels + c1024, _ch(512, width), _ch(256, width)], 1, dropout, rngs)

    def __call__(self, batch: dict) -> jax.Array:
        d = _depth_m(batch, "I_s", self.image_size, self.depth_scale)
        pg = _points(batch, "pc_gripper", 3)
        xyz, c = _centred(pg, jnp.ones(pg.shape[:2], pg.dtype), self.point_unit)
        valid = (d > 0).astype(d.dtype)
        rel = jnp.where(d > 0, d - c[:, :, 2:3], 0.0) / self.point_unit
        img = self.trunk(jnp.stack([rel, valid], axis=-1)).max(axis=(1, 2))
        return self.head(jnp.concatenate([img, self.points(xyz).max(axis=1)], axis=-1))[:, 0]


def _pose_inputs(batch: dict, image_size: int):
    """Checked (I_s, T_c_g, crop_uv) of a batch for the residual model."""
    for k in ("I_s", "T_c_g", "crop_uv"):
        if k not in batch:
            raise ValueError(f"batch must contain I_s, T_c_g and crop_uv, got keys {sorted(batch)}")
    I_s, T, uv = batch["I_s"], batch["T_c_g"], batch["crop_uv"]
    if I_s.ndim != 3 or tuple(I_s.shape[1:]) != (image_size, image_size):
        raise ValueError(f"I_s must have shape (B, {image_size}, {image_size}), got {tuple(I_s.shape)}")
    if tuple(T.shape) != (I_s.shape[0], 4, 4) or tuple(uv.shape) != (I_s.shape[0], 2):
        raise ValueError(f"T_c_g must be (B, 4, 4) and crop_uv (B, 2) with B = {I_s.shape[0]}, got "
                         f"{tuple(T.shape)} and {tuple(uv.shape)}")
    return I_s, T, uv


class ResidualPointNet(nnx.Module):
    """Fast-PointNet over the gripper's own surface points with their scene-depth residuals.

    Per point (``n_surface`` fixed points of the gripper surface, :func:`residuals.gripper_surface_points`):
    its gripper-frame position / point_unit, the residuals z(p) - I_s of the K = 9 pixels around its
    projection clipped to +-clip and divided by res_unit, and their valid flags: 3 + 2 K features; shared
    MLP to 64-128-256 features (x width), max pool, MLP head, one logit.

    Args:
      rngs: random streams. width: channel multiplier. dropout: rate before the output layer.
      n_surface: gripper surface points. intrinsics: (fx, fy, cx, cy) of the dataset camera (default:
        Camera.d455()). point_unit, res_unit, clip: feature scales [m].
    """

    def __init__(self, rngs: nnx.Rngs, width: float = 1.0, dropout: float = 0.3, n_surface: int = 2048,
                 intrinsics: tuple | None = None, point_unit: float = 0.1, res_unit: float = 0.005,
                 clip: float = 0.05, image_size: int = IMAGE_SIZE, depth_scale: float = DEPTH_SCALE):
        self.intrinsics = camera_intrinsics() if intrinsics is None else tuple(float(v) for v in intrinsics)
        self.n_surface, self.image_size, self.depth_scale = int(n_surface), image_size, depth_scale
        self.point_unit, self.res_unit, self.clip = point_unit, res_unit, clip
        c = [_ch(k, width) for k in (64, 128, 256)]
        self.mlp = SharedMLP([3 + 2 * 9] + c, rngs)
        self.head = MLPHead([c[-1], _ch(128, width)], 1, dropout, rngs)

    def __call__(self, batch: dict) -> jax.Array:
        I_s, T, uv = _pose_inputs(batch, self.image_size)
        pts = gripper_surface_points(self.n_surface)
        r, valid = depth_residuals(I_s, T, uv, pts, self.intrinsics, self.depth_scale, patch=1)
        xyz = jnp.broadcast_to(jnp.asarray(pts) / self.point_unit, r.shape[:2] + (3,))
        f = jnp.concatenate([xyz, jnp.clip(r, -self.clip, self.clip) / self.res_unit, valid], axis=-1)
        return self.head(self.mlp(f).max(axis=1))[:, 0]


@dataclasses.dataclass(frozen=True)
class ModelSpec:
    """A registered checker: its constructor ``build(rngs, **kw)`` and the batch keys it reads."""

    name: str
    inputs: tuple[str, ...]
    build: Callable[..., nnx.Module]
    thesis: str


MODELS: dict[str, ModelSpec] = {
    "fcnn1d": ModelSpec("fcnn1d", ("I_c",), lambda rngs, **kw: FCNN(("I_c",), rngs, **kw), "FCNN_1D, Fig. 4.8"),
    "fcnn2d": ModelSpec("fcnn2d", ("I_s", "I_g"), lambda rngs, **kw: FCNN(("I_s", "I_g"), rngs, **kw),
                        "FCNN_2D, Fig. 4.9"),
    "resnet18": ModelSpec("resnet18", ("I_s", "I_g"), lambda rngs, **kw: ResNet18(rngs, **kw), "ResNet18, Fig. 4.10"),
    "pointnet": ModelSpec("pointnet", ("pc",), lambda rngs, **kw: PointNet(rngs, tnet=True, **kw),
                          "PointNet, Fig. 4.11"),
    "fast_pointnet": ModelSpec("fast_pointnet", ("pc",), lambda rngs, **kw: PointNet(rngs, tnet=False, **kw),
                               "Fast-PointNet, 4.4.3"),
    "mixnet": ModelSpec("mixnet", ("I_s", "pc_gripper"), lambda rngs, **kw: MixNet(rngs, **kw), "MixNet, Fig. 4.12"),
    "residual_pointnet": ModelSpec("residual_pointnet", ("I_s", "T_c_g", "crop_uv"),
                                   lambda rngs, **kw: ResidualPointNet(rngs, **kw),
                                   "ours: whole-gripper surface points with scene-depth residuals"),
}
"""The checkers by name: the thesis's six and ``residual_pointnet``."""

#: the thesis's six models (Table 4.1)
THESIS_MODELS = ("fcnn1d", "fcnn2d", "resnet18", "pointnet", "fast_pointnet", "mixnet")


def model_spec(name: str) -> ModelSpec:
    """The :class:`ModelSpec` of a name in :data:`MODELS` (ValueError naming the choices otherwise)."""
    if name not in MODELS:
        raise ValueError(f"model must be one of {sorted(MODELS)}, got {name!r}")
    return MODELS[name]


def make_model(name: str, rngs: nnx.Rngs, **kw) -> nnx.Module:
    """Builds the checker ``name`` (see :data:`MODELS`); ``kw``: width, dropout, ... of its class."""
    return model_spec(name).build(rngs, **kw)
