"""Robot pytree: construction checks, pytree behaviour, static labels, check_q."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxclutter.robot import Robot, check_q

A3, ALPHA3, D3 = [0.1, 0.2, 0.3], [0.0, np.pi / 2, -np.pi / 2], [0.4, 0.0, 0.1]


def test_from_dh_defaults_and_dtype():
    r = Robot.from_dh(A3, ALPHA3, D3, dtype=jnp.float64)
    assert r.n == 3 and r.name == "robot" and r.inertial is None and r.dtype == jnp.float64
    for x in (r.a, r.alpha, r.d, r.offset, r.lower, r.upper):
        assert x.shape == (3,) and x.dtype == jnp.float64
    assert r.T_parent_joint.shape == (3, 4, 4) and r.axis.shape == (3, 3) and r.T_joint_link.shape == (3, 4, 4)
    np.testing.assert_array_equal(np.asarray(r.offset), 0.0)
    assert np.all(np.isneginf(np.asarray(r.lower))) and np.all(np.isposinf(np.asarray(r.upper)))
    assert r.has_limits.tolist() == [False, False, False]
    np.testing.assert_array_equal(np.asarray(r.alpha), ALPHA3)
    assert r.joint_types == ("revolute",) * 3 and r.revolute.tolist() == [True] * 3
    assert r.joint_names == ("joint_1", "joint_2", "joint_3")
    assert r.link_names == ("base_link", "link_1", "link_2", "link_3") and r.tool_name == "ee_link"
    assert r.dh.convention == "standard" and r.dh.d == tuple(D3)
    r32 = Robot.from_dh(A3, ALPHA3, D3, dtype=jnp.float32)
    assert r32.a.dtype == jnp.float32 and r32.dtype == jnp.float32
    assert r.astype(jnp.float32).d.dtype == jnp.float32
    assert r.astype(jnp.float32).name == "robot"


def test_from_dh_places_the_dh_frames():
    """Joint frame i = DH frame i - 1 turned by theta_i; link frame i = DH frame i (T_joint_link = Tz Tx Rx)."""
    r = Robot.from_dh(A3, ALPHA3, D3, offset=[0.3, 0.0, -0.2], dtype=jnp.float64)
    T, C = np.asarray(r.T_parent_joint), np.asarray(r.T_joint_link)
    c, s = np.cos(0.3), np.sin(0.3)
    np.testing.assert_allclose(T[0][:3, :3], [[c, -s, 0], [s, c, 0], [0, 0, 1]], atol=1e-15)
    np.testing.assert_allclose(C[1][:3, 3], [A3[1], 0.0, D3[1]], atol=1e-15)  # Tz(d) Tx(a): (a, 0, d)
    np.testing.assert_allclose(T[1], C[0], atol=1e-15)  # zero offset: joint 2's placement is F_1
    np.testing.assert_allclose(np.asarray(r.T_tool), C[2], atol=1e-15)  # the tool is DH frame n


def test_has_limits_and_inertial():
    inert = np.tile([1.0, 0.1, 0.0, 0.0, 0.02, 0.0, 0.0, 0.02, 0.0, 0.01], (3, 1))
    r = Robot.from_dh(A3, ALPHA3, D3, lower=[-1.0, -np.inf, -2.0], upper=[1.0, np.inf, 2.0],
                      inertial=inert, name="arm", dtype=jnp.float64)
    assert r.has_limits.tolist() == [True, False, True]
    assert r.inertial.shape == (3, 10) and r.inertial.dtype == jnp.float64
    np.testing.assert_array_equal(np.asarray(r.inertial), inert)


def test_pytree_static_labels_and_array_leaves():
    r = Robot.from_dh(A3, ALPHA3, D3, lower=[-1, -1, -1], upper=[1, 1, 1], name="arm", dtype=jnp.float64)
    leaves, treedef = jax.tree_util.tree_flatten(r)
    # T_parent_joint, axis, lower, upper, T_base, T_tool, T_joint_link (optional arrays are None)
    assert len(leaves) == 7 and all(isinstance(x, jax.Array) for x in leaves)
    back = jax.tree_util.tree_unflatten(treedef, leaves)
    assert back.name == "arm" and back.joint_types == r.joint_types and back.dh == r.dh
    # jit over the robot: arrays are traced, the labels stay Python values.
    seen = []
    out = jax.jit(lambda rr: (seen.append((rr.n, rr.joint_names)), rr.T_parent_joint * 2)[1])(r)
    np.testing.assert_array_equal(np.asarray(out), 2 * np.asarray(r.T_parent_joint))
    assert seen == [(3, r.joint_names)]
    with pytest.raises(dataclasses.FrozenInstanceError):
        r.lower = r.upper  # type: ignore[misc]
    r2 = dataclasses.replace(r, T_base=r.T_base.at[2, 3].set(0.5))
    assert float(r2.T_base[2, 3]) == 0.5 and float(r.T_base[2, 3]) == 0.0


def test_fingerprint_and_cache_key():
    r = Robot.from_dh(A3, ALPHA3, D3, dtype=jnp.float64)
    same = Robot.from_dh(A3, ALPHA3, D3, dtype=jnp.float64)
    other = Robot.from_dh(A3, ALPHA3, [0.4, 0.0, 0.2], dtype=jnp.float64)
    assert r.fingerprint() == same.fingerprint() != other.fingerprint()
    assert r.fingerprint() != r.astype(jnp.float32).fingerprint()
    assert r.cache_key() == same.cache_key() and hash(r.cache_key()) == hash(same.cache_key())
    assert r.cache_key() != other.cache_key()
    assert r.fingerprint() != dataclasses.replace(r, name="x").fingerprint()


def test_dh_fields_of_a_chain_without_table_raise():
    r = Robot.from_transforms(np.eye(4)[None], [[0.0, 0.0, 1.0]], name="gen", dtype=jnp.float64)
    assert r.dh is None and r.n == 1
    with pytest.raises(ValueError, match="robot 'gen' was not built from a DH table"):
        r.alpha  # noqa: B018


def test_from_mdh_and_prismatic_labels():
    r = Robot.from_mdh(A3, ALPHA3, D3, joint_types=["revolute", "prismatic", "revolute"], lower=[-1, 0, -1],
                       upper=[1, 0.5, 1], dtype=jnp.float64)
    assert r.dh.convention == "modified" and r.joint_types[1] == "prismatic"
    np.testing.assert_array_equal(np.asarray(r.T_joint_link), np.tile(np.eye(4), (3, 1, 1)))  # Craig frames
    np.testing.assert_array_equal(np.asarray(r.T_tool), np.eye(4))


@pytest.mark.parametrize("kwargs,match", [
    (dict(a=[0.1, 0.2], alpha=ALPHA3, d=D3), r"DH arrays must have equal length; a has 2, alpha has 3"),
    (dict(a=A3, alpha=ALPHA3, d=[0.1, 0.2]), r"DH arrays must have equal length; a has 3, d has 2"),
    (dict(a=[[0.1, 0.2, 0.3]], alpha=ALPHA3, d=D3), r"a must be 1-D"),
    (dict(a=[], alpha=[], d=[]), r"at least one joint \(a is empty\)"),
    (dict(a=[0.1, np.nan, 0.3], alpha=ALPHA3, d=D3), r"a contains non-finite"),
    (dict(a=A3, alpha=[0.0, np.inf, 0.0], d=D3), r"alpha contains non-finite"),
    (dict(a=A3, alpha=ALPHA3, d=D3, offset=[0.0, 0.0]), r"offset must have shape \(3,\)"),
    (dict(a=A3, alpha=ALPHA3, d=D3, offset=[0.0, np.inf, 0.0]), r"offset must be finite"),
    (dict(a=A3, alpha=ALPHA3, d=D3, lower=[0.0, np.nan, 0.0]), r"lower contains NaN"),
    (dict(a=A3, alpha=ALPHA3, d=D3, upper=[1.0, 1.0]), r"upper must have shape \(3,\)"),
    (dict(a=A3, alpha=ALPHA3, d=D3, lower=[-1.0, 0.5, -1.0], upper=[1.0, 0.2, 1.0]),
     r"lower > upper for joint\(s\) \[1\]"),
    (dict(a=A3, alpha=ALPHA3, d=D3, inertial=np.ones((3, 9))), r"inertial must have shape \(3, 10\)"),
    (dict(a=A3, alpha=ALPHA3, d=D3, inertial=np.full((3, 10), np.nan)), r"inertial contains non-finite"),
    (dict(a=A3, alpha=ALPHA3, d=D3, qd_max=[1.0]), r"qd_max must have shape \(3,\)"),
    (dict(a=A3, alpha=ALPHA3, d=D3, tau_max=[1.0, 0.0, 1.0]), r"tau_max must be > 0"),
    (dict(a=A3, alpha=ALPHA3, d=D3, joint_types=["revolute", "helical", "revolute"]), r"joint_types must be 3 of"),
    (dict(a=A3, alpha=ALPHA3, d=D3, joint_names=["a", "a", "b"]), r"joint_names must be distinct"),
    (dict(a=A3, alpha=ALPHA3, d=D3, link_names=["b", "l1", "l2"]), r"link_names must have 4 entries"),
])
def test_from_dh_rejects_bad_input(kwargs, match):
    with pytest.raises(ValueError, match=match):
        Robot.from_dh(dtype=jnp.float64, **kwargs)


def test_from_transforms_rejects_bad_input():
    T = np.tile(np.eye(4), (2, 1, 1))
    ax = [[0.0, 0.0, 1.0], [1.0, 0.0, 0.0]]
    bad_rot = T.copy()
    bad_rot[1, :3, :3] *= 2.0
    with pytest.raises(ValueError, match=r"T_parent_joint\[1\] is not a rigid transform"):
        Robot.from_transforms(bad_rot, ax)
    with pytest.raises(ValueError, match=r"T_parent_joint must have shape \(n, 4, 4\)"):
        Robot.from_transforms(np.eye(4), ax)
    with pytest.raises(ValueError, match=r"axis of joint\(s\) \[1\] is zero"):
        Robot.from_transforms(T, [[0.0, 0.0, 1.0], [0.0, 0.0, 0.0]])
    with pytest.raises(ValueError, match=r"axis must have shape \(2, 3\)"):
        Robot.from_transforms(T, [[0.0, 0.0, 1.0]])
    with pytest.raises(ValueError, match=r"T_tool is not a rigid transform"):
        Robot.from_transforms(T, ax, T_tool=np.diag([1.0, 1.0, -1.0, 1.0]))
    with pytest.raises(ValueError, match=r"damping must be finite and >= 0"):
        Robot.from_transforms(T, ax, damping=[0.1, -1.0])
    r = Robot.from_transforms(T, [[0.0, 0.0, 2.0], [3.0, 0.0, 0.0]], dtype=jnp.float64)
    np.testing.assert_allclose(np.asarray(r.axis), [[0, 0, 1], [1, 0, 0]])  # normalised


def test_check_q():
    r = Robot.from_dh(A3, ALPHA3, D3, name="arm", dtype=jnp.float64)
    q = check_q(r, np.array([0.1, 0.2, 0.3]))
    assert isinstance(q, jax.Array) and q.dtype == jnp.float64
    assert check_q(r, jnp.zeros(3, jnp.float32)).dtype == jnp.float32  # float input keeps its dtype
    assert check_q(r, np.array([1, 2, 3])).dtype == jnp.float64  # integers take the robot's dtype
    with pytest.raises(ValueError, match=r"q must have shape \(3,\) for robot 'arm', got \(4,\)"):
        check_q(r, jnp.zeros(4, jnp.float64))
    with pytest.raises(ValueError, match=r"q0 must have shape \(3,\) for robot 'arm', got \(\)"):
        check_q(r, jnp.zeros((), jnp.float64), "q0")
    with pytest.raises(ValueError, match="q contains NaN or inf"):
        check_q(r, jnp.array([0.0, jnp.nan, 0.0], jnp.float64))
    with pytest.raises(ValueError, match="q contains NaN or inf"):
        check_q(r, jnp.array([0.0, jnp.inf, 0.0], jnp.float64))
    # Under jit the values are unknown: only the shape is checked (trace time).
    traced = jax.jit(lambda qq: check_q(r, qq) * 2)(jnp.ones(3, jnp.float64))
    np.testing.assert_array_equal(np.asarray(traced), 2.0)
    with pytest.raises(ValueError, match=r"q must have shape \(3,\)"):
        jax.jit(lambda qq: check_q(r, qq))(jnp.ones(2, jnp.float64))
