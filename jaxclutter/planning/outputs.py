"""The files of a relocation plan (``jaxclutter planning solve --out DIR``), host-side.

:func:`write_plan` writes, all atomically:

* ``plan.json``: ``{"feasible", "sequence" (object indices, the target = n_obstacles last),
  "steps": [{"object", "kind": "relocate" | "target", "place": {"x", "y", "z"} (scene frame; z above
  the shelf's top board), "trajectory": {"t": [s], "q": [[rad] * n]}, "segments": [{"name", "start",
  "end"}], ...}], "reasons": [text] (when not feasible), "times": {stage: s}, "checks", ...}``;
* ``plan.md``: the plan as tables a person reads, and the same page as ``report.md`` /
  ``report.html`` (pictures embedded, opens offline); ``metrics.json``: times, checks, the machine;
* ``step_<k>.png``: one picture per step (top and front view, the arm, the moved object's path,
  the place area's free spots), or ``scene.png`` with the blocked objects when there is no plan;
* ``plan.gif``: an animation (MuJoCo's offscreen renderer where an OpenGL context can be made, i.e.
  ``MUJOCO_GL`` is "egl" or "osmesa"; matplotlib otherwise, which needs no display).
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from jaxclutter.planning.scene import object_name, place_spots
from jaxclutter.utils.io import atomic_write_text
from jaxclutter.utils.report import figure, save_figure, write_metrics, write_report


def plan_title(plan) -> str:
    return f"Relocation plan: {plan.scene.name}"


def plan_markdown(plan, animation: bool = True) -> str:
    """The body of ``plan.md``: what to move where, the motions' durations, the checks and the times
    (pictures ``step_<k>.png`` and, with ``animation``, ``plan.gif`` embedded)."""
    sc = plan.scene
    lines = []
    seq = " -> ".join(object_name(sc, o) for o in plan.sequence) if plan.sequence else "none"
    lines += [f"Feasible: **{'yes' if plan.feasible else 'no'}**. Task planner: `{plan.planner}`. "
              f"Sequence: {seq}. Motion-planner queries: {plan.queries}.", ""]
    if plan.reasons:
        lines += ["## Why there is no plan", ""] + [f"- {r}" for r in plan.reasons] + [""]
    if plan.steps:
        lines += ["## Steps", "", "| # | object | kind | grasp | place (x, y, z) [m] | duration [s] | "
                  + " | ".join(s.name for s in plan.steps[0].motion.segments) + " | max speed / limit | max torque / limit |",
                  "|---" * (8 + len(plan.steps[0].motion.segments)) + "|"]
        for k, st in enumerate(plan.steps):
            m = st.motion
            durs = [m.traj.t[s.end] - m.traj.t[s.start] for s in m.segments]
            g = m.grasp
            grasp = f"{g.kind}, yaw {np.degrees(g.yaw):.0f} deg" + (f", pitch {np.degrees(g.pitch):.0f} deg" if g.kind == "side" else "")
            lines.append(f"| {k + 1} | {object_name(sc, st.object)} | {st.kind} | {grasp} | "
                         f"({st.place[0]:.3f}, {st.place[1]:.3f}, {st.place[2]:.3f}) | {m.traj.duration:.1f} | "
                         + " | ".join(f"{d:.1f}" for d in durs) + f" | {m.limits['speed']:.2f} | {m.limits['torque']:.2f} |")
        lines += ["", f"Place area: {sc.place_area.kind}.", ""]
        lines += [f"![step {k + 1}](step_{k + 1}.png)\n" for k in range(len(plan.steps))]
        lines += ["![animation](plan.gif)", ""] if animation else []
    if plan.checks:
        lines += ["## Checks", "", "| check | result |", "|---|---|"]
        for who, c in plan.checks.items():
            for k, v in c.items():
                lines.append(f"| {who}: {k} | {v:.3g} |" if isinstance(v, float) else f"| {who}: {k} | {v} |")
        lines.append("")
    if plan.replans:
        lines += ["## Steps vetoed on the way (the search resumed after each)", ""]
        lines += [f"- {object_name(sc, r['object'])} after {[object_name(sc, o) for o in r['relocated']]}: "
                  f"{r['segment']} ({r['reason']})" for r in plan.replans] + [""]
    lines += ["## Times [s]", "", "| stage | seconds |", "|---|---|"]
    lines += [f"| {k} | {v:.2f} |" for k, v in plan.times.items()] + [""]
    return "\n".join(lines)


def _mujoco_gif(plan, path: Path, frames: int) -> Path | None:
    """The animation by MuJoCo's offscreen renderer, or None where no OpenGL context can be made."""
    if os.environ.get("MUJOCO_GL", "").lower() not in ("egl", "osmesa"):
        return None
    try:
        import io

        import mujoco
        from PIL import Image

        from jaxclutter import robots
        from jaxclutter.planning.collision_check import MotionChecker
        from jaxclutter.utils.io import atomic_write_bytes

        sc = plan.scene
        chk = MotionChecker(sc, robots.jaco2())
        m, d = chk.model, chk.data
        renderer = mujoco.Renderer(m, 240, 320)
        cam = mujoco.MjvCamera()
        cam.lookat[:] = [0.0, 0.5 * sc.shelf.front_y, sc.shelf.top_z]
        cam.distance, cam.azimuth, cam.elevation = 2.0, -120.0, -25.0
        s = sc.shelf
        pos = np.column_stack([sc.world_xy(), np.full(sc.n_objects, s.top_z + 0.5 * s.bottle_height)])
        total = sum(len(st.motion.traj.t) for st in plan.steps)
        per = max(1, total // frames)
        images = []
        for st in plan.steps:
            mo = st.motion
            seg = {g.name: g for g in mo.segments}
            for i in range(0, len(mo.traj.t), per):
                p = pos.copy()
                if seg["lift"].start <= i <= seg["place"].end:
                    p[st.object] = mo.carried_path[i]
                elif i > seg["place"].end:
                    p[st.object] = [mo.place[0], mo.place[1], s.top_z + sc.place_area.z + 0.5 * s.bottle_height]
                d.mocap_pos[:len(p)] = p
                d.qpos[:] = mo.traj.q[i]
                mujoco.mj_kinematics(m, d)
                renderer.update_scene(d, camera=cam)
                images.append(Image.fromarray(renderer.render()).convert("P", palette=Image.ADAPTIVE))
            pos[st.object] = [mo.place[0], mo.place[1], s.top_z + sc.place_area.z + 0.5 * s.bottle_height]
        out = io.BytesIO()
        images[0].save(out, format="GIF", save_all=True, append_images=images[1:], duration=150, loop=0)
        return atomic_write_bytes(path, out.getvalue())
    except Exception:  # noqa: BLE001 - no GL context on this machine: the matplotlib path draws it
        return None


def write_plan(plan, out: str | Path, *, animation: str = "auto", frames: int = 60) -> dict[str, Path]:
    """Writes a plan's files into ``out`` (see the module docstring).

    Args:
      plan: a :class:`~.solve.Plan`. out: the folder (created). animation: "auto" (MuJoCo where it
        can render, else matplotlib), "matplotlib", or "none". frames: frames of the animation.

    Returns:
      {"plan.json": path, "plan.md": path, pictures..., "plan.gif": path}.
    """
    from jaxclutter import robots
    from jaxclutter.planning import figures

    if animation not in ("auto", "matplotlib", "none"):
        raise ValueError(f"animation must be 'auto', 'matplotlib' or 'none', got {animation!r}")
    if isinstance(frames, bool) or not isinstance(frames, int) or frames < 2:
        raise ValueError(f"frames must be an int >= 2, got {frames!r}")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    files = {"plan.json": atomic_write_text(out / "plan.json", json.dumps(plan.to_json(), separators=(",", ":")) + "\n")}
    files["metrics.json"] = write_metrics(out / "metrics.json", {
        "scenario": plan.scene.name, "feasible": plan.feasible, "planner": plan.planner,
        "sequence": list(plan.sequence), "times_s": plan.times, "checks": plan.checks, "reasons": list(plan.reasons),
        "replans": list(plan.replans), "oracle_queries": plan.queries,
        "motion_s": sum(st.motion.traj.duration for st in plan.steps)})
    sc = plan.scene
    robot = robots.jaco2()
    s = sc.shelf
    pos = np.column_stack([sc.world_xy(), np.full(sc.n_objects, s.top_z + 0.5 * s.bottle_height)])
    if not plan.steps:
        from jaxclutter.planning.oracle import HOME_SEED

        q = HOME_SEED
        blocked = {b.obj for b in plan.diagnosis.blocked} if plan.diagnosis else set()
        files["scene.png"] = _blocked_picture(sc, robot, pos, q, blocked, plan.reasons, out / "scene.png")
        return _pages(plan, out, files, "\n![the scene](scene.png)\n", animation=False)
    spots = place_spots(sc)
    for k, st in enumerate(plan.steps):
        taken = np.array([any(np.linalg.norm(sc.to_world(sp)[:2] - plan.steps[j].motion.place[:2]) < 0.5 * sc.place_area.spacing
                              for j in range(k)) for sp in spots])
        name = f"step_{k + 1}.png"
        files[name] = figures.draw_step(sc, robot, st.motion, pos, spots, taken, out / name,
                                        f"step {k + 1}: {object_name(sc, st.object)} ({st.kind}) to "
                                        f"({st.place[0]:.2f}, {st.place[1]:.2f}) on the {sc.place_area.kind}")
        pos[st.object] = [st.motion.place[0], st.motion.place[1], s.top_z + sc.place_area.z + 0.5 * s.bottle_height]
    if animation != "none":
        gif = _mujoco_gif(plan, out / "plan.gif", frames) if animation == "auto" else None
        files["plan.gif"] = gif or figures.animate_plan(sc, robot, plan, out / "plan.gif", frames=frames)
    return _pages(plan, out, files, "", animation=animation != "none")


def _pages(plan, out: Path, files: dict, extra: str, animation: bool) -> dict[str, Path]:
    """``plan.md`` and the run folder's ``report.md`` / ``report.html`` (pictures embedded)."""
    body = plan_markdown(plan, animation) + extra
    files["plan.md"] = atomic_write_text(out / "plan.md", f"# {plan_title(plan)}\n\n{body}")
    files["report.html"] = write_report(out, plan_title(plan), body)
    return files


def _blocked_picture(sc, robot, pos, q, blocked: set, reasons, path: Path) -> Path:
    """The scene with the objects that can never be grasped in orange and the reasons as the title."""
    from jaxclutter.planning import figures

    fig, (a1, a2) = figure(1, 2, figsize=(12, 4.8))
    figures.draw_frame(a1, a2, sc, pos, q, robot, spots=place_spots(sc))
    from matplotlib.patches import Circle

    for o in blocked:
        a1.add_patch(Circle(pos[o, :2], sc.radius * 1.15, fill=False, ec="tab:orange", lw=2, zorder=8))
    a1.set_title("top view (orange ring: never graspable)")
    a2.set_title("front view")
    fig.suptitle("no plan: " + "; ".join(reasons)[:160], fontsize=8)
    fig.tight_layout()
    return save_figure(fig, path, dpi=90)
