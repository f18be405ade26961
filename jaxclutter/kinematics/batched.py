"""Batched FK + Jacobian for many configurations at once: a Pallas GPU kernel and XLA paths.

``position_and_jacobian_batch(robot, q)`` gives what ``jax.vmap(position_and_jacobian)`` gives,
computed by one of three backends (:mod:`jaxclutter.backends`):

* ``"pallas"``: a Pallas (Triton) kernel, one program per block of configurations, the whole chain
  recursion and Jacobian in registers (:mod:`jaxclutter.core.lanes`). GPU only (or
  ``interpret=True`` anywhere, for tests).
* ``"lanes"``: the same lane-wise code as ordinary XLA operations on (B,) arrays.
* ``"vmap"``: ``jax.vmap`` of :func:`~jaxclutter.kinematics.forward.position_and_jacobian`.

``backend="auto"`` follows the "fk_jacobian" rows of :data:`jaxclutter.backends.RULES`: ``"pallas"``
on a GPU for the "soa" layout, ``"vmap"`` otherwise (also whenever the robot is traced, e.g. passed
as a ``jit`` argument). Speeds of each backend: RESULTS.md, "Throughput: FK + Jacobian and CLIK".

Layouts: ``"aos"`` (default): q (B, n) -> p (B, 3), R (B, 3, 3), J (B, 6, n);
``"soa"``: q (n, B) -> p (3, B), R (3, 3, B), J (6, n, B) (batch last: on the GPU consecutive
threads then read and write consecutive addresses, while in "aos" each thread's outputs are strided).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from jaxclutter import backends as bk
from jaxclutter.backends import check_batch
from jaxclutter.core import lanes as ln
from jaxclutter.kinematics.forward import position_and_jacobian
from jaxclutter.robot import Array, Robot

BACKENDS = bk.BACKENDS
LAYOUTS = bk.LAYOUTS


def _pick(backend: str, layout: str, robot: Robot | None = None) -> str:
    """The backend to run: ``backend`` itself, or for "auto" the "fk_jacobian" rule (module docstring)."""
    bk.check_backend(backend)
    if backend == "auto":
        return bk.auto_backend("fk_jacobian", concrete=bk.is_concrete(robot), layout=layout)
    return backend


def lanes_position_and_jacobian(cc: ln.ChainConstants, q: list) -> tuple[ln.Vec3, list, list]:
    """Lane-wise p (3 lanes), R (3 rows of 3 lanes) and J (6 rows of n lanes)."""
    end, zs, ps = ln.chain(cc, q)
    R = [[end.x[r], end.y[r], end.z[r]] for r in range(3)]
    return end.p, R, ln.jacobian(zs, ps, end.p, cc.revolute)


def position_and_jacobian_batch(robot: Robot, q: Array, *, layout: str = "aos", backend: str = "auto",
                                block: int = 256, num_warps: int = 4, interpret: bool = False
                                ) -> tuple[Array, Array, Array]:
    """End-effector positions, rotations and geometric Jacobians of a batch of configurations.

    Args:
      robot: the chain (concrete for the "pallas" and "lanes" backends).
      q: (B, n) joint positions [rad or m] ("aos") or (n, B) ("soa").
      layout: "aos" or "soa" (module docstring).
      backend: "auto", "pallas", "lanes" or "vmap" (module docstring).
      block: configurations per kernel program (a power of 2; "pallas" only).
      num_warps: warps per program ("pallas" only).
      interpret: run the Pallas kernel in interpret mode (CPU tests).

    Returns:
      (p, R, J): "aos" (B, 3), (B, 3, 3), (B, 6, n); "soa" (3, B), (3, 3, B), (6, n, B).
    """
    q = check_batch(robot, q, layout)
    backend = _pick(backend, layout, robot)
    if backend == "vmap":
        ax = 0 if layout == "aos" else -1
        return jax.vmap(lambda x: position_and_jacobian(robot, x), in_axes=ax, out_axes=ax)(q)
    if q.size == 0:
        backend = "lanes"  # an empty batch: no kernel grid to launch, same (empty) outputs
    cc = ln.chain_constants(robot, snap=backend != "lanes")  # lanes on XLA: unsnapped (chain_constants)
    if backend == "lanes":
        cols = [q[:, i] for i in range(robot.n)] if layout == "aos" else [q[i] for i in range(robot.n)]
        p, R, J = lanes_position_and_jacobian(cc, cols)
        ax = 1 if layout == "aos" else 0  # where the (3,) / (3, 3) / (6, n) axes go around the batch
        stack = lambda xs: jnp.stack([ln.full(x, cols[0]) for x in xs], axis=ax)  # noqa: E731
        return stack(p), jnp.stack([stack(r) for r in R], ax), jnp.stack([stack(r) for r in J], ax)
    bk.check_kernel_launch(block, interpret, q)
    return _pallas_fkj(cc, q, layout, block, num_warps, interpret)


def _pallas_fkj(cc: ln.ChainConstants, q: Array, layout: str, block: int, num_warps: int, interpret: bool):
    from jax.experimental import pallas as pl
    from jax.experimental.pallas import triton as plt

    n = cc.n
    aos = layout == "aos"
    B = q.shape[0] if aos else q.shape[1]
    i32 = jnp.int32

    def at(ref, lead: tuple, rows):
        """The ref's (block,) view at fixed leading indices, batch axis first (aos) or last (soa)."""
        idx = tuple(i32(k) for k in lead)
        return ref.at[(rows,) + idx] if aos else ref.at[idx + (rows,)]

    def kernel(q_ref, p_ref, R_ref, J_ref):
        start = pl.program_id(0) * block
        rows = pl.ds(start, block)
        mask = start + jnp.arange(block) < B
        qs = [plt.load(at(q_ref, (i,), rows), mask=mask, other=0.0) for i in range(n)]
        p, R, J = lanes_position_and_jacobian(cc, qs)
        like = qs[0]
        for r in range(3):
            plt.store(at(p_ref, (r,), rows), ln.full(p[r], like), mask=mask)
            for c in range(3):
                plt.store(at(R_ref, (r, c), rows), ln.full(R[r][c], like), mask=mask)
        for r in range(6):
            for c in range(n):
                plt.store(at(J_ref, (r, c), rows), ln.full(J[r][c], like), mask=mask)

    shapes = [(B, 3), (B, 3, 3), (B, 6, n)] if aos else [(3, B), (3, 3, B), (6, n, B)]
    out = [jax.ShapeDtypeStruct(s, q.dtype) for s in shapes]
    call = pl.pallas_call(kernel, out_shape=out, grid=(pl.cdiv(B, block),), interpret=interpret,
                          compiler_params=plt.CompilerParams(num_warps=num_warps), name="fk_jacobian")
    return tuple(call(q))
