"""Whole-arm collision checkers of joint trajectories: CPU MuJoCo (default) and batched MuJoCo MJX.

Both checkers test the same compiled model (:func:`jaxclutter.planning.mjcf.build_mjcf`, explicit
pairs only) at the same configurations, with the bottles that are not in the clutter moved away, and
report a configuration as colliding when any listed pair has a contact deeper than COLLISION_TOL.
``MjxChecker`` runs every configuration of every candidate path, query and scene of a call as ONE
``jax.vmap`` of ``mjx.kinematics`` + ``mjx.collision``.
"""

from __future__ import annotations

import functools

import mujoco
import numpy as np

from jaxclutter.planning.mjcf import AWAY, CARRIED, CARRIED_AWAY, PAYLOAD, build_mjcf, mocap_positions
from jaxclutter.planning.scene import Scene
from jaxclutter.robot import Robot


COLLISION_TOL = 1e-4
"""[m] a configuration collides when some pair's contact distance is below -COLLISION_TOL: MJX runs in
float32, so grazing contacts (|dist| ~ 1e-6) must not decide an answer; the STPIK check keeps a
clearance well above this against bottles and itself."""


LEAVE_RADIUS = 0.16
"""[m] TCP distance from where the hand let an object go within which a retreat ignores that object
(more than half a bottle height: a side grasp rising off a placed bottle has its fingers beside it)."""

MIN_BATCH = 256
"""Smallest padded MJX batch: small calls (tests, single queries) share one compilation."""


class MujocoChecker:
    """CPU MuJoCo: ``mj_kinematics`` + ``mj_collision`` per configuration (host-side)."""

    name = "mujoco"

    def __init__(self, scene: Scene, robot: Robot):
        self.scene = scene
        self.model = mujoco.MjModel.from_xml_string(build_mjcf(scene, robot))
        self.data = mujoco.MjData(self.model)

    def collides(self, q: np.ndarray, present: np.ndarray, stop_early: bool = True) -> np.ndarray:
        """(T,) bool: configuration q[t] (T, n) touches anything, with objects ``present`` (N_o+1,).

        With ``stop_early`` the loop stops at the first collision (later entries are then False).
        """
        m, d = self.model, self.data
        d.mocap_pos[:] = mocap_positions(self.scene, present)
        out = np.zeros(len(q), bool)
        for t, qt in enumerate(q):
            d.qpos[:] = qt
            mujoco.mj_kinematics(m, d)
            mujoco.mj_collision(m, d)
            if d.ncon and np.any(d.contact.dist[:d.ncon] < -COLLISION_TOL):
                out[t] = True
                if stop_early:
                    break
        return out


