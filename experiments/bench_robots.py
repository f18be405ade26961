"""Benchmark of the general robot model: today's DH kernel as the fixed baseline, frax as the peer.

Usage::

    python experiments/bench_robots.py --out results/kinematics/bench_robots.json
    python experiments/bench_robots.py --quick --out runs/bench/bench_robots.json   # smoke run

What is timed, in one process on the same inputs (every row a ratio of two implementations timed in
turn, ``jaxclutter.utils.bench``: compile apart, warm-up, median of samples, ``block_until_ready``):

* ``dh_baseline``: FK + Jacobian of the Jaco2 (p, R, J of a batch of configurations) through the
  general model (``jax.jit(jax.vmap(position_and_jacobian))``) against the frozen copy of the DH code
  the library ran before (``jaxclutter.testing.dh_reference``), float32 and float64, with the robot
  closed over (its constants known at trace time: the concrete form of ``jaxclutter.core.chain``)
  and as a ``jit`` argument (traced: the general form);
* ``clik``: CLIK rollouts of the Jaco2 (pose task, no secondary objective and the manipulability
  one, float32), ``clik_rollout_batch`` on the CPU (the lane-wise scan) and ``vmap(clik_rollout)``,
  against the same rollouts on the frozen DH chain, at each batch of ``clik_batches``;
  iterations/s = batch * horizon / time;
* ``frax``: frax 0.1.0 (PyPI, MIT) and jaxclutter on the same file, frax's own Panda URDF, float64:
  FK + J (frax: ``joint_to_world_transforms`` then ``_ee_transform`` and ``_ee_jacobian``, as its own
  example does; ours: ``fk_and_jacobian`` with the same end-effector offset), M(q) (frax
  ``mass_matrix``; ours ``mass_matrix``) and RNEA (frax ``rnea`` with its gravity; ours ``rnea``), at
  batch 1 (one jitted call, time per call) and under ``vmap`` at a large batch (configurations/s).
  Before any timing both are run on the same random states and must agree (``CHECK_TOL``; the
  largest difference is recorded); the whole section runs ``frax_passes`` times (at the start and
  again at the end of the run), so a change of machine load shows as a change between passes;
* ``arms``: FK + J, M(q) and RNEA rates of every public arm of ``tests/fixtures`` (float64).

The JSON (``utils.report.write_metrics``, the 1/5/15-minute load average before and after every
section) goes to ``--out`` with a Markdown table beside it (same name, ``.md``).
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
from pathlib import Path
from typing import Any, Callable

ROOT = Path(__file__).resolve().parents[1]


@dataclasses.dataclass
class BenchConfig:
    """Sizes and repeats (defaults: the full CPU run; ``quick()``: a smoke run)."""

    fkj_batches: tuple[int, ...] = (1, 10_000)
    frax_batch: int = 10_000
    arm_batch: int = 10_000
    clik_batches: tuple[int, ...] = (1, 10_000)
    clik_horizon: int = 20
    repeats: int = 7
    rounds: int = 3
    min_sample_s: float = 0.05
    frax: bool = True
    frax_passes: int = 2
    seed: int = 0

    @staticmethod
    def quick() -> "BenchConfig":
        return BenchConfig(fkj_batches=(1, 1_000), frax_batch=1_000, arm_batch=1_000, clik_batches=(1, 64),
                           clik_horizon=10, repeats=3, rounds=1, min_sample_s=0.005, frax_passes=1)


CHECK_TOL = 1e-9
"""Largest difference allowed between frax and jaxclutter (FK, J, M, RNEA; float64) before timing."""


def _timer(fn: Callable[[], Any], cfg: BenchConfig, clock=None) -> Callable[[], float]:
    """Median time of ``fn`` (wall time, or ``clock``, e.g. ``time.process_time`` for CPU time)."""
    import time

    import jax

    from jaxclutter.utils.bench import median_time

    clock = time.perf_counter if clock is None else clock
    return lambda: median_time(fn, cfg.repeats, cfg.min_sample_s, jax.block_until_ready, clock=clock)


def _maxdiff(a, b) -> float:
    import numpy as np

    return max(float(np.max(np.abs(np.asarray(x, np.float64) - np.asarray(y, np.float64)))) for x, y in zip(a, b))


def bench_dh_baseline(cfg: BenchConfig, log) -> list[dict]:
    import jax
    import jax.numpy as jnp
    import numpy as np

    from jaxclutter import robots
    from jaxclutter.kinematics import position_and_jacobian
    from jaxclutter.testing import dh_reference as D
    from jaxclutter.utils.bench import compile_time, interleaved, throughput

    rows = []
    rng = np.random.default_rng(cfg.seed)
    for dt in (jnp.float32, jnp.float64):
        robot = robots.jaco2(dt)
        arm = D.dh_arm(robot)
        for B in cfg.fkj_batches:
            q = jnp.asarray(rng.uniform(-np.pi, np.pi, (B, 7)), dt)
            impls = {
                "dh": (lambda x: D.position_and_jacobian(arm, x), (q,)),
                "general": (lambda x: position_and_jacobian(robot, x), (q,)),
                "dh_traced": (lambda a, x: D.position_and_jacobian(a, x), (arm, q)),
                "general_traced": (lambda r, x: position_and_jacobian(r, x), (robot, q)),
            }
            row: dict[str, Any] = dict(robot="jaco2", dtype=jnp.dtype(dt).name, batch=B)
            timers, outs = {}, {}
            for name, (f, args) in impls.items():
                ax = (None,) * (len(args) - 1) + (0,)
                c, row[f"{name}_compile_s"] = compile_time(jax.vmap(f, in_axes=ax), *args)
                outs[name] = c(*args)
                timers[name] = _timer((lambda c, args: lambda: c(*args))(c, args), cfg)
            row["maxdiff"] = max(_maxdiff(outs["dh"], outs[k]) for k in outs)
            for name, secs in interleaved(timers, cfg.rounds).items():
                row[name] = throughput(B, secs)
            row["general_over_dh"] = row["general"] / row["dh"]
            row["general_traced_over_dh_traced"] = row["general_traced"] / row["dh_traced"]
            rows.append(row)
            log(f"  FK+J {row['dtype']} B={B}: dh {row['dh']:.3g}/s general {row['general']:.3g}/s "
                f"(x{row['general_over_dh']:.2f}); traced {row['general_traced_over_dh_traced']:.2f}")
    return rows


def bench_clik(cfg: BenchConfig, log) -> list[dict]:
    import jax
    import jax.numpy as jnp
    import numpy as np

    from jaxclutter import robots
    from jaxclutter.ik import CLIKConfig, clik_rollout, clik_rollout_batch
    from jaxclutter.kinematics import fk, rotation_to_quat
    from jaxclutter.testing import dh_reference as D
    from jaxclutter.utils.bench import compile_time, interleaved, throughput

    rows = []
    robot = robots.jaco2(jnp.float32)
    arm = D.dh_arm(robot)
    dhc = D.dh_constants(arm)
    rng = np.random.default_rng(cfg.seed)
    T = cfg.clik_horizon
    goal_of = jax.jit(jax.vmap(lambda x: jnp.concatenate([fk(robot, x)[:3, 3], rotation_to_quat(fk(robot, x)[:3, :3])])))
    for B in cfg.clik_batches:
        q_goal = rng.uniform(-1.0, 1.0, (B, 7)).astype(np.float32)
        q0 = jnp.asarray(q_goal + rng.normal(0.0, 0.3, (B, 7)).astype(np.float32))
        goal = goal_of(jnp.asarray(q_goal))
        for secondary in ("none", "manipulability"):
            ccfg = CLIKConfig(horizon=T, task="pose", secondary=secondary)
            impls = {
                "dh_lanes": lambda a, b: D.clik_rollout_lanes(dhc, a, b, ccfg),
                "general_lanes": lambda a, b: clik_rollout_batch(robot, a, b, ccfg, backend="lanes"),
                "dh_vmap": jax.vmap(lambda a, b: D.clik_rollout(arm, a, b, ccfg)),
                "general_vmap": jax.vmap(lambda a, b: clik_rollout(robot, a, b, ccfg)),
            }
            row: dict[str, Any] = dict(robot="jaco2", dtype="float32", task="pose", secondary=secondary, batch=B,
                                       horizon=T)
            timers, outs = {}, {}
            for name, f in impls.items():
                c, row[f"{name}_compile_s"] = compile_time(f, q0, goal)
                outs[name] = np.asarray(c(q0, goal).q)
                timers[name] = _timer((lambda c, q0, goal: lambda: c(q0, goal))(c, q0, goal), cfg)
            ok = np.all(np.isfinite(outs["dh_vmap"]), axis=(1, 2))
            row["maxdiff_q"] = max(float(np.max(np.abs(outs[k][ok] - outs["dh_vmap"][ok]), initial=0.0)) for k in outs)
            for name, secs in interleaved(timers, cfg.rounds).items():
                row[f"{name}_it_s"] = throughput(B * T, secs)
            row["lanes_general_over_dh"] = row["general_lanes_it_s"] / row["dh_lanes_it_s"]
            row["vmap_general_over_dh"] = row["general_vmap_it_s"] / row["dh_vmap_it_s"]
            rows.append(row)
            log(f"  CLIK B={B} {secondary}: lanes x{row['lanes_general_over_dh']:.2f}, "
                f"vmap x{row['vmap_general_over_dh']:.2f}")
    return rows


def _frax_panda():
    """frax's Panda, its URDF path and end-effector offset."""
    import frax
    from frax.robots.franka_panda import load_panda

    fr = load_panda()
    path = Path(frax.__file__).parent / "assets" / "franka_panda" / "panda.urdf"
    return fr, path, fr.ee_offset


