"""Exciting trajectories: finite Fourier series (Swevers et al.), fitted into the joint limits (thesis 2.1.9).

Per joint j, with base pulsation ``wf`` [rad/s] and L harmonics,

    q_j(t)   = q0_j + sum_l a_jl / (wf l) sin(wf l t) - b_jl / (wf l) cos(wf l t)
    qd_j(t)  = sum_l a_jl cos(wf l t) + b_jl sin(wf l t)
    qdd_j(t) = sum_l wf l (b_jl cos(wf l t) - a_jl sin(wf l t))

(periodic with period ``2 pi / wf``; the arm is assumed to track it, no start/stop ramps).
:func:`fit_to_limits` scales each joint's coefficients so the trajectory stays inside the position
limits and the velocity ratings (a margin below both), and :func:`optimise_trajectory` picks, among
random feasible candidates and their perturbations, the one whose stacked base regressor has the
smallest condition number (thesis: "condition number as small as possible while increasing the
minimum singular value"). Host-side NumPy except the batched regressor.
"""

from __future__ import annotations

import dataclasses
import jax
import jax.numpy as jnp
import numpy as np

from jaxclutter.dynamics import regressor
from jaxclutter.utils.report import Progress, silent
from jaxclutter.utils.data import read_json

# Fraction of the position range and of the velocity rating a fitted trajectory may use.
LIMIT_MARGIN = 0.9
# Range used for joints without position limits (continuous joints) [rad].
CONTINUOUS_RANGE = (-np.pi, np.pi)


def joint_rate_limits(robot) -> tuple[np.ndarray, np.ndarray]:
    """(velocity (n,) [rad/s], effort (n,) [N m]) ratings of the robot's joints (``robot.qd_max``, ``robot.tau_max``)."""
    if robot.qd_max is None or robot.tau_max is None:
        raise ValueError(f"robot '{robot.name}' has no joint velocity/torque ratings (qd_max/tau_max); "
                         "identification needs them")
    return np.asarray(robot.qd_max, float), np.asarray(robot.tau_max, float)


def position_range(robot) -> tuple[np.ndarray, np.ndarray]:
    """(lower (n,), upper (n,)) joint range [rad]: the limits, or CONTINUOUS_RANGE where unlimited."""
    lo, hi = np.asarray(robot.lower, float), np.asarray(robot.upper, float)
    return np.where(np.isfinite(lo), lo, CONTINUOUS_RANGE[0]), np.where(np.isfinite(hi), hi, CONTINUOUS_RANGE[1])


@dataclasses.dataclass(frozen=True)
class FourierTrajectory:
    """Coefficients of a finite Fourier trajectory (module docstring).

    Attributes:
      a, b: (n, L) velocity amplitudes [rad/s]. q0: (n,) offsets [rad]. wf: base pulsation [rad/s].
    """

    a: np.ndarray
    b: np.ndarray
    q0: np.ndarray
    wf: float

    @property
    def period(self) -> float:
        return 2 * np.pi / self.wf

    def to_json(self) -> dict:
        return {"a": self.a.tolist(), "b": self.b.tolist(), "q0": self.q0.tolist(), "wf": self.wf}

    @staticmethod
    def from_json(d: dict) -> "FourierTrajectory":
        return FourierTrajectory(np.asarray(d["a"], float), np.asarray(d["b"], float),
                                 np.asarray(d["q0"], float), float(d["wf"]))


