"""Robot models: the tables typed into data/robots, and the Jaco2 DH model against the
manufacturer's URDF (tests/fixtures/j2s7s300.urdf, see tests/fixtures/README.md)."""

import json
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import _kin_refs as R
from jaxclutter import robots
from jaxclutter.kinematics import fk
from jaxclutter.robot import Robot
from jaxclutter.urdf import to_urdf as robots_urdf

URDF_FIXTURE = Path(__file__).parent / "fixtures" / "j2s7s300.urdf"
URDF_EE_FRAME = "j2s7s300_end_effector"

TOL_DH_VS_URDF_POS = 3.5e-3
"""[m] The thesis DH model (Table 2.1) is an idealisation of the URDF: the URDF splits the 9.8 mm
wrist offset over two joints and has a 1.6 mm lateral offset at joint 2, so the end effectors
differ by 1.6-3.3 mm depending on q (jaco2.md); 3.5 mm bounds that and catches any wrong sign or
pi offset in the joint mapping (those move the end effector by centimetres or more)."""

TOL_REL_ROTATION = 1e-9
"""The DH and URDF chains have parallel joint axes, so the relative rotation of the two end
frames is exactly constant; 1e-9 allows float64 round-off over two 7-joint chains."""

# Thesis Table 2.1, typed here independently of data/robots/jaco2.json.
TABLE_2_1_D = [0.2755, 0.0, -0.410, -0.0098, -0.3111, 0.0, 0.2638]
TABLE_2_1_ALPHA = [np.pi / 2] * 6 + [0.0]
N_Q = 40


@pytest.fixture(scope="module")
def urdf_model():
    """Pinocchio model of the manufacturer's URDF and the index of its end-effector frame."""
    import pinocchio as pin

    model = pin.buildModelFromUrdf(str(URDF_FIXTURE))
    return pin, model, model.createData(), model.getFrameId(URDF_EE_FRAME)


def urdf_fk(urdf_model, q_urdf: np.ndarray) -> np.ndarray:
    """(4, 4) pose of the URDF end-effector frame at arm joint angles q_urdf (7,), fingers at 0."""
    pin, model, data, fid = urdf_model
    qp = pin.neutral(model)
    for j in range(7):
        jid = model.getJointId(f"j2s7s300_joint_{j + 1}")
        iq = model.idx_qs[jid]
        if model.nqs[jid] == 2:  # continuous joint: (cos, sin)
            qp[iq:iq + 2] = [np.cos(q_urdf[j]), np.sin(q_urdf[j])]
        else:
            qp[iq] = q_urdf[j]
    pin.framesForwardKinematics(model, data, qp)
    return data.oMf[fid].homogeneous.copy()


def urdf_limits(urdf_model):
    """URDF arm joint limits (7,) each, None-free: NaN for continuous joints."""
    _, model, _, _ = urdf_model
    lo, hi = np.full(7, np.nan), np.full(7, np.nan)
    for j in range(7):
        jid = model.getJointId(f"j2s7s300_joint_{j + 1}")
        if model.nqs[jid] == 1:  # revolute with limits
            iq = model.idx_qs[jid]
            lo[j], hi[j] = model.lowerPositionLimit[iq], model.upperPositionLimit[iq]
    return lo, hi


def wrap_into(x, lo):
    """x shifted by a multiple of 2 pi into [lo, lo + 2 pi)."""
    return lo + np.mod(x - lo, 2 * np.pi)


def test_planar3_table():
    r = robots.planar3(jnp.float64)
    assert r.n == 3 and r.name == "planar3" and r.a.dtype == jnp.float64
    np.testing.assert_array_equal(np.asarray(r.a), [1.0, 1.0, 1.0])
    np.testing.assert_array_equal(np.asarray(r.alpha), 0.0)
    np.testing.assert_array_equal(np.asarray(r.d), 0.0)
    np.testing.assert_allclose(np.asarray(r.lower), -2 * np.pi / 3, rtol=1e-15)
    np.testing.assert_allclose(np.asarray(r.upper), 2 * np.pi / 3, rtol=1e-15)
    assert robots.planar3(jnp.float32).a.dtype == jnp.float32
    # Closed form: a stretched planar arm reaches x = 3 m; folded at +90 deg, (1, 1, 0) + ...
    T = np.asarray(fk(r, jnp.asarray([0.0, np.pi / 2, 0.0], jnp.float64)))
    np.testing.assert_allclose(T[:3, 3], [1.0, 2.0, 0.0], atol=1e-15)


