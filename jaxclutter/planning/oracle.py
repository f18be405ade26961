"""The feasibility oracle the task planner queries (thesis ch. 3.1.1, Fig. 3.2, labels of Eq. 3.3).

``feasibility_oracle(scene)`` returns ``oracle(relocated, obj) -> bool``: can the robot reach and
relocate object ``obj`` (obstacles 0..N_o-1, target N_o) once the objects in ``relocated`` have left
the clutter? One query runs:

1. early rejection: the palm's cross-section must reach some pre-grasp from in front of the shelf
   (a flood fill over a 1 cm grid, a necessary condition, :meth:`HandChecker.reachable_cells`);
2. for each attempt (up to ``budget``, cycling over the object's side grasps whose pre-grasp and grasp
   are collision-free): Cartesian RRT-Connect from the staging pose to the pre-grasp, a straight
   approach to the grasp, shortcut smoothing; the height and pitch of the grasp are reached along
   the way. Each top grasp (``PlannerConfig.top_yaws``, where the shelf is tall enough) adds one
   deterministic attempt: a joint-space move to a hand-down configuration in front of the shelf
   (:meth:`Planner.top_home`), over the clutter, straight down;
   before them (``fixed_routes``, default), per side grasp two routes that do not depend on what
   was relocated, checked once per object and cached: the *aligned* approach (sideways in front of the
   shelf until the hand is on the grasp's approach line, then straight in) and the RRT path planned
   with every other object present. Each is tracked (steps 3-4) with every object present except
   the ones its hand path must have gone (its conflicts), a superset of what stands in any query it
   serves, so its verdict holds for every relocated set that contains its conflicts: monotone by
   construction, where the RRT's random paths and the STPIK's reactions to the bottles present are not;
3. the STPIK check of the path (joint limits > self-collision > obstacle avoidance > EE pose);
4. the collision checker's test of the whole arm at every waypoint (CPU MuJoCo, or MJX in batches).

The first attempt that passes is the plan (a cached relocation-independent route first). Each attempt draws from its own generator seeded by
(seed, obj, attempt), so the planner's answers do not depend on the order of queries, and the MJX
checker (which runs all attempts of many queries and checks them in one call) gives the same answers
as the CPU checker. Answers are cached by (obj, relocated set); a failed query reuses a cached plan of
a subset (monotonicity repair, :class:`FeasibilityOracle`).
"""

from __future__ import annotations

import dataclasses
import time
from typing import Iterable

import numpy as np

from jaxclutter import robots
from jaxclutter.planning import motion as mo
from jaxclutter.planning.collision_check import MjxChecker, MujocoChecker, checker_names
from jaxclutter.planning.geometry import dh_frames, jaco2_capsules, segment_segment
from jaxclutter.planning.mjcf import mocap_positions
from jaxclutter.planning.scene import Scene
from jaxclutter.planning.stpik import Geometry, STPIKConfig, grasp_rotation, side_grasp_rotation, stpik_track
from jaxclutter.planning.stpik_jax import CompiledTracker

TRACKERS = ("numpy", "jax")
"""STPIK trackers of the planner (``tracker=``): :func:`~jaxclutter.planning.stpik.stpik_track` (NumPy,
no compilation) or :class:`~jaxclutter.planning.stpik_jax.CompiledTracker` (JAX, float64, compiled
once per waypoint bucket and scene size in a process; the same verdicts)."""

G_U, G_O, G_T = "g_U", "g_O", "g_T"
"""Feasibility labels of Eq. (3.3): unfeasible, feasible obstacle relocation, feasible target relocation."""

TOP_SEEDS = 32
"""IK starts tried for the top grasps' staging configuration (:meth:`Planner.top_home`)."""

TURN_STEP = 0.05
"""Largest EE rotation between two waypoints of a top grasp's route [rad] (the STPIK's tracking)."""

HOME_SEED = np.array([2.17, -1.19, -2.27, 0.60, -0.14, -1.85, 0.84])
"""Nominal configuration [rad] from which the staging configuration is solved (elbow up, found once
by IK from random starts for the default shelf)."""


@dataclasses.dataclass(frozen=True)
class Reach:
    """A feasible reach of one object: staging pose -> pre-grasp -> grasp.

    Attributes:
      obj: object index. relocated: objects already relocated. yaw: approach yaw [rad].
      ee: (W, 3) EE states (x, y, yaw) along the path (world frame). q: (W, n) joint trajectory
      [rad]. attempt: which attempt succeeded. p: (W, 3) TCP positions [m, world]. R: (W, 3, 3) EE
      rotations. pregrasp_index: waypoint of the pre-grasp (approach before it, the grasp motion
      after it). grasp: the :class:`~jaxclutter.planning.motion.Grasp` used.
    """

    obj: int
    relocated: frozenset
    yaw: float
    ee: np.ndarray
    q: np.ndarray
    attempt: int
    p: np.ndarray | None = None
    R: np.ndarray | None = None
    pregrasp_index: int = 0
    grasp: mo.Grasp | None = None


