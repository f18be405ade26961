"""The compiled JAX STPIK tracker against the NumPy one (the reference): same verdicts, same
configurations, same oracle answers on the queries a search asks; bad input."""

import numpy as np
import pytest

from jaxclutter.planning import feasibility_oracle, load_scenario
from jaxclutter.planning.oracle import Planner
from jaxclutter.planning.search import astar
from jaxclutter.planning.stpik import stpik_track
from jaxclutter.planning.stpik_jax import CompiledTracker

Q_TOL = 1e-6
"""[rad] both trackers run the same float64 steps; only the order of the floating-point operations of
the solves differs, and rounding grows along ~30 steps of a path to ~1e-8."""

DIST_TOL = 1e-8
"""[m] distances and errors of converged paths, same reason."""


@pytest.fixture(scope="module")
def planner():
    return Planner(load_scenario("thesis_5"))


def _batch(planner, rng):
    """Nominal routes of every grasp of every object, padded like Planner.stpik, with random bottles present."""
    sc = planner.scene
    routes = [r for o in range(sc.n_objects) for g in planner.grasps(o) if (r := planner.nominal_route(g)) is not None]
    W = max(len(r.p) for r in routes)
    pos = np.stack([np.vstack([r.p, np.repeat(r.p[-1:], W - len(r.p), 0)]) for r in routes])
    R = np.stack([np.concatenate([r.R, np.repeat(r.R[-1:], W - len(r.R), 0)]) for r in routes])
    present = rng.random((len(routes), sc.n_objects)) < 0.5
    q0 = np.broadcast_to(planner.q_home, (len(routes), 7))
    return present, q0, pos, R


@pytest.mark.slow
def test_compiled_tracker_agrees_with_numpy(planner):
    present, q0, pos, R = _batch(planner, np.random.default_rng(0))
    ref = stpik_track(planner.robot, planner.geo, present, q0, pos, R, planner.stpik_cfg)
    got = CompiledTracker()(planner.robot, planner.geo, present, q0, pos, R, planner.stpik_cfg)
    np.testing.assert_array_equal(got.ok, ref.ok)
    assert 0 < ref.ok.sum() < len(ref.ok)  # both verdicts occur
    k = ref.ok
    np.testing.assert_allclose(got.q[k], ref.q[k], atol=Q_TOL, rtol=0)
    for f in ("pos_err", "ori_err", "min_obs", "min_self"):
        np.testing.assert_allclose(getattr(got, f)[k], getattr(ref, f)[k], atol=DIST_TOL, rtol=0, err_msg=f)
    np.testing.assert_array_equal(got.joint_ok, ref.joint_ok)


@pytest.mark.slow
def test_jax_oracle_answers_the_recorded_queries_like_numpy():
    """The queries the bounded A* asks on a bundled scene (recorded with the NumPy oracle): the JAX
    oracle gives the same answers and the same plans (attempt, joint path)."""
    sc = load_scenario("thesis_5")
    ref = feasibility_oracle(sc, monotone=False)
    asked = []

    def record(rel, obj):
        asked.append((frozenset(rel), obj))
        return ref(rel, obj)

    astar(record, sc.n_obstacles)
    queries = list(dict.fromkeys(asked))
    new = feasibility_oracle(sc, monotone=False, tracker="jax")
    a = [ref.plan(*k) for k in queries]
    b = [new.plan(*k) for k in queries]
    assert [p is None for p in b] == [p is None for p in a]
    assert any(p is None for p in a) and any(p is not None for p in a)
    for pa, pb in zip(a, b):
        if pa is not None:
            assert pa.attempt == pb.attempt
            np.testing.assert_allclose(pb.q, pa.q, atol=Q_TOL, rtol=0)


def test_compiled_tracker_bad_input(planner):
    present, q0, pos, R = _batch(planner, np.random.default_rng(1))
    tr = CompiledTracker()
    args = (planner.robot, planner.geo)
    with pytest.raises(ValueError, match="path_R"):
        tr(*args, present, q0, pos, R[:, :-1], planner.stpik_cfg)
    with pytest.raises(ValueError, match="present"):
        tr(*args, present[:, :-1], q0, pos, R, planner.stpik_cfg)
    with pytest.raises(ValueError, match="present"):
        tr(*args, present.astype(float), q0, pos, R, planner.stpik_cfg)
    with pytest.raises(ValueError, match="q0"):
        tr(*args, present, q0[:, :6], pos, R, planner.stpik_cfg)
    bad = pos.copy()
    bad[0, 0, 0] = np.nan
    with pytest.raises(ValueError, match="finite"):
        tr(*args, present, q0, bad, R, planner.stpik_cfg)
    assert not tr.shapes  # nothing was compiled for bad input
    with pytest.raises(ValueError, match="tracker"):
        feasibility_oracle(planner.scene, tracker="cuda")
