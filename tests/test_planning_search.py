"""Geometric bounds and the lazy A*: the necessary condition is the oracle's own rejection, the bounds
are admissible against an exhaustive search of every relocated set, A* finds the exact optimum."""

import math

import numpy as np
import pytest

from jaxclutter.planning import feasibility_oracle, load_scenario, synthetic
from jaxclutter.planning.baselines import exact
from jaxclutter.planning.bounds import GeometricBounds
from jaxclutter.planning.search import SearchConfig, astar, relaxed_optimum

COST_TOL = 1e-9


def _cost_to_go(oracle, n, weights):
    """Exhaustive reference: the optimal remaining cost from EVERY relocated set (2^n of them), by
    dynamic programming from the largest sets down, with every (set, object) answer of the oracle."""
    cost = [1.0] * n if weights is None else list(weights)
    full = (1 << n) - 1
    best = {}
    for mask in sorted(range(full + 1), key=lambda m: -bin(m).count("1")):
        rel = frozenset(i for i in range(n) if mask >> i & 1)
        v = 0.0 if oracle(rel, n) else math.inf
        for o in range(n):
            if not mask >> o & 1 and oracle(rel, o):
                v = min(v, cost[o] + best[mask | 1 << o])
        best[mask] = v
    return best


@pytest.fixture(scope="module")
def thesis5():
    sc = load_scenario("thesis_5")
    orc = feasibility_oracle(sc)
    return sc, orc, GeometricBounds(orc.planner)


def test_necessary_is_the_oracles_early_rejection(thesis5):
    """necessary(S, o) equals the planner's own candidate test on random sets, so a False answer of
    it is a False answer of the oracle; where the oracle says True, necessary does too."""
    sc, orc, b = thesis5
    P = orc.planner
    rng = np.random.default_rng(0)
    n = sc.n_objects
    for _ in range(60):
        obj = int(rng.integers(n))
        rel = frozenset(int(i) for i in rng.choice([i for i in range(n) if i != obj], int(rng.integers(0, n - 1)),
                                                   replace=False))
        ok = P.reachable_grasps(obj)
        idx = {id(g): k for k, g in enumerate(P.grasps(obj))}
        cands = [g for g in P.candidates(rel, obj) if ok[idx[id(g)]]]
        assert b.necessary(sum(1 << i for i in rel), obj) == bool(cands), (sorted(rel), obj)
    for o in range(n):
        if orc(frozenset(), o):
            assert b.necessary(0, o)


def test_bounds_are_admissible_and_consistent_on_every_set(thesis5):
    """Against the exhaustive cost-to-go of all 32 relocated sets of thesis_5 (both objectives):
    corridor <= relaxed optimum <= true optimum and LM-cut <= relaxed optimum at every set; the relaxed
    optimum drops by at most an edge's cost along every feasible edge (consistency)."""
    sc, orc, b = thesis5
    n = sc.n_obstacles
    for weights in (None, sc.weights):
        truth = _cost_to_go(orc, n, weights)
        cost = [1.0] * n if weights is None else list(weights)
        tight = 0
        for mask, v in truth.items():
            relaxed = relaxed_optimum(b, weights, mask)
            assert b.lower_bound(mask, weights) <= relaxed + COST_TOL, mask
            assert b.lmcut(mask, weights) <= relaxed + COST_TOL, mask
            assert relaxed <= v + COST_TOL, (mask, relaxed, v)
            tight += relaxed >= v - COST_TOL
            rel = frozenset(i for i in range(n) if mask >> i & 1)
            for o in range(n):
                if not mask >> o & 1 and orc(rel, o):
                    assert relaxed <= cost[o] + relaxed_optimum(b, weights, mask | 1 << o) + COST_TOL
        assert 0 < tight < len(truth)  # the bound is informative here, and not trivially exact


def test_astar_finds_the_exhaustive_optimum_with_fewer_queries(thesis5):
    sc, _, _ = thesis5
    n = sc.n_obstacles
    for weights in (None, sc.weights):
        ref = exact(feasibility_oracle(sc), n, weights=weights)
        for cfg in (SearchConfig(), SearchConfig(heuristic="corridor"), SearchConfig(batch=4, order="index")):
            res = astar(feasibility_oracle(sc), n, weights=weights, config=cfg)
            assert res.solved and res.optimal and res.cost == pytest.approx(ref.cost), cfg
            assert res.lower_bound <= res.cost + COST_TOL
            assert res.mp_queries.unique < ref.mp_queries.unique, cfg
            orc = feasibility_oracle(sc)
            done = set()
            for a in res.sequence:  # the sequence is feasible step by step
                assert orc(frozenset(done), a)
                done.add(a)


@pytest.mark.parametrize("seed", range(3))
def test_astar_without_geometry_is_exact(seed):
    """On an oracle without the planner's geometry (synthetic, monotone) A* is a lazy exact search
    with monotone inference: the same optimum, its sequence feasible."""
    sc = synthetic.random_scene(7, 60 + seed)
    for weights in (None, sc.weights):
        ref = exact(synthetic.SyntheticOracle(sc), 7, weights=weights)
        res = astar(synthetic.SyntheticOracle(sc), 7, weights=weights)
        assert res.cost == pytest.approx(ref.cost) and res.optimal and res.lower_bound == 0.0
        o, done = synthetic.SyntheticOracle(sc), set()
        for a in res.sequence:
            assert o(frozenset(done), a)
            done.add(a)


def test_search_limits_and_bad_input(thesis5):
    sc, _, b = thesis5
    res = astar(feasibility_oracle(sc), sc.n_obstacles, config=SearchConfig(max_queries=1, heuristic="none"))
    assert not res.solved and not res.optimal and res.lower_bound <= 3.0
    for bad in ({"heuristic": "magic"}, {"order": "random"}, {"batch": 0}, {"infer": 1}, {"max_queries": 0},
                {"time_limit_s": -1.0}):
        with pytest.raises(ValueError, match=next(iter(bad))):
            SearchConfig(**bad)
    with pytest.raises(ValueError, match="oracle must be callable"):
        astar(None, 3)
    with pytest.raises(ValueError, match="bounds are for"):
        astar(lambda r, o: True, 3, bounds=b)
    with pytest.raises(ValueError, match="config must be"):
        astar(lambda r, o: True, 3, config={"batch": 2})


def test_sequence_is_confirmed_on_an_oracle_that_is_not_monotone():
    """An oracle that vetoes an answer (as plan solve does after a failed step) breaks monotone
    inference: here obstacle 1 is feasible at the empty set, so A* infers it feasible after 0, which
    the oracle vetoes; the found sequence is confirmed with the oracle, the inference caught, and the
    search run again without it returns the other order, which the oracle accepts step by step."""
    asked = []

    def vetoing(rel, obj):  # obstacles 0, 1 always feasible, 2 never; the target (3) once 0 and 1 left
        asked.append((frozenset(rel), obj))
        if (frozenset(rel), obj) == (frozenset({0}), 1):
            return False
        return obj in (0, 1) or (obj == 3 and {0, 1} <= set(rel))

    res = astar(vetoing, 3)
    assert res.solved and res.cost == 2.0 and res.sequence == (1, 0, 3)
    assert (frozenset({0}), 1) in asked  # the inferred edge was put to the oracle
    assert all(vetoing(frozenset(res.sequence[:i]), a) for i, a in enumerate(res.sequence))