@dataclasses.dataclass(frozen=True)
class Route:
    """A candidate Cartesian path of one attempt: EE states (W, 3) (x, y, yaw), TCP positions (W, 3),
    rotations (W, 3, 3), the pre-grasp's waypoint and the grasp."""

    ee: np.ndarray
    p: np.ndarray
    R: np.ndarray
    pregrasp_index: int
    grasp: mo.Grasp
    q_prefix: np.ndarray | None = None
    """(K, n) joint-space motion from the staging configuration to where tracking starts (top grasps)."""


def slerp_rotations(R0: np.ndarray, R1: np.ndarray, t: np.ndarray) -> np.ndarray:
    """(K, 3, 3) rotations from R0 to R1 (3, 3) at fractions t (K,) along the geodesic."""
    from scipy.spatial.transform import Rotation, Slerp

    return Slerp([0.0, 1.0], Rotation.from_matrix(np.stack([R0, R1])))(np.clip(t, 0.0, 1.0)).as_matrix()


class Planner:
    """Motion planner of one scene (host-side state: compiled model, caches)."""

    def __init__(self, scene: Scene, *, checker: str = "mujoco", seed: int = 0, budget: int = 6,
                 cfg: mo.PlannerConfig = mo.PlannerConfig(), stpik: STPIKConfig = STPIKConfig(),
                 fixed_routes: bool = True, screen=None, tracker: str = "numpy"):
        if tracker not in TRACKERS:
            raise ValueError(f"tracker must be one of {TRACKERS}, got {tracker!r}")
        if checker not in checker_names():
            raise ValueError(f"checker must be one of {checker_names()}, got {checker!r}")
        if isinstance(budget, bool) or not isinstance(budget, int) or budget < 1:
            raise ValueError(f"budget must be a positive int (attempts per query), got {budget!r}")
        self.scene, self.seed, self.budget, self.cfg, self.stpik_cfg = scene, int(seed), budget, cfg, stpik
        self.fixed_routes = bool(fixed_routes)
        self.screen = screen
        """None, or ``screen(planner, relocated, obj, grasps) -> grasps``: the candidate grasps that go on to
        the attempts (RRT, STPIK, MuJoCo) once no relocation-independent route has answered the query
        (e.g. :class:`~jaxclutter.planning.screen.LearnedScreen`); a grasp it drops is never planned."""
        self.attempt_log: list | None = None
        """None, or a list that every checked attempt appends to: (relocated, obj, grasp, passed)."""
        self.track = stpik_track if tracker == "numpy" else CompiledTracker()
        self._fixed: dict[int, list] = {}  # obj -> [(grasp index, route, conflict mask, plan or None / unchecked)]
        self.robot = robots.jaco2()
        self.caps = jaco2_capsules()
        self.checker_name = checker
        self.checker = MujocoChecker(scene, self.robot) if checker == "mujoco" else MjxChecker(scene, self.robot)
        d_last = float(np.asarray(self.robot.d)[-1])
        self.hand = mo.HandChecker(scene, self.caps, d_last)
        s = scene.shelf
        half = 0.5 * s.bottle_height - scene.radius - 0.001
        zc = s.top_z + 0.5 * s.bottle_height
        self.geo = Geometry(self.caps, scene.world_xy(), (zc - half, zc + half), scene.radius, s.top_z, s.front_y)
        self.start = mo.staging_state(scene)
        self.bounds = mo.state_bounds(scene)
        self.z = s.grasp_z
        self.q_home = self._home()
        self._grasps: dict[int, list[mo.Grasp]] = {}
        self._grasp_ok: dict[int, np.ndarray] = {}

    def _home(self) -> np.ndarray:
        """Staging configuration: STPIK from HOME_SEED to the staging pose in the empty shelf (held
        there; if that does not converge, along the straight path from HOME_SEED's own pose)."""
        W = 30
        none = np.zeros((1, self.scene.n_objects), bool)
        goal_p, goal_R = np.array([self.start[0], self.start[1], self.z]), side_grasp_rotation(self.start[2])
        p = np.broadcast_to(goal_p, (1, W, 3))
        R = np.broadcast_to(goal_R, (1, W, 3, 3))
        tr = self.track(self.robot, self.geo, none, HOME_SEED[None], p, R, self.stpik_cfg)
        if not (tr.pos_err[0, -1] < 1e-3 and tr.joint_ok[0] and tr.min_self[0] > 0):
            T0 = dh_frames(self.robot, HOME_SEED)[-1]
            t = np.linspace(0.0, 1.0, W)
            p = (T0[:3, 3] + t[:, None] * (goal_p - T0[:3, 3]))[None]
            R = slerp_rotations(T0[:3, :3], goal_R, t)[None]
            tr = self.track(self.robot, self.geo, none, HOME_SEED[None], p, R, self.stpik_cfg)
        if not (tr.pos_err[0, -1] < 1e-3 and tr.joint_ok[0] and tr.min_self[0] > 0):
            raise ValueError("the staging pose in front of this shelf is not reachable from the robot "
                             f"(IK error {tr.pos_err[0, -1]:.3f} m); move the shelf (shelf.front_y)")
        return tr.q[0, -1]

    def grasps(self, obj: int) -> list[mo.Grasp]:
        """The object's grasp candidates (cached): :func:`~jaxclutter.planning.motion.grasp_candidates`."""
        if obj not in self._grasps:
            self._grasps[obj] = mo.grasp_candidates(self.scene, obj, self.cfg)
        return self._grasps[obj]

    def present(self, relocated: frozenset, obj: int) -> np.ndarray:
        """(N_o+1,) bool objects in the way: not relocated and not the one being grasped."""
        p = np.ones(self.scene.n_objects, bool)
        p[list(relocated)] = False
        p[obj] = False
        return p

    def _rng(self, relocated: frozenset, obj: int, attempt: int) -> np.random.Generator:
        """Per-attempt generator of (seed, obj, attempt): the same samples whatever was relocated, so
        removing obstacles rarely changes the path found (monotonicity, Assumption 2)."""
        return np.random.default_rng([self.seed, self.scene.n_objects, obj, attempt])

    def top_fingers_free(self, g: mo.Grasp, present: np.ndarray, z: float | None = None) -> bool:
        """Whether the hand of a top grasp, pointing down with its TCP at height ``z`` (default the
        grasp's), keeps MARGIN from the present bottles (capsule distances in 3D)."""
        T = np.eye(4)
        T[:3, :3] = grasp_rotation(g.yaw, g.pitch)
        T[:3, 3] = [g.grasp[0], g.grasp[1], g.z if z is None else z]
        hand = self.caps.hand
        a = (T[:3, :3] @ self.caps.p0[hand].T).T + T[:3, 3]
        b = (T[:3, :3] @ self.caps.p1[hand].T).T + T[:3, 3]
        idx = np.flatnonzero(present)
        if not len(idx):
            return True
        z0, z1 = self.geo.bottle_z
        xy = self.scene.world_xy()[idx]
        b0 = np.column_stack([xy, np.full(len(idx), z0)])
        b1 = np.column_stack([xy, np.full(len(idx), z1)])
        d = segment_segment(a[:, None], b[:, None], b0[None], b1[None])[0]
        return bool(np.all(d - self.caps.radius[hand][:, None] - self.scene.radius > mo.MARGIN))

    def candidates(self, relocated: frozenset, obj: int) -> list[mo.Grasp]:
        """Grasps whose pre-grasp and grasp poses are free and whose palm can get there (early rejection)."""
        present = self.present(relocated, obj)
        gr = [g for g in self.grasps(obj) if g.kind == "side"]
        out: list[mo.Grasp] = []
        if gr:
            st = np.array([g.pregrasp for g in gr] + [g.grasp for g in gr])
            ok = self.hand.free(st, present)
            ok = ok[:len(gr)] & ok[len(gr):]
            if ok.any():
                cells, origin = self.hand.reachable_cells(present, self.cfg.grid)
                ok &= self.hand.palm_cell_reachable(st[:len(gr)], cells, origin, self.cfg.grid)
                out = [g for g, k in zip(gr, ok) if k
                       and mo.edge_free(self.hand, present, g.pregrasp, g.grasp, self.cfg.resolution)]
        for g in self.grasps(obj):
            if g.kind == "top" and all(self.top_fingers_free(g, present, z)
                                       for z in np.linspace(g.z, g.z_pre, 4)):
                out.append(g)
        return out

    def side_route(self, states: np.ndarray, g: mo.Grasp) -> Route:
        """Poses of a side grasp's EE path (W, 3) ending staging ... pre-grasp -> grasp: the height goes
        from the staging height to the pre-grasp's and the pitch from 0 to the grasp's along the way
        to the pre-grasp (by path length), then both follow the straight grasp motion."""
        k = int(np.flatnonzero(mo.metric(states, g.pregrasp[None]) < 1e-9)[-1])
        seg = np.r_[0.0, np.cumsum(mo.metric(states[1:], states[:-1]))]
        u = np.clip(seg / max(seg[k], 1e-12), 0.0, 1.0)
        v = np.clip((seg - seg[k]) / max(seg[-1] - seg[k], 1e-12), 0.0, 1.0)
        z = np.where(np.arange(len(states)) <= k, self.z + (g.z_pre - self.z) * u, g.z_pre + (g.z - g.z_pre) * v)
        p = np.column_stack([states[:, :2], z])
        return Route(states, p, grasp_rotation(states[:, 2], g.pitch * u), k, g)

    def top_home(self) -> np.ndarray | None:
        """The configuration (n,) that holds the hand pointing down in front of the shelf's centre at
        the top grasps' pre-grasp height (cached; None if no IK start reaches it within the limits).

        Found by STPIK from TOP_SEEDS seeded starts (each along the straight path from its own pose);
        of the solutions whose straight joint-space move from the staging configuration touches
        nothing (every object in place), the one nearest to the staging configuration is kept."""
        if not hasattr(self, "_top_home"):
            s = self.scene.shelf
            goal_p = np.array([self.start[0], self.start[1], s.top_z + s.bottle_height + mo.TOP_CLEAR])
            goal_R = grasp_rotation(self.start[2], np.pi / 2)
            rng = np.random.default_rng([self.seed, 7])
            lo = np.where(np.isfinite(self.robot.lower), self.robot.lower, -np.pi)
            hi = np.where(np.isfinite(self.robot.upper), self.robot.upper, np.pi)
            seeds = lo + (hi - lo) * rng.uniform(0.1, 0.9, (TOP_SEEDS, len(lo)))
            W = 40
            t = np.linspace(0.0, 1.0, W)
            T0 = dh_frames(self.robot, seeds)[:, -1]
            ps = T0[:, None, :3, 3] + t[None, :, None] * (goal_p - T0[:, None, :3, 3])
            Rs = np.stack([slerp_rotations(T[:3, :3], goal_R, t) for T in T0])
            none = np.zeros((TOP_SEEDS, self.scene.n_objects), bool)
            cfg = dataclasses.replace(self.stpik_cfg, tol_track=np.inf)
            tr = self.track(self.robot, self.geo, none, seeds, ps, Rs, cfg)
            ok = tr.ok & (tr.min_self > 0.01)
            self._top_home = None
            for k in np.argsort(np.abs(tr.q[:, -1] - self.q_home).max(1)):
                if ok[k]:
                    prefix = joint_path(self.q_home, tr.q[k, -1])
                    if not self.checker.collides(prefix, np.ones(self.scene.n_objects, bool)).any():
                        self._top_home = tr.q[k, -1]
                        break
        return self._top_home

    def top_route(self, g: mo.Grasp) -> Route | None:
        """A top grasp's path: a joint-space move from the staging configuration to :meth:`top_home`
        (hand pointing down in front of the shelf), over to the front of the object while the hand
        turns to the grasp's yaw, over the clutter to above the object, then straight down; None if
        there is no :meth:`top_home`."""
        q_top = self.top_home()
        if q_top is None:
            return None
        x0, y0, _ = self.start
        step = self.cfg.waypoint_step
        front = np.array([g.grasp[0], y0, g.z_pre])
        pts = [np.array([x0, y0, g.z_pre]), front, np.array([g.grasp[0], g.grasp[1], g.z_pre]),
               np.array([g.grasp[0], g.grasp[1], g.z])]
        turn = abs((g.yaw - self.start[2] + np.pi) % (2 * np.pi) - np.pi)
        p, k_pre = [pts[0]], 0
        for i, (a, b) in enumerate(zip(pts[:-1], pts[1:])):
            n = max(1, int(np.ceil(np.linalg.norm(b - a) / step)), int(np.ceil(turn / TURN_STEP)) if i == 0 else 1)
            p += [a + (b - a) * t for t in np.linspace(0.0, 1.0, n + 1)[1:]]
            if i == 1:
                k_pre = len(p) - 1
        p = np.array(p)
        R0, R1 = grasp_rotation(self.start[2], g.pitch), grasp_rotation(g.yaw, g.pitch)
        k_front = int(np.argmin(np.linalg.norm(p - front, axis=1)))
        R = slerp_rotations(R0, R1, np.arange(len(p)) / max(k_front, 1))
        ee = np.column_stack([p[:, :2], np.full(len(p), g.yaw)])
        return Route(ee, p, R, k_pre, g, joint_path(self.q_home, q_top))

    def cartesian_path(self, relocated: frozenset, obj: int, attempt: int, grasps: list[mo.Grasp]) -> Route | None:
        """The route of one attempt: side grasps cycle over the attempts (RRT-Connect to the pre-grasp,
        shortcut, straight to the grasp), each top grasp has one attempt of its own (deterministic
        route) after ``budget`` side attempts; None if the attempt finds no path."""
        side = [g for g in grasps if g.kind == "side"]
        if attempt >= self.budget:
            top = [g for g in grasps if g.kind == "top"]
            return self.top_route(top[attempt - self.budget])
        if not side:
            return None
        g = side[attempt % len(side)]
        present = self.present(relocated, obj)
        rng = self._rng(relocated, obj, attempt)
        path = mo.rrt_connect(self.hand, present, self.start, g.pregrasp, self.bounds, rng, self.cfg)
        if path is None:
            return None
        path = mo.shortcut(self.hand, present, path, rng, self.cfg)
        return self.side_route(mo.densify(np.vstack([path, g.grasp[None]]), self.cfg.waypoint_step), g)

    def attempt_grasp(self, attempt: int, grasps: list[mo.Grasp]) -> mo.Grasp:
        """The grasp that attempt ``attempt`` of :meth:`cartesian_path` aims at."""
        if attempt >= self.budget:
            return [g for g in grasps if g.kind == "top"][attempt - self.budget]
        side = [g for g in grasps if g.kind == "side"]
        return side[attempt % len(side)]

    def aligned_route(self, g: mo.Grasp) -> Route:
        """A side grasp's route that does not depend on the clutter: sideways along the staging line in
        front of the shelf to where the grasp's approach line meets it, then straight in along the
        approach to the pre-grasp and the grasp."""
        x0, y0, _ = self.start
        psi = g.pregrasp[2]
        t = (g.pregrasp[1] - y0) / max(np.sin(psi), 1e-6)
        entry = np.array([g.pregrasp[0] - t * np.cos(psi), y0, psi])
        pts = np.stack([self.start, entry, g.pregrasp, g.grasp])
        return self.side_route(mo.densify(pts, self.cfg.waypoint_step), g)

    def full_clutter_route(self, obj: int, g: mo.Grasp, k: int) -> Route | None:
        """The RRT route to side grasp ``k`` (``g``) of ``obj`` planned with every other object present
        (None if none is found)."""
        present = self.present(frozenset(), obj)
        if not self.hand.free(np.stack([g.pregrasp, g.grasp]), present).all():
            return None
        rng = np.random.default_rng([self.seed, self.scene.n_objects, obj, 1000 + k])
        path = mo.rrt_connect(self.hand, present, self.start, g.pregrasp, self.bounds, rng, self.cfg)
        if path is None:
            return None
        path = mo.shortcut(self.hand, present, path, rng, self.cfg)
        return self.side_route(mo.densify(np.vstack([path, g.grasp[None]]), self.cfg.waypoint_step), g)

    def _fixed_routes(self, obj: int) -> list:
        """Per reachable side grasp of ``obj``: its aligned and full-clutter routes with their conflict
        masks (bottles the hand path meets, each alone; routes that meet a wall are left out); cached."""
        if obj not in self._fixed:
            rows = []
            none = np.zeros(self.scene.n_objects, bool)
            ok = self.reachable_grasps(obj)
            for k, g in enumerate(self.grasps(obj)):
                if g.kind != "side" or not ok[k]:
                    continue
                for route in (self.aligned_route(g), self.full_clutter_route(obj, g, k)):
                    if route is None:
                        continue
                    states = mo.densify(route.ee, self.cfg.resolution)
                    if not self.hand.free(states, none).all():
                        continue
                    hit = self.hand.bottles_hit(states, self.present(frozenset(), obj))  # the walls are clear
                    conflict = sum(1 << int(b) for b in np.flatnonzero(hit))
                    rows.append([k, route, conflict, False, None])  # [grasp, route, conflict, checked, q]
            self._fixed[obj] = rows
        return self._fixed[obj]

    def fixed_plan(self, relocated: frozenset, obj: int, grasps: list[mo.Grasp]) -> Reach | None:
        """The first relocation-independent route (module docstring) among the side grasps in ``grasps``
        whose conflicts are all relocated and whose conservative check passes (checked once, cached)."""
        if not self.fixed_routes:
            return None
        rel = sum(1 << i for i in relocated)
        allowed = {id(g) for g in grasps}
        gr = self.grasps(obj)
        rows = [(i, row) for i, row in enumerate(self._fixed_routes(obj))
                if id(gr[row[0]]) in allowed and not row[2] & ~rel]
        unchecked = [row for _, row in rows if not row[3]]
        if unchecked and not any(row[4] is not None for _, row in rows):  # check them in one STPIK call
            envs = []
            for row in unchecked:
                present = self.present(frozenset(), obj)
                present[[b for b in range(self.scene.n_objects) if row[2] >> b & 1]] = False
                envs.append(present)
            tr, lens = self.stpik([(frozenset(), obj)] * len(unchecked), [row[1] for row in unchecked],
                                  present=np.stack(envs))
            for j, row in enumerate(unchecked):
                q = None
                if tr.ok[j]:
                    qq = _with_prefix(row[1], np.vstack([tr.q[j, :lens[j] - 1], tr.q[j, -1:]]))
                    if not self.checker.collides(qq, envs[j]).any():
                        q = qq
                row[3], row[4] = True, q
        for i, row in rows:
            if row[4] is not None:
                n_top = sum(g.kind == "top" for g in grasps)
                return self._reach(relocated, obj, self.budget + n_top + i, row[1], row[4])
        return None

    def stpik(self, relocated_obj: list[tuple[frozenset, int]], paths: list[Route], present: np.ndarray | None = None):
        """STPIK check of many routes in one vectorised call (padded to a common length); the bottles
        present are those of each (relocated, obj), or ``present`` (B, N_o+1) when given."""
        W = max(len(r.p) for r in paths)
        pos = np.stack([np.vstack([r.p, np.repeat(r.p[-1:], W - len(r.p), 0)]) for r in paths])
        R = np.stack([np.concatenate([r.R, np.repeat(r.R[-1:], W - len(r.R), 0)]) for r in paths])
        if present is None:
            present = np.stack([self.present(r, o) for r, o in relocated_obj])
        q0 = np.stack([self.q_home if r.q_prefix is None else r.q_prefix[-1] for r in paths])
        tr = self.track(self.robot, self.geo, present, q0, pos, R, self.stpik_cfg)
        return tr, [len(r.p) for r in paths]

    def nominal_route(self, g: mo.Grasp) -> Route | None:
        """The straight staging -> pre-grasp -> grasp route of a side grasp (the top route for a top grasp)."""
        if g.kind == "top":
            return self.top_route(g)
        return self.side_route(mo.densify(np.stack([self.start, g.pregrasp, g.grasp]), self.cfg.waypoint_step), g)

    def reachable_grasps(self, obj: int) -> np.ndarray:
        """(G,) bool over :meth:`grasps`, cached per object: the grasp is kinematically reachable (STPIK
        along its nominal route in the empty shelf; independent of the relocated set)."""
        if obj not in self._grasp_ok:
            gr = self.grasps(obj)
            paths = [self.nominal_route(g) for g in gr]
            have = [k for k, r in enumerate(paths) if r is not None]
            ok = np.zeros(len(gr), bool)
            if have:
                rel = frozenset(range(self.scene.n_objects)) - {obj}
                tr, _ = self.stpik([(rel, obj)] * len(have), [paths[k] for k in have])
                ok[have] = tr.ok
            self._grasp_ok[obj] = ok
        return self._grasp_ok[obj]

    def plan(self, relocated: frozenset, obj: int) -> Reach | None:
        """One query (see the module docstring)."""
        return self.plan_many([(relocated, obj)])[0]

    def plan_many(self, queries: list[tuple[frozenset, int]]) -> list[Reach | None]:
        """Many queries: every attempt's Cartesian path, ONE vectorised STPIK call over all of them,
        then the collision check of the paths that pass (MJX: one batched call; CPU MuJoCo: in attempt
        order, stopping at each query's first collision-free path). The first attempt (in order) that
        passes both is a query's plan, whatever the checker.

        With the CPU checker each query runs in two rounds: its first attempt alone (RRT, STPIK,
        MuJoCo), and only when that fails the other attempts in one batch, so a query whose first
        attempt passes plans one path instead of ``budget``."""
        out: list[Reach | None] = [None] * len(queries)
        todo = []  # (query index, grasps)
        for qi, (rel, obj) in enumerate(queries):
            grasps = self.candidates(rel, obj)
            if grasps:
                ok = self.reachable_grasps(obj)
                index = {id(g): k for k, g in enumerate(self.grasps(obj))}
                grasps = [g for g in grasps if ok[index[id(g)]]]
            if not grasps:
                continue
            plan = self.fixed_plan(rel, obj, grasps)
            if plan is not None:  # cached, relocation-independent: tried first (numbered after the others)
                out[qi] = plan
                continue
            if self.screen is not None:
                grasps = self.screen(self, rel, obj, grasps)
                if not grasps:
                    continue
            todo.append((qi, grasps))
        def n_attempts(grasps):
            return self.budget + sum(g.kind == "top" for g in grasps)

        if isinstance(self.checker, MjxChecker):  # every attempt of every query in one batch
            self._check(queries, [(qi, g, range(n_attempts(g))) for qi, g in todo], out, [])
            return out
        for qi, grasps in todo:  # CPU: per query, the first attempt, then the others
            seen: list[np.ndarray] = []
            for attempts in (range(1), range(1, n_attempts(grasps))):
                self._check(queries, [(qi, grasps, attempts)], out, seen)
                if out[qi] is not None:
                    break
        return out

    def _check(self, queries, items, out: list, seen: list) -> None:
        """Routes of the given attempts of each (query index, grasps, attempts) item, one STPIK call,
        the collision checks; fills ``out[qi]`` with the first attempt that passes. ``seen``: paths
        already checked for the (single) query of a CPU round (identical paths are checked once)."""
        jobs = []  # (query index, attempt, route)
        for qi, grasps, attempts in items:
            rel, obj = queries[qi]
            mine = seen if len(items) == 1 else []
            for attempt in attempts:
                route = self.cartesian_path(rel, obj, attempt, grasps)
                if route is None and self.attempt_log is not None:
                    self.attempt_log.append((rel, obj, self.attempt_grasp(attempt, grasps), False))
                if route is None or any(len(route.p) == len(p) and np.array_equal(route.p, p) for p in mine):
                    continue  # an identical path (e.g. the same straight line) is checked once
                mine.append(route.p)
                jobs.append((qi, attempt, route))
        if not jobs:
            return
        tr, lens = self.stpik([queries[qi] for qi, _, _ in jobs], [r for _, _, r in jobs])
        keep = [k for k in range(len(jobs)) if tr.ok[k]]
        if self.attempt_log is not None:
            self.attempt_log.extend((*queries[qi], r.grasp, False) for k, (qi, _, r) in enumerate(jobs) if not tr.ok[k])
        if not keep:
            return
        full = {k: _with_prefix(jobs[k][2], np.vstack([tr.q[k, :lens[k] - 1], tr.q[k, -1:]])) for k in keep}
        if isinstance(self.checker, MjxChecker):
            qs = np.concatenate([full[k] for k in keep])
            lens = {k: len(full[k]) for k in keep}
            mocap = np.concatenate([np.broadcast_to(mocap_positions(self.scene, self.present(*queries[jobs[k][0]])),
                                                    (lens[k], self.scene.n_objects, 3)) for k in keep])
            hit = self.checker.collides_batch(qs, mocap)
            ends = np.cumsum([lens[k] for k in keep])
            free = {k: not hit[e - lens[k]:e].any() for k, e in zip(keep, ends)}
        else:
            free, found = {}, set()
            for k in keep:
                if jobs[k][0] not in found:
                    free[k] = not self.checker.collides(full[k], self.present(*queries[jobs[k][0]])).any()
                    if free[k]:
                        found.add(jobs[k][0])
        if self.attempt_log is not None:  # the collision-checked attempts
            self.attempt_log.extend((*queries[jobs[k][0]], jobs[k][2].grasp, bool(free[k])) for k in keep if k in free)
        for k in keep:
            qi, attempt, route = jobs[k]
            if out[qi] is None and free.get(k, False):
                rel, obj = queries[qi]
                out[qi] = self._reach(rel, obj, attempt, route, full[k])

    def _reach(self, rel: frozenset, obj: int, attempt: int, route: Route, q: np.ndarray) -> Reach:
        """The :class:`Reach` of a route whose joint path q (prefix included) passed every check."""
        k0 = 0 if route.q_prefix is None else len(route.q_prefix) - 1
        p, R, ee = route.p, route.R, route.ee
        if k0:
            T = dh_frames(self.robot, route.q_prefix[:-1])[:, -1]
            p = np.vstack([T[:, :3, 3], p])
            R = np.concatenate([T[:, :3, :3], R])
            yaw = np.arctan2(T[:, 1, 2], T[:, 0, 2])
            ee = np.vstack([np.column_stack([T[:, :2, 3], yaw]), ee])
        return Reach(obj, rel, float(route.ee[-1, 2]), ee, q, attempt, p, R, route.pregrasp_index + k0, route.grasp)


