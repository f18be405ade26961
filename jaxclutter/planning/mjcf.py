"""MJCF of a shelf scene: the Jaco² from its DH table with capsule links, the cabinet as boxes and the
bottles as capsules on mocap bodies (so one compiled model serves every relocated set: a relocated or
grasped bottle is moved to :data:`AWAY`). Collision pairs are listed explicitly (robot-bottle,
robot-cabinet, non-adjacent robot self pairs), every geom has contype = conaffinity = 0, so MuJoCo and
MJX check exactly these pairs. Only capsule-capsule and capsule-box pairs occur (both supported by
MJX's JAX collision functions, see ``tests/test_planning_oracle.py``).
"""

from __future__ import annotations

import functools

import mujoco
import numpy as np

from jaxclutter.planning.geometry import RobotCapsules, jaco2_capsules
from jaxclutter.planning.scene import PLACE_MARGIN, Scene
from jaxclutter.robot import Robot
from jaxclutter.utils.data import read_json

AWAY = np.array([0.0, -5.0, -5.0])
"""Mocap position of a bottle that is not in the clutter (relocated or grasped) [m]."""


def _quat_x(angle: float) -> np.ndarray:
    return np.array([np.cos(angle / 2), np.sin(angle / 2), 0.0, 0.0])


def _quat_z(angle: float) -> np.ndarray:
    return np.array([np.cos(angle / 2), 0.0, 0.0, np.sin(angle / 2)])


