"""Simulated bin-picking cell: object shape families, a bin, and MuJoCo settling (thesis ch. 4.2-4.3).

Stand-in for the thesis's KUKA cell: a 0.6 x 0.45 x 0.18 m bin on a table, 1-30 objects drawn from
13 shape families, dropped in layers and settled by CPU MuJoCo (convex collision geoms: convex
families as their hull, rings/tori/tubes/brackets as unions of convex pieces, boolean parts as their
hull), then read back as true meshes for rendering and labels. Host-side (NumPy, trimesh, MuJoCo);
never traced.
"""

from __future__ import annotations

import dataclasses
from typing import Callable

import numpy as np
import trimesh

T = trimesh.transformations

#: families used for the training split
TRAIN_FAMILIES = ("box", "cylinder", "capsule", "sphere", "ellipsoid", "convex_hull", "l_bracket",
                  "t_beam", "plate_with_holes")
#: families never seen in training: the "unseen objects" test split
UNSEEN_FAMILIES = ("torus", "tube", "hex_nut", "cone")
FAMILIES = TRAIN_FAMILIES + UNSEEN_FAMILIES
SPLITS = {"train": TRAIN_FAMILIES, "test_unseen": UNSEEN_FAMILIES}

BIN_INNER = (0.60, 0.45)  # inner x, y size [m]
BIN_HEIGHT = 0.18
BIN_WALL = 0.015


@dataclasses.dataclass(frozen=True)
class Shape:
    """One object in its own frame: true mesh and the convex pieces MuJoCo collides."""

    family: str
    mesh: trimesh.Trimesh
    parts: tuple


@dataclasses.dataclass(frozen=True)
class BinScene:
    """A settled bin of objects (the collision chapter's scene; not :class:`jaxclutter.planning.Scene`).

    Attributes:
      objects: settled object meshes in the world frame.
      families: family name of each object.
      poses: (K, 4, 4) world poses of the objects' frames.
      static: the bin (floor, 4 walls) and the table, world frame.
    """

    objects: tuple
    families: tuple
    poses: np.ndarray
    static: tuple

    @property
    def meshes(self) -> tuple:
        """All true meshes of the scene (objects, bin, table)."""
        return tuple(self.objects) + tuple(self.static)

    def combined(self) -> trimesh.Trimesh:
        return trimesh.util.concatenate(list(self.meshes))


def _sector_parts(mesh: trimesh.Trimesh, n: int = 8) -> tuple:
    """Convex pieces of a ring-like mesh (axis z): hulls of overlapping azimuth sectors."""
    v = mesh.vertices
    ang = np.arctan2(v[:, 1], v[:, 0])
    parts = []
    for k in range(n):
        a0 = -np.pi + 2 * np.pi * k / n
        d = np.angle(np.exp(1j * (ang - (a0 + np.pi / n))))
        sel = v[np.abs(d) <= np.pi / n * 1.05]
        if len(sel) >= 4:
            parts.append(trimesh.convex.convex_hull(sel))
    return tuple(parts)


def _hull_parts(mesh):
    return (mesh.convex_hull,)


def _union_of_boxes(family: str, *boxes) -> Shape:
    """Boolean union (manifold3d) of convex boxes, centred on its bounding box; pieces kept for MuJoCo."""
    m = trimesh.boolean.union(list(boxes), engine="manifold")
    off = -m.bounds.mean(axis=0)
    for p in (m, *boxes):
        p.apply_translation(off)
    return Shape(family, m, tuple(boxes))