def bench_frax(cfg: BenchConfig, log) -> list[dict]:
    import dataclasses as dc
    import time

    import jax
    import jax.numpy as jnp
    import numpy as np

    from jaxclutter import dynamics as dyn
    from jaxclutter import robots
    from jaxclutter.kinematics import fk_and_jacobian
    from jaxclutter.utils.bench import compile_time, interleaved, throughput

    fr, path, ee = _frax_panda()
    ours = robots.from_urdf(path, tip_link="panda_link7", dtype=jnp.float64)
    ours = dc.replace(ours, T_tool=jnp.asarray(ee, jnp.float64))
    pi = jnp.asarray(ours.inertial).reshape(-1)
    g_accel = jnp.array([0.0, 0.0, 9.81, 0.0, 0.0, 0.0])

    def frax_fkj(q):
        tf = fr.joint_to_world_transforms(q)
        return fr._ee_transform(tf), fr._ee_jacobian(tf)

    ops = {
        "fk_jacobian": (frax_fkj, lambda q: fk_and_jacobian(ours, q), 1),
        "mass_matrix": (lambda q: fr.mass_matrix(q), lambda q: dyn.mass_matrix(ours, pi, q), 1),
        "rnea": (lambda q, v, a: fr.rnea(q, v, a, g_accel, None), lambda q, v, a: dyn.rnea(ours, pi, q, v, a), 3),
    }
    rng = np.random.default_rng(cfg.seed)
    check = {}
    for op, (f_frax, f_ours, nargs) in ops.items():  # the same numbers first, on 64 random states
        X = [jnp.asarray(rng.uniform(-2.0, 2.0, (64, 7))) for _ in range(nargs)]
        a, b = jax.jit(jax.vmap(f_frax))(*X), jax.jit(jax.vmap(f_ours))(*X)
        check[op] = _maxdiff(a if isinstance(a, tuple) else (a,), b if isinstance(b, tuple) else (b,))
        if not check[op] <= CHECK_TOL:
            raise RuntimeError(f"frax and jaxclutter disagree on {op}: max difference {check[op]:.3g} > {CHECK_TOL}")
    log(f"  frax vs jaxclutter on 64 random states: " + ", ".join(f"{k} {v:.1e}" for k, v in check.items()))
    rows = []
    for op, (f_frax, f_ours, nargs) in ops.items():
        for B in (1, cfg.frax_batch):
            X = [jnp.asarray(rng.uniform(-1.5, 1.5, (B, 7))) for _ in range(nargs)]
            args = [x[0] for x in X] if B == 1 else X
            row: dict[str, Any] = dict(robot="panda (frax's URDF)", op=op, batch=B, dtype="float64",
                                       check_maxdiff=check[op])
            timers, outs, calls = {}, {}, {}
            for name, f in (("frax", f_frax), ("jaxclutter", f_ours)):
                g = f if B == 1 else jax.vmap(f)
                c, row[f"{name}_compile_s"] = compile_time(g, *args)
                out = c(*args)
                outs[name] = out if isinstance(out, tuple) else (out,)
                calls[name] = (lambda c: lambda: c(*args))(c)
                timers[name] = _timer(calls[name], cfg)
            row["maxdiff"] = _maxdiff(outs["frax"], outs["jaxclutter"])
            for name, secs in interleaved(timers, cfg.rounds).items():
                row[f"{name}_s"] = secs
                row[f"{name}_per_s"] = throughput(B, secs)
            row["jaxclutter_over_frax"] = row["jaxclutter_per_s"] / row["frax_per_s"]
            if B == 1:  # CPU time too: a microsecond call's wall time on a loaded machine is mostly waiting
                cpu = interleaved({k: _timer(t, cfg, time.process_time) for k, t in calls.items()}, cfg.rounds)
                row["jaxclutter_cpu_s"], row["frax_cpu_s"] = cpu["jaxclutter"], cpu["frax"]
                row["cpu_jaxclutter_over_frax"] = cpu["frax"] / cpu["jaxclutter"]
            rows.append(row)
            unit = (f"{row['jaxclutter_s'] * 1e6:.1f} us vs {row['frax_s'] * 1e6:.1f} us" if B == 1 else
                    f"{row['jaxclutter_per_s']:.3g}/s vs {row['frax_per_s']:.3g}/s")
            log(f"  {op} B={B}: ours {unit} (x{row['jaxclutter_over_frax']:.2f}), maxdiff {row['maxdiff']:.1e}")
    return rows


