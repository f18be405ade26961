"""Closed-loop IK (Eq. 2.26-2.27): one step against a NumPy implementation of the law, rollouts that
reach reachable goals and report unreachable ones, and null-space objectives that do their job."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import _kin_refs as R
from jaxclutter import robots
from jaxclutter.ik import CLIKConfig, clik_rollout, clik_step
from jaxclutter.kinematics import fk, joint_limit_distance, rotation_to_quat

TOL_STEP = 1e-9
"""[rad] One CLIK step vs the NumPy law in float64. The reference gets dw_m/dq by central
differences (error ~1e-10 x k0), everything else is round-off (~1e-15); the step is times dt."""

B_REACH, B_UNREACH = 10, 4  # seeded batch sizes
SECONDARIES = ("none", "manipulability", "joint_limits")
K0 = {"planar3": 1.0, "jaco2": 10.0}
"""Secondary gains: w_m of the Jaco2 (~0.04) is small, so its gradient needs k0 = 10 for the
null-space motion to change w_m visibly in 300 steps; both still converge on every seeded goal."""

ROLLOUT = jax.jit(jax.vmap(clik_rollout, in_axes=(None, 0, 0, None)))
WJL = jax.jit(jax.vmap(joint_limit_distance, in_axes=(None, 0)))
TASK = {"planar3": "position2d", "jaco2": "pose"}


def goal_of(robot, q, task):
    """Task goal of the FK image of q: (2,) planar position or (7,) [p; quaternion]."""
    T = fk(robot, q)
    if task == "position2d":
        return T[:2, 3]
    return jnp.concatenate([T[:3, 3], rotation_to_quat(T[:3, :3])])


def make_batch(name, dtype):
    """Seeded starts and goals: B_REACH reachable (FK images of random q in the limits) followed by
    B_UNREACH unreachable ones (planar: 3.2-4 m from the base, reach 3 m; Jaco2: 2-3 m away, reach
    about 1.3 m)."""
    robot = getattr(robots, name)(dtype)
    rng = np.random.default_rng(42)
    task = TASK[name]
    q0 = R.random_q(robot, rng, B_REACH + B_UNREACH)
    q_goal = R.random_q(robot, rng, B_REACH)
    goals = [np.asarray(goal_of(robot, jnp.asarray(q, dtype), task)) for q in q_goal]
    for _ in range(B_UNREACH):
        direction = rng.normal(size=3 if task == "pose" else 2)
        direction /= np.linalg.norm(direction)
        if task == "pose":
            quat = Rotation.random(random_state=rng).as_quat()[[3, 0, 1, 2]]
            goals.append(np.concatenate([rng.uniform(2.0, 3.0) * direction, quat]))
        else:
            goals.append(rng.uniform(3.2, 4.0) * direction)
    return robot, jnp.asarray(q0, dtype), jnp.asarray(np.stack(goals), dtype)


@pytest.fixture(scope="module")
def rollouts():
    """{(robot name, secondary): (robot, q0, goals, cfg, Rollout)} in float64, one compile each."""
    out = {}
    for name in ("planar3", "jaco2"):
        robot, q0, goals = make_batch(name, jnp.float64)
        for sec in SECONDARIES:
            cfg = CLIKConfig(task=TASK[name], secondary=sec, k0=K0[name])
            out[(name, sec)] = (robot, q0, goals, cfg, ROLLOUT(robot, q0, goals, cfg))
    return out


@pytest.mark.parametrize("name", ["planar3", "jaco2"])
@pytest.mark.parametrize("secondary", SECONDARIES)
def test_reaches_reachable_and_flags_unreachable(rollouts, name, secondary):
    robot, q0, goals, cfg, ro = rollouts[(name, secondary)]
    T1 = cfg.horizon + 1
    assert ro.q.shape == (B_REACH + B_UNREACH, T1, robot.n) and ro.q.dtype == jnp.float64
    assert ro.pos_err.shape == ro.ori_err.shape == ro.w_m.shape == (B_REACH + B_UNREACH, T1)
    np.testing.assert_array_equal(np.asarray(ro.q[:, 0]), np.asarray(q0))
    reached = np.asarray(ro.reached)
    assert reached[:B_REACH].all(), np.asarray(ro.pos_err[:B_REACH, -1])
    assert not reached[B_REACH:].any()
    # "reached" means the final errors are within tolerance, measured independently here.
    T_end = np.stack([R.numpy_dh_fk(robot, np.asarray(q))[-1] for q in ro.q[:, -1]])
    dims = 2 if cfg.task == "position2d" else 3
    pos_err = np.linalg.norm(np.asarray(goals)[:, :dims] - T_end[:, :dims, 3], axis=1)
    np.testing.assert_allclose(np.asarray(ro.pos_err[:, -1]), pos_err, atol=1e-12)
    assert np.all(pos_err[:B_REACH] <= cfg.tol_pos)
    if cfg.task == "pose":
        for k in range(B_REACH):
            Rg = Rotation.from_quat(np.asarray(goals[k, 3:])[[1, 2, 3, 0]])
            angle = (Rg * Rotation.from_matrix(T_end[k, :3, :3]).inv()).magnitude()
            assert angle <= cfg.tol_ori
            assert float(ro.ori_err[k, -1]) == pytest.approx(angle, abs=1e-7)
    # Unreachable: the error cannot drop below the distance beyond the workspace.
    reach = 3.0 if name == "planar3" else 1.3
    beyond = np.linalg.norm(np.asarray(goals)[B_REACH:, :dims], axis=1) - reach
    assert np.all(pos_err[B_REACH:] >= beyond - 1e-9)
    # w_m along the trajectory is sqrt(det(J J^T)) of the visited q.
    k, t = 0, cfg.horizon // 2
    J = R.numpy_jacobian(robot, np.asarray(ro.q[k, t]))[: {"position2d": 2, "pose": 6}[cfg.task]]
    assert float(ro.w_m[k, t]) == pytest.approx(np.sqrt(np.linalg.det(J @ J.T)), rel=1e-9)


@pytest.mark.parametrize("name", ["planar3", "jaco2"])
def test_null_space_objectives_improve_their_functional(rollouts, name):
    """Same random starts and goals: w_m (resp. w_jl) at the end is higher with its secondary
    objective on average and on most goals (the runs end on different self-motion branches, so
    not on every goal)."""
    _, _, _, _, base = rollouts[(name, "none")]
    robot, _, _, _, manip = rollouts[(name, "manipulability")]
    _, _, _, _, limits = rollouts[(name, "joint_limits")]
    s = slice(0, B_REACH)
    w_base, w_sec = np.asarray(base.w_m[s, -1]), np.asarray(manip.w_m[s, -1])
    assert np.mean(w_sec > w_base) >= 0.7 and w_sec.mean() > 1.02 * w_base.mean(), (w_sec, w_base)
    jl_base, jl_sec = np.asarray(WJL(robot, base.q[s, -1])), np.asarray(WJL(robot, limits.q[s, -1]))
    assert np.mean(jl_sec > jl_base) >= 0.7 and jl_sec.mean() > jl_base.mean(), (jl_sec, jl_base)


@pytest.mark.parametrize("name", ["planar3", "jaco2"])
def test_pure_self_motion_from_the_goal(rollouts, name):
    """Started on the goal (zero task error), the null-space term alone moves q: every w_m (resp.
    w_jl) strictly increases while the task stays within tolerance; with no objective q stays."""
    robot, q0, goals, cfg, _ = rollouts[(name, "none")]
    q_goal = R.random_q(robot, np.random.default_rng(42), 2 * B_REACH + B_UNREACH)[B_REACH + B_UNREACH:]
    q_start = q0.at[:B_REACH].set(jnp.asarray(q_goal, q0.dtype))  # same shapes: no recompilation
    s = slice(0, B_REACH)
    still = ROLLOUT(robot, q_start, goals, cfg)
    np.testing.assert_allclose(np.asarray(still.q[s, -1]), np.asarray(q_start[s]), atol=1e-9)
    for sec, measure in (("manipulability", lambda ro: ro.w_m[s]),
                         ("joint_limits", lambda ro: WJL(robot, ro.q[s, -1]))):
        ro = ROLLOUT(robot, q_start, goals, rollouts[(name, sec)][3])
        assert np.asarray(ro.reached[s]).all()
        if sec == "manipulability":
            w = np.asarray(measure(ro))
            assert np.all(w[:, -1] > w[:, 0] + 1e-9), (w[:, 0], w[:, -1])
            assert np.all(np.diff(w, axis=1) > -1e-9)  # ascent: never decreases along the way
        else:
            assert np.all(np.asarray(measure(ro)) > np.asarray(WJL(robot, q_start[s])) + 1e-9)


def numpy_clik_step(robot, q, goal, cfg):
    """Eq. (2.27) in NumPy on any chain (``_kin_refs.numpy_chain_fk``): qd = J# K e + (I - J# J) qd_a,
    J# = J^T (J J^T + lambda^2 I)^-1."""
    rows = {"position2d": slice(0, 2), "position": slice(0, 3), "pose": slice(0, 6)}[cfg.task]
    T = R.numpy_chain_fk(robot, q)[1]
    J = R.numpy_chain_jacobian(robot, q)[rows]
    if cfg.task == "position2d":
        Ke = cfg.gain * (goal - T[:2, 3])
    elif cfg.task == "position":
        Ke = cfg.gain * (goal - T[:3, 3])
    else:
        rel = Rotation.from_quat(goal[3:][[1, 2, 3, 0]]) * Rotation.from_matrix(T[:3, :3]).inv()
        x, y, z, w = rel.as_quat()
        e_o = np.sign(w if w != 0 else 1.0) * np.array([x, y, z])  # vector part of Qd * Q^-1, eta >= 0
        Ke = np.concatenate([cfg.gain * (goal[:3] - T[:3, 3]), cfg.gain_ori * e_o])
    n = robot.n
    if cfg.secondary == "none":
        qd_a = np.zeros(n)
    elif cfg.secondary == "joint_limits":
        fin = robot.has_limits
        lo, hi = np.where(fin, np.asarray(robot.lower), -1.0), np.where(fin, np.asarray(robot.upper), 1.0)
        mid, rng = 0.5 * (lo + hi), hi - lo
        qd_a = cfg.k0 * np.where(fin, -(q - mid) / (n * rng**2), 0.0)  # grad of Eq. (2.25)
    else:
        def w_m(qq):
            Jq = R.numpy_chain_jacobian(robot, qq)[rows]
            return np.sqrt(np.linalg.det(Jq @ Jq.T))

        h = R.FD_STEP
        qd_a = cfg.k0 * np.array([(w_m(q + h * e) - w_m(q - h * e)) / (2 * h) for e in np.eye(n)])
    J_pinv = J.T @ np.linalg.inv(J @ J.T + cfg.damping**2 * np.eye(J.shape[0]))
    qd = J_pinv @ Ke + (np.eye(n) - J_pinv @ J) @ qd_a
    dq = qd * cfg.dt
    peak = np.abs(dq).max()
    if peak > cfg.max_joint_step:
        dq *= cfg.max_joint_step / peak
    return q + dq


