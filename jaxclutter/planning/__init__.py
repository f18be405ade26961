"""Clutter planning (thesis ch. 3): shelf scenes, the motion-planner feasibility oracle, task planners.

* :class:`Scene` / :class:`Shelf`: scenario files (``data/scenarios``), checks, random scenes;
  :func:`load_scenario` takes a bundled name or a JSON path.
* :func:`solve`: a complete relocation plan (sequence, places, timed motions within the arm's limits,
  MuJoCo checks, an independent re-simulation, reasons when there is none); :func:`solve_and_write`
  also writes ``plan.json``, ``plan.md``, pictures and an animation.
* :func:`feasibility_oracle`: ``oracle(relocated, obj) -> bool`` with ``stats``, ``many``, ``plan``
  (the motion planner of Fig. 3.2; collision checks by CPU MuJoCo or batched MJX).
* Task planners: :data:`TASK_PLANNERS` (every planner as ``planner(oracle, n_obstacles, *,
  weights=None, seed=0) -> result``, by name; "auto" is the one ``solve`` uses), :mod:`qtree` (the thesis's Q-Tree, Algorithm 3.1), :mod:`baselines` (exact search,
  greedy, RND_b, DQN), :mod:`search` (lazy A* with the geometric bounds of :mod:`bounds`: the
  exact optimum with fewer motion-planner queries), :mod:`synthetic` (instant geometric stand-in
  oracles), :mod:`benchmark` (Tables 3.1-3.6 as code).
* :mod:`generator`: seeded packed shelves of 20-30 objects; :mod:`monotonicity`: the oracle's
  monotonicity counted.
"""

from jaxclutter.planning import baselines, benchmark, bounds, generator, monotonicity, planners, qtree, search, synthetic
from jaxclutter.planning.bounds import GeometricBounds
from jaxclutter.planning.generator import GeneratorConfig, generate_scene
from jaxclutter.planning.baselines import DQNConfig, PlanResult
from jaxclutter.planning.oracle import (G_O, G_T, G_U, FeasibilityOracle, Reach, feasibility_oracle,
                                        random_scene, solvable)
from jaxclutter.planning.planners import TASK_PLANNERS, task_planner
from jaxclutter.planning.qtree import QTreeConfig, QTreeResult
from jaxclutter.planning.search import SearchConfig, SearchResult, astar
from jaxclutter.planning.scene import (PlaceArea, Scene, Shelf, load_scenario, object_name, place_spots, sample_scene,
                                       scenario_names)
from jaxclutter.planning.solve import Plan, PlanStep, SolveConfig, solve, solve_and_write
from jaxclutter.planning.synthetic import SyntheticOracle, SyntheticScene

__all__ = [
    # scenes
    "Scene", "Shelf", "PlaceArea", "place_spots", "load_scenario", "scenario_names", "sample_scene", "random_scene",
    "object_name", "generator", "generate_scene", "GeneratorConfig",
    # complete relocation plans
    "solve", "solve_and_write", "Plan", "PlanStep", "SolveConfig",
    # the motion-planner oracle
    "feasibility_oracle", "FeasibilityOracle", "Reach", "solvable", "G_U", "G_O", "G_T", "monotonicity",
    # task planners and their results
    "TASK_PLANNERS", "task_planner", "planners", "qtree", "baselines", "benchmark", "synthetic",
    "QTreeConfig", "QTreeResult", "PlanResult", "DQNConfig",
    "search", "astar", "SearchConfig", "SearchResult", "bounds", "GeometricBounds",
    "SyntheticScene", "SyntheticOracle",
]
