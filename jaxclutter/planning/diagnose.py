"""Why a shelf has no relocation plan: which objects can never be grasped, what blocks each, deadlocks.

:func:`diagnose` works from the feasibility oracle's answers (host-side):

* the *reachable set* R*: relocate every object that can be grasped, repeatedly (by monotonicity,
  Assumption 2, every object outside R* stays ungraspable whatever is relocated first);
* for each object outside R*: if it can be grasped once every other object is gone, it is blocked by
  *objects*: the ones whose removal from R*'s scene alone unblocks it are named (else the objects
  still standing); two objects that each unblock the other, and neither of which can go first, are a
  *deadlock*;
* an object that cannot be grasped even alone is blocked by *the shelf* (its hand poses hit a wall,
  a board or the ceiling), by *joint limits* (the arm reaches the pose only beyond its limits) or by
  *reach* (the pose is out of the arm's workspace), found by the STPIK on its grasps' straight routes
  with and without the joint limits and MuJoCo's check of the hand in the empty shelf;
* objects the task planner never asked about are listed as never tried.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from jaxclutter.planning.oracle import Planner
from jaxclutter.planning.scene import object_name
from jaxclutter.planning.stpik import stpik_track


@dataclasses.dataclass(frozen=True)
class Blocked:
    """One object that can never be grasped.

    Attributes:
      obj: object index. cause: "objects", "shelf", "joint_limits", "reach", "motion" (its
      approach is feasible but the rest of the step is not) or "budget" (reachable in the empty
      shelf, but no attempt found a path with every other object gone). blockers: objects whose removal
      unblocks it (cause "objects"). detail: one sentence.
    """

    obj: int
    cause: str
    blockers: tuple[int, ...]
    detail: str


@dataclasses.dataclass(frozen=True)
class Diagnosis:
    """The answer of :func:`diagnose`.

    Attributes:
      reachable: R*, the objects that can be relocated in some order. blocked: the others.
      deadlocks: pairs of objects blocking each other. never_tried: objects never queried by the
      task planner. reasons: the findings in words (one sentence each).
    """

    reachable: tuple[int, ...]
    blocked: tuple[Blocked, ...]
    deadlocks: tuple[tuple[int, int], ...]
    never_tried: tuple[int, ...]
    reasons: tuple[str, ...]

    def to_json(self) -> dict:
        return {"reachable": list(self.reachable),
                "blocked": [{"object": b.obj, "cause": b.cause, "blockers": list(b.blockers), "detail": b.detail}
                            for b in self.blocked],
                "deadlocks": [list(d) for d in self.deadlocks], "never_tried": list(self.never_tried)}


def reachable_set(oracle, n_objects: int, target: int) -> frozenset:
    """R*: objects (the target included) relocatable in some order, by repeated relocation of
    everything graspable (the target only counts; relocating it ends a plan)."""
    rel: frozenset = frozenset()
    while True:
        free = frozenset(o for o in range(n_objects) if o not in rel and o != target and oracle(rel, o))
        if not free:
            break
        rel = rel | free
    return rel | ({target} if oracle(rel, target) else frozenset())


def _alone_cause(planner: Planner, obj: int) -> tuple[str, str]:
    """Why ``obj`` cannot be grasped with every other object gone: (cause, detail)."""
    sc = planner.scene
    name = object_name(sc, obj)
    gr = planner.grasps(obj)
    none = np.zeros(sc.n_objects, bool)
    side = [g for g in gr if g.kind == "side"]
    wall_free = [g for g in side if planner.hand.free(np.stack([g.pregrasp, g.grasp]), none).all()]
    if side and not wall_free and not any(g.kind == "top" for g in gr):
        return "shelf", f"{name}: every side grasp puts the hand into a wall of the shelf"
    routes = [(g, planner.nominal_route(g)) for g in gr]
    routes = [(g, r) for g, r in routes if r is not None]
    if not routes:
        return "reach", f"{name}: no grasp route exists (no configuration holds the hand above the shelf)"
    pres = np.zeros((len(routes), sc.n_objects), bool)
    W = max(len(r.p) for _, r in routes)
    P = np.stack([np.vstack([r.p, np.repeat(r.p[-1:], W - len(r.p), 0)]) for _, r in routes])
    R = np.stack([np.concatenate([r.R, np.repeat(r.R[-1:], W - len(r.R), 0)]) for _, r in routes])
    q0 = np.stack([planner.q_home if r.q_prefix is None else r.q_prefix[-1] for _, r in routes])
    tr = stpik_track(planner.robot, planner.geo, pres, q0, P, R, planner.stpik_cfg)
    if tr.ok.any():
        for k in np.flatnonzero(tr.ok):
            q = tr.q[k]
            hit = planner.checker.collides(q, none, stop_early=True)
            if not hit.any():
                return "objects", f"{name}: reachable in the empty shelf"  # only objects were in the way
        return "shelf", f"{name}: the arm hits the shelf on every grasp route (MuJoCo)"
    free_robot = dataclasses.replace(planner.robot, lower=np.full(planner.robot.n, -np.inf),
                                     upper=np.full(planner.robot.n, np.inf))
    cfg = dataclasses.replace(planner.stpik_cfg, tol_track=np.inf)
    tr2 = stpik_track(free_robot, planner.geo, pres, q0, P, R, cfg)
    if np.any(tr2.pos_err[:, -1] <= planner.stpik_cfg.tol_pos):
        return "joint_limits", f"{name}: its grasp poses need joint angles beyond the Jaco²'s limits"
    far = float(np.min(tr2.pos_err[:, -1]))
    return "reach", f"{name}: out of the arm's reach (the closest grasp pose stays {100 * far:.0f} cm away)"


def diagnose(oracle, planner: Planner, *, vetoed: dict | None = None, asked: set | None = None) -> Diagnosis:
    """Why no plan exists (see the module docstring).

    Args:
      oracle: ``oracle(relocated, obj) -> bool`` (with vetoes from failed motions, if any).
      planner: the oracle's motion planner (for the shelf / joint-limit / reach tests).
      vetoed: {(relocated set, obj): reason} of steps whose post-approach motions failed.
      asked: objects the task planner queried (None: all count as tried).
    """
    sc = planner.scene
    n_obj, target = sc.n_objects, sc.n_obstacles
    R = reachable_set(oracle, n_obj, target)
    rest = [o for o in range(n_obj) if o not in R]
    everyone = frozenset(range(n_obj))
    blocked, unlock = [], {}
    motion_failed = {o: why for (s, o), why in (vetoed or {}).items()}
    for o in rest:
        if o in motion_failed:
            blocked.append(Blocked(o, "motion", (), f"{object_name(sc, o)}: graspable, but {motion_failed[o]}"))
        elif oracle(everyone - {o}, o):
            standing = [j for j in rest if j != o and j not in motion_failed]
            keys = [j for j in standing if oracle(R | {j}, o)]
            unlock[o] = keys
            blockers = tuple(keys) if keys else tuple(standing)
            names = [object_name(sc, j) for j in blockers]
            what = ", ".join(names) if len(names) <= 6 else f"{len(names)} objects ({', '.join(names[:6])}, ...)"
            blocked.append(Blocked(o, "objects", blockers,
                                   f"{object_name(sc, o)}: blocked by {what or 'nothing'}" + ("" if keys else " (together)")))
        else:
            cause, detail = _alone_cause(planner, o)
            if cause == "objects":  # the empty shelf lets it through, the planner's attempts did not
                detail = f"{object_name(sc, o)}: no path found within the planner's attempts"
                cause = "budget"
            blocked.append(Blocked(o, cause, (), detail))
    deadlocks = sorted({tuple(sorted((a, b))) for a, ks in unlock.items() for b in ks
                        if a in unlock.get(b, []) and a != b})
    never = tuple(o for o in range(n_obj) if asked is not None and o not in asked)
    reasons = []
    if vetoed:
        fails = [f"{object_name(sc, o)} after {{{', '.join(object_name(sc, j) for j in sorted(s))}}}: {why}"
                 for (s, o), why in vetoed.items()]
        reasons.append(f"the motions after the approach failed in {len(fails)} step(s), each then infeasible for the "
                       "search: " + "; ".join(fails[:4]) + (f"; and {len(fails) - 4} more" if len(fails) > 4 else ""))
    if target in R:
        reasons.append("the target can be reached, but no sequence passed the motion checks")
    for b in blocked:
        if b.obj == target or b.cause != "objects" or not any(b.obj in d for d in deadlocks):
            reasons.append(("the target cannot be grasped: " if b.obj == target else "never graspable: ") + b.detail)
    for a, c in deadlocks:
        reasons.append(f"deadlock: {object_name(sc, a)} cannot be grasped while {object_name(sc, c)} stands, "
                       f"and {object_name(sc, c)} not while {object_name(sc, a)} stands")
    if never:
        reasons.append("never tried: " + ", ".join(object_name(sc, o) for o in never))
    if not reasons:
        reasons.append("no sequence found")
    return Diagnosis(tuple(sorted(R)), tuple(blocked), tuple(deadlocks), never, tuple(reasons))



FRONT_CORRIDOR = 0.10
"""[m] an object is "in front of" another when it is nearer the robot and its centre lies within this
lateral distance (the open hand's half width plus a bottle radius)."""


def grasp_fits(planner: Planner, obj: int, present: np.ndarray) -> bool:
    """Whether some grasp of ``obj`` physically fits: the open hand at the grasp pose (and, for a side
    grasp, at its pre-grasp) clears the ``present`` objects (N_o + 1,) and the walls, from the side or
    from above (top grasps only where the shelf's height allows them). The path there is not asked."""
    for g in planner.grasps(obj):
        if g.kind == "side":
            if planner.hand.free(np.stack([g.pregrasp, g.grasp]), present).all():
                return True
        elif planner.top_fingers_free(g, present):
            return True
    return False


def fit_solvable(planner: Planner) -> bool:
    """The physical criterion for a shelf: the target, and every object in front of it, recursively,
    has a grasp that fits (:func:`grasp_fits`) once the objects in front of it are gone."""
    sc = planner.scene
    xy = sc.positions()
    memo: dict[int, bool] = {}

    def front(o: int) -> list[int]:
        return [j for j in range(sc.n_objects) if j != o and xy[j, 1] < xy[o, 1]
                and abs(xy[j, 0] - xy[o, 0]) < FRONT_CORRIDOR]

    def ok(o: int) -> bool:
        if o not in memo:
            memo[o] = False  # (no cycles: "in front" strictly decreases y)
            present = np.ones(sc.n_objects, bool)
            present[[o] + front(o)] = False
            memo[o] = grasp_fits(planner, o, present) and all(ok(j) for j in front(o))
        return memo[o]

    return ok(sc.n_obstacles)
