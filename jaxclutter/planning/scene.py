"""Shelf-clutter scenes of thesis ch. 3 (Fig. 3.5, 3.8, 3.16): a two-shelf cabinet with bottles.

Frames and units. The *scene frame* of a scenario file has x along the shelf's width (0 at its
centre) and y the depth from the front edge of the top shelf towards its back [m]. The *world frame*
is the robot's base frame (DH frame 0 of :func:`jaxclutter.robots.jaco2`): z up, the robot faces +y,
the front edge of the top shelf lies at ``y = shelf.front_y`` and its board's upper face at
``z = shelf.top_z``. Objects are upright bottles of radius ``radius`` (capsules in MuJoCo); object
``i < n_obstacles`` is obstacle i, object ``n_obstacles`` is the target. Relocated objects go to a
*place area* (:class:`PlaceArea`: the bottom board, by default, or a side table) and leave the clutter
(Assumptions 1-3 of ch. 3.1: known scene, relocating one object does not move the others). Heights in
the scene frame (``z``) are measured from the top board's upper face (0 = the board the clutter
stands on; the bottom board is at ``shelf.bottom_z - shelf.top_z``).

Scenario files (``data/scenarios/<name>.json``, read with :func:`load_scenario`, any file with
:meth:`Scene.load`)::

    {"name": "...", "target": {"x": 0.0, "y": 0.27},          # optional "weight" [kg], default 0.5
     "obstacles": [{"x": 0.05, "y": 0.15, "weight": 0.44}, ...],
     "radius": 0.033,                      # optional, bottle radius [m]
     "shelf": {"width": 0.80, ...},        # optional, any subset of :class:`Shelf`'s fields
     "place": {"kind": "bottom_board"}}    # optional, see :class:`PlaceArea`
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any, Callable

import numpy as np

from jaxclutter.utils.data import data_path, read_json
from jaxclutter.utils.io import atomic_write_text

DEFAULT_RADIUS = 0.033
"""Bottle radius [m] (thesis ch. 3.3: bottles of about 6.6 cm diameter)."""

DEFAULT_TARGET_WEIGHT = 0.5
"""Mass of the target when the scenario file gives none [kg] (it only enters the arm's torques)."""

OVERLAP_TOL = 1e-6
"""[m] two bottles may touch, but centres closer than 2 radius - OVERLAP_TOL are refused (the
tolerance only absorbs the rounding of typed coordinates; any real overlap is an error)."""

PLACE_MARGIN = 0.015
"""[m] clearance of a placed bottle from the cabinet's walls."""

HAND_HALF_WIDTH = 0.065
"""[m] half the open hand's width across the approach (fingers' outer faces, plus a margin): default
spots on the bottom board keep it from the side walls."""

BOTTOM_REACH_DEPTH = 0.20
"""[m] deepest default spot on the bottom board, from its front edge: the Jaco²'s wrist stays in front
of the cabinet there (measured with the STPIK for a horizontal hand at mid-bottle height)."""

BOTTOM_HEADROOM = 0.05
"""[m] free height the bottom compartment needs above a placed bottle (the hand lowers it from above its height)."""

_TOP_KEYS = {"name", "target", "obstacles", "radius", "shelf", "place", "comment"}
_OBJ_KEYS = {"x", "y", "weight"}
_OBS_KEYS = {"x", "y", "weight"}
_PLACE_KINDS = ("bottom_board", "side_table")
_PLACE_KEYS = {"kind", "x", "y", "z", "spacing", "thickness"}


@dataclasses.dataclass(frozen=True)
class Shelf:
    """Geometry of the two-shelf cabinet (defaults: a Jaco²-sized cabinet like Fig. 3.16).

    Attributes:
      width: inner width of the top shelf along x [m] (side walls' inner faces at x = +-width/2).
      depth: inner depth along y from the front edge to the back wall's inner face [m].
      clearance: free height above the top board, up to the ceiling board [m].
      front_y: world y of the top shelf's front edge (distance from the robot base) [m].
      top_z: world z of the top board's upper face [m].
      bottom_z: world z of the bottom board's upper face (where relocated objects go) [m].
      board: thickness of boards and walls [m].
      bottle_height: height of every bottle [m].
    """

    width: float = 0.80
    depth: float = 0.35
    clearance: float = 0.32
    front_y: float = 0.55
    top_z: float = 0.12
    bottom_z: float = -0.25
    board: float = 0.02
    bottle_height: float = 0.20

    @property
    def grasp_z(self) -> float:
        """World z of side grasps: half the bottle height above the top board [m]."""
        return self.top_z + 0.5 * self.bottle_height

    def boxes(self) -> list[tuple[str, np.ndarray, np.ndarray]]:
        """The cabinet as boxes: (name, centre (3,) world [m], half sizes (3,) [m])."""
        w, dp, b = self.width, self.depth, self.board
        y0, ytop = self.front_y, self.top_z
        yc = y0 + 0.5 * dp
        ceil = ytop + self.clearance
        hx, hy = 0.5 * w + b, 0.5 * dp + 0.5 * b
        return [
            ("top_board", np.array([0.0, yc + 0.25 * b, ytop - 0.5 * b]), np.array([hx, hy, 0.5 * b])),
            ("ceiling", np.array([0.0, yc + 0.25 * b, ceil + 0.5 * b]), np.array([hx, hy, 0.5 * b])),
            ("bottom_board", np.array([0.0, yc + 0.25 * b, self.bottom_z - 0.5 * b]),
             np.array([hx, hy, 0.5 * b])),
            ("back_wall", np.array([0.0, y0 + dp + 0.5 * b, 0.5 * (self.bottom_z + ceil)]),
             np.array([hx, 0.5 * b, 0.5 * (ceil - self.bottom_z) + b])),
            ("left_wall", np.array([-0.5 * w - 0.5 * b, yc, 0.5 * (self.bottom_z + ceil)]),
             np.array([0.5 * b, 0.5 * dp, 0.5 * (ceil - self.bottom_z) + b])),
            ("right_wall", np.array([0.5 * w + 0.5 * b, yc, 0.5 * (self.bottom_z + ceil)]),
             np.array([0.5 * b, 0.5 * dp, 0.5 * (ceil - self.bottom_z) + b])),
        ]


@dataclasses.dataclass(frozen=True)
class PlaceArea:
    """Where relocated objects are put down: a rectangle of bottle-centre positions on a surface.

    Objects placed here have left the clutter (the task planner's state stays the set of relocated
    objects). Spots are a grid of ``spacing`` over the rectangle (:func:`place_spots`).

    Attributes:
      kind: "bottom_board" (the cabinet's lower board; the default, as in the thesis's experiment
        where the target ends on the bottom shelf) or "side_table" (a free-standing table beside
        the robot, modelled as a box of ``thickness`` under the rectangle).
      x: (lo, hi) scene-frame x of the bottle centres [m].
      y: (lo, hi) scene-frame y (depth from the top shelf's front edge; negative = in front) [m].
      z: height of the surface in the scene frame (from the top board's upper face) [m].
      spacing: centre distance of neighbouring spots [m] (0.10: the open hand between two placed
        bottles clears both).
      thickness: the side table's top plate [m] (unused for the bottom board).
    """

    kind: str = "bottom_board"
    x: tuple[float, float] = (-0.335, 0.335)
    y: tuple[float, float] = (0.06, 0.16)
    z: float = -0.37
    spacing: float = 0.10
    thickness: float = 0.02

    @staticmethod
    def bottom_board(shelf: "Shelf", radius: float = DEFAULT_RADIUS) -> "PlaceArea":
        """The default area: the front of the bottom board, wall margins kept, at most
        BOTTOM_REACH_DEPTH deep."""
        half = 0.5 * shelf.width - max(radius + PLACE_MARGIN, HAND_HALF_WIDTH)
        y0 = radius + PLACE_MARGIN
        return PlaceArea("bottom_board", (-half, half), (y0, max(y0, min(BOTTOM_REACH_DEPTH, shelf.depth - radius - PLACE_MARGIN))),
                         shelf.bottom_z - shelf.top_z)


@dataclasses.dataclass(frozen=True, eq=False)
class Scene:
    """One shelf-clutter scene (host-side description; immutable; compared and hashed by identity).

    Attributes:
      obstacles: (N_o, 2) obstacle centres (x, y) in the scene frame [m].
      weights: (N_o,) obstacle weights in (0, 1] [kg] (the task planner's cost, thesis ch. 3.2).
      target: (2,) target centre (x, y) in the scene frame [m].
      radius: bottle radius [m].
      shelf: the cabinet.
      name: a label.
      place: where relocated objects go; None: :meth:`PlaceArea.bottom_board` of the shelf.
      target_weight: the target's mass [kg] (for the arm's torques; not a planning cost).
    """

    obstacles: np.ndarray
    weights: np.ndarray
    target: np.ndarray
    radius: float = DEFAULT_RADIUS
    shelf: Shelf = Shelf()
    name: str = "scene"
    place: PlaceArea | None = None
    target_weight: float = DEFAULT_TARGET_WEIGHT

    @property
    def place_area(self) -> PlaceArea:
        """The place area (``place``, or the shelf's bottom board)."""
        return self.place if self.place is not None else PlaceArea.bottom_board(self.shelf, self.radius)

    def masses(self) -> np.ndarray:
        """(N_o + 1,) object masses [kg]: the obstacle weights, then the target's."""
        return np.append(self.weights, self.target_weight)

    def to_world(self, p: np.ndarray) -> np.ndarray:
        """World (robot base) coordinates of scene-frame points (..., 3) (x, y from the front edge, z
        from the top board) [m]."""
        p = np.array(p, float)
        p[..., 1] += self.shelf.front_y
        p[..., 2] += self.shelf.top_z
        return p

    def to_scene(self, p: np.ndarray) -> np.ndarray:
        """Scene-frame coordinates of world points (..., 3) [m] (inverse of :meth:`to_world`)."""
        p = np.array(p, float)
        p[..., 1] -= self.shelf.front_y
        p[..., 2] -= self.shelf.top_z
        return p

    @property
    def n_obstacles(self) -> int:
        """N_o; the target's object index is N_o."""
        return int(self.obstacles.shape[0])

    @property
    def n_objects(self) -> int:
        """N_o + 1 (obstacles and the target)."""
        return self.n_obstacles + 1

    @property
    def target_index(self) -> int:
        """Object index of the target (= n_obstacles)."""
        return self.n_obstacles

    def positions(self) -> np.ndarray:
        """(N_o + 1, 2) scene-frame centres, obstacles then the target [m]."""
        return np.vstack([self.obstacles, self.target[None]])

    def world_xy(self) -> np.ndarray:
        """(N_o + 1, 2) world (x, y) of every object centre [m]."""
        p = self.positions().copy()
        p[:, 1] += self.shelf.front_y
        return p

    def to_dict(self) -> dict[str, Any]:
        """The scenario-file form (see the module docstring)."""
        out = {
            "name": self.name,
            "target": {"x": float(self.target[0]), "y": float(self.target[1]), "weight": float(self.target_weight)},
            "obstacles": [{"x": float(x), "y": float(y), "weight": float(w)}
                          for (x, y), w in zip(self.obstacles, self.weights)],
            "radius": float(self.radius),
            "shelf": dataclasses.asdict(self.shelf),
        }
        if self.place is not None:
            pl = self.place
            out["place"] = {"kind": pl.kind, "x": list(pl.x), "y": list(pl.y), "z": pl.z, "spacing": pl.spacing,
                            "thickness": pl.thickness}
        return out

    def save(self, path: str | Path) -> Path:
        """Writes the scenario file atomically; ``Scene.load`` reads it back unchanged."""
        return atomic_write_text(path, json.dumps(self.to_dict(), indent=1) + "\n")

    @staticmethod
    def load(path: str | Path) -> "Scene":
        """Reads and checks a scenario file.

        Raises:
          FileNotFoundError: the file does not exist.
          ValueError: one message naming the file and the first problem (bad JSON, unknown or missing
            fields, weights outside (0, 1], bottles outside the shelf, overlapping a wall or each other).
        """
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"scenario file {path} does not exist")
        try:
            raw = json.loads(path.read_text())
        except json.JSONDecodeError as err:
            raise ValueError(f"scenario file {path} is not valid JSON: {err}") from None
        return Scene.from_dict(raw, source=str(path))

    @staticmethod
    def from_dict(raw: Any, source: str = "scenario") -> "Scene":
        """Builds and checks a scene from the scenario-file form; ValueError names ``source``."""
        def bad(msg: str) -> ValueError:
            return ValueError(f"{source}: {msg}")

        if not isinstance(raw, dict):
            raise bad(f"expected a JSON object, got {type(raw).__name__}")
        unknown = sorted(set(raw) - _TOP_KEYS)
        if unknown:
            raise bad(f"unknown field(s) {unknown}; allowed: {sorted(_TOP_KEYS)}")
        for key in ("target", "obstacles"):
            if key not in raw:
                raise bad(f"missing field {key!r}")
        shelf_raw = raw.get("shelf", {})
        if not isinstance(shelf_raw, dict):
            raise bad(f"'shelf' must be an object, got {type(shelf_raw).__name__}")
        fields = {f.name for f in dataclasses.fields(Shelf)}
        unknown = sorted(set(shelf_raw) - fields)
        if unknown:
            raise bad(f"unknown shelf field(s) {unknown}; allowed: {sorted(fields)}")
        shelf = Shelf(**{k: _number(v, f"shelf.{k}", bad) for k, v in shelf_raw.items()})
        for k in ("width", "depth", "clearance", "board", "bottle_height"):
            if getattr(shelf, k) <= 0:
                raise bad(f"shelf.{k} must be > 0, got {getattr(shelf, k)}")
        radius = _number(raw.get("radius", DEFAULT_RADIUS), "radius", bad)
        if not 0 < radius < 0.5 * min(shelf.width, shelf.depth):
            raise bad(f"radius must be in (0, {0.5 * min(shelf.width, shelf.depth)}) m, got {radius}")
        target = _point(raw["target"], "target", _OBJ_KEYS, bad)
        t_weight = _number(raw["target"].get("weight", DEFAULT_TARGET_WEIGHT), "target.weight", bad)
        if not 0 < t_weight <= 2:
            raise bad(f"target.weight must be in (0, 2] kg, got {t_weight}")
        obs_raw = raw["obstacles"]
        if not isinstance(obs_raw, list):
            raise bad(f"'obstacles' must be a list, got {type(obs_raw).__name__}")
        obstacles, weights = [], []
        for i, o in enumerate(obs_raw):
            obstacles.append(_point(o, f"obstacles[{i}]", _OBS_KEYS, bad))
            if "weight" not in o:
                raise bad(f"obstacles[{i}] has no 'weight'")
            w = _number(o["weight"], f"obstacles[{i}].weight", bad)
            if not 0 < w <= 1:
                raise bad(f"obstacles[{i}].weight must be in (0, 1] kg, got {w}")
            weights.append(w)
        place = _place(raw["place"], shelf, radius, bad) if "place" in raw else None
        low = shelf.top_z - shelf.board - shelf.bottom_z
        if (place is None or place.kind == "bottom_board") and low < shelf.bottle_height + BOTTOM_HEADROOM:
            raise bad(f"shelf.bottom_z: the bottom compartment ({low:.3f} m high) is too low for the bottles (needs "
                      f">= {shelf.bottle_height + BOTTOM_HEADROOM:.3f} m); lower bottom_z or give a side-table place area")
        scene = Scene(np.asarray(obstacles, float).reshape(-1, 2), np.asarray(weights, float),
                      np.asarray(target, float), float(radius), shelf, str(raw.get("name", Path(source).stem)),
                      place, t_weight)
        problem = scene_problem(scene)
        if problem:
            raise bad(problem)
        return scene


