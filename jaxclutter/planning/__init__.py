"""Shelf-clutter scenes and the motion-planner feasibility oracle of thesis ch. 3.1 (Fig. 3.2).

* :class:`Scene` / :class:`Shelf`: scenario files (``data/scenarios``), checks, random scenes.
* :func:`feasibility_oracle`: ``oracle(relocated, obj) -> bool`` with ``stats``, ``many``, ``plan``,
  backends "mujoco" (CPU) and "mjx" (batched).
"""

from jaxclutter.planning.oracle import (G_O, G_T, G_U, FeasibilityOracle, Plan, feasibility_oracle,
                                        random_scene, solvable)
from jaxclutter.planning.scene import Scene, Shelf, load_scenario, object_name, sample_scene, scenario_names

__all__ = [
    "Scene", "Shelf", "load_scenario", "scenario_names", "sample_scene", "random_scene", "object_name",
    "feasibility_oracle", "FeasibilityOracle", "Plan", "solvable", "G_U", "G_O", "G_T",
]
