"""Optimal task planning with fewer motion-planner queries: lazy A* over relocated sets.

The exact lazy search (:func:`~jaxclutter.planning.baselines.exact`) is Dijkstra over relocated
sets: it asks the oracle about every state cheaper than the optimum. :func:`astar` finds the same
optimum (Eq. 3.17, either objective) and proves it, asking the motion planner less, with three
things that need no motion planning:

* a **necessary condition** (:meth:`GeometricBounds.necessary`, the oracle's own early-rejection
  geometry as bit masks): an edge (S, o) it rejects is unfeasible without a query, and the target is
  asked only where it passes;
* an **admissible, consistent lower bound** h(S) on the cost still to pay
  (:mod:`~jaxclutter.planning.bounds`): ``"corridor"`` is the least cost of obstacles whose removal
  lets the palm reach a grasp of the target (:meth:`GeometricBounds.lower_bound`); ``"relaxed"``
  (default) is the exact optimum of the *relaxed* problem in which every edge that passes the
  necessary condition is feasible, found by a small A* of its own with the corridor bound (a sequence
  the oracle accepts passes the necessary condition at each step, so the relaxed optimum from S is at
  most the true one; along an edge S -> S + {o} that the oracle accepts, o is also a relaxed edge, so
  h(S) <= cost(o) + h(S + {o}): consistent). The search pops states by f = g + h, so it closes only
  states with f below the optimum (and some with f equal to it), where Dijkstra closes all with g
  below it;
* **monotone inference** (``infer=True``, Assumption 2: relocated objects leave the clutter): an
  answer known feasible for (S, o) holds for every superset of S, an answer known unfeasible for every
  subset, so those are not asked. The oracle of :func:`~jaxclutter.planning.feasibility_oracle` with
  its default ``monotone=True`` gives the same answers (a plan of a subset stays collision-free), so
  inferring them changes no answer it would have given. The edges of the sequence found are then
  asked (those inferred), so the oracle confirms every step and has a plan for it; if one of them is
  unfeasible after all (an oracle that is not monotone, e.g. one that vetoes answers), the search
  runs again without inference, keeping what was asked.

Ties of f are broken towards deeper states (closer to a plan), then by an estimate of feasibility
(``order``): ``"geometric"`` prefers edges whose object has more grasps that pass the necessary test
and whose straight approach from the staging pose is free for the hand (the RRT's first try), so the
motion planner is asked first where it is likely to confirm; ``"index"`` keeps the lowest index.

Batches (``batch > 1``): the search pops up to ``batch`` unverified entries of the lowest f and sends
them to ``oracle.many`` in one call (one vectorised STPIK call and, with the MJX checker, one batched
collision call); a batch may ask about entries that a one-at-a-time search would not have needed.

An oracle without the planner's geometry (a synthetic one, a plain function) gets no necessary
condition and h = 0: the search is then the exact lazy search with monotone inference.
"""

from __future__ import annotations

import dataclasses
import heapq
import math
import time
from typing import Callable, Sequence

from jaxclutter.planning.qtree import MPQueries, check_n_obstacles, check_weights, sequence_cost

HEURISTICS = ("none", "corridor", "relaxed")
ORDERS = ("index", "geometric")
COST_TOL = 1e-9
"""Two costs closer than this are equal (weights carry two decimals)."""


