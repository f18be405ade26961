"""Formulas written twice, once per backend, held to each other on random float64 inputs.

The lane-wise code (:mod:`jaxclutter.core.lanes`, :mod:`jaxclutter.ik.batched`) re-states a few
single-instance formulas so that they fold constants and run inside Pallas kernels. Each pair is
compared here directly, so a change to one copy that is not made to the other fails at once:

* quaternion of a rotation (``orientation.rotation_to_quat`` / ``lanes.rotation_to_quat``);
* quaternion product (``orientation.quat_multiply`` / ``lanes.quat_multiply``);
* CLIK task error (``clik.task_error`` / ``ik.batched.lane_task_error``), all three tasks;
* manipulability (``redundancy.manipulability``, ``manipulability_of_jacobian``, CLIK's Cholesky
  form and ``ik.batched.lane_manipulability``);
* joint-limit gradient (``redundancy.joint_limit_grad``, autodiff / ``ik.batched.joint_limit_grad_lanes``);
* one whole CLIK step for every secondary objective (``clik_step`` / ``ik.batched.lane_step``);
* ``rollout_ok`` / ``rollout_ok_lanes`` of the workspace labeller (the flags zeta themselves).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxclutter import robots
from jaxclutter.core import lanes as ln
from jaxclutter.core.chain import Frame
from jaxclutter.ik import batched as ikb
from jaxclutter.ik import clik
from jaxclutter.kinematics import orientation, redundancy

import _arms
import _kin_refs

TOL_TWIN = 1e-13
"""Same formulas, operations in a different order (x / |x| against x * (1 / |x|), folded zeros, exp of a
log-sum against a product): float64 round-off of a few dozen operations on O(1) values."""

TOL_STEP = 1e-12
"""One CLIK step: the round-off above amplified by the damped solve (condition number up to ~1e2 here)."""

B = 64


def _random_quats(rng, count):
    q = rng.normal(size=(count, 4))
    q[: count // 4, 0] = rng.uniform(-1e-3, 1e-3, count // 4)  # near-180-degree turns: the other pivots
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def _lanes_of(x):
    """(B, k) array -> tuple of k (B,) lanes."""
    return tuple(jnp.asarray(x[:, k]) for k in range(x.shape[1]))


def _rotations(rng, count):
    return np.stack([np.asarray(orientation.quat_to_rotation(q)) for q in _random_quats(rng, count)])


def test_rotation_to_quat_twins():
    R = _rotations(np.random.default_rng(0), B)
    ref = np.asarray(jax.vmap(orientation.rotation_to_quat)(jnp.asarray(R)))
    cols = [tuple(jnp.asarray(R[:, r, c]) for r in range(3)) for c in range(3)]
    got = np.stack(ln.rotation_to_quat(*cols), axis=1)
    # at w ~ 0 (180-degree turns) q and -q are the same rotation and round-off may pick either
    diff = np.minimum(np.abs(got - ref).max(1), np.abs(got + ref).max(1))
    assert diff.max() < TOL_TWIN
    same_sign = np.abs(ref[:, 0]) > 1e-9
    np.testing.assert_allclose(got[same_sign], ref[same_sign], atol=TOL_TWIN)


def test_quat_multiply_twins():
    rng = np.random.default_rng(1)
    a, b = _random_quats(rng, B), rng.normal(size=(B, 4))
    ref = np.asarray(jax.vmap(orientation.quat_multiply)(jnp.asarray(a), jnp.asarray(b)))
    got = np.stack(ln.quat_multiply(_lanes_of(a), _lanes_of(b)), axis=1)
    np.testing.assert_allclose(got, ref, atol=TOL_TWIN)


@pytest.mark.parametrize("task", ["pose", "position", "position2d"])
def test_task_error_twins(task):
    rng = np.random.default_rng(2)
    R, p = _rotations(rng, B), rng.uniform(-1, 1, (B, 3))
    m = clik.GOAL_SIZE[task]
    goal = np.concatenate([rng.uniform(-1, 1, (B, 3)), _random_quats(rng, B)], axis=1)[:, :m]
    cfg = clik.CLIKConfig(gain=7.0, gain_ori=3.0, task=task)

    def single(Ri, pi, gi):
        return clik.task_error(Frame(Ri[:, 0], Ri[:, 1], Ri[:, 2], pi), gi, cfg)

    e_ref, pe_ref, ang_ref = jax.vmap(single)(jnp.asarray(R), jnp.asarray(p), jnp.asarray(goal))
    col = lambda c: tuple(jnp.asarray(R[:, r, c]) for r in range(3))  # noqa: E731
    end = ln.LaneFrame(col(0), col(1), col(2), _lanes_of(p))
    e, pe, ang = ikb.lane_task_error(end, list(_lanes_of(goal)), task, ikb.concrete_gains(cfg))
    np.testing.assert_allclose(np.stack(e, axis=1), e_ref, atol=TOL_TWIN)
    np.testing.assert_allclose(pe, pe_ref, atol=TOL_TWIN)
    np.testing.assert_allclose(np.broadcast_to(ang, (B,)), ang_ref, atol=TOL_TWIN)


@pytest.mark.parametrize("task", ["pose", "position", "position2d"])
def test_manipulability_twins(task):
    robot = robots.jaco2(jnp.float64)
    q = jnp.asarray(np.random.default_rng(3).uniform(-2, 2, (B, 7)))
    rows = redundancy.TASK_ROWS[task]
    det = jax.vmap(lambda x: redundancy.manipulability(robot, x, task))(q)
    J = jax.vmap(lambda x: redundancy.task_jacobian(robot, x, task))(q)
    logdet = jax.vmap(redundancy.manipulability_of_jacobian)(J)
    cfg = clik.CLIKConfig(task=task)
    chol = jax.vmap(lambda x: clik._kinematics(robot, x, cfg, with_grad=False).w_m)(q)
    Jl = [[J[:, r, i] for i in range(7)] for r in range(rows.stop)]
    _, lanes = ikb.lane_manipulability(Jl, float(jnp.finfo(jnp.float64).eps))
    for w in (logdet, chol, lanes):
        np.testing.assert_allclose(w, det, rtol=1e-10, atol=TOL_TWIN)  # det: relative round-off of J J^T


def test_joint_limit_grad_twins():
    rng = np.random.default_rng(4)
    for robot in (robots.jaco2(jnp.float64), robots.planar3(jnp.float64), _kin_refs.random_dh_robot(5), _arms.arm("tiago_left")):
        q = rng.uniform(-3, 3, (B, robot.n))
        ref = jax.vmap(lambda x: redundancy.joint_limit_grad(robot, x))(jnp.asarray(q))
        got = ikb.joint_limit_grad_lanes(ln.chain_constants(robot), list(_lanes_of(q)), float(jnp.finfo(jnp.float64).tiny))
        np.testing.assert_allclose(np.stack([np.broadcast_to(g, (B,)) for g in got], axis=1), ref, atol=TOL_TWIN)


@pytest.mark.parametrize("secondary", clik.SECONDARY)
@pytest.mark.parametrize("name,task", [("jaco2", "pose"), ("planar3", "position2d"), ("tiago_left", "position")])
def test_clik_step_twins(name, task, secondary):
    """Also on a URDF arm with a prismatic joint and a general start frame (TIAGo++ torso + left arm)."""
    robot = _arms.arm(name) if name in _arms.ARMS else getattr(robots, name)(jnp.float64)
    rng = np.random.default_rng(5)
    q = rng.uniform(-1.5, 1.5, (B, robot.n))
    m = clik.GOAL_SIZE[task]
    goal = np.concatenate([rng.uniform(-0.5, 0.5, (B, 3)), _random_quats(rng, B)], axis=1)[:, :m]
    cfg = clik.CLIKConfig(task=task, secondary=secondary, k0=2.0)
    q_ref, info_ref = jax.vmap(lambda a, b: clik.clik_step(robot, a, b, cfg))(jnp.asarray(q), jnp.asarray(goal))
    fi = jnp.finfo(jnp.float64)
    q_got, info = ikb.lane_step(ln.chain_constants(robot), list(_lanes_of(q)), list(_lanes_of(goal)), task, secondary,
                                ikb.concrete_gains(cfg), float(fi.eps), float(fi.tiny))
    np.testing.assert_allclose(np.stack(q_got, axis=1), q_ref, atol=TOL_STEP)
    for got, ref in zip(info, info_ref):
        np.testing.assert_allclose(np.broadcast_to(got, (B,)), ref, atol=TOL_STEP)


@pytest.mark.slow
def test_rollout_ok_twins():
    from jaxclutter.workspace import labels

    robot = robots.planar3(jnp.float64)
    rng = np.random.default_rng(6)
    q0 = rng.uniform(-2, 2, (B, 3))
    goal = rng.uniform(-2.5, 2.5, (B, 2))
    cfgs = labels.LabelConfig(horizon=80, gain=20.0).clik_configs()  # short: error x0.8 per step
    ref = jax.jit(jax.vmap(lambda a, b: labels.rollout_ok(robot, a, b, cfgs, 0.1)))(q0, goal)
    got = jax.jit(lambda a, b: labels.rollout_ok_lanes(robot, a, b, cfgs, 0.1))(q0, goal)
    assert 0 < np.asarray(ref).mean() < 1  # both outcomes occur
    np.testing.assert_array_equal(got, ref)
