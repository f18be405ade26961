"""Tests of the speed-oriented kinematics pieces and of the benchmark's helpers (small sizes, < 10 s).

* ``jacobian_derivative`` (kinematic Hessian) against ``jax.jacfwd`` of the geometric Jacobian.
* CLIK's analytic manipulability gradient against ``jax.grad`` of the public ``manipulability``.
* The benchmark's (``jaxclutter.kinematics.benchmark``) NumPy CLIK against jaxclutter (independent code;
  its NumPy FK is ``kinematics.numpy_fk``, tested in tests/test_numpy_fk.py) and its table helper
  (the timers are ``jaxclutter.utils.bench``, tested in tests/test_bench.py).
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxclutter import robots
from jaxclutter.ik import CLIKConfig, clik_rollout
from jaxclutter.ik.clik import _kinematics
from jaxclutter.kinematics import benchmark as bench
from jaxclutter.kinematics import jacobian, manipulability
from jaxclutter.core.chain import jacobian_derivative, joint_axes
from jaxclutter.robot import Robot

# float64 analytic vs autodiff: both exact up to rounding of a few dozen operations.
TOL_F64 = 1e-10
# NumPy float64 CLIK vs jaxclutter over 15 steps: rounding only, amplified by the 6x6 solves.
TOL_CLIK_F64 = 1e-8


def _random_robot(seed: int, n: int) -> Robot:
    rng = np.random.default_rng(seed)
    return Robot.from_dh(rng.uniform(-0.5, 0.5, n), rng.uniform(-np.pi, np.pi, n), rng.uniform(-0.5, 0.5, n),
                         rng.uniform(-np.pi, np.pi, n), dtype=jnp.float64, name=f"rand{n}")


def _dh(robot):
    return {k: np.asarray(getattr(robot, k), np.float64) for k in ("a", "alpha", "d", "offset")}


@pytest.mark.parametrize("which", ["jaco2", "rand5"])
def test_jacobian_derivative_matches_jacfwd(which):
    robot = robots.jaco2(jnp.float64) if which == "jaco2" else _random_robot(3, 5)
    qs = jnp.asarray(np.random.default_rng(0).uniform(-np.pi, np.pi, (3, robot.n)))

    def both(q):
        _, z, _ = joint_axes(robot, q)
        H = jacobian_derivative(z, jacobian(robot, q)[:3])
        return H, jax.jacfwd(lambda qq: jacobian(robot, qq))(q)  # [:, i, j] = dJ[:, i]/dq_j

    H, H_ref = jax.jit(jax.vmap(both))(qs)
    assert H.shape == (3, 6, robot.n, robot.n)
    np.testing.assert_allclose(H, H_ref, atol=TOL_F64)


@pytest.mark.parametrize("which,task", [("jaco2", "pose"), ("planar3", "position2d")])
def test_clik_manipulability_gradient_matches_autodiff(which, task):
    robot = getattr(robots, which)(jnp.float64)
    cfg = CLIKConfig(task=task, secondary="manipulability")
    qs = jnp.asarray(np.random.default_rng(1).uniform(-2.0, 2.0, (4, robot.n)))

    def both(q):
        kin = _kinematics(robot, q, cfg, with_grad=True)
        w = lambda qq: manipulability(robot, qq, task)  # noqa: E731
        return kin.w_m, kin.dw_m, w(q), jax.grad(w)(q)

    w_m, dw_m, w_ref, dw_ref = jax.jit(jax.vmap(both))(qs)
    np.testing.assert_allclose(w_m, w_ref, rtol=1e-10)
    np.testing.assert_allclose(dw_m, dw_ref, atol=TOL_F64)


def test_clik_manipulability_finite_at_singularity():
    """Stretched planar arm: J J^T is singular; the old Cholesky gave NaN, the floored one does not."""
    robot = robots.planar3(jnp.float32)
    cfg = CLIKConfig(task="position2d", secondary="manipulability")
    kin = jax.jit(lambda q: _kinematics(robot, q, cfg, with_grad=True))(jnp.zeros(3, jnp.float32))
    assert bool(jnp.isfinite(kin.w_m)) and float(kin.w_m) < 1e-2
    assert bool(jnp.all(jnp.isfinite(kin.dw_m)))


@pytest.mark.parametrize("which,task,secondary", [("jaco2", "pose", "manipulability"),
                                                   ("planar3", "position2d", "none")])
def test_numpy_clik_matches_jaxclutter(which, task, secondary):
    robot = getattr(robots, which)(jnp.float64)
    q0, goal = bench.clik_inputs(robot, task, 4, seed=0)
    q0, goal = q0.astype(np.float64), goal.astype(np.float64)
    cfg = CLIKConfig(task=task, secondary=secondary, horizon=15)
    rollout = jax.jit(jax.vmap(clik_rollout, in_axes=(None, 0, 0, None)), static_argnums=3)
    out = rollout(robot, jnp.asarray(q0), jnp.asarray(goal), cfg)
    traj = bench.numpy_clik_rollout(_dh(robot), q0, goal, task, secondary, 15)
    np.testing.assert_allclose(np.moveaxis(traj, 0, 1), out.q, atol=TOL_CLIK_F64)
    assert float(np.max(np.abs(traj[-1] - traj[0]))) > 1e-3  # the rollout moved: the check is not vacuous


def test_rows_table():
    table = bench.rows_table([{"x": 1.23456, "y": None}, {"x": 2}], ["x", "y"])
    assert table.splitlines()[2:] == ["| 1.23 | - |", "| 2 | - |"]
