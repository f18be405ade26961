"""URDF export: the file loads in pytorch-kinematics, Pinocchio and MuJoCo and describes our robot
(kinematics and inertials)."""

import xml.etree.ElementTree as ET

import jax.numpy as jnp
import numpy as np
import pytest

import _kin_refs as R
from jaxclutter import robots, to_urdf
from jaxclutter.urdf import UNLIMITED_RAD

TOL_MUJOCO = 1e-12
"""MuJoCo compiles the URDF in float64; body poses differ from the NumPy DH product by round-off."""

TOL_INERTIA = 1e-12
"""[kg m^2] Inertia rebuilt from MuJoCo's principal axes (it diagonalises every body inertia) or
read from Pinocchio: float64 round-off on values of ~1e-2."""

MASSIVE_SEEDS = (1, 4, 7, 10)  # random robots with inertials: n = 2, 5, 8 and a random n


def robots_with_inertials():
    return [R.random_dh_robot(s, inertial=True) for s in MASSIVE_SEEDS]


def with_mujoco_static_bodies(urdf: str, name: str) -> str:
    """Asks MuJoCo to keep the massless fixed-joint bodies (base_link, ee_link) instead of fusing them."""
    head = f'<robot name="{name}">'
    assert head in urdf
    return urdf.replace(head, head + '\n  <mujoco><compiler fusestatic="false"/></mujoco>', 1)


@pytest.mark.parametrize("robot", [robots.jaco2(jnp.float64), R.random_dh_robot(2), R.random_dh_robot(0)],
                         ids=["jaco2", "random2", "random0_n1"])
def test_urdf_structure(robot):
    root = ET.fromstring(to_urdf(robot, name="exported"))
    assert root.tag == "robot" and root.get("name") == "exported"
    joints = root.findall("joint")
    assert [j.get("name") for j in joints] == [f"joint_{i + 1}" for i in range(robot.n)] + ["ee_link_joint"]
    assert [j.get("type") for j in joints] == ["revolute"] * robot.n + ["fixed"]
    links = [link.get("name") for link in root.findall("link")]
    assert links == ["base_link"] + [f"link_{i + 1}" for i in range(robot.n)] + ["ee_link"]
    lo, hi = np.asarray(robot.lower), np.asarray(robot.upper)
    for i, j in enumerate(joints[:-1]):
        assert j.find("axis").get("xyz") == "0 0 1"
        lim = j.find("limit")
        assert float(lim.get("lower")) == (lo[i] if np.isfinite(lo[i]) else -UNLIMITED_RAD)
        assert float(lim.get("upper")) == (hi[i] if np.isfinite(hi[i]) else UNLIMITED_RAD)
    assert to_urdf(robot).count(f'<robot name="{robot.name}">') == 1  # default name


@pytest.mark.parametrize("robot", robots_with_inertials() + [robots.jaco2(jnp.float64)],
                         ids=[f"random{s}" for s in MASSIVE_SEEDS] + ["jaco2"])
def test_loads_in_mujoco_and_matches_body_poses(robot):
    import mujoco

    if robot.inertial is None:
        pytest.skip("this robot carries no inertials (MuJoCo needs masses on moving bodies)")
    model = mujoco.MjModel.from_xml_string(with_mujoco_static_bodies(to_urdf(robot), robot.name))
    assert model.njnt == model.nq == robot.n
    data = mujoco.MjData(model)
    for q in R.random_q(robot, np.random.default_rng(0), 3):
        data.qpos[:] = q
        mujoco.mj_kinematics(model, data)
        T = R.numpy_dh_fk(robot, q)
        ee = model.body("ee_link").id
        np.testing.assert_allclose(data.xpos[ee], T[-1][:3, 3], atol=TOL_MUJOCO)
        np.testing.assert_allclose(data.xmat[ee].reshape(3, 3), T[-1][:3, :3], atol=TOL_MUJOCO)
        # Every link body sits at the origin of the previous DH frame (turned by theta about z).
        for i in range(robot.n):
            np.testing.assert_allclose(data.xpos[model.body(f"link_{i + 1}").id], T[i][:3, 3], atol=TOL_MUJOCO)
        # Centres of mass: c_i = p_i + R_i (mc_i / m_i) in the DH frame i.
        pi_dh = np.asarray(robot.inertial)
        for i in range(robot.n):
            c_ref = T[i + 1][:3, :3] @ (pi_dh[i, 1:4] / pi_dh[i, 0]) + T[i + 1][:3, 3]
            np.testing.assert_allclose(data.xipos[model.body(f"link_{i + 1}").id], c_ref, atol=TOL_MUJOCO)


