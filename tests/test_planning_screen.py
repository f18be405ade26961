"""The learned screen of the oracle's candidate grasps (jaxclutter.planning.screen): depth images against an
independent ray caster, the chapter-4 inputs against the height-field check of a known collision, and
the screen's contract (MuJoCo confirms every answer: a screen never makes a query feasible)."""

import dataclasses

import numpy as np
import pytest
import trimesh

from jaxclutter.collision.gripper import make_gripper
from jaxclutter.collision.residuals import camera_intrinsics, gripper_surface_points, heightfield_scores
from jaxclutter.planning import feasibility_oracle, load_scenario
from jaxclutter.planning import screen as scr

DEPTH_TOL = 1.5e-3
"""[m] raw depth is whole millimetres (d_s = 1000): rounding plus the 32-sided cylinder against trimesh's."""

HEIGHTFIELD_TOL = 0.0
"""[m] the height-field check calls a pose colliding when a gripper point lies behind the seen surface."""


@pytest.fixture(scope="module")
def scene():
    return load_scenario("thesis_5")


@pytest.fixture(scope="module")
def depth(scene):
    return scr.ShelfDepth(scene)


def test_depth_matches_trimesh_ray_caster(scene, depth):
    """Composed depth of a subset of bottles = the first hit of trimesh's own (non-embree) ray caster on
    the whole scene mesh, at 300 random pixels."""
    from trimesh.ray.ray_triangle import RayMeshIntersector

    s = scene.shelf
    present = np.zeros(scene.n_objects, bool)
    present[[0, 2, scene.n_obstacles]] = True
    meshes = [trimesh.creation.box(extents=2 * h, transform=trimesh.transformations.translation_matrix(c))
              for _, c, h in s.boxes()]
    for (x, y), keep in zip(scene.world_xy(), present):
        if keep:
            meshes.append(trimesh.creation.cylinder(
                radius=scene.radius, height=s.bottle_height, sections=64,
                transform=trimesh.transformations.translation_matrix([x, y, s.top_z + 0.5 * s.bottle_height])))
    mesh = trimesh.util.concatenate(meshes)
    cam = depth.cam
    rng = np.random.default_rng(0)
    u, v = rng.integers(0, cam.width, 300), rng.integers(0, cam.height, 300)
    d_c = np.column_stack([(u - cam.cx) / cam.fx, (v - cam.cy) / cam.fy, np.ones(len(u))])
    T = cam.T_w_c_array
    dirs = d_c @ T[:3, :3].T
    loc, ray, _ = RayMeshIntersector(mesh).intersects_location(np.broadcast_to(T[:3, 3], dirs.shape), dirs,
                                                                 multiple_hits=True)
    ref = np.zeros(len(u))
    for r in range(len(u)):
        hits = loc[ray == r]
        if len(hits):
            ref[r] = ((hits - T[:3, 3]) @ T[:3, 2]).min()  # depth = distance along the optical axis
    got = depth.depth(present)[v, u] / cam.depth_scale
    assert np.all((ref > 0) == (got > 0))
    assert np.abs(got - ref).max() < DEPTH_TOL


def heightfield_checker(cam):
    """A chapter-4 checker with the same inputs: 1 where a gripper surface point lies behind the seen surface."""
    pts = gripper_surface_points(512)
    K = camera_intrinsics(cam)
    return lambda b: (np.asarray(heightfield_scores(b["I_s"], b["T_c_g"], b["crop_uv"], pts, K)) > HEIGHTFIELD_TOL) * 1.0


def test_screen_rejects_known_colliding_candidate(scene, depth):
    """A candidate whose palm sits inside a bottle is dropped while that bottle stands, kept once it is gone;
    the poses' ground truth is python-fcl's gripper mesh against the bottle."""
    import fcl

    orc = feasibility_oracle(scene)
    pl = orc.planner
    o, q = 0, scene.n_obstacles
    g = pl.grasps(o)[0]
    a = np.array([np.cos(g.grasp[2]), np.sin(g.grasp[2])])
    inside = dataclasses.replace(g, grasp=np.r_[g.grasp[:2] + 0.09 * a, g.grasp[2]])  # palm 8.5 cm behind the TCP
    s = scene.shelf
    x, y = scene.world_xy()[o]
    bottle = fcl.CollisionObject(fcl.Cylinder(scene.radius, s.bottle_height),
                                 fcl.Transform(np.eye(3), [x, y, s.top_z + 0.5 * s.bottle_height]))
    T = scr.gripper_pose(inside)
    grip = make_gripper().mesh
    m = fcl.BVHModel()
    m.beginModel(len(grip.vertices), len(grip.faces))
    m.addSubModel(np.asarray(grip.vertices, float), np.asarray(grip.faces, np.int32))
    m.endModel()
    res = fcl.CollisionResult()
    assert fcl.collide(fcl.CollisionObject(m, fcl.Transform(T[:3, :3], T[:3, 3])), bottle, fcl.CollisionRequest(), res)

    screen = scr.LearnedScreen(heightfield_checker(depth.cam), 0.5)
    others = frozenset(range(scene.n_obstacles)) - {o}
    assert screen(pl, others, q, [inside]) == []  # only bottle o stands: dropped
    assert screen(pl, others | {o}, q, [inside]) == [inside]  # nothing stands: kept
    assert screen.stats.scored == 2 and screen.stats.rejected == 1 and screen.stats.emptied == 1


def test_screen_never_makes_a_query_feasible(scene):
    """With a screen that drops candidates at random, every feasible answer is a feasible answer of the
    pure oracle, and its plan passes MuJoCo; a screen that drops everything answers each attempted query
    infeasible."""
    pure = feasibility_oracle(scene, monotone=False)
    queries = scr.random_queries(scene, 4, np.random.default_rng(3), planner=pure.planner)
    assert len(queries) == 4
    rng = np.random.default_rng(1)
    random_screen = scr.LearnedScreen(lambda b: rng.uniform(size=len(b["I_s"])), 0.5)
    screened = feasibility_oracle(scene, monotone=False, screen=random_screen)
    drop_all = feasibility_oracle(scene, monotone=False, screen=scr.LearnedScreen(lambda b: np.ones(len(b["I_s"])), 1.0))
    for rel, obj in queries:
        plan = screened.plan(rel, obj)
        if plan is not None:
            assert pure(rel, obj)
            assert not screened.planner.checker.collides(plan.q, screened.planner.present(rel, obj), False).any()
        assert not drop_all(rel, obj)
    assert random_screen.stats.scored > 0
    assert drop_all.planner.screen.stats.emptied == len(queries)


def test_bad_inputs(scene, depth):
    with pytest.raises(ValueError, match="threshold"):
        scr.LearnedScreen(lambda b: b, 0.0)
    with pytest.raises(ValueError, match="threshold"):
        scr.LearnedScreen(lambda b: b, 1.5)
    with pytest.raises(ValueError, match="present"):
        depth.depth(np.ones(3, bool))


def test_grasp_labels():
    g1, g2 = object(), object()
    r = frozenset({1})
    log = [(r, 0, g1, False), (r, 0, g2, False), (r, 0, g1, True), (frozenset(), 0, g1, False)]
    assert scr.grasp_labels(log) == [(r, 0, g1, 0), (r, 0, g2, 1), (frozenset(), 0, g1, 1)]
