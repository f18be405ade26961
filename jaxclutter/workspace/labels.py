"""Workspace labelling of thesis ch. 5.1 / 5.2.1: which null-space objective keeps the constraints.

Three CLIK algorithms on :func:`jaxclutter.robots.planar3` with the planar position task
("position2d", Eq. 2.26 with the (x, y) rows of the Jacobian), or on any other chain (the 7-DoF
Jaco2, :mod:`jaxclutter.workspace.jaco2`) with the 3-D position task ("position", the 3 x n
position rows; see :func:`task_of`):

* F1: Eq. (3.1), no secondary objective;
* F2: Eq. (2.27) maximising the manipulability w_m, Eq. (2.24);
* F3: Eq. (2.27) maximising the joint-limit functional w_jl, Eq. (2.25).

``zeta_k = 1`` when F_k keeps every constraint along the whole rollout and reaches the goal (the
rule is spelled out in :func:`label_pair`), and the class is the Table 5.1 index
``c = 1 + 4 zeta_1 + 2 zeta_2 + zeta_3`` (c1 = 000 ... c8 = 111).

The pure single-instance pieces are :func:`rollout_ok` and :func:`label_pair`; :func:`label_pairs`
is the batched edge: one call of the host-edge labeller :func:`make_jitted_labeller` (the only
functions here that call ``jax.jit``, named ``jitted_*``, cached per configuration).
"""

from __future__ import annotations

import dataclasses
import functools
import math
from typing import Any, Callable

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax

from jaxclutter import robots
from jaxclutter.ik.batched import concrete_gains, lane_step
from jaxclutter.ik.clik import CLIKConfig, clik_step
from jaxclutter import backends as bk
from jaxclutter.core import lanes as ln
from jaxclutter.parallel import map_batched
from jaxclutter.robot import Array, Robot, check_q
from jaxclutter.utils.report import Progress, silent

N_CLASSES = 8
ALGORITHMS = ("none", "manipulability", "joint_limits")
"""Secondary objective of F1, F2, F3 (``CLIKConfig.secondary``)."""

# Table 5.1: class index -> (zeta_1, zeta_2, zeta_3) and the colour of the thesis figures.
CLASS_TABLE: dict[int, tuple[int, int, int]] = {
    1: (0, 0, 0), 2: (0, 0, 1), 3: (0, 1, 0), 4: (0, 1, 1),
    5: (1, 0, 0), 6: (1, 0, 1), 7: (1, 1, 0), 8: (1, 1, 1),
}


@dataclasses.dataclass(frozen=True)
class LabelConfig:
    """Settings of the three labelling rollouts (hashable: it is a static jit argument).

    Attributes:
      dt: integration step [s]. Default 0.01.
      gain: position gain K [1/s]. Default 10 (error shrinks by 0.9 per step when unobstructed).
      damping: lambda of the damped pseudo-inverse [m]. Default 0.01.
      k0_manipulability: k0 of Eq. (2.23) for F2. Default 3: |dw_m/dq| is of order 1 on planar3, so
        the ascent runs at about 3 rad/s, a third of the task gain: strong enough to matter within
        the horizon, slower than the task so the goal is still tracked first.
      k0_joint_limits: k0 of Eq. (2.23) for F3. Default 150: the gradient of Eq. (2.25) is
        ``-(q - qbar) / (n (q_M - q_m)^2)``, about 1/52 of the joint offset for +-120 deg limits, so
        k0 = 150 centres the joints at about 2.9 rad/s per rad of offset, the same rate as F2.
        (With k0 = 1 for both, F2 and F3 barely differ from F1 and the three workspaces coincide.)
      max_joint_step: largest |dq| per step [rad] (uniform scaling, direction kept). Default 0.2.
      horizon: CLIK steps per rollout (static). Default 200 (2 s).
      tol_pos: final position tolerance [m]. Default 1e-3.
      w_min: manipulability threshold of the constraint set (thesis 5.2: 0.1). Default 0.1.
    """

    dt: float = 0.01
    gain: float = 10.0
    damping: float = 1e-2
    k0_manipulability: float = 3.0
    k0_joint_limits: float = 150.0
    max_joint_step: float = 0.2
    horizon: int = 200
    tol_pos: float = 1e-3
    w_min: float = 0.1

    def __post_init__(self):
        if not isinstance(self.horizon, int) or self.horizon < 1:
            raise ValueError(f"LabelConfig.horizon must be a positive int, got {self.horizon!r}")
        for name in ("dt", "gain", "max_joint_step", "tol_pos"):
            if not getattr(self, name) > 0:
                raise ValueError(f"LabelConfig.{name} must be > 0, got {getattr(self, name)!r}")
        for name in ("damping", "k0_manipulability", "k0_joint_limits", "w_min"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"LabelConfig.{name} must be >= 0, got {getattr(self, name)!r}")

    def clik_configs(self, task: str = "position2d") -> tuple[CLIKConfig, CLIKConfig, CLIKConfig]:
        """The CLIK settings of F1, F2 and F3 for ``task`` ("position2d" on planar3, "position" else)."""
        k0 = {"none": 0.0, "manipulability": self.k0_manipulability,
              "joint_limits": self.k0_joint_limits}
        return tuple(
            CLIKConfig(dt=self.dt, gain=self.gain, damping=self.damping, k0=k0[sec],
                       tol_pos=self.tol_pos, max_joint_step=self.max_joint_step,
                       horizon=self.horizon, secondary=sec, task=task)
            for sec in ALGORITHMS
        )


