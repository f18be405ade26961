"""Q-Tree: the RL task planner of thesis ch. 3.1.1-3.1.2 (Algorithm 3.1), host-side Python.

The planner learns which obstacles to relocate, and in which order, before the target can be
relocated. It asks a feasibility oracle ``oracle(relocated: frozenset[int], obj: int) -> bool``
(the motion planner of Fig. 3.2); obstacles are ``0 .. n_obstacles - 1`` and the target is
``n_obstacles``.

The state representation is a dynamically grown rooted tree: a node is the *sequence* of objects
relocated so far (``key="sequence"``, the thesis) or, as an ablation, the relocated *set*
(``key="set"``: a transposition table, so the tree becomes a DAG). Nodes are created only when first
visited; each edge holds a Q value updated by Q-learning, Eq. (2.67)::

    Q(s, a) <- Q(s, a) + alpha (r + gamma max_a' Q(s', a') - Q(s, a))

with the max over the actions of s' not known to be unfeasible (an untried action counts as
``q_init = 0``). A feasible target edge and an unfeasible edge are terminal (no bootstrap term).
Actions found unfeasible at a node are not chosen there again.

Policies (thesis 3.1.2): ``"LRND"`` (uniform among the actions not known unfeasible),
``"H-LRND"`` (the target first; if it is unfeasible there, uniform among the others) and
``"H-eps-G"`` (the target first; else eps-greedy on the edge values with
eps(h) = eps0 (eps_min / eps0)^((h-1)/(E_max-1)), Eq. (3.5)). Search (Fig. 3.4): ``"breadth"`` ends
the episode at the first unfeasible action, ``"depth"`` keeps choosing at the same node.

Rewards: r1 (Eq. 3.16: 0 / -1 / 100 for an obstacle / unfeasible / target action) when
``weights`` is None, r2 (Eq. 3.18: -phi_i / -10 / 100) otherwise. Training stops at ``max_episodes``
or at the steady state |Qbar_h - Qbar_{h-1}| <= beta (Eq. 3.6-3.7) in an episode that added no edge
(the thesis: "not significantly updated anymore ... both in terms of new nodes allocation and edge
values"), here required on ``patience`` consecutive episodes; ``steady="thesis"`` is Algorithm 3.1's
test as written (the first episode whose Qbar changed by at most beta). The sequence is read off greedily from
the root, Eq. (3.15).

Objectives and the discount. Under r1 with gamma < 1 the root value of a sequence of m relocations is
gamma^m 100, so the greedy read-off returns a shortest sequence. Under r2 the undiscounted return of a
sequence is 100 - Phi (Eq. 3.17), but with gamma < 1 the discount makes one more relocation cost about
100 (1 - gamma) (10 at gamma = 0.9), much more than any weight (<= 1 kg): the read-off then prefers
the *shortest* sequence, not the lightest. ``gamma=None`` (the default) therefore picks gamma = 0.9
for r1 and gamma = 1 for r2; gamma = 1 is well defined because every episode ends within
n_obstacles + 1 relocations (the tree is finite) and it makes the root value exactly 100 - Phi.

Beyond the thesis (the defaults of :class:`QTreeConfig`; :meth:`QTreeConfig.thesis` is the thesis's
method: ``q_init="zero", alpha=0.5, gamma=0.9, eps0=1, prune=False, replay=False``): untried edges start optimistic (an upper bound of Q*), alpha = 1
(exact for a deterministic oracle), eps0 = 1e-4 (optimism explores), exact branch-and-bound and
transposition pruning of the tree, and a backward replay of each episode's edges. On the benchmark
(``planning.benchmark``) these reach the exact optimum in every run where the thesis's
method misses it, with several times fewer motion-planner queries.

Feasibility is cached inside :func:`train` by (relocated set, object), which is exact under the
thesis's Assumption 2; ``mp_queries.raw`` counts the queries the thesis counts (MP_q = the number of
explored tree branches, one query per new edge), ``mp_queries.unique`` the distinct (set, object)
pairs actually sent to the oracle.
"""

