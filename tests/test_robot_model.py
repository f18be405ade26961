"""The general chain model: DH tables give what the DH recursion gave, and any chain agrees with
independent references.

* Equality with the frozen DH code (``jaxclutter.testing.dh_reference``, the library's recursion as it
  was before the general model): FK, Jacobian, link poses, RNEA, M(q), the regressor and the base
  parameters of the Jaco2, the planar arm and random DH tables, through both forms of the chain (a
  concrete robot and a traced one, :mod:`jaxclutter.core.chain`).
* Modified DH and prismatic DH joints against NumPy products of the textbook matrices.
* Random general chains (random placements, axes of every kind, mixed revolute/prismatic joints, a
  base and a tool transform, link frames away from the joint frames) against Pinocchio on their
  exported URDF, both forms against each other, the kinematic Hessian against autodiff, and
  gradients with respect to the robot's arrays against finite differences.
"""

from __future__ import annotations

import dataclasses
import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import _arms
import _kin_refs as R
from jaxclutter import dynamics as dyn
from jaxclutter import robots, to_urdf
from jaxclutter.core.chain import jacobian_derivative, joint_axes
from jaxclutter.dynamics.inertia import random_physical
from jaxclutter.kinematics import fk, fk_and_jacobian, link_poses
from jaxclutter.robot import Robot
from jaxclutter.testing import dh_reference as D

TOL_SAME_MODEL = 1e-12
"""The general model against the frozen DH recursion, float64: the same chain evaluated by a
different sequence of the same operations (z-x-z split of constant transforms, folded rotations)."""

TOL_PIN_GENERAL = 1e-10
"""Random general chains against Pinocchio (float64) on the exported URDF: 17 printed digits, round-off
over 6 joints with lever arms below 1 m and masses below 3 kg; measured max about 1e-13."""

N_Q = _arms.N_Q


def _dh_outputs(arm, q, qd, qdd, pi, g0):
    p, Rot, J = D.position_and_jacobian(arm, q)
    T = jnp.eye(4, dtype=q.dtype).at[:3, :3].set(Rot).at[:3, 3].set(p)
    return (T, J, D.link_poses(arm, q), D.rnea(arm, pi, q, qd, qdd, g0), D.mass_matrix(arm, pi, q),
            D.regressor(arm, q, qd, qdd, g0))


_OUT_TRACED = _arms.OUTPUTS_TRACED
_OUT_DH = jax.jit(jax.vmap(_dh_outputs, in_axes=(None, 0, 0, 0, None, None)))


def _concrete(robot):
    """The outputs with the robot closed over (concrete form), compiled once per robot."""
    return jax.jit(jax.vmap(lambda q, qd, qdd, pi, g0: _arms.outputs(robot, q, qd, qdd, pi, g0),
                            in_axes=(0, 0, 0, None, None)))


def _states(robot, seed):
    rng = np.random.default_rng(seed)
    q = R.random_q(robot, rng, N_Q)
    return (jnp.asarray(q),) + tuple(jnp.asarray(rng.uniform(-2, 2, (N_Q, robot.n))) for _ in range(2))


N_BASE = 60  # states for the base-parameter check (W has 420 rows for 70 columns)


@functools.lru_cache(maxsize=None)
def _dh_case(name):
    """(robot, states, general-model outputs {form: outputs}, frozen DH outputs) at N_BASE states
    (computed once: the equality and base-parameter tests share the compilations). The traced form
    only for the Jaco2 (its compilation is shared with the 7-joint URDF arms); planar3 in the concrete
    form, the one its users run."""
    robot = robots.jaco2(jnp.float64) if name == "jaco2" else robots.planar3(jnp.float64)
    from jaxclutter.dynamics.base_params import random_states

    q, qd, qdd = random_states(jax.random.PRNGKey(3), robot.n, N_BASE)
    pi = jnp.asarray(robot.inertial).reshape(-1)
    g0 = jnp.asarray([0.0, 0.0, -9.81])
    ref = _OUT_DH(D.dh_arm(robot), q, qd, qdd, pi, g0)
    forms = {"concrete": _concrete(robot)(q, qd, qdd, pi, g0)}
    if name == "jaco2":
        forms["traced"] = _OUT_TRACED(robot, q[:N_Q], qd[:N_Q], qdd[:N_Q], pi, g0)
    return robot, (q, qd, qdd), forms, ref


