"""The motion-planner feasibility oracle: known answers, monotonicity, cache, bad input, MJX = CPU."""

import numpy as np
import pytest

import jaxclutter as jc
from jaxclutter.planning import G_O, G_T, G_U, Scene, feasibility_oracle, load_scenario, random_scene
from jaxclutter.planning.scene import wall_scene

POSE_TOL = 0.005
"""[m] the plan's last configuration puts the TCP on the object (STPIK's final tolerance is 4 mm)."""


def _scene(obstacles, target):
    obstacles = np.asarray(obstacles, float).reshape(-1, 2)
    return Scene(obstacles, np.full(len(obstacles), 0.5), np.asarray(target, float), name="hand-built")


def test_unobstructed_target_is_feasible():
    sc = _scene([], [0.0, 0.2])
    orc = feasibility_oracle(sc)
    plan = orc.plan(frozenset(), 0)
    assert plan is not None and orc.label(frozenset(), 0) == G_T
    T = np.asarray(jc.fk(orc.planner.robot, plan.q[-1]))
    xy = sc.world_xy()[0]
    assert np.linalg.norm(T[:3, 3] - [xy[0], xy[1], sc.shelf.grasp_z]) < POSE_TOL
    assert abs(T[2, 2]) < 0.05  # side grasp: the approach axis is horizontal


def test_target_behind_a_wall():
    """A row of bottles across the shelf blocks a target behind it until the row is relocated."""
    sc = wall_scene()  # gaps too narrow for the palm
    orc = feasibility_oracle(sc)
    t = sc.n_obstacles
    assert not orc(frozenset(), t) and orc.label(frozenset(), t) == G_U
    assert orc(frozenset(range(sc.n_obstacles)), t)
    middle = sc.n_obstacles // 2
    assert orc(frozenset(), middle) and orc.label(frozenset(), middle) == G_O


def test_monotone_on_random_scenes():
    """Relocating an object does not make another one infeasible (Assumption 2), for the planner alone
    (monotone=False: no plan reuse, which would make the assertion unable to fail). The planner is
    not monotone by construction (rate measured by experiments/planning_monotonicity.py); these
    draws are the test's first, not chosen."""
    rng = np.random.default_rng(0)
    for seed in (0, 1):
        sc = random_scene(5, seed)
        orc = feasibility_oracle(sc, seed=seed, monotone=False)
        for _ in range(12):
            obj = int(rng.integers(sc.n_objects))
            others = [i for i in range(sc.n_objects) if i != obj]
            rel = frozenset(int(i) for i in rng.choice(others, int(rng.integers(0, 3)), replace=False))
            extra = int(rng.choice([i for i in others if i not in rel]))
            if orc(rel, obj):
                assert orc(rel | {extra}, obj), (seed, sorted(rel), extra, obj)


def test_cache_stats_many_and_determinism():
    sc = load_scenario("thesis_5")
    a, b = feasibility_oracle(sc, seed=3), feasibility_oracle(sc, seed=3)
    qs = [(frozenset(), o) for o in range(sc.n_objects)] + [(frozenset({0}), 1), (frozenset(), 0)]
    ans = a.many(qs)
    assert ans.shape == (len(qs),) and ans.dtype == bool
    assert [b(r, o) for r, o in reversed(qs)][::-1] == list(ans)  # order does not matter
    assert a.stats["raw_queries"] == len(qs) and a.stats["unique_queries"] == len(qs) - 1
    a(frozenset(), 0)
    assert a.stats["raw_queries"] == len(qs) + 1 and a.stats["unique_queries"] == len(qs) - 1
    assert a.stats["time_s"] > 0 and len(a.stats["query_times"]) == len(qs) - 1


def test_bad_queries():
    orc = feasibility_oracle(load_scenario("thesis_5"))
    with pytest.raises(ValueError, match="obj must be"):
        orc(frozenset(), 6)
    with pytest.raises(ValueError, match="already in relocated"):
        orc(frozenset({1}), 1)
    with pytest.raises(ValueError, match="relocated must hold"):
        orc(frozenset({9}), 1)
    with pytest.raises(ValueError, match="checker must be"):
        feasibility_oracle(load_scenario("thesis_5"), checker="gpu")
    with pytest.raises(ValueError, match="budget"):
        feasibility_oracle(load_scenario("thesis_5"), budget=0)