from __future__ import annotations

import dataclasses
import math
import random
from typing import Callable, Sequence

from jaxclutter.utils.report import Progress, silent

POLICIES = ("LRND", "H-LRND", "H-eps-G")
SEARCHES = ("breadth", "depth")
KEYS = ("sequence", "set")
STEADY = ("patience", "thesis")

# Eq. (3.16) and (3.18): (obstacle, unfeasible, target) rewards; r1's obstacle reward is 0.
R1 = (0.0, -1.0, 100.0)
R2_UNFEASIBLE = -10.0
R_TARGET = 100.0

DEFAULT_BETA = 1e-3
DEFAULT_PATIENCE = 20
DEFAULT_MAX_EPISODES = 5000
QUICK_MAX_EPISODES = 500
# Relative Q difference under which two edges tie in the read-off (float rounding of equal returns).
READ_OFF_TIE = 1e-9
# Two returns closer than this are the same objective value (weights are typed with 2 decimals).
COST_TOL = 1e-9


@dataclasses.dataclass(frozen=True)
class MPQueries:
    """Motion-planner (oracle) queries of one training.

    Attributes:
      raw: queries as the thesis counts them (MP_q): one per explored tree edge (node, action).
      unique: distinct (relocated set, object) pairs, i.e. the oracle calls actually made.
    """

    raw: int
    unique: int


@dataclasses.dataclass(frozen=True)
class QTreeResult:
    """What :func:`train` returns.

    Attributes:
      sequence: obstacle indices in relocation order, then the target (index n_obstacles), read off by
        Eq. (3.15); without the target when the read-off does not reach it (``solved`` False).
      cost: Eq. (3.17) total weight of the relocated obstacles [kg], or their count when unweighted;
        ``math.inf`` when not solved.
      solved: whether the read-off sequence ends with the target.
      episodes_to_converge: E_ss, episodes run (steady state or max_episodes).
      converged: whether the steady state (Eq. 3.7) stopped the training before max_episodes.
      mp_queries: MP_q, raw and unique (:class:`MPQueries`).
      first_optimal_episode: E_1st, the first episode whose trajectory reached the target with cost
        ``optimal_cost`` (None if never, or if ``optimal_cost`` was not given).
      tree_nodes: allocated nodes (root included, terminal target leaves not).
      tree_edges: edges (feasible and unfeasible) holding a Q value.
      qbar: Qbar_h (Eq. 3.6) at the end of each episode h = 1..E_ss.
      gamma: the discount used (after resolving ``gamma=None``).
    """

    sequence: tuple[int, ...]
    cost: float
    solved: bool
    episodes_to_converge: int
    converged: bool
    mp_queries: MPQueries
    first_optimal_episode: int | None
    tree_nodes: int
    tree_edges: int
    qbar: tuple[float, ...]
    gamma: float


def eps_schedule(h: int, eps0: float, eps_min: float, max_episodes: int) -> float:
    """Eq. (3.5): eps(h) = eps0 (eps_min / eps0)^((h - 1) / (E_max - 1)) for episode h = 1..E_max."""
    if max_episodes <= 1:
        return eps0
    return eps0 * (eps_min / eps0) ** ((h - 1) / (max_episodes - 1))


def q_update(q: float, r: float, q_next_max: float, alpha: float, gamma: float) -> float:
    """Eq. (2.67) for one edge: q + alpha (r + gamma q_next_max - q) (q_next_max = 0 if terminal)."""
    return q + alpha * (r + gamma * q_next_max - q)


