"""Complete relocation plans (``planning.solve``, ``jaxclutter planning solve``): the files a user gets,
limits checked from the written trajectory, the independent re-simulation, reasons without a plan,
the replanning policy, and the torques and timing against independent references."""

import dataclasses
import json

import numpy as np
import pytest

import jaxclutter as jc
from jaxclutter.planning import TASK_PLANNERS, SolveConfig, load_scenario, solve
from jaxclutter.planning import trajectory as tj
from jaxclutter.planning.planners import AUTO
from jaxclutter.planning.relocate import SEGMENTS, MotionConfig, StepFailure, StepPlanner

TORQUE_TOL = 1e-3
"""[N m] our RNEA (float32 by default) against MuJoCo's mj_inverse (float64) on the same inertials."""

SPEED_SLACK = 1.02
"""Finite differences of the 0.04 s samples may exceed the spline's own speed by a little."""


def _read_plan_file(out, sc) -> dict:
    """DIR/plan.json in the documented shape; for a feasible plan every step's written trajectory is
    checked within the Jaco2's joint ranges and speed limits (finite differences here) and the
    re-simulation's verdict is clean; without a plan, no steps and the reasons in words."""
    plan = json.loads((out / "plan.json").read_text())
    assert {"feasible", "sequence", "steps", "reasons", "times"} <= set(plan)
    assert {"plan.md", "report.html", "metrics.json"} <= {p.name for p in out.iterdir()}
    if not plan["feasible"]:
        assert plan["sequence"] == [] and plan["steps"] == [] and plan["reasons"] and "diagnosis" in plan
        return plan
    robot = jc.robots.jaco2()
    assert plan["reasons"] == []
    assert plan["sequence"][-1] == sc.n_obstacles and len(plan["steps"]) == len(plan["sequence"])
    lo, hi = np.asarray(robot.lower, float), np.asarray(robot.upper, float)
    fin = np.isfinite(lo)
    t_prev = -np.inf
    for k, (st, obj) in enumerate(zip(plan["steps"], plan["sequence"])):
        assert st["object"] == obj and st["kind"] == ("target" if obj == sc.n_obstacles else "relocate")
        assert set(st["place"]) == {"x", "y", "z"} and st["place"]["z"] == pytest.approx(sc.place_area.z)
        t = np.asarray(st["trajectory"]["t"])
        q = np.asarray(st["trajectory"]["q"])
        assert q.shape == (len(t), robot.n) and np.all(np.diff(t) > 0) and t[0] >= t_prev
        t_prev = t[-1]
        names = [s["name"] for s in st["segments"]]
        assert names == list(SEGMENTS)
        assert st["segments"][0]["start"] == 0 and st["segments"][-1]["end"] == len(t) - 1
        assert all(a["end"] == b["start"] for a, b in zip(st["segments"][:-1], st["segments"][1:]))
        assert np.all(q[:, fin] >= lo[fin]) and np.all(q[:, fin] <= hi[fin])
        speed = np.abs(np.diff(q, axis=0)) / np.diff(t)[:, None]
        assert np.all(speed <= SPEED_SLACK * np.asarray(robot.qd_max, float))
        assert (out / f"step_{k + 1}.png").stat().st_size > 10_000
    rs = plan["checks"]["resim"]
    assert rs["ok"], rs["problem"]
    assert rs["speed_ratio"] <= 1.0 and rs["torque_ratio"] <= 1.0 and rs["joint_margin"] >= 0
    return plan


def test_solve_cli_writes_a_plan_that_stays_within_the_limits(tmp_path, capsys):
    """thesis_5 end to end: plan.json in the documented shape, plan.md, one picture per step, the GIF
    (matplotlib path), and the written trajectory within the Jaco2's joint ranges and speed limits
    (checked here by finite differences), with the re-simulation's verdict."""
    from PIL import Image

    from jaxclutter.cli import main

    out = tmp_path / "plan"
    assert main(["plan", "solve", "--scenario", "thesis_5", "--quick", "--out", str(out),
                 "--animation", "matplotlib", "--frames", "6"]) == 0
    said = capsys.readouterr().out
    assert f"task planner auto (= {AUTO})" in said and f"task planner {AUTO})" in said
    plan = _read_plan_file(out, load_scenario("thesis_5"))
    assert plan["feasible"] and plan["planner"] == AUTO
    assert plan["checks"]["resim"]["dt"] < plan["checks"]["planner"]["dt"]
    md = (out / "plan.md").read_text()
    assert "| # | object |" in md and "Feasible: **yes**" in md
    page = (out / "report.html").read_text()
    assert page.count("data:image/png;base64") == len(plan["steps"]) and "data:image/gif;base64" in page
    assert "machine" in json.loads((out / "metrics.json").read_text())
    gif = Image.open(out / "plan.gif")
    assert gif.n_frames >= 5


