"""The public arms of ``tests/fixtures`` (licences in each folder's LICENSE / README), loaded once.

``ARMS`` maps a short name to (file, keyword arguments of ``from_urdf``): the Franka Panda, a UR5, a
KUKA iiwa 14, the Kinova Jaco2 (j2s7s300, four continuous joints), and both arms of a TIAGo++ (a
two-armed tree): the left one from the mobile base through the prismatic torso lift, the right one
from the torso alone.
"""

from __future__ import annotations

import functools
from pathlib import Path

import jax
import jax.numpy as jnp

import _kin_refs as R
from jaxclutter import dynamics as dyn
from jaxclutter import robots
from jaxclutter.kinematics import fk_and_jacobian, link_poses

FIXTURES = Path(__file__).parent / "fixtures"
TIAGO = FIXTURES / "tiago_dual" / "tiago_dual.urdf"
PANDA_MJCF = FIXTURES / "panda" / "panda.xml"
ARMS = {
    "panda": (FIXTURES / "panda" / "panda.urdf", {}),
    "ur5": (FIXTURES / "ur5" / "ur5.urdf", {}),
    "iiwa14": (FIXTURES / "iiwa14" / "iiwa14.urdf", {}),
    "j2s7s300": (FIXTURES / "j2s7s300.urdf", {}),
    "tiago_left": (TIAGO, dict(tip_link="arm_left_tool_link")),
    "tiago_right": (TIAGO, dict(base_link="torso_lift_link", tip_link="arm_right_tool_link")),
}


@functools.lru_cache(maxsize=None)
def arm(name: str, dtype=jnp.float64):
    """The arm ``name`` of :data:`ARMS` as a Robot (cached)."""
    path, kw = ARMS[name]
    return robots.from_urdf(path, dtype=dtype, **kw)


@functools.lru_cache(maxsize=None)
def urdf_text(name: str) -> str:
    return ARMS[name][0].read_text()


N_Q = 3
"""States per robot in the reference comparisons (the compiled functions below are shared by shape)."""


def outputs(robot, q, qd, qdd, pi, g0):
    """(T, J, link poses, rnea, M, regressor) of one state: what the reference tests compare."""
    T, J = fk_and_jacobian(robot, q)
    return (T, J, link_poses(robot, q), dyn.rnea(robot, pi, q, qd, qdd, g0), dyn.mass_matrix(robot, pi, q),
            dyn.regressor(robot, q, qd, qdd, g0))


OUTPUTS_TRACED = R.jitted(jax.vmap(outputs, in_axes=(None, 0, 0, 0, None, None)))
"""``outputs`` over a batch of states, the robot a traced argument: one compilation per joint count
and joint types, shared by every robot of that shape (test modules import it from here)."""