def check_weights(weights: Sequence[float] | None, n_obstacles: int) -> tuple[float, ...] | None:
    """Validated weights phi_i [kg], one per obstacle, each finite and > 0 (None stays None)."""
    if weights is None:
        return None
    try:
        w = tuple(float(x) for x in weights)
    except TypeError as err:
        raise ValueError(f"weights must be a sequence of {n_obstacles} numbers, got {weights!r}") from err
    if len(w) != n_obstacles:
        raise ValueError(f"weights must have one entry per obstacle ({n_obstacles}), got {len(w)}")
    bad = [x for x in w if not (math.isfinite(x) and x > 0)]
    if bad:
        raise ValueError(f"weights must be finite and > 0 [kg], got {bad[0]!r}")
    return w


def check_n_obstacles(n_obstacles: int) -> int:
    """n_obstacles as an int >= 0 (ValueError otherwise); at most 62 (sets are bit masks)."""
    if isinstance(n_obstacles, bool) or not isinstance(n_obstacles, int) or not 0 <= n_obstacles <= 62:
        raise ValueError(f"n_obstacles must be an int in [0, 62], got {n_obstacles!r}")
    return n_obstacles


def sequence_cost(sequence: Sequence[int], n_obstacles: int, weights: Sequence[float] | None) -> float:
    """Eq. (3.17) of the obstacles in ``sequence`` (the target, if present, costs nothing)."""
    obs = [a for a in sequence if a != n_obstacles]
    return float(len(obs)) if weights is None else float(sum(weights[a] for a in obs))


def initial_q(q_init: str | float, r_obs: Sequence[float], gamma: float) -> list[float]:
    """Value of an untried edge per action (obstacles, then the target).

    "optimistic": the target edge R_T = 100, an obstacle edge r_i + gamma R_T (relocating it frees the
    target at once): an upper bound of Q*(s, a) for every state, since every return is at most R_T
    after the first reward. Q-learning updates are convex combinations of upper bounds, so the values
    stay optimistic and the greedy policy tries each edge that could still beat the best known
    sequence (as in learning real-time A*); "zero": 0 for every edge; a number: that value.
    """
    if q_init == "optimistic":
        return [r + gamma * R_TARGET for r in r_obs] + [R_TARGET]
    if q_init == "zero":
        return [0.0] * (len(r_obs) + 1)
    if isinstance(q_init, (int, float)) and not isinstance(q_init, bool) and math.isfinite(q_init):
        return [float(q_init)] * (len(r_obs) + 1)
    raise ValueError(f"q_init must be 'optimistic', 'zero' or a finite number, got {q_init!r}")


def _resolve_gamma(gamma: float | None, weighted: bool) -> float:
    if gamma is None:
        return 1.0 if weighted else 0.9
    g = float(gamma)
    if not 0.0 < g <= 1.0:
        raise ValueError(f"gamma must be in (0, 1] (or None for the objective's default), got {gamma!r}")
    return g


class _Tree:
    """The Q-Tree's storage: per node, its relocated-set mask, Q of its edges and its unfeasible actions."""

    __slots__ = ("mask", "q", "child", "bad", "index", "qbar", "n_edges", "cost", "n_kills")

    def __init__(self) -> None:
        self.mask: list[int] = [0]
        self.q: list[dict[int, float]] = [{}]  # feasible edges (obstacles and target)
        self.child: list[dict[int, int]] = [{}]  # obstacle edge -> child node
        self.bad: list[dict[int, float]] = [{}]  # unfeasible edges -> Q
        self.index: dict[int, int] = {0: 0}  # set key -> node (key="set" only)
        self.cost: list[float] = [0.0]  # cost of the path that allocated the node
        self.qbar = 0.0  # Eq. (3.6), maintained incrementally
        self.n_edges = 0
        self.n_kills = 0

    def new_node(self, mask: int, cost: float) -> int:
        self.cost.append(cost)
        self.mask.append(mask)
        self.q.append({})
        self.child.append({})
        self.bad.append({})
        return len(self.mask) - 1

    def set_q(self, table: dict[int, float], a: int, value: float) -> None:
        old = table.get(a)
        if old is None:
            self.n_edges += 1
            old = 0.0
        self.qbar += abs(value) - abs(old)
        table[a] = value

    def kill(self, parent: int, a: int) -> None:
        """Moves edge (parent, a) to the parent's excluded edges (it keeps its Q in Qbar)."""
        self.bad[parent][a] = self.q[parent].pop(a)
        self.n_kills += 1

    def max_q(self, node: int, init: list[float]) -> float:
        """max over the actions of ``node`` not known unfeasible; an untried action a counts as init[a]; 0 if none."""
        qs = self.q[node]
        bad = self.bad[node]
        mask = self.mask[node]
        best = max(qs.values()) if qs else -math.inf
        for a, v in enumerate(init):
            if v > best and not mask >> a & 1 and a not in qs and a not in bad:
                best = v
        return best if best > -math.inf else 0.0  # a dead end bootstraps like a terminal state