def _quat_mul(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    w1, x1, y1, z1 = p
    w2, x2, y2, z2 = q
    return np.array([w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2, w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                     w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2, w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2])


def _fmt(v) -> str:
    return " ".join(f"{float(x):.6g}" for x in np.ravel(v))


def _dh_const(a: float, alpha: float, d: float) -> np.ndarray:
    """Tz(d) Tx(a) Rx(alpha) as a 4x4 matrix."""
    T = np.eye(4)
    T[:3, :3] = [[1, 0, 0], [0, np.cos(alpha), -np.sin(alpha)], [0, np.sin(alpha), np.cos(alpha)]]
    T[:3, 3] = [a, 0.0, d]
    return T


@functools.lru_cache(maxsize=1)
def jaco2_ellipsoids() -> tuple[dict, ...]:
    """The link meshes' bounding ellipsoids (``data/planning/jaco2_ellipsoids.json``): per link, its DH
    frame, centre ``dh_pos`` (3,) [m], axes ``dh_quat`` (w, x, y, z) and ``semi_axes`` (3,) [m]."""
    return tuple(read_json("planning", "jaco2_ellipsoids.json")["links"])


CARRIED = "carried"
"""Name of the mocap body (and its geom) that follows the hand while an object is carried."""

CARRIED_AWAY = AWAY + np.array([0.0, 0.0, -5.0])
"""Where the carried body waits while nothing is carried (apart from the bottles parked at AWAY)."""

PAYLOAD = "payload"
"""Name of the body fixed to link 7 that holds a carried object's mass in the dynamics model."""


def build_mjcf(scene: Scene, robot: Robot, caps: RobotCapsules | None = None, *, carried: bool = False,
               all_boxes: bool = False, links: str = "capsules", inertials: bool = False,
               timestep: float = 0.002) -> str:
    """MJCF text of the robot in front of the scene's cabinet with one mocap bottle per object.

    Bodies ``link1..link7`` carry hinge joints ``j1..j7`` (qpos = the DH joint angles q of ``robot``,
    so MuJoCo's frames equal :func:`jaxclutter.link_poses`); ``obj<i>`` is object i (target last).
    The defaults give the feasibility oracle's model (capsules; robot pairs with the bottles, the
    cabinet without its bottom board, and the capsule self pairs).

    Args:
      scene: the shelf and the objects. robot: the chain (DH, limits, inertials). caps: capsule model
        (default :func:`jaco2_capsules`).
      carried: add the mocap body :data:`CARRIED` (a bottle that follows the hand) with pairs against
        every bottle, every box and the arm's geoms outside the hand.
      all_boxes: also pair the robot with the bottom board and, for a side-table place area, add the
        table (``place_table``) and its pairs (the relocation plan's model).
      links: "capsules" (the planner's model) or "ellipsoids" (links 1-6 as their meshes' bounding
        ellipsoids, :func:`jaco2_ellipsoids`; the hand keeps its palm and finger capsules, since the
        hand mesh's ellipsoid would enclose a grasped object; self pairs: the hand against links 1-3).
      inertials: give the links the robot's inertial parameters and add the body :data:`PAYLOAD` on
        link 7 (mass 0 until set), for ``mj_inverse``; otherwise nominal masses.
      timestep: the model's time step [s].
    """
    caps = jaco2_capsules() if caps is None else caps
    if links not in ("capsules", "ellipsoids"):
        raise ValueError(f"links must be 'capsules' or 'ellipsoids', got {links!r}")
    a, al, d, off = (np.asarray(v, float) for v in (robot.a, robot.alpha, robot.d, robot.offset))
    lo, hi = np.asarray(robot.lower, float), np.asarray(robot.upper, float)
    n = robot.n
    hand_frame = int(caps.frame.max())
    geoms_by_frame: dict[int, list[str]] = {}
    robot_geoms: list[str] = []  # names paired with the environment
    hand_geoms: list[str] = []  # rigid with the hand: no pair with the carried object

    def add(k: int, name: str, shape: str) -> None:
        geoms_by_frame.setdefault(k, []).append(
            f'<geom name="{name}" {shape} contype="0" conaffinity="0" rgba="0.3 0.3 0.35 1"/>')
        robot_geoms.append(name)
        if k == hand_frame:
            hand_geoms.append(name)

    for c, name in enumerate(caps.names):
        if links == "ellipsoids" and int(caps.frame[c]) != hand_frame:
            continue
        k = int(caps.frame[c])
        # body k's frame is DH frame k-1 turned by theta_k; DH frame k = body frame @ Tz Tx Rx.
        T = np.eye(4) if k == 0 else _dh_const(a[k - 1], al[k - 1], d[k - 1])
        p0 = T[:3, :3] @ caps.p0[c] + T[:3, 3]
        p1 = T[:3, :3] @ caps.p1[c] + T[:3, 3]
        add(k, name, f'type="capsule" fromto="{_fmt(p0)} {_fmt(p1)}" size="{caps.radius[c]:.6g}"')
    if links == "ellipsoids":
        for e in jaco2_ellipsoids():
            k = int(e["link"])
            if k == hand_frame:
                continue
            T = _dh_const(a[k - 1], al[k - 1], d[k - 1])
            pos = T[:3, :3] @ np.asarray(e["dh_pos"], float) + T[:3, 3]
            R = np.zeros(9)
            mujoco.mju_quat2Mat(R, np.asarray(e["dh_quat"], float))
            Rb = T[:3, :3] @ R.reshape(3, 3)
            quat = np.zeros(4)
            mujoco.mju_mat2Quat(quat, Rb.ravel())
            add(k, f"ellipsoid{k}", f'type="ellipsoid" pos="{_fmt(pos)}" quat="{_fmt(quat)}" size="{_fmt(e["semi_axes"])}"')
    P = np.zeros((n, 10)) if robot.inertial is None else np.asarray(robot.inertial, float).reshape(n, 10)

    def inertial(k: int) -> str:
        if not inertials:
            return '<inertial pos="0 0 0" mass="0.5" diaginertia="1e-3 1e-3 1e-3"/>'
        T = _dh_const(a[k - 1], al[k - 1], d[k - 1])
        m, c, I_c = _com(P[k - 1])
        R = T[:3, :3]
        cb, Ib = R @ c + T[:3, 3], R @ I_c @ R.T
        full = [Ib[0, 0], Ib[1, 1], Ib[2, 2], Ib[0, 1], Ib[0, 2], Ib[1, 2]]
        return f'<inertial pos="{_fmt(cb)}" mass="{m:.9g}" fullinertia="{_fmt(full)}"/>'

    def body(k: int) -> str:
        if k > n:
            return ""
        if k == 1:
            pos, quat = np.zeros(3), _quat_z(off[0])
        else:
            pos = np.array([a[k - 2], 0.0, d[k - 2]])
            quat = _quat_mul(_quat_x(al[k - 2]), _quat_z(off[k - 1]))
        rng = (f'limited="true" range="{lo[k - 1]:.9g} {hi[k - 1]:.9g}"' if np.isfinite(lo[k - 1])
               and np.isfinite(hi[k - 1]) else 'limited="false"')
        inner = "".join(geoms_by_frame.get(k, []))
        if inertials and k == n:
            T = _dh_const(a[k - 1], al[k - 1], d[k - 1])
            inner += (f'<body name="{PAYLOAD}" pos="{_fmt(T[:3, 3])}" quat="{_fmt(_mat_quat(T[:3, :3]))}">'
                      '<inertial pos="0 0 0.05" mass="1e-9" diaginertia="1e-12 1e-12 1e-12"/></body>')  # pos != 0: MuJoCo applies ipos changes
        return (f'<body name="link{k}" pos="{_fmt(pos)}" quat="{_fmt(quat)}">'
                f'<joint name="j{k}" type="hinge" axis="0 0 1" {rng}/>'
                f'{inertial(k)}{inner}{body(k + 1)}</body>')

    s = scene.shelf
    boxes = list(s.boxes())
    pl = scene.place_area
    if all_boxes and pl.kind == "side_table":
        w = scene.to_world(np.array([[0.5 * (pl.x[0] + pl.x[1]), 0.5 * (pl.y[0] + pl.y[1]), pl.z]]))[0]
        half = np.array([0.5 * (pl.x[1] - pl.x[0]) + scene.radius + PLACE_MARGIN,
                         0.5 * (pl.y[1] - pl.y[0]) + scene.radius + PLACE_MARGIN, 0.5 * pl.thickness])
        boxes.append(("place_table", w - [0.0, 0.0, 0.5 * pl.thickness], half))
    box_xml = "".join(
        f'<geom name="{nm}" type="box" pos="{_fmt(c)}" size="{_fmt(h)}" contype="0" conaffinity="0" '
        f'rgba="0.75 0.6 0.4 1"/>' for nm, c, h in boxes)
    half = bottle_half_length(scene)
    xy = scene.world_xy()
    bottles = "".join(
        f'<body name="obj{i}" mocap="true" pos="{_fmt([x, y, s.top_z + 0.5 * s.bottle_height])}">'
        f'<geom name="bottle{i}" type="capsule" size="{scene.radius:.6g} {half:.6g}" contype="0" '
        f'conaffinity="0" rgba="0.2 0.5 0.9 1"/></body>' for i, (x, y) in enumerate(xy))
    if carried:
        bottles += (f'<body name="{CARRIED}" mocap="true" pos="{_fmt(CARRIED_AWAY)}"><geom name="{CARRIED}" type="capsule" '
                    f'size="{scene.radius:.6g} {half:.6g}" contype="0" conaffinity="0" rgba="0.9 0.4 0.1 1"/></body>')
    env = [nm for nm, _, _ in boxes if all_boxes or nm != "bottom_board"]
    pairs = []
    for name in robot_geoms:
        pairs += [f'<pair geom1="{name}" geom2="bottle{i}"/>' for i in range(scene.n_objects)]
        pairs += [f'<pair geom1="{name}" geom2="{nm}"/>' for nm in env]
    if links == "capsules":
        pairs += [f'<pair geom1="{caps.names[i]}" geom2="{caps.names[j]}"/>' for i, j in caps.self_pairs]
    else:
        pairs += [f'<pair geom1="{h}" geom2="ellipsoid{k}"/>' for h in hand_geoms for k in (1, 2, 3)]
    if carried:
        pairs += [f'<pair geom1="{CARRIED}" geom2="bottle{i}"/>' for i in range(scene.n_objects)]
        pairs += [f'<pair geom1="{CARRIED}" geom2="{nm}"/>' for nm, _, _ in boxes]
        pairs += [f'<pair geom1="{CARRIED}" geom2="{g}"/>' for g in robot_geoms if g not in hand_geoms]
    return ('<mujoco model="jaco2_shelf"><compiler angle="radian"/>'
            f'<option timestep="{timestep:.6g}"/><asset><material name="m" rgba="1 1 1 1"/></asset>'
            f'<worldbody>{"".join(geoms_by_frame.get(0, []))}{box_xml}{bottles}{body(1)}</worldbody>'
            f'<contact>{"".join(pairs)}</contact></mujoco>')


def bottle_half_length(scene: Scene) -> float:
    """Half length of a bottle's capsule axis [m] (its ends stay 1 mm inside the bottle's height)."""
    return 0.5 * scene.shelf.bottle_height - scene.radius - 0.001


def _com(pi_i: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    """Mass, COM (3,) and inertia at the COM (3, 3) of one link's (10,) parameters (thesis order)."""
    m = float(pi_i[0])
    c = np.asarray(pi_i[1:4], float) / m
    xx, xy, xz, yy, yz, zz = pi_i[4:10]
    L = np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]], float)
    return m, c, L - m * (c @ c * np.eye(3) - np.outer(c, c))


def _mat_quat(R: np.ndarray) -> np.ndarray:
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.asarray(R, float).ravel())
    return q


def mocap_positions(scene: Scene, present: np.ndarray) -> np.ndarray:
    """(N_o + 1, 3) mocap positions: present objects in the shelf, the others at :data:`AWAY`.

    Args:
      scene: the scene. present: (N_o + 1,) bool, objects still in the clutter.
    """
    s = scene.shelf
    xy = scene.world_xy()
    pos = np.column_stack([xy, np.full(len(xy), s.top_z + 0.5 * s.bottle_height)])
    return np.where(np.asarray(present, bool)[:, None], pos, AWAY[None])
