"""Batched FK + Jacobian and CLIK (Pallas kernels in interpret mode, lane-wise XLA) against the
single-instance code and NumPy products (DH tables and URDF arms); their CUDA lowering; bad input."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxclutter import robots
from jaxclutter.ik import CLIKConfig
from jaxclutter.ik import clik_rollout as jc_clik_rollout
from jaxclutter.ik.batched import clik_rollout_batch
from jaxclutter.kinematics import fk, rotation_to_quat
from jaxclutter.kinematics.batched import position_and_jacobian_batch

import _arms
import _kin_refs

TOL_BATCH = 1e-13
"""Same formulas as the single-instance code in a different order (constant folding of zeros and
ones, products instead of exp-of-log sums): float64 round-off over <= 8 joints, measured <= 4e-16
for FK + J and <= 1e-13 over 25 CLIK steps (errors amplified by the damped solve)."""

KERNELS = [("lanes", {}), ("pallas", dict(interpret=True, block=16))]


def _to_aos(out, layout):
    if layout == "aos":
        return out
    return tuple(np.moveaxis(np.asarray(o), -1, 0) for o in out)


LIFT5_URDF = """<robot name="lift5">
  <link name="base"/><link name="l1"/><link name="l2"/><link name="l3"/><link name="l4"/><link name="l5"/>
  <joint name="lift" type="prismatic"><parent link="base"/><child link="l1"/><origin xyz="0.1 0 0.3"/>
    <axis xyz="0 0 1"/><limit lower="0" upper="0.4" effort="100" velocity="0.1"/></joint>
  <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/><origin xyz="0 0.1 0.1" rpy="0 0 0.4"/>
    <axis xyz="0 0 1"/><limit lower="-2.5" upper="2.5" effort="10" velocity="1"/></joint>
  <joint name="j3" type="revolute"><parent link="l2"/><child link="l3"/><origin xyz="0.05 0 0.1" rpy="0.3 0 0"/>
    <axis xyz="0 1 0"/><limit lower="-2" upper="2" effort="10" velocity="1"/></joint>
  <joint name="j4" type="continuous"><parent link="l3"/><child link="l4"/><origin xyz="0.3 0 0"/>
    <axis xyz="0 -1 0"/></joint>
  <joint name="j5" type="revolute"><parent link="l4"/><child link="l5"/><origin xyz="0.25 0 0" rpy="0 0.2 0"/>
    <axis xyz="1 0 0"/><limit lower="-2" upper="2" effort="10" velocity="1"/></joint>