def test_jaco2_table_2_1_and_limits():
    r = robots.jaco2(jnp.float64)
    assert r.n == 7 and r.name == "jaco2"
    np.testing.assert_array_equal(np.asarray(r.a), 0.0)
    np.testing.assert_allclose(np.asarray(r.d), TABLE_2_1_D, rtol=0, atol=0)
    np.testing.assert_allclose(np.asarray(r.alpha), TABLE_2_1_ALPHA, rtol=1e-15)
    np.testing.assert_array_equal(np.asarray(r.offset), 0.0)
    assert r.has_limits.tolist() == [False, True, False, True, False, True, False]
    deg_lo, deg_hi = np.rad2deg(np.asarray(r.lower)), np.rad2deg(np.asarray(r.upper))
    np.testing.assert_allclose(deg_lo[[1, 3, 5]], [-133.0, 30.0, -115.0], atol=1e-9)
    np.testing.assert_allclose(deg_hi[[1, 3, 5]], [133.0, 330.0, 115.0], atol=1e-9)
    # q = 0 is the folded vertical pose. With every alpha = pi/2 and theta = 0 the z axes of
    # frames 0..6 are +z, -y, -z, +y, +z, -y, -z, so p = sum d_i z_{i-1} in closed form:
    d1, d2, d3, d4, d5, d6, d7 = TABLE_2_1_D
    T = np.asarray(fk(r, jnp.zeros(7, jnp.float64)))
    np.testing.assert_allclose(T[:3, 3], [0.0, -d2 + d4 - d6, d1 - d3 + d5 - d7], atol=1e-15)
    np.testing.assert_allclose(T[:3, 2], [0.0, 0.0, -1.0], atol=1e-15)  # tool pointing down


def test_urdf_fixture_loads_with_expected_dimensions(urdf_model):
    _, model, _, fid = urdf_model
    assert (model.nq, model.nv) == (17, 13)
    assert fid < model.nframes


def test_jaco2_dh_matches_manufacturer_urdf(urdf_model):
    """Random q in the URDF limits: DH end effector within 3.5 mm, relative rotation constant."""
    robot = robots.jaco2(jnp.float64)
    s, o = robots.jaco2_urdf_to_dh()
    lo_u, hi_u = urdf_limits(urdf_model)
    rng = np.random.default_rng(0)
    q_u = rng.uniform(np.where(np.isnan(lo_u), -np.pi, lo_u), np.where(np.isnan(hi_u), np.pi, hi_u), (N_Q, 7))
    q_dh = s * q_u + o
    T_dh = np.asarray(jax.jit(jax.vmap(fk, in_axes=(None, 0)))(robot, jnp.asarray(q_dh)))
    T_u = np.stack([urdf_fk(urdf_model, q) for q in q_u])
    dist = np.linalg.norm(T_dh[:, :3, 3] - T_u[:, :3, 3], axis=1)
    assert dist.max() < TOL_DH_VS_URDF_POS, dist.max()
    assert dist.max() > 1e-4  # the models are genuinely different (not the same chain twice)
    R_rel = np.einsum("bji,bjk->bik", T_u[:, :3, :3], T_dh[:, :3, :3])  # R_u^T R_dh
    np.testing.assert_allclose(R_rel, np.broadcast_to(R_rel[0], R_rel.shape), atol=TOL_REL_ROTATION)
    # The tool (approach) axes coincide: the constant rotation is about z.
    np.testing.assert_allclose(R_rel[0][:, 2], [0.0, 0.0, 1.0], atol=TOL_REL_ROTATION)
    # The reach is large, so a wrong mapping would fail by far: flipping one sign does.
    for j in range(7):
        s_bad = s.copy()
        s_bad[j] = -s_bad[j]
        T_bad = np.asarray(fk(robot, jnp.asarray(s_bad * q_u[1] + o)))
        assert np.linalg.norm(T_bad[:3, 3] - T_u[1][:3, 3]) > 10 * TOL_DH_VS_URDF_POS or np.abs(
            T_bad[:3, :3].T @ T_u[1][:3, :3] - R_rel[0].T).max() > 1e-3