def _with_prefix(route: Route, q: np.ndarray) -> np.ndarray:
    """The whole joint path of a route: its joint-space prefix (if any), then the tracked waypoints."""
    return q if route.q_prefix is None else np.vstack([route.q_prefix[:-1], q])


def joint_path(q0: np.ndarray, q1: np.ndarray, step: float = 0.04) -> np.ndarray:
    """(K, n) straight joint-space path from q0 to q1 (both included), at most ``step`` rad per joint apart."""
    k = max(1, int(np.ceil(np.abs(np.asarray(q1) - q0).max() / step)))
    return np.asarray(q0) + np.linspace(0.0, 1.0, k + 1)[:, None] * (np.asarray(q1) - q0)


class FeasibilityOracle:
    """``oracle(relocated, obj) -> bool`` with a cache, statistics, ``many`` and ``plan``.

    Attributes:
      stats: dict with ``raw_queries`` (calls, cached or not), ``unique_queries`` (planned),
        ``feasible`` (unique feasible ones), ``time_s`` (seconds spent planning) and ``query_times``
        (list of per-unique-query seconds; batched queries share their batch's time equally) and
        ``reused_plans`` (answers saved by the monotonicity repair, see ``_reuse``).

    With ``monotone`` (default) a failed query whose object has a cached plan for a subset of the
    relocated set returns that plan: answers are then monotone, but in the rare cases where the
    planner alone is not (``reused_plans > 0``) they depend on which queries came first.
    """

    def __init__(self, planner: Planner, monotone: bool = True):
        self.planner = planner
        self.monotone = monotone
        self.scene = planner.scene
        self._cache: dict[tuple[int, frozenset], Reach | None] = {}
        self._feasible: dict[int, list[tuple[frozenset, Reach]]] = {}  # obj -> feasible (relocated, plan)
        self.stats = {"raw_queries": 0, "unique_queries": 0, "feasible": 0, "time_s": 0.0, "query_times": [],
                      "reused_plans": 0}

    def _key(self, relocated: Iterable[int], obj: int) -> tuple[int, frozenset]:
        n = self.scene.n_objects
        if isinstance(obj, bool) or not isinstance(obj, (int, np.integer)) or not 0 <= obj < n:
            raise ValueError(f"obj must be an object index in [0, {n - 1}], got {obj!r}")
        rel = frozenset(int(i) for i in relocated)
        bad = sorted(i for i in rel if not 0 <= i < n)
        if bad:
            raise ValueError(f"relocated must hold object indices in [0, {n - 1}], got {bad}")
        if int(obj) in rel:
            raise ValueError(f"obj {obj} is already in relocated {sorted(rel)}")
        return int(obj), rel

    def _record(self, key, plan: Reach | None, dt: float) -> None:
        self._cache[key] = plan
        if plan is not None:
            self._feasible.setdefault(key[0], []).append((key[1], plan))
        self.stats["unique_queries"] += 1
        self.stats["feasible"] += plan is not None
        self.stats["time_s"] += dt
        self.stats["query_times"].append(dt)

    def _reuse(self, key, plan: Reach | None) -> Reach | None:
        """Monotonicity repair (Assumption 2): if planning failed but a plan for the same object with a
        subset of this relocated set is cached, that plan stays collision-free here (only obstacles
        were removed), so it is returned. Counted in ``stats["reused_plans"]``."""
        if plan is not None or not self.monotone:
            return plan
        obj, rel = key
        for r, p in self._feasible.get(obj, ()):
            if r < rel:
                self.stats["reused_plans"] += 1
                return dataclasses.replace(p, relocated=rel)
        return None

    def plan(self, relocated: Iterable[int], obj: int) -> Reach | None:
        """The plan reaching ``obj`` after ``relocated`` (None if unfeasible); cached."""
        key = self._key(relocated, obj)
        self.stats["raw_queries"] += 1
        if key not in self._cache:
            t0 = time.perf_counter()
            plan = self._reuse(key, self.planner.plan(key[1], key[0]))
            self._record(key, plan, time.perf_counter() - t0)
        return self._cache[key]

    def __call__(self, relocated: Iterable[int], obj: int) -> bool:
        """Feasibility of relocating ``obj`` once ``relocated`` have left the clutter."""
        return self.plan(relocated, obj) is not None

    def label(self, relocated: Iterable[int], obj: int) -> str:
        """Eq. (3.3): g_U if unfeasible, else g_T for the target and g_O for an obstacle."""
        if not self(relocated, obj):
            return G_U
        return G_T if obj == self.scene.n_obstacles else G_O

    def many(self, queries: Iterable[tuple[Iterable[int], int]]) -> np.ndarray:
        """Answers (Q,) bool for a list of (relocated, obj); uncached ones are planned together
        (one STPIK call and one batched collision call with the MJX checker)."""
        keys = [self._key(r, o) for r, o in queries]
        self.stats["raw_queries"] += len(keys)
        todo = list(dict.fromkeys(k for k in keys if k not in self._cache))
        if todo:
            t0 = time.perf_counter()
            if self.planner.checker_name == "mujoco":
                for k in sorted(todo, key=lambda k: len(k[1])):  # small sets first: their plans can be reused
                    t1 = time.perf_counter()
                    self._record(k, self._reuse(k, self.planner.plan(k[1], k[0])), time.perf_counter() - t1)
            else:
                todo = sorted(todo, key=lambda k: len(k[1]))
                plans = self.planner.plan_many([(k[1], k[0]) for k in todo])
                dt = (time.perf_counter() - t0) / len(todo)
                for k, p in zip(todo, plans):
                    self._record(k, self._reuse(k, p), dt)
        return np.array([self._cache[k] is not None for k in keys], bool)