</robot>"""
"""A small arm in URDF for the CLIK backends: a prismatic lift, then revolute joints about z, y, -y and x
with rpy placements (not a DH chain), redundant on the 3-D position task; kept small (n = 5) so its
three compilations stay short (the real URDF arms are checked by the FK test above and in
tests/test_robot_io.py)."""


def _robot(name, dtype=jnp.float64):
    if name == "lift5":
        return robots.from_urdf(LIFT5_URDF, dtype=dtype)
    if name.startswith("random"):
        return _kin_refs.random_dh_robot(int(name[6:])).astype(dtype)
    return _arms.arm(name, dtype) if name in _arms.ARMS else getattr(robots, name)(dtype)


FK_CASES = [(name, layout, backend, kw) for name in ("jaco2", "planar3", "random3", "random11")
            for layout in ("aos", "soa") for backend, kw in KERNELS]
# A URDF arm (the TIAGo++ torso and left arm: y axes, a prismatic joint, a general start frame) in the
# layout each backend is picked for (lanes: aos on the CPU, Pallas: soa on a GPU); both layouts of
# both backends are covered by the DH chains above.
FK_CASES += [("tiago_left", "aos", *KERNELS[0]), ("tiago_left", "soa", *KERNELS[1])]


@pytest.mark.parametrize("name,layout,backend,kw", FK_CASES)
def test_fk_jacobian_batch_matches_numpy_product(name, layout, backend, kw):
    """DH tables against the textbook DH product; a URDF arm against the product of its placements and
    joint motions."""
    robot = _robot(name)
    q = _kin_refs.random_q(robot, np.random.default_rng(7), 37)  # 37: not a multiple of the block
    x = q if layout == "aos" else q.T.copy()
    p, R, J = _to_aos(position_and_jacobian_batch(robot, x, layout=layout, backend=backend, **kw), layout)
    for b in range(len(q)):
        if robot.dh is not None:
            T, J_ref = _kin_refs.numpy_dh_fk(robot, q[b])[-1], _kin_refs.numpy_jacobian(robot, q[b])
        else:
            T, J_ref = _kin_refs.numpy_chain_fk(robot, q[b])[1], _kin_refs.numpy_chain_jacobian(robot, q[b])
        np.testing.assert_allclose(p[b], T[:3, 3], atol=_kin_refs.TOL_NUMPY)
        np.testing.assert_allclose(R[b], T[:3, :3], atol=_kin_refs.TOL_NUMPY)
        np.testing.assert_allclose(J[b], J_ref, atol=_kin_refs.TOL_NUMPY)
    ref = position_and_jacobian_batch(robot, q, backend="vmap")
    for a, r in zip((p, R, J), ref):
        np.testing.assert_allclose(a, r, atol=TOL_BATCH)


def test_fk_jacobian_batch_float32_pallas_equals_lanes():
    robot = robots.jaco2(jnp.float32)
    q = jnp.asarray(np.random.default_rng(1).uniform(-3, 3, (50, 7)), jnp.float32)
    a = position_and_jacobian_batch(robot, q, backend="pallas", interpret=True, block=32)
    b = position_and_jacobian_batch(robot, q, backend="lanes")
    for x, y in zip(a, b):
        assert x.dtype == jnp.float32
        np.testing.assert_allclose(x, y, atol=1e-6)


def _goals(robot, task, q):
    T = np.stack([np.asarray(fk(robot, jnp.asarray(x))) for x in q])
    if task == "pose":
        quat = np.stack([np.asarray(rotation_to_quat(jnp.asarray(t[:3, :3]))) for t in T])
        return np.concatenate([T[:, :3, 3], quat], 1)
    return T[:, :3, 3] if task == "position" else T[:, :2, 3]


CLIK_CASES = [("jaco2", "pose", "none"), ("jaco2", "pose", "manipulability"), ("jaco2", "pose", "joint_limits"),
              ("jaco2", "position", "manipulability"), ("planar3", "position2d", "manipulability"),
              ("planar3", "position2d", "joint_limits"), ("lift5", "position", "manipulability")]


@pytest.mark.parametrize("name,task,secondary", CLIK_CASES)
def test_clik_rollout_batch_matches_vmap(name, task, secondary):
    """Both lane-wise backends against the vmap reference (computed once per case), also on URDF arms."""
    robot = _robot(name)
    rng = np.random.default_rng(3)
    q_goal = _kin_refs.random_q(robot, rng, 21) if robot.dh is None else rng.uniform(-1.5, 1.5, (21, robot.n))
    q0 = q_goal + rng.normal(0, 0.15, q_goal.shape)
    goal = _goals(robot, task, q_goal)
    goal[-1, :2] = 5.0  # one unreachable goal
    cfg = CLIKConfig(horizon=120, task=task, secondary=secondary)
    ref = clik_rollout_batch(robot, q0, goal, cfg, backend="vmap")
    assert int(ref.reached.sum()) >= 10  # the comparison covers converged rollouts too
    for backend, kw in KERNELS:
        out = clik_rollout_batch(robot, q0, goal, cfg, backend=backend, **kw)
        assert out.q.shape == (21, 121, robot.n) and out.reached.shape == (21,)
        for a, r in zip(out[:4], ref[:4]):
            np.testing.assert_allclose(a, r, atol=1e-11, err_msg=backend)
        np.testing.assert_array_equal(out.reached, ref.reached, err_msg=backend)
        assert not bool(out.reached[-1])


@pytest.mark.parametrize("backend,kw", KERNELS + [("vmap", {})])
def test_empty_batch_gives_empty_outputs(backend, kw):
    robot = robots.jaco2(jnp.float64)
    p, R, J = position_and_jacobian_batch(robot, np.zeros((0, 7)), backend=backend, **kw)
    assert p.shape == (0, 3) and R.shape == (0, 3, 3) and J.shape == (0, 6, 7)
    out = clik_rollout_batch(robot, np.zeros((0, 7)), np.zeros((0, 7)), CLIKConfig(horizon=2), backend=backend, **kw)
    assert out.q.shape == (0, 3, 7) and out.reached.shape == (0,)


def test_kernels_lower_to_triton_for_cuda():
    """The Pallas kernels lower to a Triton custom call for the GPU (checked without a GPU)."""
    robot = robots.jaco2(jnp.float32)
    q = jax.ShapeDtypeStruct((1000, 7), jnp.float32)
    f = jax.jit(lambda x: position_and_jacobian_batch(robot, x, backend="pallas"))
    assert "triton" in f.trace(q).lower(lowering_platforms=("cuda",)).as_text()
    cfg = CLIKConfig(horizon=5, secondary="manipulability")
    g = jax.jit(lambda a, b: clik_rollout_batch(robot, a, b, cfg, backend="pallas"))
    goal = jax.ShapeDtypeStruct((1000, 7), jnp.float32)
    assert "triton" in g.trace(q, goal).lower(lowering_platforms=("cuda",)).as_text()


def test_auto_backend_on_cpu_is_vmap_and_jits():
    robot = robots.planar3(jnp.float64)
    q = np.random.default_rng(0).uniform(-1, 1, (8, 3))
    a = jax.jit(lambda x: position_and_jacobian_batch(robot, x))(q)
    b = position_and_jacobian_batch(robot, q, backend="vmap")
    for x, y in zip(a, b):
        np.testing.assert_allclose(x, y, atol=1e-15)  # fused (jit) vs op-by-op rounding


def test_bad_input_names_the_argument():
    robot = robots.jaco2(jnp.float64)
    q = np.zeros((4, 7))
    with pytest.raises(ValueError, match=r"q must have shape \(B, 7\)"):
        position_and_jacobian_batch(robot, np.zeros((4, 6)))
    with pytest.raises(ValueError, match=r"shape \(7, B\)"):
        position_and_jacobian_batch(robot, q, layout="soa")
    with pytest.raises(ValueError, match="NaN"):
        position_and_jacobian_batch(robot, np.full((4, 7), np.nan))
    with pytest.raises(ValueError, match="float"):
        position_and_jacobian_batch(robot, np.zeros((4, 7), np.int32))
    with pytest.raises(ValueError, match="layout"):
        position_and_jacobian_batch(robot, q, layout="cols")
    with pytest.raises(ValueError, match="backend"):
        position_and_jacobian_batch(robot, q, backend="cuda")
    with pytest.raises(ValueError, match="power of 2"):
        position_and_jacobian_batch(robot, q, backend="pallas", block=100, interpret=True)
    if jax.default_backend() != "gpu":
        with pytest.raises(ValueError, match="needs a GPU"):
            position_and_jacobian_batch(robot, q, backend="pallas")
        with pytest.raises(ValueError, match="needs a GPU"):
            clik_rollout_batch(robot, q, np.ones((4, 7)), CLIKConfig(horizon=2), backend="pallas")
    q_ok, q_nan = jnp.zeros((4, 7)), jnp.full((4, 7), jnp.nan)  # concrete arrays closed over inside jit
    assert jax.jit(lambda: position_and_jacobian_batch(robot, q_ok)[2])().shape == (4, 6, 7)
    with pytest.raises(ValueError, match="NaN"):
        jax.jit(lambda: position_and_jacobian_batch(robot, q_nan)[2])()
    with pytest.raises(ValueError, match="robot must be concrete"):
        jax.jit(lambda r, x: position_and_jacobian_batch(r, x, backend="lanes"))(robot, q)
    cfg = CLIKConfig(horizon=3)
    with pytest.raises(ValueError, match=r"goal must have shape \(4, 7\)"):
        clik_rollout_batch(robot, q, np.zeros((4, 3)), cfg)
    with pytest.raises(ValueError, match="quaternions"):
        clik_rollout_batch(robot, q, np.zeros((4, 7)), cfg)
    with pytest.raises(ValueError, match="quaternion"):
        jc_clik_rollout(robot, np.zeros(7), np.zeros(7), cfg)
    with pytest.raises(ValueError, match="q0 contains NaN"):
        clik_rollout_batch(robot, np.full((4, 7), np.nan), np.ones((4, 7)), cfg)
    with pytest.raises(ValueError, match="CLIKConfig.dt must be concrete"):
        jax.jit(lambda c: clik_rollout_batch(robot, q, np.ones((4, 7)), c, backend="lanes").q)(cfg)


def test_auto_backend_rules(monkeypatch):
    """"auto" takes the kernels only where they were measured faster (module docstrings)."""
    import jaxclutter.ik.batched as ikb
    import jaxclutter.kinematics.batched as kb

    monkeypatch.setattr(jax, "default_backend", lambda: "gpu")
    assert kb._pick("auto", "soa") == "pallas"
    assert kb._pick("auto", "aos") == "vmap"
    assert kb._pick("lanes", "aos") == "lanes"
    calls = []
    monkeypatch.setattr(ikb, "_pallas_rollout", lambda *a: calls.append("pallas") or "kernel")
    cfg = CLIKConfig(horizon=2, task="position2d")
    assert ikb.clik_rollout_batch(robots.jaco2(jnp.float64), np.zeros((2, 7)), np.ones((2, 7)),
                                  CLIKConfig(horizon=2)) == "kernel"
    out = ikb.clik_rollout_batch(robots.planar3(jnp.float64), np.zeros((2, 3)), np.ones((2, 2)), cfg)
    assert calls == ["pallas"] and out.q.shape == (2, 3, 3)  # planar arm: vmap
    out = ikb.clik_rollout_batch(robots.planar3(jnp.float64), np.zeros((2, 3)), np.ones((2, 2)),
                                 CLIKConfig(horizon=2, task="position2d", secondary="joint_limits"))
    assert calls == ["pallas"] and out.q.shape == (2, 3, 3)  # planar arm, joint limits: vmap
    assert ikb.clik_rollout_batch(robots.planar3(jnp.float64), np.zeros((2, 3)), np.ones((2, 2)),
                                  CLIKConfig(horizon=2, task="position2d", secondary="manipulability")) == "kernel"
    calls.clear()
    traced = jax.jit(lambda r, c: ikb.clik_rollout_batch(r, np.zeros((2, 7)), np.ones((2, 7)), c).q)(
        robots.jaco2(jnp.float64), CLIKConfig(horizon=2))
    assert calls == [] and traced.shape == (2, 3, 7)  # traced robot/config: vmap, no error
    assert kb._pick("auto", "soa", jax.tree_util.tree_map(lambda x: x, robots.jaco2())) == "pallas"
    monkeypatch.setattr(jax, "default_backend", lambda: "cpu")
    assert ikb._auto(robots.jaco2(jnp.float64), CLIKConfig()) == "lanes"
    assert ikb._auto(robots.planar3(jnp.float64), CLIKConfig(task="position2d")) == "lanes"
