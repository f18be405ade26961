"""Quaternions and ZYX Euler angles against SciPy's Rotation (an independent implementation)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from jaxclutter.kinematics import (
    euler_zyx_to_rotation,
    quat_angle,
    quat_canonical,
    quat_conjugate,
    quat_error,
    quat_multiply,
    quat_to_rotation,
    rotation_to_euler_zyx,
    rotation_to_quat,
)

TOL64 = 1e-12
"""float64: a handful of products and one square root; observed ~1e-16."""

TOL32 = 2e-6
"""float32 results vs float64: ~10 eps32 (eps32 = 1.2e-7)."""

TOL_EULER_SINGULAR = 1e-7
"""At theta = +-pi/2 the pitch comes from arctan2(-R20, hypot(R00, R10)) with hypot ~ 0: an error
e in R20 moves theta by sqrt(2 e) ~ 2e-8 for e ~ 1e-16, so angles are only good to ~1e-8 there
(the rotation itself is still reproduced to 1e-12)."""

SETTINGS = settings(max_examples=25, deadline=None, derandomize=True)


def scipy_quat_wxyz(Rm: np.ndarray) -> np.ndarray:
    """Reference quaternion (w, x, y, z) with w >= 0 from SciPy (which returns x, y, z, w)."""
    x, y, z, w = Rotation.from_matrix(Rm).as_quat()
    q = np.array([w, x, y, z])
    return -q if w < 0 else q


def same_rotation_quat(q1, q2, tol):
    """Quaternions equal up to the sign ambiguity (needed only when w ~ 0)."""
    q1, q2 = np.asarray(q1), np.asarray(q2)
    return min(np.abs(q1 - q2).max(), np.abs(q1 + q2).max()) < tol


unit_quats = st.lists(st.floats(-1.0, 1.0), min_size=4, max_size=4).filter(
    lambda v: np.linalg.norm(v) > 0.1
).map(lambda v: np.asarray(v) / np.linalg.norm(v))


@SETTINGS
@given(unit_quats)
def test_quat_to_rotation_matches_scipy_and_round_trips(quat):
    Rm = np.asarray(quat_to_rotation(jnp.asarray(quat, jnp.float64)))
    ref = Rotation.from_quat(quat[[1, 2, 3, 0]]).as_matrix()
    np.testing.assert_allclose(Rm, ref, atol=TOL64)
    back = np.asarray(rotation_to_quat(jnp.asarray(Rm)))
    assert back[0] >= 0.0
    assert np.linalg.norm(back) == pytest.approx(1.0, abs=TOL64)
    assert same_rotation_quat(back, quat, 1e-10)
    np.testing.assert_allclose(np.asarray(quat_to_rotation(jnp.asarray(back))), Rm, atol=TOL64)


def _shepperd_branch(Rm):
    return int(np.argmax([np.trace(Rm), Rm[0, 0], Rm[1, 1], Rm[2, 2]]))


def _axis_angle(axis, angle):
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    return Rotation.from_rotvec(angle * axis).as_matrix()


SHEPPERD_CASES = {
    "trace": (_axis_angle([0.3, -0.5, 0.8], 0.7), 0),
    "x": (_axis_angle([1.0, 0.2, -0.1], np.pi - 1e-3), 1),
    "y": (_axis_angle([0.1, 1.0, 0.3], np.pi - 1e-6), 2),
    "z": (_axis_angle([-0.2, 0.1, 1.0], np.pi - 1e-9), 3),
    "x_exact_180": (_axis_angle([1.0, 0.0, 0.0], np.pi), 1),
    "yz_exact_180": (_axis_angle([0.0, 0.6, 0.8], np.pi), 3),
    "identity": (np.eye(3), 0),
}


@pytest.mark.parametrize("case", list(SHEPPERD_CASES))
def test_rotation_to_quat_each_shepperd_branch_and_near_180(case):
    Rm, branch = SHEPPERD_CASES[case]
    assert _shepperd_branch(Rm) == branch  # the case exercises the intended pivot
    quat = np.asarray(rotation_to_quat(jnp.asarray(Rm, jnp.float64)))
    assert quat[0] >= 0.0
    assert same_rotation_quat(quat, scipy_quat_wxyz(Rm), TOL64)
    np.testing.assert_allclose(np.asarray(quat_to_rotation(jnp.asarray(quat))), Rm, atol=TOL64)


@SETTINGS
@given(unit_quats)
def test_w_nonnegative_convention(quat):
    neg_w = np.concatenate([[-abs(quat[0])], quat[1:]])  # same axis family, w <= 0
    canon = np.asarray(quat_canonical(jnp.asarray(neg_w, jnp.float64)))
    np.testing.assert_array_equal(canon, -neg_w if neg_w[0] < 0 else neg_w)
    pos_w = np.concatenate([[abs(quat[0])], quat[1:]])  # already canonical: returned unchanged
    np.testing.assert_array_equal(np.asarray(quat_canonical(jnp.asarray(pos_w))), pos_w)
    # The quaternion of a rotation is canonical whichever sign produced the rotation.
    q_neg = np.asarray(rotation_to_quat(quat_to_rotation(jnp.asarray(-quat, jnp.float64))))
    q_pos = np.asarray(rotation_to_quat(quat_to_rotation(jnp.asarray(quat, jnp.float64))))
    assert q_neg[0] >= 0.0
    if abs(quat[0]) > 1e-6:  # away from w = 0 the canonical quaternion is unique
        np.testing.assert_allclose(q_neg, q_pos, atol=TOL64)


@SETTINGS
@given(st.floats(-np.pi, np.pi), st.floats(-np.pi / 2 + 1e-3, np.pi / 2 - 1e-3), st.floats(-np.pi, np.pi))
def test_euler_zyx_matches_scipy_and_round_trips(phi, theta, psi):
    rpy = jnp.asarray([phi, theta, psi], jnp.float64)
    Rm = np.asarray(euler_zyx_to_rotation(rpy))
    ref = Rotation.from_euler("ZYX", [psi, theta, phi]).as_matrix()  # intrinsic = Rz Ry Rx
    np.testing.assert_allclose(Rm, ref, atol=TOL64)
    back = np.asarray(rotation_to_euler_zyx(jnp.asarray(Rm)))
    # phi, psi are periodic: compare angles on the circle.
    diff = np.angle(np.exp(1j * (back - np.asarray(rpy))))
    np.testing.assert_allclose(diff, 0.0, atol=1e-9)


@pytest.mark.parametrize("theta", [np.pi / 2, -np.pi / 2])
@pytest.mark.parametrize("phi,psi", [(0.3, -1.1), (2.5, 0.4), (-3.0, 3.0)])
def test_euler_zyx_singularity(theta, phi, psi):
    Rm = np.asarray(euler_zyx_to_rotation(jnp.asarray([phi, theta, psi], jnp.float64)))
    back = np.asarray(rotation_to_euler_zyx(jnp.asarray(Rm)))
    assert back[1] == pytest.approx(theta, abs=TOL_EULER_SINGULAR)
    assert back[2] == 0.0  # convention: psi = 0, the whole x/z rotation goes into phi
    assert np.all(np.isfinite(back))
    np.testing.assert_allclose(np.asarray(euler_zyx_to_rotation(jnp.asarray(back))), Rm, atol=TOL_EULER_SINGULAR)
    # Only phi - psi (theta = +pi/2) or phi + psi (theta = -pi/2) is defined.
    combo = phi - psi if theta > 0 else phi + psi
    assert np.angle(np.exp(1j * (back[0] - combo))) == pytest.approx(0.0, abs=TOL_EULER_SINGULAR)


@SETTINGS
@given(unit_quats, unit_quats)
def test_quat_error_is_vector_part_of_qd_times_q_inverse(qd, q):
    e = np.asarray(quat_error(jnp.asarray(qd, jnp.float64), jnp.asarray(q, jnp.float64)))
    r = Rotation.from_quat(qd[[1, 2, 3, 0]]) * Rotation.from_quat(q[[1, 2, 3, 0]]).inv()
    x, y, z, w = r.as_quat()
    ref = np.array([x, y, z]) * (1.0 if w >= 0 else -1.0)
    np.testing.assert_allclose(e, ref, atol=TOL64)
    # Magnitude sin(angle / 2) and the geodesic angle agree with SciPy.
    angle = float(quat_angle(jnp.asarray(qd), jnp.asarray(q)))
    assert angle == pytest.approx(r.magnitude(), abs=1e-7)
    assert np.linalg.norm(e) == pytest.approx(np.sin(r.magnitude() / 2), abs=TOL64)


@SETTINGS
@given(unit_quats)
def test_quat_error_zero_iff_equal(q):
    qj = jnp.asarray(q, jnp.float64)
    assert np.abs(np.asarray(quat_error(qj, qj))).max() < TOL64
    assert np.abs(np.asarray(quat_error(qj, -qj))).max() < TOL64  # -q is the same rotation
    assert float(quat_angle(qj, -qj)) < 1e-7
    # A rotation by 1e-3 rad away gives an error of norm sin(0.5e-3), not zero.
    delta = np.concatenate([[np.cos(0.5e-3)], np.sin(0.5e-3) * np.array([0.0, 0.6, 0.8])])
    other = quat_multiply(jnp.asarray(delta), qj)
    assert np.linalg.norm(np.asarray(quat_error(other, qj))) == pytest.approx(np.sin(0.5e-3), rel=1e-9)


def test_quat_multiply_and_conjugate_match_scipy():
    rng = np.random.default_rng(4)
    for _ in range(5):
        a, b = Rotation.random(random_state=rng), Rotation.random(random_state=rng)
        qa, qb = a.as_quat()[[3, 0, 1, 2]], b.as_quat()[[3, 0, 1, 2]]
        prod = np.asarray(quat_multiply(jnp.asarray(qa), jnp.asarray(qb)))
        assert same_rotation_quat(prod, (a * b).as_quat()[[3, 0, 1, 2]], TOL64)
        conj = np.asarray(quat_conjugate(jnp.asarray(qa)))
        assert same_rotation_quat(conj, a.inv().as_quat()[[3, 0, 1, 2]], TOL64)


ORIENTATION_FUNCS = {
    "rotation_to_quat": (rotation_to_quat, lambda k: jnp.asarray(Rotation.random(4, random_state=k).as_matrix())),
    "quat_to_rotation": (quat_to_rotation, lambda k: jnp.asarray(Rotation.random(4, random_state=k).as_quat())),
    "euler_zyx_to_rotation": (euler_zyx_to_rotation,
                              lambda k: jnp.asarray(np.random.default_rng(k).uniform(-1.5, 1.5, (4, 3)))),
    "rotation_to_euler_zyx": (rotation_to_euler_zyx, lambda k: jnp.asarray(Rotation.random(4, random_state=k).as_matrix())),
}


@pytest.mark.parametrize("name", list(ORIENTATION_FUNCS))
def test_vmap_jit_dtype(name):
    f, make = ORIENTATION_FUNCS[name]
    xs = make(3).astype(jnp.float64)
    eager = np.stack([np.asarray(f(x)) for x in xs])
    batched = jax.vmap(f)(xs)
    assert batched.dtype == jnp.float64
    np.testing.assert_allclose(np.asarray(batched), eager, atol=1e-15, rtol=0)
    np.testing.assert_allclose(np.asarray(jax.jit(f)(xs[0])), eager[0], atol=1e-15, rtol=0)
    out32 = jax.vmap(f)(xs.astype(jnp.float32))
    assert out32.dtype == jnp.float32
    np.testing.assert_allclose(np.asarray(out32), eager, atol=TOL32 * 10, rtol=0)


@pytest.mark.parametrize("f,arg,shape", [
    (rotation_to_quat, "R", (3, 4)),
    (rotation_to_euler_zyx, "R", (9,)),
    (quat_to_rotation, "quat", (3,)),
    (euler_zyx_to_rotation, "rpy", (4,)),
])
def test_wrong_shapes_raise(f, arg, shape):
    with pytest.raises(ValueError, match=rf"{arg} must have shape"):
        f(jnp.zeros(shape, jnp.float64))


@pytest.mark.parametrize("f", [quat_error, quat_angle, quat_multiply])
def test_binary_quaternion_functions_check_shapes(f):
    q = jnp.asarray([1.0, 0.0, 0.0, 0.0], jnp.float64)
    with pytest.raises(ValueError, match=r"must have shape \(4,\), got \(3,\)"):
        f(q, q[:3])
    with pytest.raises(ValueError, match=r"must have shape \(4,\), got \(2, 4\)"):
        f(jnp.stack([q, q]), q)