def feasibility_oracle(scene: Scene, *, checker: str = "mujoco", seed: int = 0, budget: int = 6,
                       cfg: mo.PlannerConfig = mo.PlannerConfig(),
                       stpik: STPIKConfig = STPIKConfig(), monotone: bool = True,
                       fixed_routes: bool = True, screen=None, tracker: str = "numpy") -> FeasibilityOracle:
    """The motion planner of ``scene`` as a cached feasibility oracle (see the module docstring).

    Args:
      scene: the shelf scene. checker: whole-arm collision checker, "mujoco" (CPU, default) or "mjx"
        (batched MuJoCo MJX).
      seed: planner seed (answers are deterministic per seed). budget: attempts per query.
      cfg: Cartesian planner settings. stpik: STPIK settings. monotone: reuse cached plans of subsets
        when planning fails (see :class:`FeasibilityOracle`).
      fixed_routes: first try the routes that do not depend on what was relocated, checked
        conservatively and cached per object (see the module docstring; False: the RRT attempts and
        top grasps only).
      screen: None, or a screen of the candidate grasps before they are planned (:attr:`Planner.screen`,
        e.g. :class:`~jaxclutter.planning.screen.LearnedScreen`): MuJoCo still confirms every answer, so a
        screen can turn a feasible answer into an infeasible one but never the reverse.
      tracker: the STPIK implementation, one of ``TRACKERS`` ("numpy" default, "jax" compiled).
    """
    return FeasibilityOracle(Planner(scene, checker=checker, seed=seed, budget=budget, cfg=cfg, stpik=stpik,
                                     fixed_routes=fixed_routes, screen=screen, tracker=tracker), monotone=monotone)


