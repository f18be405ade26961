"""``solve``: a complete relocation plan a robot could execute (host-side).

1. *Task sequence*: a registered task planner (:data:`~.planners.TASK_PLANNERS`) on the scene's
   feasibility oracle. "auto" is ``TASK_PLANNERS["auto"]``, the planner that :data:`~.planners.AUTO`
   names ("bounded": the lazy A* over relocated sets with the oracle's geometric bounds and monotone
   inference, :func:`~.search.astar`, which proves the same optimum as the exact lazy search with
   fewer motion-planner queries); :attr:`Plan.planner` and the CLI say which one ran. The oracle asks
   the approach question only (can object i be grasped once the set S is relocated; side grasps at
   several yaws, heights and pitches, and top grasps where the shelf is tall enough). If the reachable
   set R* (:func:`~.diagnose.reachable_set`) does not free the target, no search is run: no order can.
2. *Motions*: for the chosen sequence, every step's grasp, lift, extraction, transport to a free spot
   of the place area, place and retreat (:mod:`~.relocate`), timed within the Jaco²'s speed and
   torque limits and checked by CPU MuJoCo with the carried object attached.
3. *Failure policy*: when a step's post-approach motions fail, its (relocated set, object) counts as
   infeasible for the task planner (a veto on the oracle's answer) and the search resumes from
   scratch with the oracle's cache kept; steps already planned for an unchanged prefix are reused.
   After ``max_replans`` vetoes the scene is reported as having no plan.
4. *Independent check*: the plan is re-simulated from the scene file's content by
   :func:`~.resimulate.resimulate` (finer time step, the link meshes' ellipsoids instead of the
   planner's capsules, torques by MuJoCo's ``mj_inverse``); its verdict is in ``plan.checks``.
5. *Reasons*: without a plan, :func:`~.diagnose.diagnose` says which objects can never be grasped and
   why, the deadlocks and the objects never tried.
"""

from __future__ import annotations

import dataclasses
import time
from typing import Any

import numpy as np

from jaxclutter.planning import motion as mo
from jaxclutter.planning import planners as tp
from jaxclutter.planning.diagnose import Diagnosis, diagnose, reachable_set
from jaxclutter.planning.oracle import FeasibilityOracle, feasibility_oracle
from jaxclutter.planning.relocate import MotionConfig, StepFailure, StepMotion, StepPlanner, World
from jaxclutter.planning.scene import Scene, object_name
from jaxclutter.planning.stpik import STPIKConfig
from jaxclutter.utils.report import Progress, silent

SOLVE_GRASPS = mo.PlannerConfig(yaws=(0.0, 0.35, -0.35, 0.7, -0.7, 1.0, -1.0), heights=(0.5, 0.7),
                                pitches=(0.0, 0.2), top_yaws=(0.0, 1.05, 2.09), waypoint_step=0.025)
"""The grasp set of ``solve``: 7 approach yaws x 2 heights x 2 pitches of side grasps, and three top
grasps (finger orientations 60 degrees apart) where the shelf's clearance allows them; waypoints
2.5 cm apart (5 cm left the STPIK's tracking error above its 3 cm tolerance where the hand turns)."""

SOLVE_STPIK = STPIKConfig(act_obs=0.006)
"""The STPIK of ``solve``: the obstacle task activates 6 mm from a bottle (the oracle's default, 15 mm,
is wider than the 5-10 mm a hand has between bottles packed 1-3 cm apart, where it kept the hand from
grasps that fit; the collision check still confirms every path)."""


@dataclasses.dataclass(frozen=True)
class SolveConfig:
    """Settings of :func:`solve`.

    Attributes:
      grasps: the oracle's Cartesian planner and grasp set. stpik: STPIK settings. motion: the step
      motions (:class:`~.relocate.MotionConfig`). budget: side-grasp attempts per oracle query.
      seed: planner seed. objective: "count" (fewest relocations) or "weight" (least total weight,
      Eq. 3.17). max_replans: vetoes (failed steps) before giving up. resim: run the independent
      re-simulation. resim_dt: its time step [s] (finer than ``motion.dt``).
    """

    grasps: mo.PlannerConfig = SOLVE_GRASPS
    stpik: STPIKConfig = SOLVE_STPIK
    motion: MotionConfig = MotionConfig()
    budget: int = 6
    seed: int = 0
    objective: str = "count"
    max_replans: int = 10
    resim: bool = True
    resim_dt: float = 0.01

    def __post_init__(self) -> None:
        if self.objective not in ("count", "weight"):
            raise ValueError(f"objective must be 'count' or 'weight', got {self.objective!r}")
        if isinstance(self.max_replans, bool) or not isinstance(self.max_replans, int) or self.max_replans < 0:
            raise ValueError(f"max_replans must be an int >= 0, got {self.max_replans!r}")
        if not (isinstance(self.resim_dt, (int, float)) and 0 < self.resim_dt < self.motion.dt):
            raise ValueError(f"resim_dt must be in (0, motion.dt = {self.motion.dt}), got {self.resim_dt!r}")

    @classmethod
    def quick(cls, **changes) -> "SolveConfig":
        """Fewer grasp variants (5 yaws, one height and pitch; top grasps kept) for tests and demos."""
        return cls(**{"grasps": dataclasses.replace(SOLVE_GRASPS, yaws=(0.0, 0.35, -0.35, 0.7, -0.7), heights=(0.5,),
                                                    pitches=(0.0,)), **changes})