@pytest.mark.slow
def test_mjx_agrees_with_cpu():
    """The MJX checker (one vmapped kinematics + collision call) gives the CPU checker's answers,
    for raw configurations (capsule-capsule, capsule-box and self pairs) and for oracle queries."""
    sc = load_scenario("thesis_5")
    robot = jc.robots.jaco2()
    orc, omjx = feasibility_oracle(sc), feasibility_oracle(sc, checker="mjx")
    cpu, mjx = orc.planner.checker, omjx.planner.checker  # one MJX compilation for the whole test
    plan = next(p for p in (orc.plan(frozenset(), o) for o in range(sc.n_objects)) if p is not None)
    rng = np.random.default_rng(0)
    lo = np.where(np.isfinite(robot.lower), robot.lower, -np.pi)
    hi = np.where(np.isfinite(robot.upper), robot.upper, np.pi)
    q = np.vstack([lo + (hi - lo) * rng.uniform(0.05, 0.95, (40, 7)),
                   plan.q[-1] + rng.normal(0, 0.15, (24, 7))])  # near the bottles and the board
    present = np.ones(sc.n_objects, bool)
    ref = np.array([cpu.collides(qq[None], present)[0] for qq in q])
    got = mjx.collides(q, present)
    assert ref.any() and not ref.all()
    np.testing.assert_array_equal(got, ref)
    other = random_scene(5, 1)  # many scenes in one call: same shelf and object count, other bottles
    ocpu = feasibility_oracle(other).planner.checker
    got2 = mjx.collides_scenes([(sc, q[:20], present), (other, q[20:], present)])
    np.testing.assert_array_equal(got2[0], ref[:20])
    np.testing.assert_array_equal(got2[1], [ocpu.collides(qq[None], present)[0] for qq in q[20:]])
    queries = [(frozenset(), o) for o in range(sc.n_objects)] + [(frozenset({0, 1}), sc.n_obstacles)]
    np.testing.assert_array_equal(omjx.many(queries), orc.many(queries))


@pytest.mark.slow
def test_planning_chapter_writes_metrics_and_figures(tmp_path):
    import json

    from jaxclutter.planning.experiment import SCENARIOS, reproduce

    res = reproduce(tmp_path / "planning", quick=True)
    metrics = json.loads((tmp_path / "planning" / "metrics.json").read_text())
    for name in SCENARIOS:
        assert (tmp_path / "planning" / f"{name}.png").stat().st_size > 10_000
        m = metrics["scenarios"][name]
        assert m["greedy_order"] and m["unique_queries"] > 0  # blocked at first, solved greedily
    assert "thesis_10" in res.markdown
    assert metrics["plans"]["thesis_5"]["feasible"] and metrics["plans"]["thesis_5"]["resim_ok"]
    assert (tmp_path / "planning" / "plan_thesis_5" / "plan.json").exists()
    assert "machine" in metrics and metrics["config"]["runs"] == 10
    page = (tmp_path / "planning" / "report.html").read_text()
    assert "data:image/png;base64" in page and "plan_thesis_5" not in page.split("<main>")[0]


def test_monotone_repair_reuses_a_subset_plan(monkeypatch):
    """When planning fails but a subset's plan is cached, that plan (still valid) is returned."""
    sc = load_scenario("thesis_5")
    for monotone, expected in ((True, True), (False, False)):
        orc = feasibility_oracle(sc, monotone=monotone)
        obj = next(o for o in range(sc.n_objects) if orc(frozenset(), o))
        other = next(o for o in range(sc.n_objects) if o != obj)
        monkeypatch.setattr(orc.planner, "plan", lambda rel, o: None)  # the planner now always fails
        assert orc(frozenset({other}), obj) is expected
        assert orc.stats["reused_plans"] == int(expected)
