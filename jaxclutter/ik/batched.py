"""Batched CLIK rollouts: one Pallas GPU kernel for the whole rollout, or ``vmap`` of the scan.

``clik_rollout_batch(robot, q0, goal, cfg)`` returns what ``jax.vmap(clik_rollout)`` returns (a
:class:`~jaxclutter.ik.clik.Rollout` with a leading batch axis) with one of the backends
(:mod:`jaxclutter.backends`)

* ``"pallas"``: a Pallas (Triton) kernel in which each program carries a block of configurations
  through all ``cfg.horizon`` steps in registers, writing q, the errors and w_m of every step; the
  step is :func:`lane_step`, the lane-wise transcription of ``clik._step`` (same formulas, same
  order of the damped solve, the same pivot floor in the manipulability Cholesky factor).
  GPU only, or ``interpret=True`` for tests.
* ``"lanes"``: the same lane-wise step as XLA operations inside a ``lax.scan`` over steps.
* ``"vmap"``: ``jax.vmap`` of :func:`~jaxclutter.ik.clik.clik_rollout`.

``"auto"`` follows the "clik" rows of :data:`jaxclutter.backends.RULES`: ``"pallas"`` on a GPU for
chains of more than 3 joints and, for shorter chains, with the manipulability objective; ``"vmap"``
for the other short-chain cases on a GPU and whenever the robot or the config is traced; ``"lanes"``
on other backends (CPU). The kernel compiles the robot's chain constants
(:func:`jaxclutter.core.lanes.chain_constants`) and the config's gains in, so both must be concrete. Speeds of each backend: RESULTS.md, "Throughput: FK + Jacobian and CLIK".
"""

from __future__ import annotations

import math
from typing import NamedTuple

import jax
import jax.numpy as jnp
from jax import lax

from jaxclutter import backends as bk
from jaxclutter.backends import check_batch
from jaxclutter.ik.clik import CLIKConfig, Rollout, check_goal, clik_rollout
from jaxclutter.core import lanes as ln
from jaxclutter.core.linalg import cholesky_unrolled, solve_unrolled, spd_solve_unrolled
from jaxclutter.kinematics.redundancy import TASK_ROWS
from jaxclutter.robot import Array, Robot

BACKENDS = bk.BACKENDS
TASK_SIZE = {task: rows.stop for task, rows in TASK_ROWS.items()}
"""Jacobian rows per task: 6, 3, 2."""


class _Gains(NamedTuple):
    """The float settings of a CLIKConfig (concrete)."""

    dt: float
    gain: float
    gain_ori: float
    damping: float
    k0: float
    tol_pos: float
    tol_ori: float
    max_joint_step: float


def concrete_gains(cfg: CLIKConfig) -> _Gains:
    """The float settings of a concrete CLIKConfig as Python floats (for compiling them into a kernel)."""
    vals = []
    for name in _Gains._fields:
        v = getattr(cfg, name)
        if isinstance(v, jax.core.Tracer):
            raise ValueError(f"CLIKConfig.{name} must be concrete for the lane/pallas backends (it is traced)")
        vals.append(float(v))
    return _Gains(*vals)


class LaneInfo(NamedTuple):
    """Step diagnostics as lanes: position-error norm, orientation angle, manipulability."""

    pos_err: ln.Lane
    ori_err: ln.Lane
    w_m: ln.Lane


def lane_task_error(end: ln.LaneFrame, goal: list, task: str, g: _Gains):
    """(gain-weighted error (m lanes), position-error norm, orientation angle), as ``clik.task_error``."""
    if task in ("position2d", "position"):
        ep = ln.vsub(goal, end.p[:len(goal)])
        return [g.gain * e for e in ep], ln.norm(ep), 0.0
    ep = ln.vsub(goal[:3], end.p)
    quat = ln.rotation_to_quat(end.x, end.y, end.z)
    conj = (quat[0], -quat[1], -quat[2], -quat[3])
    qe = ln.quat_multiply(goal[3:], conj)
    flip = qe[0] < 0
    eo = [jnp.where(flip, -v, v) for v in qe[1:]]
    angle = 2 * jnp.arctan2(ln.norm(eo), jnp.abs(qe[0]))
    return [g.gain * e for e in ep] + [g.gain_ori * e for e in eo], ln.norm(ep), angle


def lane_manipulability(J: list, eps: float) -> tuple[list, ln.Lane]:
    """Cholesky factor of J J^T (pivot floor eps * trace, as ``clik._kinematics``) and w_m."""
    m = len(J)
    JJt = [[ln.dot(J[r], J[s]) for s in range(m)] for r in range(m)]
    tr = ln.total([JJt[r][r] for r in range(m)])
    L = cholesky_unrolled(JJt, min_pivot=eps * tr)
    w = L[0][0]
    for r in range(1, m):
        w = w * L[r][r]
    return L, w


