"""Pictures of shelf scenes and plans (host-side matplotlib on the report layer's Agg figures, headless)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from jaxclutter.planning import synthetic
from jaxclutter.planning.geometry import capsule_segments, dh_frames, jaco2_capsules
from jaxclutter.planning.scene import Scene, object_name
from jaxclutter.utils.report import figure, save_figure


def close_figure(fig) -> None:
    """Closes a figure of :func:`~jaxclutter.utils.report.figure` that was not saved (an animation's)."""
    import matplotlib.pyplot as plt

    plt.close(fig)


def draw_scene(scene: Scene, path: Path, plan=None, robot=None, title: str = "") -> None:
    """Top view and view from the robot; target red, obstacles shaded by weight; optional plan."""
    import matplotlib
    from matplotlib.patches import Circle, Rectangle

    s = scene.shelf
    xy = scene.world_xy()
    fig, (ax, ax2) = figure(1, 2, figsize=(11, 4.6))
    cmap = matplotlib.colormaps["Greys"]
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
    save_figure(fig, path, dpi=90)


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
    fig, (ax, ax2) = figure(1, 2, figsize=(11, 4.2))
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
    return save_figure(fig, path, dpi=90)


def draw_shelf(ax_top, ax_front, scene: Scene) -> None:
    """The static part of a plan's drawing: the cabinet, a side table, the axes' limits."""
    from matplotlib.patches import Rectangle

    s, r = scene.shelf, scene.radius
    ax_top.add_patch(Rectangle((-0.5 * s.width, s.front_y), s.width, s.depth, fill=False, lw=1.5, ec="saddlebrown"))
    ax_front.add_patch(Rectangle((-0.5 * s.width, s.top_z), s.width, s.clearance, fill=False, lw=1.5, ec="saddlebrown"))
    ax_front.add_patch(Rectangle((-0.5 * s.width, s.bottom_z), s.width, s.top_z - s.board - s.bottom_z, fill=False,
                                 lw=1, ec="saddlebrown", ls="--"))
    pl = scene.place_area
    xs = [-0.5 * s.width - 0.1, 0.5 * s.width + 0.1]
    if pl.kind == "side_table":
        lo = scene.to_world(np.array([pl.x[0] - r, pl.y[0] - r, pl.z]))
        hi = scene.to_world(np.array([pl.x[1] + r, pl.y[1] + r, pl.z]))
        ax_top.add_patch(Rectangle((lo[0], lo[1]), hi[0] - lo[0], hi[1] - lo[1], fc="0.93", ec="0.5", lw=1))
        ax_front.add_patch(Rectangle((lo[0], lo[2] - pl.thickness), hi[0] - lo[0], pl.thickness, fc="0.8", ec="0.5"))
        xs = [min(xs[0], lo[0] - 0.1), max(xs[1], hi[0] + 0.1)]
    ax_top.plot(0, 0, "ks", ms=5)
    ax_top.set(xlim=xs, ylim=(min(-0.15, scene.to_world(np.array([0.0, pl.y[0], 0.0]))[1] - 0.1),
                              s.front_y + s.depth + 0.05), aspect="equal", xlabel="x [m]", ylabel="y [m]")
    ax_front.set(xlim=xs, ylim=(min(s.bottom_z, s.top_z + pl.z) - 0.08, s.top_z + s.clearance + 0.1), aspect="equal",
                 xlabel="x [m]", ylabel="z [m]")


def draw_objects(ax_top, ax_front, scene: Scene, positions: np.ndarray, q: np.ndarray, robot, *,
                 carried: np.ndarray | None = None, path: np.ndarray | None = None, spots: np.ndarray | None = None,
                 taken: np.ndarray | None = None, moving: int | None = None,
                 arm_q: np.ndarray | None = None, labels: bool = True) -> list:
    """The moving part of a plan's drawing: objects at ``positions`` (N_o + 1, 3) world (NaN: hidden),
    the arm at q (n,) (fainter at the configurations ``arm_q``), the carried object's centre
    ``carried`` (3,), the moved object's ``path`` (K, 3), the place area's ``spots`` (scene frame).

    Returns:
      the artists drawn (to remove them for the next frame of an animation).
    """
    from matplotlib.patches import Circle, Rectangle

    s, r = scene.shelf, scene.radius
    h = s.bottle_height
    art = []
    if spots is not None:
        w = scene.to_world(spots)
        free = np.ones(len(w), bool) if taken is None else ~taken
        art += ax_top.plot(w[free, 0], w[free, 1], "+", c="tab:green", ms=6, label="free spots")
        art += ax_front.plot(w[free, 0], w[free, 2], "+", c="tab:green", ms=6)
    for i, p in enumerate(positions):
        if not np.all(np.isfinite(p)):
            continue
        tgt = i == scene.n_obstacles
        fc = "tab:red" if tgt else ("tab:orange" if i == moving else "0.75")
        placed = p[2] < s.top_z  # in the place area below the shelf: dashed in the top view
        art.append(ax_top.add_patch(Circle((p[0], p[1]), r, fc=fc, ec="k", lw=0.6, zorder=3,
                                           alpha=0.35 if placed else 1.0, ls="--" if placed else "-")))
        if labels:
            art.append(ax_top.text(p[0], p[1], object_name(scene, i), ha="center", va="center", fontsize=5, zorder=4))
        art.append(ax_front.add_patch(Rectangle((p[0] - r, p[2] - 0.5 * h), 2 * r, h, fc=fc, ec="k", lw=0.5,
                                                alpha=0.8, zorder=2 + float(-p[1]))))
    if carried is not None and np.all(np.isfinite(carried)):
        fc = "tab:red" if moving == scene.n_obstacles else "tab:orange"
        art.append(ax_top.add_patch(Circle((carried[0], carried[1]), r, fc=fc, ec="k", lw=0.8, zorder=5)))
        art.append(ax_front.add_patch(Rectangle((carried[0] - r, carried[2] - 0.5 * h), 2 * r, h, fc=fc, ec="k",
                                                lw=0.8, zorder=9)))
    if path is not None:
        ok = np.all(np.isfinite(path), axis=1)
        art += ax_top.plot(path[ok, 0], path[ok, 1], "-", c="tab:purple", lw=1.5, zorder=6, label="object path")
        art += ax_front.plot(path[ok, 0], path[ok, 2], "-", c="tab:purple", lw=1.5, zorder=10)
    caps = jaco2_capsules()
    configs = [(q, 1.0)] + ([] if arm_q is None else [(qq, 0.3) for qq in arm_q])
    for qq, alpha in configs:
        a, b = capsule_segments(caps, dh_frames(robot, qq))
        for p0, p1, rad in zip(a, b, caps.radius):
            lw = 60 * rad * (1.0 if alpha == 1.0 else 0.6)
            art += ax_top.plot([p0[0], p1[0]], [p0[1], p1[1]], c="tab:blue", alpha=0.7 * alpha, lw=lw,
                               solid_capstyle="round", zorder=7)
            art += ax_front.plot([p0[0], p1[0]], [p0[2], p1[2]], c="tab:blue", alpha=0.7 * alpha, lw=lw,
                                 solid_capstyle="round", zorder=11)
    return art


def draw_frame(ax_top, ax_front, scene: Scene, positions: np.ndarray, q: np.ndarray, robot, **kw) -> list:
    """:func:`draw_shelf` and :func:`draw_objects` on the two axes (top view, front view)."""
    draw_shelf(ax_top, ax_front, scene)
    return draw_objects(ax_top, ax_front, scene, positions, q, robot, **kw)


def draw_step(scene: Scene, robot, step_motion, positions_before: np.ndarray, spots: np.ndarray, taken: np.ndarray,
              path: Path, title: str) -> Path:
    """One picture per step: top view and front view (from the robot) with the arm at the grasp (solid)
    and along the step (faint), the moved object's path and the place area's free spots."""
    fig, (a1, a2) = figure(1, 2, figsize=(12, 4.8))
    m = step_motion
    seg = {s.name: s for s in m.segments}
    key = [seg["grasp"].end, seg["extraction"].end, (seg["transport"].start + seg["transport"].end) // 2,
           seg["place"].end, seg["retreat"].end]
    before = positions_before.copy()
    before[m.obj] = np.nan
    draw_frame(a1, a2, scene, before, m.traj.q[seg["grasp"].end], robot, path=m.carried_path, spots=spots, taken=taken,
           moving=m.obj, arm_q=m.traj.q[key[1:]], carried=m.carried_path[seg["grasp"].end + 1]
           if seg["grasp"].end + 1 < len(m.carried_path) else None)
    a1.set_title("top view")
    a2.set_title("front view (from the robot)")
    a1.legend(loc="lower left", fontsize=7)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return save_figure(fig, path, dpi=90)


def animate_plan(scene: Scene, robot, plan, path: Path, *, frames: int = 60, dpi: int = 55) -> Path:
    """An animated GIF of the whole plan (matplotlib, headless): ``frames`` frames evenly in time."""
    import io

    from PIL import Image

    from jaxclutter.utils.io import atomic_write_bytes

    s = scene.shelf
    pos0 = np.column_stack([scene.world_xy(), np.full(scene.n_objects, s.top_z + 0.5 * s.bottle_height)])
    items = []  # (step index, sample index)
    total = sum(len(st.motion.traj.t) for st in plan.steps)
    per = max(1, total // frames)
    for k, st in enumerate(plan.steps):
        items += [(k, i) for i in range(0, len(st.motion.traj.t), per)]
    images = []
    fig, (a1, a2) = figure(1, 2, figsize=(10, 4), dpi=dpi)
    draw_shelf(a1, a2, scene)
    for ax in (a1, a2):  # tick labels are most of a frame's drawing time
        ax.set(xticks=[], yticks=[], xlabel="", ylabel="")
    a1.set_title("top view", fontsize=8)
    a2.set_title("front view", fontsize=8)
    art: list = []
    placed = pos0.copy()
    for n_frame, (k, i) in enumerate(items):
        st = plan.steps[k]
        m = st.motion
        seg = {sg.name: sg for sg in m.segments}
        pos = placed.copy()
        for j in range(k):
            pj = plan.steps[j].motion.place
            pos[plan.steps[j].object] = [pj[0], pj[1], s.top_z + scene.place_area.z + 0.5 * s.bottle_height]
        carried = None
        if seg["lift"].start <= i <= seg["place"].end:
            pos[st.object] = np.nan
            carried = m.carried_path[i]
        elif i > seg["place"].end:
            pos[st.object] = [m.place[0], m.place[1], s.top_z + scene.place_area.z + 0.5 * s.bottle_height]
        for artist in art:
            artist.remove()
        art = draw_objects(a1, a2, scene, pos, m.traj.q[i], robot, carried=carried, moving=st.object, labels=False)
        seg_name = next(sg.name for sg in m.segments if sg.start <= i <= sg.end)
        fig.suptitle(f"{scene.name}: step {k + 1}/{len(plan.steps)} {object_name(scene, st.object)} {seg_name}, "
                     f"t = {m.traj.t[i]:.1f} s", fontsize=9)
        if n_frame == 0:
            fig.tight_layout()
        fig.canvas.draw()
        rgb = np.asarray(fig.canvas.buffer_rgba())[..., :3]
        images.append(Image.fromarray(rgb).convert("P", palette=Image.ADAPTIVE))
    close_figure(fig)
    out = io.BytesIO()
    images[0].save(out, format="GIF", save_all=True, append_images=images[1:], duration=150, loop=0)
    return atomic_write_bytes(path, out.getvalue())
