"""Time-stamped joint trajectories of a relocation plan and their limit checks (host-side).

A motion is a joint path (W, n) of waypoints (from the STPIK). :func:`time_motion` makes it a
rest-to-rest trajectory: a cubic spline q(s) through the waypoints over their normalised joint-space
chord length s in [0, 1], timed by the fastest path speed ds/dt that keeps every joint within
``v_frac`` of its speed limit ``Robot.qd_max`` and within ``a_max`` of joint acceleration along the
path (a forward and a backward pass over a grid of s, the classic velocity-and-acceleration bounded
time parametrisation; the curvature term q'' (ds/dt)^2 is left to the torque check). When the
torques, from :func:`jaxclutter.dynamics.rnea` along the samples with the carried object's mass on
the last link, exceed ``tau_frac`` of ``Robot.tau_max``, the speed bound is lowered and the motion
timed again.

The RNEA runs as one compiled ``jax.vmap`` over all samples of a motion (:func:`torques`, a host-edge
function compiled once per robot and padded batch size, like the MJX collision checker).
"""

from __future__ import annotations

import dataclasses
import functools

import numpy as np

from jaxclutter.robot import Robot

TORQUE_BATCH = 2048
"""Samples per compiled RNEA call (batches are padded to a multiple: one compilation serves all)."""


@dataclasses.dataclass(frozen=True)
class Timed:
    """A sampled trajectory.

    Attributes:
      t: (K,) time [s]. q: (K, n) joint angles [rad]. qd: (K, n) [rad/s]. qdd: (K, n) [rad/s^2].
    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray

    @property
    def duration(self) -> float:
        return float(self.t[-1] - self.t[0]) if len(self.t) else 0.0


def _dedup(q: np.ndarray, tol: float = 1e-9) -> np.ndarray:
    keep = np.r_[True, np.abs(np.diff(q, axis=0)).max(1) > tol]
    return q[keep]


@dataclasses.dataclass(frozen=True)
class PathSpline:
    """A cubic spline q(s), s in [0, 1], through waypoints at their normalised chord length."""

    knots: np.ndarray
    spline: object | None
    q0: np.ndarray

    @staticmethod
    def through(q_path: np.ndarray) -> "PathSpline":
        from scipy.interpolate import CubicSpline

        q = _dedup(np.asarray(q_path, float))
        if len(q) < 2:
            return PathSpline(np.zeros(1), None, q[0])
        d = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(q, axis=0), axis=1))]
        s = d / d[-1]
        bc = "natural" if len(q) > 2 else "not-a-knot"
        return PathSpline(s, CubicSpline(s, q, bc_type=bc), q[0])

    def __call__(self, s: np.ndarray, nu: int = 0) -> np.ndarray:
        s = np.asarray(s, float)
        if self.spline is None:
            return np.broadcast_to(self.q0 if nu == 0 else 0.0 * self.q0, s.shape + self.q0.shape).copy()
        return self.spline(s, nu)


def hold(q: np.ndarray, duration: float, dt: float, t0: float = 0.0) -> Timed:
    """The arm at rest at q (n,) for ``duration`` [s] (e.g. while the gripper closes)."""
    k = max(1, int(np.ceil(duration / dt - 1e-9)))
    t = t0 + np.linspace(0.0, duration, k + 1)
    qq = np.broadcast_to(np.asarray(q, float), (k + 1, len(q))).copy()
    return Timed(t, qq, np.zeros_like(qq), np.zeros_like(qq))


def concat(parts: list[Timed]) -> Timed:
    """Joins trajectories that follow each other (each starts where the last ended; the shared sample
    is kept once)."""
    t, q, qd, qdd = [parts[0].t], [parts[0].q], [parts[0].qd], [parts[0].qdd]
    for p in parts[1:]:
        t.append(p.t[1:])
        q.append(p.q[1:])
        qd.append(p.qd[1:])
        qdd.append(p.qdd[1:])
    return Timed(np.concatenate(t), np.concatenate(q), np.concatenate(qd), np.concatenate(qdd))


def payload_params(mass: float, com: np.ndarray) -> np.ndarray:
    """(10,) inertial parameters (thesis order) of a point mass [kg] at com (3,) in the last DH frame [m]."""
    c = np.asarray(com, float)
    L = mass * (c @ c * np.eye(3) - np.outer(c, c))
    return np.array([mass, *(mass * c), L[0, 0], L[0, 1], L[0, 2], L[1, 1], L[1, 2], L[2, 2]])


def link_params(robot: Robot) -> np.ndarray:
    """(n, 10) the robot's inertial parameters per link (thesis order), from ``robot.inertial``."""
    if robot.inertial is None:
        raise ValueError(f"robot {robot.name!r} has no inertial parameters: torques cannot be computed")
    return np.asarray(robot.inertial, float).reshape(robot.n, 10)