class MjxChecker:
    """MuJoCo MJX (JAX): one jitted ``vmap`` over (configuration, mocap positions) per call."""

    name = "mjx"

    def __init__(self, scene: Scene, robot: Robot):
        from mujoco import mjx  # imported here: the CPU checker does not need JAX's MJX

        self.scene = scene
        self.model = mujoco.MjModel.from_xml_string(build_mjcf(scene, robot))
        self.mx = mjx.put_model(self.model)
        self._fn = _mjx_collides_fn(self.mx)

    def collides_batch(self, q: np.ndarray, mocap: np.ndarray) -> np.ndarray:
        """(B,) bool for configurations q (B, n) with mocap positions (B, N_o+1, 3), in one call.

        The batch is padded to a power of two (at least MIN_BATCH) so repeated calls reuse compilations.
        """
        B = len(q)
        if B == 0:
            return np.zeros(0, bool)
        P = max(MIN_BATCH, 1 << (B - 1).bit_length())
        qp = np.zeros((P, q.shape[1]), np.float32)
        qp[:B] = q
        mp = np.broadcast_to(mocap[:1], (P,) + mocap.shape[1:]).copy().astype(np.float32)
        mp[:B] = mocap
        return np.asarray(self._fn(qp, mp))[:B]

    def collides_scenes(self, items: list[tuple[Scene, np.ndarray, np.ndarray]]) -> list[np.ndarray]:
        """Many scenes in ONE call: items of (scene, q (T, n), present (N_o+1,)) -> list of (T,) bool.

        Scenes with this model's shelf and object count share the compiled model: bottles are mocap
        bodies, so a scene is just its mocap positions.
        """
        for sc, _, _ in items:
            if sc.shelf != self.scene.shelf or sc.n_objects != self.scene.n_objects or sc.radius != self.scene.radius:
                raise ValueError("collides_scenes needs scenes with the checker's shelf, radius and object count "
                                 f"({self.scene.n_objects}), got {sc.name!r} with {sc.n_objects}")
        q = np.concatenate([np.asarray(t) for _, t, _ in items])
        mocap = np.concatenate([np.broadcast_to(mocap_positions(sc, pr), (len(t), sc.n_objects, 3))
                                for sc, t, pr in items])
        hit = self.collides_batch(q, mocap)
        ends = np.cumsum([len(t) for _, t, _ in items])
        return [hit[e - len(t):e] for (_, t, _), e in zip(items, ends)]

    def collides(self, q: np.ndarray, present: np.ndarray, stop_early: bool = True) -> np.ndarray:
        """Same contract as :meth:`MujocoChecker.collides` (all entries computed)."""
        mp = np.broadcast_to(mocap_positions(self.scene, present), (len(q), self.scene.n_objects, 3))
        return self.collides_batch(np.asarray(q), mp)


def _mjx_collides_fn(mx):
    """Jitted f(q (B, n), mocap (B, M, 3)) -> (B,) bool for one MJX model (host-edge function)."""
    import jax
    from mujoco import mjx

    d0 = mjx.make_data(mx)

    def one(q, mp):
        d = d0.replace(qpos=q, mocap_pos=mp)
        d = mjx.kinematics(mx, d)
        d = mjx.collision(mx, d)
        contact = d._impl.contact if hasattr(d, "_impl") else d.contact
        return (contact.dist < -COLLISION_TOL).any()

    return jax.jit(jax.vmap(one))


