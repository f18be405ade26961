"""Necessary conditions and admissible lower bounds of the motion-planner oracle, with no motion planning.

:class:`GeometricBounds` reads the geometry of the early rejection of
:class:`~jaxclutter.planning.oracle.Planner` (the first step of every query) and answers two questions
from bit masks in about a millisecond, where a query costs tens of milliseconds or more:

* :meth:`GeometricBounds.necessary` ``(relocated, obj)``: False only where the oracle's answer is
  False. The oracle plans a query only through the object's *candidate* grasps
  (:meth:`Planner.candidates`, filtered by :meth:`Planner.reachable_grasps`): a side grasp whose hand
  (palm, fingers and wrist in the grasp plane) clears every present bottle and the walls at the
  pre-grasp, along the straight approach and at the grasp, and whose palm disc can be pushed from in
  front of the shelf to the pre-grasp (a flood fill over a grid); a top grasp whose fingers clear the
  bottles on the way down. Each of these tests is separable over the bottles (a pose is free iff it
  is free of the walls and of each present bottle alone), so every grasp has a fixed *conflict set*
  (the bottles that must be gone) and every grid cell a fixed *cover set* (the bottles whose inflated
  disc covers it). ``necessary`` evaluates the same tests from those sets and equals
  ``bool(candidates)`` exactly (tested), so "necessary is False => the oracle says False".
* :meth:`GeometricBounds.lower_bound` ``(relocated, cost)``: the least cost (Eq. 3.17: the number or
  total weight of obstacles) of a set T of present obstacles whose removal makes ``necessary(relocated
  + T, target)`` True, found exactly by a label-setting search over the grid's regions (a path of the
  palm from the front collects the cover sets of the cells it crosses; a grasp adds its conflict set).

Admissibility: let S + T be any sequence that the oracle accepts, ending with the target. Its last
query (S + T, target) is feasible, so ``necessary(S + T, target)`` holds, so T is one of the sets
over which ``lower_bound(S)`` minimises: ``lower_bound(S) <= cost(T)``. It is also consistent along
every edge S -> S + {o} of the search: a removal set T for S + {o} gives T + {o} for S, so
``lower_bound(S) <= cost(o) + lower_bound(S + {o})``; an A* search with it closes states in order and
its first goal is optimal. Nothing here assumes the oracle is monotone: the bound uses only the
oracle's own rejection test (which is monotone: fewer bottles, fewer conflicts, more free cells).
It ignores that the obstacles of T must themselves be graspable, and every motion beyond the hand's
plane (the arm, the IK), so it can be lower than the optimum, never higher.
"""

from __future__ import annotations

import heapq
import math
from typing import Sequence

import numpy as np
from scipy import ndimage

from jaxclutter.planning import motion as mo

_EIGHT = np.ones((3, 3), bool)