def classes_from_zeta(zeta: Array) -> Array:
    """Table 5.1 class index from the labels, ``c = 1 + 4 zeta_1 + 2 zeta_2 + zeta_3``.

    Args:
      zeta: (..., 3) labels in {0, 1} (bool or int), Eq. (5.1).

    Returns:
      classes: (...,) int32 in 1..8.
    """
    z = jnp.asarray(zeta).astype(jnp.int32)
    if z.shape[-1:] != (3,):
        raise ValueError(f"zeta must have shape (..., 3), got {z.shape}")
    return 1 + 4 * z[..., 0] + 2 * z[..., 1] + z[..., 2]


def zeta_from_classes(classes: Array) -> Array:
    """Inverse of :func:`classes_from_zeta`: (...,) classes in 1..8 -> (..., 3) int32 labels."""
    c = jnp.asarray(classes).astype(jnp.int32) - 1
    return jnp.stack([(c >> 2) & 1, (c >> 1) & 1, c & 1], axis=-1)


PLANAR_ROBOTS = ("planar3",)
"""Robot names labelled on the planar (x, y) task; every other chain gets the 3-D position task."""


def task_of(robot: Robot) -> str:
    """The position task a robot is labelled on: "position2d" (goal (2,)) for the planar arm,
    "position" (goal (3,), the 3 x n position rows of the Jacobian) for any other chain."""
    return "position2d" if robot.name in PLANAR_ROBOTS else "position"


def goal_width(robot: Robot) -> int:
    """Goal length of :func:`task_of`: 2 for the planar arm, 3 otherwise [m]."""
    return 2 if task_of(robot) == "position2d" else 3


def _constraints_ok(robot: Robot, q: Array, w_m: Array, w_min: float) -> Array:
    """() bool: joints within the robot's limits and manipulability at least ``w_min``."""
    inside = jnp.all((q >= robot.lower.astype(q.dtype)) & (q <= robot.upper.astype(q.dtype)))
    return inside & (w_m >= w_min)


def rollout_ok(robot: Robot, q0: Array, goal: Array, cfgs: tuple[CLIKConfig, ...],
               w_min: float) -> Array:
    """Runs several CLIK algorithms side by side in one ``lax.scan``, tracking only the flags.

    Nothing of the trajectory is stored: the carry is the joint vector of each algorithm and a
    running "all constraints kept" flag, which is what makes labelling memory-light under vmap.

    Args:
      robot: the chain.
      q0: (n,) start [rad].
      goal: (2,) planar goal [m].
      cfgs: k CLIK settings with equal ``horizon`` (static).
      w_min: manipulability threshold.

    Returns:
      zeta: (k,) bool, algorithm i kept the constraints at q_0 ... q_T and ended within
      ``cfgs[i].tol_pos`` of the goal.
    """
    horizon = cfgs[0].horizon
    if any(c.horizon != horizon for c in cfgs):
        raise ValueError("rollout_ok: all CLIK configs must share one horizon")
    q0 = check_q(robot, q0, "q0")
    goal = jnp.asarray(goal, q0.dtype)
    k = len(cfgs)

    def body(carry, _):
        qs, ok, _ = carry
        new_q, new_ok, errs = [], [], []
        for i, cfg in enumerate(cfgs):
            q_next, info = clik_step(robot, qs[i], goal, cfg)
            new_q.append(q_next)
            new_ok.append(ok[i] & _constraints_ok(robot, qs[i], info.w_m, w_min))
            errs.append(info.pos_err)
        return (jnp.stack(new_q), jnp.stack(new_ok), jnp.stack(errs)), None

    init = (jnp.broadcast_to(q0, (k, robot.n)), jnp.ones((k,), bool), jnp.zeros((k,), q0.dtype))
    # horizon + 1 iterations: the last one only evaluates q_T (its q_{T+1} is dropped), so the
    # constraints are checked at every visited configuration and the error is that of q_T.
    (_, ok, err), _ = lax.scan(body, init, None, length=horizon + 1)
    tol = jnp.asarray([c.tol_pos for c in cfgs], q0.dtype)
    return ok & (err <= tol)


