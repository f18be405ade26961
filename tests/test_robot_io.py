"""Robots from files: the URDF and MJCF importers and the URDF export (``jaxclutter.robot_io``).

* What URDF allows, on small hand-written files with closed-form answers: roll-pitch-yaw order,
  missing origin / axis / limit / inertial, continuous and prismatic joints, fixed joints folded in
  with their inertials lumped, mimic and gripper joints left out, one arm of a tree picked by its
  links; bad files give one line naming the element.
* Every public arm of ``tests/fixtures`` against Pinocchio (float64, 1e-10: FK, Jacobian, RNEA, M,
  regressor, and the lumped inertials against Pinocchio's reduced model) and pytorch-kinematics
  (FK and Jacobian at its float32-parsing precision).
* MJCF through MuJoCo's compiler with the mesh files missing, against MuJoCo's own kinematics and
  dynamics and against the same arm's URDF.
* Export -> import gives the same robot back.
"""

from __future__ import annotations

import numpy as np
import pytest

import jax
import jax.numpy as jnp

import _arms
import _kin_refs as R
from jaxclutter import robots, to_urdf
from jaxclutter.kinematics import fk, fk_and_jacobian

TOL_PIN_ARM = 1e-10
"""Our float64 chain against Pinocchio on the same URDF (measured about 6e-14 on torques of up to
~100 N m, 1e-15 on poses)."""

TOL_MUJOCO = 1e-10
"""Against MuJoCo's float64 kinematics and dynamics of the compiled MJCF (its quaternions normalised
in float64; measured about 1e-13)."""

TOL_ROUND_TRIP = 1e-14
"""URDF export prints 17 significant digits; rpy -> matrix -> rpy round-off."""


def _robot(text, **kw):
    return robots.from_urdf(text, dtype=jnp.float64, **kw)


def _urdf(body: str, name: str = "t") -> str:
    return f'<robot name="{name}">{body}</robot>'


def _link(name, mass=None, xyz="0 0 0", rpy="0 0 0", inertia=(0.01, 0.0, 0.0, 0.01, 0.0, 0.01)):
    if mass is None:
        return f'<link name="{name}"/>'
    ixx, ixy, ixz, iyy, iyz, izz = inertia
    return (f'<link name="{name}"><inertial><origin xyz="{xyz}" rpy="{rpy}"/><mass value="{mass}"/>'
            f'<inertia ixx="{ixx}" ixy="{ixy}" ixz="{ixz}" iyy="{iyy}" iyz="{iyz}" izz="{izz}"/></inertial></link>')


def _joint(name, parent, child, kind="revolute", xyz=None, rpy=None, axis="0 0 1", limit=(-1, 1), extra=""):
    origin = "" if xyz is None and rpy is None else f'<origin xyz="{xyz or "0 0 0"}" rpy="{rpy or "0 0 0"}"/>'
    ax = "" if axis is None else f'<axis xyz="{axis}"/>'
    lim = "" if limit is None else f'<limit lower="{limit[0]}" upper="{limit[1]}" effort="10" velocity="2"/>'
    return (f'<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>'
            f'{origin}{ax}{lim}{extra}</joint>')


def _rot(axis, a):
    c, s = np.cos(a), np.sin(a)
    return {"x": np.array([[1, 0, 0], [0, c, -s], [0, s, c]]), "y": np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]]),
            "z": np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])}[axis]


# --- what URDF allows ----------------------------------------------------------------------------


