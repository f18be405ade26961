"""FK, Jacobian and redundancy tools against Pinocchio, pytorch-kinematics, NumPy and autodiff."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import _kin_refs as R

TASKS = ("pose", "position", "position2d")
from jaxclutter import robots, to_urdf
from jaxclutter.kinematics import (
    damped_pinv,
    fk,
    fk_and_jacobian,
    jacobian,
    joint_limit_distance,
    joint_limit_grad,
    link_poses,
    manipulability,
    manipulability_grad,
    manipulability_of_jacobian,
    null_space_projector,
    position_and_jacobian,
    task_jacobian,
)

TOL_PROJECTOR = 1e-9
"""J N and N N - N for damping 0 in float64 at configurations with w_m > 1e-2: the pseudo-inverse
amplifies round-off by at most cond(J)^2 ~ 1e4, so ~1e-12 is typical; 1e-9 is a safe bound."""

N_Q = 4  # configurations per robot in the sweeps


def _named_robots():
    out = [("jaco2", robots.jaco2(jnp.float64)), ("planar3", robots.planar3(jnp.float64))]
    out += [(f"random{s}", R.random_dh_robot(s)) for s in range(R.N_RANDOM_ROBOTS)]
    return out


NAMED_ROBOTS = _named_robots()
FK_JAC_BATCH = R.jitted(jax.vmap(fk_and_jacobian, in_axes=(None, 0)))
FK_JIT = R.jitted(fk)
JAC_FWD_JIT = R.jitted(lambda r, q: jax.jacfwd(lambda qq: fk(r, qq))(q))
JAC_JIT = R.jitted(jacobian)
LINK_POSES_JIT = R.jitted(link_poses)
POS_JAC_JIT = R.jitted(position_and_jacobian)
TASK_JAC_JIT = {t: R.jitted(lambda r, q, t=t: task_jacobian(r, q, t)) for t in TASKS}
MANIP_JIT = {t: R.jitted(lambda r, q, t=t: manipulability(r, q, t)) for t in TASKS}
JL_JIT = R.jitted(joint_limit_distance)
JL_GRAD_JIT = R.jitted(joint_limit_grad)
MANIP_GRAD_JIT = {t: R.jitted(lambda r, q, t=t: manipulability_grad(r, q, t)) for t in TASKS}
ROBOT_IDS = [name for name, _ in NAMED_ROBOTS]


def test_random_robot_sweep_covers_every_n():
    ns = sorted({r.n for _, r in NAMED_ROBOTS if r.name.startswith("random")})
    assert ns == list(range(1, 9))
    assert sum(r.name.startswith("random") for _, r in NAMED_ROBOTS) >= 20


@pytest.mark.parametrize("robot", [r for _, r in NAMED_ROBOTS], ids=ROBOT_IDS)
def test_fk_and_jacobian_match_pinocchio_and_pytorch_kinematics(robot):
    urdf = to_urdf(robot)
    pin_ref = R.PinocchioRef(urdf)
    pk_ref = R.PytorchKinematicsRef(urdf)
    assert pin_ref.model.nq == robot.n and pin_ref.model.nv == robot.n
    qs = R.random_q(robot, np.random.default_rng(robot.n), N_Q)
    T, J = FK_JAC_BATCH(robot, jnp.asarray(qs, jnp.float64))
    T, J = np.asarray(T), np.asarray(J)
    assert T.dtype == np.float64 and J.shape == (N_Q, 6, robot.n)
    T_pk, J_pk = pk_ref.fk_jac(qs)
    np.testing.assert_allclose(T, T_pk, atol=R.TOL_PK, rtol=0)
    np.testing.assert_allclose(J, J_pk, atol=R.TOL_PK, rtol=0)
    for k, q in enumerate(qs):
        T_pin, J_pin = pin_ref.fk_jac(q)
        np.testing.assert_allclose(T[k], T_pin, atol=R.TOL_PIN, rtol=0)
        np.testing.assert_allclose(J[k], J_pin, atol=R.TOL_PIN, rtol=0)


@pytest.mark.parametrize("robot", [r for _, r in NAMED_ROBOTS[:10]], ids=ROBOT_IDS[:10])
def test_link_poses_match_numpy_dh_product(robot):
    q = R.random_q(robot, np.random.default_rng(7), 1)[0]
    q = jnp.asarray(q, jnp.float64)
    poses = np.asarray(LINK_POSES_JIT(robot, q))
    ref = R.numpy_dh_fk(robot, np.asarray(q))
    assert poses.shape == (robot.n + 1, 4, 4)
    np.testing.assert_allclose(poses, ref, atol=R.TOL_NUMPY, rtol=0)
    np.testing.assert_allclose(np.asarray(FK_JIT(robot, q)), ref[-1], atol=R.TOL_NUMPY, rtol=0)
    p, Rot, J = POS_JAC_JIT(robot, q)
    np.testing.assert_allclose(np.asarray(p), ref[-1][:3, 3], atol=R.TOL_NUMPY, rtol=0)
    np.testing.assert_allclose(np.asarray(Rot), ref[-1][:3, :3], atol=R.TOL_NUMPY, rtol=0)
    np.testing.assert_allclose(np.asarray(J), np.asarray(JAC_JIT(robot, q)), atol=1e-15, rtol=0)


def _rotation_rate_columns(dR: np.ndarray, Rot: np.ndarray) -> np.ndarray:
    """(3, n) angular-velocity columns from dR/dq (3, 3, n): omega_i = vee(dR_i R^T)."""
    return np.stack([R.skew_to_vec(dR[:, :, i] @ Rot.T) for i in range(dR.shape[2])], axis=1)


@pytest.mark.parametrize("robot", [r for _, r in NAMED_ROBOTS[:12]], ids=ROBOT_IDS[:12])
def test_jacobian_matches_jacfwd_and_finite_differences(robot):
    q = jnp.asarray(R.random_q(robot, np.random.default_rng(3), 1)[0], jnp.float64)
    J = np.asarray(JAC_JIT(robot, q))
    T = np.asarray(FK_JIT(robot, q))
    dT = np.asarray(JAC_FWD_JIT(robot, q))  # (4, 4, n)
    np.testing.assert_allclose(J[:3], dT[:3, 3], atol=R.TOL_AUTODIFF, rtol=0)
    np.testing.assert_allclose(J[3:], _rotation_rate_columns(dT[:3, :3], T[:3, :3]),
                               atol=R.TOL_AUTODIFF, rtol=0)
    # Central differences, one joint at a time, in float64.
    h = R.FD_STEP
    eye = np.eye(robot.n)
    dT_fd = np.stack([
        (np.asarray(FK_JIT(robot, q + h * eye[i])) - np.asarray(FK_JIT(robot, q - h * eye[i]))) / (2 * h)
        for i in range(robot.n)
    ], axis=-1)
    np.testing.assert_allclose(J[:3], dT_fd[:3, 3], atol=R.TOL_FD, rtol=0)
    np.testing.assert_allclose(J[3:], _rotation_rate_columns(dT_fd[:3, :3], T[:3, :3]),
                               atol=R.TOL_FD, rtol=0)


def _well_conditioned_q(robot, rows, rng, count, w_min=1e-2):
    """Random q whose task Jacobian has manipulability above w_min (rejection sampling)."""
    out = []
    while len(out) < count:
        q = R.random_q(robot, rng, 1)[0]
        J = np.asarray(JAC_JIT(robot, jnp.asarray(q, jnp.float64)))[rows]
        if np.sqrt(np.linalg.det(J @ J.T)) > w_min:
            out.append(q)
    return np.stack(out)


PROJECTOR_CASES = [("jaco2", "pose", slice(0, 6)), ("planar3", "position2d", slice(0, 2))] + [
    (f"random{s}", "position", slice(0, 3)) for s in (4, 7)  # n = 5 and 8 > 3 rows
]


@pytest.mark.parametrize("name,task,rows", PROJECTOR_CASES, ids=[c[0] for c in PROJECTOR_CASES])
def test_null_space_projector_properties(name, task, rows):
    robot = dict(NAMED_ROBOTS)[name]
    for q in _well_conditioned_q(robot, rows, np.random.default_rng(11), 3):
        J = np.asarray(TASK_JAC_JIT[task](robot, jnp.asarray(q, jnp.float64)))
        N = np.asarray(null_space_projector(jnp.asarray(J), 0.0))
        assert N.shape == (robot.n, robot.n)
        np.testing.assert_allclose(J @ N, 0.0, atol=TOL_PROJECTOR)
        np.testing.assert_allclose(N @ N, N, atol=TOL_PROJECTOR)
        np.testing.assert_allclose(N, N.T, atol=TOL_PROJECTOR)
        # Rank of the projector = n - m (trace of an orthogonal projector).
        assert np.trace(N) == pytest.approx(robot.n - J.shape[0], abs=TOL_PROJECTOR)
        # Pseudo-inverse: Moore-Penrose at damping 0, the damped formula of Eq. (2.19) otherwise.
        np.testing.assert_allclose(np.asarray(damped_pinv(jnp.asarray(J), 0.0)), np.linalg.pinv(J),
                                   atol=TOL_PROJECTOR)
        lam = 0.1
        ref = J.T @ np.linalg.solve(J @ J.T + lam**2 * np.eye(J.shape[0]), np.eye(J.shape[0]))
        np.testing.assert_allclose(np.asarray(damped_pinv(jnp.asarray(J), lam)), ref, atol=1e-12)
        # Damping makes N an approximate projector only: J N is then visibly non-zero.
        assert np.abs(J @ np.asarray(null_space_projector(jnp.asarray(J), lam))).max() > 1e-6


@pytest.mark.parametrize("name,task,rows", PROJECTOR_CASES[:3], ids=[c[0] for c in PROJECTOR_CASES[:3]])
def test_manipulability_and_gradient(name, task, rows):
    robot = dict(NAMED_ROBOTS)[name]
    pin_ref = R.PinocchioRef(to_urdf(robot))

    def w_pin(q):  # independent: Pinocchio's Jacobian, NumPy determinant
        J = pin_ref.fk_jac(q)[1][rows]
        return np.sqrt(np.linalg.det(J @ J.T))

    h = R.FD_STEP
    for q in _well_conditioned_q(robot, rows, np.random.default_rng(5), 2):
        qj = jnp.asarray(q, jnp.float64)
        w = float(MANIP_JIT[task](robot, qj))
        assert w == pytest.approx(w_pin(q), rel=1e-10)
        J = TASK_JAC_JIT[task](robot, qj)
        assert float(manipulability_of_jacobian(J)) == pytest.approx(w, rel=1e-10)
        g = np.asarray(MANIP_GRAD_JIT[task](robot, qj))
        g_fd = np.array([(w_pin(q + h * e) - w_pin(q - h * e)) / (2 * h) for e in np.eye(robot.n)])
        np.testing.assert_allclose(g, g_fd, atol=R.TOL_FD, rtol=1e-6)


def test_joint_limit_functional_closed_form_and_gradient(jaco2_64):
    robot = jaco2_64
    finite = np.asarray(robot.has_limits)
    lo = np.where(finite, np.asarray(robot.lower), 0.0)
    hi = np.where(finite, np.asarray(robot.upper), 0.0)
    assert finite.tolist() == [False, True, False, True, False, True, False]
    h = R.FD_STEP
    for q in R.random_q(robot, np.random.default_rng(2), 3):
        mid, rng_ = 0.5 * (lo + hi), hi - lo
        r = np.where(finite, (q - mid) / np.where(finite, rng_, 1.0), 0.0)
        w_ref = -np.sum(r**2) / (2 * robot.n)  # Eq. (2.25)
        g_ref = np.where(finite, -r / (robot.n * np.where(finite, rng_, 1.0)), 0.0)
        qj = jnp.asarray(q, jnp.float64)
        assert float(JL_JIT(robot, qj)) == pytest.approx(w_ref, rel=1e-12, abs=1e-15)
        g = np.asarray(JL_GRAD_JIT(robot, qj))
        np.testing.assert_allclose(g, g_ref, atol=1e-14)
        g_fd = np.array([
            (float(JL_JIT(robot, qj + h * e)) - float(JL_JIT(robot, qj - h * e))) / (2 * h)
            for e in np.eye(robot.n)
        ])
        np.testing.assert_allclose(g, g_fd, atol=R.TOL_FD)
    # Maximal (0) at the middle of the range, strictly negative elsewhere.
    mid_q = np.where(finite, 0.5 * (lo + hi), 1.234)
    assert float(joint_limit_distance(robot, jnp.asarray(mid_q))) == 0.0
    # Eager gradient equals the jitted one used above.
    np.testing.assert_allclose(np.asarray(joint_limit_grad(robot, jnp.asarray(mid_q + 0.1))),
                               np.asarray(JL_GRAD_JIT(robot, jnp.asarray(mid_q + 0.1))), atol=1e-15)
    assert float(joint_limit_distance(robot, jnp.asarray(mid_q + 0.1))) < 0.0


FUNCS = {
    "fk": lambda r, q: fk(r, q),
    "jacobian": lambda r, q: jacobian(r, q),
    "link_poses": lambda r, q: link_poses(r, q),
    "manipulability": lambda r, q: manipulability(r, q, "pose"),
    "manipulability_grad": lambda r, q: manipulability_grad(r, q, "pose"),
    "joint_limit_grad": lambda r, q: joint_limit_grad(r, q),
}


def _all_funcs(robot, q):
    return {name: f(robot, q) for name, f in FUNCS.items()}


def test_vmap_jit_and_dtypes(jaco2_64):
    """vmap(f)(xs)[i] == f(xs[i]) and jit(f) == f in float64; float32 runs and keeps float32.

    All functions go through one compiled program (a dict of outputs) to keep compile time low."""
    qs64 = jnp.asarray(R.random_q(jaco2_64, np.random.default_rng(9), 3), jnp.float64)
    single = jax.jit(_all_funcs)
    batched = jax.jit(jax.vmap(_all_funcs, in_axes=(None, 0)))(jaco2_64, qs64)
    singles = [single(jaco2_64, q) for q in qs64]
    robot32 = robots.jaco2(jnp.float32)
    out32 = jax.jit(jax.vmap(_all_funcs, in_axes=(None, 0)))(robot32, qs64.astype(jnp.float32))
    for name, f in FUNCS.items():
        b = np.asarray(batched[name])
        assert b.dtype == np.float64 and b.shape[0] == 3
        for i in range(3):
            np.testing.assert_allclose(b[i], np.asarray(singles[i][name]), atol=1e-13, rtol=1e-13, err_msg=name)
        # Eager == jit. Eager differentiation through the chain's lax.scan costs seconds per call
        # on CPU, so manipulability_grad's eager path is left to the task-check test below.
        if name != "manipulability_grad":
            np.testing.assert_allclose(np.asarray(f(jaco2_64, qs64[0])), b[0], atol=1e-13, rtol=1e-13,
                                       err_msg=name)
        assert out32[name].dtype == jnp.float32, name
        scale = max(1.0, float(np.abs(b).max()))
        np.testing.assert_allclose(np.asarray(out32[name]), b, atol=R.TOL_F32 * scale, rtol=0, err_msg=name)


def test_float32_q_on_float64_robot_keeps_q_dtype(jaco2_64):
    q = jnp.zeros(7, jnp.float32) + 0.3
    assert fk(jaco2_64, q).dtype == jnp.float32
    assert jacobian(jaco2_64, q.astype(jnp.float64)).dtype == jnp.float64


# --- bad input --------------------------------------------------------------------------------
@pytest.mark.parametrize("func", [fk, jacobian, link_poses, fk_and_jacobian, position_and_jacobian,
                                  joint_limit_distance, joint_limit_grad])
def test_wrong_q_shape_and_nan_raise(func, jaco2_64):
    with pytest.raises(ValueError, match=r"q must have shape \(7,\).*got \(6,\)"):
        func(jaco2_64, jnp.zeros(6, jnp.float64))
    with pytest.raises(ValueError, match=r"q must have shape \(7,\).*got \(2, 7\)"):
        func(jaco2_64, jnp.zeros((2, 7), jnp.float64))
    with pytest.raises(ValueError, match="q contains NaN"):
        func(jaco2_64, jnp.full(7, jnp.nan, jnp.float64))


@pytest.mark.parametrize("func", [task_jacobian, manipulability, manipulability_grad])
def test_unknown_task_raises(func, jaco2_64):
    with pytest.raises(ValueError, match="task must be one of"):
        func(jaco2_64, jnp.zeros(7, jnp.float64), "orientation")


def test_damped_pinv_rejects_bad_J():
    with pytest.raises(ValueError, match=r"J must be \(m, n\) with m <= n, got \(6, 3\)"):
        damped_pinv(jnp.zeros((6, 3), jnp.float64))
    with pytest.raises(ValueError, match=r"J must be \(m, n\)"):
        null_space_projector(jnp.zeros(3, jnp.float64))


@pytest.mark.parametrize("dtype,tol", [(jnp.float32, 1.5e-7), (jnp.float64, 4e-16)])
def test_sincos_matches_numpy(dtype, tol):
    """The joint-angle sin/cos (one Cody-Waite reduction, two polynomials) against float64 NumPy,
    over a few turns, far out (4e4 rad) and at the quadrant boundaries."""
    from jaxclutter.core.trig import sincos

    x = np.concatenate([np.random.default_rng(0).uniform(-20, 20, 20_000),
                        np.random.default_rng(1).uniform(-4e4, 4e4, 2_000),
                        np.arange(-8, 9) * np.pi / 4, [0.0, -0.0, 1e-30]]).astype(dtype)
    s, c = jax.jit(sincos)(jnp.asarray(x))
    assert s.dtype == dtype and c.dtype == dtype
    xx = x.astype(np.float64)
    np.testing.assert_allclose(np.asarray(s, np.float64), np.sin(xx), rtol=0, atol=tol)
    np.testing.assert_allclose(np.asarray(c, np.float64), np.cos(xx), rtol=0, atol=tol)
