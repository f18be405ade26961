"""The motions of one relocation after the approach: grasp, lift, extraction, transport, place, retreat.

The feasibility oracle plans the approach (staging -> pre-grasp -> grasp, :class:`~.oracle.Reach`);
:func:`plan_step` plans the rest of the step for the world as it is then (the objects still on the
shelf, the ones already placed) and times every motion:

1. *approach* and *grasp*: the oracle's joint path, split at the pre-grasp; the gripper closes during
   a ``hold`` at the grasp;
2. *lift*: straight up by ``lift`` (side grasps) or until the bottle's bottom clears the others' tops
   (top grasps), the object in the hand;
3. *extraction*: back out of the shelf with the object: a side grasp retraces its approach at the
   lifted height, or, where the object in the hand would touch something on that path, a new
   RRT-Connect path of the hand with the object (:class:`~.motion.HandChecker` with ``carried``); a
   top grasp goes back over the clutter;
4. *transport*: to the chosen free spot of the place area (:func:`~.scene.place_spots`, farthest
   first), keeping the grasp's pitch so the bottle stays upright;
5. *place*: lower the object onto the surface; the gripper opens during a ``hold``;
6. *retreat*: back off the object and return to the staging configuration, where the next approach
   starts. While the hand is within ``LEAVE_RADIUS`` of where it let go, the released object is left
   out of its collision checks (the open fingers stand beside it by design, as the approach leaves
   out the object it grasps).

Each Cartesian leg is tracked by the STPIK (joint limits > self-collision > obstacle avoidance > pose)
from where the last one ended, timed within the speed and torque limits (:mod:`~.trajectory`, the
carried object's mass on the last link) and checked by CPU MuJoCo at every sample, the whole arm and
the carried object included (:class:`~.collision_check.MotionChecker`).

Failure policy: if the lift or the extraction fails, the object cannot be taken out after this
approach and the step is infeasible; if transport, place or retreat fail, the next free spot is
tried (up to ``max_spots``), then the step is infeasible. An infeasible step is reported to the task
search as an infeasible (relocated set, object) query, and the search resumes
(:func:`jaxclutter.planning.solve`).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from jaxclutter.planning import motion as mo
from jaxclutter.planning import trajectory as tj
from jaxclutter.planning.collision_check import MotionChecker
from jaxclutter.planning.geometry import dh_frames
from jaxclutter.planning.mjcf import AWAY
from jaxclutter.planning.oracle import Planner, Reach, joint_path, slerp_rotations
from jaxclutter.planning.scene import place_spots
from jaxclutter.planning.stpik import Geometry, grasp_rotation, stpik_track

SEGMENTS = ("approach", "grasp", "lift", "extraction", "transport", "place", "retreat")
"""The motions of every step, in order."""

PLACE_GAP = 0.005
"""[m] height above the surface at which a placed object is let go (more than the STPIK's final pose
tolerance, so the object never reaches into the surface)."""

SWING_CLEAR = 0.15
"""[m] a joint-space swing to a side table starts this far above the shelf's exit and ends this far
above the place (straight up before, straight down after)."""

CARRY_SEGMENTS = ("lift", "extraction", "transport", "place")
"""Segments during which the object is in the hand (its mass on the last link, its geometry checked)."""


@dataclasses.dataclass(frozen=True)
class MotionConfig:
    """Settings of the step motions.

    Attributes:
      lift: height a side-grasped object is lifted off the board before extraction [m].
      dt: the planner's sample step: trajectories are checked (collisions, limits) every dt [s].
      v_frac: fraction of ``Robot.qd_max`` the timing allows. tau_frac: fraction of ``Robot.tau_max``.
      hold: time the arm rests while the gripper closes or opens [s].
      step: spacing of the Cartesian waypoints handed to the STPIK [m].
      max_spots: free spots tried per step before it counts as infeasible.
      tol_pos, tol_ori: final pose tolerance of a leg's STPIK tracking [m, rad] (looser than the
        grasp's: a leg ends where the next one starts, wherever it is).
    """

    lift: float = 0.02
    dt: float = 0.04
    v_frac: float = 0.8
    tau_frac: float = 1.0
    hold: float = 0.5
    step: float = 0.02
    max_spots: int = 3
    tol_pos: float = 0.008
    tol_ori: float = 0.06

    def __post_init__(self) -> None:
        for name in ("lift", "dt", "v_frac", "tau_frac", "hold", "step", "tol_pos", "tol_ori"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and np.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be a finite number > 0, got {v!r}")
        if self.v_frac > 1 or self.tau_frac > 1:
            raise ValueError(f"v_frac and tau_frac must be <= 1, got {self.v_frac}, {self.tau_frac}")
        if isinstance(self.max_spots, bool) or not isinstance(self.max_spots, int) or self.max_spots < 1:
            raise ValueError(f"max_spots must be an int >= 1, got {self.max_spots!r}")


@dataclasses.dataclass(frozen=True)
class Segment:
    """One motion of a step: samples [start, end] (inclusive) of the step's trajectory."""

    name: str
    start: int
    end: int