def evaluate(traj: FourierTrajectory, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(q, qd, qdd), each (T, n), at times t (T,) [s]."""
    t = np.asarray(t, float)
    L = traj.a.shape[1]
    w = traj.wf * np.arange(1, L + 1)  # (L,)
    s, c = np.sin(t[:, None] * w), np.cos(t[:, None] * w)  # (T, L)
    q = traj.q0 + s @ (traj.a / w).T - c @ (traj.b / w).T
    qd = c @ traj.a.T + s @ traj.b.T
    qdd = c @ (traj.b * w).T - s @ (traj.a * w).T
    return q, qd, qdd


def fit_to_limits(traj: FourierTrajectory, lower, upper, qd_max, margin: float = LIMIT_MARGIN,
                  n_grid: int = 2000) -> FourierTrajectory:
    """Scales each joint's coefficients (and centres limited joints) to stay inside the limits.

    Args:
      traj: the trajectory. lower, upper: (n,) position limits [rad] (+-inf: unlimited).
      qd_max: (n,) velocity ratings [rad/s]. margin: fraction of range and rating allowed.
      n_grid: samples per period for the extrema.

    Returns:
      the scaled trajectory: ``|qd| <= margin qd_max`` and ``q`` inside the central ``margin``
      fraction of a limited joint's range (centre of the range = q0).
    """
    lower, upper = np.asarray(lower, float), np.asarray(upper, float)
    t = np.linspace(0.0, traj.period, n_grid, endpoint=False)
    q, qd, _ = evaluate(traj, t)
    dq = q - traj.q0
    limited = np.isfinite(lower) & np.isfinite(upper)
    centre = np.where(limited, 0.5 * (np.where(limited, lower, 0.0) + np.where(limited, upper, 0.0)), traj.q0)
    # The swing about q0 is not symmetric: centre the swing's midpoint on the range's centre.
    mid = 0.5 * (dq.max(0) + dq.min(0))
    swing = 0.5 * (dq.max(0) - dq.min(0))
    half = np.where(limited, 0.5 * (np.where(limited, upper, 1.0) - np.where(limited, lower, 0.0)), np.inf)
    s_pos = np.where(limited, margin * half / np.maximum(swing, 1e-12), np.inf)
    s_vel = margin * np.asarray(qd_max, float) / np.maximum(np.abs(qd).max(0), 1e-12)
    s = np.minimum(1.0, np.minimum(s_pos, s_vel))
    q0 = np.where(limited, centre - s * mid, traj.q0)
    return FourierTrajectory(traj.a * s[:, None], traj.b * s[:, None], q0, traj.wf)


_batched_regressor = jax.vmap(regressor, in_axes=(None, 0, 0, 0))


def optimise_trajectory(robot, base_idx, seed: int, wf: float = 2 * np.pi * 0.05, harmonics: int = 5,
                        candidates: int = 96, rounds: int = 6, n_grid: int = 100,
                        progress: Progress = silent) -> tuple[FourierTrajectory, float]:
    """Random search plus local perturbation for the best-conditioned feasible Fourier trajectory.

    Args:
      robot: concrete float64 robot (its joint range and ratings are used).
      base_idx: (n_b,) columns of the base parameters (``BaseParameters.base_idx``).
      seed: NumPy seed (same seed, same trajectory).
      wf: base pulsation [rad/s] (default 0.05 Hz, a 20 s period). harmonics: L.
      candidates: candidates per round; rounds: 1 random round + (rounds - 1) perturbation rounds.
      n_grid: samples per period for the condition number.
      progress: called as ``progress("optimise trajectory", rounds done, rounds)``.

    Returns:
      (trajectory, condition number of its stacked base regressor on the grid).
    """
    rng = np.random.default_rng(seed)
    n = robot.n
    lower, upper = np.asarray(robot.lower, float), np.asarray(robot.upper, float)
    qd_max, _ = joint_rate_limits(robot)
    lo_r, hi_r = position_range(robot)
    t = np.linspace(0.0, 2 * np.pi / wf, n_grid, endpoint=False)
    decay = 1.0 / np.arange(1, harmonics + 1)

    def random_one():
        a = rng.normal(size=(n, harmonics)) * decay
        b = rng.normal(size=(n, harmonics)) * decay
        q0 = rng.uniform(lo_r, hi_r)
        return FourierTrajectory(a, b, q0, wf)

    def score(trajs):
        qs = [evaluate(tr, t) for tr in trajs]
        q = np.concatenate([x[0] for x in qs]); qd = np.concatenate([x[1] for x in qs])
        qdd = np.concatenate([x[2] for x in qs])
        with jax.enable_x64(True):
            Y = jax.jit(_batched_regressor)(robot, jnp.asarray(q), jnp.asarray(qd), jnp.asarray(qdd))
            Yb = np.asarray(Y)[..., base_idx].reshape(len(trajs), n_grid * n, len(base_idx))
        sv = np.linalg.svd(Yb, compute_uv=False)
        return sv[:, 0] / sv[:, -1]

    best, best_c = None, np.inf
    for r in range(rounds):
        if best is None:
            cands = [fit_to_limits(random_one(), lower, upper, qd_max) for _ in range(candidates)]
        else:
            step = 0.3 * 0.7**r
            cands = [best]
            for _ in range(candidates - 1):
                a = best.a + step * rng.normal(size=best.a.shape) * decay * np.abs(best.a).max()
                b = best.b + step * rng.normal(size=best.b.shape) * decay * np.abs(best.b).max()
                q0 = best.q0 + step * rng.normal(size=n)
                cands.append(fit_to_limits(FourierTrajectory(a, b, q0, wf), lower, upper, qd_max))
        c = score(cands)
        k = int(np.argmin(c))
        if c[k] < best_c:
            best, best_c = cands[k], float(c[k])
        progress("optimise trajectory", r + 1, rounds)
    return best, best_c


def jaco2_trajectories() -> list[FourierTrajectory]:
    """The five stored exciting trajectories of ``data/identification/jaco2_trajectories.json``."""
    d = read_json("identification", "jaco2_trajectories.json")
    return [FourierTrajectory.from_json(x) for x in d["trajectories"]]