def test_jaco2_limits_map_between_urdf_and_dh(urdf_model):
    robot = robots.jaco2(jnp.float64)
    s, o = robots.jaco2_urdf_to_dh()
    lo_u, hi_u = urdf_limits(urdf_model)
    lo_dh, hi_dh = robots.jaco2_limits_dh()
    np.testing.assert_array_equal(lo_dh, np.asarray(robot.lower))
    np.testing.assert_array_equal(hi_dh, np.asarray(robot.upper))
    limited = ~np.isnan(lo_u)
    assert limited.tolist() == robot.has_limits.tolist()  # continuous <-> unlimited
    # The data table holds the URDF's numbers.
    table = json.loads((robots.data_dir() / "robots" / "jaco2.json").read_text())["urdf_joints"]
    np.testing.assert_array_equal(np.asarray([x for x in table["lower"] if x is not None]), lo_u[limited])
    np.testing.assert_array_equal(np.asarray([x for x in table["upper"] if x is not None]), hi_u[limited])
    rng = np.random.default_rng(1)
    for j in np.nonzero(limited)[0]:
        assert hi_dh[j] - lo_dh[j] == pytest.approx(hi_u[j] - lo_u[j], abs=1e-12)
        assert -np.pi < 0.5 * (lo_dh[j] + hi_dh[j]) <= np.pi  # centred in (-pi, pi]
        # URDF -> DH: inside maps inside (modulo 2 pi), outside maps outside.
        inside_u = rng.uniform(lo_u[j], hi_u[j], 200)
        outside_u = rng.uniform(hi_u[j], lo_u[j] + 2 * np.pi, 200)
        for qu, expect in ((inside_u, True), (outside_u, False)):
            qd = wrap_into(s[j] * qu + o[j], lo_dh[j])
            assert np.all((qd <= hi_dh[j] + 1e-12) == expect), (j, expect)
        # DH -> URDF: the same in the other direction.
        inside_dh = rng.uniform(lo_dh[j], hi_dh[j], 200)
        outside_dh = rng.uniform(hi_dh[j], lo_dh[j] + 2 * np.pi, 200)
        for qd, expect in ((inside_dh, True), (outside_dh, False)):
            qu = wrap_into(s[j] * (qd - o[j]), lo_u[j])
            assert np.all((qu <= hi_u[j] + 1e-12) == expect), (j, expect)
        # The end points map onto each other.
        ends = np.sort(wrap_into(s[j] * np.array([lo_u[j], hi_u[j]]) + o[j], lo_dh[j] - 1e-9))
        np.testing.assert_allclose(ends, [lo_dh[j], hi_dh[j]], atol=1e-9)


def test_jaco2_in_dh_limits_agrees_with_urdf_in_its_limits(urdf_model):
    """A q inside the DH limits maps to a URDF q inside the URDF limits with the same pose."""
    robot = robots.jaco2(jnp.float64)
    s, o = robots.jaco2_urdf_to_dh()
    lo_u, hi_u = urdf_limits(urdf_model)
    q_dh = R.random_q(robot, np.random.default_rng(2), 10)
    q_u = s * (q_dh - o)
    limited = ~np.isnan(lo_u)
    q_u[:, limited] = wrap_into(q_u[:, limited], lo_u[limited])
    assert np.all(q_u[:, limited] >= lo_u[limited]) and np.all(q_u[:, limited] <= hi_u[limited])
    T_dh = np.asarray(jax.jit(jax.vmap(fk, in_axes=(None, 0)))(robot, jnp.asarray(q_dh)))
    for k in range(len(q_dh)):
        dist = np.linalg.norm(T_dh[k, :3, 3] - urdf_fk(urdf_model, q_u[k])[:3, 3])
        assert dist < TOL_DH_VS_URDF_POS


def test_missing_and_corrupt_tables_raise(tmp_path, monkeypatch):
    import jaxclutter.utils.data as data  # the tables are read only through it

    (tmp_path / "robots").mkdir()
    (tmp_path / "robots" / "broken.json").write_text("{not json")
    monkeypatch.setattr(data, "data_root", lambda: tmp_path)
    load = robots._load_table.__wrapped__  # bypass the cache
    with pytest.raises(FileNotFoundError, match=r"robots/nothere\.json is missing"):
        load("nothere")
    with pytest.raises(ValueError, match=r"broken\.json is not valid JSON"):
        load("broken")


def test_joint_speed_and_torque_ratings_reach_the_model():
    """qd_max / tau_max come from the table's URDF velocity / effort (jaco2) and are absent for planar3."""
    table = robots._load_table("jaco2")["urdf_joints"]
    r = robots.jaco2(jnp.float64)
    np.testing.assert_array_equal(np.asarray(r.qd_max), table["velocity"])
    np.testing.assert_array_equal(np.asarray(r.tau_max), table["effort"])
    assert r.astype(jnp.float32).tau_max.dtype == jnp.float32
    p = robots.planar3()
    assert p.qd_max is None and p.tau_max is None
    import re

    limits = lambda robot: np.array(re.findall(r'effort="([^"]+)" velocity="([^"]+)"', robots_urdf(robot)), float)  # noqa: E731
    np.testing.assert_array_equal(limits(r), np.stack([table["effort"], table["velocity"]], 1))  # URDF export
    np.testing.assert_array_equal(limits(p), [[1000.0, 100.0]] * 3)  # unrated: the placeholders


def test_bad_ratings_raise():
    with pytest.raises(ValueError, match=r"qd_max must have shape \(2,\)"):
        Robot.from_dh([1, 1], [0, 0], [0, 0], qd_max=[1.0])
    with pytest.raises(ValueError, match="tau_max must be > 0"):
        Robot.from_dh([1, 1], [0, 0], [0, 0], tau_max=[1.0, 0.0])
    with pytest.raises(ValueError, match="qd_max must be > 0"):
        Robot.from_dh([1, 1], [0, 0], [0, 0], qd_max=[1.0, np.nan])