STEP_CASES = [("jaco2", s) for s in SECONDARIES] + [("planar3", s) for s in SECONDARIES]


@pytest.mark.parametrize("name,secondary", STEP_CASES)
def test_clik_step_matches_numpy_law(rollouts, name, secondary):
    """The first step of each rollout (= clik_step at q0, see the vmap test) is Eq. (2.27)."""
    robot, q0, goals, cfg, ro = rollouts[(name, secondary)]
    for k in (0, 1, B_REACH):  # two reachable goals, one unreachable (step clipped there)
        ref = numpy_clik_step(robot, np.asarray(q0[k]), np.asarray(goals[k]), cfg)
        np.testing.assert_allclose(np.asarray(ro.q[k, 1]), ref, atol=TOL_STEP, rtol=0)


def test_position_task_step_and_goal_normalisation(rollouts):
    """The 3-D "position" task (rows 0:3, manipulability of J_P) follows the NumPy law too, and a
    pose goal's quaternion is normalised (a scaled quaternion gives the same step)."""
    robot, q0, goals, cfg_pose, ro = rollouts[("jaco2", "manipulability")]
    cfg = dataclasses.replace(cfg_pose, task="position")
    step = jax.jit(clik_step)
    for k in (0, B_REACH):
        q1, info = step(robot, q0[k], goals[k, :3], cfg)
        ref = numpy_clik_step(robot, np.asarray(q0[k]), np.asarray(goals[k, :3]), cfg)
        np.testing.assert_allclose(np.asarray(q1), ref, atol=TOL_STEP, rtol=0)
        assert float(info.ori_err) == 0.0
    scaled = goals[0].at[3:].multiply(3.0)
    q_scaled, _ = jax.jit(clik_step)(robot, q0[0], scaled, cfg_pose)
    np.testing.assert_allclose(np.asarray(q_scaled), np.asarray(ro.q[0, 1]), atol=1e-13, rtol=0)


