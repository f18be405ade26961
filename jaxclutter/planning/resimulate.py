"""Independent re-simulation of a relocation plan (host-side, CPU MuJoCo).

:func:`resimulate` takes only the scene file's content and the plan in its file form (``plan.json``):
it rebuilds the scene, interpolates every segment's samples with a clamped cubic spline (rest to
rest) at its own, finer time step, and replays the plan on a MuJoCo model whose arm is made of each
link mesh's bounding ellipsoid (``data/planning/jaco2_ellipsoids.json``, not the planner's capsules).
The carried object's pose in the hand comes from MuJoCo's own kinematics at the end of the grasp;
torques come from MuJoCo's ``mj_inverse`` on the arm's model (the link inertials, the carried
object's mass at its centre), not from our RNEA. It checks at every sample: no contact deeper than
``COLLISION_TOL`` (the grasped object is left out of the approach and grasp, the released one of the
retreat while the hand is within ``LEAVE_RADIUS`` of where it let go, as in the planner), joint
angles inside their limits, ``|qd| <= Robot.qd_max``, ``|tau| <= Robot.tau_max``, and that every
placed object ends on the place area's surface.
"""

from __future__ import annotations

import numpy as np
from scipy.interpolate import CubicSpline

from jaxclutter import robots
from jaxclutter.planning.collision_check import MotionChecker
from jaxclutter.planning.mjcf import AWAY
from jaxclutter.planning.relocate import CARRY_SEGMENTS
from jaxclutter.planning.scene import Scene

PLACE_TOL = 0.01
"""[m] a placed bottle's bottom ends within this height of the surface (it is let go just above it)."""


def _fine(t: np.ndarray, q: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Samples of the clamped spline through (t, q) every dt: (t, q, qd, qdd)."""
    if len(t) < 2 or t[-1] - t[0] <= 0:
        z = np.zeros_like(q[:1])
        return t[:1], q[:1], z, z
    sp = CubicSpline(t, q, bc_type="clamped")
    k = max(1, int(np.ceil((t[-1] - t[0]) / dt - 1e-9)))
    tf = np.linspace(t[0], t[-1], k + 1)
    return tf, sp(tf), sp(tf, 1), sp(tf, 2)


def resimulate(scene_dict: dict, plan: dict, *, dt: float = 0.01) -> dict:
    """Replays a plan and checks it (see the module docstring).

    Args:
      scene_dict: the scenario file's content (:meth:`Scene.to_dict`). plan: the plan's file form
        (:meth:`~.solve.Plan.to_json`). dt: the re-simulation's time step [s].

    Returns:
      dict: ``ok``, ``problem`` (the first failure in words, "" if none), ``dt``, ``samples``,
      ``geometry``, ``speed_ratio`` / ``torque_ratio`` (largest |qd| / qd_max, |tau| / tau_max),
      ``joint_margin`` [rad], ``place_error`` (largest drop of a placed object [m]).
    """
    scene = Scene.from_dict(scene_dict, source="re-simulation")
    robot = robots.jaco2()
    chk = MotionChecker(scene, robot, links="ellipsoids", timestep=dt)
    s = scene.shelf
    xy = scene.world_xy()
    pos = np.column_stack([xy, np.full(len(xy), s.top_z + 0.5 * s.bottle_height)])
    lo, hi = np.asarray(robot.lower, float), np.asarray(robot.upper, float)
    fin = np.isfinite(lo) & np.isfinite(hi)
    qd_max, tau_max = np.asarray(robot.qd_max, float), np.asarray(robot.tau_max, float)
    masses = scene.masses()
    surface = s.top_z + scene.place_area.z
    out = {"ok": True, "problem": "", "dt": dt, "samples": 0, "geometry": "link-mesh bounding ellipsoids",
           "speed_ratio": 0.0, "torque_ratio": 0.0, "joint_margin": np.inf, "place_error": 0.0}

    def fail(msg: str) -> dict:
        out["ok"], out["problem"] = False, msg
        return out

    for st in plan["steps"]:
        obj = int(st["object"])
        t = np.asarray(st["trajectory"]["t"], float)
        q = np.asarray(st["trajectory"]["q"], float)
        T_ho = None
        for seg in st["segments"]:
            a, b = int(seg["start"]), int(seg["end"])
            tf, qf, qdf, qddf = _fine(t[a:b + 1], q[a:b + 1], dt)
            out["samples"] += len(tf)
            name = seg["name"]
            carry = name in CARRY_SEGMENTS
            if carry and T_ho is None:
                T_obj = np.eye(4)
                T_obj[:3, 3] = pos[obj]
                T_ho = np.linalg.inv(chk.hand_pose(qf[:1])[0]) @ T_obj
            p = pos.copy()
            if name == "retreat":
                hit, what = chk.retreat_collisions(qf, p, obj)
            else:
                p[obj] = AWAY
                hit, what = chk.collisions(qf, p, T_ho if carry else None, stop_early=True)
            where = f"step {st.get('name', obj)}, {name}"
            if hit.any():
                return fail(f"{where}: collision {what[0]} at t = {tf[int(np.argmax(hit))]:.2f} s")
            margin = np.minimum(qf - lo, hi - qf)[:, fin].min()
            out["joint_margin"] = min(out["joint_margin"], float(margin))
            if margin < 0:
                return fail(f"{where}: a joint leaves its range")
            sp = float(np.max(np.abs(qdf) / qd_max))
            out["speed_ratio"] = max(out["speed_ratio"], sp)
            if sp > 1:
                return fail(f"{where}: joint speed {sp:.2f} x its limit")
            tau = chk.inverse(qf, qdf, qddf, float(masses[obj]) if carry else 0.0,
                              T_ho[:3, 3] if carry else None)
            tr = float(np.max(np.abs(tau) / tau_max))
            out["torque_ratio"] = max(out["torque_ratio"], tr)
            if tr > 1:
                return fail(f"{where}: joint torque {tr:.2f} x its limit (mj_inverse)")
            if name == "place":
                c = (chk.hand_pose(qf[-1:])[0] @ T_ho)[:3, 3]
                drop = float(c[2] - 0.5 * s.bottle_height - surface)
                out["place_error"] = max(out["place_error"], abs(drop))
                if abs(drop) > PLACE_TOL:
                    return fail(f"{where}: the object is let go {100 * drop:.1f} cm above the surface")
                pos[obj] = [c[0], c[1], surface + 0.5 * s.bottle_height]
    return out