@dataclasses.dataclass(frozen=True)
class PlanStep:
    """One step of a plan: relocate ``object`` (``kind`` "relocate") or the target ("target").

    Attributes:
      object: index. kind: "relocate" or "target". place: (3,) scene-frame place of the object's
      bottom centre (x, y; z above the shelf's top board) [m]. motion: the timed motions.
    """

    object: int
    kind: str
    place: np.ndarray
    motion: StepMotion


@dataclasses.dataclass(frozen=True)
class Plan:
    """What :func:`solve` returns.

    Attributes:
      feasible: a plan exists and passed every check. sequence: object indices, the target last.
      steps: the steps. reasons: why there is no plan (empty when feasible). diagnosis: the
      structured reasons (None when feasible). times: seconds per stage ("sequence", "motions",
      "resim", "total"). checks: the planner's and the re-simulation's verdicts. planner: the
      registered task planner used. replans: the vetoed steps, in order. scene: the scene.
      queries: the oracle's unique queries.
    """

    feasible: bool
    sequence: tuple[int, ...]
    steps: tuple[PlanStep, ...]
    reasons: tuple[str, ...]
    diagnosis: Diagnosis | None
    times: dict
    checks: dict
    planner: str
    replans: tuple[dict, ...]
    scene: Scene
    queries: int

    def to_json(self) -> dict[str, Any]:
        """The plan in its file form (``plan.json``, see :func:`~.outputs.write_plan`)."""
        steps = []
        for st in self.steps:
            m = st.motion
            steps.append({
                "object": st.object, "name": object_name(self.scene, st.object), "kind": st.kind,
                "place": {"x": float(st.place[0]), "y": float(st.place[1]), "z": float(st.place[2])},
                "grasp": {"kind": m.grasp.kind, "yaw": float(m.grasp.yaw), "pitch": float(m.grasp.pitch),
                          "z": float(self.scene.to_scene(np.array([0.0, 0.0, m.grasp.z]))[2])},
                "trajectory": {"t": [round(float(t), 4) for t in m.traj.t],
                               "q": [[round(float(v), 5) for v in row] for row in m.traj.q]},
                "segments": [{"name": s.name, "start": s.start, "end": s.end} for s in m.segments],
                "limits": m.limits,
            })
        out = {"feasible": self.feasible, "sequence": list(self.sequence), "steps": steps,
               "reasons": list(self.reasons), "times": self.times, "checks": self.checks,
               "planner": self.planner, "replans": list(self.replans), "oracle_queries": self.queries}
        if self.diagnosis is not None:
            out["diagnosis"] = self.diagnosis.to_json()
        return out


class _Vetoed:
    """The oracle with some (relocated set, object) answers turned to infeasible; records the objects asked."""

    def __init__(self, oracle: FeasibilityOracle):
        self.oracle = oracle
        self.vetoed: dict[tuple[frozenset, int], str] = {}
        self.asked: set[int] = set()

    def __call__(self, relocated, obj) -> bool:
        key = (frozenset(int(i) for i in relocated), int(obj))
        self.asked.add(key[1])
        return key not in self.vetoed and self.oracle(*key)

    def many(self, queries):
        return np.array([self(r, o) for r, o in queries], bool)


