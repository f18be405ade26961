"""The feasibility oracle the task planner queries (thesis ch. 3.1.1, Fig. 3.2, labels of Eq. 3.3).

``feasibility_oracle(scene)`` returns ``oracle(relocated, obj) -> bool``: can the robot reach and
relocate object ``obj`` (obstacles 0..N_o-1, target N_o) once the objects in ``relocated`` have left
the clutter? One query runs:

1. early rejection: the palm's cross-section must reach some pre-grasp from in front of the shelf
   (a flood fill over a 1 cm grid, a necessary condition, :meth:`HandChecker.reachable_cells`);
2. for each attempt (up to ``budget``, cycling over the object's side grasps whose pre-grasp and grasp
   are collision-free): Cartesian RRT-Connect from the staging pose to the pre-grasp, a straight
   approach to the grasp, shortcut smoothing;
3. the STPIK check of the path (joint limits > self-collision > obstacle avoidance > EE pose);
4. the collision checker's test of the whole arm at every waypoint (CPU MuJoCo, or MJX in batches).

The first attempt that passes is the plan. Each attempt draws from its own generator seeded by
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
from jaxclutter.planning.geometry import jaco2_capsules
from jaxclutter.planning.mjcf import mocap_positions
from jaxclutter.planning.scene import Scene
from jaxclutter.planning.stpik import Geometry, STPIKConfig, side_grasp_rotation, stpik_track

G_U, G_O, G_T = "g_U", "g_O", "g_T"
"""Feasibility labels of Eq. (3.3): unfeasible, feasible obstacle relocation, feasible target relocation."""

HOME_SEED = np.array([2.17, -1.19, -2.27, 0.60, -0.14, -1.85, 0.84])
"""Nominal configuration [rad] from which the staging configuration is solved (elbow up, found once
by IK from random starts for the default shelf)."""


@dataclasses.dataclass(frozen=True)
class Plan:
    """A feasible reach of one object.

    Attributes:
      obj: object index. relocated: objects already relocated. yaw: approach yaw [rad].
      ee: (W, 3) EE states (x, y, yaw) along the path (world frame, grasp height). q: (W, n) joint
      trajectory [rad]. attempt: which attempt succeeded.
    """

    obj: int
    relocated: frozenset
    yaw: float
    ee: np.ndarray
    q: np.ndarray
    attempt: int


class Planner:
    """Motion planner of one scene (host-side state: compiled model, caches)."""

    def __init__(self, scene: Scene, *, checker: str = "mujoco", seed: int = 0, budget: int = 6,
                 cfg: mo.PlannerConfig = mo.PlannerConfig(), stpik: STPIKConfig = STPIKConfig()):
        if checker not in checker_names():
            raise ValueError(f"checker must be one of {checker_names()}, got {checker!r}")
        if not isinstance(budget, int) or budget < 1:
            raise ValueError(f"budget must be a positive int (attempts per query), got {budget!r}")
        self.scene, self.seed, self.budget, self.cfg, self.stpik_cfg = scene, int(seed), budget, cfg, stpik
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
        self._grasp_ok: dict[int, np.ndarray] = {}

    def _home(self) -> np.ndarray:
        """Staging configuration: STPIK from HOME_SEED to the staging pose in the empty shelf."""
        W = 30
        none = np.zeros((1, self.scene.n_objects), bool)
        p = np.broadcast_to(np.array([self.start[0], self.start[1], self.z]), (1, W, 3))
        R = np.broadcast_to(side_grasp_rotation(self.start[2]), (1, W, 3, 3))
        tr = stpik_track(self.robot, self.geo, none, HOME_SEED[None], p, R, self.stpik_cfg)
        if not (tr.pos_err[0, -1] < 1e-3 and tr.joint_ok[0] and tr.min_self[0] > 0):
            raise ValueError("the staging pose in front of this shelf is not reachable from the robot "
                             f"(IK error {tr.pos_err[0, -1]:.3f} m); move the shelf (shelf.front_y)")
        return tr.q[0, -1]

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

    def candidates(self, relocated: frozenset, obj: int) -> list[mo.Grasp]:
        """Grasps whose pre-grasp and grasp poses are free and whose palm can get there (early rejection)."""
        present = self.present(relocated, obj)
        gr = mo.grasp_candidates(self.scene, obj, self.cfg)
        st = np.array([g.pregrasp for g in gr] + [g.grasp for g in gr])
        ok = self.hand.free(st, present)
        ok = ok[:len(gr)] & ok[len(gr):]
        if not ok.any():
            return []
        cells, origin = self.hand.reachable_cells(present, self.cfg.grid)
        ok &= self.hand.palm_cell_reachable(st[:len(gr)], cells, origin, self.cfg.grid)
        return [g for g, k in zip(gr, ok) if k
                and mo.edge_free(self.hand, present, g.pregrasp, g.grasp, self.cfg.resolution)]

    def cartesian_path(self, relocated: frozenset, obj: int, attempt: int, grasps: list[mo.Grasp]) -> np.ndarray | None:
        """EE states (W, 3) staging -> pre-grasp -> grasp of one attempt, or None."""
        g = grasps[attempt % len(grasps)]
        present = self.present(relocated, obj)
        rng = self._rng(relocated, obj, attempt)
        path = mo.rrt_connect(self.hand, present, self.start, g.pregrasp, self.bounds, rng, self.cfg)
        if path is None:
            return None
        path = mo.shortcut(self.hand, present, path, rng, self.cfg)
        return mo.densify(np.vstack([path, g.grasp[None]]), self.cfg.waypoint_step)

    def stpik(self, relocated_obj: list[tuple[frozenset, int]], paths: list[np.ndarray]):
        """STPIK check of many paths in one vectorised call (padded to a common length)."""
        W = max(len(p) for p in paths)
        pp = np.stack([np.vstack([p, np.repeat(p[-1:], W - len(p), 0)]) for p in paths])
        pos = np.concatenate([pp[..., :2], np.full(pp.shape[:2] + (1,), self.z)], -1)
        R = side_grasp_rotation(pp[..., 2])
        present = np.stack([self.present(r, o) for r, o in relocated_obj])
        q0 = np.broadcast_to(self.q_home, (len(paths), len(self.q_home)))
        tr = stpik_track(self.robot, self.geo, present, q0, pos, R, self.stpik_cfg)
        return tr, [len(p) for p in paths]

    def reachable_grasps(self, obj: int) -> np.ndarray:
        """(G,) bool, cached per object: the grasp is kinematically reachable (STPIK along the straight
        staging -> pre-grasp -> grasp path in the empty shelf; independent of the relocated set)."""
        if obj not in self._grasp_ok:
            gr = mo.grasp_candidates(self.scene, obj, self.cfg)
            paths = [mo.densify(np.stack([self.start, g.pregrasp, g.grasp]), self.cfg.waypoint_step) for g in gr]
            rel = frozenset(range(self.scene.n_objects)) - {obj}
            tr, _ = self.stpik([(rel, obj)] * len(paths), paths)
            self._grasp_ok[obj] = tr.ok
        return self._grasp_ok[obj]

    def plan(self, relocated: frozenset, obj: int) -> Plan | None:
        """One query (see the module docstring)."""
        return self.plan_many([(relocated, obj)])[0]

    def plan_many(self, queries: list[tuple[frozenset, int]]) -> list[Plan | None]:
        """Many queries: every attempt's Cartesian path, ONE vectorised STPIK call over all of them,
        then the collision check of the paths that pass (MJX: one batched call; CPU MuJoCo: in attempt
        order, stopping at each query's first collision-free path). The first attempt (in order) that
        passes both is a query's plan, whatever the checker."""
        jobs = []  # (query index, attempt, path)
        for qi, (rel, obj) in enumerate(queries):
            grasps = self.candidates(rel, obj)
            if grasps:
                ok = self.reachable_grasps(obj)
                yaws = {round(g.yaw, 9): k for k, g in enumerate(mo.grasp_candidates(self.scene, obj, self.cfg))}
                grasps = [g for g in grasps if ok[yaws[round(g.yaw, 9)]]]
            if not grasps:
                continue
            seen = []
            for attempt in range(self.budget):
                path = self.cartesian_path(rel, obj, attempt, grasps)
                if path is None or any(len(path) == len(p) and np.array_equal(path, p) for p in seen):
                    continue  # an identical path (e.g. the same straight line) is checked once
                seen.append(path)
                jobs.append((qi, attempt, path))
        out: list[Plan | None] = [None] * len(queries)
        if not jobs:
            return out
        tr, lens = self.stpik([queries[qi] for qi, _, _ in jobs], [p for _, _, p in jobs])
        keep = [k for k in range(len(jobs)) if tr.ok[k]]
        if not keep:
            return out
        if isinstance(self.checker, MjxChecker):
            qs = np.concatenate([np.vstack([tr.q[k, :lens[k] - 1], tr.q[k, -1:]]) for k in keep])
            mocap = np.concatenate([np.broadcast_to(mocap_positions(self.scene, self.present(*queries[jobs[k][0]])),
                                                    (lens[k], self.scene.n_objects, 3)) for k in keep])
            hit = self.checker.collides_batch(qs, mocap)
            ends = np.cumsum([lens[k] for k in keep])
            free = {k: not hit[e - lens[k]:e].any() for k, e in zip(keep, ends)}
        else:
            free = {}
            for k in keep:
                if out[jobs[k][0]] is None:
                    qk = np.vstack([tr.q[k, :lens[k] - 1], tr.q[k, -1:]])
                    free[k] = not self.checker.collides(qk, self.present(*queries[jobs[k][0]])).any()
                    if free[k]:
                        out[jobs[k][0]] = True  # mark found; the Plan is built below
            out = [None] * len(queries)
        for k in keep:
            qi, attempt, path = jobs[k]
            if out[qi] is None and free.get(k, False):
                rel, obj = queries[qi]
                q = tr.q[k, :lens[k]].copy()
                q[-1] = tr.q[k, -1]  # the configuration reached at the end (padding waypoints converge)
                out[qi] = Plan(obj, rel, float(path[-1, 2]), path, q, attempt)
        return out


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
        self._cache: dict[tuple[int, frozenset], Plan | None] = {}
        self._feasible: dict[int, list[tuple[frozenset, Plan]]] = {}  # obj -> feasible (relocated, plan)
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

    def _record(self, key, plan: Plan | None, dt: float) -> None:
        self._cache[key] = plan
        if plan is not None:
            self._feasible.setdefault(key[0], []).append((key[1], plan))
        self.stats["unique_queries"] += 1
        self.stats["feasible"] += plan is not None
        self.stats["time_s"] += dt
        self.stats["query_times"].append(dt)

    def _reuse(self, key, plan: Plan | None) -> Plan | None:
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

    def plan(self, relocated: Iterable[int], obj: int) -> Plan | None:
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
                       stpik: STPIKConfig = STPIKConfig(), monotone: bool = True) -> FeasibilityOracle:
    """The motion planner of ``scene`` as a cached feasibility oracle (see the module docstring).

    Args:
      scene: the shelf scene. checker: whole-arm collision checker, "mujoco" (CPU, default) or "mjx"
        (batched MuJoCo MJX).
      seed: planner seed (answers are deterministic per seed). budget: attempts per query.
      cfg: Cartesian planner settings. stpik: STPIK settings. monotone: reuse cached plans of subsets
        when planning fails (see :class:`FeasibilityOracle`).
    """
    return FeasibilityOracle(Planner(scene, checker=checker, seed=seed, budget=budget, cfg=cfg, stpik=stpik),
                             monotone=monotone)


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
