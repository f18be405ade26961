"""Scenes, scenario files, the MJCF and the NumPy geometry of jaxclutter.planning."""

import json

import mujoco
import numpy as np
import pytest

import jaxclutter as jc
from jaxclutter.planning import Scene, load_scenario, sample_scene, scenario_names
from jaxclutter.planning.scene import PlaceArea, place_spots
from jaxclutter.planning.geometry import dh_frames, jaco2_capsules, segment_segment
from jaxclutter.planning.mjcf import build_mjcf

FK_TOL = 1e-5
"""[m] float32 jaxclutter.link_poses against float64 NumPy / MuJoCo frames."""

DIST_TOL = 1e-6
"""[m] our segment distances against MuJoCo's capsule-capsule distance (both float64)."""

THESIS_WEIGHTS = [0.15, 0.13, 0.23, 0.44, 0.65, 0.78, 0.13, 0.34, 0.56, 0.89]


def test_shipped_scenarios():
    assert {"thesis_5", "thesis_10", "thesis_15"} <= set(scenario_names())
    for n in (5, 10, 15):
        sc = load_scenario(f"thesis_{n}")
        assert sc.n_obstacles == n and sc.weights.shape == (n,) and sc.target_index == n
    np.testing.assert_allclose(load_scenario("thesis_10").weights, THESIS_WEIGHTS)


def test_round_trip(tmp_path):
    import dataclasses

    sc = sample_scene(7, np.random.default_rng(4))
    sc = dataclasses.replace(sc, place=PlaceArea("side_table", (0.55, 0.75), (-0.45, -0.25), -0.1), target_weight=0.7)
    back = Scene.load(sc.save(tmp_path / "s.json"))
    np.testing.assert_array_equal(back.obstacles, sc.obstacles)
    np.testing.assert_array_equal(back.weights, sc.weights)
    np.testing.assert_array_equal(back.target, sc.target)
    assert back.shelf == sc.shelf and back.radius == sc.radius
    assert back.place == sc.place and back.target_weight == 0.7


def test_place_spots_fill_from_the_far_end():
    """Spots lie on the area's grid at its spacing, farthest from the robot base first."""
    sc = load_scenario("thesis_5")
    area = sc.place_area
    assert area.kind == "bottom_board" and area.z == pytest.approx(sc.shelf.bottom_z - sc.shelf.top_z)
    spots = place_spots(sc)
    assert len(spots) >= 8
    assert np.all((spots[:, 0] >= area.x[0] - 1e-9) & (spots[:, 0] <= area.x[1] + 1e-9))
    assert np.all((spots[:, 1] >= area.y[0] - 1e-9) & (spots[:, 1] <= area.y[1] + 1e-9))
    d = np.linalg.norm(spots[:, None, :2] - spots[None, :, :2], axis=-1) + np.eye(len(spots))
    assert d.min() >= area.spacing - 1e-9
    w = sc.to_world(spots)
    reach = np.hypot(w[:, 0], w[:, 1])
    assert np.all(np.diff(reach) <= 1e-9)


def _write(tmp_path, raw):
    p = tmp_path / "bad.json"
    p.write_text(raw if isinstance(raw, str) else json.dumps(raw))
    return p


GOOD = {"target": {"x": 0.0, "y": 0.25}, "obstacles": [{"x": 0.1, "y": 0.1, "weight": 0.5}]}