def _shape(family: str, rng: np.random.Generator) -> Shape:
    s = lambda lo, hi: float(rng.uniform(lo, hi))  # noqa: E731
    if family == "box":
        m = trimesh.creation.box((s(0.03, 0.10), s(0.03, 0.08), s(0.02, 0.06)))
        return Shape(family, m, (m,))
    if family == "cylinder":
        m = trimesh.creation.cylinder(radius=s(0.015, 0.04), height=s(0.03, 0.10), sections=24)
        return Shape(family, m, (m,))
    if family == "capsule":
        m = trimesh.creation.capsule(height=s(0.02, 0.07), radius=s(0.012, 0.03), count=[12, 12])
        return Shape(family, m, (m,))
    if family == "sphere":
        m = trimesh.creation.icosphere(subdivisions=2, radius=s(0.015, 0.04))
        return Shape(family, m, (m,))
    if family == "ellipsoid":
        m = trimesh.creation.icosphere(subdivisions=2, radius=1.0)
        m.apply_scale([s(0.015, 0.05), s(0.015, 0.04), s(0.012, 0.03)])
        return Shape(family, m, (m,))
    if family == "convex_hull":
        base = trimesh.creation.icosphere(subdivisions=1, radius=1.0).vertices
        pts = base * rng.uniform(0.6, 1.0, (len(base), 1)) * np.array([s(0.02, 0.05), s(0.02, 0.05), s(0.015, 0.04)])
        m = trimesh.convex.convex_hull(pts)
        return Shape(family, m, (m,))
    if family == "l_bracket":
        a, b, t, w = s(0.04, 0.09), s(0.03, 0.07), s(0.006, 0.015), s(0.02, 0.05)
        p1 = trimesh.creation.box((a, w, t), T.translation_matrix([a / 2, 0, t / 2]))
        p2 = trimesh.creation.box((t, w, b), T.translation_matrix([t / 2, 0, b / 2]))
        return _union_of_boxes(family, p1, p2)
    if family == "t_beam":
        l, w, t, h = s(0.05, 0.10), s(0.025, 0.05), s(0.006, 0.012), s(0.02, 0.04)
        p1 = trimesh.creation.box((l, w, t), T.translation_matrix([0, 0, h - t / 2]))
        p2 = trimesh.creation.box((l, t, h - t), T.translation_matrix([0, 0, (h - t) / 2]))
        return _union_of_boxes(family, p1, p2)
    if family == "plate_with_holes":
        lx, ly, t = s(0.05, 0.10), s(0.04, 0.07), s(0.008, 0.02)
        plate = trimesh.creation.box((lx, ly, t))
        r = min(lx, ly) * 0.15
        holes = [trimesh.creation.cylinder(radius=r, height=3 * t, sections=20,
                                           transform=T.translation_matrix([sx * lx * 0.28, 0, 0]))
                 for sx in (-1, 1)]
        m = trimesh.boolean.difference([plate] + holes, engine="manifold")
        return Shape(family, m, (plate,))
    if family == "torus":
        m = trimesh.creation.torus(major_radius=s(0.025, 0.045), minor_radius=s(0.006, 0.012),
                                   major_sections=24, minor_sections=10)
        return Shape(family, m, _sector_parts(m))
    if family == "tube":
        ro = s(0.02, 0.04)
        h = s(0.03, 0.08)
        m = trimesh.creation.annulus(r_min=ro * s(0.6, 0.8), r_max=ro, height=h, sections=24)
        return Shape(family, m, _sector_parts(m))
    if family == "hex_nut":
        r = s(0.015, 0.035)
        prism = trimesh.creation.cylinder(radius=r, height=r * 0.8, sections=6)
        hole = trimesh.creation.cylinder(radius=r * 0.45, height=r * 2, sections=20)
        m = trimesh.boolean.difference([prism, hole], engine="manifold")
        return Shape(family, m, _sector_parts(m, 6))
    if family == "cone":
        m = trimesh.creation.cone(radius=s(0.02, 0.04), height=s(0.04, 0.08), sections=24)
        m.apply_translation([0, 0, -m.bounds.mean(axis=0)[2]])
        return Shape(family, m, (m,))
    raise ValueError(f"family must be one of {FAMILIES}, got {family!r}")


def make_shape(family: str, rng: np.random.Generator) -> Shape:
    """A random instance of a shape family (object frame roughly at its centre) [m]."""
    return _shape(family, rng)


def make_bin() -> tuple:
    """Bin (floor + 4 walls, floor top at z = 0) and a 2 x 2 m table below it, world frame."""
    ix, iy = BIN_INNER
    w, h = BIN_WALL, BIN_HEIGHT
    boxes = [((ix + 2 * w, iy + 2 * w, w), (0, 0, -w / 2)),
             ((w, iy + 2 * w, h), (-(ix + w) / 2, 0, h / 2)), ((w, iy + 2 * w, h), ((ix + w) / 2, 0, h / 2)),
             ((ix, w, h), (0, -(iy + w) / 2, h / 2)), ((ix, w, h), (0, (iy + w) / 2, h / 2)),
             ((2.0, 2.0, 0.02), (0, 0, -w - 0.01))]
    return tuple(trimesh.creation.box(e, T.translation_matrix(c)) for e, c in boxes)


def _f(a) -> str:
    return " ".join(f"{x:.6g}" for x in np.asarray(a).ravel())