def bench_arms(cfg: BenchConfig, log) -> list[dict]:
    import jax
    import jax.numpy as jnp
    import numpy as np

    from jaxclutter import dynamics as dyn
    from jaxclutter import robots
    from jaxclutter.kinematics import fk_and_jacobian
    from jaxclutter.utils.bench import compile_time, interleaved, throughput

    fx = ROOT / "tests" / "fixtures"
    tiago = fx / "tiago_dual" / "tiago_dual.urdf"
    arms = {"jaco2 (DH)": robots.jaco2(jnp.float64),
            "panda": robots.from_urdf(fx / "panda" / "panda.urdf", dtype=jnp.float64),
            "ur5": robots.from_urdf(fx / "ur5" / "ur5.urdf", dtype=jnp.float64),
            "iiwa14": robots.from_urdf(fx / "iiwa14" / "iiwa14.urdf", dtype=jnp.float64),
            "j2s7s300": robots.from_urdf(fx / "j2s7s300.urdf", dtype=jnp.float64),
            "tiago torso+left arm": robots.from_urdf(tiago, tip_link="arm_left_tool_link", dtype=jnp.float64)}
    rng = np.random.default_rng(cfg.seed)
    B = cfg.arm_batch
    rows = []
    for name, r in arms.items():
        pi = jnp.asarray(r.inertial).reshape(-1)
        q, v, a = (jnp.asarray(rng.uniform(-1.0, 1.0, (B, r.n))) for _ in range(3))
        row: dict[str, Any] = dict(robot=name, n=r.n, joints="".join("R" if t == "revolute" else "P" for t in r.joint_types),
                                   batch=B, dtype="float64")
        timers = {}
        for op, f, args in (("fk_jacobian", lambda x: fk_and_jacobian(r, x), (q,)),
                            ("mass_matrix", lambda x: dyn.mass_matrix(r, pi, x), (q,)),
                            ("rnea", lambda x, y, z: dyn.rnea(r, pi, x, y, z), (q, v, a))):
            c, row[f"{op}_compile_s"] = compile_time(jax.vmap(f), *args)
            timers[op] = _timer((lambda c, args: lambda: c(*args))(c, args), cfg)
        for op, secs in interleaved(timers, cfg.rounds).items():
            row[op] = throughput(B, secs)
        rows.append(row)
        log(f"  {name}: FK+J {row['fk_jacobian']:.3g}/s, M {row['mass_matrix']:.3g}/s, RNEA {row['rnea']:.3g}/s")
    return rows