def test_rpy_is_fixed_axis_xyz_and_origin_is_translation_then_rotation():
    r, p, y = 0.3, -0.7, 1.9
    text = _urdf(_link("a") + _link("b", 1.0) + _joint("j", "a", "b", xyz="0.1 -0.2 0.3", rpy=f"{r} {p} {y}"))
    robot = _robot(text)
    T = np.asarray(robot.T_parent_joint[0])
    np.testing.assert_allclose(T[:3, :3], _rot("z", y) @ _rot("y", p) @ _rot("x", r), atol=1e-15)
    np.testing.assert_allclose(T[:3, 3], [0.1, -0.2, 0.3], atol=1e-15)
    q = 0.4  # the joint turns about z of its own (child) frame
    np.testing.assert_allclose(np.asarray(fk(robot, jnp.asarray([q])))[:3, :3],
                               _rot("z", y) @ _rot("y", p) @ _rot("x", r) @ _rot("z", q), atol=1e-15)


def test_defaults_continuous_and_prismatic_joints():
    text = _urdf(_link("a") + _link("b") + _link("c", 2.0) + _link("d", 1.0)
                 + _joint("j1", "a", "b", axis=None, limit=None)  # no origin, no axis, no limit
                 + _joint("j2", "b", "c", kind="continuous", limit=None, xyz="0 0 0.5")
                 + _joint("j3", "c", "d", kind="prismatic", axis="0 1 0", limit=(0.0, 0.3), xyz="0.2 0 0")
                 + '<joint name="j0" type="revolute"><parent link="d"/><child link="e"/><limit/></joint><link name="e"/>')
    robot = _robot(text, tip_link="d")
    assert robot.joint_types == ("revolute", "revolute", "prismatic") and robot.dropped_joints == ("j0",)
    np.testing.assert_array_equal(np.asarray(robot.T_parent_joint[0]), np.eye(4))
    np.testing.assert_array_equal(np.asarray(robot.axis[0]), [1.0, 0.0, 0.0])  # URDF's default axis
    lo, hi = np.asarray(robot.lower), np.asarray(robot.upper)
    assert np.isneginf(lo[:2]).all() and np.isposinf(hi[:2]).all()  # no <limit>, continuous
    np.testing.assert_array_equal([lo[2], hi[2]], [0.0, 0.3])
    assert np.isinf(np.asarray(robot.qd_max)[0]) and float(robot.qd_max[2]) == 2.0
    assert any("without <limit>" in s and "j1" in s for s in robot.notes)
    np.testing.assert_array_equal(np.asarray(robot.inertial[0]), 0.0)  # link b: no <inertial>, massless
    # prismatic joint along y: the tip slides by q; revolute j1 about x at the origin
    T = np.asarray(fk(robot, jnp.asarray([0.0, 0.0, 0.25])))
    np.testing.assert_allclose(T[:3, 3], [0.2, 0.25, 0.5], atol=1e-15)
    # a <limit> without lower/upper means 0 (URDF specification): the joint below d cannot move
    e = _robot(text, tip_link="e")
    assert float(e.lower[3]) == 0.0 == float(e.upper[3])


def test_zero_mass_with_an_inertia_is_a_pure_rotational_inertia():
    r = _robot(_urdf(_link("a") + _link("b", 0.0, xyz="0.3 0 0") + _link("c", 1.0) + _joint("j1", "a", "b")
                     + _joint("j2", "b", "c")))
    np.testing.assert_allclose(np.asarray(r.inertial[0]), [0, 0, 0, 0, 0.01, 0, 0, 0.01, 0, 0.01], atol=1e-15)
    assert any("<link name='b'>: mass 0 with a nonzero inertia" in s for s in r.notes)
    back = _robot(to_urdf(r))
    np.testing.assert_allclose(np.asarray(back.inertial), np.asarray(r.inertial), atol=1e-15)


