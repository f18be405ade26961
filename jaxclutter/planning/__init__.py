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
  monotonicity counted; :mod:`collision_check`: the oracle's collision checkers (:class:`MujocoChecker`,
  :class:`MjxChecker`).
* :mod:`screen`: a learned checker of chapter 4 screening the oracle's candidate grasps
  (:class:`LearnedScreen`, ``feasibility_oracle(scene, screen=...)``); imported on first access, since
  it needs the collision package's ray casting.
* the chapter: :class:`PlanningConfig` (``quick()``) and :mod:`experiment` (``run``, ``reproduce``,
  ``train_one`` of ``jaxclutter planning train``).
"""

import importlib

from jaxclutter.planning import (baselines, benchmark, bounds, collision_check, experiment, generator, monotonicity,
                                 planners, qtree, search, synthetic)
from jaxclutter.planning.collision_check import MjxChecker, MujocoChecker
from jaxclutter.planning.experiment import PlanningConfig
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
    "collision_check", "MujocoChecker", "MjxChecker",
    # task planners and their results
    "TASK_PLANNERS", "task_planner", "planners", "qtree", "baselines", "benchmark", "synthetic",
    "QTreeConfig", "QTreeResult", "PlanResult", "DQNConfig",
    "search", "astar", "SearchConfig", "SearchResult", "bounds", "GeometricBounds",
    "SyntheticScene", "SyntheticOracle",
    # the chapter
    "PlanningConfig", "experiment",
    # the learned screen (imported on first access)
    "screen", "LearnedScreen", "ShelfDepth",
]

_LAZY = {"screen": None, "LearnedScreen": "screen", "ShelfDepth": "screen"}


def __getattr__(name):
    """Imports :mod:`.screen` (and its names) on first access (PEP 562)."""
    if name not in _LAZY:
        raise AttributeError(f"module 'jaxclutter.planning' has no attribute {name!r}")
    module = importlib.import_module(f"jaxclutter.planning.{_LAZY[name] or name}")
    return module if _LAZY[name] is None else getattr(module, name)


def __dir__():
    return sorted(set(globals()) | set(__all__))