@pytest.mark.parametrize("name", ["thesis_10", "thesis_15"])
def test_bundled_scenarios_plan_and_resimulate(name, tmp_path):
    """The other bundled scenes: a complete plan whose files are written and whose re-simulation
    (finer step, ellipsoid links, mj_inverse torques) finds no collision and no limit exceeded."""
    from jaxclutter.planning import solve_and_write

    sc = load_scenario(name)
    plan, files = solve_and_write(sc, tmp_path, config=SolveConfig.quick(), animation="none")
    assert plan.feasible, plan.reasons
    assert {"plan.json", "plan.md", "report.html", "metrics.json"} <= set(files)
    assert _read_plan_file(tmp_path, sc)["feasible"]


def test_deadlock_is_reported_in_words_and_in_plan_json(tmp_path):
    """deadlock_6: the target and O1 stand 4 mm apart; each blocks the other's grasp."""
    from jaxclutter.planning.outputs import write_plan

    sc = load_scenario("deadlock_6")
    plan = solve(sc, config=SolveConfig.quick())
    assert not plan.feasible and plan.steps == ()
    assert plan.diagnosis.deadlocks == ((0, sc.n_obstacles),)
    assert any("deadlock" in r and "O1" in r and "T" in r for r in plan.reasons)
    write_plan(plan, tmp_path, animation="none")
    saved = _read_plan_file(tmp_path, sc)
    assert saved["feasible"] is False and saved["reasons"] == list(plan.reasons)
    assert saved["diagnosis"]["deadlocks"] == [[0, sc.n_obstacles]]
    assert (tmp_path / "scene.png").stat().st_size > 10_000


def test_unreachable_objects_get_their_causes(tmp_path):
    """unreachable_4 (no feasible plan): the target is beyond the arm's reach at the back of a deep
    shelf; O3 stands against the right wall, where every side grasp puts a finger into the wall."""
    from jaxclutter.planning.outputs import write_plan

    sc = load_scenario("unreachable_4")
    plan = solve(sc, config=SolveConfig.quick())
    assert not plan.feasible
    causes = {b.obj: b.cause for b in plan.diagnosis.blocked}
    assert causes[sc.n_obstacles] == "reach" and causes[2] == "shelf"
    assert any("reach" in r for r in plan.reasons) and any("wall" in r for r in plan.reasons)
    write_plan(plan, tmp_path, animation="none")
    saved = _read_plan_file(tmp_path, sc)
    assert saved["reasons"] == list(plan.reasons) and (tmp_path / "scene.png").exists()


def test_top_grasp_scene_needs_and_gets_a_top_grasp(tmp_path):
    """top_grasp_10: no side grasp fits between bottles 5 mm apart; a top grasp does, and its plan
    (to a side table) is written and re-simulates cleanly. Without top grasps there is no plan."""
    from jaxclutter.planning import solve_and_write

    sc = load_scenario("top_grasp_10")
    plan, _ = solve_and_write(sc, tmp_path, config=SolveConfig.quick(), animation="none")
    assert plan.feasible, plan.reasons
    assert any(st.motion.grasp.kind == "top" for st in plan.steps)
    assert _read_plan_file(tmp_path, sc)["feasible"]
    side_only = SolveConfig.quick()
    side_only = dataclasses.replace(side_only, grasps=dataclasses.replace(side_only.grasps, top_yaws=()))
    assert not solve(sc, config=side_only).feasible


def test_failed_step_is_vetoed_and_the_search_resumes(monkeypatch):
    """When a step's post-approach motions fail, that (relocated set, object) becomes infeasible for
    the task search, which finds another sequence (motions replaced by a stub that fails the
    first step of the first sequence)."""
    sc = load_scenario("thesis_5")
    real = StepPlanner.plan_step
    first = {}

    def fake(self, reach, world, t0=0.0):
        if not first:
            first["key"] = (reach.relocated, reach.obj)
        if (reach.relocated, reach.obj) == first["key"]:
            return StepFailure(reach.obj, "transport", "stubbed failure")
        return real(self, reach, world, t0)

    monkeypatch.setattr(StepPlanner, "plan_step", fake)
    plan = solve(sc, config=SolveConfig.quick(resim=False))
    assert plan.replans and plan.replans[0]["segment"] == "transport"
    rel, obj = first["key"]
    assert plan.feasible and (len(rel), obj) != (0, plan.sequence[0])