def _number(v: Any, name: str, bad: Callable[[str], ValueError]) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not np.isfinite(v):
        raise bad(f"{name} must be a finite number, got {v!r}")
    return float(v)


def _point(o: Any, name: str, keys: set[str], bad: Callable[[str], ValueError]) -> list[float]:
    if not isinstance(o, dict):
        raise bad(f"{name} must be an object with fields {sorted(keys)}, got {o!r}")
    unknown = sorted(set(o) - keys)
    if unknown:
        raise bad(f"{name} has unknown field(s) {unknown}; allowed: {sorted(keys)}")
    for k in ("x", "y"):
        if k not in o:
            raise bad(f"{name} has no {k!r}")
    return [_number(o["x"], f"{name}.x", bad), _number(o["y"], f"{name}.y", bad)]


def _range(v: Any, name: str, bad: Callable[[str], ValueError]) -> tuple[float, float]:
    if not isinstance(v, (list, tuple)) or len(v) != 2:
        raise bad(f"{name} must be [lo, hi] in metres, got {v!r}")
    lo, hi = _number(v[0], f"{name}[0]", bad), _number(v[1], f"{name}[1]", bad)
    if lo > hi:
        raise bad(f"{name} must have lo <= hi, got {[lo, hi]}")
    return lo, hi