def label_pair(robot: Robot, q0: Array, goal: Array, config: LabelConfig | None = None) -> Array:
    """Table 5.1 class of one start/goal pair (pure, single instance).

    Horizon, gains, damping and the success rule are those documented in :func:`label_pairs`.

    Args:
      robot: the chain: planar3 (task "position2d") or any other (task "position"), :func:`task_of`.
      q0: (n,) start [rad].
      goal: (2,) desired end-effector position (x, y) on planar3, (3,) otherwise [m, base frame].
      config: settings; defaults to ``LabelConfig()``.

    Returns:
      c: () int32 in 1..8, Table 5.1.
    """
    config = LabelConfig() if config is None else config
    zeta = rollout_ok(robot, q0, goal, config.clik_configs(task_of(robot)), config.w_min)
    return classes_from_zeta(zeta)


def check_pairs(q0: Any, goal: Any, n: int = 3, width: int = 2,
                robot_name: str = "planar3") -> tuple[np.ndarray, np.ndarray]:
    """Host-side check of a batch of start/goal pairs; returns them as NumPy arrays.

    Args:
      q0: (B, n) starts [rad]. goal: (B, width) goals [m]. robot_name: for the messages.

    Raises:
      ValueError: q0 not (B, n), goal not (B, width), different B, empty batch, or NaN/inf.
    """
    q0, goal = np.asarray(q0), np.asarray(goal)
    if q0.ndim != 2 or q0.shape[1] != n:
        raise ValueError(f"q0 must have shape (B, {n}) [rad] for robot '{robot_name}', got {q0.shape}")
    if goal.ndim != 2 or goal.shape[1] != width:
        raise ValueError(f"goal must have shape (B, {width}) [m] for robot '{robot_name}' "
                         f"(task {'position2d' if width == 2 else 'position'}), got {goal.shape}")
    if q0.shape[0] != goal.shape[0]:
        raise ValueError(f"q0 and goal must have the same batch size, got {q0.shape[0]} and {goal.shape[0]}")
    if q0.shape[0] == 0:
        raise ValueError("q0 and goal are empty (B = 0)")
    for name, x in (("q0", q0), ("goal", goal)):
        if not np.issubdtype(x.dtype, np.number):
            raise ValueError(f"{name} must be numeric, got dtype {x.dtype}")
        bad = ~np.isfinite(x).all(axis=1)
        if bad.any():
            raise ValueError(f"{name} contains NaN or inf in {int(bad.sum())} row(s), first at row {int(np.argmax(bad))}")
    return q0, goal


@functools.lru_cache(maxsize=16)
def jitted_vmap_labeller(config: LabelConfig) -> Callable[[Robot, Array, Array], Array]:
    """Host edge: ``jax.jit(jax.vmap(label_pair))`` for one configuration (cached): (robot, (B, 3), (B, 2)) -> (B,)."""
    return jax.jit(jax.vmap(lambda r, q, g: label_pair(r, q, g, config), in_axes=(None, 0, 0)))


