"""Robot pytree: construction checks, pytree behaviour, check_q."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxclutter.robot import Robot, check_q

A3, ALPHA3, D3 = [0.1, 0.2, 0.3], [0.0, np.pi / 2, -np.pi / 2], [0.4, 0.0, 0.1]


def test_from_dh_defaults_and_dtype():
    r = Robot.from_dh(A3, ALPHA3, D3, dtype=jnp.float64)
    assert r.n == 3 and r.name == "robot" and r.inertial is None
    for x in (r.a, r.alpha, r.d, r.offset, r.lower, r.upper):
        assert x.shape == (3,) and x.dtype == jnp.float64
    np.testing.assert_array_equal(np.asarray(r.offset), 0.0)
    assert np.all(np.isneginf(np.asarray(r.lower))) and np.all(np.isposinf(np.asarray(r.upper)))
    assert r.has_limits.tolist() == [False, False, False]
    np.testing.assert_array_equal(np.asarray(r.alpha), ALPHA3)
    r32 = Robot.from_dh(A3, ALPHA3, D3, dtype=jnp.float32)
    assert r32.a.dtype == jnp.float32
    assert r.astype(jnp.float32).d.dtype == jnp.float32
    assert r.astype(jnp.float32).name == "robot"


def test_has_limits_and_inertial():
    inert = np.tile([1.0, 0.1, 0.0, 0.0, 0.02, 0.0, 0.0, 0.02, 0.0, 0.01], (3, 1))
    r = Robot.from_dh(A3, ALPHA3, D3, lower=[-1.0, -np.inf, -2.0], upper=[1.0, np.inf, 2.0],
                      inertial=inert, name="arm", dtype=jnp.float64)
    assert r.has_limits.tolist() == [True, False, True]
    assert r.inertial.shape == (3, 10) and r.inertial.dtype == jnp.float64
    np.testing.assert_array_equal(np.asarray(r.inertial), inert)


def test_pytree_name_static_arrays_leaves():
    r = Robot.from_dh(A3, ALPHA3, D3, lower=[-1, -1, -1], upper=[1, 1, 1], name="arm", dtype=jnp.float64)
    leaves, treedef = jax.tree_util.tree_flatten(r)
    assert len(leaves) == 6 and all(isinstance(x, jax.Array) for x in leaves)
    back = jax.tree_util.tree_unflatten(treedef, leaves)
    assert back.name == "arm"
    # jit over the robot: arrays are traced, name stays a Python string.
    out = jax.jit(lambda rr: (rr.a * 2, rr.n))(r)
    np.testing.assert_array_equal(np.asarray(out[0]), 2 * np.asarray(A3))
    assert out[1] == 3
    with pytest.raises(dataclasses.FrozenInstanceError):
        r.a = r.d  # type: ignore[misc]
    r2 = dataclasses.replace(r, d=r.d + 1)
    np.testing.assert_array_equal(np.asarray(r2.d), np.asarray(D3) + 1)
    np.testing.assert_array_equal(np.asarray(r.d), D3)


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
])
def test_from_dh_rejects_bad_input(kwargs, match):
    with pytest.raises(ValueError, match=match):
        Robot.from_dh(dtype=jnp.float64, **kwargs)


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