def _place(raw: Any, shelf: Shelf, radius: float, bad: Callable[[str], ValueError]) -> PlaceArea:
    """The scenario file's ``place`` object, checked (ValueError names the field)."""
    if not isinstance(raw, dict):
        raise bad(f"'place' must be an object with fields {sorted(_PLACE_KEYS)}, got {raw!r}")
    unknown = sorted(set(raw) - _PLACE_KEYS)
    if unknown:
        raise bad(f"place has unknown field(s) {unknown}; allowed: {sorted(_PLACE_KEYS)}")
    kind = raw.get("kind", "bottom_board")
    if kind not in _PLACE_KINDS:
        raise bad(f"place.kind must be one of {list(_PLACE_KINDS)}, got {kind!r}")
    base = PlaceArea.bottom_board(shelf, radius)
    if kind == "side_table":
        missing = [k for k in ("x", "y", "z") if k not in raw]
        if missing:
            raise bad(f"place (side_table) needs {missing}: the table's x/y range and its height z")
    x = _range(raw["x"], "place.x", bad) if "x" in raw else base.x
    y = _range(raw["y"], "place.y", bad) if "y" in raw else base.y
    z = _number(raw["z"], "place.z", bad) if "z" in raw else base.z
    spacing = _number(raw.get("spacing", base.spacing), "place.spacing", bad)
    thickness = _number(raw.get("thickness", base.thickness), "place.thickness", bad)
    if spacing < 2 * radius:
        raise bad(f"place.spacing must be >= 2 * radius = {2 * radius:.3f} m, got {spacing}")
    if thickness <= 0:
        raise bad(f"place.thickness must be > 0, got {thickness}")
    half = 0.5 * shelf.width
    if kind == "bottom_board":
        if abs(z - base.z) > 1e-9:
            raise bad(f"place.z of the bottom board is fixed by the shelf ({base.z:.3f} m), got {z}")
        if x[0] < -half + radius or x[1] > half - radius or y[0] < radius or y[1] > shelf.depth - radius:
            raise bad(f"place.x/y {list(x)}, {list(y)} leave the bottom board (bottle centres need |x| <= "
                      f"{half - radius:.3f}, {radius:.3f} <= y <= {shelf.depth - radius:.3f})")
    else:
        b = shelf.board
        if x[0] - radius < half + b and x[1] + radius > -half - b and y[1] + radius > 0 and y[0] - radius < shelf.depth + b:
            raise bad(f"place.x/y {list(x)}, {list(y)}: the side table's bottles would stand inside the cabinet")
    return PlaceArea(kind, x, y, z, spacing, thickness)