def test_fixed_joints_fold_and_their_inertials_lump_into_the_moving_parent():
    m1, m2, off = 1.5, 0.5, np.array([0.0, 0.1, 0.2])
    text = _urdf(_link("base") + _link("l1", m1, xyz="0.1 0 0") + _link("flange", m2, xyz="0 0 0.05")
                 + _link("tcp") + _link("l0")
                 + _joint("fix0", "base", "l0", kind="fixed", xyz="0 0 0.3", axis=None, limit=None)
                 + _joint("j1", "l0", "l1", xyz="0 0 0.1")
                 + _joint("fix1", "l1", "flange", kind="fixed", xyz=" ".join(map(str, off)), rpy="0 0 1.5707963267948966",
                          axis=None, limit=None)
                 + _joint("fix2", "flange", "tcp", kind="fixed", xyz="0 0 0.1", axis=None, limit=None))
    robot = _robot(text)
    assert robot.n == 1 and robot.tool_name == "tcp" and robot.link_names == ("base", "l1")
    np.testing.assert_allclose(np.asarray(robot.T_parent_joint[0])[:3, 3], [0, 0, 0.4], atol=1e-15)  # fix0 folded
    np.testing.assert_allclose(np.asarray(robot.T_tool)[:3, 3], off + [0, 0, 0.1], atol=1e-15)  # fix1 + fix2
    P = np.asarray(robot.inertial[0])
    assert P[0] == pytest.approx(m1 + m2, rel=1e-15)
    c_flange = off + _rot("z", np.pi / 2) @ [0, 0, 0.05]  # flange COM in l1's frame
    np.testing.assert_allclose(P[1:4], m1 * np.array([0.1, 0, 0]) + m2 * c_flange, atol=1e-15)
    assert any("fix1" in s and "folded" in s for s in robot.notes)


def test_mimic_and_gripper_joints_are_left_out_and_mimic_on_the_chain_is_an_error():
    panda = _arms.arm("panda")
    assert panda.n == 7 and panda.tool_name == "panda_hand"
    assert set(panda.dropped_joints) == {"panda_finger_joint1", "panda_finger_joint2"}
    assert any("mimic" in s and "panda_finger_joint2 (follows panda_finger_joint1)" in s for s in panda.notes)
    # link 7 carries the hand and both fingers (URDF masses 0.735522 + 0.73 + 2 * 0.015)
    assert float(panda.inertial[6, 0]) == pytest.approx(0.735522 + 0.73 + 0.03, rel=1e-14)
    with pytest.raises(ValueError, match="mimic joint .* on the chain") as err:
        _robot(_arms.urdf_text("panda"), tip_link="panda_rightfinger")
    assert "\n" not in str(err.value)
    tcp = _robot(_arms.urdf_text("panda"), tip_link="panda_hand_tcp")
    np.testing.assert_allclose(np.asarray(tcp.T_tool)[:3, 3], [0, 0, 0.107 + 0.1034], atol=1e-12)


def test_one_arm_of_a_two_armed_tree():
    left, right = _arms.arm("tiago_left"), _arms.arm("tiago_right")
    assert left.joint_types[0] == "prismatic" and left.joint_names[1:] == tuple(f"arm_left_{i}_joint" for i in range(1, 8))
    assert right.link_names[0] == "torso_lift_link" and right.n == 7
    assert "arm_left_1_joint" in right.dropped_joints and "torso_lift_joint" in right.dropped_joints
    with pytest.raises(ValueError, match="moving branches .* give tip_link"):
        robots.from_urdf(_arms.TIAGO)
    with pytest.raises(ValueError, match="tip link 'arm_left_7_link' is not below base link 'arm_right_1_link'"):
        robots.from_urdf(_arms.TIAGO, base_link="arm_right_1_link", tip_link="arm_left_7_link")


