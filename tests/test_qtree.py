"""Q-Tree (thesis Algorithm 3.1): one update by hand, eps schedule, search modes, tree growth, optimality."""

import dataclasses
import math

import pytest

from jaxclutter.planning import baselines, qtree, synthetic

# Eq. (3.5) end points are exact up to float rounding of the power.
EPS_TOL = 1e-12


def _chain_oracle(n):
    """Obstacle i is movable once i-1 is relocated; the target needs all of them (known optimum: 0..n-1)."""
    def oracle(relocated, obj):
        need = set(range(obj)) if obj < n else set(range(n))
        return need <= set(relocated)
    return oracle


def test_q_update_by_hand():
    # Eq. (2.67): 2 + 0.5 (-1 + 0.9 * 10 - 2) = 5
    assert qtree.q_update(2.0, -1.0, 10.0, 0.5, 0.9) == pytest.approx(5.0)
    # first visit of the target edge from 0 with alpha 0.5: 50
    assert qtree.q_update(0.0, 100.0, 0.0, 0.5, 0.9) == pytest.approx(50.0)


def test_one_episode_edge_values():
    # n = 1: the target is blocked by obstacle 0. Depth, H-LRND, zero init, alpha 0.5, gamma 0.9.
    # Episode 1: target unfeasible (Q = 0.5 * -1), obstacle 0 (Q = 0 + 0.5 (0 + 0.9 * 0 - 0) = 0),
    # then target at the child (Q = 50). Episode 2: obstacle edge -> 0.5 * 0.9 * 50 = 22.5.
    thesis = dict(policy="H-LRND", search="depth", q_init="zero", gamma=0.9, alpha=0.5, replay=False, prune=False)
    r1 = qtree.train(_chain_oracle(1), 1, qtree.QTreeConfig(max_episodes=1, **thesis))
    assert r1.qbar == pytest.approx((0.5 + 0.0 + 50.0,))
    r2 = qtree.train(_chain_oracle(1), 1, qtree.QTreeConfig(max_episodes=2, **thesis))
    assert r2.qbar[1] == pytest.approx(0.5 + 22.5 + 75.0)
    assert r2.sequence == (0, 1) and r2.cost == 1.0


def test_thesis_steady_state_is_algorithm_3_1_as_written():
    """steady="thesis" stops after the first episode whose Qbar changed by at most beta (Qbar_0 = 0),
    and not before; the chain scene's Qbar (hand-computed above) changes by 50.5, then by 47.5, then by
    halving steps, so beta = 5 stops within a few episodes."""
    beta = 5.0
    thesis = qtree.QTreeConfig.thesis(policy="H-LRND", search="depth", beta=beta, max_episodes=500)
    assert thesis.steady == "thesis"
    r = qtree.train(_chain_oracle(1), 1, thesis)
    d = [abs(b - a) for a, b in zip((0.0,) + r.qbar[:-1], r.qbar)]
    assert r.converged and d[-1] <= beta and all(x > beta for x in d[:-1]) and len(d) >= 3
    patient = qtree.train(_chain_oracle(1), 1, dataclasses.replace(thesis, steady="patience", patience=5))
    assert patient.episodes_to_converge > r.episodes_to_converge  # the patience rule waits for 5 calm episodes


def test_eps_schedule_end_points():
    assert qtree.eps_schedule(1, 1.0, 1e-4, 5000) == pytest.approx(1.0, abs=EPS_TOL)
    assert qtree.eps_schedule(5000, 1.0, 1e-4, 5000) == pytest.approx(1e-4, rel=1e-9)
    assert qtree.eps_schedule(1, 0.5, 0.5, 10) == 0.5


def test_breadth_ends_at_first_unfeasible_depth_does_not():
    # one episode, LRND: breadth stops at the first unfeasible action, depth reaches the target
    oracle = _chain_oracle(3)
    cfg = qtree.QTreeConfig(policy="H-LRND", search="breadth", max_episodes=1)
    breadth = [qtree.train(oracle, 3, cfg, seed=s) for s in range(5)]
    # H-LRND tries the target first; it is unfeasible at the root -> the episode ends there
    assert all(r.tree_nodes == 1 and r.mp_queries.raw == 1 for r in breadth)
    depth = [qtree.train(oracle, 3, dataclasses.replace(cfg, search="depth"), seed=s) for s in range(5)]
    assert all(r.first_optimal_episode is None for r in depth)  # no optimum given
    assert all(r.mp_queries.raw > 1 and r.tree_nodes == 4 for r in depth)  # relocated 0, 1, 2 in one episode