def test_vmap_jit_eager_agree_and_float32(rollouts):
    robot, q0, goals, cfg, ro = rollouts[("planar3", "none")]
    batched_q, batched_info = jax.jit(jax.vmap(clik_step, in_axes=(None, 0, 0, None)))(robot, q0, goals, cfg)
    step = jax.jit(clik_step)
    for k in range(3):
        q1, info1 = step(robot, q0[k], goals[k], cfg)
        np.testing.assert_allclose(np.asarray(batched_q[k]), np.asarray(q1), atol=1e-14, rtol=0)
        assert float(batched_info.w_m[k]) == pytest.approx(float(info1.w_m), rel=1e-13)
        assert float(info1.pos_err) == pytest.approx(float(ro.pos_err[k, 0]), abs=1e-13)
    np.testing.assert_allclose(np.asarray(batched_q), np.asarray(ro.q[:, 1]), atol=1e-13, rtol=0)
    q_eager, info_eager = clik_step(robot, q0[0], goals[0], cfg)
    np.testing.assert_allclose(np.asarray(q_eager), np.asarray(batched_q[0]), atol=1e-14, rtol=0)
    assert q_eager.dtype == jnp.float64 and info_eager.w_m.dtype == jnp.float64
    # float32 end to end: keeps float32 and still reaches (and flags the unreachable goals).
    robot32, q0_32, goals32 = make_batch("planar3", jnp.float32)
    ro32 = ROLLOUT(robot32, q0_32, goals32, cfg)
    assert ro32.q.dtype == ro32.pos_err.dtype == ro32.w_m.dtype == jnp.float32
    assert np.asarray(ro32.reached[:B_REACH]).all() and not np.asarray(ro32.reached[B_REACH:]).any()
    np.testing.assert_allclose(np.asarray(ro32.q[:, 1]), np.asarray(ro.q[:, 1]), atol=1e-5)


