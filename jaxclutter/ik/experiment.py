"""Kinematics chapter: batched CLIK with and without null-space objectives.

Thesis ch. 2.1.1 / Eq. (2.26)-(2.27) on the 3-link planar arm (position task) and the Jaco2
(pose task), vmapped over random start/goal pairs. Goals are FK images of random joint vectors within
the limits (so they are reachable), plus a set of unreachable planar goals (|goal| > 3 m) that must
be reported as failures.

:class:`KinematicsConfig` holds the sizes (``KinematicsConfig.quick()`` for ``--quick``);
:func:`run` runs the chapter into a folder (``jaxclutter kinematics run``) and :func:`reproduce` is
its entry in ``jaxclutter reproduce``.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from jaxclutter import robots
from jaxclutter.ik.clik import SECONDARY, CLIKConfig, clik_rollout
from jaxclutter.kinematics.forward import fk, link_poses
from jaxclutter.kinematics.orientation import rotation_to_quat
from jaxclutter.kinematics.redundancy import joint_limit_distance
from jaxclutter.robot import Robot
from jaxclutter.utils.bench import compile_time, median_time
from jaxclutter.utils.report import Progress, figure, markdown_table, save_figure, silent, write_metrics, write_report

TITLE = "Kinematics and CLIK (thesis ch. 2.1.1, Eq. 2.26-2.27)"


@dataclasses.dataclass(frozen=True)
class KinematicsConfig:
    """Sizes of the kinematics chapter.

    Attributes:
      n_planar: planar start/goal pairs. n_jaco: Jaco2 start/goal pairs.
      n_unreachable: planar goals placed beyond reach (3.2-4 m from the base).
      horizon: CLIK steps. seed: PRNG seed.
    """

    n_planar: int = 100_000
    n_jaco: int = 20_000
    n_unreachable: int = 10_000
    horizon: int = 300
    seed: int = 0

    @classmethod
    def quick(cls) -> "KinematicsConfig":
        """The small sizes of ``--quick`` and ``reproduce --quick``."""
        return cls(n_planar=2_000, n_jaco=1_000, n_unreachable=500, horizon=300)


def sample_within_limits(key: jax.Array, robot: Robot, batch: int) -> jax.Array:
    """Uniform joint vectors inside the limits ([-pi, pi] for unlimited joints), (batch, n)."""
    lo = jnp.where(jnp.isfinite(robot.lower), robot.lower, -jnp.pi)
    hi = jnp.where(jnp.isfinite(robot.upper), robot.upper, jnp.pi)
    return jax.random.uniform(key, (batch, robot.n), robot.a.dtype, lo, hi)


def pose_goal(robot: Robot, q: jax.Array) -> jax.Array:
    """(7,) [position; quaternion] of the end effector at q."""
    T = fk(robot, q)
    return jnp.concatenate([T[:3, 3], rotation_to_quat(T[:3, :3])])


def _batched_rollout(robot: Robot, cfg: CLIKConfig):
    def one(q0, goal):
        r = clik_rollout(robot, q0, goal, cfg)
        hit = r.pos_err <= cfg.tol_pos
        if cfg.task == "pose":
            hit = hit & (r.ori_err <= cfg.tol_ori)
        steps = jnp.where(jnp.any(hit), jnp.argmax(hit), cfg.horizon + 1)
        return {
            "reached": r.reached,
            "steps": steps,
            "pos_err": r.pos_err,
            "ori_err": r.ori_err,
            "w_m_final": r.w_m[-1],
            "w_jl_final": joint_limit_distance(robot, r.q[-1]),
            "within_limits": jnp.all((r.q >= robot.lower) & (r.q <= robot.upper)),
        }

    return jax.vmap(one)


def _summarise(res: dict, horizon: int) -> dict:
    reached = np.asarray(res["reached"])
    steps = np.asarray(res["steps"])
    return {
        "success_rate": float(reached.mean()),
        "median_steps_to_tolerance": float(np.median(steps[reached])) if reached.any() else None,
        "final_pos_err_median_m": float(np.median(np.asarray(res["pos_err"])[:, -1])),
        "final_ori_err_median_rad": float(np.median(np.asarray(res["ori_err"])[:, -1])),
        "w_m_final_mean": float(np.mean(res["w_m_final"])),
        "w_jl_final_mean": float(np.mean(res["w_jl_final"])),
        "trajectory_within_limits_rate": float(np.mean(res["within_limits"])),
    }


def _timed(f, *args, repeats: int = 3):
    """(outputs, median steady-state seconds of one call) of jitted ``f`` on ``args`` (compile apart)."""
    compiled, _ = compile_time(f, *args)
    out = jax.block_until_ready(compiled(*args))  # also the warm-up call
    return out, median_time(lambda: compiled(*args), repeats, 0.0, jax.block_until_ready, warmup=0)


def _run_secondaries(robot: Robot, task: str, q0, goal, horizon: int, metrics: dict, curves: dict,
                     progress: Progress) -> None:
    """Times and summarises the batched rollout for each secondary objective into ``metrics[robot.name]``."""
    stage = f"{robot.name} CLIK"
    for k, sec in enumerate(SECONDARY):
        progress(stage, k, len(SECONDARY))
        ccfg = CLIKConfig(task=task, secondary=sec, horizon=horizon)
        res, dt = _timed(_batched_rollout(robot, ccfg), q0, goal)
        s = _summarise(res, horizon)
        s["iterations_per_s"] = q0.shape[0] * horizon / dt
        metrics[robot.name][sec] = s
        curves[(robot.name, sec)] = np.median(np.asarray(res["pos_err"]), axis=0)
        progress(f"{robot.name} CLIK secondary={sec}: success {s['success_rate']:.3f}, "
                 f"{s['iterations_per_s']:.3g} it/s")
    progress(stage, len(SECONDARY), len(SECONDARY))


def run(cfg: KinematicsConfig, outdir: Path, progress: Progress = silent) -> dict:
    """Runs the chapter into ``outdir``: metrics.json (``write_metrics``), the figures and the chapter's
    report.md / report.html (``write_report``).

    Args:
      cfg: the sizes. outdir: the run folder (created). progress: one counted stage per robot, status lines.

    Returns:
      the metrics: {"planar3": {secondary: summary, "unreachable_reported_failed_rate": ...}, "jaco2": {...}}.
    """
    progress = silent if progress is None else progress
    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    k_pq, k_pg, k_jq, k_jg, k_ur, k_ua = jax.random.split(jax.random.PRNGKey(cfg.seed), 6)
    metrics: dict = {"planar3": {}, "jaco2": {}}
    curves = {}

    planar = robots.planar3()
    q0 = sample_within_limits(k_pq, planar, cfg.n_planar)
    goal = jax.vmap(lambda q: fk(planar, q)[:2, 3])(sample_within_limits(k_pg, planar, cfg.n_planar))
    _run_secondaries(planar, "position2d", q0, goal, cfg.horizon, metrics, curves, progress)

    # Unreachable goals: 3.2-4 m from the base (the arm reaches 3 m).
    radius = jax.random.uniform(k_ur, (cfg.n_unreachable,), minval=3.2, maxval=4.0)
    ang = jax.random.uniform(k_ua, (cfg.n_unreachable,), minval=-jnp.pi, maxval=jnp.pi)
    far = jnp.stack([radius * jnp.cos(ang), radius * jnp.sin(ang)], axis=1)
    ccfg = CLIKConfig(task="position2d", secondary="none", horizon=cfg.horizon)
    res = jax.jit(_batched_rollout(planar, ccfg))(q0[: cfg.n_unreachable], far)
    metrics["planar3"]["unreachable_reported_failed_rate"] = float(1 - np.mean(res["reached"]))

    jaco = robots.jaco2()
    q0 = sample_within_limits(k_jq, jaco, cfg.n_jaco)
    # Goals near the start (within 0.6 rad per joint) as a typical pick-and-place motion.
    q_goal = jnp.clip(q0 + jax.random.uniform(k_jg, q0.shape, minval=-0.6, maxval=0.6),
                      jnp.where(jnp.isfinite(jaco.lower), jaco.lower, -10.0),
                      jnp.where(jnp.isfinite(jaco.upper), jaco.upper, 10.0))
    goal = jax.vmap(lambda q: pose_goal(jaco, q))(q_goal)
    _run_secondaries(jaco, "pose", q0, goal, cfg.horizon, metrics, curves, progress)

    _plot_curves(curves, outdir / "clik_convergence.png")
    _plot_planar_example(planar, outdir / "planar3_example.png")
    write_metrics(outdir / "metrics.json", metrics, config=cfg)
    write_report(outdir, TITLE, _markdown(cfg, metrics))
    return metrics


def _plot_curves(curves: dict, path: Path) -> None:
    fig, axes = figure(1, 2, figsize=(10, 3.6))
    for ax, name in zip(axes, ("planar3", "jaco2")):
        for sec in SECONDARY:
            ax.semilogy(np.maximum(curves[(name, sec)], 1e-12), label=sec)
        ax.set_title(f"{name}: median position error")
        ax.set_xlabel("CLIK step")
        ax.set_ylabel("|e_p| [m]")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend()
    fig.tight_layout()
    save_figure(fig, path, dpi=120)


def _plot_planar_example(robot: Robot, path: Path) -> None:
    import matplotlib

    q0 = jnp.array([jnp.pi / 4, jnp.pi / 3, jnp.pi / 3], robot.a.dtype)
    goal = jnp.array([1.5, 1.5], robot.a.dtype)
    fig, axes = figure(1, 3, figsize=(12, 4), sharey=True)
    for ax, sec in zip(axes, SECONDARY):
        r = clik_rollout(robot, q0, goal, CLIKConfig(task="position2d", secondary=sec, horizon=300))
        for k in list(range(0, 300, 30)) + [300]:
            P = np.asarray(link_poses(robot, r.q[k]))[:, :2, 3]
            ax.plot(P[:, 0], P[:, 1], "-o", color=matplotlib.colormaps["viridis"](k / 300), ms=3, lw=1.5)
        ax.plot(*np.asarray(goal), "r*", ms=12)
        ax.set_title(f"{sec}: w_m final {float(r.w_m[-1]):.2f}")
        ax.set_aspect("equal")
        ax.set_xlim(-1, 3.2)
        ax.grid(alpha=0.3)
    fig.tight_layout()
    save_figure(fig, path, dpi=120)


def _markdown(cfg: KinematicsConfig, m: dict) -> str:
    """The chapter's section: the table of success rates and the figures (links relative to the run folder)."""
    header = ["robot", "task", "secondary", "success", "median steps", "final w_m", "final w_jl", "it/s"]
    rows = [[name, task, sec, m[name][sec]["success_rate"], m[name][sec]["median_steps_to_tolerance"],
             m[name][sec]["w_m_final_mean"], m[name][sec]["w_jl_final_mean"], m[name][sec]["iterations_per_s"]]
            for name, task in (("planar3", "position (x, y)"), ("jaco2", "pose")) for sec in SECONDARY]
    table = markdown_table(header, rows, fmt=[None, None, None, ".3f", None, ".3f", ".4f", ".3g"])
    return (
        f"{cfg.n_planar} planar and {cfg.n_jaco} Jaco2 start/goal pairs, horizon {cfg.horizon}, "
        "dt 0.01 s, K = 10/s, damping 0.01. Success = final position error <= 1 mm (and orientation "
        "<= 1 mrad for the pose task).\n\n" + table + "\n\n"
        f"Unreachable planar goals (3.2-4 m) reported as failures: "
        f"{m['planar3']['unreachable_reported_failed_rate']:.3f}.\n\n"
        "![convergence](clik_convergence.png)\n\n![planar](planar3_example.png)\n"
    )


def reproduce(outdir: Path, quick: bool = True, progress: Progress = silent):
    """Chapter entry of ``jaxclutter reproduce``: :func:`run` with ``KinematicsConfig.quick()`` or the defaults."""
    from jaxclutter.reproduce import ChapterResult

    outdir = Path(outdir)
    cfg = KinematicsConfig.quick() if quick else KinematicsConfig()
    m = run(cfg, outdir, progress)
    summary = [
        f"planar3 CLIK success {m['planar3']['none']['success_rate']:.3f} (none), "
        f"{m['planar3']['manipulability']['success_rate']:.3f} (manip), "
        f"{m['planar3']['joint_limits']['success_rate']:.3f} (joint limits)",
        f"jaco2 pose CLIK success {m['jaco2']['none']['success_rate']:.3f}; "
        f"{m['jaco2']['none']['iterations_per_s']:.3g} it/s",
    ]
    return ChapterResult(TITLE, _markdown(cfg, m), summary, m)
