"""Inverse kinematics to a tolerance: CLIK steps until the goal is reached (time to solution).

A fixed-horizon rollout (:func:`jaxclutter.ik.clik_rollout`) runs every problem for ``cfg.horizon`` steps
and writes the whole trajectory; a user who needs joint angles for a pose wants the opposite: stop as
soon as the goal is within ``cfg.tol_pos`` / ``cfg.tol_ori``, and return only the answer.

* :func:`solve_ik`: one problem, pure and single instance, a ``lax.while_loop`` of CLIK steps
  (Eq. 2.27) that stops when reached or after ``max_iters`` steps. Under ``jax.vmap`` the loop runs until
  the last lane is done (finished lanes are frozen), so one slow problem holds the whole batch.
* :func:`make_ik_solver`: the host edge for large batches. It runs ``chunk`` steps at a time through
  :func:`jaxclutter.ik.clik_rollout_batch` (Pallas kernels on a GPU, the lane-wise scan on a CPU, or
  ``vmap``), keeps only the problems not yet reached, and compacts them into a smaller batch (batch
  sizes from a fixed ladder, so each size compiles once), until all are reached or ``max_iters``.

:func:`newton_config` gives CLIK settings for solving rather than for smooth motion: gain x dt = 1, i.e.
each step is a damped Gauss-Newton step on the task error (the thesis's CLIK with K = 1 / dt). The default
CLIK (gain x dt = 0.1) shrinks the error by 0.9 per step and needs about 130 steps per goal.
"""

from __future__ import annotations

import dataclasses
from typing import Callable, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax

from jaxclutter.ik.batched import clik_rollout_batch
from jaxclutter.ik.clik import CLIKConfig, check_goal, clik_step
from jaxclutter.robot import Array, Robot, check_q


def newton_config(task: str = "pose", *, chunk: int = 8, max_joint_step: float = 0.5,
                  damping: float = 1e-2, tol_pos: float = 1e-3, tol_ori: float = 1e-3,
                  secondary: str = "none") -> CLIKConfig:
    """CLIK settings whose step is a damped Gauss-Newton step (gain x dt = 1).

    Args:
      task: "position2d", "position" or "pose".
      chunk: steps per call of the batched solver (the ``horizon`` of each chunk).
      max_joint_step: largest |dq| per step [rad] (direction kept).
      damping: lambda of the damped pseudo-inverse [m].
      tol_pos, tol_ori: what counts as reached [m], [rad].
      secondary: null-space objective (see :class:`CLIKConfig`).
    """
    dt = 0.01
    return CLIKConfig(dt=dt, gain=1.0 / dt, gain_ori=1.0 / dt, damping=damping, max_joint_step=max_joint_step,
                      tol_pos=tol_pos, tol_ori=tol_ori, horizon=chunk, task=task, secondary=secondary)


class IKSolution(NamedTuple):
    """Result of an IK solve.

    Attributes:
      q: (n,) or (B, n) final joints [rad].
      reached: () or (B,) bool, final errors within the tolerances.
      iterations: () or (B,) int32 CLIK steps taken (the batched solver counts whole chunks).
      pos_err: () or (B,) final position-error norm [m].
      ori_err: () or (B,) final orientation-error angle [rad] (0 for position tasks).
    """

    q: Array
    reached: Array
    iterations: Array
    pos_err: Array
    ori_err: Array


def solve_ik(robot: Robot, q0: Array, goal: Array, cfg: CLIKConfig | None = None,
             max_iters: int = 200) -> IKSolution:
    """CLIK steps from ``q0`` until ``goal`` is reached or ``max_iters`` steps were taken.

    Args:
      robot: the chain.
      q0: (n,) start [rad].
      goal: (m,) goal of ``cfg.task`` (see :mod:`jaxclutter.ik.clik`).
      cfg: CLIK settings (``cfg.horizon`` is not used); default :func:`newton_config` ("pose").
      max_iters: most steps (static, >= 0).

    Returns:
      IKSolution of this problem.
    """
    cfg = newton_config() if cfg is None else cfg
    if not isinstance(max_iters, int) or max_iters < 0:
        raise ValueError(f"max_iters must be an int >= 0, got {max_iters!r}")
    q0 = check_q(robot, q0, "q0")
    goal = check_goal(goal, cfg, q0.dtype)
    # A step's diagnostics describe the configuration it starts from: each iteration tests q and proposes
    # the next q in one pass, and a q found reached is kept, not stepped.
    def done(info):
        return (info.pos_err <= cfg.tol_pos) & (info.ori_err <= cfg.tol_ori)

    def cond(state):
        _, it, stop = state
        return (~stop) & (it < max_iters)

    def body(state):
        q, it, _ = state
        q_next, info = clik_step(robot, q, goal, cfg)
        ok = done(info)
        return jnp.where(ok, q, q_next), it + jnp.where(ok, 0, 1).astype(jnp.int32), ok

    q, it, _ = lax.while_loop(cond, body, (q0, jnp.zeros((), jnp.int32), jnp.zeros((), bool)))
    _, info = clik_step(robot, q, goal, cfg)
    return IKSolution(q, done(info), it, info.pos_err, info.ori_err)