@pytest.mark.parametrize("name", ["jaco2", "planar3"])
def test_dh_tables_give_what_the_dh_recursion_gave(name):
    _, _, forms, ref = _dh_case(name)
    labels = ("T", "J", "link_poses", "rnea", "M", "regressor")
    for form, got in forms.items():
        for lab, a, b in zip(labels, got, ref):
            np.testing.assert_allclose(np.asarray(a), np.asarray(b)[:len(a)], atol=TOL_SAME_MODEL, rtol=0,
                                       err_msg=f"{name} {form} {lab}")


def test_jaco2_base_parameters_are_those_of_the_dh_regressor():
    """The same samples' regressor through the same QR procedure: the frozen DH regressor's W and the
    general model's give the same base parameters (and base_parameters' own sampling gives them too)."""
    from jaxclutter.dynamics.base_params import base_parameters

    robot, _, forms, ref = _dh_case("jaco2")
    W_dh, W_new = (np.asarray(x[5]).reshape(-1, 70) for x in (ref, forms["concrete"]))
    frozen = base_parameters(robot, None, W=W_dh)
    new = base_parameters(robot, None, W=W_new)
    assert frozen.n_b == new.n_b == 43
    np.testing.assert_array_equal(new.base_idx, frozen.base_idx)
    np.testing.assert_allclose(new.K, frozen.K, atol=1e-9)
    assert new.symbolic == frozen.symbolic
    with pytest.raises(ValueError, match=r"W must have shape \(rows, 70\)"):
        base_parameters(robot, None, W=W_dh[:, :5])


# --- DH variants against NumPy products of the textbook matrices ----------------------------------


def _craig(a, alpha, theta, d):
    ca, sa, ct, st = np.cos(alpha), np.sin(alpha), np.cos(theta), np.sin(theta)
    return np.array([[ct, -st, 0, a], [st * ca, ct * ca, -sa, -sa * d], [st * sa, ct * sa, ca, ca * d], [0, 0, 0, 1]])


def _standard(a, alpha, theta, d):
    ca, sa, ct, st = np.cos(alpha), np.sin(alpha), np.cos(theta), np.sin(theta)
    return np.array([[ct, -st * ca, st * sa, a * ct], [st, ct * ca, -ct * sa, a * st], [0, sa, ca, d], [0, 0, 0, 1]])


@pytest.mark.parametrize("convention", ["standard", "modified"])
def test_dh_variants_with_prismatic_joints_match_textbook_products(convention):
    rng = np.random.default_rng(11)
    n = 5
    a, d = rng.uniform(-0.5, 0.5, n), rng.uniform(-0.5, 0.5, n)
    alpha, off = rng.uniform(-np.pi, np.pi, n), rng.uniform(-np.pi, np.pi, n)
    types = ["revolute", "prismatic", "revolute", "prismatic", "revolute"]
    make = Robot.from_dh if convention == "standard" else Robot.from_mdh
    robot = make(a, alpha, d, off, joint_types=types, dtype=jnp.float64)
    mat = _standard if convention == "standard" else _craig
    f = jax.jit(jax.vmap(lambda x: (fk(robot, x), link_poses(robot, x))))
    qs = rng.uniform(-1, 1, (N_Q, n))
    T, L = (np.asarray(x) for x in f(jnp.asarray(qs)))
    for k, q in enumerate(qs):
        acc, frames = np.eye(4), [np.eye(4)]
        for i in range(n):
            th, di = (q[i] + off[i], d[i]) if types[i] == "revolute" else (off[i], d[i] + q[i])
            acc = acc @ mat(a[i], alpha[i], th, di)
            frames.append(acc)
        np.testing.assert_allclose(T[k], acc, atol=TOL_SAME_MODEL)
        np.testing.assert_allclose(L[k], np.stack(frames), atol=TOL_SAME_MODEL)  # link frames = DH (Craig) frames


# --- random general chains -----------------------------------------------------------------------

GENERAL_TYPES = ("revolute", "prismatic", "revolute", "revolute", "prismatic", "revolute")


def _random_rotation(rng):
    Q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    return Q * np.sign(np.linalg.det(Q))


