"""The motion planner of Fig. 3.2: action-object mapping, Cartesian RRT-Connect, STPIK check.

* Action-object mapping (:func:`grasp_candidates`): an object -> side grasps (Assumption 3) from
  several approach yaws around the front of the shelf, each with a pre-grasp pose ``PREGRASP`` metres
  back along the approach; optionally at several heights and small downward pitches, and top grasps
  (approach straight down from above the clutter) where the shelf's clearance leaves room for the
  vertical hand and wrist (``TOP_HEADROOM``).
* Sampling algorithm (:func:`rrt_connect`): bidirectional RRT-Connect (thesis [99]) for the end
  effector in Cartesian space. Side grasps keep the hand horizontal at the grasp height, so the EE
  state is (x, y, yaw) in the world frame; the hand (palm, fingers, wrist) is checked against the
  bottles still present and the cabinet walls in that plane (:class:`HandChecker`).
* STPIK check (:mod:`jaxclutter.planning.stpik`) of the candidate path, then a collision check of the
  whole arm's joint trajectory by a collision checker (CPU MuJoCo or batched MJX,
  :mod:`~.collision_check`).

Everything here is host-side NumPy; randomness comes from explicit ``np.random.Generator`` objects.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from scipy import ndimage

from jaxclutter.planning.geometry import RobotCapsules, point_segment_2d
from jaxclutter.planning.scene import Scene

PREGRASP = 0.10
"""Distance of the pre-grasp pose behind the grasp along the approach direction [m]."""

STAGING_BACK = 0.06
"""The start (staging) pose: TCP this far in front of the shelf's front edge, at x = 0, yaw = pi/2 [m]."""

YAW_WEIGHT = 0.15
"""Metres per radian of yaw in the RRT's distance metric [m/rad]."""

MARGIN = 0.004
"""Clearance the Cartesian planner keeps between the hand and the bottles / walls [m]."""

TOP_DEPTH = 0.04
"""A top grasp holds the bottle this far below its top (the TCP's depth) [m]."""

TOP_CLEAR = 0.02
"""Height by which the fingertips pass over the bottle tops on a top grasp's way in and out [m]."""

TOP_HEADROOM = 0.45
"""Free height a top grasp needs above the bottle tops: fingertips' margin, the vertical hand, wrist
and the forearm's start (about 0.02 + 0.26 + 0.14 m from the capsule model) [m]."""


_WALL_SAMPLES = np.linspace(0.0, 1.0, 5)[None, None, :, None]
"""Fractions along each hand segment where :meth:`HandChecker.free` tests the walls."""


@dataclasses.dataclass(frozen=True)
class PlannerConfig:
    """Settings of the Cartesian planner.

    Attributes:
      yaws: approach yaw offsets from straight-in (+y) tried for each object [rad].
      rrt_iters: RRT-Connect iterations per attempt. step: tree extension step (metric units) [m].
      resolution: edge collision-check resolution [m]. waypoint_step: spacing of the path handed to
        STPIK [m]. shortcut: shortcut-smoothing tries per path. grid: cell of the reachability grid [m].
      heights: side-grasp heights as fractions of the bottle height (0.5: mid-height).
      pitches: downward tilts of the side-grasp approach [rad] (0: horizontal hand).
      top_yaws: finger orientations of top grasps [rad]; empty: no top grasps (they are also left
        out where the shelf's clearance is below the bottle height + ``TOP_HEADROOM``).
    """

    yaws: tuple[float, ...] = (0.0, 0.35, -0.35, 0.7, -0.7)
    rrt_iters: int = 400
    step: float = 0.04
    resolution: float = 0.01
    waypoint_step: float = 0.05
    shortcut: int = 20
    grid: float = 0.01
    heights: tuple[float, ...] = (0.5,)
    pitches: tuple[float, ...] = (0.0,)
    top_yaws: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        if not self.yaws:
            raise ValueError("yaws must hold at least one approach yaw")
        if not self.heights or any(not 0.15 <= h <= 0.85 for h in self.heights):
            raise ValueError(f"heights must be fractions of the bottle height in [0.15, 0.85], got {self.heights}")
        if not self.pitches or any(not 0.0 <= p <= 0.5 for p in self.pitches):
            raise ValueError(f"pitches must be downward tilts in [0, 0.5] rad, got {self.pitches}")


