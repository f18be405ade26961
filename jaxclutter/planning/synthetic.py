"""Synthetic feasibility oracles: bottles on a shelf that block each other along a few approach directions.

A stand-in for the motion planner (Fig. 3.2) with the same call signature as
``planning.feasibility_oracle``: ``oracle(relocated: frozenset[int], obj: int) -> bool`` plus
``oracle.many(queries)`` and ``oracle.stats``. Its answers follow a 2-D abstraction of a side grasp
(host-side NumPy, exact and instant, so the planners can be tested against known optima):

* objects are discs of radius ``radius`` [m] at (x, y) on the shelf (x along the width, 0 at the centre;
  y the depth from the front edge, the robot in front facing +y); the target has index n_obstacles;
* the gripper approaches an object from the front along one of ``approach_deg`` directions (angles
  from +y [deg]); it sweeps a corridor of half-width ``radius + clearance`` from the object to the
  front edge; every other object whose centre lies in the corridor, in front of the object, blocks
  that approach;
* an object can be relocated iff some approach has all its blockers relocated already (Assumption 2:
  relocated objects leave the shelf, so feasibility depends only on the relocated set).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Iterable, Sequence

import numpy as np

DEFAULT_APPROACH_DEG = (-35.0, 0.0, 35.0)
DEFAULT_RADIUS = 0.033  # bottle radius [m] (thesis 3.2 scenes)
DEFAULT_CLEARANCE = 0.012  # gripper finger thickness beyond the bottle radius [m]
SHELF_HALF_WIDTH = 0.40  # [m]
SHELF_DEPTH = 0.32  # [m]
# Seeds of random_scene for the three thesis-like scenes: fewest relocations 2 / 3 / 3, and the
# least-weight sequence is longer than the shortest one in each (found by scanning seeds with exact()).
THESIS_LIKE_SEEDS = {5: 20, 10: 104, 15: 15}
# The thesis's 10-obstacle weights (ch. 3.2 experiment) [kg].
THESIS_WEIGHTS_10 = (0.15, 0.13, 0.23, 0.44, 0.65, 0.78, 0.13, 0.34, 0.56, 0.89)


@dataclasses.dataclass(frozen=True)
class SyntheticScene:
    """A synthetic shelf scene.

    Attributes:
      xy: (n_obstacles + 1, 2) object centres [m], the target last.
      weights: phi_i [kg], one per obstacle.
      blockers: blockers[obj][d] = bit mask of the objects blocking approach d of obj.
      name: a label for tables.
    """

    xy: tuple[tuple[float, float], ...]
    weights: tuple[float, ...]
    blockers: tuple[tuple[int, ...], ...]
    name: str = "synthetic"

    @property
    def n_obstacles(self) -> int:
        return len(self.xy) - 1


def blocker_masks(xy: np.ndarray, radius: float = DEFAULT_RADIUS, clearance: float = DEFAULT_CLEARANCE,
                  approach_deg: Sequence[float] = DEFAULT_APPROACH_DEG) -> tuple[tuple[int, ...], ...]:
    """Per object and approach direction, the bit mask of the objects in its approach corridor.

    Args:
      xy: (m, 2) object centres [m] (x along the shelf, y depth from its front edge).
      radius: object radius [m].
      clearance: corridor half-width beyond ``radius`` [m].
      approach_deg: approach directions, angles from +y [deg].
    """
    xy = np.asarray(xy, dtype=np.float64)
    if xy.ndim != 2 or xy.shape[1] != 2:
        raise ValueError(f"xy must have shape (m, 2), got {xy.shape}")
    half = radius + clearance + radius  # centre distance at which another disc touches the corridor
    out = []
    for i in range(len(xy)):
        per_dir = []
        for deg in approach_deg:
            t = math.radians(deg)
            d = np.array([math.sin(t), math.cos(t)])  # approach direction (towards the object)
            rel = xy - xy[i]
            along = -(rel @ d)  # distance in front of the object, back along the approach
            across = np.abs(rel @ np.array([d[1], -d[0]]))
            hit = (along > 0) & (across < half)
            hit[i] = False
            per_dir.append(int(sum(1 << int(j) for j in np.flatnonzero(hit))))
        out.append(tuple(per_dir))
    return tuple(out)


def scene_from_json(data: dict, name: str = "scenario") -> SyntheticScene:
    """The synthetic (geometric-proxy) scene of a scenario file's content (``target``, ``obstacles``).

    Only ``target.x/y``, ``obstacles[i].x/y/weight`` and ``radius`` are read; the real motion planner is
    ``planning.feasibility_oracle``.
    """
    try:
        xy = [(float(o["x"]), float(o["y"])) for o in data["obstacles"]]
        xy.append((float(data["target"]["x"]), float(data["target"]["y"])))
        w = [float(o.get("weight", 1.0)) for o in data["obstacles"]]
    except (KeyError, TypeError) as err:
        raise ValueError(f"scenario {name}: needs target.x/y and obstacles[].x/y ({err})") from err
    return make_scene(xy, w, name=name, radius=float(data.get("radius", DEFAULT_RADIUS)))


def make_scene(xy: Sequence[Sequence[float]], weights: Sequence[float] | None = None, *,
               name: str = "synthetic", radius: float = DEFAULT_RADIUS, clearance: float = DEFAULT_CLEARANCE,
               approach_deg: Sequence[float] = DEFAULT_APPROACH_DEG) -> SyntheticScene:
    """A :class:`SyntheticScene` from object centres (the target last) and obstacle weights (default 1)."""
    arr = np.asarray(xy, dtype=np.float64)
    n = len(arr) - 1
    if n < 0:
        raise ValueError("xy must hold at least the target")
    w = tuple(float(x) for x in (weights if weights is not None else [1.0] * n))
    if len(w) != n:
        raise ValueError(f"weights must have one entry per obstacle ({n}), got {len(w)}")
    return SyntheticScene(xy=tuple(map(tuple, arr.tolist())), weights=w,
                          blockers=blocker_masks(arr, radius, clearance, approach_deg), name=name)


def random_scene(n_obstacles: int, seed: int, *, cluster: float = 0.6, name: str | None = None) -> SyntheticScene:
    """A seeded random scene whose target starts blocked (always solvable: the front row is free).

    The target is towards the back; a fraction ``cluster`` of the obstacles is scattered around it
    (mostly in front of it), the rest anywhere on the shelf; discs never overlap. Weights are uniform
    in [0.1, 1] kg, rounded to 0.01.
    """
    if n_obstacles < 1:
        raise ValueError(f"n_obstacles must be >= 1, got {n_obstacles}")
    rng = np.random.default_rng(seed)
    r = DEFAULT_RADIUS
    min_d = 2 * r + 0.004
    for _ in range(1000):
        tgt = np.array([rng.uniform(-0.15, 0.15), rng.uniform(0.20, SHELF_DEPTH - r)])
        pts = [tgt]
        tries = 0
        while len(pts) < n_obstacles + 1 and tries < 5000:
            tries += 1
            if rng.random() < cluster:
                p = tgt + np.array([rng.normal(0, 0.09), -abs(rng.normal(0.06, 0.08))])
            else:
                p = np.array([rng.uniform(-SHELF_HALF_WIDTH + r, SHELF_HALF_WIDTH - r),
                              rng.uniform(r, SHELF_DEPTH - r)])
            if not (-SHELF_HALF_WIDTH + r <= p[0] <= SHELF_HALF_WIDTH - r and r <= p[1] <= SHELF_DEPTH - r):
                continue
            if min(np.hypot(*(p - q)) for q in pts) < min_d:
                continue
            pts.append(p)
        if len(pts) < n_obstacles + 1:
            continue
        xy = np.array(pts[1:] + pts[:1])  # obstacles first, target last
        w = np.round(rng.uniform(0.1, 1.0, n_obstacles), 2)
        scene = make_scene(xy, w, name=name or f"random{n_obstacles}-{seed}")
        if all(b != 0 for b in scene.blockers[n_obstacles]):
            return scene
    raise ValueError(f"no blocked-target scene found for n_obstacles={n_obstacles}, seed={seed}")


class SyntheticOracle:
    """Feasibility oracle of a :class:`SyntheticScene` (same interface as ``planning.feasibility_oracle``).

    ``oracle(relocated, obj)`` is True iff ``obj`` is not relocated and some approach direction has all
    its blockers in ``relocated``. ``stats`` counts calls: ``raw`` (every call, ``many`` included) and
    ``unique`` (distinct (relocated, obj) pairs).
    """

    def __init__(self, scene: SyntheticScene):
        self.scene = scene
        self.n_obstacles = scene.n_obstacles
        self._seen: set[tuple[int, int]] = set()
        self.stats = {"raw": 0, "unique": 0, "time_s": 0.0}

    def _mask(self, relocated: Iterable[int]) -> int:
        m = 0
        for i in relocated:
            i = int(i)
            if not 0 <= i < self.n_obstacles:
                raise ValueError(f"relocated holds {i}, not an obstacle index in [0, {self.n_obstacles})")
            m |= 1 << i
        return m

    def feasible_mask(self, mask: int, obj: int) -> bool:
        """The answer for a relocated-set bit mask (uncounted)."""
        if mask >> obj & 1:
            return False
        return any(b & ~mask == 0 for b in self.scene.blockers[obj])

    def __call__(self, relocated: frozenset[int], obj: int) -> bool:
        obj = int(obj)
        if not 0 <= obj <= self.n_obstacles:
            raise ValueError(f"obj must be in [0, {self.n_obstacles}], got {obj}")
        mask = self._mask(relocated)
        self.stats["raw"] += 1
        k = (mask, obj)
        if k not in self._seen:
            self._seen.add(k)
            self.stats["unique"] += 1
        return self.feasible_mask(mask, obj)

    def many(self, queries: Sequence[tuple[frozenset[int], int]]) -> np.ndarray:
        """(q,) bool answers of a list of (relocated, obj) queries."""
        return np.array([self(r, o) for r, o in queries], dtype=bool)


def thesis_like_scenes() -> dict[str, SyntheticScene]:
    """Three fixed synthetic scenes with 5, 10 and 15 obstacles (the 10 with the thesis's weights).

    Seeds picked so that the least-weight sequence is not a fewest-relocations one in each, which is
    where the two objectives (r1 / r2) part.
    """
    s5 = random_scene(5, THESIS_LIKE_SEEDS[5], name="synthetic-5")
    s10 = random_scene(10, THESIS_LIKE_SEEDS[10], name="synthetic-10")
    s10 = dataclasses.replace(s10, weights=THESIS_WEIGHTS_10)
    s15 = random_scene(15, THESIS_LIKE_SEEDS[15], name="synthetic-15")
    return {"synthetic-5": s5, "synthetic-10": s10, "synthetic-15": s15}

