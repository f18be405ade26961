"""Reproduction chapter ``planning``: the shelf scenarios, pictures like Fig. 3.5 / 3.16, a planned
relocation and the feasibility oracle's statistics (thesis ch. 3.1, Fig. 3.2)."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from jaxclutter.planning.geometry import capsule_segments, dh_frames, jaco2_capsules
from jaxclutter.planning.oracle import feasibility_oracle
from jaxclutter.planning.scene import Scene, load_scenario, object_name
from jaxclutter.utils.io import atomic_write_json

SCENARIOS = ("thesis_5", "thesis_10", "thesis_15")


def draw_scene(scene: Scene, path: Path, plan=None, robot=None, title: str = "") -> None:
    """Top view and view from the robot; target red, obstacles shaded by weight; optional plan."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Circle, Rectangle

    s = scene.shelf
    xy = scene.world_xy()
    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(11, 4.6))
    cmap = plt.get_cmap("Greys")
    ax.add_patch(Rectangle((-0.5 * s.width, s.front_y), s.width, s.depth, fill=False, lw=2, ec="saddlebrown"))
    for i, (x, y) in enumerate(xy):
        tgt = i == scene.n_obstacles
        fc = "tab:red" if tgt else cmap(0.25 + 0.7 * scene.weights[i])
        ax.add_patch(Circle((x, y), scene.radius, fc=fc, ec="k", lw=0.8))
        ax.text(x, y, object_name(scene, i), ha="center", va="center", fontsize=7,
                color="w" if tgt or scene.weights[i] > 0.5 else "k")
        z0 = s.top_z
        ax2.add_patch(Rectangle((x - scene.radius, z0), 2 * scene.radius, s.bottle_height, fc=fc, ec="k",
                                lw=0.6, alpha=0.85, zorder=2 + float(-y)))
    ax2.add_patch(Rectangle((-0.5 * s.width, s.top_z), s.width, s.clearance, fill=False, lw=2, ec="saddlebrown"))
    ax2.add_patch(Rectangle((-0.5 * s.width, s.bottom_z), s.width, s.top_z - s.bottom_z - s.board, fill=False,
                            lw=1, ec="saddlebrown", ls="--"))
    ax2.text(0, s.bottom_z + 0.02, "bottom shelf (relocated objects)", ha="center", fontsize=8)
    if plan is not None and robot is not None:
        ee = plan.ee
        ax.plot(ee[:, 0], ee[:, 1], "-", c="tab:orange", lw=2.5, zorder=10, label=f"EE path to {object_name(scene, plan.obj)}")
        caps = jaco2_capsules()
        for k in (0, len(plan.q) // 2, len(plan.q) - 1):
            a, b = capsule_segments(caps, dh_frames(robot, plan.q[k]))
            for p0, p1 in zip(a, b):
                ax.plot([p0[0], p1[0]], [p0[1], p1[1]], c="tab:blue", alpha=0.3 + 0.7 * k / len(plan.q), lw=3)
                ax2.plot([p0[0], p1[0]], [p0[2], p1[2]], c="tab:blue", alpha=0.3 + 0.7 * k / len(plan.q), lw=3)
        g = scene.world_xy()[plan.obj]
        ax2.annotate("", xy=(g[0], s.bottom_z + 0.1), xytext=(g[0], s.grasp_z),
                     arrowprops=dict(arrowstyle="->", color="tab:green", lw=2))
        ax.legend(loc="lower left", fontsize=8)
    ax.plot(0, 0, "ks")
    ax.set(xlim=(-0.5 * s.width - 0.05, 0.5 * s.width + 0.05), ylim=(-0.05, s.front_y + s.depth + 0.05),
           aspect="equal", xlabel="x [m]", ylabel="y [m] (robot base at the square)", title="top view")
    ax2.set(xlim=(-0.5 * s.width - 0.05, 0.5 * s.width + 0.05), ylim=(s.bottom_z - 0.05, s.top_z + s.clearance + 0.1),
            aspect="equal", xlabel="x [m]", ylabel="z [m]", title="view from the robot")
    fig.suptitle(title or scene.name)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def _greedy(orc, scene: Scene) -> tuple[list[int], list[frozenset]]:
    """Relocates feasible obstacles (lightest first) until the target is feasible: one solution."""
    rel: frozenset = frozenset()
    order = []
    while not orc(rel, scene.n_obstacles):
        free = [o for o in range(scene.n_obstacles) if o not in rel and orc(rel, o)]
        if not free:
            return order, []
        o = min(free, key=lambda i: scene.weights[i])
        order.append(o)
        rel = rel | {o}
    return order, [rel]


def reproduce(outdir: Path, quick: bool = True, progress=None):
    """The planning chapter (quick path about a minute on 2 cores, CPU oracle only)."""
    from jaxclutter.reproduce import ChapterResult

    say = progress or (lambda s: None)
    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    metrics: dict = {"scenarios": {}}
    lines = ["Shelf scenes (thesis Fig. 3.5/3.16 style; target red, obstacles darker = heavier) and the "
             "CPU feasibility oracle of Fig. 3.2 (Cartesian RRT-Connect, STPIK check, MuJoCo collision check).", "",
             "| scenario | obstacles | feasible at start | greedy solution (lightest feasible first) | unique queries | median query [ms] | total [s] |",
             "|---|---|---|---|---|---|---|"]
    robot = None
    for name in SCENARIOS:
        sc = load_scenario(name)
        orc = feasibility_oracle(sc)
        robot = orc.planner.robot
        t0 = time.perf_counter()
        start = [o for o in range(sc.n_objects) if orc(frozenset(), o)]
        order, _ = _greedy(orc, sc)
        dt = time.perf_counter() - t0
        st = orc.stats
        med = 1e3 * float(np.median(st["query_times"]))
        seq = " -> ".join(object_name(sc, o) for o in order) + " -> T"
        metrics["scenarios"][name] = {"n_obstacles": sc.n_obstacles, "feasible_at_start": start,
                                      "greedy_order": order, "unique_queries": st["unique_queries"],
                                      "raw_queries": st["raw_queries"], "median_query_ms": med, "time_s": dt}
        lines.append(f"| {name} | {sc.n_obstacles} | {', '.join(object_name(sc, o) for o in start)} | {seq} | "
                     f"{st['unique_queries']} | {med:.1f} | {dt:.1f} |")
        first = next((orc.plan(frozenset(), o) for o in start), None)
        draw_scene(sc, outdir / f"{name}.png", plan=first, robot=robot,
                   title=f"{name}: planned reach of {object_name(sc, first.obj)}" if first else name)
        say(f"{name}: {len(start)} feasible at start, greedy {seq}, {st['unique_queries']} queries, {dt:.1f} s")
    lines += ["", *[f"![{n}]({outdir.name}/{n}.png)" for n in SCENARIOS], ""]
    summary = [l for l in lines[4:7]]
    from jaxclutter.planning.benchmark import quick_section

    md, qm = quick_section(outdir, progress=say)
    lines += ["", "### Q-Tree task planner (quick benchmark)", "", md]
    metrics["qtree"] = qm
    atomic_write_json(outdir / "metrics.json", metrics)
    return ChapterResult(title="Clutter planning: shelf scenes, feasibility oracle and Q-Tree (thesis ch. 3)",
                         markdown="\n".join(lines), summary=summary, metrics=metrics)