def _loadavg() -> list[float]:
    """The 1/5/15-minute load average (what ``uptime`` prints)."""
    return [round(x, 2) for x in os.getloadavg()]


def _table(rows: list[dict], cols: list[str]) -> str:
    from jaxclutter.utils.report import markdown_table

    return markdown_table(cols, [[r.get(c) for c in cols] for r in rows], fmt=lambda v: (
        "-" if v is None else f"{v:.3g}" if isinstance(v, float) else str(v)))


def render_markdown(result: dict) -> str:
    load = "; ".join(f"{k}: {v['before']} -> {v['after']}" for k, v in result.get("loadavg", {}).items())
    parts = [f"# Robot-model benchmark\n\nCommand: `{result['command']}`. Load average (1/5/15 min) per "
             f"section: {load}."]
    parts.append("## FK + J of the Jaco2: general model vs the frozen DH code (configs/s)\n\n" + _table(
        result.get("dh_baseline", []), ["dtype", "batch", "dh", "general", "general_over_dh", "dh_traced",
                                        "general_traced", "general_traced_over_dh_traced", "maxdiff"]))
    parts.append("## CLIK of the Jaco2, float32 (iterations/s)\n\n" + _table(
        result.get("clik", []), ["batch", "horizon", "secondary", "dh_lanes_it_s", "general_lanes_it_s",
                                 "lanes_general_over_dh", "dh_vmap_it_s", "general_vmap_it_s", "vmap_general_over_dh",
                                 "maxdiff_q"]))
    for k in sorted(x for x in result if x.startswith("frax")):
        parts.append(f"## jaxclutter vs frax 0.1.0 on frax's Panda URDF, float64 ({k.replace('_', ' ')})\n\n"
                     "Batch 1: one jitted call [s] (wall time; `*_cpu_s`: CPU time of the process); otherwise "
                     "vmap [configs/s]. `jaxclutter_over_frax` > 1: ours faster.\n\n" + _table(
                         result[k], ["op", "batch", "jaxclutter_s", "frax_s", "jaxclutter_per_s", "frax_per_s",
                                     "jaxclutter_over_frax", "jaxclutter_cpu_s", "frax_cpu_s",
                                     "cpu_jaxclutter_over_frax", "check_maxdiff"]))
    parts.append("## Public arms, float64 (configs/s, vmap)\n\n" + _table(
        result.get("arms", []), ["robot", "n", "joints", "batch", "fk_jacobian", "mass_matrix", "rnea"]))
    return "\n\n".join(parts) + "\n"