BAD_URDFS = {
    "loop": (_link("a") + _link("b") + _link("c") + _joint("j1", "a", "b") + _joint("j2", "b", "c")
             + _joint("j3", "a", "c"), "<joint name='j3'>: link 'c' is already the child of joint 'j2'"),
    "floating": (_link("a") + _link("b") + _link("c") + _joint("j1", "a", "b", kind="floating", limit=None)
                 + _joint("j2", "b", "c"), "<joint name='j1'>: a floating joint cannot be part"),
    "planar": (_link("a") + _link("b") + _joint("j1", "a", "b", kind="planar"), "a planar joint cannot be part"),
    "undefined link": (_link("a") + _joint("j1", "a", "ghost"), "<joint name='j1'>: child link 'ghost' is not defined"),
    "negative mass": (_link("a") + _link("b", -1.0) + _joint("j1", "a", "b"), "<link name='b'> <inertial>: mass -1 is negative"),
    "not psd": (_link("a") + _link("b", 1.0, inertia=(0.1, 0.0, 0.0, -0.1, 0.0, 0.1)) + _joint("j1", "a", "b"),
                "<link name='b'> <inertial>: inertia is not positive semi-definite"),
    "triangle": (_link("a") + _link("b", 1.0, inertia=(1.0, 0.0, 0.0, 0.1, 0.0, 0.1)) + _joint("j1", "a", "b"),
                 "violate the triangle inequality"),
    "zero axis": (_link("a") + _link("b") + _joint("j1", "a", "b", axis="0 0 0"), "<axis xyz> is zero"),
    "bad number": (_link("a") + _link("b") + _joint("j1", "a", "b", xyz="0 x 0"), "<origin xyz='0 x 0'> is not"),
    "duplicate": (_link("a") + _link("a"), "link name 'a' is used twice"),
    "no moving joint": (_link("a") + _link("b") + _joint("f", "a", "b", kind="fixed", limit=None), "no moving joint"),
}


@pytest.mark.parametrize("case", list(BAD_URDFS))
def test_bad_urdf_gives_one_line_naming_the_element(case):
    body, match = BAD_URDFS[case]
    with pytest.raises(ValueError, match=match) as err:
        robots.from_urdf(_urdf(body))
    assert "\n" not in str(err.value)


def test_bad_files_and_arguments(tmp_path):
    for text, match in (("<robot><link name='a'>", "malformed XML"), ("<sdf/>", "root element is <sdf>, not <robot>"),
                        ('<robot xmlns:xacro="http://www.ros.org/wiki/xacro"><xacro:macro name="m"/></robot>', "xacro")):
        with pytest.raises(ValueError, match=match):
            robots.from_urdf(text)
    with pytest.raises(ValueError, match="URDF file not found: .*nope.urdf"):
        robots.from_urdf(tmp_path / "nope.urdf")
    with pytest.raises(ValueError, match="path_or_xml must be a file path"):
        robots.from_urdf(3.0)
    with pytest.raises(ValueError, match="base_link 'nope' is not a link of the file"):
        robots.from_urdf(_arms.ARMS["panda"][0], base_link="nope")
    p = tmp_path / "arm.urdf"
    p.write_bytes(_arms.urdf_text("ur5").encode())
    assert robots.from_urdf(str(p)).n == robots.from_urdf(_arms.urdf_text("ur5").encode()).n == 6


# --- every arm against Pinocchio and pytorch-kinematics ---------------------------------------------


@pytest.mark.parametrize("name", list(_arms.ARMS))
def test_arm_matches_pinocchio(name):
    robot = _arms.arm(name)
    ref = R.PinocchioChainRef(_arms.urdf_text(name), robot)
    np.testing.assert_allclose(np.asarray(robot.inertial), ref.inertial(), atol=1e-12)  # lumping = reduced model
    rng = np.random.default_rng(len(name))
    qs = R.random_q(robot, rng, _arms.N_Q)
    qd, qdd = rng.uniform(-2, 2, (2, _arms.N_Q, robot.n))
    pi = jnp.asarray(robot.inertial).reshape(-1)
    T, J, _, tau, M, Y = (np.asarray(x) for x in _arms.OUTPUTS_TRACED(
        robot, jnp.asarray(qs), jnp.asarray(qd), jnp.asarray(qdd), pi, jnp.asarray(ref.gravity_in_base)))
    for k in range(_arms.N_Q):
        T_p, J_p = ref.fk_jac(qs[k])
        np.testing.assert_allclose(T[k], T_p, atol=TOL_PIN_ARM)
        np.testing.assert_allclose(J[k], J_p, atol=TOL_PIN_ARM)
        np.testing.assert_allclose(tau[k], ref.rnea(qs[k], qd[k], qdd[k]), atol=TOL_PIN_ARM)
        np.testing.assert_allclose(M[k], ref.mass_matrix(qs[k]), atol=TOL_PIN_ARM)
        np.testing.assert_allclose(Y[k], ref.regressor(qs[k], qd[k], qdd[k]), atol=TOL_PIN_ARM)


