"""Parallel-jaw gripper mesh M_g (thesis Fig. 4.1), in parts so fingertip-only contacts can be told apart.

Gripper frame g: origin at the tool centre point (TCP, midway between the fingertips' ends), z axis the
approach direction (from the palm towards the fingertips), x axis the closing direction. Everything is
at z <= 0 (the gripper lies behind its TCP). Sizes are typical of a small industrial parallel gripper
(not a particular product): 8 cm opening, 13 cm from flange to fingertips.
"""

from __future__ import annotations

import dataclasses
from functools import lru_cache

import numpy as np
import trimesh

#: part names, in the order of the ``parts_mask`` bits of the labels (bit i = PART_NAMES[i])
PART_NAMES = ("palm", "finger_left", "finger_right", "tip_left", "tip_right")
TIP_BITS = (1 << 3) | (1 << 4)


@dataclasses.dataclass(frozen=True)
class Gripper:
    """Gripper mesh M_g in its own frame.

    Attributes:
      parts: tuple of (name, trimesh.Trimesh) in PART_NAMES order, each in the gripper frame [m].
      mesh: union (concatenation) of the parts.
      opening: distance between the inner finger faces [m].
    """

    parts: tuple
    mesh: trimesh.Trimesh
    opening: float

    @property
    def n_faces(self) -> int:
        return int(len(self.mesh.faces))


def _box(extents, center) -> trimesh.Trimesh:
    return trimesh.creation.box(extents=extents, transform=trimesh.transformations.translation_matrix(center))


def _rounded_tip(extents, center) -> trimesh.Trimesh:
    """Fingertip pad: a subdivided box with its lower edges rounded (convex), a few hundred faces."""
    m = trimesh.creation.box(extents=extents).subdivide().subdivide()
    v = m.vertices.copy()
    hx, hy, hz = np.asarray(extents) / 2
    # Pull the lower vertices inwards like a fillet so the pad tapers towards the tip.
    low = (v[:, 2] + hz) / (2 * hz)  # 0 at the bottom, 1 at the top
    v[:, 0] *= 0.75 + 0.25 * np.sqrt(np.clip(low, 0, 1))
    v[:, 1] *= 0.85 + 0.15 * np.sqrt(np.clip(low, 0, 1))
    m = trimesh.Trimesh(v + np.asarray(center), m.faces, process=True)
    return m.convex_hull


@lru_cache(maxsize=4)
def make_gripper(opening: float = 0.08) -> Gripper:
    """Builds the gripper (cached per opening). About 600-700 triangles.

    Args:
      opening: gap between the fingers' inner faces [m], in (0.01, 0.12).
    """
    if not (0.01 < opening < 0.12):
        raise ValueError(f"opening must be in (0.01, 0.12) m, got {opening!r}")
    flange = trimesh.creation.cylinder(radius=0.035, height=0.03, sections=48,
                                       transform=trimesh.transformations.translation_matrix([0, 0, -0.115]))
    palm = _box((opening + 0.05, 0.045, 0.03), (0, 0, -0.085))
    palm_all = trimesh.util.concatenate([flange, palm])
    fw = 0.016  # finger thickness along x
    xf = opening / 2 + fw / 2
    fin_l = _box((fw, 0.024, 0.05), (-xf, 0, -0.045))
    fin_r = _box((fw, 0.024, 0.05), (xf, 0, -0.045))
    tip_l = _rounded_tip((fw, 0.024, 0.02), (-xf, 0, -0.010))
    tip_r = _rounded_tip((fw, 0.024, 0.02), (xf, 0, -0.010))
    parts = (("palm", palm_all), ("finger_left", fin_l), ("finger_right", fin_r),
             ("tip_left", tip_l), ("tip_right", tip_r))
    mesh = trimesh.util.concatenate([p for _, p in parts])
    return Gripper(parts=parts, mesh=mesh, opening=float(opening))
