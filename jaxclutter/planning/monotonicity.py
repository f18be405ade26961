"""Monotonicity of a feasibility oracle, measured (thesis Assumption 2).

Relocated objects leave the clutter, so removing one more obstacle can only free space: an object
that can be reached once the set S is relocated should stay reachable once S + {j} is. The exact
search over relocated sets and the Q-Tree's caches rely on it. A sampling motion planner need not be
monotone: its random paths depend on the obstacles present, so a path found with j present may be
replaced by a worse one without it. This module counts such *violations*::

    oracle(S, obj) is True  and  oracle(S | {j}, obj) is False

over random triples (S, j, obj), for an oracle WITHOUT the plan-reuse repair
(``feasibility_oracle(scene, monotone=False)``; with the repair a violation cannot be observed).

Two samplings of the triples; only triples whose base query (S, obj) is feasible can violate, and only
they count as tested pairs:

* :func:`random_pairs` ("uniform"): obj uniform over the objects, |S| uniform in 0..max_size (default
  N_o - 1), S uniform among the subsets of that size of the other objects;
* :func:`pairs_from` ("search"): the base queries a task planner actually asked (e.g. every query of
  the exact search), the states where a violation changes a plan.

In both, j is uniform among the objects outside S + {obj}.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Callable, Iterable

import numpy as np


@dataclasses.dataclass(frozen=True)
class Violation:
    """One observed violation: ``obj`` is feasible after ``relocated``, unfeasible after also ``extra``."""

    obj: int
    relocated: tuple[int, ...]
    extra: int


def is_violation(oracle: Callable[[frozenset, int], bool], relocated: Iterable[int], extra: int, obj: int) -> bool:
    """Whether (relocated, extra, obj) violates monotonicity: oracle(S, obj) and not oracle(S + {extra}, obj).

    Raises:
      ValueError: ``extra`` is ``obj`` or already in ``relocated`` (the pair would not grow S).
    """
    rel = frozenset(int(i) for i in relocated)
    if extra == obj or extra in rel:
        raise ValueError(f"extra must be an object outside relocated {sorted(rel)} and other than obj {obj}, "
                         f"got {extra}")
    return bool(oracle(rel, obj)) and not bool(oracle(rel | {int(extra)}, obj))


def random_pairs(oracle: Callable[[frozenset, int], bool], n_objects: int, n_pairs: int, rng: np.random.Generator,
                 *, max_draws: int | None = None, max_size: int | None = None) -> dict:
    """Counts violations over ``n_pairs`` random triples whose base query is feasible (module docstring).

    Args:
      oracle: ``oracle(relocated, obj) -> bool`` (any callable; objects 0..n_objects-1).
      n_objects: N_o + 1 (obstacles and the target).
      n_pairs: tested pairs wanted (base query feasible).
      rng: NumPy generator (the draws).
      max_draws: base queries allowed (default 20 n_pairs); fewer pairs are reported if they run out.
      max_size: largest |S| drawn (default N_o - 1, so one object is left for j).

    Returns:
      dict with ``pairs`` (tested), ``draws`` (base queries drawn), ``violations`` (count),
      ``rate`` (violations / pairs), ``rate_upper95`` (one-sided 95 % upper bound of the rate, exact
      binomial) and ``examples`` (every violation as {obj, relocated, extra}).
    """
    if isinstance(n_objects, bool) or not isinstance(n_objects, int) or n_objects < 2:
        raise ValueError(f"n_objects must be an int >= 2, got {n_objects!r}")
    if isinstance(n_pairs, bool) or not isinstance(n_pairs, int) or n_pairs < 1:
        raise ValueError(f"n_pairs must be an int >= 1, got {n_pairs!r}")
    max_draws = 20 * n_pairs if max_draws is None else max_draws
    top = n_objects - 2 if max_size is None else max_size
    if isinstance(top, bool) or not isinstance(top, int) or not 0 <= top <= n_objects - 2:
        raise ValueError(f"max_size must be an int in [0, {n_objects - 2}], got {max_size!r}")
    pairs = draws = 0
    found: list[Violation] = []
    while pairs < n_pairs and draws < max_draws:
        draws += 1
        obj = int(rng.integers(n_objects))
        others = np.array([i for i in range(n_objects) if i != obj])
        size = int(rng.integers(0, top + 1))
        rel = frozenset(int(i) for i in rng.choice(others, size, replace=False))
        if not oracle(rel, obj):
            continue
        pairs += 1
        extra = int(rng.choice([i for i in others if i not in rel]))
        if not oracle(rel | {extra}, obj):
            found.append(Violation(obj, tuple(sorted(rel)), extra))
    return _summary(pairs, draws, found)


def pairs_from(oracle: Callable[[frozenset, int], bool], n_objects: int, base: Iterable[tuple[Iterable[int], int]],
               rng: np.random.Generator, *, n_pairs: int | None = None) -> dict:
    """Counts violations over given base queries (e.g. those a planner asked): each feasible (S, obj)
    with |S| < N_o gets one j drawn uniformly outside S + {obj}; at most ``n_pairs`` of them (drawn
    uniformly without replacement; None: all). Returns the dict of :func:`random_pairs`."""
    if isinstance(n_objects, bool) or not isinstance(n_objects, int) or n_objects < 2:
        raise ValueError(f"n_objects must be an int >= 2, got {n_objects!r}")
    base = list(dict.fromkeys((frozenset(int(i) for i in r), int(o)) for r, o in base))
    base = [(r, o) for r, o in base if len(r) < n_objects - 1 and oracle(r, o)]
    if n_pairs is not None and n_pairs < len(base):
        base = [base[k] for k in sorted(rng.choice(len(base), n_pairs, replace=False))]
    found: list[Violation] = []
    for rel, obj in base:
        extra = int(rng.choice([i for i in range(n_objects) if i != obj and i not in rel]))
        if not oracle(rel | {extra}, obj):
            found.append(Violation(obj, tuple(sorted(rel)), extra))
    return _summary(len(base), len(base), found)


def _summary(pairs: int, draws: int, found: list[Violation]) -> dict:
    return {"pairs": pairs, "draws": draws, "violations": len(found),
            "rate": len(found) / pairs if pairs else math.nan,
            "rate_upper95": rate_upper_bound(len(found), pairs),
            "examples": [dataclasses.asdict(v) for v in found]}


def rate_upper_bound(k: int, n: int, confidence: float = 0.95) -> float:
    """One-sided upper confidence bound of a binomial rate (Clopper-Pearson) after k events in n trials."""
    if n <= 0:
        return math.nan
    if k >= n:
        return 1.0
    from scipy.stats import beta

    return float(beta.ppf(confidence, k + 1, n - k))