def rollout_margins_lanes(robot: Robot, q0: Array, goal: Array, cfgs: tuple[CLIKConfig, ...],
                          w_min: float) -> Array:
    """The batched rollout scan: signed margins (B, k) of k CLIK algorithms run side by side, lane-wise.

    Labels and margins both come from this one scan: ``zeta = margins >= 0`` (:func:`rollout_ok_lanes`,
    the labeller of :func:`label_pairs`), and the margins themselves are
    :func:`jaxclutter.workspace.margins.margin_pairs` (definition in :mod:`jaxclutter.workspace.margins`):
    per algorithm the minimum over q_0 ... q_T of the joint term (distance to the nearer limit over
    half the range, limited joints only) and the manipulability term ``clip((w_m - w_min) / w_min, -1, 1)``,
    and the goal term ``clip((tol_pos - e_T) / tol_pos, -1, 1)``. Each term is a difference ``a - b`` of a
    comparison ``a >= b`` of the success rule of :func:`rollout_ok` divided by a positive scale, so it
    is >= 0 exactly when that clause holds (NaN anywhere makes the margin NaN, a failure), and the
    sign of the margin is the label of :func:`rollout_ok`.

    Every scalar of the k rollouts is a (B,) array and the robot's chain constants and limits are
    compiled in (:func:`jaxclutter.ik.batched.lane_step`: no tiny batched matmuls); same formulas as
    :func:`rollout_ok`.

    Args:
      robot: the concrete chain. q0: (B, n) starts [rad]. goal: (B, m) [m] (m = 2 or 3, as the
        task of ``cfgs``). cfgs: k CLIK settings with one horizon. w_min: manipulability threshold.

    Returns:
      margins: (B, k) in q0's dtype, at most 1.
    """
    horizon = cfgs[0].horizon
    if any(c.horizon != horizon for c in cfgs):
        raise ValueError("rollout_margins_lanes: all CLIK configs must share one horizon")
    cc, fi, gains = ln.chain_constants(robot, snap=False), jnp.finfo(q0.dtype), [concrete_gains(c) for c in cfgs]
    gl, like = [goal[:, i] for i in range(goal.shape[1])], q0[:, 0]
    lim = [(j, lo, hi) for j, (lo, hi) in enumerate(zip(cc.lower, cc.upper)) if math.isfinite(lo) and math.isfinite(hi)]
    w_scale = w_min if w_min > 0 else 1.0

    def term(q, w_m):
        t = jnp.clip((ln.full(w_m, like) - w_min) / w_scale, -1.0, 1.0)
        for j, lo, hi in lim:
            t = jnp.minimum(t, jnp.minimum(q[j] - lo, hi - q[j]) / (0.5 * (hi - lo)))
        return t

    def body(carry, _):
        qs, mins, _ = carry
        new_q, new_m, errs = [], [], []
        for i, cfg in enumerate(cfgs):
            q = list(qs[i])
            q_next, info = lane_step(cc, q, gl, cfg.task, cfg.secondary, gains[i], float(fi.eps), float(fi.tiny))
            new_q.append(tuple(ln.full(x, like) for x in q_next))
            new_m.append(jnp.minimum(mins[i], term(q, info.w_m)))
            errs.append(ln.full(info.pos_err, like))
        return (tuple(new_q), tuple(new_m), tuple(errs)), None

    q_init = tuple(q0[:, j] for j in range(robot.n))
    init = (tuple(q_init for _ in cfgs), tuple(jnp.ones_like(like) for _ in cfgs),
            tuple(jnp.zeros_like(like) for _ in cfgs))
    (_, mins, err), _ = lax.scan(body, init, None, length=horizon + 1)  # as rollout_ok: q_0 ... q_T checked
    return jnp.stack([jnp.minimum(m, jnp.clip((c.tol_pos - e) / c.tol_pos, -1.0, 1.0))
                      for m, e, c in zip(mins, err, cfgs)], axis=1)


def rollout_ok_lanes(robot: Robot, q0: Array, goal: Array, cfgs: tuple[CLIKConfig, ...], w_min: float) -> Array:
    """:func:`rollout_ok` for a batch: the signs of :func:`rollout_margins_lanes`.

    Held to :func:`rollout_ok` by tests/test_twins.py and tests/test_workspace.py.

    Args:
      robot: the concrete chain. q0: (B, n) starts [rad]. goal: (B, m) [m]. cfgs, w_min: as rollout_ok.

    Returns:
      zeta: (B, k) bool.
    """
    return rollout_margins_lanes(robot, q0, goal, cfgs, w_min) >= 0


def jitted_lanes_labeller(config: LabelConfig, dtype: Any, robot: Robot | None = None) -> Callable[[Array, Array], Array]:
    """Host edge: jitted lane-wise labeller for one configuration, dtype and robot (default ``planar3``):
    ((B, n), (B, m)) -> (B,) classes. Cached by the robot's fingerprint (:meth:`Robot.cache_key`)."""
    robot = robots.planar3(dtype) if robot is None else robot.astype(dtype)
    return _jitted_lanes_labeller(config, np.dtype(dtype), robot.cache_key())


@functools.lru_cache(maxsize=16)
def _jitted_lanes_labeller(config: LabelConfig, dtype: Any, key):
    robot = key.robot  # equal keys have equal fingerprints: the cache never holds a stale chain
    cfgs = config.clik_configs(task_of(robot))
    return jax.jit(lambda q, g: classes_from_zeta(rollout_ok_lanes(robot, q, g, cfgs, config.w_min)))


