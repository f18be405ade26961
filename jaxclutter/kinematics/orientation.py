"""Orientation representations: rotation matrices, unit quaternions, ZYX Euler angles.

Quaternions are (w, x, y, z) = (eta, epsilon) with w >= 0 (thesis Eq. 2.5-2.7). All functions are
branch-free (``jnp.where``) so they jit and vmap, and follow the input dtype.
"""

from __future__ import annotations

import jax.numpy as jnp

from jaxclutter.robot import Array


def _check_shape(x: Array, shape: tuple[int, ...], name: str) -> Array:
    x = jnp.asarray(x)
    if x.shape != shape:
        raise ValueError(f"{name} must have shape {shape}, got {x.shape}")
    if not jnp.issubdtype(x.dtype, jnp.floating):
        x = x.astype(jnp.float32)
    return x


def quat_canonical(quat: Array) -> Array:
    """Returns the same rotation with w >= 0 (uniqueness convention below Eq. 2.7)."""
    quat = _check_shape(quat, (4,), "quat")
    return jnp.where(quat[0] < 0, -quat, quat)


def rotation_to_quat(R: Array) -> Array:
    """Unit quaternion of a rotation matrix, Eq. (2.4)-(2.7), by Shepperd's method.

    Args:
      R: (3, 3) rotation matrix.

    Returns:
      quat: (4,) (w, x, y, z), unit norm, w >= 0.
    """
    R = _check_shape(R, (3, 3), "R")
    tr = R[0, 0] + R[1, 1] + R[2, 2]
    # Four candidate formulas; pick the numerically best (largest pivot).
    piv = jnp.stack([tr, R[0, 0], R[1, 1], R[2, 2]])
    k = jnp.argmax(piv)
    one = jnp.ones((), R.dtype)
    qw = jnp.stack([1 + tr, R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    qx = jnp.stack([R[2, 1] - R[1, 2], one + 2 * R[0, 0] - tr, R[0, 1] + R[1, 0], R[0, 2] + R[2, 0]])
    qy = jnp.stack([R[0, 2] - R[2, 0], R[0, 1] + R[1, 0], one + 2 * R[1, 1] - tr, R[1, 2] + R[2, 1]])
    qz = jnp.stack([R[1, 0] - R[0, 1], R[0, 2] + R[2, 0], R[1, 2] + R[2, 1], one + 2 * R[2, 2] - tr])
    cand = jnp.stack([qw, qx, qy, qz])  # (4 candidates, 4 components)
    q = cand[k]
    q = q / jnp.linalg.norm(q)
    return quat_canonical(q)


def quat_to_rotation(quat: Array) -> Array:
    """Rotation matrix of a (not necessarily unit) quaternion; it is normalised first.

    Args:
      quat: (4,) (w, x, y, z).

    Returns:
      R: (3, 3).
    """
    quat = _check_shape(quat, (4,), "quat")
    w, x, y, z = quat / jnp.linalg.norm(quat)
    return jnp.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def quat_multiply(q1: Array, q2: Array) -> Array:
    """Hamilton product q1 * q2 of (4,) quaternions (w, x, y, z)."""
    q1, q2 = _check_shape(q1, (4,), "q1"), _check_shape(q2, (4,), "q2")
    w1, x1, y1, z1 = q1
    w2, x2, y2, z2 = q2
    return jnp.stack(
        [
            w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
            w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
        ]
    )


def quat_conjugate(quat: Array) -> Array:
    """Conjugate (= inverse for a unit quaternion) of a (4,) quaternion."""
    quat = _check_shape(quat, (4,), "quat")
    return quat * jnp.array([1, -1, -1, -1], dtype=quat.dtype)


def quat_error(quat_d: Array, quat: Array) -> Array:
    """Orientation error of the CLIK law, Eq. (2.26): vector part of ``Q_d * Q^{-1}``.

    Written out (Siciliano et al.): ``e_o = eta eps_d - eta_d eps - S(eps_d) eps``, which is the
    vector part of ``Q_d * conj(Q)`` and is expressed in the base frame. The shortest way round is
    taken (the product is flipped to w >= 0), so e_o = 0 only at Q = Q_d.

    Args:
      quat_d: (4,) desired orientation (w, x, y, z). quat: (4,) current orientation.

    Returns:
      e_o: (3,) [dimensionless, = sin(angle/2) * axis].
    """
    quat_d, quat = _check_shape(quat_d, (4,), "quat_d"), _check_shape(quat, (4,), "quat")
    qe = quat_multiply(quat_d, quat_conjugate(quat))
    return jnp.where(qe[0] < 0, -qe[1:], qe[1:])


def quat_angle(quat_d: Array, quat: Array) -> Array:
    """Geodesic angle between two orientations, () in [0, pi] [rad]."""
    quat_d, quat = _check_shape(quat_d, (4,), "quat_d"), _check_shape(quat, (4,), "quat")
    qe = quat_multiply(quat_d, quat_conjugate(quat))
    return 2 * jnp.arctan2(jnp.linalg.norm(qe[1:]), jnp.abs(qe[0]))


def euler_zyx_to_rotation(rpy: Array) -> Array:
    """Rotation of ZYX Euler angles (roll phi, pitch theta, yaw psi), Eq. (2.3).

    ``R = Rz(psi) Ry(theta) Rx(phi)``.

    Args:
      rpy: (3,) [phi, theta, psi] [rad].

    Returns:
      R: (3, 3).
    """
    rpy = _check_shape(rpy, (3,), "rpy")
    phi, theta, psi = rpy
    cf, sf = jnp.cos(phi), jnp.sin(phi)
    ct, st = jnp.cos(theta), jnp.sin(theta)
    cp, sp = jnp.cos(psi), jnp.sin(psi)
    return jnp.array(
        [
            [cp * ct, -sp * cf + cp * st * sf, sp * sf + cp * cf * st],
            [sp * ct, cp * cf + sf * st * sp, -cp * sf + st * sp * cf],
            [-st, ct * sf, ct * cf],
        ]
    )


def rotation_to_euler_zyx(R: Array) -> Array:
    """ZYX Euler angles of a rotation, inverse of :func:`euler_zyx_to_rotation`.

    At the representation singularity theta = +-pi/2 (below Eq. 2.3) only phi -+ psi (resp.
    phi + psi) is defined; we then set psi = 0 and put the whole rotation about x into phi, so the
    returned angles still reproduce R exactly.

    Args:
      R: (3, 3) rotation.

    Returns:
      rpy: (3,) [phi, theta, psi] with theta in [-pi/2, pi/2] [rad].
    """
    R = _check_shape(R, (3, 3), "R")
    eps = 1e3 * jnp.finfo(R.dtype).eps
    ct = jnp.hypot(R[0, 0], R[1, 0])
    theta = jnp.arctan2(-R[2, 0], ct)
    singular = ct < eps
    psi = jnp.where(singular, 0.0, jnp.arctan2(R[1, 0], R[0, 0]))
    phi_regular = jnp.arctan2(R[2, 1], R[2, 2])
    # theta = +pi/2: R[0,1] = sin(phi - psi), R[1,1] = cos(phi - psi); theta = -pi/2:
    # R[0,1] = -sin(phi + psi), R[1,1] = cos(phi + psi). With psi = 0 both give phi directly.
    s = jnp.sign(-R[2, 0])
    phi_singular = jnp.arctan2(s * R[0, 1], R[1, 1])
    phi = jnp.where(singular, phi_singular, phi_regular)
    return jnp.stack([phi, theta, psi]).astype(R.dtype)
