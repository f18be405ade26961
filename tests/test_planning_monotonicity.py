"""Monotonicity of the motion-planner oracle alone: the counter finds violations, the planner's fix."""

import numpy as np
import pytest

from jaxclutter.planning import feasibility_oracle, load_scenario
from jaxclutter.planning.monotonicity import is_violation, pairs_from, random_pairs, rate_upper_bound

# A violation of the RRT attempts alone on thesis_10 (0-based indices): obstacle 2 is reachable once
# {1, 3, 5, 9} are relocated and not once 6 is too (6 gone, the hand's straight way opens, every
# attempt takes it and the forearm behind the hand meets obstacle 4).
KNOWN = ({1, 3, 5, 9}, 6, 2)


def test_counter_counts_a_non_monotone_oracle():
    """Counted on oracles whose answers are known: one that flips with |S|, one that never does."""
    def parity(rel, obj):  # feasible iff an even number of objects is relocated
        return len(rel) % 2 == 0

    rng = np.random.default_rng(0)
    res = random_pairs(parity, 6, 40, rng)
    assert res["pairs"] == 40 and res["violations"] == 40 and res["rate"] == 1.0
    res = random_pairs(lambda rel, obj: True, 6, 40, rng)
    assert res["violations"] == 0 and 0 < res["rate_upper95"] < 0.08  # 1 - 0.05 ** (1 / 40) = 0.072
    res = pairs_from(parity, 6, [(set(), 0), ({1}, 0), ({1, 2}, 3)], rng)
    assert res["pairs"] == 2 and res["violations"] == 2  # ({1}, 0) is not feasible: not a pair
    assert rate_upper_bound(0, 0) != rate_upper_bound(0, 0)  # nan without trials


def test_known_violation_is_found_and_fixed():
    """The RRT attempts alone violate monotonicity on the known pair; the relocation-independent
    routes (the default) make it feasible on both sides; the plan-reuse repair also hides it."""
    sc = load_scenario("thesis_10")
    rel, extra, obj = KNOWN
    rrt_only = feasibility_oracle(sc, monotone=False, fixed_routes=False)
    assert is_violation(rrt_only, rel, extra, obj)
    fixed = feasibility_oracle(sc, monotone=False)
    assert fixed(rel, obj) and fixed(rel | {extra}, obj) and not is_violation(fixed, rel, extra, obj)
    repaired = feasibility_oracle(sc, fixed_routes=False)  # monotone=True: reuse the subset's plan
    assert not is_violation(repaired, rel, extra, obj) and repaired.stats["reused_plans"] == 1


def test_bad_monotonicity_input():
    with pytest.raises(ValueError, match="extra must be"):
        is_violation(lambda r, o: True, {1}, 1, 0)
    with pytest.raises(ValueError, match="n_objects"):
        random_pairs(lambda r, o: True, 1, 5, np.random.default_rng(0))
    with pytest.raises(ValueError, match="n_pairs"):
        random_pairs(lambda r, o: True, 4, 0, np.random.default_rng(0))
    with pytest.raises(ValueError, match="max_size"):
        random_pairs(lambda r, o: True, 4, 3, np.random.default_rng(0), max_size=3)