def place_spots(scene: Scene) -> np.ndarray:
    """(K, 3) scene-frame spots of the place area (bottle centre x, y; z = the surface), farthest from
    the robot base first (so a spot is never behind one already filled on the way in)."""
    pl = scene.place_area

    def axis(lo: float, hi: float) -> np.ndarray:
        k = int(np.floor((hi - lo) / pl.spacing + 1e-9))
        return lo + 0.5 * (hi - lo - k * pl.spacing) + pl.spacing * np.arange(k + 1)

    X, Y = np.meshgrid(axis(*pl.x), axis(*pl.y), indexing="ij")
    spots = np.column_stack([X.ravel(), Y.ravel(), np.full(X.size, pl.z)])
    w = scene.to_world(spots)
    order = np.lexsort((np.abs(w[:, 0]), -np.hypot(w[:, 0], w[:, 1])))
    return spots[order]


def object_name(scene: Scene, i: int) -> str:
    """"O<i+1>" for obstacle i (the thesis numbers obstacles from 1), "T" for the target."""
    return "T" if i == scene.n_obstacles else f"O{i + 1}"


def _label(scene: Scene, i: int) -> str:
    return "target" if i == scene.n_obstacles else f"obstacles[{i}]"


def scene_problem(scene: Scene) -> str | None:
    """The first geometric problem of a scene, naming the object and field, or None: an object
    outside the shelf or overlapping a wall, the target inside an obstacle, two objects overlapping
    (beyond OVERLAP_TOL)."""
    s, r = scene.shelf, scene.radius
    half = 0.5 * s.width
    p = scene.positions()
    for i, (x, y) in enumerate(p):
        name = _label(scene, i)
        if abs(x) >= half:
            return f"{name}.x = {x:.3f} m is outside the shelf (|x| < {half:.3f})"
        if not 0 < y < s.depth:
            return f"{name}.y = {y:.3f} m is outside the shelf (0 < y < {s.depth:.3f})"
        if abs(x) + r > half:
            return (f"{name}.x = {x:.3f} m with radius {r} overlaps a side wall (needs |x| <= {half - r:.3f})")
        if y + r > s.depth or y - r < 0:
            return (f"{name}.y = {y:.3f} m with radius {r} overlaps the back wall or the front edge "
                    f"(needs {r:.3f} <= y <= {s.depth - r:.3f})")
    if len(p) > 1:
        d = np.linalg.norm(p[:, None] - p[None], axis=-1) + 1e9 * np.eye(len(p))
        t = scene.n_obstacles
        if scene.n_obstacles and d[t].min() < r:
            j = int(np.argmin(d[t]))
            return (f"target.x/y ({p[t, 0]:.3f}, {p[t, 1]:.3f}) lies inside obstacles[{j}] at ({p[j, 0]:.3f}, "
                    f"{p[j, 1]:.3f}): centres {d[t, j]:.4f} m apart < radius {r:.4f} m")
        i, j = np.unravel_index(np.argmin(d), d.shape)
        if d[i, j] < 2 * r - OVERLAP_TOL:
            a, b = sorted([int(i), int(j)], key=lambda k: (k == scene.n_obstacles, k))
            return (f"{_label(scene, b)}.x/y ({p[b, 0]:.3f}, {p[b, 1]:.3f}) overlaps {_label(scene, a)} by "
                    f"{1e3 * (2 * r - d[i, j]):.1f} mm: centres {d[i, j]:.4f} m apart < 2 * radius = {2 * r:.4f} m")
    return None


