"""The task-planner registry: every task planner under one signature, by name.

A task planner answers "which obstacles, in which order, before the target" from a feasibility oracle::

    planner(oracle, n_obstacles, *, weights=None, seed=0) -> result

with ``result.sequence`` (obstacle indices in relocation order, then the target ``n_obstacles``;
without it when unsolved), ``result.cost`` (Eq. 3.17: total weight [kg] with ``weights``, else the
number of relocations; ``math.inf`` when unsolved) and ``result.mp_queries.unique`` (distinct
(relocated set, object) oracle queries). Any planner runs on any oracle (the motion planner of
:func:`~jaxclutter.planning.feasibility_oracle`, a synthetic one, a plain function).

:data:`TASK_PLANNERS` holds them by name; ``"auto"`` is the one :func:`jaxclutter.planning.solve`
uses, :data:`AUTO` says which it is. It is the bounded lazy A* (:mod:`~jaxclutter.planning.search`):
it proves the same optimum as the exact lazy search and, on the bundled and generated 10-30-object
shelves (``experiments/planning_scale.py``), asks the motion planner several times less, in less
wall time, for both objectives; on an oracle without the planner's geometry it is the lazy exact
search with monotone inference.
"""

from __future__ import annotations

from typing import Any, Callable, Sequence

from jaxclutter.planning import baselines, qtree, search

TaskPlanner = Callable[..., Any]
"""``planner(oracle, n_obstacles, *, weights=None, seed=0) -> result`` (see the module docstring)."""


def exact(oracle, n_obstacles: int, *, weights: Sequence[float] | None = None, seed: int = 0) -> baselines.PlanResult:
    """The exact lazy search over relocated sets (:func:`baselines.exact`; deterministic, ``seed`` unused)."""
    return baselines.exact(oracle, n_obstacles, weights=weights)


def qtree_fixed(oracle, n_obstacles: int, *, weights: Sequence[float] | None = None, seed: int = 0) -> qtree.QTreeResult:
    """The Q-Tree with this project's fixed method (:class:`qtree.QTreeConfig` defaults)."""
    return qtree.train(oracle, n_obstacles, qtree.QTreeConfig(), weights=weights, seed=seed)


def qtree_thesis(oracle, n_obstacles: int, *, weights: Sequence[float] | None = None, seed: int = 0) -> qtree.QTreeResult:
    """The Q-Tree with the thesis's method settings (:meth:`qtree.QTreeConfig.thesis`)."""
    return qtree.train(oracle, n_obstacles, qtree.QTreeConfig.thesis(), weights=weights, seed=seed)


def greedy(oracle, n_obstacles: int, *, weights: Sequence[float] | None = None, seed: int = 0) -> baselines.PlanResult:
    """One-step look-ahead greedy (:func:`baselines.greedy`; deterministic, ``seed`` unused)."""
    return baselines.greedy(oracle, n_obstacles, weights=weights)


def rnd_b(oracle, n_obstacles: int, *, weights: Sequence[float] | None = None, seed: int = 0) -> baselines.PlanResult:
    """RND_b, random search without learning (:func:`baselines.rnd_b`)."""
    return baselines.rnd_b(oracle, n_obstacles, weights=weights, seed=seed)


def bounded(oracle, n_obstacles: int, *, weights: Sequence[float] | None = None, seed: int = 0) -> search.SearchResult:
    """Lazy A* with the oracle's geometric bounds and monotone inference (:func:`search.astar`, default
    :class:`search.SearchConfig`; deterministic, ``seed`` unused): the exact optimum, proven."""
    return search.astar(oracle, n_obstacles, weights=weights, config=search.SearchConfig())


def bounded_batch(oracle, n_obstacles: int, *, weights: Sequence[float] | None = None, seed: int = 0) -> search.SearchResult:
    """:func:`bounded` verifying up to 8 entries of equal f in one ``oracle.many`` call (for the MJX checker)."""
    return search.astar(oracle, n_obstacles, weights=weights, config=search.SearchConfig(batch=8))


AUTO = "bounded"
"""The registered planner that ``"auto"`` stands for."""

TASK_PLANNERS: dict[str, TaskPlanner] = {
    "exact": exact,
    "qtree": qtree_fixed,
    "qtree_thesis": qtree_thesis,
    "greedy": greedy,
    "rnd_b": rnd_b,
    "bounded": bounded,
    "bounded_batch": bounded_batch,
}
TASK_PLANNERS["auto"] = TASK_PLANNERS[AUTO]


def task_planner(name: str) -> TaskPlanner:
    """The registered planner ``name`` ("auto" resolves to :data:`AUTO`); ValueError lists the names."""
    if not isinstance(name, str) or name not in TASK_PLANNERS:
        raise ValueError(f"unknown task planner {name!r}; registered: {sorted(TASK_PLANNERS)}")
    return TASK_PLANNERS[name]


def resolve(name: str) -> str:
    """The registered name that ``name`` runs ("auto" -> :data:`AUTO`), checked like :func:`task_planner`."""
    task_planner(name)
    return AUTO if name == "auto" else name
