"""A signed reachability margin per algorithm instead of the 0/1 label (thesis conclusion: "introduction
of a metric instead of the binary classification").

Definition (per algorithm F_k, along its rollout q_0 ... q_T of :func:`~jaxclutter.workspace.labels.label_pair`)::

    m_joint = min_t min_j min(q_j - q_lo_j, q_hi_j - q_j) / ((q_hi_j - q_lo_j) / 2)   (limited joints)
    m_manip = min_t clip((w_m(q_t) - w_min) / w_min, -1, 1)
    m_goal  = clip((tol_pos - e_T) / tol_pos, -1, 1)    (e_T: final position error [m])
    margin  = min(m_joint, m_manip, m_goal)

m_joint is 1 with every joint at the centre of its range, 0 on a limit and negative beyond it;
m_manip is the relative excess of the manipulability over its threshold, saturated at +-1 (far
from the threshold the exact value does not matter); m_goal is 1 for an exact arrival, 0 at the
tolerance and -1 for a miss by twice the tolerance or more. Each term is >= 0 exactly when its
clause of the success rule holds (every term is a difference ``a - b`` of the rule's comparison
``a >= b``, which in IEEE arithmetic has the comparison's sign, divided by a positive scale), so ``margin >= 0`` iff ``zeta_k = 1`` (the classes follow from the
signs, :func:`classes_from_margins`), and the magnitude says how close the rollout came to
violating (or to satisfying) the rule. Margins are at most 1; they go below -1 only when a
rollout drives a joint beyond its limit by more than half its range (the rollouts are not clamped).

:func:`margin_pairs` is the batched edge; its scan,
:func:`~jaxclutter.workspace.labels.rollout_margins_lanes`, is the one that labels too: the lane-wise labeller of
:func:`~jaxclutter.workspace.labels.label_pairs` takes the margins' signs, and its vmap labeller
(:func:`~jaxclutter.workspace.labels.rollout_ok`) gives the same classes (tests). The regression network is :class:`jaxclutter.workspace.networks.Net` with 3 outputs, trained with
:func:`margin_loss` by :func:`jaxclutter.learn.fit`; :func:`calibration` compares predicted and true
margins.
"""

from __future__ import annotations

import functools
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from jaxclutter import robots
from jaxclutter.core import lanes as ln
from jaxclutter.parallel import map_batched
from jaxclutter.robot import Array, Robot
from jaxclutter.utils.report import Progress, figure, save_figure, silent
from jaxclutter.workspace.labels import (
    LabelConfig, check_pairs, classes_from_zeta, goal_width, rollout_margins_lanes, task_of,
)


@functools.lru_cache(maxsize=16)
def _margins_fn(config: LabelConfig, dtype: Any, key):
    robot = key.robot  # a Robot.cache_key(): equal by fingerprint
    cfgs = config.clik_configs(task_of(robot))
    return jax.jit(lambda q, g: rollout_margins_lanes(robot, q, g, cfgs, config.w_min))


def margin_pairs(q0: Any, goal: Any, config: LabelConfig | None = None, *, robot: Robot | None = None,
                 chunk: int | None = None, progress: Progress = silent) -> np.ndarray:
    """Signed margins (B, 3) of F1, F2, F3 for a batch of pairs (module docstring for the definition).

    Same rollouts, inputs and checks as :func:`~jaxclutter.workspace.labels.label_pairs`;
    ``progress("margins", done, B)`` after each chunk.

    Returns:
      (B, 3) float margins; ``classes_from_margins`` of them equals ``label_pairs``.
    """
    config = LabelConfig() if config is None else config
    if not isinstance(config, LabelConfig):
        raise ValueError(f"config must be a LabelConfig or None, got {type(config).__name__}")
    if robot is not None and not isinstance(robot, Robot):
        raise ValueError(f"robot must be a jaxclutter Robot or None, got {type(robot).__name__}")
    name = "planar3" if robot is None else robot.name
    q0, goal = check_pairs(q0, goal, 3 if robot is None else robot.n, 2 if robot is None else goal_width(robot), name)
    dtype = np.dtype(jnp.asarray(q0[:1].astype(float) if not np.issubdtype(q0.dtype, np.floating) else q0[:1]).dtype)
    robot = robots.planar3(dtype) if robot is None else robot.astype(dtype)
    fn = _margins_fn(config, dtype, robot.cache_key())
    return map_batched(fn, q0.astype(dtype), goal.astype(dtype), chunk=chunk, progress=progress or silent,
                       stage="margins")


def classes_from_margins(margins: Array) -> np.ndarray:
    """Table 5.1 classes (...,) from margins (..., 3): ``zeta_k = margin_k >= 0``."""
    m = np.asarray(margins)
    if m.shape[-1:] != (3,):
        raise ValueError(f"margins must have shape (..., 3), got {m.shape}")
    return np.asarray(classes_from_zeta(m >= 0))


def margin_loss(outputs: jax.Array, margins: jax.Array) -> jax.Array:
    """Per-sample squared error (B,) between predicted (B, 3) and true (B, 3) margins, summed over F1..F3."""
    return jnp.sum((outputs - margins) ** 2, axis=-1)


def calibration(pred: np.ndarray, true: np.ndarray, bins: int = 10) -> dict[str, Any]:
    """How well predicted margins track the true ones, per algorithm.

    Args:
      pred, true: (N, 3) predicted and true margins.
      bins: equal-width bins of the predicted margin over [-1, 1].

    Returns:
      dict: per algorithm ("F1", "F2", "F3") ``sign_accuracy`` (sign of pred = sign of true), ``mae``,
      ``r2``, and ``reliability``: per bin the bin centre, count and the fraction with true margin >= 0
      (a calibrated margin has that fraction rising from 0 to 1 through the bin at 0).
    """
    pred, true = np.asarray(pred, np.float64), np.asarray(true, np.float64)
    if pred.shape != true.shape or pred.ndim != 2 or pred.shape[1] != 3:
        raise ValueError(f"pred and true must both be (N, 3), got {pred.shape} and {true.shape}")
    edges = np.linspace(-1, 1, bins + 1)
    out = {}
    for k, name in enumerate(("F1", "F2", "F3")):
        p, t = pred[:, k], true[:, k]
        idx = np.clip(np.digitize(p, edges) - 1, 0, bins - 1)
        rel = []
        for b in range(bins):
            sel = idx == b
            rel.append({"centre": float(0.5 * (edges[b] + edges[b + 1])), "count": int(sel.sum()),
                        "fraction_success": float(np.mean(t[sel] >= 0)) if sel.any() else None})
        var = np.var(t)
        out[name] = {"sign_accuracy": float(np.mean((p >= 0) == (t >= 0))), "mae": float(np.mean(np.abs(p - t))),
                     "r2": float(1 - np.mean((p - t) ** 2) / var) if var > 0 else None, "reliability": rel}
    return out


def plot_calibration(cal: dict, path: str | Path) -> Path:
    """Reliability curves (fraction of true successes per predicted-margin bin) of F1..F3 as a PNG."""
    fig, ax = figure(figsize=(5.2, 4))
    for name, c in cal.items():
        pts = [(r["centre"], r["fraction_success"]) for r in c["reliability"] if r["fraction_success"] is not None]
        ax.plot(*zip(*pts), marker="o", label=f"{name} (sign acc {c['sign_accuracy']:.3f})")
    ax.axvline(0, color="grey", lw=0.8)
    ax.set_xlabel("predicted margin (bin centre)")
    ax.set_ylabel("fraction with true margin >= 0")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return save_figure(fig, path)
