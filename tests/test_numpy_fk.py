"""The package's NumPy DH chain (``jaxclutter.kinematics.numpy_fk``) against Pinocchio on the exported URDF.

It is the NumPy reference of the other kinematics tests, so it gets its own independent check here:
Pinocchio (float64, the same chain through :func:`jaxclutter.to_urdf`), batch shapes against
one-at-a-time calls, dtypes, and bad input.
"""

import numpy as np
import pytest

from jaxclutter import robots, to_urdf
from jaxclutter.kinematics import numpy_fk

import _kin_refs as R

ROBOTS = [("jaco2", lambda: robots.jaco2(np.float64)), ("planar3", lambda: robots.planar3(np.float64))] + [
    (f"random{s}", (lambda s: lambda: R.random_dh_robot(s))(s)) for s in (0, 3, 7, 11)]

TOL_F32 = 2e-5
"""float32 recursion vs float64: ~1e-7 relative per operation over <= 8 joints of ~1 m."""


@pytest.mark.parametrize("make", [m for _, m in ROBOTS], ids=[n for n, _ in ROBOTS])
def test_frames_and_jacobian_match_pinocchio(make):
    robot = make()
    pin_ref = R.PinocchioRef(to_urdf(robot))
    qs = R.random_q(robot, np.random.default_rng(robot.n), 6)
    T = numpy_fk.dh_frames(robot, qs)
    p, Rot, J = numpy_fk.dh_position_and_jacobian(robot, qs)
    assert T.shape == (6, robot.n + 1, 4, 4) and J.shape == (6, 6, robot.n) and T.dtype == np.float64
    np.testing.assert_array_equal(T[:, 0], np.broadcast_to(np.eye(4), (6, 4, 4)))
    for k, q in enumerate(qs):
        T_pin, J_pin = pin_ref.fk_jac(q)
        np.testing.assert_allclose(T[k, -1], T_pin, atol=R.TOL_PIN, rtol=0)
        np.testing.assert_allclose(p[k], T_pin[:3, 3], atol=R.TOL_PIN, rtol=0)
        np.testing.assert_allclose(Rot[k], T_pin[:3, :3], atol=R.TOL_PIN, rtol=0)
        np.testing.assert_allclose(J[k], J_pin, atol=R.TOL_PIN, rtol=0)


def test_any_batch_shape_equals_one_at_a_time_and_mapping_input():
    robot = robots.jaco2(np.float64)
    qs = R.random_q(robot, np.random.default_rng(3), 6).reshape(2, 3, 7)
    T = numpy_fk.dh_frames(robot, qs)
    p, _, J = numpy_fk.dh_position_and_jacobian(numpy_fk.dh_table(robot), qs)  # a mapping works too
    assert T.shape == (2, 3, 8, 4, 4) and J.shape == (2, 3, 6, 7)
    for i in range(2):
        for j in range(3):
            np.testing.assert_array_equal(T[i, j], numpy_fk.dh_frames(robot, qs[i, j]))
            np.testing.assert_array_equal(J[i, j], numpy_fk.dh_position_and_jacobian(robot, qs[i, j])[2])
            np.testing.assert_array_equal(p[i, j], T[i, j, -1, :3, 3])


def test_dtype_default_float64_or_the_inputs():
    robot = robots.jaco2(np.float32)
    q32 = R.random_q(robot, np.random.default_rng(4), 5).astype(np.float32)
    assert numpy_fk.dh_frames(robot, q32).dtype == np.float64  # default: float64 whatever q is
    assert numpy_fk.dh_frames(robot, [0] * 7).dtype == np.float64
    p32, R32, J32 = numpy_fk.dh_position_and_jacobian(robot, q32, dtype=None)  # None: follow q
    assert p32.dtype == R32.dtype == J32.dtype == np.float32
    _, _, J64 = numpy_fk.dh_position_and_jacobian(robot, q32)
    np.testing.assert_allclose(J32, J64, atol=TOL_F32, rtol=0)


@pytest.mark.parametrize("model, q, match", [
    (lambda: robots.jaco2(), np.zeros((2, 6)), r"q must be \(\.\.\., n\) with n = 7 joints, got shape \(2, 6\)"),
    (lambda: robots.jaco2(), np.float64(0.0), r"q must be \(\.\.\., n\)"),
    (lambda: object(), np.zeros(3), "model must be a DH chain .* object has no 'a'"),
    (lambda: {"a": np.zeros(2), "alpha": np.zeros(2), "d": np.zeros(3), "offset": np.zeros(2)}, np.zeros(2),
     "DH parameter 'd' must be \\(n,\\) like 'a'"),
    (lambda: {"a": np.zeros(2), "alpha": [0, np.nan], "d": np.zeros(2), "offset": np.zeros(2)}, np.zeros(2),
     "DH parameter 'alpha' is not finite"),
])
def test_bad_input_names_the_argument(model, q, match):
    with pytest.raises(ValueError, match=match):
        numpy_fk.dh_frames(model(), q)
    with pytest.raises(ValueError, match=match):
        numpy_fk.dh_position_and_jacobian(model(), q)