@dataclasses.dataclass(frozen=True)
class StepMotion:
    """The timed motions of one step.

    Attributes:
      obj: object index. traj: the step's samples (t from the step's start time). tau: (K, n) our
      RNEA torques [N m]. segments: the motions (:data:`SEGMENTS`). place: (3,) world position of the
      placed bottle's centre [m]. spot: (3,) the scene-frame spot (x, y, surface z) [m].
      T_hand_obj: (4, 4) the object's pose in the last DH frame while carried. payload: (10,) its
      inertial parameters on the last link. grasp: the grasp. carried_path: (K, 3) the object's
      centre at each sample [m, world]. limits: :func:`~.trajectory.limit_ratios` of the whole step.
    """

    obj: int
    traj: tj.Timed
    tau: np.ndarray
    segments: tuple[Segment, ...]
    place: np.ndarray
    spot: np.ndarray
    T_hand_obj: np.ndarray
    payload: np.ndarray
    grasp: mo.Grasp
    carried_path: np.ndarray
    limits: dict


@dataclasses.dataclass(frozen=True)
class StepFailure:
    """Why a step could not be planned: the segment and what failed there."""

    obj: int
    segment: str
    reason: str


class World:
    """Where every object is: (N_o + 1, 3) world centres and a state per object ("shelf", "placed")."""

    def __init__(self, scene):
        s = scene.shelf
        xy = scene.world_xy()
        self.pos = np.column_stack([xy, np.full(len(xy), s.top_z + 0.5 * s.bottle_height)])
        self.state = ["shelf"] * scene.n_objects

    def copy(self) -> "World":
        w = World.__new__(World)
        w.pos, w.state = self.pos.copy(), list(self.state)
        return w

    def positions(self, absent: tuple[int, ...] = ()) -> np.ndarray:
        """Mocap positions with the ``absent`` objects moved away."""
        p = self.pos.copy()
        p[list(absent)] = AWAY
        return p