@dataclasses.dataclass(frozen=True)
class QTreeConfig:
    """The Q-Tree's method settings (defaults: this project's fixed method; :meth:`thesis`: the thesis's).

    Checked when built: a bad value raises a ValueError naming the field.

    Attributes:
      policy: "LRND", "H-LRND" or "H-eps-G" (thesis 3.1.2).
      search: "breadth" (an unfeasible action ends the episode) or "depth" (keep choosing).
      alpha: learning rate in (0, 1] (Eq. 2.67); 1 (the thesis used 0.5) is exact for a deterministic
        oracle: an edge holds its backed-up value after one visit.
      gamma: discount in (0, 1]; None: 0.9 for r1, 1.0 for r2 (see the module docstring).
      eps0, eps_min: Eq. (3.5) end points (H-eps-G only), 0 < eps_min <= eps0 <= 1. The default
        1e-4 (the thesis: eps0 = 1) leaves exploration to the optimistic edge values, which measured
        fewer queries for the same optimality on the synthetic scenes.
      beta: steady-state threshold of Eq. (3.7) on Qbar (Eq. 3.6); an episode that adds or prunes an
        edge never counts as steady.
      patience: consecutive episodes that must satisfy Eq. (3.7) (1 = the thesis's single test).
      steady: "patience" (Eq. 3.7 on ``patience`` consecutive episodes that add or prune no edge) or
        "thesis" (Algorithm 3.1 as written: stop after the first episode h >= 1 with
        |Qbar_h - Qbar_{h-1}| <= beta, Qbar_0 = 0; ``patience`` unused).
      max_episodes: E_max.
      max_steps: I_max, actions per episode (None: (N_o + 1)(N_o + 2) / 2, so depth search can try
        every object left at every level).
      key: "sequence" (the thesis's tree) or "set" (ablation: nodes keyed by the relocated set).
      q_init: value of an edge not tried yet: "optimistic" (an upper bound of its optimal Q, see
        :func:`initial_q`), "zero" (the thesis's Q-matrix convention) or a number.
      prune: branch and bound on the tree (not in the thesis): an edge into a node where the target is
        unfeasible and whose path cost plus the cheapest relocation exceeds the best sequence found so
        far, or into a dead end, or whose relocated set another node already reached at no higher cost
        (transposition), is excluded like an unfeasible action and the episode ends. Exact under
        Assumption 2: such a node is on no sequence better than the incumbent or than the other
        node's. (key="set": dead ends only.)
      replay: not in the thesis: at the end of each episode, apply Eq. (2.67) again to the episode's
        edges from the last to the first (backward replay), so a value that fell deep in the tree (an
        unfeasible target, a pruned branch) reaches the root in the same episode instead of staying
        stale above it.
    """

    policy: str = "H-eps-G"
    search: str = "depth"
    alpha: float = 1.0
    gamma: float | None = None
    eps0: float = 1e-4
    eps_min: float = 1e-4
    beta: float = DEFAULT_BETA
    patience: int = DEFAULT_PATIENCE
    steady: str = "patience"
    max_episodes: int = DEFAULT_MAX_EPISODES
    max_steps: int | None = None
    key: str = "sequence"
    q_init: str | float = "optimistic"
    prune: bool = True
    replay: bool = True

    def __post_init__(self) -> None:
        if self.policy not in POLICIES:
            raise ValueError(f"policy must be one of {POLICIES}, got {self.policy!r}")
        if self.search not in SEARCHES:
            raise ValueError(f"search must be one of {SEARCHES}, got {self.search!r}")
        if self.key not in KEYS:
            raise ValueError(f"key must be one of {KEYS}, got {self.key!r}")
        if self.steady not in STEADY:
            raise ValueError(f"steady must be one of {STEADY}, got {self.steady!r}")
        if not (_real(self.alpha) and 0.0 < self.alpha <= 1.0):
            raise ValueError(f"alpha must be in (0, 1], got {self.alpha!r}")
        if self.gamma is not None and not (_real(self.gamma) and 0.0 < self.gamma <= 1.0):
            raise ValueError(f"gamma must be in (0, 1] (or None for the objective's default), got {self.gamma!r}")
        if not (_real(self.eps0) and 0.0 < self.eps0 <= 1.0):
            raise ValueError(f"eps0 must be in (0, 1], got {self.eps0!r}")
        if not (_real(self.eps_min) and 0.0 < self.eps_min <= self.eps0):
            raise ValueError(f"eps_min must be in (0, eps0={self.eps0}], got {self.eps_min!r}")
        if not (_real(self.beta) and self.beta > 0 and math.isfinite(self.beta)):
            raise ValueError(f"beta must be a finite number > 0, got {self.beta!r}")
        for name in ("max_episodes", "patience") + (("max_steps",) if self.max_steps is not None else ()):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise ValueError(f"{name} must be an int >= 1, got {v!r}")
        initial_q(self.q_init, [], 1.0)  # raises on a bad q_init
        for name in ("prune", "replay"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"{name} must be a bool, got {getattr(self, name)!r}")

    @classmethod
    def quick(cls, **changes) -> "QTreeConfig":
        """The fixed method with E_max = 500 (seconds on the bundled scenes)."""
        return cls(**{"max_episodes": QUICK_MAX_EPISODES, **changes})

    @classmethod
    def thesis(cls, **changes) -> "QTreeConfig":
        """The thesis's method (ch. 3.2): edges start at 0, alpha 0.5, gamma 0.9 for both rewards,
        eps0 = 1, eps_min = 1e-4, no pruning or replay, and its own convergence test (Algorithm 3.1:
        one episode with |Qbar_h - Qbar_{h-1}| <= beta, ``steady="thesis"``)."""
        return cls(**{"q_init": "zero", "gamma": 0.9, "prune": False, "replay": False, "alpha": 0.5,
                      "eps0": 1.0, "steady": "thesis", **changes})