@pytest.mark.parametrize("change, match", [
    ({"colour": 1}, "unknown field"),
    ({"obstacles": [{"x": 0.1, "y": 0.1, "weight": 0.0}]}, r"weight must be in \(0, 1\]"),
    ({"obstacles": [{"x": 0.1, "y": 0.1, "weight": 1.5}]}, r"weight must be in \(0, 1\]"),
    ({"obstacles": [{"x": 0.1, "y": 0.1}]}, "no 'weight'"),
    ({"obstacles": [{"x": 0.02, "y": 0.25, "weight": 0.5}]}, "overlap"),
    ({"obstacles": [{"x": 0.9, "y": 0.1, "weight": 0.5}]}, "outside the shelf"),
    ({"obstacles": [{"x": 0.39, "y": 0.1, "weight": 0.5}]}, r"obstacles\[0\]\.x = 0.390 m .* overlaps a side wall"),
    ({"obstacles": [{"x": 0.1, "y": 0.34, "weight": 0.5}]}, r"obstacles\[0\]\.y .* back wall"),
    ({"obstacles": [{"x": 0.01, "y": 0.25, "weight": 0.5}]}, r"target\.x/y .* lies inside obstacles\[0\]"),
    ({"obstacles": [{"x": 0.1, "y": 0.1, "weight": 0.5}, {"x": 0.1, "y": 0.1655, "weight": 0.5}]},
     r"obstacles\[1\]\.x/y .* overlaps obstacles\[0\] by 0.5 mm"),
    ({"obstacles": [{"x": float("nan"), "y": 0.1, "weight": 0.5}]}, r"obstacles\[0\]\.x must be a finite number"),
    ({"target": {"x": 0.0, "y": 0.25, "weight": -1}}, r"target\.weight"),
    ({"place": {"kind": "roof"}}, r"place\.kind"),
    ({"place": {"kind": "side_table", "x": [0.5, 0.7]}}, r"place \(side_table\) needs \['y', 'z'\]"),
    ({"place": {"kind": "side_table", "x": [-0.1, 0.1], "y": [0.1, 0.2], "z": 0.0}}, "inside the cabinet"),
    ({"place": {"x": [-0.5, 0.3]}}, "leave the bottom board"),
    ({"place": {"colour": 1}}, "place has unknown field"),
    ({"target": {"x": 0.0, "y": 0.25, "z": 1}}, "unknown field"),
    ({"shelf": {"hight": 1}}, "unknown shelf field"),
    ({"radius": -0.01}, "radius"),
])
def test_bad_files(tmp_path, change, match):
    with pytest.raises(ValueError, match=match):
        Scene.load(_write(tmp_path, {**GOOD, **change}))


def test_bad_json_and_missing(tmp_path):
    with pytest.raises(ValueError, match="not valid JSON"):
        Scene.load(_write(tmp_path, "{"))
    with pytest.raises(FileNotFoundError, match="does not exist"):
        Scene.load(tmp_path / "nope.json")
    with pytest.raises(ValueError, match="missing field 'target'"):
        Scene.load(_write(tmp_path, {"obstacles": []}))
    with pytest.raises(ValueError, match="unknown scenario"):
        load_scenario("nope")
    with pytest.raises(FileNotFoundError, match="does not exist"):
        load_scenario(str(tmp_path / "mine.json"))


def test_load_scenario_takes_names_and_files(tmp_path):
    """A bundled name and a scenario file (as str or Path) load the same scene, as the CLI accepts both."""
    ref = load_scenario("thesis_5")
    path = ref.save(tmp_path / "mine.json")
    for source in (str(path), path):
        got = load_scenario(source)
        np.testing.assert_array_equal(got.obstacles, ref.obstacles)
        np.testing.assert_array_equal(got.target, ref.target)
    with pytest.raises(ValueError, match="scenario must be"):
        load_scenario(5)


def test_mjcf_frames_match_link_poses():
    """MuJoCo's bodies (built from the DH table) sit on jaxclutter's DH frames; NumPy FK too."""
    robot = jc.robots.jaco2()
    sc = load_scenario("thesis_5")
    m = mujoco.MjModel.from_xml_string(build_mjcf(sc, robot))
    d = mujoco.MjData(m)
    rng = np.random.default_rng(0)
    for q in rng.uniform(-2, 2, (5, 7)):
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        T = np.asarray(jc.link_poses(robot, q))
        np.testing.assert_allclose(dh_frames(robot, q), T, atol=FK_TOL)
        for k in range(1, 8):  # body k's origin is DH frame k-1's origin, its z the joint axis
            np.testing.assert_allclose(d.xpos[m.body(f"link{k}").id], T[k - 1][:3, 3], atol=FK_TOL)
            np.testing.assert_allclose(d.xmat[m.body(f"link{k}").id].reshape(3, 3)[:, 2], T[k - 1][:3, 2], atol=FK_TOL)