def _inertia_about_com_in_dh_frame(pi_i):
    """Reference split of [m, mc, l_xx, l_xy, l_xz, l_yy, l_yz, l_zz]: (m, c, I_c) in DH frame i."""
    m, mc = pi_i[0], pi_i[1:4]
    xx, xy, xz, yy, yz, zz = pi_i[4:]
    L = np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])
    c = mc / m
    return m, c, L - m * (np.dot(c, c) * np.eye(3) - np.outer(c, c))  # parallel-axis theorem


@pytest.mark.parametrize("seed", MASSIVE_SEEDS)
def test_inertials_in_mujoco_and_pinocchio(seed):
    import mujoco
    import pinocchio as pin

    robot = R.random_dh_robot(seed, inertial=True)
    urdf = to_urdf(robot)
    mj = mujoco.MjModel.from_xml_string(with_mujoco_static_bodies(urdf, robot.name))
    pm = pin.buildModelFromXML(urdf)
    T0 = R.numpy_dh_fk(robot, np.zeros(robot.n))
    for i in range(robot.n):
        m, c, I_c = _inertia_about_com_in_dh_frame(np.asarray(robot.inertial)[i])
        # Rotation of DH frame i in body link_{i+1} at q = 0 (the body frame is frame i-1 turned by offset).
        body = mj.body(f"link_{i + 1}").id
        assert mj.body_mass[body] == pytest.approx(m, rel=1e-14)
        # Pinocchio: the inertia of joint i+1 is expressed in its joint frame = body frame.
        inert = pm.inertias[i + 1]
        assert inert.mass == pytest.approx(m, rel=1e-14)
        R_body = T0[i][:3, :3] @ _rot_z(float(robot.offset[i]))
        T_body_dh = np.linalg.inv(np.block([[R_body, T0[i][:3, 3:4]], [np.zeros((1, 3)), np.ones((1, 1))]])) @ T0[i + 1]
        Rb, pb = T_body_dh[:3, :3], T_body_dh[:3, 3]
        np.testing.assert_allclose(inert.lever, Rb @ c + pb, atol=1e-14)
        np.testing.assert_allclose(inert.inertia, Rb @ I_c @ Rb.T, atol=TOL_INERTIA)
        # MuJoCo: principal moments and axes (body_iquat) in the body frame.
        np.testing.assert_allclose(mj.body_ipos[body], Rb @ c + pb, atol=1e-14)
        Rq = np.zeros(9)
        mujoco.mju_quat2Mat(Rq, mj.body_iquat[body])
        Rq = Rq.reshape(3, 3)
        np.testing.assert_allclose(Rq @ np.diag(mj.body_inertia[body]) @ Rq.T, Rb @ I_c @ Rb.T, atol=TOL_INERTIA)


def _rot_z(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def test_loads_in_pytorch_kinematics_and_pinocchio_with_joint_order():
    robot = R.random_dh_robot(6)
    urdf = to_urdf(robot)
    pk_ref = R.PytorchKinematicsRef(urdf)
    assert pk_ref.chain.get_joint_parameter_names() == [f"joint_{i + 1}" for i in range(robot.n)]
    pin_ref = R.PinocchioRef(urdf)
    assert [pin_ref.model.names[i] for i in range(1, robot.n + 1)] == [f"joint_{i + 1}" for i in range(robot.n)]
    assert (pin_ref.model.nq, pin_ref.model.nv) == (robot.n, robot.n)  # revolute, not continuous
    lo = np.where(np.isfinite(np.asarray(robot.lower)), np.asarray(robot.lower), -UNLIMITED_RAD)
    np.testing.assert_array_equal(pin_ref.model.lowerPositionLimit, lo)
