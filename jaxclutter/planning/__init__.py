"""Clutter planning (thesis ch. 3): Q-Tree task planner, baselines and synthetic oracles."""