class StepPlanner:
    """Plans and times the motions of steps (host-side; one per scene and oracle planner)."""

    def __init__(self, planner: Planner, config: MotionConfig, checker: MotionChecker | None = None):
        self.P = planner
        self.scene = planner.scene
        self.robot = planner.robot
        self.cfg = config
        self.checker = checker or MotionChecker(self.scene, self.robot)
        self.hand_carry = mo.HandChecker(self.scene, planner.caps, float(np.asarray(self.robot.d)[-1]), carried=True)
        self.spots = place_spots(self.scene)
        self.stpik_cfg = dataclasses.replace(planner.stpik_cfg, tol_pos=config.tol_pos, tol_ori=config.tol_ori)
        s = self.scene.shelf
        self.half = 0.5 * s.bottle_height - self.scene.radius - 0.001

    # --- geometry -------------------------------------------------------------------------------

    def _geometry(self, world: World, exclude: int, floor: str) -> tuple[Geometry, np.ndarray]:
        """STPIK geometry of the objects in ``world`` but ``exclude`` and the floor ("shelf": the top
        board; "place": the place area's surface)."""
        s, sc = self.scene.shelf, self.scene
        z = np.column_stack([world.pos[:, 2] - self.half, world.pos[:, 2] + self.half])
        present = np.ones(sc.n_objects, bool)
        present[exclude] = False
        if floor == "shelf":
            geo = Geometry(self.P.caps, world.pos[:, :2], z, sc.radius, s.top_z, s.front_y)
        else:
            pl = sc.place_area
            surf = s.top_z + pl.z
            if pl.kind == "bottom_board":
                xy = (-0.5 * s.width, 0.5 * s.width, s.front_y, s.front_y + s.depth)
            else:
                lo, hi = sc.to_world(np.array([[pl.x[0], pl.y[0], 0.0], [pl.x[1], pl.y[1], 0.0]]))[:, :2]
                xy = (lo[0] - sc.radius, hi[0] + sc.radius, lo[1] - sc.radius, hi[1] + sc.radius)
            geo = Geometry(self.P.caps, world.pos[:, :2], z, sc.radius, surf, s.front_y, xy)
        return geo, present

    def _line(self, pts: list[np.ndarray], R0: np.ndarray, R1: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Waypoints along the polyline ``pts`` (at most ``cfg.step`` apart, more where the hand turns)
        with rotations from R0 to R1 over the whole way."""
        from scipy.spatial.transform import Rotation

        turn = float(np.linalg.norm(Rotation.from_matrix(R0.T @ R1).as_rotvec()))
        total = sum(np.linalg.norm(b - a) for a, b in zip(pts[:-1], pts[1:]))
        out = [pts[0]]
        for a, b in zip(pts[:-1], pts[1:]):
            L = np.linalg.norm(b - a)
            n = max(1, int(np.ceil(L / self.cfg.step)), int(np.ceil(turn * L / max(total, 1e-9) / 0.05)))
            out += [a + (b - a) * t for t in np.linspace(0.0, 1.0, n + 1)[1:]]
        p = np.array(out)
        d = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))]
        R = slerp_rotations(R0, R1, d / max(d[-1], 1e-12)) if turn > 1e-9 else np.repeat(R0[None], len(p), 0)
        return p, R

    def _densify(self, p: np.ndarray, R: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Waypoints (p (W, 3), R (W, 3, 3)) refined to at most ``cfg.step`` apart (rotations by slerp)."""
        P, Q = [p[:1]], [R[:1]]
        for k in range(len(p) - 1):
            n = max(1, int(np.ceil(np.linalg.norm(p[k + 1] - p[k]) / self.cfg.step)))
            t = np.linspace(0.0, 1.0, n + 1)[1:]
            P.append(p[k] + t[:, None] * (p[k + 1] - p[k]))
            Q.append(slerp_rotations(R[k], R[k + 1], t))
        return np.concatenate(P), np.concatenate(Q)

    def _track(self, q0: np.ndarray, p: np.ndarray, R: np.ndarray, geo: Geometry, present: np.ndarray) -> np.ndarray | None:
        """STPIK along (p, R) from q0: the joint path (W + 1, n) starting at q0, or None if a check fails."""
        tr = stpik_track(self.robot, geo, present[None], q0[None], p[None], R[None], self.stpik_cfg)
        if not tr.ok[0]:
            return None
        return np.vstack([q0[None], tr.q[0]])

    # --- legs -----------------------------------------------------------------------------------

    def _lift_and_extract(self, reach: Reach, world: World) -> tuple[list, str | None]:
        """(lift, extraction) joint paths from the grasp, or a failure."""
        g = reach.grasp
        qg = reach.q[-1]
        s = self.scene.shelf
        geo, present = self._geometry(world, reach.obj, "shelf")
        T = dh_frames(self.robot, qg)[-1]
        pG, RG = T[:3, 3], T[:3, :3]
        rise = self.cfg.lift if g.kind == "side" else s.bottle_height + mo.TOP_CLEAR
        p, R = self._line([pG, pG + [0.0, 0.0, rise]], RG, RG)
        q_lift = self._track(qg, p, R, geo, present)
        if q_lift is None:
            return [], "lift: the STPIK cannot raise the hand (joint limits, self-collision or the shelf)"
        if g.kind == "side":
            states = reach.ee[::-1]
            on_shelf = present & np.array([st == "shelf" for st in world.state])  # the hand's plane
            if not all(mo.edge_free(self.hand_carry, on_shelf, a, b, self.P.cfg.resolution)
                       for a, b in zip(states[:-1], states[1:])):
                rng = np.random.default_rng([self.P.seed, reach.obj, 99])
                path = mo.rrt_connect(self.hand_carry, on_shelf, reach.ee[-1], self.P.start, self.P.bounds, rng, self.P.cfg)
                if path is None:
                    return [], "extraction: no path out of the shelf for the hand with the object"
                states = mo.densify(mo.shortcut(self.hand_carry, on_shelf, path, rng, self.P.cfg), self.P.cfg.waypoint_step)
                z = np.full(len(states), pG[2] + rise)
            else:
                z = reach.p[::-1, 2] + rise
            pts, Rs = self._densify(np.column_stack([states[:, :2], z]), grasp_rotation(states[:, 2], g.pitch))
        else:
            top = pG[2] + rise
            x0, y0, _ = self.P.start
            pts, Rs = self._line([pG + [0.0, 0.0, rise], np.array([pG[0], y0, top]), np.array([x0, y0, top])], RG, RG)
        q_ext = self._track(q_lift[-1], pts, Rs, geo, present)
        if q_ext is None:
            return [], "extraction: the STPIK cannot follow the way out with the object"
        return [q_lift, q_ext], None

    def _transport_place_retreat(self, q_exit: np.ndarray, g: mo.Grasp, world: World, obj: int,
                                 spot: np.ndarray, T_hand_obj: np.ndarray) -> tuple[list, np.ndarray | None, str | None]:
        """(transport, place, retreat) joint paths to a spot and back to the staging configuration."""
        sc, s = self.scene, self.scene.shelf
        pl = sc.place_area
        geo, present = self._geometry(world, obj, "place")
        T = dh_frames(self.robot, q_exit)[-1]
        pE, RE = T[:3, 3], T[:3, :3]
        spot_w = sc.to_world(spot)
        lift = self.cfg.lift if g.kind == "side" else mo.TOP_CLEAR
        x0, y0, z0 = self.P.start[0], self.P.start[1], self.P.z
        if pl.kind == "bottom_board":
            yaw = np.pi / 2
        else:
            yaw = float(np.arctan2(spot_w[1], spot_w[0])) if g.kind == "side" else g.yaw
        R_place = grasp_rotation(yaw, g.pitch)
        # TCP where the object's centre is over the spot, bottle bottom `lift` above the surface
        centre = spot_w + [0.0, 0.0, 0.5 * s.bottle_height + PLACE_GAP]
        tcp = centre - R_place @ T_hand_obj[:3, 3]
        above = tcp + [0.0, 0.0, lift]
        if g.kind == "top" and pl.kind == "bottom_board":
            return [], None, "transport: a top-grasped object cannot go into the bottom compartment (no headroom)"
        if pl.kind == "bottom_board":
            front = np.array([tcp[0], y0, above[2]])
            legs = [[pE, np.array([pE[0], y0, above[2]]), front], [front, above, tcp]]
            back = np.array([tcp[0], tcp[1], tcp[2]]) - mo.PREGRASP * np.array([np.cos(yaw), np.sin(yaw), 0.0])
            retreat = [tcp, back, np.array([back[0], y0, back[2]]), np.array([x0, y0, back[2]]), np.array([x0, y0, z0])]
        else:
            # around the base: an arc at the exit's distance from the base axis (the base joint turns the
            # arm), then straight out over the spot and down
            high = max(pE[2], above[2]) + 0.05
            r0, th0 = float(np.hypot(pE[0], pE[1])), float(np.arctan2(pE[1], pE[0]))
            th1 = float(np.arctan2(above[1], above[0]))
            arc = [np.array([r0 * np.cos(t), r0 * np.sin(t), high]) for t in np.linspace(th0, th1, 7)]
            legs = [[pE] + arc + [np.array([above[0], above[1], high]), above], [above, tcp]]
            turn = [RE] * 2 + [grasp_rotation(t + yaw - th1 if g.kind == "side" else g.yaw, g.pitch)
                               for t in np.linspace(th0, th1, 7)[1:]] + [R_place] * 2  # radial along the arc
            # straight up off the placed bottle, the open fingers beside it (backing off towards the robot
            # would bring the wrist to the shoulder: the table stands beside the base)
            rise = centre[2] + 0.5 * s.bottle_height - tcp[2] + mo.TOP_CLEAR + (mo.TOP_DEPTH if g.kind == "top" else 0.0)
            retreat = [tcp, tcp + [0.0, 0.0, rise]]
        paths = []
        q = q_exit
        q_high = None  # the top of a joint-space swing to a side table, if one was used
        for k, (pts, R0, R1) in enumerate(((legs[0], RE, R_place), (legs[1], R_place, R_place))):
            if k == 0 and pl.kind == "side_table":
                p, R = self._densify(np.array(pts), np.stack(turn))
            else:
                p, R = self._line(pts, R0, R1)
            qq = self._track(q, p, R, geo, present)
            if qq is None and k == 0 and pl.kind == "side_table":  # up, a joint-space swing, down, instead
                p, R = self._line([pE, pE + [0.0, 0.0, SWING_CLEAR]], RE, RE)
                rise = self._track(q, p, R, geo, present)
                high = pts[-1] + [0.0, 0.0, SWING_CLEAR]
                q_high = None if rise is None else self._ik(rise[-1], high, R_place, geo, present)
                if q_high is not None:
                    p, R = self._line([high, pts[-1]], R_place, R_place)
                    down = self._track(q_high, p, R, geo, present)
                    qq = None if down is None else np.vstack([rise, joint_path(rise[-1], q_high)[1:], down[1:]])
            if qq is None:
                return [], None, ("transport" if k == 0 else "place") + ": the STPIK cannot follow the path to the spot"
            paths.append(qq)
            q = qq[-1]
        placed = (dh_frames(self.robot, q)[-1] @ T_hand_obj)[:3, 3]
        world2 = world.copy()
        world2.pos[obj] = placed
        geo2, present2 = self._geometry(world2, obj, "place")
        if pl.kind == "side_table":  # first: up by `lift` to where the transport ended, the transport reversed
            p, R = self._line([tcp, above], R_place, R_place)
            up = self._track(q, p, R, geo2, present2)
            if up is not None:
                way = np.vstack([up, joint_path(up[-1], paths[0][-1])[1:], paths[0][::-1][1:],
                                 joint_path(q_exit, self.P.q_home)[1:]])
                if not self.checker.retreat_collisions(way, world2.positions(), obj)[0].any():
                    paths.append(way)
                    return paths, placed, None
        R_end = grasp_rotation(self.P.start[2], 0.0) if g.kind == "side" and pl.kind == "bottom_board" else R_place
        p, R = self._line(retreat, R_place, R_end)
        qq = self._track(q, p, R, geo2, present2)
        if qq is None:
            return [], None, "retreat: the STPIK cannot back off to the staging pose"
        tail = None
        if pl.kind == "side_table":  # first try back in Cartesian space, over to the staging pose
            up = qq[-1]
            T = dh_frames(self.robot, up)[-1]
            R_stage = grasp_rotation(self.P.start[2], g.pitch if g.kind == "top" else 0.0)
            p, R = self._line([T[:3, 3], np.array([x0, y0, T[2, 3]]), np.array([x0, y0, max(z0, T[2, 3])])],
                              T[:3, :3], R_stage)
            back = self._track(up, p, R, geo2, present2)
            if back is not None:
                rest = self._way_home(back[-1], q_exit, g, world2.positions())
                tail = None if rest is None else np.vstack([back, rest[1:]])
        if tail is None:
            tail = self._way_home(qq[-1], q_exit, g, world2.positions(), swing=q_high)
        if tail is None:
            return [], None, "retreat: every joint-space return to the staging configuration touches something"
        paths.append(np.vstack([qq, tail[1:]]))
        return paths, placed, None

    def _way_home(self, q: np.ndarray, q_exit: np.ndarray, g: mo.Grasp, positions: np.ndarray,
                  swing: np.ndarray | None = None) -> np.ndarray | None:
        """The first collision-free joint-space return from q to the staging configuration: back
        through the top of the swing that brought the object (``swing``, then ``q_exit``) if there was
        one, straight, through the configuration where the extraction ended (``q_exit``), or, after a
        top grasp, through :meth:`~.oracle.Planner.top_home`."""
        home = self.P.q_home
        vias = ([[swing, q_exit]] if swing is not None else []) + [[], [q_exit]]
        vias += [[self.P.top_home()], [q_exit, self.P.top_home()]] if g.kind == "top" else []
        for via in vias:
            pts = [q] + via + [home]
            path = np.vstack([joint_path(a, b)[(1 if i else 0):] for i, (a, b) in enumerate(zip(pts[:-1], pts[1:]))])
            if not self.checker.collisions(path, positions, stop_early=True)[0].any():
                return path  # (starts away from the released object: its retreat leg came first)
        return None

    def _ik(self, q_start: np.ndarray, p: np.ndarray, R: np.ndarray, geo: Geometry, present: np.ndarray,
            seeds: int = 16) -> np.ndarray | None:
        """A configuration holding the TCP at p (3,) with rotation R, nearest to q_start (n,): STPIK from
        q_start and ``seeds`` seeded starts along straight paths from their own poses; None if none."""
        lo = np.where(np.isfinite(self.robot.lower), self.robot.lower, -np.pi)
        hi = np.where(np.isfinite(self.robot.upper), self.robot.upper, np.pi)
        rng = np.random.default_rng([self.P.seed, 11])
        q0 = np.vstack([q_start[None], lo + (hi - lo) * rng.uniform(0.1, 0.9, (seeds, len(lo)))])
        W = 40
        t = np.linspace(0.0, 1.0, W)
        T0 = dh_frames(self.robot, q0)[:, -1]
        ps = T0[:, None, :3, 3] + t[None, :, None] * (p - T0[:, None, :3, 3])
        Rs = np.stack([slerp_rotations(T[:3, :3], R, t) for T in T0])
        cfg = dataclasses.replace(self.stpik_cfg, tol_track=np.inf)
        tr = stpik_track(self.robot, geo, np.broadcast_to(present, (len(q0), len(present))), q0, ps, Rs, cfg)
        ok = np.flatnonzero(tr.ok & (tr.min_self > 0.01))
        if not len(ok):
            return None
        return tr.q[ok[np.argmin(np.abs(tr.q[ok, -1] - q_start).max(1))], -1]

    # --- the step -------------------------------------------------------------------------------

    def plan_step(self, reach: Reach, world: World, t0: float = 0.0) -> StepMotion | StepFailure:
        """The timed, checked motions of relocating ``reach.obj`` (see the module docstring).

        Args:
          reach: the oracle's approach. world: where the objects are before the step (not changed).
          t0: the step's start time [s].
        """
        obj, g = reach.obj, reach.grasp
        sc = self.scene
        qg = reach.q[-1]
        T_grasp = dh_frames(self.robot, qg)[-1]
        T_obj = np.eye(4)
        T_obj[:3, 3] = world.pos[obj]
        T_hand_obj = np.linalg.inv(T_grasp) @ T_obj
        payload = tj.payload_params(float(sc.masses()[obj]), T_hand_obj[:3, 3])
        legs, err = self._lift_and_extract(reach, world)
        if err:
            return StepFailure(obj, err.split(":")[0], err)
        q_lift, q_ext = legs
        tried = 0
        last = "transport: no free spot left in the place area"
        taken = [i for i, st in enumerate(world.state) if st == "placed"]
        for spot in self.spots:
            spot_w = sc.to_world(spot)
            if any(np.linalg.norm(world.pos[i, :2] - spot_w[:2]) < sc.place_area.spacing - 1e-6 for i in taken):
                continue
            if tried >= self.cfg.max_spots:
                break
            tried += 1
            paths, placed, err = self._transport_place_retreat(q_ext[-1], g, world, obj, spot, T_hand_obj)
            if err:
                last = err
                continue
            motion = self._time_and_check(reach, world, [q_lift, q_ext] + paths, placed, spot, T_hand_obj, payload, t0)
            if isinstance(motion, StepFailure):
                last = f"{motion.segment}: {motion.reason}"
                if motion.segment in ("approach", "grasp", "lift", "extraction"):
                    return motion
                continue
            return motion
        return StepFailure(obj, last.split(":")[0], last)

    def _time_and_check(self, reach: Reach, world: World, paths: list[np.ndarray], placed: np.ndarray,
                        spot: np.ndarray, T_hand_obj: np.ndarray, payload: np.ndarray, t0: float):
        """Times every segment, checks its torques and (CPU MuJoCo, every sample) its collisions."""
        obj, k = reach.obj, reach.pregrasp_index
        cfg = self.cfg
        q_paths = {"approach": reach.q[:k + 1], "grasp": reach.q[k:], "lift": paths[0], "extraction": paths[1],
                   "transport": paths[2], "place": paths[3], "retreat": paths[4]}
        parts, taus = [], []
        t = t0
        after = world.copy()
        after.pos[obj] = placed
        for name in SEGMENTS:
            carry = name in CARRY_SEGMENTS
            pay = payload if carry else None
            traj, tau, ok = tj.time_motion(self.robot, q_paths[name], dt=cfg.dt, t0=t, v_frac=cfg.v_frac,
                                           tau_frac=cfg.tau_frac, payload=pay)
            if name in ("grasp", "place"):  # the gripper closes / opens at the end
                h = tj.hold(traj.q[-1], cfg.hold, cfg.dt, traj.t[-1])
                traj = tj.concat([traj, h])
                tau = np.vstack([tau, tj.torques(self.robot, h, pay)[1:]])
            if not ok:
                return StepFailure(obj, name, "a joint torque exceeds its limit even when slowed down")
            if tj.limit_ratios(self.robot, traj)["position"] < 0:
                return StepFailure(obj, name, "the timed path leaves a joint's range")
            if carry:
                hit, what = self.checker.collisions(traj.q, world.positions((obj,)), T_hand_obj, stop_early=True)
            elif name == "retreat":
                hit, what = self.checker.retreat_collisions(traj.q, after.positions(), obj)
            else:
                hit, what = self.checker.collisions(traj.q, world.positions((obj,)), stop_early=True)
            if hit.any():
                return StepFailure(obj, name, f"collision {what[0]} at t = {traj.t[int(np.argmax(hit))]:.2f} s")
            taus.append(tau if not parts else tau[1:])
            parts.append(traj)
            t = float(traj.t[-1])
        full = tj.concat(parts)
        tau = np.vstack(taus)
        segs = _fix_segments(parts)
        carried = np.full((len(full.t), 3), np.nan)
        i0, i1 = segs[2].start, segs[5].end
        Th = dh_frames(self.robot, full.q[i0:i1 + 1])[:, -1] @ T_hand_obj
        carried[i0:i1 + 1] = Th[:, :3, 3]
        limits = tj.limit_ratios(self.robot, full, tau)
        return StepMotion(obj, full, tau, tuple(segs), placed, spot, T_hand_obj, payload, reach.grasp, carried, limits)


def _fix_segments(parts: list[tj.Timed]) -> list[Segment]:
    """Sample ranges of consecutive parts joined by :func:`~.trajectory.concat` (shared end samples)."""
    segs, start = [], 0
    for name, p in zip(SEGMENTS, parts):
        end = start + len(p.t) - 1
        segs.append(Segment(name, start, end))
        start = end
    return segs
