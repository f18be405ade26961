"""IK to a tolerance (jaxclutter.ik.solve): the while-loop solver and the compacting batched solver.

References: forward kinematics of the returned joints (an independent check of "reached"), and the
two solvers against each other on the same problems.
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxclutter as jc
from jaxclutter.ik.solve import BatchSolveConfig, make_ik_solver, newton_config, solve_ik
from jaxclutter.kinematics import quat_angle, rotation_to_quat

jax.config.update("jax_enable_x64", True)

B = 40


def _problems(robot, B, seed, reachable=True):
    rng = np.random.default_rng(seed)
    q_goal = rng.uniform(-1.0, 1.0, (B, robot.n))
    q0 = q_goal + rng.normal(0.0, 0.3, (B, robot.n))
    T = jax.vmap(lambda q: jc.fk(robot, q))(jnp.asarray(q_goal))
    goal = np.concatenate([np.asarray(T[:, :3, 3]), np.asarray(jax.vmap(rotation_to_quat)(T[:, :3, :3]))], 1)
    if not reachable:
        # 2 m from the base in the same direction: beyond the Jaco2's reach of about 0.9 m
        goal[:, :3] *= 2.0 / np.linalg.norm(goal[:, :3], axis=1, keepdims=True)
    return q0, goal


def _fk_errors(robot, q, goal):
    T = jax.vmap(lambda x: jc.fk(robot, x))(jnp.asarray(q))
    pe = np.linalg.norm(np.asarray(T[:, :3, 3]) - goal[:, :3], axis=1)
    quat = np.asarray(jax.vmap(rotation_to_quat)(T[:, :3, :3]))
    oe = np.asarray(jax.vmap(quat_angle)(jnp.asarray(quat), jnp.asarray(goal[:, 3:])))
    return pe, oe


@pytest.fixture(scope="module")
def jaco2():
    return jc.robots.jaco2()


def test_while_loop_solver_reaches_fk_goals_and_stops_early(jaco2):
    q0, goal = _problems(jaco2, B, 0)
    cfg = newton_config()
    sol = jax.jit(jax.vmap(lambda a, b: solve_ik(jaco2, a, b, cfg, max_iters=200)))(q0, goal)
    reached = np.asarray(sol.reached)
    assert reached.all()
    pe, oe = _fk_errors(jaco2, sol.q, goal)
    assert (pe <= cfg.tol_pos).all() and (oe <= cfg.tol_ori * (1 + 1e-9)).all()
    np.testing.assert_allclose(pe, np.asarray(sol.pos_err), atol=1e-12)
    it = np.asarray(sol.iterations)
    # Gauss-Newton steps: tens of steps, not the ~130 of the default gain (0.9 error ratio per step).
    assert np.median(it) < 40 and it.min() >= 1


def test_unreachable_goals_stop_at_max_iters_unreached(jaco2):
    q0, goal = _problems(jaco2, 8, 1, reachable=False)
    sol = jax.vmap(lambda a, b: solve_ik(jaco2, a, b, newton_config(), max_iters=25))(q0, goal)
    assert not np.asarray(sol.reached).any()
    assert (np.asarray(sol.iterations) == 25).all()


@pytest.mark.parametrize("backend", ["lanes", "vmap"])
def test_batched_solver_compacts_and_agrees_with_fk(jaco2, backend):
    q0, goal = _problems(jaco2, B, 2)
    q0[:4] = q0[:4] + 2.5  # far starts: these stay open for more rounds than the rest
    goal_far = _problems(jaco2, 3, 3, reachable=False)[1]
    goal = np.concatenate([goal, goal_far])
    q0 = np.concatenate([q0, q0[:3]])
    cfg = BatchSolveConfig(clik=newton_config(chunk=4), max_iters=120, backend=backend, min_batch=16)
    solver = make_ik_solver(jaco2, cfg)
    sol = solver(q0, goal)
    assert sol.reached[:B].mean() >= 0.95 and not sol.reached[B:].any()
    pe, oe = _fk_errors(jaco2, sol.q, goal)
    np.testing.assert_allclose(pe, sol.pos_err, atol=1e-10)
    ok = sol.reached
    assert (pe[ok] <= cfg.clik.tol_pos).all() and (oe[ok] <= cfg.clik.tol_ori * (1 + 1e-9)).all()
    assert (sol.iterations % 4 == 0).all() and (sol.iterations[B:] == 120).all()
    assert sol.iterations[:B].min() < sol.iterations[:4].max()  # easy problems left early
    # A second call reuses the compiled chunks and gives the same answer.
    again = solver(q0, goal)
    np.testing.assert_array_equal(again.q, sol.q)


def test_bad_inputs(jaco2):
    with pytest.raises(ValueError, match="max_iters"):
        solve_ik(jaco2, jnp.zeros(7), jnp.r_[0.3, 0, 0.5, 1, 0, 0, 0], newton_config(), max_iters=-1)
    with pytest.raises(ValueError, match="goal"):
        solve_ik(jaco2, jnp.zeros(7), jnp.zeros(3), newton_config())
    with pytest.raises(ValueError, match="min_batch"):
        BatchSolveConfig(min_batch=0)
    solver = make_ik_solver(jaco2, BatchSolveConfig(backend="vmap", min_batch=4))
    with pytest.raises(ValueError, match="q0 must have shape"):
        solver(np.zeros((3, 6)), np.zeros((3, 7)))
    with pytest.raises(ValueError, match="NaN"):
        solver(np.zeros((2, 7)), np.full((2, 7), np.nan))