@pytest.mark.parametrize("name", list(_arms.ARMS))
def test_arm_matches_pytorch_kinematics(name):
    import pytorch_kinematics as pk
    import torch

    robot = _arms.arm(name)
    chain = pk.build_serial_chain_from_urdf(_arms.urdf_text(name).encode(), robot.tool_name,
                                            robot.link_names[0]).to(dtype=torch.float64)
    assert chain.get_joint_parameter_names() == list(robot.joint_names)
    qs = R.random_q(robot, np.random.default_rng(1), _arms.N_Q)
    th = torch.as_tensor(qs)
    T_pk, J_pk = chain.forward_kinematics(th).get_matrix().numpy(), chain.jacobian(th).numpy()
    T, J = jax.vmap(lambda q: fk_and_jacobian(robot, q))(jnp.asarray(qs))  # the concrete form
    np.testing.assert_allclose(np.asarray(T), T_pk, atol=R.TOL_PK)
    np.testing.assert_allclose(np.asarray(J), J_pk, atol=R.TOL_PK)


# --- MJCF -----------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def panda_mjcf():
    return robots.from_mjcf(_arms.PANDA_MJCF, dtype=jnp.float64)


def test_mjcf_with_missing_meshes_loads_through_mjspec(panda_mjcf):
    import mujoco

    with pytest.raises(ValueError, match="panda_link0.obj"):  # MuJoCo itself refuses the file
        mujoco.MjModel.from_xml_path(str(_arms.PANDA_MJCF))
    r = panda_mjcf
    assert r.n == 7 and r.joint_names == tuple(f"panda_joint{i}" for i in range(1, 8)) and r.tool_name == "panda_hand"
    assert any("mesh" in s and "dropped" in s for s in r.notes)
    assert any("mimic" in s and "panda_finger_joint2" in s for s in r.notes)  # the <equality joint>
    np.testing.assert_array_equal(np.asarray(r.armature), [0.1] * 4 + [0.05] * 3)
    np.testing.assert_array_equal(np.asarray(r.damping), [1.0] * 4 + [0.5] * 3)
    np.testing.assert_array_equal(np.asarray(r.friction), [0.3] * 4 + [0.2] * 3)
    np.testing.assert_array_equal(np.asarray(r.tau_max), [87.0] * 4 + [12.0] * 3)


