"""Tests of jaxclutter.dynamics against Pinocchio, closed forms and structural properties (float64)."""

from __future__ import annotations

import numpy as np
import pytest

import jax
import jax.numpy as jnp

try:  # only the tests against Pinocchio need it (marked needs_pinocchio); the others run without
    import pinocchio as pin
except ImportError:
    pin = None
needs_pinocchio = pytest.mark.skipif(pin is None, reason="needs pinocchio (the 'test' extra: pip install pin)")

from jaxclutter import robots  # noqa: E402
from jaxclutter import dynamics as dyn  # noqa: E402
from jaxclutter.dynamics import base_parameters  # noqa: E402
from jaxclutter.dynamics.inertia import (  # noqa: E402
    PIN_ORDER,
    inertial_from_com,
    random_physical,
    transform_inertial,
    transform_matrix,
)
from jaxclutter.robot import Robot  # noqa: E402
from jaxclutter.urdf import to_urdf  # noqa: E402
from jaxclutter.utils.se3 import dh_fixed_part  # noqa: E402

# float64 dynamics vs Pinocchio agree to rounding; torques are O(1-10) N m.
TIGHT = 1e-9
# float32 vs float64 reference (7 links, a few multiply-adds per term).
F32_RTOL = 2e-4
# The Jaco2 DH chain differs from the URDF by up to 3.3 mm (thesis Table 2.1 vs manufacturer URDF).
URDF_DH_MM = 5e-3
FIXTURE = __import__("pathlib").Path(__file__).parent / "fixtures" / "j2s7s300.urdf"

# Compiled once per robot structure (robot is a pytree argument): eager op-by-op calls of the
# scan-based functions cost seconds each on the 2-core CI machine.
rnea, regressor, mass_matrix = jax.jit(dyn.rnea), jax.jit(dyn.regressor), jax.jit(dyn.mass_matrix)
gravity, coriolis, bias_forces = jax.jit(dyn.gravity), jax.jit(dyn.coriolis), jax.jit(dyn.bias_forces)
regressor_batch = jax.jit(jax.vmap(dyn.regressor, in_axes=(None, 0, 0, 0)))
mass_matrix_jvp = jax.jit(lambda r, p, q, qd: jax.jvp(lambda x: dyn.mass_matrix(r, p, x), (q,), (qd,)))


@pytest.fixture(scope="module", autouse=True)
def _x64():
    prev = jax.config.jax_enable_x64
    jax.config.update("jax_enable_x64", True)
    yield
    jax.config.update("jax_enable_x64", prev)


def _random_robot(seed: int, n: int) -> Robot:
    rng = np.random.default_rng(seed)
    return Robot.from_dh(rng.uniform(-0.5, 0.5, n), rng.uniform(-np.pi, np.pi, n), rng.uniform(-0.5, 0.5, n),
                         rng.uniform(-np.pi, np.pi, n), inertial=random_physical(rng, n).reshape(n, 10),
                         name=f"random{seed}")


ROBOTS = {
    "jaco2": lambda: robots.jaco2(),
    "planar3": lambda: robots.planar3(),
    "random2": lambda: _random_robot(1, 2),
    "random5": lambda: _random_robot(2, 5),
    "random7": lambda: _random_robot(3, 7),
}


def _pin_model(robot: Robot):
    model = pin.buildModelFromXML(to_urdf(robot))
    assert model.nq == robot.n and model.nv == robot.n
    return model, model.createData()


def _pin_params_matrix(robot: Robot) -> np.ndarray:
    """(10n, 10n) block-diagonal map from our DH-frame parameters to Pinocchio's joint-frame ones.

    Pinocchio's joint i frame is the URDF link_i of to_urdf; DH frame i = link_i F_i, so
    T_link_DH = F_i (urdf.py module docstring).
    """
    n = robot.n
    G = np.zeros((10 * n, 10 * n))
    a, al, d = (np.asarray(x, float) for x in (robot.a, robot.alpha, robot.d))
    for i in range(n):
        G[10 * i:10 * i + 10, 10 * i:10 * i + 10] = transform_matrix(dh_fixed_part(a[i], al[i], d[i]))[PIN_ORDER]
    return G


def _states(seed: int, n: int, count: int):
    rng = np.random.default_rng(seed)
    return [tuple(rng.uniform(-2, 2, n) for _ in range(3)) for _ in range(count)]


def _pi(robot: Robot) -> jnp.ndarray:
    return jnp.asarray(robot.inertial).reshape(-1)


# ---------------------------------------------------------------- inertial parameters and models