@functools.lru_cache(maxsize=4)
def _rnea_batch():
    """Compiled ``vmap`` of :func:`jaxclutter.dynamics.rnea` over (pi, q, qd, qdd) (host-edge function)."""
    import jax

    from jaxclutter.dynamics import rnea

    return jax.jit(jax.vmap(rnea, in_axes=(None, 0, 0, 0, 0)))


def torques(robot: Robot, traj: Timed, payload: np.ndarray | None = None) -> np.ndarray:
    """(K, n) joint torques [N m] along a trajectory by our RNEA (gravity (0, 0, -9.81) m/s^2).

    Args:
      robot: the arm. traj: the samples. payload: (K, 10) or (10,) extra parameters of the last link
        (a carried object, :func:`payload_params`), or None.
    """
    import jax.numpy as jnp

    n = robot.n
    P = link_params(robot)
    K = len(traj.t)
    pi = np.broadcast_to(P.reshape(-1), (K, 10 * n)).copy()
    if payload is not None:
        pi[:, -10:] += np.broadcast_to(np.asarray(payload, float), (K, 10))
    B = TORQUE_BATCH * max(1, int(np.ceil(K / TORQUE_BATCH)))
    pad = lambda x: np.concatenate([x, np.repeat(x[-1:], B - K, 0)])  # noqa: E731
    dtype = robot.a.dtype
    f = _rnea_batch()
    tau = f(robot, jnp.asarray(pad(pi), dtype), jnp.asarray(pad(traj.q), dtype), jnp.asarray(pad(traj.qd), dtype),
            jnp.asarray(pad(traj.qdd), dtype))
    return np.asarray(tau, float)[:K]


def limit_ratios(robot: Robot, traj: Timed, tau: np.ndarray | None = None) -> dict:
    """The trajectory against the arm's limits.

    Returns:
      dict: ``speed`` max_i,k |qd| / qd_max, ``torque`` max |tau| / tau_max (None without tau),
      ``position`` the smallest distance to a finite joint limit [rad] (negative: outside).
    """
    lo, hi = np.asarray(robot.lower, float), np.asarray(robot.upper, float)
    fin = np.isfinite(lo) & np.isfinite(hi)
    margin = np.minimum(traj.q - lo, hi - traj.q)[:, fin]
    out = {"speed": float(np.max(np.abs(traj.qd) / np.asarray(robot.qd_max, float))),
           "torque": None if tau is None else float(np.max(np.abs(tau) / np.asarray(robot.tau_max, float))),
           "position": float(margin.min()) if margin.size else float("inf")}
    return out


A_MAX = 1.5
"""[rad/s^2] joint acceleration bound of the time parametrisation (chosen here: the Jaco² data sheet
rates no acceleration; the torque check decides)."""

GRID = 800
"""Points of the path grid of :func:`sample_bounded`."""


