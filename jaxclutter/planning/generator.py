"""Seeded generator of big cluttered shelves (20-30 objects) whose target is deep and surrounded.

The bundled scenes (5-15 obstacles) need 3-5 relocations; real shelves are packed, and the target
stands behind several rows. :func:`generate_scene` packs bottles on the default cabinet (0.80 m wide,
0.35 m deep, its back wall 0.90 m from the robot base: every spot has a kinematically reachable side
grasp of the Jaco²) in staggered rows: 3.5-5 cm between the bottles of a row, so the open fingers fit
beside a bottle (a side grasp needs about 3.1 cm) but the 11 cm palm passes no gap, and 1-2 cm
between rows, so a bottle in front blocks the palm; no bottle so near a side wall that the open hand
cannot reach it. It puts the
target in the back rows near the middle, keeps its neighbours, and fills the other spots at random.

A draw is accepted when (1) the *relaxed* optimum (:mod:`~jaxclutter.planning.bounds`: the fewest
relocations when every object that passes the oracle's geometric necessary condition counts as
graspable, an admissible lower bound of the true optimum that needs no motion planning) is within
``lb_range`` (default 5-12 relocations), and (2) a plan exists for the motion planner (the monotone
closure of :func:`~jaxclutter.planning.oracle.solvable`: relocate everything reachable until the target
is, asking only what passes the necessary condition). Neither criterion runs a benchmarked task
planner, so the scenes are not chosen for any planner's sake. The true optimum is >= the relaxed one;
its distribution over the accepted scenes is measured by the benchmark, not promised here.

Same (n_obstacles, seed, config), same scene: every draw comes from ``np.random.default_rng([seed,
n_obstacles])``, and the oracle used for acceptance is the default one with ``seed``.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from jaxclutter.planning.scene import DEFAULT_RADIUS, HAND_HALF_WIDTH, Scene, Shelf, scene_problem

SIZES_RADIUS = {20: DEFAULT_RADIUS, 30: 0.025}
"""Bottle radius [m] per obstacle count by default: thesis-sized bottles (6.6 cm) for 20, smaller ones
(5 cm diameter) for 30, so that 31 bottles fit five rows of the same reachable shelf."""


@dataclasses.dataclass(frozen=True)
class GeneratorConfig:
    """Knobs of :func:`generate_scene` (checked when built).

    Attributes:
      radius: bottle radius [m] (None: :data:`SIZES_RADIUS` of the size, else the thesis's 0.033).
      gap_x: (lo, hi) gap between neighbouring bottles of a row [m] (one draw per scene).
      gap_y: (lo, hi) gap between rows [m] (one draw per scene).
      jitter: largest random shift of a bottle from its lattice spot [m] (kept below half the gap).
      target_depth: (lo, hi) fraction of the shelf's depth where the target's row lies.
      target_x: largest |x| of the target [m].
      keep_neighbours: lattice spots within this distance of the target are always filled [m].
      lb_range: accepted relaxed optima (inclusive), the relocations' count.
      max_draws: draws before giving up (ValueError).
      shelf: the cabinet.
    """

    radius: float | None = None
    gap_x: tuple[float, float] = (0.035, 0.05)
    gap_y: tuple[float, float] = (0.01, 0.02)
    jitter: float = 0.004
    target_depth: tuple[float, float] = (0.7, 1.0)
    target_x: float = 0.2
    keep_neighbours: float = 0.11
    lb_range: tuple[int, int] = (5, 12)
    max_draws: int = 200
    shelf: Shelf = Shelf()

    def __post_init__(self) -> None:
        if self.radius is not None and not (isinstance(self.radius, (int, float)) and 0.01 <= self.radius <= 0.06):
            raise ValueError(f"radius must be in [0.01, 0.06] m or None, got {self.radius!r}")
        for name in ("gap_x", "gap_y"):
            lo, hi = getattr(self, name)
            if not 0.0 < lo <= hi <= 0.2:
                raise ValueError(f"{name} must be (lo, hi) with 0 < lo <= hi <= 0.2 m, got {getattr(self, name)!r}")
        lo = min(self.gap_x[0], self.gap_y[0])
        if not 0.0 <= self.jitter < 0.5 * lo:
            raise ValueError(f"jitter must be in [0, smallest gap / 2) = [0, {0.5 * lo}) m, got {self.jitter!r}")
        a, b = self.target_depth
        if not 0.0 <= a <= b <= 1.0:
            raise ValueError(f"target_depth must be (lo, hi) fractions in [0, 1], got {self.target_depth!r}")
        l0, l1 = self.lb_range
        if not (isinstance(l0, int) and isinstance(l1, int) and 0 <= l0 <= l1):
            raise ValueError(f"lb_range must be (lo, hi) ints with 0 <= lo <= hi, got {self.lb_range!r}")
        if isinstance(self.max_draws, bool) or not isinstance(self.max_draws, int) or self.max_draws < 1:
            raise ValueError(f"max_draws must be an int >= 1, got {self.max_draws!r}")


def pack(n_obstacles: int, rng: np.random.Generator, config: GeneratorConfig = GeneratorConfig(),
         name: str = "generated") -> Scene | None:
    """One packed draw (no acceptance test): staggered rows, the target deep, its neighbours kept.

    Returns:
      The scene, or None when the lattice has fewer than n_obstacles + 1 spots.
    """
    s = config.shelf
    r = config.radius if config.radius is not None else SIZES_RADIUS.get(n_obstacles, DEFAULT_RADIUS)
    gap_x, gap_y = rng.uniform(*config.gap_x), rng.uniform(*config.gap_y)
    margin = r + 0.003 + config.jitter
    half = 0.5 * s.width - max(margin, HAND_HALF_WIDTH + config.jitter)  # the open hand clears the side walls
    n_col = int(np.floor(2 * half / (2 * r + gap_x))) + 1
    n_row = int(np.floor((s.depth - 2 * margin) / (2 * r + gap_y))) + 1
    xs = np.linspace(-half, half, n_col)  # rows spread evenly: gaps at least the drawn ones
    ys = np.linspace(margin, s.depth - margin, n_row)
    first_long = rng.random() < 0.5  # staggered rows: every other row in the gaps of the one in front
    spots = []
    for k, y in enumerate(ys):
        row = xs if (k % 2 == 0) == first_long else 0.5 * (xs[1:] + xs[:-1])
        spots += [(x, y, k) for x in row]
    spots = np.array(spots)
    if len(spots) < n_obstacles + 1:
        return None
    depth = spots[:, 1] / s.depth
    ok = (depth >= config.target_depth[0] - 1e-9) & (depth <= config.target_depth[1] + 1e-9) \
        & (np.abs(spots[:, 0]) <= config.target_x)
    if not ok.any():
        ok = spots[:, 2] == spots[:, 2].max()
    t = int(rng.choice(np.flatnonzero(ok)))
    d = np.hypot(*(spots[:, :2] - spots[t, :2]).T)
    keep = [i for i in np.argsort(d) if i != t and d[i] <= config.keep_neighbours][:n_obstacles]
    rest = [i for i in range(len(spots)) if i != t and i not in keep]
    pick = keep + [int(i) for i in rng.choice(rest, n_obstacles - len(keep), replace=False)]
    pts = spots[[t] + pick, :2] + rng.uniform(-config.jitter, config.jitter, (n_obstacles + 1, 2))
    weights = np.round(rng.uniform(0.1, 1.0, n_obstacles), 2)
    scene = Scene(pts[1:], weights, pts[0], float(r), s, name)
    return None if scene_problem(scene) else scene


def solvable_closure(oracle, bounds) -> bool:
    """:func:`~jaxclutter.planning.oracle.solvable` asking only what passes the necessary condition
    (the others are unfeasible without asking): whether some order frees the target."""
    n = bounds.n_objects - 1
    mask = 0
    while True:
        rel = frozenset(i for i in range(n) if mask >> i & 1)
        if bounds.necessary(mask, n) and oracle(rel, n):
            return True
        free = [o for o in range(n) if not mask >> o & 1 and bounds.necessary(mask, o) and oracle(rel, o)]
        if not free:
            return False
        for o in free:
            mask |= 1 << o


def generate_scene(n_obstacles: int, seed: int, config: GeneratorConfig = GeneratorConfig(), *,
                   return_info: bool = False):
    """A packed shelf of ``n_obstacles`` bottles that passes the acceptance test (module docstring).

    Args:
      n_obstacles: N_o (e.g. 20 or 30). seed: the draws' seed (and the acceptance oracle's).
      config: :class:`GeneratorConfig`.
      return_info: also return a dict (draws, relaxed optimum by count and by weight, radius).

    Raises:
      ValueError: a bad argument, or no draw accepted within ``config.max_draws``.
    """
    from jaxclutter.planning.bounds import GeometricBounds
    from jaxclutter.planning.oracle import feasibility_oracle
    from jaxclutter.planning.search import relaxed_optimum

    if isinstance(n_obstacles, bool) or not isinstance(n_obstacles, int) or not 1 <= n_obstacles <= 62:
        raise ValueError(f"n_obstacles must be an int in [1, 62], got {n_obstacles!r}")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ValueError(f"seed must be an int >= 0, got {seed!r}")
    if not isinstance(config, GeneratorConfig):
        raise ValueError(f"config must be a GeneratorConfig, got {type(config).__name__}")
    rng = np.random.default_rng([seed, n_obstacles])
    for draw in range(1, config.max_draws + 1):
        scene = pack(n_obstacles, rng, config, name=f"packed_{n_obstacles}_{seed}")
        if scene is None:
            continue
        orc = feasibility_oracle(scene, seed=seed)
        b = GeometricBounds(orc.planner)
        lb = relaxed_optimum(b)
        if not (config.lb_range[0] <= lb <= config.lb_range[1]) or math.isinf(lb):
            continue
        if not solvable_closure(orc, b):
            continue
        if return_info:
            return scene, {"draws": draw, "relaxed_optimum": lb, "relaxed_optimum_weight": relaxed_optimum(b, scene.weights),
                           "radius": scene.radius, "closure_queries": orc.stats["unique_queries"]}
        return scene
    raise ValueError(f"no accepted {n_obstacles}-obstacle shelf in {config.max_draws} draws (seed {seed}); "
                     "widen lb_range or the gaps")