# --- bad input --------------------------------------------------------------------------------
def test_bad_goal_and_q0_raise():
    robot = robots.jaco2(jnp.float64)
    cfg = CLIKConfig(task="pose", horizon=2)
    q0 = jnp.zeros(7, jnp.float64)
    goal = jnp.asarray([0.3, 0.0, 0.5, 1.0, 0.0, 0.0, 0.0], jnp.float64)
    with pytest.raises(ValueError, match=r"goal must have shape \(7,\) for task 'pose', got \(3,\)"):
        clik_rollout(robot, q0, goal[:3], cfg)
    with pytest.raises(ValueError, match=r"goal must have shape \(3,\) for task 'position', got \(7,\)"):
        clik_step(robot, q0, goal, dataclasses.replace(cfg, task="position"))
    with pytest.raises(ValueError, match="goal contains NaN or inf"):
        clik_rollout(robot, q0, goal.at[0].set(jnp.nan), cfg)
    with pytest.raises(ValueError, match=r"q0 must have shape \(7,\)"):
        clik_rollout(robot, q0[:6], goal, cfg)
    with pytest.raises(ValueError, match="q0 contains NaN"):
        clik_rollout(robot, q0.at[2].set(jnp.nan), goal, cfg)
    with pytest.raises(ValueError, match=r"q must have shape \(7,\)"):
        clik_step(robot, jnp.zeros((1, 7), jnp.float64), goal, cfg)


@pytest.mark.parametrize("kwargs,match", [
    (dict(task="orientation"), r"CLIKConfig.task must be one of"),
    (dict(secondary="obstacles"), r"CLIKConfig.secondary must be one of"),
    (dict(horizon=0), r"CLIKConfig.horizon must be a positive int"),
    (dict(dt=0.0), r"CLIKConfig.dt must be > 0"),
    (dict(gain=-1.0), r"CLIKConfig.gain must be > 0"),
    (dict(damping=-0.1), r"CLIKConfig.damping must be >= 0"),
    (dict(tol_pos=-1e-3), r"CLIKConfig.tol_pos must be >= 0"),
])
def test_bad_config_raises(kwargs, match):
    with pytest.raises(ValueError, match=match):
        CLIKConfig(**kwargs)