@needs_pinocchio
def test_transform_inertial_matches_pinocchio_se3_action():
    rng = np.random.default_rng(0)
    for _ in range(5):
        p = random_physical(rng, 1)
        m, c = p[0], p[1:4] / p[0]
        L = np.array([[p[4], p[5], p[6]], [p[5], p[7], p[8]], [p[6], p[8], p[9]]])
        I_c = L - m * (c @ c * np.eye(3) - np.outer(c, c))
        M = pin.SE3.Random()
        ref = M.act(pin.Inertia(m, c, I_c)).toDynamicParameters()
        ours = transform_inertial(p, M.homogeneous)[PIN_ORDER]
        np.testing.assert_allclose(ours, ref, atol=TIGHT)


@needs_pinocchio
@pytest.mark.parametrize("name", ["jaco2", "planar3", "random5"])
def test_urdf_inertial_export_matches_pinocchio(name):
    robot = ROBOTS[name]()
    model, _ = _pin_model(robot)
    G = _pin_params_matrix(robot)
    ours = (G @ np.asarray(_pi(robot))).reshape(robot.n, 10)
    for i in range(robot.n):
        np.testing.assert_allclose(ours[i], model.inertias[i + 1].toDynamicParameters(), atol=TIGHT)


def _fixture_model():
    model = pin.buildModelFromUrdf(str(FIXTURE))
    ids = [model.getJointId(f"j2s7s300_joint_{i}") for i in range(1, 8)]
    return model, model.createData(), ids


def _fixture_q(model, ids, q_urdf):
    q = pin.neutral(model)
    for jid, qi in zip(ids, q_urdf):
        j = model.joints[jid]
        q[j.idx_q:j.idx_q + j.nq] = [np.cos(qi), np.sin(qi)] if j.nq == 2 else [qi]
    return q


@needs_pinocchio
def test_jaco2_urdf_table_matches_fixture_urdf():
    """The numbers typed into data/robots/jaco2.json equal the manufacturer URDF (Pinocchio parse)."""
    model, data, ids = _fixture_model()
    for (m, c, I_c), jid in zip(robots.jaco2_urdf_link_inertials(), ids):
        Y = model.inertias[jid]
        assert Y.mass == pytest.approx(m, rel=1e-12)
        np.testing.assert_allclose(Y.lever, c, atol=1e-12)
        np.testing.assert_allclose(Y.inertia, I_c, rtol=1e-6, atol=1e-12)
    rng = np.random.default_rng(1)
    for _ in range(5):
        q_u = rng.uniform(-np.pi, np.pi, 7)
        pin.forwardKinematics(model, data, _fixture_q(model, ids, q_u))
        ours = robots.jaco2_urdf_poses(q_u)
        for i, jid in enumerate(ids):
            np.testing.assert_allclose(ours[i + 1], data.oMi[jid].homogeneous, atol=1e-12)


def test_jaco2_dh_urdf_relative_pose_is_constant():
    rng = np.random.default_rng(2)
    dR, dp = robots.jaco2_frame_mismatch(rng.uniform(-np.pi, np.pi, (50, 7)))
    assert dR < 1e-12  # both frames are fixed to the same link: same rotation
    assert 1e-4 < dp < URDF_DH_MM  # the documented millimetre mismatch of the two chains, not zero


@needs_pinocchio
def test_jaco2_link_coms_agree_between_urdf_and_dh():
    """COMs in the base frame: Pinocchio on the manufacturer URDF vs our DH model."""
    from jaxclutter.kinematics import link_poses

    model, data, ids = _fixture_model()
    robot = robots.jaco2()
    P = np.asarray(robot.inertial)
    s, o = robots.jaco2_urdf_to_dh()
    rng = np.random.default_rng(3)
    worst = 0.0
    for _ in range(20):
        q_u = rng.uniform(-np.pi, np.pi, 7)
        pin.forwardKinematics(model, data, _fixture_q(model, ids, q_u))
        T = np.asarray(link_poses(robot, jnp.asarray(s * q_u + o)))
        for i, jid in enumerate(ids):
            com_urdf = data.oMi[jid].act(model.inertias[jid].lever)
            com_dh = T[i + 1, :3, :3] @ (P[i, 1:4] / P[i, 0]) + T[i + 1, :3, 3]
            worst = max(worst, float(np.linalg.norm(com_urdf - com_dh)))
    assert worst < URDF_DH_MM
    # masses are carried over unchanged
    np.testing.assert_allclose(P[:, 0], [model.inertias[j].mass for j in ids], rtol=1e-12)