def random_general_robot(seed: int) -> Robot:
    """A random 6-joint chain: random placements (some axis-aligned, as in URDFs), axes from +-x/y/z
    and random directions, GENERAL_TYPES, random base, tool and link frames, random inertials."""
    rng = np.random.default_rng(500 + seed)
    n = len(GENERAL_TYPES)
    T, C = [], []
    for i in range(n):
        Rm = _random_rotation(rng) if i % 2 else np.eye(3)[:, rng.permutation(3)] * [1, 1, 1]
        if np.linalg.det(Rm) < 0:
            Rm[:, 0] *= -1
        T.append(np.block([[Rm, rng.uniform(-0.4, 0.4, (3, 1))], [np.zeros((1, 3)), np.ones((1, 1))]]))
        C.append(np.block([[_random_rotation(rng), rng.uniform(-0.2, 0.2, (3, 1))], [np.zeros((1, 3)), np.ones((1, 1))]])
                 if i % 3 == 1 else np.eye(4))
    axes = [np.eye(3)[rng.integers(3)] * rng.choice([-1, 1]) if i % 2 == 0 else rng.normal(size=3) for i in range(n)]
    pose = lambda: np.block([[_random_rotation(rng), rng.uniform(-0.3, 0.3, (3, 1))], [np.zeros((1, 3)), np.ones((1, 1))]])  # noqa: E731
    return Robot.from_transforms(np.stack(T), np.stack(axes), GENERAL_TYPES, T_base=pose(), T_tool=pose(),
                                 T_joint_link=np.stack(C), inertial=random_physical(rng, n).reshape(n, 10),
                                 name=f"general{seed}", dtype=jnp.float64)


@functools.lru_cache(maxsize=None)
def _general(seed):
    return random_general_robot(seed)


@pytest.mark.parametrize("seed", [0, 1])
def test_general_chains_match_pinocchio(seed):
    robot = _general(seed)
    urdf = to_urdf(robot)
    ref = R.PinocchioChainRef(urdf, robot, in_world=True)
    q, qd, qdd = _states(robot, seed)
    pi = jnp.asarray(robot.inertial).reshape(-1)
    g0 = jnp.asarray(ref.gravity_in_base)
    T, J, _, tau, M, Y = (np.asarray(x) for x in _OUT_TRACED(robot, q, qd, qdd, pi, g0))
    for k in range(N_Q):
        args = (np.asarray(q[k]), np.asarray(qd[k]), np.asarray(qdd[k]))
        T_p, J_p = ref.fk_jac(args[0])
        np.testing.assert_allclose(T[k], T_p, atol=TOL_PIN_GENERAL)
        np.testing.assert_allclose(J[k], J_p, atol=TOL_PIN_GENERAL)
        np.testing.assert_allclose(tau[k], ref.rnea(*args), atol=TOL_PIN_GENERAL)
        np.testing.assert_allclose(M[k], ref.mass_matrix(args[0]), atol=TOL_PIN_GENERAL)
        # the regressor about our link frames: Pinocchio's is about the joint frames (exported inertials)
        Y_p = ref.regressor(*args)
        np.testing.assert_allclose(Y[k] @ np.asarray(pi), Y_p @ ref.inertial().reshape(-1), atol=TOL_PIN_GENERAL)
    if seed == 0:  # the concrete form on the same chain
        got = _concrete(robot)(q, qd, qdd, pi, g0)
        for a, b in zip(got, (T, J, None, tau, M, Y)):
            if b is not None:
                np.testing.assert_allclose(np.asarray(a), b, atol=TOL_SAME_MODEL)


def test_kinematic_hessian_with_prismatic_joints_matches_autodiff():
    robot = _general(2)
    q = jnp.asarray(_states(robot, 5)[0][0])

    def jac(x):
        return fk_and_jacobian(robot, x)[1]

    _, z, _ = joint_axes(robot, q)
    H = jacobian_derivative(z, jac(q)[:3], tuple(robot.revolute))
    np.testing.assert_allclose(np.asarray(H), np.asarray(jax.jacfwd(jac)(q)), atol=1e-12)