@dataclasses.dataclass(frozen=True)
class SearchConfig:
    """Settings of :func:`astar` (checked when built; a bad value raises a ValueError naming the field).

    Attributes:
      heuristic: "relaxed" (default), "corridor" or "none" (see the module docstring).
      infer: monotone inference of answers from subsets / supersets (Assumption 2).
      order: tie-break among equal f: "geometric" (estimated feasibility) or "index".
      batch: unverified entries of equal f verified in one ``oracle.many`` call (1: one at a time).
      max_queries: give up (unsolved, not proven) after this many unique oracle queries (None: never).
      time_limit_s: give up after this many seconds (None: never).
    """

    heuristic: str = "relaxed"
    infer: bool = True
    order: str = "geometric"
    batch: int = 1
    max_queries: int | None = None
    time_limit_s: float | None = None

    def __post_init__(self) -> None:
        if self.heuristic not in HEURISTICS:
            raise ValueError(f"heuristic must be one of {HEURISTICS}, got {self.heuristic!r}")
        if self.order not in ORDERS:
            raise ValueError(f"order must be one of {ORDERS}, got {self.order!r}")
        if not isinstance(self.infer, bool):
            raise ValueError(f"infer must be a bool, got {self.infer!r}")
        if isinstance(self.batch, bool) or not isinstance(self.batch, int) or self.batch < 1:
            raise ValueError(f"batch must be an int >= 1, got {self.batch!r}")
        if self.max_queries is not None and (isinstance(self.max_queries, bool) or not isinstance(self.max_queries, int)
                                             or self.max_queries < 1):
            raise ValueError(f"max_queries must be an int >= 1 or None, got {self.max_queries!r}")
        if self.time_limit_s is not None and not (isinstance(self.time_limit_s, (int, float)) and self.time_limit_s > 0):
            raise ValueError(f"time_limit_s must be a number > 0 or None, got {self.time_limit_s!r}")


@dataclasses.dataclass(frozen=True)
class SearchResult:
    """What :func:`astar` returns (the registry's result: ``sequence``, ``cost``, ``mp_queries``).

    Attributes:
      sequence: obstacles in relocation order, then the target (empty when unsolved).
      cost: Eq. (3.17) total weight, or the number of relocations when unweighted (inf if unsolved).
      solved: whether a sequence was found.
      optimal: whether the search finished and so proved ``cost`` optimal (False when a limit stopped it).
      lower_bound: h at the empty set, an admissible lower bound of the optimum; when a limit stops the
        search, the least f still open (also a lower bound).
      mp_queries: oracle queries (raw: answers used, unique: distinct (set, object) pairs asked).
      inferred: answers taken from a subset's or superset's known answer instead of the oracle.
      rejected: edges rejected by the necessary condition (never asked).
      expanded: states closed.
      batches: ``oracle.many`` calls (batch > 1) or single queries.
      bound_time_s: seconds spent in the necessary condition and the lower bounds (building them
        included when ``bounds`` was not given).
    """

    sequence: tuple[int, ...]
    cost: float
    solved: bool
    optimal: bool
    lower_bound: float
    mp_queries: MPQueries
    inferred: int
    rejected: int
    expanded: int
    batches: int
    bound_time_s: float


class _Answers:
    """The oracle's answers by (set mask, object), with monotone inference and batched asking."""

    def __init__(self, oracle: Callable, n_objects: int, infer: bool):
        self.oracle, self.n, self.infer = oracle, n_objects, infer
        self.memo: dict[tuple[int, int], bool] = {}
        self.yes: list[list[int]] = [[] for _ in range(n_objects)]  # minimal known-feasible masks per object
        self.no: list[list[int]] = [[] for _ in range(n_objects)]  # maximal known-unfeasible masks
        self.raw = self.inferred = self.calls = 0

    def known(self, mask: int, obj: int) -> bool | None:
        ans = self.memo.get((mask, obj))
        if ans is not None or not self.infer:
            return ans
        if any(f & ~mask == 0 for f in self.yes[obj]):
            return True
        if any(mask & ~u == 0 for u in self.no[obj]):
            return False
        return None

    def _store(self, mask: int, obj: int, ans: bool) -> None:
        self.memo[(mask, obj)] = ans
        if ans:
            self.yes[obj] = [f for f in self.yes[obj] if mask & ~f != 0] + [mask]
        else:
            self.no[obj] = [u for u in self.no[obj] if u & ~mask != 0] + [mask]

    def _set(self, mask: int) -> frozenset[int]:
        return frozenset(i for i in range(self.n) if mask >> i & 1)

    def ask(self, pairs: list[tuple[int, int]], fresh: bool = False) -> list[bool]:
        """Answers of (mask, obj) pairs: known or inferred ones from memory, the rest in one batch
        (``fresh``: only answers the oracle gave for that very pair count as known)."""
        self.raw += len(pairs)
        out: list[bool | None] = []
        todo: list[tuple[int, int]] = []
        for m, o in pairs:
            k = self.memo.get((m, o)) if fresh else self.known(m, o)
            if k is not None and (m, o) not in self.memo:
                self.inferred += 1
            out.append(k)
            if k is None and (m, o) not in todo:
                todo.append((m, o))
        if todo:
            self.calls += 1
            batch = getattr(self.oracle, "many", None)
            if batch is not None and len(todo) > 1:
                ans = [bool(a) for a in batch([(self._set(m), o) for m, o in todo])]
            else:
                ans = [bool(self.oracle(self._set(m), o)) for m, o in todo]
            for (m, o), a in zip(todo, ans):
                self._store(m, o, a)
        return [self.memo[(m, o)] if k is None else k for (m, o), k in zip(pairs, out)]

    def queries(self) -> MPQueries:
        return MPQueries(raw=self.raw, unique=len(self.memo))