def joint_limit_grad_lanes(cc: ln.ChainConstants, q: list, tiny: float) -> list:
    """Gradient of the joint-limit functional w_jl, Eq. (2.25), lane-wise: n lanes [1/rad].

    ``dw_jl/dq_i = -(q_i - qbar_i) / (n (q_iM - q_im)^2)``, 0 for a joint without finite limits; the
    lane-wise twin of :func:`jaxclutter.kinematics.joint_limit_grad` (tests/test_twins.py holds them
    together). ``tiny`` floors the range as ``jnp.finfo(dtype).tiny`` does there.
    """
    n, out = cc.n, []
    for i in range(n):
        lo, hi = cc.lower[i], cc.upper[i]
        if math.isfinite(lo) and math.isfinite(hi):
            rng = max(hi - lo, tiny)
            out.append(-(q[i] - 0.5 * (lo + hi)) / (n * rng * rng))
        else:
            out.append(0.0)
    return out


def lane_step(cc: ln.ChainConstants, q: list, goal: list, task: str, secondary: str, g: _Gains, eps: float,
              tiny: float, chain=ln.chain):
    """One CLIK step, Eq. (2.27), lane-wise: (q_next (n lanes), LaneInfo of q).

    ``chain(cc, q) -> (tool frame, axes, points)`` is the kinematics (:func:`jaxclutter.core.lanes.chain`;
    the DH baseline of the benchmarks passes its own); ``cc`` needs ``n``, ``revolute``, ``lower``, ``upper``.
    """
    n, m = cc.n, TASK_SIZE[task]
    end, zs, ps = chain(cc, q)
    Jfull = ln.jacobian(zs, ps, end.p, cc.revolute)
    J = Jfull[:m]
    L, w_m = lane_manipulability(J, eps)
    Ke, pos_err, ori_err = lane_task_error(end, goal, task, g)
    if secondary == "manipulability":
        H = ln.hessian(zs, Jfull, m, cc.revolute)
        # M = (J J^T)^{-1} J column by column, then dw_m/dq_j = w_m <M, dJ/dq_j>
        Mcols = [solve_unrolled(L, [J[r][i] for r in range(m)]) for i in range(n)]
        qd_a = [g.k0 * w_m * ln.total([ln.mul(Mcols[i][r], H[r][i][j]) for r in range(m) for i in range(n)])
                for j in range(n)]
    elif secondary == "joint_limits":
        qd_a = [ln.mul(g.k0, x) for x in joint_limit_grad_lanes(cc, q, tiny)]
    else:
        qd_a = [0.0] * n
    A = [[ln.add(ln.dot(J[r], J[s]), g.damping ** 2 if r == s else 0.0) for s in range(m)] for r in range(m)]
    rhs = [ln.sub(Ke[r], ln.dot(J[r], qd_a)) for r in range(m)]
    y = spd_solve_unrolled(A, rhs)
    dq = [ln.mul(ln.add(qd_a[i], ln.dot([J[r][i] for r in range(m)], y)), g.dt) for i in range(n)]
    peak = jnp.abs(dq[0])
    for i in range(1, n):
        peak = jnp.maximum(peak, jnp.abs(dq[i]))
    scale = jnp.minimum(1.0, g.max_joint_step / jnp.maximum(peak, tiny))
    return [ln.add(q[i], ln.mul(dq[i], scale)) for i in range(n)], LaneInfo(pos_err, ori_err, w_m)


def lane_evaluate(cc: ln.ChainConstants, q: list, goal: list, task: str, g: _Gains, eps: float) -> LaneInfo:
    """Diagnostics at q without a step (the rollout's last configuration)."""
    end, zs, ps = ln.chain(cc, q)
    J = ln.jacobian(zs, ps, end.p, cc.revolute)[:TASK_SIZE[task]]
    _, w_m = lane_manipulability(J, eps)
    _, pos_err, ori_err = lane_task_error(end, goal, task, g)
    return LaneInfo(pos_err, ori_err, w_m)


def _auto(robot: Robot, cfg: CLIKConfig) -> str:
    """The backend "auto" resolves to: the "clik" rule of :data:`jaxclutter.backends.RULES`."""
    return bk.auto_backend("clik", concrete=bk.is_concrete(robot, cfg), n=robot.n, secondary=cfg.secondary)