class GeometricBounds:
    """Bit-mask form of a planner's early rejection (see the module docstring).

    Sets are int bit masks over the objects (bit i = object i; the target is bit N_o).

    Args:
      planner: a :class:`~jaxclutter.planning.oracle.Planner` (``oracle.planner``). Building the bounds
        runs its static reachability check (:meth:`Planner.reachable_grasps`, one batched STPIK rollout
        per object in the empty shelf; cached in the planner, so the oracle does not repeat it).

    Attributes:
      n_objects: N_o + 1. static_time_s: seconds spent on the static checks when built.
      checks: calls of :meth:`necessary`; bound_calls: calls of :meth:`lower_bound`.
    """

    def __init__(self, planner):
        import time

        t0 = time.perf_counter()
        scene, hand, cfg = planner.scene, planner.hand, planner.cfg
        n = scene.n_objects
        self.n_objects = n
        self.target = scene.n_obstacles
        self.all = (1 << n) - 1
        grid = cfg.grid
        none = np.zeros(n, bool)
        free0, origin = hand.free_cells(none, grid)
        self.free0 = free0
        cover = np.zeros(free0.shape, np.int64)
        for b in range(n):
            one = none.copy()
            one[b] = True
            cover |= (free0 & ~hand.free_cells(one, grid)[0]).astype(np.int64) << b
        self.cover = cover
        # per object: [(conflict mask, palm cell (i, j) or None for "no flood fill needed")]
        self.grasps: list[list[tuple[int, tuple[int, int] | None]]] = []
        for o in range(n):
            ok = planner.reachable_grasps(o)
            rows = []
            for g, reach in zip(planner.grasps(o), ok):
                if not reach:
                    continue
                if g.kind == "side":
                    states = np.vstack([g.pregrasp[None], g.grasp[None],
                                        mo.interpolate(g.pregrasp, g.grasp, cfg.resolution)])
                    if not hand.free(states, none).all():
                        continue  # a wall is in the way whatever is relocated
                    conflict = 0
                    for b in range(n):
                        if b != o:
                            one = none.copy()
                            one[b] = True
                            if not hand.free(states, one).all():
                                conflict |= 1 << b
                    i, j, front = hand.palm_cells(g.pregrasp[None], free0.shape, origin, grid)
                    rows.append((conflict, None if front[0] else (int(i[0]), int(j[0]))))
                else:
                    zs = np.linspace(g.z, g.z_pre, 4)
                    if not all(planner.top_fingers_free(g, none, z) for z in zs):
                        continue
                    conflict = 0
                    for b in range(n):
                        if b != o:
                            one = none.copy()
                            one[b] = True
                            if not all(planner.top_fingers_free(g, one, z) for z in zs):
                                conflict |= 1 << b
                    rows.append((conflict, None))
            self.grasps.append(rows)
        self._region_graph()
        self._reach_cache: dict[int, np.ndarray] = {}
        self.checks = 0
        self.bound_calls = 0
        self.static_time_s = time.perf_counter() - t0

    # -- necessary condition ------------------------------------------------------------------
    def _reachable(self, present: int) -> np.ndarray:
        """(nx, ny) bool cells the palm disc reaches from the front with ``present`` bottles (cached)."""
        cells = self._reach_cache.get(present)
        if cells is None:
            free = self.free0 & ((self.cover & present) == 0)
            lab, _ = ndimage.label(free, structure=_EIGHT)
            start = np.unique(lab[:, 0][lab[:, 0] > 0])
            cells = np.isin(lab, start) & free
            if len(self._reach_cache) > 50_000:
                self._reach_cache.clear()
            self._reach_cache[present] = cells
        return cells

    def necessary(self, relocated: int, obj: int) -> bool:
        """False only if the oracle rejects (relocated, obj) in its first step (equals bool(candidates)).

        Args:
          relocated: bit mask of the relocated objects. obj: the object to reach.
        """
        self.checks += 1
        present = self.all & ~relocated & ~(1 << obj)
        cells = None
        for conflict, cell in self.grasps[obj]:
            if conflict & present:
                continue
            if cell is None:
                return True
            if cells is None:
                cells = self._reachable(present)
            if cells[cell]:
                return True
        return False

    # -- lower bound -----------------------------------------------------------------------------
    def _region_graph(self) -> None:
        """Regions: connected cells (8-neighbours) of equal cover set among the statically free cells;
        their adjacency; the start regions (touching the grid's front row); the region of each cell."""
        node = -np.ones(self.free0.shape, np.int64)
        masks: list[int] = []
        for v in np.unique(self.cover[self.free0]):
            lab, k = ndimage.label(self.free0 & (self.cover == v), structure=_EIGHT)
            sel = lab > 0
            node[sel] = lab[sel] - 1 + len(masks)
            masks += [int(v)] * k
        adj: list[set[int]] = [set() for _ in masks]
        nx, ny = node.shape
        for di, dj in ((1, 0), (0, 1), (1, 1), (1, -1)):  # pairs (i, j), (i + di, j + dj)
            a = node[:nx - di, max(0, -dj):ny - max(0, dj)]
            b = node[di:, max(0, dj):ny - max(0, -dj)]
            sel = (a >= 0) & (b >= 0) & (a != b)
            for u, w in set(zip(a[sel].tolist(), b[sel].tolist())):
                adj[u].add(w)
                adj[w].add(u)
        self.node = node
        self.node_mask = masks
        self.adj = [sorted(s) for s in adj]
        self.start_nodes = sorted(set(int(x) for x in node[:, 0] if x >= 0))

    # -- LM-cut on the delete-free form -------------------------------------------------------------
    def _lmcut_task(self) -> None:
        """The relaxed problem as a delete-free planning task (built once). Facts: INIT, removed(b) per
        obstacle, reach(r) per region, GOAL. Actions: remove(o via grasp g) (pre: removed(conflicts of
        g); cost of o), enter(r) from the front or from a neighbour region (pre: reach(neighbour),
        removed(cover of r); cost 0), goal(via a grasp of the target) (pre: removed(its conflicts),
        reach(its palm cell's region); cost 0). An obstacle's own palm corridor is left out (its
        query's flood fill has the obstacle itself absent), which only weakens the relaxation."""
        n_obs = self.target
        INIT, GOAL = 0, 1
        rem = [2 + b for b in range(n_obs)]
        reach = [2 + n_obs + r for r in range(len(self.node_mask))]
        pre: list[list[int]] = []
        eff: list[int] = []
        obj: list[int] = []

        def add(p: list[int], e: int, o: int) -> None:
            pre.append(p if p else [INIT])
            eff.append(e)
            obj.append(o)

        def need(mask: int) -> list[int] | None:
            if mask >> self.target & 1:
                return None  # the target never leaves before the end
            return [rem[b] for b in range(n_obs) if mask >> b & 1]

        for o in range(n_obs):
            for conflict, _ in self.grasps[o]:
                p = need(conflict)
                if p is not None:
                    add(p, rem[o], o)
        cover = [m & ~(1 << self.target) for m in self.node_mask]
        for r in range(len(self.node_mask)):
            p = need(cover[r])
            if r in self.start_nodes:
                add(list(p), reach[r], -1)
            for r2 in self.adj[r]:
                add([reach[r2]] + p, reach[r], -1)
        for conflict, cell in self.grasps[self.target]:
            p = need(conflict)
            if p is None:
                continue
            if cell is not None:
                r = int(self.node[cell])
                if r < 0:
                    continue
                p = p + [reach[r]]
            add(p, GOAL, -1)
        n_facts = 2 + n_obs + len(self.node_mask)
        pre_of: list[list[int]] = [[] for _ in range(n_facts)]
        for a, p in enumerate(pre):
            for f in set(p):
                pre_of[f].append(a)
        by_eff: list[list[int]] = [[] for _ in range(n_facts)]
        for a, e in enumerate(eff):
            by_eff[e].append(a)
        self._task = (n_facts, [list(set(p)) for p in pre], eff, obj, pre_of, by_eff, rem)

    def lmcut(self, relocated: int, cost: Sequence[float] | None = None) -> float:
        """LM-cut (Helmert & Domshlak 2009) of the delete-free task of :meth:`_lmcut_task` from the
        set ``relocated``: an admissible lower bound of its optimum, hence of the relaxed optimum and
        of the true one (each landmark is a set of actions one of which every plan uses; their costs
        are split so that no action pays twice). ``cost``: per obstacle (None: 1 each)."""
        if not hasattr(self, "_task"):
            self._lmcut_task()
        n_facts, pre, eff, obj, pre_of, by_eff, rem = self._task
        GOAL = 1
        n_obs = self.target
        init = [0] + [rem[b] for b in range(n_obs) if relocated >> b & 1]
        true0 = set(init)
        c = [0.0 if o < 0 else (1.0 if cost is None else float(cost[o])) for o in obj]
        live = [eff[a] not in true0 for a in range(len(eff))]
        n_pre = [len(p) for p in pre]
        h = 0.0
        inf = math.inf
        while True:
            val = [inf] * n_facts
            for f in init:
                val[f] = 0.0
            unsat = list(n_pre)
            heap = [(0.0, f) for f in init]
            applicable = [False] * len(eff)
            while heap:
                v, f = heapq.heappop(heap)
                if v > val[f]:
                    continue
                for a in pre_of[f]:
                    unsat[a] -= 1
                    if unsat[a] == 0 and live[a]:
                        applicable[a] = True
                        e, v2 = eff[a], v + c[a]
                        if v2 < val[e]:
                            val[e] = v2
                            heapq.heappush(heap, (v2, e))
            if val[GOAL] == inf:
                return inf
            if val[GOAL] <= 1e-12:
                return h
            pcf = [max(p, key=val.__getitem__) if applicable[a] else -1 for a, p in enumerate(pre)]
            zone = {GOAL}  # facts that reach GOAL through zero-cost justification edges
            stack = [GOAL]
            while stack:
                e = stack.pop()
                for a in by_eff[e]:
                    if applicable[a] and c[a] <= 1e-12 and pcf[a] not in zone:
                        zone.add(pcf[a])
                        stack.append(pcf[a])
            seen = set(init)
            stack = list(init)
            cut = []
            pcf_of: dict[int, list[int]] = {}
            for a, p in enumerate(pcf):
                if p >= 0:
                    pcf_of.setdefault(p, []).append(a)
            while stack:
                f = stack.pop()
                for a in pcf_of.get(f, ()):
                    e = eff[a]
                    if e in zone:
                        cut.append(a)
                    elif e not in seen:
                        seen.add(e)
                        stack.append(e)
            m = min(c[a] for a in cut)
            h += m
            for a in cut:
                c[a] -= m

    def _byte_prices(self, cost: Sequence[float]) -> list[list[float]]:
        """Per byte of a mask, the summed cost of its bits (cached per cost vector)."""
        key = tuple(float(c) for c in cost)
        if getattr(self, "_prices_key", None) != key:
            w = list(key) + [0.0] * (8 * ((self.n_objects + 7) // 8) - len(key))
            self._prices = [[sum(w[8 * k + i] for i in range(8) if v >> i & 1) for v in range(256)]
                            for k in range(len(w) // 8)]
            self._prices_key = key
        return self._prices

    def lower_bound(self, relocated: int, cost: Sequence[float] | None = None, *, obj: int | None = None,
                    cap: float = np.inf) -> float:
        """Least cost of the present obstacles to remove so that ``necessary(relocated + T, obj)`` holds.

        Args:
          relocated: bit mask of the relocated objects.
          cost: per obstacle (N_o,) cost (weights [kg]); None: 1 each (the number of relocations).
          obj: the object to reach (default the target).
          cap: stop once the bound is known to be >= cap (returns cap then).

        Returns:
          The bound (0 when ``necessary`` already holds; ``inf`` when no removal helps).
        """
        self.bound_calls += 1
        obj = self.target if obj is None else obj
        present = self.all & ~relocated & ~(1 << obj)
        if cost is None:
            def price(m: int) -> float:
                return float(m.bit_count())
        else:
            table = self._byte_prices(cost)

            def price(m: int) -> float:
                s, k = 0.0, 0
                while m:
                    s += table[k][m & 255]
                    m >>= 8
                    k += 1
                return s
        best = np.inf
        goals: dict[int, list[int]] = {}
        for conflict, cell in self.grasps[obj]:
            need = conflict & present
            if cell is None:
                best = min(best, price(need))
                continue
            r = int(self.node[cell])
            if r >= 0:
                goals.setdefault(r, []).append(need)
        if best == 0 or not goals:
            return min(best, cap)
        best = min(best, cap)
        # label-setting Dijkstra over (region, removed set); a label is dropped when a subset of it
        # already reached the same region
        heap: list[tuple[float, int, int]] = []
        for s in self.start_nodes:
            m = self.node_mask[s] & present
            heapq.heappush(heap, (price(m), m, s))
        seen: list[list[int]] = [[] for _ in self.node_mask]
        while heap:
            c, m, u = heapq.heappop(heap)
            if c >= best:
                break
            if any(k & m == k for k in seen[u]):
                continue
            seen[u].append(m)
            for need in goals.get(u, ()):
                best = min(best, price(m | need))
            for v in self.adj[u]:
                m2 = m | (self.node_mask[v] & present)
                if not any(k & m2 == k for k in seen[v]):
                    c2 = c if m2 == m else price(m2)
                    if c2 < best:
                        heapq.heappush(heap, (c2, m2, v))
        return best
