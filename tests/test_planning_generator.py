"""The seeded generator of big shelves: valid, reachable, deterministic, accepted by its own criteria."""

import numpy as np
import pytest

from jaxclutter.planning import feasibility_oracle
from jaxclutter.planning.bounds import GeometricBounds
from jaxclutter.planning.generator import GeneratorConfig, generate_scene, pack, solvable_closure
from jaxclutter.planning.oracle import solvable
from jaxclutter.planning.scene import HAND_HALF_WIDTH, scene_problem
from jaxclutter.planning.search import relaxed_optimum


@pytest.mark.parametrize("n", [20, 30])
def test_pack_is_valid_deterministic_and_deep(n):
    cfg = GeneratorConfig()
    a, b = pack(n, np.random.default_rng([3, n]), cfg), pack(n, np.random.default_rng([3, n]), cfg)
    assert a is not None and a.n_obstacles == n and scene_problem(a) is None
    np.testing.assert_array_equal(a.positions(), b.positions())
    np.testing.assert_array_equal(a.weights, b.weights)
    assert np.abs(a.positions()[:, 0]).max() <= 0.5 * a.shelf.width - HAND_HALF_WIDTH + 1e-9
    assert a.target[1] >= cfg.target_depth[0] * a.shelf.depth - 0.01 and abs(a.target[0]) <= cfg.target_x + 0.01
    d = np.linalg.norm(a.positions()[:, None] - a.positions()[None], axis=-1) + np.eye(n + 1)
    assert d.min() >= 2 * a.radius + min(cfg.gap_x[0], cfg.gap_y[0]) - 2 * cfg.jitter - 1e-9


def test_generated_scene_meets_its_acceptance_test():
    """A small accepted draw: its relaxed optimum is in range, and a plan exists (the closure agrees
    with the oracle's own solvable())."""
    cfg = GeneratorConfig(lb_range=(2, 12))
    sc, info = generate_scene(10, 0, cfg, return_info=True)
    orc = feasibility_oracle(sc, seed=0)
    b = GeometricBounds(orc.planner)
    assert info["relaxed_optimum"] == relaxed_optimum(b) and 2 <= info["relaxed_optimum"] <= 12
    assert not orc(frozenset(), sc.n_obstacles)  # the target starts blocked
    assert solvable_closure(orc, b) and solvable(orc, sc)


def test_bad_generator_input():
    with pytest.raises(ValueError, match="gap_x"):
        GeneratorConfig(gap_x=(0.05, 0.01))
    with pytest.raises(ValueError, match="jitter"):
        GeneratorConfig(jitter=0.02)
    with pytest.raises(ValueError, match="lb_range"):
        GeneratorConfig(lb_range=(5, 2))
    with pytest.raises(ValueError, match="n_obstacles"):
        generate_scene(0, 0)
    with pytest.raises(ValueError, match="seed"):
        generate_scene(20, -1)
    with pytest.raises(ValueError, match="no accepted"):
        generate_scene(5, 0, GeneratorConfig(lb_range=(40, 50), max_draws=1))