def scenario_names() -> list[str]:
    """Names of the scenario files shipped in ``data/scenarios``."""
    folder = data_path("scenarios")
    return sorted(p.stem for p in folder.glob("*.json"))


def load_scenario(scenario: str | Path) -> Scene:
    """A scene from a bundled scenario name (e.g. "thesis_10", see :func:`scenario_names`) or a path to
    a scenario file (anything ending in ``.json``, or an existing file), checked like :meth:`Scene.load`.

    Raises:
      FileNotFoundError: a ``.json`` path that does not exist.
      ValueError: neither a bundled name nor a file; or the file's first problem (see :meth:`Scene.load`).
    """
    if not isinstance(scenario, (str, Path)):
        raise ValueError(f"scenario must be a bundled name or a path, got {type(scenario).__name__}")
    path = Path(scenario)
    if isinstance(scenario, Path) or path.suffix == ".json" or path.is_file():
        return Scene.load(path)
    if scenario not in scenario_names():
        raise ValueError(f"unknown scenario {scenario!r}: not a bundled name {scenario_names()} "
                         "and not a .json file")
    return Scene.from_dict(read_json("scenarios", f"{scenario}.json"), source=f"data/scenarios/{scenario}.json")


def sample_scene(n_obstacles: int, rng: np.random.Generator, *, radius: float = DEFAULT_RADIUS,
                 shelf: Shelf = Shelf(), clustered: float = 0.6, min_gap: float = 0.02, max_tries: int = 4000,
                 name: str = "random") -> Scene:
    """One random, geometrically valid scene (no feasibility filter; see ``random_scene``).

    The target sits towards the back (depth 60-88 %); a fraction ``clustered`` of the obstacles is
    drawn within 0.22 m of it, the rest uniformly over the shelf; weights uniform in [0.1, 1] kg,
    rounded to 0.01.

    Args:
      n_obstacles: N_o >= 0. rng: NumPy generator (explicit randomness). min_gap: smallest gap
        between two bottles [m].
    """
    if n_obstacles < 0:
        raise ValueError(f"n_obstacles must be >= 0, got {n_obstacles}")
    half = 0.5 * shelf.width - radius - 0.005
    lo_y, hi_y = radius + 0.005, shelf.depth - radius - 0.005
    target = np.array([rng.uniform(-0.5 * half, 0.5 * half), rng.uniform(0.6, 0.88) * shelf.depth])
    target[1] = min(target[1], hi_y)
    pts = [target]
    n_cluster = int(round(clustered * n_obstacles))
    tries = 0
    while len(pts) < n_obstacles + 1:
        tries += 1
        if tries > max_tries:
            raise ValueError(f"could not place {n_obstacles} bottles of radius {radius} m in the shelf")
        if len(pts) - 1 < n_cluster and tries < max_tries // 4:
            ang, rad = rng.uniform(0, 2 * np.pi), rng.uniform(2 * radius + 0.01, 0.16)
            p = target + rad * np.array([np.cos(ang), np.sin(ang)])
        else:
            p = np.array([rng.uniform(-half, half), rng.uniform(lo_y, hi_y)])
        if abs(p[0]) > half or not lo_y <= p[1] <= hi_y:
            continue
        if min(np.linalg.norm(p - q) for q in pts) < 2 * radius + min_gap:
            continue
        pts.append(p)
    obstacles = np.array(pts[1:]).reshape(-1, 2)
    weights = np.round(rng.uniform(0.1, 1.0, n_obstacles), 2)
    return Scene(obstacles, weights, target, radius, shelf, name)


def wall_scene(depth: float = 0.12, spacing: float = 0.13, target_y: float = 0.27) -> Scene:
    """Hand-built scene with a known answer: a row of bottles across the shelf at ``depth``, gaps too
    narrow for the palm, and the target behind it (blocked until the row is relocated)."""
    xs = np.arange(-0.325, 0.33, spacing)
    obstacles = np.column_stack([xs, np.full(len(xs), depth)])
    return Scene(obstacles, np.full(len(xs), 0.5), np.array([0.0, target_y]), name="wall")
