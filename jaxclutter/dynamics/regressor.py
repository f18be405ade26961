"""The joint-torque regressor ``Y_full(q, qd, qdd)`` with ``tau = Y_full pi_full`` (thesis Eq. 2.42).

Built from the linearity of the Newton-Euler equations, not from 10 n inverse-dynamics calls: the
wrench of link i about the origin of its link frame is ``A_i(w, wd, a) pi_i`` with a (6, 10) block
``A_i`` that depends only on the link's motion (:func:`link_columns`). One forward ``lax.scan`` over
the links computes each block's columns, rotated to the world frame with the moment taken about the
world origin (``F_k``, ``N0_k``), together with each joint's Plucker axis ``(u_j, v_j)``:
``(z_j, p_j x z_j)`` for a revolute joint, ``(0, z_j)`` for a prismatic one. The torque (force) at
joint j of a unit wrench about the origin is ``u_j . N0 + v_j . F``, so

    Y_full[j, 10 i + k] = u_j . N0_k(i) + v_j . F_k(i)   for links i at or after joint j, else 0

(block upper triangular). Vectors are held as three scalars (see :func:`jaxclutter.dynamics.rnea.rnea`),
so under ``vmap`` everything is element-wise on contiguous batches, which runs faster on the CPU than
the same maths on (n, n, 3) link arrays (RESULTS.md, "Dynamics, regressor and base parameters").
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

import numpy as np

from jaxclutter.core.chain import chain_form
from jaxclutter.dynamics.rnea import (
    V3,
    check_g0,
    check_state,
    cross3,
    dot3,
    motion_init,
    motion_inputs,
    motion_step,
    to_base,
)
from jaxclutter.robot import Array, Robot


def link_columns(w: V3, wd: V3, a: V3) -> tuple[list[V3], list[V3]]:
    """Columns of the (6, 10) Newton-Euler block ``[f; n] = A(w, wd, a) pi_i`` of one link.

    ``f = m a + wd x h + w x (w x h)``, ``n = L wd + w x (L w) + h x a`` with ``h = m c``, written out
    per parameter column (the force does not depend on the inertia entries, the moment not on m).

    Args:
      w, wd, a: angular velocity, angular acceleration and origin acceleration (gravity included) of
        the link, in its own frame.

    Returns:
      (f_cols, n_cols): 4 force columns (m, mc_x, mc_y, mc_z) and 9 moment columns (mc_x, mc_y, mc_z,
      l_xx, l_xy, l_xz, l_yy, l_yz, l_zz), in the link frame.
    """
    wx, wy, wz = w
    dx, dy, dz = wd
    ax, ay, az = a
    xx, yy, zz, xy, xz, yz = wx * wx, wy * wy, wz * wz, wx * wy, wx * wz, wy * wz
    O = jnp.zeros_like(wx)
    f_cols = [V3(ax, ay, az), V3(-(yy + zz), xy + dz, xz - dy), V3(xy - dz, -(xx + zz), yz + dx),
              V3(xz + dy, yz - dx, -(xx + yy))]
    n_cols = [V3(O, -az, ay), V3(az, O, -ax), V3(-ay, ax, O),
              V3(dx, xz, -xy), V3(dy - xz, dx + yz, xx - yy), V3(dz + xy, zz - xx, dx - yz),
              V3(-yz, dy, xy), V3(yy - zz, dz - xy, dy + xz), V3(yz, -xz, dz)]
    return f_cols, n_cols


def regressor(robot: Robot, q: Array, qd: Array, qdd: Array, g0: Array | None = None) -> Array:
    """Full joint-torque regressor, Eq. (2.42): ``rnea(robot, pi_full, q, qd, qdd) == Y_full @ pi_full``.

    Args:
      robot: the chain (its ``inertial`` is not used).
      q, qd, qdd: (n,) joint positions, velocities, accelerations [rad or m, /s, /s^2].
      g0: (3,) gravity in the world frame [m/s^2]; default (0, 0, -9.81).

    Returns:
      Y_full: (n, 10 n), column block i (link i + 1) for ``pi_i`` in the thesis order, about link
      frame i + 1; block upper triangular.

    Raises:
      ValueError: naming the argument, for wrong shapes or non-finite concrete input.
    """
    q, qd, qdd = check_state(robot, q, qd, qdd)
    dtype, n = q.dtype, robot.n
    g0 = check_g0(g0, dtype)
    form = chain_form(robot)
    pri = ~np.asarray(form.revolute)

    def forward(carry, x):
        carry, z, p, f, motion = motion_step(carry, x)
        f_cols, n_cols = link_columns(*motion)
        F = [to_base(f, c) for c in f_cols]
        N = [to_base(f, c) for c in n_cols]
        N0 = [cross3(f.p, F[0])] + [N[k] + cross3(f.p, F[k + 1]) for k in range(3)] + N[3:]
        return carry, (z, cross3(p, z), F, N0)

    _, (z, pz, F, N0) = jax.lax.scan(forward, motion_init(form, g0), motion_inputs(form, q, qd, qdd))
    u, v = z, pz  # Plucker axes of revolute joints; prismatic: (0, z)
    o = jnp.zeros((), dtype)
    pick = lambda V, i: V3(V.x[i], V.y[i], V.z[i])  # noqa: E731
    rows = []
    for j in range(n):
        uj, vj = (None, pick(z, j)) if pri[j] else (pick(u, j), pick(v, j))
        row = []
        for i in range(n):
            if i < j:  # link i + 1 comes before joint j + 1: its parameters do not act on joint j + 1
                row += [o] * 10
                continue
            for k in range(10):
                if uj is None:  # prismatic: only the force acts along the axis
                    row.append(dot3(vj, pick(F[k], i)) if k < 4 else o)
                    continue
                e = dot3(uj, pick(N0[k], i))
                row.append(e + dot3(vj, pick(F[k], i)) if k < 4 else e)
        rows.append(jnp.stack(row))
    return jnp.stack(rows)