def test_jaco2_gravity_vanishes_in_vertical_pose_and_planar3_rods():
    robot = robots.jaco2()
    assert np.max(np.abs(np.asarray(gravity(robot, _pi(robot), jnp.zeros(7))))) < 1e-12
    P = np.asarray(robots.planar3().inertial)
    np.testing.assert_allclose(P[:, 0], 1.0)
    np.testing.assert_allclose(P[:, 1], -0.5)  # COM half way back along the rod
    np.testing.assert_allclose(P[:, 9], 1.0 / 3.0 + 0.25 * 0.02**2, rtol=1e-12)  # m l^2/3 + m r^2/4


# ---------------------------------------------------------------- dynamics against Pinocchio


@needs_pinocchio
@pytest.mark.parametrize("name", list(ROBOTS))
def test_rnea_mass_matrix_regressor_match_pinocchio(name):
    robot = ROBOTS[name]()
    model, data = _pin_model(robot)
    G = _pin_params_matrix(robot)
    pi = _pi(robot)
    f_rnea = lambda q, qd, qdd: rnea(robot, pi, q, qd, qdd)  # noqa: E731
    f_M = lambda q: mass_matrix(robot, pi, q)  # noqa: E731
    f_Y = lambda q, qd, qdd: regressor(robot, q, qd, qdd)  # noqa: E731
    for q, qd, qdd in _states(10, robot.n, 4):
        tau_pin = pin.rnea(model, data, q, qd, qdd)
        np.testing.assert_allclose(f_rnea(q, qd, qdd), tau_pin, atol=TIGHT)
        M_pin = pin.crba(model, data, q)
        M_pin = np.triu(M_pin) + np.triu(M_pin, 1).T
        np.testing.assert_allclose(f_M(q), M_pin, atol=TIGHT)
        Y_pin = pin.computeJointTorqueRegressor(model, data, q, qd, qdd)
        np.testing.assert_allclose(f_Y(q, qd, qdd), Y_pin @ G, atol=TIGHT)


def test_closed_form_two_link_planar():
    """Spong's 2-link planar arm, gravity in the plane (g0 = (0, -g, 0)), rods with COM at lc."""
    m1, m2, l1, l2, lc1, lc2, I1, I2, g = 1.3, 0.7, 0.9, 0.6, 0.4, 0.25, 0.05, 0.02, 9.81
    inert = [inertial_from_com(m, [lc - l, 0, 0], np.diag([1e-3, I, I]))
             for m, l, lc, I in ((m1, l1, lc1, I1), (m2, l2, lc2, I2))]
    robot = Robot.from_dh([l1, l2], [0, 0], [0, 0], inertial=np.stack(inert))
    pi, g0 = _pi(robot), jnp.array([0.0, -g, 0.0])
    for q, qd, qdd in _states(11, 2, 5):
        c2, s2 = np.cos(q[1]), np.sin(q[1])
        M = np.array([[m1 * lc1**2 + m2 * (l1**2 + lc2**2 + 2 * l1 * lc2 * c2) + I1 + I2,
                       m2 * (lc2**2 + l1 * lc2 * c2) + I2],
                      [m2 * (lc2**2 + l1 * lc2 * c2) + I2, m2 * lc2**2 + I2]])
        h = -m2 * l1 * lc2 * s2
        Cqd = np.array([h * (2 * qd[0] * qd[1] + qd[1] ** 2), -h * qd[0] ** 2])
        gq = np.array([(m1 * lc1 + m2 * l1) * g * np.cos(q[0]) + m2 * lc2 * g * np.cos(q[0] + q[1]),
                       m2 * lc2 * g * np.cos(q[0] + q[1])])
        np.testing.assert_allclose(mass_matrix(robot, pi, q), M, atol=TIGHT)
        np.testing.assert_allclose(coriolis(robot, pi, q, qd), Cqd, atol=TIGHT)
        np.testing.assert_allclose(gravity(robot, pi, q, g0), gq, atol=TIGHT)
        np.testing.assert_allclose(rnea(robot, pi, q, qd, qdd, g0), M @ qdd + Cqd + gq, atol=TIGHT)
        np.testing.assert_allclose(regressor(robot, q, qd, qdd, g0) @ pi, M @ qdd + Cqd + gq, atol=TIGHT)


# ---------------------------------------------------------------- structural properties


