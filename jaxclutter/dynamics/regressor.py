"""The joint-torque regressor ``Y_full(q, qd, qdd)`` with ``tau = Y_full pi_full`` (thesis Eq. 2.42).

Built from the linearity of the Newton-Euler equations, not from 10 n inverse-dynamics calls: the
wrench of link i about the origin of DH frame i is ``A_i(w, wd, a) pi_i`` with a (6, 10) block
``A_i`` that depends only on the link's motion (:func:`link_block`), and the torques it causes are
``J_i^T A_i pi_i`` with ``J_i`` the (6, n) Jacobian of that origin, both in frame i. So column block i
of ``Y_full`` is ``J_i^T A_i``: zero in the rows of joints after link i (``Y_full`` is block upper
triangular). One forward recursion and n(n+1)/2 small products per sample, all element-wise.
"""

from __future__ import annotations

import jax.numpy as jnp

from jaxclutter.dynamics.rnea import _check_g0, _check_state, forward_kinematics, link_jacobians
from jaxclutter.robot import Array, Robot


def link_blocks(w: Array, wd: Array, a: Array) -> tuple[Array, Array]:
    """The (6, 10) Newton-Euler blocks ``[f; n] = [A_f; A_n] pi_i`` of every link.

    ``f = m a + wd x h + w x (w x h)``, ``n = L wd + w x (L w) + h x a`` with ``h = m c``, written out
    per parameter column.

    Args:
      w, wd, a: (n, 3) angular velocity, angular acceleration and origin acceleration (gravity
        included) of each link, in its own frame.

    Returns:
      (A_f, A_n): (n, 3, 10) each, columns in the thesis parameter order.
    """
    wx, wy, wz = w[:, 0], w[:, 1], w[:, 2]
    dx, dy, dz = wd[:, 0], wd[:, 1], wd[:, 2]
    ax, ay, az = a[:, 0], a[:, 1], a[:, 2]
    xx, yy, zz, xy, xz, yz = wx * wx, wy * wy, wz * wz, wx * wy, wx * wz, wy * wz
    O = jnp.zeros_like(wx)
    col = lambda *c: jnp.stack(c, axis=-1)  # noqa: E731  (n, 3) column
    f_cols = [a,
              col(-(yy + zz), xy + dz, xz - dy), col(xy - dz, -(xx + zz), yz + dx), col(xz + dy, yz - dx, -(xx + yy))]
    n_cols = [col(O, -az, ay), col(az, O, -ax), col(-ay, ax, O),
              col(dx, xz, -xy), col(dy - xz, dx + yz, xx - yy), col(dz + xy, zz - xx, dx - yz),
              col(-yz, dy, xy), col(yy - zz, dz - xy, dy + xz), col(yz, -xz, dz)]
    zero = jnp.zeros_like(a)
    A_f = jnp.stack(f_cols + [zero] * 6, axis=-1)
    A_n = jnp.stack([zero] + n_cols, axis=-1)
    return A_f, A_n


def regressor(robot: Robot, q: Array, qd: Array, qdd: Array, g0: Array | None = None) -> Array:
    """Full joint-torque regressor, Eq. (2.42): ``rnea(robot, pi_full, q, qd, qdd) == Y_full @ pi_full``.

    Args:
      robot: the chain (its ``inertial`` is not used).
      q, qd, qdd: (n,) joint positions, velocities, accelerations [rad, rad/s, rad/s^2].
      g0: (3,) gravity in the base frame [m/s^2]; default (0, 0, -9.81).

    Returns:
      Y_full: (n, 10 n), column block i (link i + 1) for ``pi_i`` in the thesis order, about DH frame
      i + 1; block upper triangular.

    Raises:
      ValueError: naming the argument, for wrong shapes or non-finite concrete input.
    """
    q, qd, qdd = _check_state(robot, q, qd, qdd)
    k = forward_kinematics(robot, q, qd, qdd, _check_g0(g0, q.dtype))
    Jv, Jw = link_jacobians(k)
    A_f, A_n = link_blocks(k.w, k.wd, k.a)
    Y = jnp.einsum("ijc,icp->jip", Jv, A_f) + jnp.einsum("ijc,icp->jip", Jw, A_n)
    return Y.reshape(robot.n, 10 * robot.n)