def _real(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def train(oracle: Callable[[frozenset, int], bool], n_obstacles: int, config: QTreeConfig = QTreeConfig(), *,
          weights: Sequence[float] | None = None, optimal_cost: float | None = None, seed: int = 0,
          progress: Progress = silent) -> QTreeResult:
    """Trains a Q-Tree from scratch (Algorithm 3.1) and reads off its sequence (Eq. 3.15).

    Args:
      oracle: feasibility, ``oracle(relocated: frozenset[int], obj: int) -> bool`` (obstacles
        0..n_obstacles-1, target n_obstacles); any callable (counts are kept here, not by the oracle).
      n_obstacles: N_o.
      config: the method (:class:`QTreeConfig`).
      weights: phi_i [kg] per obstacle (reward r2, Eq. 3.18, cost Eq. 3.17); None: reward r1 (Eq. 3.16),
        cost = number of relocations.
      optimal_cost: the known optimum of the objective, to record E_1st (None: not recorded).
      seed: seed of the policy's random choices (same seed, same result for a deterministic oracle).
      progress: a :class:`~jaxclutter.utils.report.Progress`, called as ``progress("qtree", h,
        max_episodes)`` after episode h (Qbar_h is in the result's ``qbar``).

    Returns:
      :class:`QTreeResult`.
    """
    n = check_n_obstacles(n_obstacles)
    w = check_weights(weights, n)
    if not callable(oracle):
        raise ValueError(f"oracle must be callable (relocated, obj) -> bool, got {type(oracle).__name__}")
    if not isinstance(config, QTreeConfig):
        raise ValueError(f"config must be a QTreeConfig, got {type(config).__name__}")
    c = config
    policy, search, key, alpha, beta, patience = c.policy, c.search, c.key, c.alpha, c.beta, c.patience
    eps0, eps_min, max_episodes, q_init, prune, replay = c.eps0, c.eps_min, c.max_episodes, c.q_init, c.prune, c.replay
    g = _resolve_gamma(c.gamma, w is not None)
    max_steps = (n + 1) * (n + 2) // 2 if c.max_steps is None else c.max_steps

    target = n
    n_objects = n + 1
    r_obs = [0.0] * n if w is None else [-x for x in w]
    r_bad = R1[1] if w is None else R2_UNFEASIBLE
    init = initial_q(q_init, r_obs, g)
    step_cost = [1.0] * n if w is None else list(w)
    min_step = min(step_cost, default=1.0)
    best_cost = math.inf
    bound = prune and key == "sequence"
    first_at: dict[int, int] = {}  # relocated set -> its representative node (transposition pruning)
    rng = random.Random(seed)
    tree = _Tree()
    by_set = key == "set"
    memo: dict[tuple[int, int], bool] = {}
    raw = 0
    heuristic = policy != "LRND"
    greedy = policy == "H-eps-G"
    breadth = search == "breadth"
    first_opt: int | None = None
    qbar_hist: list[float] = []
    calm = 0
    converged = False

    def feasible(mask: int, obj: int) -> bool:
        k = (mask, obj)
        ans = memo.get(k)
        if ans is None:
            ans = bool(oracle(frozenset(i for i in range(n) if mask >> i & 1), obj))
            memo[k] = ans
        return ans

    h = 0
    for h in range(1, max_episodes + 1):
        eps = eps_schedule(h, eps0, eps_min, max_episodes) if greedy else 1.0
        shape = (tree.n_edges, tree.n_kills)
        node = 0
        ep_cost = 0.0
        reached = False
        path: list[tuple[int, int]] = []
        for _ in range(max_steps):
            mask = tree.mask[node]
            qs = tree.q[node]
            bad = tree.bad[node]
            if bound and path and target in bad and ep_cost + min_step > best_cost + COST_TOL:
                tree.kill(*path[-1])  # cannot beat the best sequence found so far
                break
            if bound and path:
                rep = first_at.setdefault(mask, node)  # the first node that reached this relocated set
                if rep != node and tree.cost[rep] <= ep_cost + COST_TOL and tree.mask[rep] == mask:
                    tree.kill(*path[-1])  # a permutation of a sequence already in the tree, no cheaper
                    break
                if rep != node:
                    first_at[mask] = node  # cheaper than the old representative, which is pruned on its next visit
            if heuristic and target not in bad:
                a = target
            else:
                avail = [i for i in range(n_objects) if not (mask >> i & 1) and i not in bad]
                if not avail:
                    if prune and path:
                        tree.kill(*path[-1])  # dead end: no way on from here
                    break
                if greedy and rng.random() >= eps:
                    best = -math.inf
                    ties: list[int] = []
                    for i in avail:
                        v = qs.get(i, init[i])
                        if v > best:
                            best, ties = v, [i]
                        elif v == best:
                            ties.append(i)
                    a = ties[0] if len(ties) == 1 else rng.choice(ties)
                else:
                    a = rng.choice(avail)
            known = a in qs
            if not known:
                raw += 1
                ok = feasible(mask, a)
            else:
                ok = True
            if not ok:
                tree.set_q(bad, a, q_update(bad.get(a, 0.0), r_bad, 0.0, alpha, g))
                if breadth:
                    break
                continue
            if a == target:
                tree.set_q(qs, a, q_update(qs.get(a, init[a]), R_TARGET, 0.0, alpha, g))
                reached = True
                break
            child = tree.child[node].get(a)
            if child is None:
                cmask = mask | (1 << a)
                if by_set:
                    child = tree.index.get(cmask)
                    if child is None:
                        child = tree.new_node(cmask, ep_cost + step_cost[a])
                        tree.index[cmask] = child
                else:
                    child = tree.new_node(cmask, ep_cost + step_cost[a])
                tree.child[node][a] = child
            tree.set_q(qs, a, q_update(qs.get(a, init[a]), r_obs[a], tree.max_q(child, init), alpha, g))
            ep_cost += step_cost[a]
            path.append((node, a))
            node = child
        if replay:
            for pnode, pa in reversed(path):  # back up the episode's edges with their children's new values
                pq = tree.q[pnode]
                if pa in pq:
                    tree.set_q(pq, pa, q_update(pq[pa], r_obs[pa], tree.max_q(tree.child[pnode][pa], init), alpha, g))
        if reached:
            best_cost = min(best_cost, ep_cost)
        if reached and first_opt is None and optimal_cost is not None and ep_cost <= optimal_cost + COST_TOL:
            first_opt = h
        qbar_hist.append(tree.qbar)
        progress("qtree", h, max_episodes)
        if c.steady == "thesis":
            if abs(qbar_hist[-1] - (qbar_hist[-2] if h >= 2 else 0.0)) <= beta:  # Eq. (3.7), Qbar_0 = 0
                converged = True
                break
        elif h >= 2 and abs(qbar_hist[-1] - qbar_hist[-2]) <= beta and shape == (tree.n_edges, tree.n_kills):
            calm += 1
            if calm >= patience:
                converged = True
                break
        else:
            calm = 0

    seq, solved = _read_off(tree, n, step_cost)
    cost = sequence_cost(seq, n, w) if solved else math.inf
    return QTreeResult(sequence=seq, cost=cost, solved=solved, episodes_to_converge=h, converged=converged,
                       mp_queries=MPQueries(raw=raw, unique=len(memo)), first_optimal_episode=first_opt,
                       tree_nodes=len(tree.mask), tree_edges=tree.n_edges, qbar=tuple(qbar_hist), gamma=g)


def _read_off(tree: _Tree, n_obstacles: int, step_cost: Sequence[float]) -> tuple[tuple[int, ...], bool]:
    """Eq. (3.15): from the root follow the feasible edge of largest Q.

    Ties (equal Q within ``READ_OFF_TIE``, e.g. equally short sequences under r1) go to the branch whose
    own read-off reaches the target at the least cost, then to the lowest index.

    Returns:
      (sequence, solved): the actions taken and whether the last one is the target.
    """

    def walk(node: int, depth: int) -> tuple[list[int], bool, float]:
        qs = tree.q[node]
        if not qs or depth > n_obstacles:
            return [], False, math.inf
        top = max(qs.values())
        best: tuple[list[int], bool, float] | None = None
        for a in sorted(i for i, v in qs.items() if v >= top - READ_OFF_TIE * max(1.0, abs(top))):
            if a == n_obstacles:
                return [a], True, 0.0
            rest, ok, c = walk(tree.child[node][a], depth + 1)
            cand = ([a] + rest, ok, c + step_cost[a])
            if best is None or (ok and (not best[1] or cand[2] < best[2] - COST_TOL)):
                best = cand
        return best if best is not None else ([], False, math.inf)

    seq, solved, _ = walk(0, 0)
    return tuple(seq), solved