def test_gradients_with_respect_to_the_robot_match_finite_differences():
    """The traced form is smooth in the placements and axes where the z-x-z split is not (planar3's
    parallel axes); central differences through the same traced form."""
    robot = robots.planar3(jnp.float64)
    q = jnp.asarray([0.3, -0.7, 1.1])

    @jax.jit
    def f(T_pj, axis):
        r = dataclasses.replace(robot, T_parent_joint=T_pj, axis=axis)
        return jnp.sum(fk(r, q)[:3, :] ** 2)

    g_T, g_a = jax.jit(jax.grad(f, argnums=(0, 1)))(robot.T_parent_joint, robot.axis)
    assert np.all(np.isfinite(np.asarray(g_T))) and np.all(np.isfinite(np.asarray(g_a)))
    h = 1e-6
    for idx in ((0, 0, 3), (2, 1, 2), (1, 0, 1)):
        e = jnp.zeros_like(robot.T_parent_joint).at[idx].set(h)
        fd = (f(robot.T_parent_joint + e, robot.axis) - f(robot.T_parent_joint - e, robot.axis)) / (2 * h)
        np.testing.assert_allclose(float(g_T[idx]), float(fd), atol=1e-6)
    for idx in ((0, 1), (2, 0)):
        e = jnp.zeros_like(robot.axis).at[idx].set(h)
        fd = (f(robot.T_parent_joint, robot.axis + e) - f(robot.T_parent_joint, robot.axis - e)) / (2 * h)
        np.testing.assert_allclose(float(g_a[idx]), float(fd), atol=1e-6)


def test_rnea_forms_agree_and_differentiate():
    """rnea runs its cumulative-sum form on one configuration and its scan form under vmap and in
    derivatives: the two agree, and grad matches central differences (on the TIAGo++'s torso and left
    arm: a prismatic joint, link frames away from the step frames)."""
    robot = _arms.arm("tiago_left")
    pi = jnp.asarray(robot.inertial).reshape(-1)
    q, qd, qdd = _states(robot, 7)
    one = jax.jit(dyn.rnea)
    g0 = jnp.asarray([0.0, 0.0, -9.81])  # rnea's default
    batched = _OUT_TRACED(robot, q, qd, qdd, pi, g0)[3]  # vmap: the scan form (compiled for the Pinocchio test)
    for k in range(N_Q):
        np.testing.assert_allclose(np.asarray(one(robot, pi, q[k], qd[k], qdd[k])), np.asarray(batched[k]),
                                   atol=TOL_SAME_MODEL * 100)  # torques up to ~2e3 N (the torso lift)
        np.testing.assert_allclose(np.asarray(dyn.rnea(robot, pi, q[k], qd[k], qdd[k])), np.asarray(batched[k]),
                                   atol=TOL_SAME_MODEL * 100)  # concrete robot, eager
    f = jax.jit(lambda x: jnp.sum(jnp.sin(dyn.rnea(robot, pi, x, qd[0], qdd[0]))))
    g = np.asarray(jax.jit(jax.grad(lambda x: jnp.sum(jnp.sin(dyn.rnea(robot, pi, x, qd[0], qdd[0])))))(q[0]))
    h = 1e-6
    fd = [(float(f(q[0] + h * e)) - float(f(q[0] - h * e))) / (2 * h) for e in jnp.eye(robot.n)]
    np.testing.assert_allclose(g, fd, atol=1e-5)


def test_base_parameters_of_a_urdf_arm_with_a_prismatic_joint():
    """Numerical QR on any chain: the TIAGo++ torso lift (prismatic) and left arm, parameters about the
    URDF link frames; the base model reproduces fresh samples' regressor and torques."""
    from jaxclutter.dynamics import base_parameters
    from jaxclutter.dynamics.base_params import random_states

    robot = _arms.arm("tiago_left")
    bp = base_parameters(robot, jax.random.PRNGKey(1), n_samples=40)
    n = robot.n
    assert 10 < bp.n_b < 10 * n and bp.K.shape == (bp.n_b, 10 * n)
    assert bp.r_diag[bp.n_b] / bp.r_diag[0] < 1e-10 < bp.r_diag[bp.n_b - 1] / bp.r_diag[0]  # a clear rank gap
    # the prismatic first joint: its link's inertia and first moment act on no joint (it only translates)
    assert all(bp.groups[k] == 0 for k in range(1, 10))
    q, qd, qdd = random_states(jax.random.PRNGKey(2), n, N_Q)
    pi = np.asarray(robot.inertial).reshape(-1)
    Y = np.asarray(_arms.OUTPUTS_TRACED(robot, q, qd, qdd, jnp.asarray(pi), jnp.asarray([0.0, 0.0, -9.81]))[5])
    Y = Y.reshape(-1, 10 * n)
    np.testing.assert_allclose(bp.base_regressor(Y) @ bp.K, Y, atol=1e-8)
    np.testing.assert_allclose(bp.base_regressor(Y) @ bp.pi_b(pi), Y @ pi, atol=1e-8)

