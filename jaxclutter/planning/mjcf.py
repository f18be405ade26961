"""MJCF of a shelf scene: the Jaco² from its DH table with capsule links, the cabinet as boxes and the
bottles as capsules on mocap bodies (so one compiled model serves every relocated set: a relocated or
grasped bottle is moved to :data:`AWAY`). Collision pairs are listed explicitly (robot-bottle,
robot-cabinet, non-adjacent robot self pairs), every geom has contype = conaffinity = 0, so MuJoCo and
MJX check exactly these pairs. Only capsule-capsule and capsule-box pairs occur (both supported by
MJX's JAX collision functions, see ``tests/test_planning_oracle.py``).
"""

from __future__ import annotations

import numpy as np

from jaxclutter.planning.geometry import RobotCapsules, jaco2_capsules
from jaxclutter.planning.scene import Scene
from jaxclutter.robot import Robot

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


def build_mjcf(scene: Scene, robot: Robot, caps: RobotCapsules | None = None) -> str:
    """MJCF text of the robot in front of the scene's cabinet with one mocap bottle per object.

    Bodies ``link1..link7`` carry hinge joints ``j1..j7`` (qpos = the DH joint angles q of ``robot``,
    so MuJoCo's frames equal :func:`jaxclutter.link_poses`); ``obj<i>`` is object i (target last).

    Args:
      scene: the shelf and the objects. robot: the chain (DH, limits). caps: capsule model (default
        :func:`jaco2_capsules`).
    """
    caps = jaco2_capsules() if caps is None else caps
    a, al, d, off = (np.asarray(v, float) for v in (robot.a, robot.alpha, robot.d, robot.offset))
    lo, hi = np.asarray(robot.lower, float), np.asarray(robot.upper, float)
    n = robot.n
    geoms_by_frame: dict[int, list[str]] = {}
    for c, name in enumerate(caps.names):
        k = int(caps.frame[c])
        # body k's frame is DH frame k-1 turned by theta_k; DH frame k = body frame @ Tz Tx Rx.
        T = np.eye(4) if k == 0 else _dh_const(a[k - 1], al[k - 1], d[k - 1])
        p0 = T[:3, :3] @ caps.p0[c] + T[:3, 3]
        p1 = T[:3, :3] @ caps.p1[c] + T[:3, 3]
        geoms_by_frame.setdefault(k, []).append(
            f'<geom name="{name}" type="capsule" fromto="{_fmt(p0)} {_fmt(p1)}" size="{caps.radius[c]:.6g}" '
            f'contype="0" conaffinity="0" rgba="0.3 0.3 0.35 1"/>')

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
        return (f'<body name="link{k}" pos="{_fmt(pos)}" quat="{_fmt(quat)}">'
                f'<joint name="j{k}" type="hinge" axis="0 0 1" {rng}/>'
                f'<inertial pos="0 0 0" mass="0.5" diaginertia="1e-3 1e-3 1e-3"/>{inner}{body(k + 1)}</body>')

    s = scene.shelf
    boxes = "".join(
        f'<geom name="{nm}" type="box" pos="{_fmt(c)}" size="{_fmt(h)}" contype="0" conaffinity="0" '
        f'rgba="0.75 0.6 0.4 1"/>' for nm, c, h in s.boxes())
    half = 0.5 * s.bottle_height - scene.radius - 0.001
    xy = scene.world_xy()
    bottles = "".join(
        f'<body name="obj{i}" mocap="true" pos="{_fmt([x, y, s.top_z + 0.5 * s.bottle_height])}">'
        f'<geom name="bottle{i}" type="capsule" size="{scene.radius:.6g} {half:.6g}" contype="0" '
        f'conaffinity="0" rgba="0.2 0.5 0.9 1"/></body>' for i, (x, y) in enumerate(xy))
    pairs = []
    for name in caps.names:
        pairs += [f'<pair geom1="{name}" geom2="bottle{i}"/>' for i in range(scene.n_objects)]
        pairs += [f'<pair geom1="{name}" geom2="{nm}"/>' for nm, _, _ in s.boxes() if nm != "bottom_board"]
    pairs += [f'<pair geom1="{caps.names[i]}" geom2="{caps.names[j]}"/>' for i, j in caps.self_pairs]
    return ('<mujoco model="jaco2_shelf"><compiler angle="radian"/>'
            '<option timestep="0.002"/><asset><material name="m" rgba="1 1 1 1"/></asset>'
            f'<worldbody>{"".join(geoms_by_frame.get(0, []))}{boxes}{bottles}{body(1)}</worldbody>'
            f'<contact>{"".join(pairs)}</contact></mujoco>')


def mocap_positions(scene: Scene, present: np.ndarray) -> np.ndarray:
    """(N_o + 1, 3) mocap positions: present objects in the shelf, the others at :data:`AWAY`.

    Args:
      scene: the scene. present: (N_o + 1,) bool, objects still in the clutter.
    """
    s = scene.shelf
    xy = scene.world_xy()
    pos = np.column_stack([xy, np.full(len(xy), s.top_z + 0.5 * s.bottle_height)])
    return np.where(np.asarray(present, bool)[:, None], pos, AWAY[None])