def run(cfg: BenchConfig, out: str | os.PathLike, log=print) -> dict:
    import jax

    jax.config.update("jax_enable_x64", True)
    from jaxclutter.utils.bench import machine, result_path
    from jaxclutter.utils.io import atomic_write_text
    from jaxclutter.utils.report import write_metrics

    path = result_path(out, "bench_robots")
    info = machine()
    log(f"device: {info['device_kind']} ({info['backend']}), jax {info['versions']['jax']}, load {_loadavg()}")
    result: dict[str, Any] = dict(command=" ".join(sys.argv), loadavg={})

    def save():
        write_metrics(path, result, config=cfg)
        atomic_write_text(path.with_suffix(".md"), render_markdown(result))

    sections = [("dh_baseline", bench_dh_baseline)]
    if cfg.frax:
        sections.append(("frax_pass1", bench_frax))
    sections += [("arms", bench_arms), ("clik", bench_clik)]  # CLIK (the slowest to compile) last but one
    if cfg.frax:
        sections += [(f"frax_pass{k + 1}", bench_frax) for k in range(1, cfg.frax_passes)]
    for key, fn in sections:
        log(f"{key}:")
        before = _loadavg()
        result[key] = fn(cfg, log)
        result["loadavg"][key] = dict(before=before, after=_loadavg())
        save()
    result["path"] = str(path)
    return result


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--out", default="runs/bench/bench_robots.json", help="results JSON (or a folder)")
    p.add_argument("--quick", action="store_true", help="small sizes (smoke run)")
    p.add_argument("--skip-frax", action="store_true", help="no frax rows (frax not installed)")
    args = p.parse_args(argv)
    cfg = BenchConfig.quick() if args.quick else BenchConfig()
    if args.skip_frax:
        cfg = dataclasses.replace(cfg, frax=False)
    result = run(cfg, args.out, log=lambda s: print(s, flush=True))
    print(Path(result["path"]).with_suffix(".md").read_text())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