def geometric_bounds(oracle):
    """The :class:`~jaxclutter.planning.bounds.GeometricBounds` of a motion-planner oracle (an object
    with a ``planner`` attribute holding a :class:`~jaxclutter.planning.oracle.Planner`, or a wrapper
    of one as ``.oracle`` that turns some answers infeasible), else None."""
    from jaxclutter.planning.bounds import GeometricBounds
    from jaxclutter.planning.oracle import Planner

    for _ in range(8):  # look through wrappers that hold the oracle as ``.oracle`` (they can only veto:
        planner = getattr(oracle, "planner", None)  # the necessary condition and the bounds still hold)
        if isinstance(planner, Planner):
            return GeometricBounds(planner)
        oracle = getattr(oracle, "oracle", None)
        if oracle is None:
            break
    return None


class _Relaxed:
    """h(S): the relaxed problem's optimum (every edge passing the necessary condition is feasible),
    by A* with the corridor bound; cached per set. The relaxed problem's own state values are cached
    too (a relaxed state's exact cost-to-go, once its search finishes, is stored for later calls)."""

    def __init__(self, bounds, cost: list[float], n: int, kind: str):
        self.b, self.cost, self.n, self.kind = bounds, cost, n, kind
        self.corridor: dict[int, float] = {}
        self.exact: dict[int, float] = {}
        self.nec: dict[tuple[int, int], bool] = {}
        self.w = None if all(c == 1.0 for c in cost) else cost

    def necessary(self, mask: int, obj: int) -> bool:
        k = (mask, obj)
        v = self.nec.get(k)
        if v is None:
            v = self.nec[k] = self.b.necessary(mask, obj)
        return v

    def h_corridor(self, mask: int) -> float:
        """The inner bound: LM-cut of the delete-free task (:meth:`GeometricBounds.lmcut`), cached."""
        v = self.corridor.get(mask)
        if v is None:
            v = self.corridor[mask] = float(self.b.lmcut(mask, self.w))
        return v

    def __call__(self, mask: int) -> float:
        if self.kind == "corridor":
            return self.h_corridor(mask)
        v = self.exact.get(mask)
        if v is None:
            v = self.exact[mask] = self._solve(mask)
        return v

    def _solve(self, root: int) -> float:
        """Relaxed optimum from ``root``: A* on (mask) with h = max(corridor bound, exact value where
        known), evaluated lazily (a child waits in the heap with its parent's h minus the edge's cost,
        a valid lower bound, and gets its own h when popped); states are re-opened when reached
        cheaper, so the mixed h need not be consistent for the first goal to be optimal."""
        n, target = self.n, self.n
        h0 = self.exact.get(root)
        h0 = self.h_corridor(root) if h0 is None else h0
        if math.isinf(h0):
            return math.inf
        heap = [(h0, -0.0, root, True)]  # (f, -g: deeper first among equal f, mask, h evaluated)
        best_g: dict[int, float] = {root: 0.0}
        while heap:
            f, ng, m, evaluated = heapq.heappop(heap)
            g = -ng
            if g > best_g.get(m, math.inf) + COST_TOL:
                continue
            known = self.exact.get(m) if m != root else None
            if not evaluated:
                h = known if known is not None else self.h_corridor(m)
                if math.isinf(h):
                    continue
                if g + h > f + COST_TOL:
                    heapq.heappush(heap, (g + h, ng, m, True))
                    continue
            if known is not None:
                return g + known  # popped with its exact cost-to-go as h: the least f is the optimum
            if self.necessary(m, target):
                return g
            h_m = f - g
            for o in range(n):
                if m >> o & 1 or not self.necessary(m, o):
                    continue
                m2 = m | 1 << o
                g2 = g + self.cost[o]
                if g2 >= best_g.get(m2, math.inf) - COST_TOL:
                    continue
                best_g[m2] = g2
                heapq.heappush(heap, (g2 + max(0.0, h_m - self.cost[o]), -g2, m2, False))
        return math.inf