def sample_bounded(path: PathSpline, v_max: np.ndarray, a_max: float, dt: float, t0: float = 0.0,
                   min_T: float = 0.0) -> Timed:
    """The fastest rest-to-rest timing of q(s) with |qd_i| <= v_max_i and |q_i'(s) s_ddot| <= a_max.

    On a grid of s the bound on ds/dt is min_i v_max_i / |q_i'(s)|; a forward pass limits its growth
    and a backward pass its decay to the path acceleration a_max / max_i |q_i'(s)| (so (ds/dt)^2
    changes by at most 2 a ds per cell); t(s) follows by integration, then s(t) is sampled every dt.

    Args:
      path: the spline. v_max: (n,) speed bounds [rad/s]. a_max: joint acceleration bound [rad/s^2].
      dt: sample step [s]. t0: start time [s]. min_T: shortest duration [s] (slower if needed).
    """
    if path.spline is None:
        return hold(path.q0, max(min_T, dt), dt, t0)
    s = np.linspace(0.0, 1.0, GRID)
    d1 = np.abs(path(s, 1))
    big = np.maximum(d1.max(1), 1e-9)
    v_lim = np.min(np.asarray(v_max, float) / np.maximum(d1, 1e-12), axis=1)
    a_lim = a_max / big
    ds = np.diff(s)
    v2 = np.minimum(v_lim, 1e6) ** 2
    v2[0] = v2[-1] = 0.0
    for k in range(GRID - 1):  # forward: accelerate at most a
        v2[k + 1] = min(v2[k + 1], v2[k] + 2 * a_lim[k] * ds[k])
    for k in range(GRID - 2, -1, -1):  # backward: decelerate at most a
        v2[k] = min(v2[k], v2[k + 1] + 2 * a_lim[k + 1] * ds[k])
    sd = np.sqrt(np.maximum(v2, 0.0))
    t_grid = np.r_[0.0, np.cumsum(2 * ds / np.maximum(sd[:-1] + sd[1:], 1e-12))]
    T = float(t_grid[-1])
    if T < min_T:  # a very short motion: stretch it
        t_grid *= min_T / T
        sd *= T / min_T
        T = min_T
    k = max(1, int(np.ceil(T / dt - 1e-9)))
    t = np.linspace(0.0, T, k + 1)
    cell = np.clip(np.searchsorted(t_grid, t, side="right") - 1, 0, GRID - 2)
    sdd_t = (sd[cell + 1] ** 2 - sd[cell] ** 2) / (2 * ds[cell])  # constant within a cell
    tau = t - t_grid[cell]
    s_t = np.clip(s[cell] + sd[cell] * tau + 0.5 * sdd_t * tau ** 2, 0.0, 1.0)
    sd_t = np.maximum(sd[cell] + sdd_t * tau, 0.0)
    q = path(s_t)
    d1t, d2t = path(s_t, 1), path(s_t, 2)
    qd = d1t * sd_t[:, None]
    qdd = d2t * (sd_t ** 2)[:, None] + d1t * sdd_t[:, None]
    qd[[0, -1]] = 0.0
    return Timed(t0 + t, q, qd, qdd)


def time_motion(robot: Robot, q_path: np.ndarray, *, dt: float, t0: float = 0.0, v_frac: float = 0.8,
                tau_frac: float = 1.0, payload: np.ndarray | None = None, min_T: float = 0.3,
                a_max: float = A_MAX, slow_down: float = 1.3, tries: int = 6) -> tuple[Timed, np.ndarray, bool]:
    """A joint path (W, n) as a rest-to-rest trajectory within the speed and torque limits
    (:func:`sample_bounded`; at least ``min_T`` long). While some torque exceeds ``tau_frac`` of
    ``Robot.tau_max``, the speed and acceleration bounds shrink by ``slow_down`` (up to ``tries`` times).

    Returns:
      (trajectory sampled every dt from t0, torques (K, n) [N m], whether every torque is within
      ``tau_frac`` tau_max).
    """
    path = PathSpline.through(q_path)
    v = v_frac * np.asarray(robot.qd_max, float)
    a = a_max
    tau_max = tau_frac * np.asarray(robot.tau_max, float)
    for _ in range(tries):
        traj = sample_bounded(path, v, a, dt, t0, min_T)
        tau = torques(robot, traj, payload)
        if np.all(np.abs(tau) <= tau_max):
            return traj, tau, True
        v, a = v / slow_down, a / slow_down ** 2
    return traj, tau, False