def test_tree_never_allocates_a_node_twice():
    sc = synthetic.random_scene(6, 3)
    o = synthetic.SyntheticOracle(sc)
    cfg = qtree.QTreeConfig(policy="LRND", search="depth", max_episodes=300)
    for key in qtree.KEYS:
        r = qtree.train(o, 6, dataclasses.replace(cfg, key=key), seed=1)
        # every node but the root was allocated by exactly one feasible edge: nodes - 1 <= edges,
        # and with sequence keys the tree has exactly one parent edge per non-root node
        assert r.tree_nodes - 1 <= r.tree_edges
    seq = qtree.train(o, 6, dataclasses.replace(cfg, key="sequence", prune=False), seed=1)
    st = qtree.train(o, 6, dataclasses.replace(cfg, key="set", prune=False), seed=1)
    assert st.tree_nodes <= 2 ** 6 < seq.tree_nodes  # sets are shared, sequences are not
    pruned = qtree.train(o, 6, cfg, seed=1)
    assert pruned.mp_queries.raw == pruned.mp_queries.unique  # transposition pruning: one node per set


def test_unfeasible_action_not_queried_twice_at_a_node():
    # raw queries count one per explored edge: with a 2-obstacle chain and many episodes the tree has at
    # most (root: 3) + (node {0}: 2) + (node {0,1}: 1) + (node {1}: never) edges
    r = qtree.train(_chain_oracle(2), 2, qtree.QTreeConfig(policy="LRND", search="depth", max_episodes=200,
                                                           prune=False), seed=0)
    assert r.mp_queries.raw <= 3 + 2 + 1
    assert r.mp_queries.unique <= r.mp_queries.raw


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_qtree_finds_the_exact_optimum_both_objectives(seed):
    sc = synthetic.random_scene(6, seed)
    o = synthetic.SyntheticOracle(sc)
    for weights in (None, sc.weights):
        opt = baselines.exact(o, 6, weights=weights)
        r = qtree.train(o, 6, weights=weights, optimal_cost=opt.cost, seed=seed)
        assert r.solved and r.cost == pytest.approx(opt.cost)
        assert r.first_optimal_episode is not None and r.first_optimal_episode <= r.episodes_to_converge


def test_discount_below_one_misses_the_least_weight_sequence():
    # the thesis's gamma = 0.9 with r2 on a scene whose lightest sequence is longer than the shortest
    sc = synthetic.thesis_like_scenes()["synthetic-5"]
    o = synthetic.SyntheticOracle(sc)
    opt = baselines.exact(o, 5, weights=sc.weights)
    shortest = baselines.exact(o, 5)
    assert len(opt.sequence) > len(shortest.sequence)
    r = qtree.train(o, 5, qtree.QTreeConfig.thesis(), weights=sc.weights, seed=0)
    assert r.solved and r.cost > opt.cost + 1e-6
    fixed = qtree.train(o, 5, weights=sc.weights, seed=0)
    assert fixed.cost == pytest.approx(opt.cost) and fixed.gamma == 1.0


def test_determinism_by_seed():
    sc = synthetic.random_scene(8, 5)
    o = synthetic.SyntheticOracle(sc)
    cfg = qtree.QTreeConfig(policy="H-eps-G", search="breadth", max_episodes=400)
    a = qtree.train(o, 8, cfg, seed=7)
    b = qtree.train(o, 8, cfg, seed=7)
    c = qtree.train(o, 8, cfg, seed=8)
    assert a == b
    assert a.qbar != c.qbar


@pytest.mark.parametrize("kwargs, match", [
    (dict(policy="greedy"), "policy"),
    (dict(search="sideways"), "search"),
    (dict(steady="forever"), "steady"),
    (dict(alpha=0.0), "alpha"),
    (dict(alpha=1.5), "alpha"),
    (dict(gamma=0.0), "gamma"),
    (dict(eps_min=2.0), "eps_min"),
    (dict(beta=0.0), "beta"),
    (dict(max_episodes=0), "max_episodes"),
    (dict(key="bag"), "key"),
    (dict(q_init="high"), "q_init"),
    (dict(patience=0), "patience"),
    (dict(max_steps=1.5), "max_steps"),
    (dict(prune="yes"), "prune"),
])
def test_bad_config(kwargs, match):
    with pytest.raises(ValueError, match=match):
        qtree.QTreeConfig(**kwargs)


@pytest.mark.parametrize("kwargs, match", [
    (dict(weights=[0.5, 0.5]), "one entry per obstacle"),
    (dict(weights=[0.5, -1.0, 0.2]), "weights"),
    (dict(config={"alpha": 0.5}), "QTreeConfig"),
])
def test_bad_arguments(kwargs, match):
    with pytest.raises(ValueError, match=match):
        qtree.train(_chain_oracle(3), 3, **kwargs)


def test_quick_and_thesis_configs():
    assert qtree.QTreeConfig.quick().max_episodes < qtree.QTreeConfig().max_episodes
    th = qtree.QTreeConfig.thesis()
    assert (th.alpha, th.gamma, th.q_init, th.eps0, th.prune, th.replay) == (0.5, 0.9, "zero", 1.0, False, False)
    assert qtree.QTreeConfig.thesis(policy="LRND").policy == "LRND"


def test_bad_oracle_and_count():
    with pytest.raises(ValueError, match="oracle"):
        qtree.train("not callable", 3)
    with pytest.raises(ValueError, match="n_obstacles"):
        qtree.train(_chain_oracle(3), -1)
    assert math.isinf(qtree.train(lambda r, o: False, 2, qtree.QTreeConfig(max_episodes=5)).cost)