class HandChecker:
    """Collision test of the horizontal hand at EE states (x, y, yaw) against present bottles and walls.

    The hand's capsules (palm, fingers and the wrist, all rigid with DH frame n when the hand is
    horizontal) become 2-D capsules in the grasp plane: (along0, along1, lateral, radius). With
    ``carried``, a disc of the bottle's radius around the TCP joins them (the object in the hand).
    """

    def __init__(self, scene: Scene, caps: RobotCapsules, d_last: float, carried: bool = False):
        s = scene.shelf
        rows = []
        for c, f in enumerate(caps.frame):
            if f == caps.frame.max():
                rows.append((caps.p0[c, 2], caps.p1[c, 2], caps.p0[c, 1], caps.radius[c]))
            elif f == caps.frame.max() - 1:  # the wrist, on z_{n-1} = z_n, d_last behind the TCP
                rows.append((caps.p0[c, 2] - d_last, caps.p1[c, 2] - d_last, 0.0, caps.radius[c]))
        if carried:  # the object in the hand: a disc around the TCP
            rows.append((0.0, 0.0, 0.0, scene.radius))
        segs = {}
        for r in rows:  # fingers that coincide in the plane are checked once
            segs[(round(r[0], 6), round(r[1], 6), round(r[2], 6))] = max(r[3], segs.get((round(r[0], 6), round(r[1], 6), round(r[2], 6)), 0.0))
        self.seg = np.array([[k[0], k[1], k[2]] for k in segs])
        self.rad = np.array(list(segs.values()))
        self.xy = scene.world_xy()
        self.r_b = scene.radius
        self.half_w = 0.5 * s.width
        self.front = s.front_y
        self.back = s.front_y + s.depth
        hand = [i for i in range(len(caps.names)) if caps.frame[i] == caps.frame.max()]
        widest = max(hand, key=lambda i: caps.radius[i])
        self.palm_center = 0.5 * (caps.p0[widest, 2] + caps.p1[widest, 2])
        self.palm_half = 0.5 * abs(caps.p1[widest, 2] - caps.p0[widest, 2])
        self.palm_r = caps.radius[widest]
        self._r_bottle = self.rad[None, :, None] + self.r_b + MARGIN  # (1, S, 1) clearance to a bottle axis
        self._r_wall = self.rad[None, :, None] + MARGIN

    def segments(self, states: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """2-D end points (K, S, 2) x 2 of the hand's capsules at states (K, 3)."""
        c, s = np.cos(states[:, 2]), np.sin(states[:, 2])
        a = np.stack([c, s], -1)[:, None]
        lat = np.stack([-s, c], -1)[:, None]
        base = states[:, None, :2] + self.seg[None, :, 2:3] * lat
        return base + self.seg[None, :, 0:1] * a, base + self.seg[None, :, 1:2] * a

    def free(self, states: np.ndarray, present: np.ndarray) -> np.ndarray:
        """(K,) bool: the hand at each state (K, 3) clears the present bottles (N_o+1,) and the walls."""
        p0, p1 = self.segments(states)
        ok = np.ones(len(states), bool)
        idx = np.flatnonzero(present)
        if len(idx):
            d = point_segment_2d(self.xy[idx][None, None], p0[:, :, None], p1[:, :, None])
            ok &= np.all(d > self._r_bottle, axis=(1, 2))
        # walls: sample each segment; inside the cabinet's depth, stay off the side and back walls
        pts = p0[:, :, None] + _WALL_SAMPLES * (p1 - p0)[:, :, None]
        r = self._r_wall
        inside = pts[..., 1] > self.front - r
        hit = inside & (np.abs(pts[..., 0]) > self.half_w - r)
        hit |= pts[..., 1] > self.back - r
        return ok & ~hit.any(axis=(1, 2))

    def bottles_hit(self, states: np.ndarray, present: np.ndarray) -> np.ndarray:
        """(N_o+1,) bool: the present bottles (N_o+1,) that the hand meets at some state (K, 3): the
        bottle test of :meth:`free` for each bottle alone, in one call (walls not included)."""
        present, states = np.asarray(present), np.asarray(states, float)
        if present.shape != (len(self.xy),) or present.dtype != bool or states.ndim != 2 or states.shape[1] != 3:
            raise ValueError(f"bottles_hit needs states (K, 3) and present ({len(self.xy)},) bool, got "
                             f"{states.shape} and {present.shape} {present.dtype}")
        out = np.zeros(len(present), bool)
        idx = np.flatnonzero(present)
        if len(idx):
            p0, p1 = self.segments(states)
            d = point_segment_2d(self.xy[idx][None, None], p0[:, :, None], p1[:, :, None])
            out[idx] = np.any(d <= self._r_bottle, axis=(0, 1))
        return out

    def reachable_cells(self, present: np.ndarray, grid: float) -> tuple[np.ndarray, tuple]:
        """Cells a disc of the palm's radius can reach from in front of the shelf (8-connected).

        A necessary condition for any hand path (the palm's cross-section must pass): cells are free
        when their centre is farther than r_palm + r_bottle - grid / sqrt(2) from every present bottle,
        so a continuous disc path always maps to a chain of free cells.

        Returns:
          (mask (nx, ny) bool, (x0, y0)) with cell (i, j) centred at (x0 + i grid, y0 + j grid).
        """
        free, origin = self.free_cells(present, grid)
        lab, _ = ndimage.label(free, structure=np.ones((3, 3), bool))
        start = np.unique(lab[:, 0][lab[:, 0] > 0])
        return np.isin(lab, start) & free, origin

    def free_cells(self, present: np.ndarray, grid: float) -> tuple[np.ndarray, tuple]:
        """The cells of :meth:`reachable_cells` before the flood fill: (free (nx, ny) bool, (x0, y0)).

        Separable over the bottles: a cell is free iff it is free of the walls (``present`` all
        False) and free of each present bottle alone."""
        x0, y0 = -self.half_w, self.front - 0.08
        xs = x0 + grid * np.arange(int(np.ceil(2 * self.half_w / grid)) + 1)
        ys = y0 + grid * np.arange(int(np.ceil((self.back - y0) / grid)) + 1)
        X, Y = np.meshgrid(xs, ys, indexing="ij")
        slack = grid / np.sqrt(2)
        free = np.ones(X.shape, bool)
        for x, y in self.xy[np.flatnonzero(present)]:
            free &= (X - x) ** 2 + (Y - y) ** 2 > (self.palm_r + self.r_b - slack) ** 2
        inside = Y > self.front - self.palm_r + slack
        free &= ~(inside & (np.abs(X) > self.half_w - self.palm_r + slack))
        free &= Y < self.back - self.palm_r + slack
        return free, (x0, y0)

    def palm_cell_reachable(self, states: np.ndarray, cells: np.ndarray, origin: tuple, grid: float) -> np.ndarray:
        """(K,) bool: the palm centre of each state lies in a reachable cell (or in front of the grid)."""
        i, j, front = self.palm_cells(states, cells.shape, origin, grid)
        return front | cells[i, j]

    def palm_cells(self, states: np.ndarray, shape: tuple, origin: tuple, grid: float):
        """The grid cell of the palm centre at each state (K, 3): (i (K,), j (K,), in front of the grid (K,))."""
        c, s = np.cos(states[:, 2]), np.sin(states[:, 2])
        px = states[:, 0] + self.palm_center * c
        py = states[:, 1] + self.palm_center * s
        i = np.clip(np.round((px - origin[0]) / grid).astype(int), 0, shape[0] - 1)
        j = np.round((py - origin[1]) / grid).astype(int)
        front = j < 0
        return i, np.clip(j, 0, shape[1] - 1), front


def metric(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance between EE states (..., 3): Euclidean in (x, y, YAW_WEIGHT * yaw) [m]."""
    d = a - b
    return np.sqrt(d[..., 0] ** 2 + d[..., 1] ** 2 + (YAW_WEIGHT * d[..., 2]) ** 2)


def interpolate(a: np.ndarray, b: np.ndarray, step: float) -> np.ndarray:
    """States from a to b (inclusive) no farther apart than ``step`` in :func:`metric`: (k, 3)."""
    k = max(1, int(np.ceil(float(metric(a, b)) / step)))
    t = np.linspace(0.0, 1.0, k + 1)[:, None]
    return a[None] + t * (b - a)[None]


def edge_free(check: HandChecker, present: np.ndarray, a: np.ndarray, b: np.ndarray, res: float) -> bool:
    """True when the straight EE motion a -> b is collision-free at resolution ``res``."""
    return bool(check.free(interpolate(a, b, res), present).all())


def rrt_connect(check: HandChecker, present: np.ndarray, start: np.ndarray, goal: np.ndarray,
                bounds: np.ndarray, rng: np.random.Generator, cfg: PlannerConfig) -> np.ndarray | None:
    """Bidirectional RRT-Connect in EE space (x, y, yaw) (Kuffner & LaValle, thesis [99]).

    Args:
      check: the hand checker. present: (N_o+1,) bool obstacles to avoid. start, goal: (3,) states.
      bounds: (2, 3) lower/upper state bounds. rng: randomness. cfg: iterations, step, resolution.

    Returns:
      (k, 3) states from start to goal, or None when the iterations run out.
    """
    if edge_free(check, present, start, goal, cfg.resolution):
        return np.stack([start, goal])
    trees = [([start], [-1]), ([goal], [-1])]
    arrays = [np.array([start]), np.array([goal])]

    def extend(t: int, target: np.ndarray) -> tuple[str, int]:
        nodes, parent = trees[t]
        i = int(np.argmin(metric(arrays[t], target)))
        near = arrays[t][i]
        d = float(metric(near, target))
        new = target if d <= cfg.step else near + (target - near) * (cfg.step / d)
        if not edge_free(check, present, near, new, cfg.resolution):
            return "trapped", -1
        nodes.append(new)
        parent.append(i)
        arrays[t] = np.vstack([arrays[t], new[None]])
        return ("reached" if d <= cfg.step else "advanced"), len(nodes) - 1

    def branch(t: int, i: int) -> list[np.ndarray]:
        nodes, parent = trees[t]
        out = []
        while i >= 0:
            out.append(nodes[i])
            i = parent[i]
        return out

    a, b = 0, 1
    for _ in range(cfg.rrt_iters):
        sample = bounds[0] + rng.random(3) * (bounds[1] - bounds[0])
        status, ia = extend(a, sample)
        if status != "trapped":
            target = trees[a][0][ia]
            while True:
                status_b, ib = extend(b, target)
                if status_b != "advanced":
                    break
            if status_b == "reached":
                pa, pb = branch(a, ia), branch(b, ib)
                path = pa[::-1] + pb[1:] if a == 0 else pb[::-1] + pa[1:]
                return np.array(path)
        a, b = b, a
    return None


def shortcut(check: HandChecker, present: np.ndarray, path: np.ndarray, rng: np.random.Generator,
             cfg: PlannerConfig) -> np.ndarray:
    """Random shortcut smoothing: replaces sub-paths by straight collision-free edges."""
    path = list(path)
    for _ in range(cfg.shortcut):
        if len(path) <= 2:
            break
        i, j = sorted(rng.choice(len(path), 2, replace=False))
        if j - i < 2:
            continue
        if edge_free(check, present, path[i], path[j], cfg.resolution):
            path = path[:i + 1] + path[j:]
    return np.array(path)


def densify(path: np.ndarray, step: float) -> np.ndarray:
    """Path with consecutive states at most ``step`` apart (:func:`metric`): (W, 3)."""
    out = [path[0][None]]
    for a, b in zip(path[:-1], path[1:]):
        out.append(interpolate(a, b, step)[1:])
    return np.concatenate(out)


@dataclasses.dataclass(frozen=True)
class Grasp:
    """One grasp of an object.

    Attributes:
      yaw: approach yaw in the world frame [rad] (finger orientation for a top grasp).
      grasp, pregrasp: EE states (x, y, yaw) of the grasp and the pre-grasp [m, m, rad].
      z, z_pre: world TCP heights at the grasp and the pre-grasp [m].
      pitch: downward tilt of the approach [rad] (pi/2 for a top grasp).
      kind: "side" or "top".
    """

    yaw: float
    grasp: np.ndarray
    pregrasp: np.ndarray
    z: float = 0.0
    z_pre: float = 0.0
    pitch: float = 0.0
    kind: str = "side"


def top_grasps_allowed(scene: Scene) -> bool:
    """Whether the shelf's clearance leaves room for a top grasp's vertical hand (``TOP_HEADROOM``)."""
    return scene.shelf.clearance >= scene.shelf.bottle_height + TOP_HEADROOM


def grasp_candidates(scene: Scene, obj: int, cfg: PlannerConfig) -> list[Grasp]:
    """Action-object mapping: the side grasps of object ``obj`` (yaws x heights x pitches), then its
    top grasps (``cfg.top_yaws``) where :func:`top_grasps_allowed`."""
    s = scene.shelf
    xy = scene.world_xy()[obj]
    out = []
    for frac in cfg.heights:
        z = s.top_z + frac * s.bottle_height
        for pitch in cfg.pitches:
            for dpsi in cfg.yaws:
                psi = np.pi / 2 + dpsi
                a = np.array([np.cos(psi), np.sin(psi)])
                g = np.array([xy[0], xy[1], psi])
                pg = np.array([*(xy - PREGRASP * np.cos(pitch) * a), psi])
                out.append(Grasp(float(psi), g, pg, float(z), float(z + PREGRASP * np.sin(pitch)), float(pitch)))
    if cfg.top_yaws and top_grasps_allowed(scene):
        z = s.top_z + s.bottle_height - TOP_DEPTH
        z_over = s.top_z + s.bottle_height + TOP_CLEAR
        for psi in cfg.top_yaws:
            st = np.array([xy[0], xy[1], float(psi)])
            out.append(Grasp(float(psi), st, st.copy(), float(z), float(z_over), float(np.pi / 2), "top"))
    return out


def staging_state(scene: Scene) -> np.ndarray:
    """The start EE state (x, y, yaw): in front of the shelf's centre, pointing into it."""
    return np.array([0.0, scene.shelf.front_y - STAGING_BACK, np.pi / 2])


def state_bounds(scene: Scene) -> np.ndarray:
    """(2, 3) sampling bounds of the EE state: the shelf's width, from the staging line to the back."""
    s = scene.shelf
    return np.array([[-0.5 * s.width, s.front_y - STAGING_BACK - 0.02, np.pi / 2 - 1.1],
                     [0.5 * s.width, s.front_y + s.depth, np.pi / 2 + 1.1]])