class MotionChecker:
    """CPU MuJoCo check of a relocation plan's motions: every object where it is (on the shelf, in the
    place area, or away), a carried object that follows the hand, and ``mj_inverse`` torques.

    The model is :func:`~jaxclutter.planning.mjcf.build_mjcf` with the carried body, all boxes (the
    bottom board and a side table included) and the robot's inertials; ``links`` picks the planner's
    capsules or the link meshes' ellipsoids (the re-simulation's finer model).
    """

    def __init__(self, scene: Scene, robot: Robot, *, links: str = "capsules", timestep: float = 0.002):
        self.scene = scene
        self.model = mujoco.MjModel.from_xml_string(build_mjcf(scene, robot, carried=True, all_boxes=True,
                                                               links=links, inertials=True, timestep=timestep))
        self.data = mujoco.MjData(self.model)
        self.carried = self.model.body(CARRIED).mocapid[0]
        self.payload = self.model.body(PAYLOAD).id
        self.dyn = mujoco.MjModel.from_xml_string(build_mjcf(scene, robot, links=links, inertials=True,
                                                             timestep=timestep))
        self.dyn.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT | mujoco.mjtDisableBit.mjDSBL_LIMIT
        self.dyn_data = mujoco.MjData(self.dyn)
        self.dyn_payload = self.dyn.body(PAYLOAD).id

    def hand_pose(self, q: np.ndarray) -> np.ndarray:
        """(K, 4, 4) pose of the last DH frame in the base frame at configurations q (K, n), by MuJoCo."""
        m, d = self.model, self.data
        out = np.tile(np.eye(4), (len(q), 1, 1))
        for k, qk in enumerate(q):
            d.qpos[:] = qk
            mujoco.mj_kinematics(m, d)
            out[k, :3, :3] = d.xmat[self.payload].reshape(3, 3)
            out[k, :3, 3] = d.xpos[self.payload]
        return out

    def collisions(self, q: np.ndarray, positions: np.ndarray, T_hand_obj: np.ndarray | None = None,
                   stop_early: bool = False) -> tuple[np.ndarray, list[str]]:
        """Which configurations collide.

        Args:
          q: (K, n) configurations [rad]. positions: (N_o + 1, 3) world centres of the objects
            (:data:`~.mjcf.AWAY` for one that is not there). T_hand_obj: (4, 4) pose of a carried object in
            the last DH frame, or None (nothing carried). stop_early: stop at the first collision.

        Returns:
          ((K,) bool, the geom pairs of the deepest contact of each colliding configuration).
        """
        m, d = self.model, self.data
        d.mocap_pos[:len(positions)] = positions
        d.mocap_pos[self.carried] = CARRIED_AWAY
        d.mocap_quat[:] = [1.0, 0.0, 0.0, 0.0]
        hit = np.zeros(len(q), bool)
        what: list[str] = []
        for k, qk in enumerate(q):
            d.qpos[:] = qk
            mujoco.mj_kinematics(m, d)
            if T_hand_obj is not None:
                T = np.eye(4)
                T[:3, :3] = d.xmat[self.payload].reshape(3, 3)
                T[:3, 3] = d.xpos[self.payload]
                T = T @ T_hand_obj
                d.mocap_pos[self.carried] = T[:3, 3]
                quat = np.zeros(4)
                mujoco.mju_mat2Quat(quat, T[:3, :3].ravel())
                d.mocap_quat[self.carried] = quat
                mujoco.mj_kinematics(m, d)
            mujoco.mj_collision(m, d)
            if d.ncon:
                dist = d.contact.dist[:d.ncon]
                if np.any(dist < -COLLISION_TOL):
                    hit[k] = True
                    c = d.contact[int(np.argmin(dist))]
                    what.append(f"{m.geom(c.geom1).name}-{m.geom(c.geom2).name}")
                    if stop_early:
                        break
        return hit, what

    def retreat_collisions(self, q: np.ndarray, positions: np.ndarray, released: int) -> tuple[np.ndarray, list[str]]:
        """:meth:`collisions` of a retreat that starts with the hand around the just ``released`` object:
        that object is left out while the TCP is within LEAVE_RADIUS of its first position (the open
        fingers stand beside it by design), and checked from then on."""
        tcp = self.hand_pose(q)[:, :3, 3]
        near = np.linalg.norm(tcp - tcp[0], axis=1) < LEAVE_RADIUS
        k = len(q) if near.all() else int(np.argmin(near))
        p = positions.copy()
        p[released] = AWAY
        hit0, what0 = self.collisions(q[:k], p, stop_early=True)
        hit1, what1 = self.collisions(q[k:], positions, stop_early=True)
        return np.concatenate([hit0, hit1]), what0 + what1

    def inverse(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, payload_mass: float = 0.0,
                payload_com: np.ndarray | None = None) -> np.ndarray:
        """(K, n) joint torques [N m] by MuJoCo's ``mj_inverse`` (no contacts, no joint limits), with a
        point mass [kg] at payload_com (3,) in the last DH frame [m]."""
        m, d = self.dyn, self.dyn_data
        m.body_mass[self.dyn_payload] = max(payload_mass, 1e-9)
        m.body_ipos[self.dyn_payload] = np.zeros(3) if payload_com is None else payload_com
        m.body_inertia[self.dyn_payload] = 1e-12
        out = np.empty_like(np.asarray(q, float))
        for k in range(len(q)):
            d.qpos[:], d.qvel[:], d.qacc[:] = q[k], qd[k], qdd[k]
            mujoco.mj_inverse(m, d)
            out[k] = d.qfrc_inverse
        return out


@functools.lru_cache(maxsize=None)
def checker_names() -> tuple[str, ...]:
    """The collision checkers :func:`jaxclutter.planning.feasibility_oracle` accepts (``checker=``)."""
    return ("mujoco", "mjx")