def solvable(oracle, scene: Scene) -> bool:
    """Whether some relocation order frees the target: by monotonicity (Assumption 2), relocating
    every feasible obstacle repeatedly reaches the largest reachable set."""
    rel: frozenset = frozenset()
    while True:
        if oracle(rel, scene.n_obstacles):
            return True
        free = frozenset(o for o in range(scene.n_obstacles) if o not in rel and oracle(rel, o))
        if not free:
            return False
        rel = rel | free


def random_scene(n_obstacles: int, seed: int, *, max_draws: int = 50, **kwargs) -> Scene:
    """Seeded random scene in which the target starts blocked and a solution exists (CPU oracle).

    Args:
      n_obstacles: N_o. seed: draws come from ``np.random.default_rng(seed)``. max_draws: scenes tried.
      kwargs: passed to :func:`jaxclutter.planning.scene.sample_scene`.
    """
    from jaxclutter.planning.scene import sample_scene

    rng = np.random.default_rng(seed)
    for _ in range(max_draws):
        sc = sample_scene(n_obstacles, rng, name=f"random_{n_obstacles}_{seed}", **kwargs)
        orc = feasibility_oracle(sc, seed=seed, budget=3)
        if not orc(frozenset(), sc.n_obstacles) and solvable(orc, sc):
            return sc
    raise ValueError(f"no blocked, solvable scene with {n_obstacles} obstacles in {max_draws} draws (seed {seed})")