def test_rnea_torques_match_mujoco_inverse_dynamics():
    """Our RNEA with a carried point mass on the last link against mj_inverse on the arm's MuJoCo
    model (the links' inertials written into the MJCF): an independent reference."""
    from jaxclutter.planning.collision_check import MotionChecker

    robot = jc.robots.jaco2()
    chk = MotionChecker(load_scenario("thesis_5"), robot)
    rng = np.random.default_rng(0)
    q, qd, qdd = rng.uniform(-2, 2, (3, 16, 7))
    com = np.array([0.01, -0.02, 0.05])
    traj = tj.Timed(np.arange(16.0), q, qd, qdd)
    ours = tj.torques(robot, traj, tj.payload_params(0.7, com))
    ref = chk.inverse(q, qd, qdd, 0.7, com)
    np.testing.assert_allclose(ours, ref, atol=TORQUE_TOL * 10, rtol=TORQUE_TOL)
    no_load = chk.inverse(q, qd, qdd)
    assert np.abs(ref - no_load).max() > 0.1  # the payload matters


def test_time_motion_rest_to_rest_within_limits():
    """A joint path timed by time_motion starts and ends at rest at its end points and keeps every
    joint within v_frac of its speed limit (finite differences of the samples)."""
    robot = jc.robots.jaco2()
    rng = np.random.default_rng(1)
    path = np.cumsum(rng.normal(0, 0.05, (30, 7)), axis=0)
    traj, tau, ok = tj.time_motion(robot, path, dt=0.01, v_frac=0.5)
    assert ok and tau.shape == traj.q.shape
    np.testing.assert_allclose(traj.q[0], path[0], atol=1e-12)
    np.testing.assert_allclose(traj.q[-1], path[-1], atol=1e-9)
    assert np.abs(traj.qd[[0, -1]]).max() < 1e-9
    fd = np.abs(np.diff(traj.q, axis=0)) / np.diff(traj.t)[:, None]
    assert np.all(fd <= 0.5 * np.asarray(robot.qd_max, float) * SPEED_SLACK)
    np.testing.assert_allclose(np.gradient(traj.q, traj.t, axis=0)[5:-5], traj.qd[5:-5], atol=0.01)


def test_bad_solve_input(tmp_path, capsys):
    from jaxclutter.cli import main

    bad = tmp_path / "mine.json"
    bad.write_text(json.dumps({"target": {"x": 0.0, "y": 0.2}, "obstacles": [{"x": 0.01, "y": 0.2, "weight": 0.5}]}))
    assert main(["plan", "solve", "--scenario", str(bad), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "target.x/y" in err and "inside obstacles[0]" in err
    sc = load_scenario("thesis_5")
    with pytest.raises(ValueError, match="unknown task planner"):
        solve(sc, planner="astar")
    with pytest.raises(ValueError, match="scene must be"):
        solve("thesis_5")
    with pytest.raises(ValueError, match="objective"):
        SolveConfig(objective="speed")
    with pytest.raises(ValueError, match="resim_dt"):
        SolveConfig(resim_dt=0.1)
    with pytest.raises(ValueError, match="lift"):
        MotionConfig(lift=-0.01)
    with pytest.raises(ValueError, match="max_spots"):
        MotionConfig(max_spots=0)


def test_solve_help_says_what_auto_is(capsys):
    """``plan solve --help`` names the planner that "auto" runs and every registered planner."""
    from jaxclutter.cli import main

    with pytest.raises(SystemExit):
        main(["plan", "solve", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert TASK_PLANNERS["auto"] is TASK_PLANNERS[AUTO] and f"auto (default) = {AUTO}," in text
    assert all(name in text for name in TASK_PLANNERS)


def test_diagnosis_of_a_hand_made_oracle():
    """diagnose on an oracle written by hand over thesis_5's six objects (O1-O5, T): O1 and O2 each
    need the other gone (a deadlock), T needs O1 gone, O3-O5 are free; O5 was never asked about."""
    from types import SimpleNamespace

    from jaxclutter.planning.diagnose import diagnose

    sc = load_scenario("thesis_5")
    n, t = sc.n_objects, sc.n_obstacles
    assert n == 6
    needs = {0: {1}, 1: {0}, t: {0}}

    def oracle(relocated, obj):
        return needs.get(obj, set()) <= set(relocated)

    d = diagnose(oracle, SimpleNamespace(scene=sc), asked={0, 1, 2, 3, t})
    assert d.reachable == (2, 3, 4) and d.deadlocks == ((0, 1),) and d.never_tried == (4,)
    blocked = {b.obj: b for b in d.blocked}
    assert set(blocked) == {0, 1, t} and blocked[t].cause == "objects" and blocked[t].blockers == (0,)
    assert "the target cannot be grasped: T: blocked by O1" in d.reasons
    assert "deadlock: O1 cannot be grasped while O2 stands, and O2 not while O1 stands" in d.reasons
    assert "never tried: O5" in d.reasons
    assert not any(r.startswith("never graspable: O1") for r in d.reasons)  # said once, as the deadlock