@dataclasses.dataclass(frozen=True)
class BatchSolveConfig:
    """Settings of :func:`make_ik_solver`.

    Attributes:
      clik: CLIK settings; ``clik.horizon`` is the chunk (steps between two checks).
      max_iters: most steps per problem (rounded up to whole chunks).
      backend: backend of :func:`jaxclutter.ik.clik_rollout_batch` ("auto", "pallas", "lanes", "vmap").
      min_batch: smallest compiled batch; the ladder of batch sizes is min_batch * 4^k.
    """

    clik: CLIKConfig = dataclasses.field(default_factory=newton_config)
    max_iters: int = 200
    backend: str = "auto"
    min_batch: int = 1024

    def __post_init__(self):
        if not isinstance(self.max_iters, int) or self.max_iters < 0:
            raise ValueError(f"BatchSolveConfig.max_iters must be an int >= 0, got {self.max_iters!r}")
        if not isinstance(self.min_batch, int) or self.min_batch < 1:
            raise ValueError(f"BatchSolveConfig.min_batch must be an int >= 1, got {self.min_batch!r}")


def _ladder_size(k: int, min_batch: int) -> int:
    """Smallest size min_batch * 4^j that holds k problems."""
    size = min_batch
    while size < k:
        size *= 4
    return size


def make_ik_solver(robot: Robot, cfg: BatchSolveConfig | None = None, **kernel_kw) -> Callable[[Array, Array], IKSolution]:
    """Host edge: a batched IK solver that stops each problem once it is reached (compiles per batch size).

    Each round runs ``cfg.clik.horizon`` CLIK steps on the problems still open, then drops the reached ones
    and compacts the rest into the next size of the ladder, so the work per round shrinks with the open
    set. The state stays on the device; a round transfers one integer (the open count) to the host. The compiled chunk functions are kept in the returned solver, so a
    second call with the same sizes does not compile again.

    Args:
      robot: the chain (concrete).
      cfg: solver settings (default :class:`BatchSolveConfig`).
      **kernel_kw: passed to :func:`jaxclutter.ik.clik_rollout_batch` (``block``, ``num_warps``, ``interpret``).

    Returns:
      ``solve(q0 (B, n), goal (B, m)) -> IKSolution`` with (B,)-shaped fields (NumPy arrays).
    """
    cfg = BatchSolveConfig() if cfg is None else cfg
    round_fns: dict[int, Callable] = {}
    steps_per_round = cfg.clik.horizon

    def one_round(size: int):
        """A compiled round over ``size`` lanes: gather the open problems, run one chunk, scatter back.

        ``idx`` (size,) holds the open problems' rows, padded with B (out of range: gathered clipped,
        scattered nowhere); returns the updated state, the next open rows compacted to the front (padded
        with B) and their count.
        """
        if size not in round_fns:
            def run(state, goal, idx, k):
                q, reached, iters, pe, oe = state
                B = q.shape[0]
                r = clik_rollout_batch(robot, jnp.take(q, idx, axis=0, mode="clip"),
                                       jnp.take(goal, idx, axis=0, mode="clip"), cfg.clik,
                                       backend=cfg.backend, **kernel_kw)
                lane = jnp.arange(size)
                valid = lane < k
                put = jnp.where(valid, idx, B)
                state = (q.at[put].set(r.q[:, -1], mode="drop"),
                         reached.at[put].set(r.reached, mode="drop"),
                         iters.at[put].add(steps_per_round, mode="drop"),
                         pe.at[put].set(r.pos_err[:, -1], mode="drop"),
                         oe.at[put].set(r.ori_err[:, -1], mode="drop"))
                still = valid & ~r.reached
                (pos,) = jnp.nonzero(still, size=size, fill_value=size)
                nxt = jnp.where(pos < size, jnp.take(idx, pos, mode="clip"), B)
                return state, nxt, jnp.sum(still)
            round_fns[size] = jax.jit(run)
        return round_fns[size]

    def solve(q0, goal) -> IKSolution:
        q0 = np.asarray(q0)
        goal = np.asarray(goal)
        if q0.ndim != 2 or q0.shape[1] != robot.n:
            raise ValueError(f"q0 must have shape (B, {robot.n}), got {q0.shape}")
        B = q0.shape[0]
        goal = check_goal(jnp.asarray(goal), cfg.clik, q0.dtype, batch=B)
        dt = goal.dtype
        state = (jnp.asarray(q0, dt), jnp.zeros(B, bool), jnp.zeros(B, jnp.int32),
                 jnp.full(B, jnp.inf, dt), jnp.full(B, jnp.inf, dt))
        k = B
        size = _ladder_size(k, cfg.min_batch)
        idx = jnp.concatenate([jnp.arange(B, dtype=jnp.int32), jnp.full(size - B, B, jnp.int32)])
        steps = 0
        while k and steps < cfg.max_iters:
            state, nxt, k_dev = one_round(size)(state, goal, idx, jnp.int32(k))
            k = int(k_dev)  # the one host transfer per round: how many problems are still open
            size = _ladder_size(k, cfg.min_batch) if k else size  # never grows: k only falls
            idx = nxt[:size]
            steps += steps_per_round
        q, reached, iters, pe, oe = (np.asarray(a) for a in state)
        return IKSolution(q, reached, iters, pe, oe)

    return solve