def solve(scene: Scene, *, planner: str = "auto", config: SolveConfig = SolveConfig(),
          progress: Progress = silent) -> Plan:
    """A relocation plan for ``scene`` (see the module docstring).

    Args:
      scene: the shelf (e.g. :func:`~.scene.load_scenario`). planner: a name of
        :data:`~.planners.TASK_PLANNERS` ("auto": :data:`~.planners.AUTO`). config: the settings.
      progress: a Progress callback (``progress(stage, done, total)``).

    Returns:
      :class:`Plan` (``feasible`` False with ``reasons`` when there is none).

    Raises:
      ValueError: an unknown planner or a bad config; a scene whose staging pose is out of reach.
    """
    if not isinstance(scene, Scene):
        raise ValueError(f"scene must be a planning.Scene, got {type(scene).__name__}")
    if not isinstance(config, SolveConfig):
        raise ValueError(f"config must be a SolveConfig, got {type(config).__name__}")
    name = tp.resolve(planner)
    plan_fn = tp.task_planner(name)
    t_all = time.perf_counter()
    times = {"sequence": 0.0, "motions": 0.0, "resim": 0.0}
    orc = feasibility_oracle(scene, seed=config.seed, budget=config.budget, cfg=config.grasps, stpik=config.stpik)
    veto = _Vetoed(orc)
    n = scene.n_obstacles
    weights = None if config.objective == "count" else tuple(float(w) for w in scene.weights)
    stepper = StepPlanner(orc.planner, config.motion)
    cache: dict[tuple, tuple[StepMotion, World]] = {}
    replans: list[dict] = []

    def no_plan(reasons=None) -> Plan:
        t0 = time.perf_counter()
        d = diagnose(veto, orc.planner, vetoed=veto.vetoed, asked=veto.asked)
        times["diagnose"] = time.perf_counter() - t0
        times["total"] = time.perf_counter() - t_all
        return Plan(False, (), (), tuple(reasons or d.reasons), d, times, {}, name, tuple(replans), scene,
                    orc.stats["unique_queries"])

    progress("solve: task sequence")
    t0 = time.perf_counter()
    R = reachable_set(veto, scene.n_objects, n)
    times["sequence"] += time.perf_counter() - t0
    if n not in R:
        return no_plan()
    steps: list[PlanStep] = []
    for attempt in range(config.max_replans + 1):
        t0 = time.perf_counter()
        res = plan_fn(veto, n, weights=weights, seed=config.seed)
        times["sequence"] += time.perf_counter() - t0
        if not res.solved:
            return no_plan()
        t0 = time.perf_counter()
        world, steps, failure, t = World(scene), [], None, 0.0
        for k, o in enumerate(res.sequence):
            progress("solve: motions", k, len(res.sequence))
            key = tuple(res.sequence[:k + 1])
            if key in cache:
                motion, world = cache[key]
                world = world.copy()
            else:
                reach = orc.plan(frozenset(res.sequence[:k]), o)
                motion = stepper.plan_step(reach, world, t)
                if isinstance(motion, StepFailure):
                    failure = (frozenset(res.sequence[:k]), o, motion)
                    break
                world = world.copy()
                s = scene.shelf
                world.pos[o] = [motion.place[0], motion.place[1], s.top_z + scene.place_area.z + 0.5 * s.bottle_height]
                world.state[o] = "placed"
                cache[key] = (motion, world.copy())
            place = scene.to_scene(motion.place - [0.0, 0.0, 0.5 * scene.shelf.bottle_height])
            place[2] = scene.place_area.z
            steps.append(PlanStep(o, "target" if o == n else "relocate", place, motion))
            t = float(motion.traj.t[-1])
        times["motions"] += time.perf_counter() - t0
        if failure is None:
            break
        rel, o, why = failure
        veto.vetoed[(rel, o)] = f"{why.segment} failed ({why.reason})"
        replans.append({"relocated": sorted(rel), "object": o, "segment": why.segment, "reason": why.reason})
        progress(f"solve: step {object_name(scene, o)} after {sorted(rel)} failed at {why.segment}; search resumes")
    else:
        return no_plan()
    checks = {"planner": {"collision_free": True, "dt": config.motion.dt,
                          "speed_ratio": max(st.motion.limits["speed"] for st in steps),
                          "torque_ratio": max(st.motion.limits["torque"] for st in steps),
                          "joint_margin": min(st.motion.limits["position"] for st in steps)}}
    plan = Plan(True, tuple(res.sequence), tuple(steps), (), None, times, checks, name, tuple(replans), scene,
                orc.stats["unique_queries"])
    if config.resim:
        from jaxclutter.planning.resimulate import resimulate

        progress("solve: re-simulation")
        t0 = time.perf_counter()
        checks["resim"] = resimulate(scene.to_dict(), plan.to_json(), dt=config.resim_dt)
        times["resim"] = time.perf_counter() - t0
        if not checks["resim"]["ok"]:
            plan = dataclasses.replace(plan, feasible=False,
                                       reasons=("the re-simulation found a problem: " + checks["resim"]["problem"],))
    times["total"] = time.perf_counter() - t_all
    return plan


def solve_and_write(scene: Scene, out, *, planner: str = "auto", config: SolveConfig = SolveConfig(),
                    animation: str = "auto", frames: int = 60,
                    progress: Progress = silent) -> tuple[Plan, dict]:
    """:func:`solve`, then :func:`~.outputs.write_plan` into ``out`` (``jaxclutter planning solve``).

    Returns:
      (the plan, {file name: path}); ``plan.times["files"]`` is the writing time [s].
    """
    from jaxclutter.planning.outputs import write_plan

    plan = solve(scene, planner=planner, config=config, progress=progress)
    progress("solve: writing the plan's files")
    t0 = time.perf_counter()
    files = write_plan(plan, out, animation=animation, frames=frames)
    plan.times["files"] = time.perf_counter() - t0
    return plan, files