def _mjcf(shapes: list[Shape], init: np.ndarray, timestep: float) -> str:
    assets, bodies = [], []
    for i, sh in enumerate(shapes):
        geoms = []
        for j, p in enumerate(sh.parts):
            assets.append(f'<mesh name="m{i}_{j}" vertex="{_f(p.vertices)}"/>')
            geoms.append(f'<geom type="mesh" mesh="m{i}_{j}" density="700" friction="0.7 0.01 0.002"/>')
        pos, quat = init[i, :3], init[i, 3:]
        bodies.append(f'<body name="o{i}" pos="{_f(pos)}" quat="{_f(quat)}"><freejoint/>{"".join(geoms)}</body>')
    static = "".join(f'<geom type="box" size="{_f(np.asarray(m.extents) / 2)}" pos="{_f(m.bounds.mean(axis=0))}"/>'
                     for m in make_bin()[:5])
    return (f'<mujoco><option timestep="{timestep}" integrator="implicitfast"/>'
            f'<default><geom condim="6" solref="0.004 1"/><joint damping="0.002"/></default>'
            f'<asset>{"".join(assets)}</asset><worldbody>{static}{"".join(bodies)}</worldbody></mujoco>')


def _random_quats(rng, n):
    q = rng.standard_normal((n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    return q * np.sign(q[:, :1] + 1e-12)


def settle(shapes: list[Shape], rng: np.random.Generator, duration: float = 1.5,
           timestep: float = 0.004) -> np.ndarray:
    """Drops the shapes into the bin in layers of 6 and simulates them with CPU MuJoCo.

    Args:
      shapes: objects to drop. rng: generator for initial positions/orientations.
      duration: longest simulated time [s] (stops earlier at rest). timestep: MuJoCo timestep [s].

    Returns:
      (K, 4, 4) settled world poses of the objects' frames.
    """
    import mujoco

    k = len(shapes)
    ix, iy = BIN_INNER
    cells = np.array([(x, y) for x in (-0.18, 0.0, 0.18) for y in (-0.1, 0.1)])
    init = np.zeros((k, 7))
    order = rng.permutation(k)
    for slot, i in enumerate(order):
        layer, cell = divmod(slot, len(cells))
        init[i, :2] = cells[cell] + rng.uniform(-0.04, 0.04, 2)
        init[i, 2] = 0.08 + 0.09 * layer
    init[:, 3:] = _random_quats(rng, k)
    model = mujoco.MjModel.from_xml_string(_mjcf(shapes, init, timestep))
    data = mujoco.MjData(model)
    # Simulate up to `duration`, stopping early once everything is at rest (all |qvel| < 2 cm/s
    # or rad/s over a 0.1 s block, after at least 0.5 s so the top layer has landed).
    block = max(1, int(round(0.1 / timestep)))
    for _ in range(max(1, int(round(duration / timestep)) // block)):
        mujoco.mj_step(model, data, nstep=block)
        if data.time >= 0.5 and np.abs(data.qvel).max() < 0.02:
            break
    poses = np.tile(np.eye(4), (k, 1, 1))
    for i in range(k):
        b = model.body(f"o{i}").id
        poses[i, :3, :3] = data.xmat[b].reshape(3, 3)
        poses[i, :3, 3] = data.xpos[b]
    return poses


def make_bin_scene(rng: np.random.Generator, families=TRAIN_FAMILIES, n_objects: int | None = None,
                   min_objects: int = 1, max_objects: int = 30, duration: float = 1.5) -> BinScene:
    """Random settled bin with objects from ``families``.

    Args:
      rng: generator (all randomness). families: shape families to draw from.
      n_objects: exact count (default: uniform in [min_objects, max_objects]).
      duration: settling time [s].

    Returns:
      BinScene; objects that left the bin during settling are dropped.
    """
    families = tuple(families)
    bad = [f for f in families if f not in FAMILIES]
    if not families or bad:
        raise ValueError(f"families must be a non-empty subset of {FAMILIES}, got {families!r}")
    if n_objects is None:
        if not (1 <= min_objects <= max_objects):
            raise ValueError(f"need 1 <= min_objects <= max_objects, got ({min_objects}, {max_objects})")
        n_objects = int(rng.integers(min_objects, max_objects + 1))
    if n_objects < 1:
        raise ValueError(f"n_objects must be >= 1, got {n_objects}")
    shapes = [make_shape(str(rng.choice(families)), rng) for _ in range(n_objects)]
    poses = settle(shapes, rng, duration=duration)
    keep = [i for i in range(n_objects)
            if abs(poses[i, 0, 3]) < BIN_INNER[0] / 2 + 0.01 and abs(poses[i, 1, 3]) < BIN_INNER[1] / 2 + 0.01
            and -0.01 < poses[i, 2, 3] < BIN_HEIGHT + 0.3]
    objs = tuple(shapes[i].mesh.copy().apply_transform(poses[i]) for i in keep)
    return BinScene(objects=objs, families=tuple(shapes[i].family for i in keep), poses=poses[keep],
                 static=make_bin())