@pytest.mark.parametrize("name", ["jaco2", "random5"])
def test_regressor_times_pi_equals_rnea_and_is_linear(name):
    robot = ROBOTS[name]()
    rng = np.random.default_rng(4)
    pi1, pi2 = (jnp.asarray(random_physical(rng, robot.n)) for _ in range(2))
    for q, qd, qdd in _states(12, robot.n, 3):
        Y = regressor(robot, q, qd, qdd)
        assert Y.shape == (robot.n, 10 * robot.n)
        np.testing.assert_allclose(Y @ pi1, rnea(robot, pi1, q, qd, qdd), atol=TIGHT)
        np.testing.assert_allclose(rnea(robot, pi1 + 2.5 * pi2, q, qd, qdd),
                                   rnea(robot, pi1, q, qd, qdd) + 2.5 * rnea(robot, pi2, q, qd, qdd), atol=TIGHT)
        # block upper triangular: joint j sees no parameters of links before it
        Yn = np.asarray(Y).reshape(robot.n, robot.n, 10)
        for j in range(robot.n):
            assert np.all(Yn[j, :j] == 0)


def test_mass_matrix_spd_on_many_configurations_and_equals_rnea_columns():
    robot = robots.jaco2()
    pi = _pi(robot)
    qs = jax.random.uniform(jax.random.PRNGKey(0), (2000, 7), minval=-np.pi, maxval=np.pi)
    M = jax.jit(jax.vmap(lambda q: dyn.mass_matrix(robot, pi, q)))(qs)
    np.testing.assert_allclose(M, jnp.swapaxes(M, 1, 2), atol=1e-15)
    lam = np.linalg.eigvalsh(np.asarray(M))
    assert lam.min() > 1e-5  # jaco2.md: min eigenvalue about 8e-5 kg m^2 on random q
    assert lam.max() < 3.0  # and max about 1.8
    z = jnp.zeros(7)
    cols = jax.vmap(lambda e: dyn.rnea(robot, pi, qs[0], z, e, jnp.zeros(3)), out_axes=1)(jnp.eye(7))
    np.testing.assert_allclose(M[0], cols, atol=TIGHT)


@pytest.mark.parametrize("name", ["jaco2", "random7"])
def test_passivity_qd_mdot_minus_2c_qd_is_zero(name):
    robot = ROBOTS[name]()
    pi = _pi(robot)
    for q, qd, _ in _states(13, robot.n, 4):
        q, qd = jnp.asarray(q), jnp.asarray(qd)
        _, Mdot = mass_matrix_jvp(robot, pi, q, qd)
        Cqd = bias_forces(robot, pi, q, qd) - gravity(robot, pi, q)
        np.testing.assert_allclose(Cqd, coriolis(robot, pi, q, qd), atol=TIGHT)
        val = qd @ Mdot @ qd - 2 * qd @ Cqd
        assert abs(float(val)) < TIGHT * (1 + float(qd @ Mdot @ qd) ** 2) ** 0.5
        assert abs(float(qd @ Mdot @ qd)) > 1e-6  # the check is not trivially 0 = 0


def test_forward_dynamics_inverts_rnea():
    robot = robots.jaco2()
    pi = _pi(robot)
    for q, qd, qdd in _states(14, 7, 2):
        tau = rnea(robot, pi, q, qd, qdd)
        np.testing.assert_allclose(dyn.forward_dynamics(robot, pi, q, qd, tau), qdd, atol=1e-7)


def test_vmap_jit_and_float32():
    robot = robots.jaco2()
    pi = _pi(robot)
    X = jax.random.normal(jax.random.PRNGKey(1), (3, 5, 7))
    Yb = regressor_batch(robot, X[0], X[1], X[2])
    tb = jax.jit(jax.vmap(lambda a, b, c: dyn.rnea(robot, pi, a, b, c)))(X[0], X[1], X[2])
    for i in (0, 4):
        np.testing.assert_allclose(Yb[i], regressor(robot, X[0, i], X[1, i], X[2, i]), atol=1e-12)
        np.testing.assert_allclose(tb[i], rnea(robot, pi, X[0, i], X[1, i], X[2, i]), atol=1e-12)
    r32 = robot.astype(jnp.float32)
    x32 = X.astype(jnp.float32)
    t32 = rnea(r32, pi.astype(jnp.float32), x32[0, 0], x32[1, 0], x32[2, 0])
    Y32 = regressor(r32, x32[0, 0], x32[1, 0], x32[2, 0])
    assert t32.dtype == jnp.float32 and Y32.dtype == jnp.float32
    scale = float(jnp.max(jnp.abs(tb[0])))
    np.testing.assert_allclose(t32, tb[0], atol=F32_RTOL * scale)
    np.testing.assert_allclose(Y32 @ pi.astype(jnp.float32), tb[0], atol=F32_RTOL * scale)


# ---------------------------------------------------------------- base parameters


@pytest.fixture(scope="module")
def jaco2_base():
    return base_parameters(robots.jaco2(), jax.random.PRNGKey(0), n_samples=300)