def test_mjcf_matches_mujoco_and_the_same_arms_urdf(panda_mjcf):
    import mujoco

    from jaxclutter.robot_io.mjcf import load_spec, strip_meshes

    spec, src = load_spec(_arms.PANDA_MJCF)
    strip_meshes(spec, src)
    m = spec.compile()
    d = mujoco.MjData(m)
    r, urdf = panda_mjcf, _arms.arm("panda")
    rng = np.random.default_rng(3)
    qs = R.random_q(r, rng, _arms.N_Q)
    qd, qdd = rng.uniform(-2, 2, (2, _arms.N_Q, r.n))
    pi = jnp.asarray(r.inertial).reshape(-1)
    g0 = jnp.asarray(m.opt.gravity)
    ours = [np.asarray(x) for x in _arms.OUTPUTS_TRACED(r, jnp.asarray(qs), jnp.asarray(qd), jnp.asarray(qdd), pi, g0)]
    theirs = [np.asarray(x) for x in _arms.OUTPUTS_TRACED(urdf, jnp.asarray(qs), jnp.asarray(qd), jnp.asarray(qdd),
                                                          jnp.asarray(urdf.inertial).reshape(-1), g0)]
    for a, b in zip(ours, theirs):  # same numbers, two file formats
        np.testing.assert_allclose(a, b, atol=TOL_MUJOCO)
    hand = m.body("panda_hand").id
    for k in range(_arms.N_Q):
        d.qpos[:], d.qvel[:] = 0.0, 0.0
        d.qpos[:7], d.qvel[:7] = qs[k], qd[k]  # fingers held at 0
        mujoco.mj_forward(m, d)
        d.qacc[:] = 0.0
        d.qacc[:7] = qdd[k]
        np.testing.assert_allclose(ours[0][k][:3, 3], d.xpos[hand], atol=TOL_MUJOCO)
        np.testing.assert_allclose(ours[0][k][:3, :3], d.xmat[hand].reshape(3, 3), atol=TOL_MUJOCO)
        jp, jr = np.zeros((3, m.nv)), np.zeros((3, m.nv))
        mujoco.mj_jacBody(m, d, jp, jr, hand)
        np.testing.assert_allclose(ours[1][k], np.concatenate([jp, jr])[:, :7], atol=TOL_MUJOCO)
        M = np.zeros((m.nv, m.nv))
        mujoco.mj_fullM(m, d, M)
        np.testing.assert_allclose(ours[4][k] + np.diag(r.armature), M[:7, :7], atol=TOL_MUJOCO)  # qM holds armature
        rne = np.zeros(m.nv)
        mujoco.mj_rne(m, d, 1, rne)  # rigid-body M qacc + bias (no armature, damping or friction)
        np.testing.assert_allclose(ours[3][k], rne[:7], atol=TOL_MUJOCO)


def test_bad_mjcf():
    body = ('<mujoco><asset><mesh name="m" file="m.obj"/></asset><worldbody><body name="b">'
            '<joint name="j" type="hinge"/><geom type="mesh" mesh="m"/></body></worldbody></mujoco>')
    with pytest.raises(ValueError, match="<body name='b'> takes its inertia from mesh geom .* give the body an <inertial>"):
        robots.from_mjcf(body)
    with pytest.raises(ValueError, match="MuJoCo cannot read it"):
        robots.from_mjcf("<mujoco><worldbody><body></mujoco>")
    ball = ('<mujoco><worldbody><body name="b"><inertial pos="0 0 0" mass="1" diaginertia="1 1 1"/>'
            '<joint name="j" type="ball"/></body></worldbody></mujoco>')
    with pytest.raises(ValueError, match="<joint name='j'>: a ball joint cannot be part"):
        robots.from_mjcf(ball)
    with pytest.raises(ValueError, match="tip_body 'nope' is not a link"):
        robots.from_mjcf(_arms.PANDA_MJCF, tip_body="nope")


# --- export -> import ------------------------------------------------------------------------------


@pytest.mark.parametrize("name", list(_arms.ARMS))
def test_urdf_round_trip_gives_the_same_robot(name):
    a = _arms.arm(name)
    b = robots.from_urdf(to_urdf(a), dtype=jnp.float64)
    assert (b.joint_names, b.link_names, b.tool_name, b.joint_types) == (a.joint_names, a.link_names, a.tool_name,
                                                                          a.joint_types)
    for field in ("T_parent_joint", "axis", "T_base", "T_tool", "T_joint_link", "inertial", "qd_max", "tau_max",
                  "lower", "upper"):  # unlimited joints: exported as +-1e4, read back as unlimited
        np.testing.assert_allclose(np.asarray(getattr(b, field)), np.asarray(getattr(a, field)), atol=TOL_ROUND_TRIP,
                                   err_msg=field)
    if a.damping is not None:
        np.testing.assert_array_equal(np.asarray(b.damping), np.asarray(a.damping))