def make_jitted_labeller(config: LabelConfig, dtype: Any, robot: Robot | None = None) -> Callable[[Array, Array], Array]:
    """Host edge: the jitted batch labeller :func:`label_pairs` uses, ((B, n), (B, m)) -> (B,) classes.

    planar3 (``robot`` None): the "labeller" rule of :data:`jaxclutter.backends.RULES` picks it:
    ``"lanes"`` (on the CPU) gives :func:`jitted_lanes_labeller`, ``"vmap"`` (elsewhere)
    :func:`jitted_vmap_labeller`; both give the same classes (tests/test_workspace.py). Any other chain
    (the 7-joint Jaco2, an arm loaded from a URDF): the lane-wise scan on every backend
    (``experiments/bench_workspace.py`` times both).
    """
    if (robot is not None and robot.name != "planar3") or bk.auto_backend("labeller") == "lanes":
        return jitted_lanes_labeller(config, np.dtype(dtype), robot)
    return functools.partial(jitted_vmap_labeller(config), robots.planar3(dtype) if robot is None else robot)



def label_pairs(q0: Any, goal: Any, config: LabelConfig | None = None, *, robot: Robot | None = None,
                chunk: int | None = None, progress: Progress = silent, mesh: Any = None) -> np.ndarray:
    """Table 5.1 classes of a batch of start/goal pairs on ``planar3`` or ``robot`` (all three algorithms).

    One jitted batch call (:func:`make_jitted_labeller`: lane-wise on the CPU, ``vmap`` of
    :func:`label_pair` on a GPU) over the batch; no Python loop over samples or time. With
    ``chunk`` the batch is cut into padded chunks of that size (one compilation), which bounds
    memory and lets ``progress`` report.

    The rollouts (defaults of :class:`LabelConfig`, shared by F1, F2 and F3):

    * horizon 200 steps of dt = 0.01 s (2 s), position gain K = 10/s, damping lambda = 0.01 m,
      joint step capped at 0.2 rad, k0 = 3 for F2 and k0 = 150 for F3 (see :class:`LabelConfig`).
      With K dt = 0.1 an unobstructed rollout shrinks the error by 0.9 per step, so even a 6 m
      error falls below 1 mm in about 85 steps; 200 steps leave room for the capped steps of long
      motions, and the null-space objective keeps acting after convergence, as on a real arm
      holding the goal.
    * Success rule: ``zeta_k = 1`` iff at every visited configuration q_0 ... q_200 all joints are
      within the robot's limits (planar3: +-120 deg) and ``w_m >= 0.1`` (thesis 5.2), and the final
      position error is at most 1 mm. The final-error clause makes an unreachable goal (farther than
      3 m) or a rollout stuck at a singularity a failure even if no threshold was crossed: the
      thesis counts a point of the workspace for an algorithm only if the algorithm gets there.

    With ``robot`` (e.g. ``jc.robots.jaco2()``) the same three algorithms run on that chain with the
    3-D position task (:func:`task_of`), its joint limits (continuous joints unchecked) and
    ``config.w_min`` as the threshold on the 3 x n position Jacobian's manipulability; for the Jaco2
    use :func:`jaxclutter.workspace.jaco2.jaco2_label_config` (documents its threshold and gains).

    Args:
      q0: (B, n) start configurations [rad] (n = 3 on planar3); the dtype is followed (float32
        unless x64 is on).
      goal: (B, 2) goals (x, y) [m] on planar3, (B, 3) (x, y, z) [m] on any other robot.
      config: settings; defaults to ``LabelConfig()``.
      robot: the chain (None: ``robots.planar3()``).
      chunk: optional chunk size (default: the whole batch at once).
      progress: ``progress("label", done, B)`` with the number of pairs done after each chunk.
      mesh: optional ``jax.sharding.Mesh`` from :func:`jaxclutter.parallel.make_mesh`: the batch
        axis of every chunk is sharded over its devices (data parallel, no communication). Classes
        equal the single-device ones (see tests/test_parallel.py).

    Returns:
      classes: (B,) int32 in 1..8.
    """
    config = LabelConfig() if config is None else config
    if not isinstance(config, LabelConfig):
        raise ValueError(f"config must be a LabelConfig or None, got {type(config).__name__}")
    if robot is not None and not isinstance(robot, Robot):
        raise ValueError(f"robot must be a jaxclutter Robot or None, got {type(robot).__name__}")
    name = "planar3" if robot is None else robot.name
    n = 3 if robot is None else robot.n
    q0, goal = check_pairs(q0, goal, n, 2 if robot is None else goal_width(robot), name)
    dtype = jnp.asarray(q0[:1] if np.issubdtype(q0.dtype, np.floating) else q0[:1].astype(float)).dtype
    np_dtype = np.dtype(dtype)
    return map_batched(make_jitted_labeller(config, np_dtype, robot), q0.astype(np_dtype), goal.astype(np_dtype), mesh=mesh,
                       chunk=chunk, progress=progress or silent, stage="label")