def test_capsule_distance_matches_mujoco():
    """Robot capsule vs bottle capsule distances of our NumPy code against mj_geomDistance."""
    robot = jc.robots.jaco2()
    sc = load_scenario("thesis_5")
    caps = jaco2_capsules()
    m = mujoco.MjModel.from_xml_string(build_mjcf(sc, robot))
    d = mujoco.MjData(m)
    rng = np.random.default_rng(1)
    fromto = np.zeros(6)
    checked = 0
    for q in rng.uniform(-2, 2, (4, 7)):
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        for c, name in enumerate(caps.names):
            g1 = m.geom(name).id
            half = m.geom_size[g1][1]
            ax = d.geom_xmat[g1].reshape(3, 3)[:, 2]
            a1, b1 = d.geom_xpos[g1] - half * ax, d.geom_xpos[g1] + half * ax
            for i in range(sc.n_objects):
                g2 = m.geom(f"bottle{i}").id
                h2 = m.geom_size[g2][1]
                a2, b2 = d.geom_xpos[g2] - [0, 0, h2], d.geom_xpos[g2] + [0, 0, h2]
                ours = segment_segment(a1, b1, a2, b2)[0] - caps.radius[c] - sc.radius
                ref = mujoco.mj_geomDistance(m, d, g1, g2, 10.0, fromto)
                assert ours == pytest.approx(ref, abs=DIST_TOL)
                checked += 1
    assert checked == 4 * len(caps.names) * sc.n_objects


def test_sample_scene_valid():
    for seed in range(3):
        sc = sample_scene(15, np.random.default_rng(seed))
        assert sc.n_obstacles == 15
        Scene.from_dict(sc.to_dict())  # passes the file checks
    with pytest.raises(ValueError, match="n_obstacles"):
        sample_scene(-1, np.random.default_rng(0))


def test_package_face_lists_the_planner_modules():
    import types

    import jaxclutter.planning as planning
    from jaxclutter.planning import baselines, benchmark, qtree, synthetic  # noqa: F401

    assert {"qtree", "baselines", "benchmark", "synthetic", "feasibility_oracle", "Scene",
            "load_scenario"} <= set(planning.__all__)
    for name in planning.__all__:
        assert hasattr(planning, name), name
    assert all(isinstance(getattr(planning, m), types.ModuleType) for m in ("qtree", "baselines", "benchmark"))


def test_bottles_hit_is_the_per_bottle_free_test():
    """HandChecker.bottles_hit against HandChecker.free asked with each bottle alone, on seeded states
    inside a bundled shelf (the walls kept out of it: free also tests them)."""
    from jaxclutter.planning.motion import HandChecker, state_bounds

    sc = load_scenario("thesis_10")
    hand = HandChecker(sc, jaco2_capsules(), 0.16)
    lo, hi = state_bounds(sc)
    rng = np.random.default_rng(0)
    none = np.zeros(sc.n_objects, bool)
    seen = 0
    for _ in range(40):
        states = lo + (hi - lo) * rng.random((int(rng.integers(1, 6)), 3))
        states = states[hand.free(states, none)]
        if not len(states):
            continue
        present = rng.random(sc.n_objects) < 0.7
        ref = np.array([present[b] and not hand.free(states, np.eye(sc.n_objects, dtype=bool)[b]).all()
                        for b in range(sc.n_objects)])
        np.testing.assert_array_equal(hand.bottles_hit(states, present), ref)
        seen += ref.any()
    assert seen > 5  # the test meets bottles
    with pytest.raises(ValueError, match="present"):
        hand.bottles_hit(states, present[:-1])
    with pytest.raises(ValueError, match="states"):
        hand.bottles_hit(states[:, :2], present)
