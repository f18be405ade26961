"""Pictures of shelf scenes and plans (host-side matplotlib, headless)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from jaxclutter.planning import synthetic
from jaxclutter.planning.geometry import capsule_segments, dh_frames, jaco2_capsules
from jaxclutter.planning.scene import Scene, object_name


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


def _order_panel(ax, xy: np.ndarray, radius: float, n_obstacles: int, sequence, title: str) -> None:
    """Top view of discs (scene x, y [m]) with the relocation order written on the relocated ones."""
    from matplotlib.patches import Circle

    rank = {o: k + 1 for k, o in enumerate(sequence)}
    for i, (x, y) in enumerate(xy):
        tgt = i == n_obstacles
        moved = i in rank
        fc = "tab:red" if tgt else ("tab:orange" if moved else "0.8")
        ax.add_patch(Circle((x, y), radius, fc=fc, ec="k", lw=0.8))
        label = ("T" if tgt else f"O{i + 1}") + (f"\n#{rank[i]}" if moved else "")
        ax.text(x, y, label, ha="center", va="center", fontsize=6)
    pad = 2 * radius
    ax.set(xlim=(xy[:, 0].min() - pad, xy[:, 0].max() + pad), ylim=(xy[:, 1].min() - pad, xy[:, 1].max() + pad),
           aspect="equal", xlabel="x [m]", ylabel="y [m] (depth from the front edge)", title=title)


def draw_training(problem, result, optimum, path: Path, scene: Scene | None = None) -> Path:
    """One Q-Tree training: Qbar_h / Qbar_inf over the episodes (Fig. 3.9) and its relocation order on
    the scene (orange: relocated, #k = k-th move; red: the target).

    Args:
      problem: a ``benchmark.Problem``. result: its ``QTreeResult``. optimum: the exact ``PlanResult``.
      path: the PNG. scene: the shelf scene (None: the synthetic oracle's discs are drawn).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(11, 4.2))
    q = result.qbar
    if q and q[-1] != 0:
        ax.plot(range(1, len(q) + 1), [v / q[-1] for v in q], lw=1)
    ax.set(xlabel="episode h", ylabel="Qbar_h / Qbar_inf",
           title=f"Q-Tree: {len(q)} episodes, {result.mp_queries.unique} unique queries")
    if scene is not None:
        xy, radius = scene.positions(), scene.radius
    else:
        xy, radius = np.asarray(problem.oracle.scene.xy, float), synthetic.DEFAULT_RADIUS
    ax2.set_title("")
    _order_panel(ax2, xy, radius, problem.n_obstacles, result.sequence,
                 f"sequence cost {result.cost:.3g} (exact optimum {optimum.cost:.3g})")
    fig.suptitle(problem.name)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path
