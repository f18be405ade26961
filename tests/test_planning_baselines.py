"""Planning baselines: the exact search is optimal (brute force over sequences), greedy / RND_b / DQN run."""

import itertools
import math

import pytest

from jaxclutter.planning import baselines, benchmark, synthetic


def _brute_force(oracle, n, weights):
    """Least cost over every feasible sequence (all permutations of all subsets): the independent reference."""
    best = math.inf
    for k in range(n + 1):
        for seq in itertools.permutations(range(n), k):
            done = set()
            ok = True
            for o in seq:
                if not oracle(frozenset(done), o):
                    ok = False
                    break
                done.add(o)
            if ok and oracle(frozenset(done), n):
                best = min(best, float(k) if weights is None else sum(weights[i] for i in seq))
    return best


@pytest.mark.parametrize("seed", range(4))
def test_exact_matches_brute_force(seed):
    sc = synthetic.random_scene(5, 40 + seed)
    o = synthetic.SyntheticOracle(sc)
    for weights in (None, sc.weights):
        ref = _brute_force(o, 5, weights)
        lazy = baselines.exact(o, 5, weights=weights)
        eager = baselines.exact(o, 5, weights=weights, lazy=False)
        assert lazy.solved and lazy.cost == pytest.approx(ref)
        assert eager.cost == pytest.approx(ref)
        assert lazy.sequence[-1] == 5
        assert lazy.mp_queries.unique <= eager.mp_queries.unique  # lazy checks fewer edges


def test_exact_uses_oracle_many_and_counts():
    sc = synthetic.random_scene(6, 1)
    o = synthetic.SyntheticOracle(sc)
    before = o.stats["raw"]
    r = baselines.exact(o, 6, lazy=False)
    assert o.stats["raw"] - before == r.mp_queries.unique  # each distinct query sent once


def test_greedy_and_rnd_b_return_feasible_sequences():
    sc = synthetic.random_scene(8, 2)
    o = synthetic.SyntheticOracle(sc)
    opt = baselines.exact(o, 8)
    for r in [baselines.greedy(o, 8)] + [baselines.rnd_b(o, 8, seed=s) for s in range(5)]:
        assert r.solved and r.cost >= opt.cost
        done = set()
        for a in r.sequence:
            assert o(frozenset(done), a)
            done.add(a)


def test_unsolvable_and_bad_input():
    never = lambda relocated, obj: obj < 2  # noqa: E731 - the target can never be reached
    assert not baselines.exact(never, 2).solved
    with pytest.raises(ValueError, match="one entry per obstacle"):
        baselines.exact(never, 2, weights=[1.0])
    with pytest.raises(ValueError, match="oracle"):
        baselines.greedy(None, 2)
    with pytest.raises(ValueError, match="query_budget"):
        baselines.dqn(never, 2, query_budget=0)


@pytest.mark.slow
def test_dqn_runs_within_its_budget():
    sc = synthetic.random_scene(4, 3)
    o = synthetic.SyntheticOracle(sc)
    r = baselines.dqn(o, 4, query_budget=30, config=baselines.DQNConfig(max_episodes=60), seed=0)
    # training stops at the budget; the read-off may add at most one query per object and level
    assert r.mp_queries.unique <= 30 + 5 * 5
    assert r.cost >= baselines.exact(o, 4).cost


def test_quick_section_runs(tmp_path):
    sc = synthetic.random_scene(4, 7)
    md, metrics = benchmark.quick_section(tmp_path, [benchmark.synthetic_problem(sc)], runs=2)
    assert "exact" in md and (tmp_path / "planning_convergence.png").exists()
    assert metrics["problems"][sc.name]["count"]["default"]["optimal_fraction"] == 1.0


def test_plan_cli_writes_its_out_folder(capsys, tmp_path):
    import json

    from jaxclutter.cli import main

    out = tmp_path / "train"
    assert main(["plan", "train", "--scenario", "synthetic-5", "--objective", "weight", "--quick",
                 "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "exact optimum" in text and "MP_q raw" in text
    saved = json.loads((out / "train.json").read_text())
    sc = synthetic.thesis_like_scenes()["synthetic-5"]
    ref = _brute_force(synthetic.SyntheticOracle(sc), 5, sc.weights)
    assert saved["exact"]["cost"] == pytest.approx(ref) and saved["sequence"][-1] == 5
    assert saved["MP_q_unique"] > 0 and saved["config"]["max_episodes"] == 500 and "machine" in saved
    assert (out / saved["figure"]).stat().st_size > 10_000
    assert (out / "report.html").exists() and "train.png" in (out / "report.md").read_text()
    assert main(["planning", "train", "--scenario", "no_such_file.json", "--out", str(tmp_path / "x")]) == 2


def test_registry_runs_every_planner_on_any_oracle():
    """Each registered planner answers a synthetic scene with a feasible sequence no cheaper than the
    brute-force optimum; "exact" and "auto" reach it."""
    from jaxclutter.planning import TASK_PLANNERS, task_planner
    from jaxclutter.planning.planners import AUTO

    assert {"exact", "qtree", "qtree_thesis", "greedy", "rnd_b", "auto"} <= set(TASK_PLANNERS)
    assert TASK_PLANNERS["auto"] is TASK_PLANNERS[AUTO]
    sc = synthetic.random_scene(5, 41)
    o = synthetic.SyntheticOracle(sc)
    for weights in (None, sc.weights):
        ref = _brute_force(o, 5, weights)
        for name, planner in TASK_PLANNERS.items():
            r = planner(o, 5, weights=weights, seed=1)
            assert r.sequence[-1] == 5 and r.cost >= ref - 1e-9 and r.mp_queries.unique > 0, name
            done = set()
            for a in r.sequence:
                assert o(frozenset(done), a), name
                done.add(a)
            if name in ("exact", "auto"):
                assert r.cost == pytest.approx(ref)
    with pytest.raises(ValueError, match="unknown task planner"):
        task_planner("no_such_planner")