def test_jaco2_has_43_base_parameters_with_a_clear_rank_gap(jaco2_base):
    bp = jaco2_base
    assert bp.n_b == 43
    assert bp.r_diag[bp.n_b - 1] / bp.r_diag[0] > 1e-4 > 1e-10 > bp.r_diag[bp.n_b] / bp.r_diag[0]
    assert bp.K.shape == (43, 70) and sorted(bp.perm.tolist()) == list(range(70))
    assert len(bp.labels) == len(bp.symbolic) == len(bp.numeric) == 43
    counts = np.bincount(bp.groups, minlength=3)
    assert counts.sum() == 70 and counts[0] > 0 and counts[1] > 0 and counts[2] > 0
    # link 1 only rotates about its axis: only its inertia about that axis contributes (Table 2.3's beta_1)
    assert bp.symbolic[0] == "l_1yy + l_2zz"
    assert any("d_3^2" in s for s in bp.symbolic)  # DH lengths shown by name
    assert bp.groups[0] == 0 and bp.groups[10] == 0  # m_1, m_2: not identifiable


def test_base_model_reproduces_full_torques_and_is_deterministic(jaco2_base):
    bp = jaco2_base
    robot = robots.jaco2()
    pi = np.asarray(random_physical(np.random.default_rng(5), 7))
    X = jax.random.normal(jax.random.PRNGKey(7), (3, 20, 7))  # fresh samples, not those of the QR
    Y = np.asarray(regressor_batch(robot, X[0], X[1], X[2]))
    np.testing.assert_allclose(bp.base_regressor(Y) @ bp.pi_b(pi), Y @ pi, atol=1e-9)
    np.testing.assert_allclose(bp.base_regressor(Y) @ bp.K, Y, atol=1e-9)
    again = base_parameters(robot, jax.random.PRNGKey(0), n_samples=300)
    np.testing.assert_array_equal(again.K, bp.K)
    assert again.symbolic == bp.symbolic


def test_planar3_base_parameters_and_cli(capsys):
    from jaxclutter.cli import main

    bp = base_parameters(robots.planar3(), jax.random.PRNGKey(0), n_samples=200)
    assert bp.n_b == 7  # planar 3R with gravity normal to the plane: 3 n - 2
    assert main(["dynamics", "base-params", "--robot", "planar3", "--samples", "200"]) == 0
    out = capsys.readouterr().out
    assert "n_b = 7" in out and "beta_1" in out and "| m |" in out


# ---------------------------------------------------------------- bad input


def test_bad_input_raises_value_errors_naming_the_argument():
    robot = robots.jaco2()
    pi = _pi(robot)
    z = jnp.zeros(7)
    with pytest.raises(ValueError, match="pi_full"):
        dyn.rnea(robot, pi[:-1], z, z, z)
    with pytest.raises(ValueError, match="pi_full"):
        dyn.mass_matrix(robot, pi.reshape(7, 10), z)
    with pytest.raises(ValueError, match="qd must have shape"):
        dyn.rnea(robot, pi, z, jnp.zeros(6), z)
    with pytest.raises(ValueError, match="qdd"):
        dyn.regressor(robot, z, z, jnp.zeros((7, 1)))
    with pytest.raises(ValueError, match="^q "):
        dyn.gravity(robot, pi, jnp.zeros(8))
    with pytest.raises(ValueError, match="g0"):
        dyn.rnea(robot, pi, z, z, z, jnp.zeros(2))
    with pytest.raises(ValueError, match="qd contains NaN"):
        dyn.regressor(robot, z, z.at[0].set(jnp.nan), z)
    bad_mass = pi.at[10].set(-1.0)
    with pytest.raises(ValueError, match="pi_full: link 2 has non-physical mass"):
        dyn.forward_dynamics(robot, bad_mass, z, z, z)
    bad_inertia = pi.at[10 * 3 + 9].set(-0.5)
    with pytest.raises(ValueError, match="pi_full: link 4 inertia"):
        dyn.forward_dynamics(robot, bad_inertia, z, z, z)
    with pytest.raises(ValueError, match="tau"):
        dyn.forward_dynamics(robot, pi, z, z, jnp.zeros(3))
    with pytest.raises(ValueError, match="n_samples"):
        base_parameters(robot, jax.random.PRNGKey(0), n_samples=3)
    with pytest.raises(ValueError, match="robot must be float64"):
        base_parameters(robot.astype(jnp.float32), jax.random.PRNGKey(0))
    with pytest.raises(ValueError, match="T_new_old"):
        transform_inertial(np.asarray(pi[:10]), np.eye(3))