def relaxed_optimum(bounds, weights: Sequence[float] | None = None, relocated: int = 0) -> float:
    """The relaxed problem's optimum from the set ``relocated`` (bit mask): the least cost (Eq. 3.17)
    of a sequence in which every step passes :meth:`GeometricBounds.necessary` and the target does at
    the end; an admissible lower bound of the true optimum (module docstring); inf if none exists."""
    n = bounds.n_objects - 1
    w = check_weights(weights, n)
    return _Relaxed(bounds, [1.0] * n if w is None else list(w), n, "relaxed")(relocated)


def astar(oracle: Callable[[frozenset, int], bool], n_obstacles: int, *, weights: Sequence[float] | None = None,
          seed: int = 0, config: SearchConfig = SearchConfig(), bounds=None, _answers=None) -> SearchResult:
    """Optimal relocation sequence by lazy A* over relocated sets (module docstring).

    Args:
      oracle: feasibility ``oracle(relocated, obj) -> bool`` (``oracle.many`` used for batches).
      n_obstacles: N_o.
      weights: phi_i [kg] per obstacle (Eq. 3.17), or None (cost 1 each).
      seed: unused (the search is deterministic); the registry's signature.
      config: :class:`SearchConfig`.
      bounds: a :class:`~jaxclutter.planning.bounds.GeometricBounds` (default: built from
        ``oracle.planner`` when there is one; None and no planner: no geometry).

    Returns:
      :class:`SearchResult` (``optimal`` when the search finished).
    """
    n = check_n_obstacles(n_obstacles)
    w = check_weights(weights, n)
    if not callable(oracle):
        raise ValueError(f"oracle must be callable (relocated, obj) -> bool, got {type(oracle).__name__}")
    if not isinstance(config, SearchConfig):
        raise ValueError(f"config must be a SearchConfig, got {type(config).__name__}")
    t_start = time.perf_counter()
    cost_of = [1.0] * n if w is None else list(w)
    target = n
    t_b = time.perf_counter()
    geo = geometric_bounds(oracle) if bounds is None else bounds
    if geo is not None and geo.n_objects != n + 1:
        raise ValueError(f"bounds are for {geo.n_objects - 1} obstacles, the search for {n}")
    use_h = geo is not None and config.heuristic != "none"
    rel = _Relaxed(geo, cost_of, n, config.heuristic) if geo is not None else None
    bound_time = time.perf_counter() - t_b
    answers = _Answers(oracle, n + 1, config.infer) if _answers is None else _answers
    rejected = 0

    def nec(mask: int, obj: int) -> bool:
        return True if rel is None else rel.necessary(mask, obj)

    def h(mask: int) -> float:
        return rel(mask) if use_h else 0.0

    def score(mask: int, obj: int) -> float:
        """Estimated feasibility of edge (mask, obj): higher first (geometric order)."""
        if config.order == "index" or geo is None:
            return 0.0
        present = geo.all & ~mask & ~(1 << obj)
        free = sum(1 for conflict, _ in geo.grasps[obj] if not conflict & present)
        return free

    t_b = time.perf_counter()
    h_root = h(0)
    bound_time += time.perf_counter() - t_b
    if math.isinf(h_root):
        return SearchResult((), math.inf, False, True, math.inf, answers.queries(), 0, 0, 0, 0,
                            bound_time)
    # heap entries: (f, -g, -score, tie, mask, frm, action); action -1: the root; frm = mask, action =
    # target: the goal edge of state mask (g = g(mask), f = g)
    GOAL = -2
    heap: list[tuple] = [(h_root, -0.0, 0.0, 0, 0, -1, -1)]
    tie = 1
    parent: dict[int, tuple[int, int]] = {}
    gval: dict[int, float] = {}
    closed: set[int] = set()
    expanded = 0
    limit_hit = False

    def over_limit() -> bool:
        if config.max_queries is not None and len(answers.memo) >= config.max_queries:
            return True
        return config.time_limit_s is not None and time.perf_counter() - t_start > config.time_limit_s

    while heap:
        if over_limit():
            limit_hit = True
            break
        # pop the next entry; gather a batch of unverified entries of the same f
        entry = heapq.heappop(heap)
        group = [entry]
        if config.batch > 1:
            while heap and len(group) < config.batch and heap[0][0] <= entry[0] + COST_TOL:
                group.append(heapq.heappop(heap))
        pending = []
        for e in group:
            _, _, _, _, mask, frm, a = e
            if a == -1:
                continue
            if a == GOAL:
                pending.append((frm, target))
            elif mask not in closed:
                pending.append((frm, a))
        if pending and config.batch > 1:
            answers.ask([p for p in pending if answers.known(*p) is None])
        # process in heap order; entries not used now go back
        done = None
        for k, e in enumerate(group):
            f, ng, _, _, mask, frm, a = e
            if a == GOAL:
                if answers.ask([(frm, target)])[0]:
                    done = frm
                    break
                continue
            if mask in closed:
                continue
            if a >= 0 and not answers.ask([(frm, a)])[0]:
                continue
            closed.add(mask)
            g = -ng
            gval[mask] = g
            if a >= 0:
                parent[mask] = (frm, a)
            expanded += 1
            t_b = time.perf_counter()
            if nec(mask, target) and answers.known(mask, target) is not False:
                heapq.heappush(heap, (g, -g, -math.inf, tie, mask, mask, GOAL))
                tie += 1
            for o in range(n):
                if mask >> o & 1:
                    continue
                m2 = mask | 1 << o
                if m2 in closed:
                    continue
                if not nec(mask, o):
                    rejected += 1
                    continue
                if answers.known(mask, o) is False:
                    continue
                g2 = g + cost_of[o]
                h2 = h(m2)
                if math.isinf(h2):
                    continue
                heapq.heappush(heap, (g2 + h2, -g2, -score(mask, o), tie, m2, mask, o))
                tie += 1
            bound_time += time.perf_counter() - t_b
            if config.batch > 1 and k + 1 < len(group):
                for e2 in group[k + 1:]:
                    heapq.heappush(heap, e2)  # children may now come before them
                break
        if done is not None:
            seq: list[int] = []
            edges = [(done, target)]
            m = done
            while m:
                m, a = parent[m]
                seq.append(a)
                edges.append((m, a))
            seq = seq[::-1] + [target]
            # confirm the inferred edges of the sequence with the oracle itself
            unasked = [e for e in edges if e not in answers.memo]
            if unasked and not all(answers.ask(unasked, fresh=True)):
                if _answers is not None:  # already without inference: cannot happen (all edges asked)
                    raise RuntimeError("an edge asked without inference was found unfeasible")
                answers.infer = False  # the oracle is not monotone: search again without inference
                again = astar(oracle, n_obstacles, weights=weights, config=dataclasses.replace(config, infer=False),
                              bounds=geo if geo is not None else bounds, _answers=answers)
                return dataclasses.replace(again, bound_time_s=again.bound_time_s + bound_time, rejected=again.rejected + rejected,
                                           expanded=again.expanded + expanded)
            return SearchResult(tuple(seq), sequence_cost(seq, n, w), True, True, h_root, answers.queries(),
                                answers.inferred, rejected, expanded, answers.calls,
                                bound_time)
    lb = heap[0][0] if (limit_hit and heap) else (h_root if limit_hit else math.inf)
    return SearchResult((), math.inf, False, not limit_hit, lb, answers.queries(), answers.inferred, rejected,
                        expanded, answers.calls, bound_time)