def clik_rollout_batch(robot: Robot, q0: Array, goal: Array, cfg: CLIKConfig | None = None, *,
                       backend: str = "auto", block: int = 128, num_warps: int = 4,
                       interpret: bool = False) -> Rollout:
    """CLIK rollouts for a batch of start configurations and goals.

    Args:
      robot: the chain (concrete for "pallas"/"lanes").
      q0: (B, n) starts [rad]. goal: (B, m) goals of ``cfg.task`` (see :mod:`jaxclutter.ik.clik`).
      cfg: settings (concrete for "pallas"/"lanes"); default ``CLIKConfig()``.
      backend: "auto", "pallas", "lanes" or "vmap" (module docstring).
      block, num_warps, interpret: kernel launch settings ("pallas" only; block a power of 2).

    Returns:
      Rollout with q (B, T + 1, n), pos_err / ori_err / w_m (B, T + 1), reached (B,).
    """
    cfg = CLIKConfig() if cfg is None else cfg
    q0 = check_batch(robot, q0, "aos", "q0")
    goal = check_goal(goal, cfg, q0.dtype, batch=q0.shape[0])
    bk.check_backend(backend)
    if backend == "auto":
        backend = _auto(robot, cfg)
    if backend == "vmap":
        return jax.vmap(lambda a, b: clik_rollout(robot, a, b, cfg))(q0, goal)
    g = concrete_gains(cfg)
    fi = jnp.finfo(q0.dtype)
    eps, tiny = float(fi.eps), float(fi.tiny)
    if backend == "lanes" or q0.shape[0] == 0:  # an empty batch has no kernel grid to launch
        # XLA: constants unsnapped, which XLA:CPU fuses with less duplicated work (lanes.chain_constants)
        return _lanes_rollout(ln.chain_constants(robot, snap=False), q0, goal, cfg, g, eps, tiny)
    bk.check_kernel_launch(block, interpret, q0)
    return _pallas_rollout(ln.chain_constants(robot), q0, goal, cfg, g, eps, tiny, block, num_warps, interpret)


def _lanes_rollout(cc, q0, goal, cfg, g, eps, tiny) -> Rollout:
    gl = [goal[:, k] for k in range(goal.shape[1])]
    like = q0[:, 0]

    def body(qs, _):
        qn, info = lane_step(cc, list(qs), gl, cfg.task, cfg.secondary, g, eps, tiny)
        return tuple(ln.full(x, like) for x in qn), (jnp.stack(qs, 1), *(ln.full(x, like) for x in info))

    qT, (qs, pe, oe, wm) = lax.scan(body, tuple(q0[:, i] for i in range(cc.n)), None, length=cfg.horizon)
    last = lane_evaluate(cc, list(qT), gl, cfg.task, g, eps)
    last = [ln.full(x, like) for x in last]
    cat = lambda xs, x: jnp.concatenate([jnp.moveaxis(xs, 0, 1), x[:, None]], axis=1)  # noqa: E731
    return Rollout(q=cat(qs, jnp.stack(qT, 1)), pos_err=cat(pe, last[0]), ori_err=cat(oe, last[1]),
                   w_m=cat(wm, last[2]), reached=(last[0] <= g.tol_pos) & (last[1] <= g.tol_ori))


def _pallas_rollout(cc, q0, goal, cfg, g, eps, tiny, block, num_warps, interpret) -> Rollout:
    from jax.experimental import pallas as pl
    from jax.experimental.pallas import triton as plt

    B, n = q0.shape
    T, mg = cfg.horizon, goal.shape[1]
    i32 = jnp.int32

    def kernel(q0_ref, goal_ref, q_ref, pe_ref, oe_ref, wm_ref, ok_ref):
        start = pl.program_id(0) * block
        rows = pl.ds(start, block)
        mask = start + jnp.arange(block) < B
        q = [plt.load(q0_ref.at[rows, i32(i)], mask=mask, other=0.0) for i in range(n)]
        gl = [plt.load(goal_ref.at[rows, i32(k)], mask=mask, other=1.0) for k in range(mg)]
        like = q[0]

        def put(t, qs, info):
            for i in range(n):
                plt.store(q_ref.at[rows, t, i32(i)], qs[i], mask=mask)
            for ref, v in zip((pe_ref, oe_ref, wm_ref), info):
                plt.store(ref.at[rows, t], ln.full(v, like), mask=mask)

        def body(t, qs):
            qs = list(qs)
            qn, info = lane_step(cc, qs, gl, cfg.task, cfg.secondary, g, eps, tiny)
            put(t, qs, info)
            return tuple(ln.full(x, like) for x in qn)

        qT = list(lax.fori_loop(i32(0), i32(T), body, tuple(q)))
        last = lane_evaluate(cc, qT, gl, cfg.task, g, eps)
        put(i32(T), qT, last)
        ok = (ln.full(last.pos_err, like) <= g.tol_pos) & (ln.full(last.ori_err, like) <= g.tol_ori)
        plt.store(ok_ref.at[rows], ok.astype(jnp.int32), mask=mask)

    f = jax.ShapeDtypeStruct
    out = [f((B, T + 1, n), q0.dtype), f((B, T + 1), q0.dtype), f((B, T + 1), q0.dtype), f((B, T + 1), q0.dtype),
           f((B,), jnp.int32)]
    call = pl.pallas_call(kernel, out_shape=out, grid=(pl.cdiv(B, block),), interpret=interpret,
                          compiler_params=plt.CompilerParams(num_warps=num_warps), name="clik_rollout")
    qs, pe, oe, wm, ok = call(q0, goal)
    return Rollout(q=qs, pos_err=pe, ori_err=oe, w_m=wm, reached=ok != 0)
