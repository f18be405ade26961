"""Baselines for the Q-Tree planner (thesis 3.2 and beyond), host-side.

* :func:`exact`: Dijkstra over relocated *sets* (valid because relocated objects leave the shelf, so
  feasibility depends only on the set, Assumption 2). It proves optimality for either objective
  (fewest relocations, or least total weight Eq. 3.17) and counts its oracle queries. ``lazy=True``
  checks an edge only when it is popped (fewest queries); ``lazy=False`` expands a state's whole
  frontier in one ``oracle.many`` batch when the oracle has one.
* :func:`greedy`: relocate the target if it can be; else the obstacle whose relocation frees the
  target (lightest first), else the lightest relocatable obstacle.
* :func:`rnd_b`: RND_b of thesis 3.2, random search without learning: random actions among those not
  yet found unfeasible at the current state until the target is relocated.
* :func:`dqn`: a small DQN (Flax NNX + optax) on the relocated-set bit vector, with the same rewards and
  a budget of unique oracle queries (the comparison the thesis's conclusion asks for).
* The set-keyed Q-Tree ablation is ``qtree.train(..., key="set")``.

Every function returns a :class:`PlanResult`. Obstacles are 0..n_obstacles-1, the target n_obstacles.
"""

from __future__ import annotations

import dataclasses
import heapq
import math
import random
from typing import Callable, Sequence

from jaxclutter.planning.qtree import (R1, R2_UNFEASIBLE, R_TARGET, MPQueries, check_n_obstacles, check_weights,
                                       sequence_cost)


@dataclasses.dataclass(frozen=True)
class PlanResult:
    """A baseline's answer.

    Attributes:
      sequence: obstacles in relocation order, then the target (without it when unsolved).
      cost: Eq. (3.17) total weight [kg] or the number of relocations when unweighted (inf if unsolved).
      solved: whether the sequence ends with the target.
      mp_queries: oracle queries (raw calls, distinct (set, object) pairs).
      expanded: states expanded (exact), steps (greedy / RND_b) or episodes (DQN).
    """

    sequence: tuple[int, ...]
    cost: float
    solved: bool
    mp_queries: MPQueries
    expanded: int


class _Counted:
    """Wraps an oracle with a (set, obj) memo and counts raw and unique calls; sets are bit masks."""

    def __init__(self, oracle: Callable[[frozenset, int], bool], n: int):
        if not callable(oracle):
            raise ValueError(f"oracle must be callable (relocated, obj) -> bool, got {type(oracle).__name__}")
        self.oracle = oracle
        self.n = n
        self.memo: dict[tuple[int, int], bool] = {}
        self.raw = 0

    def _set(self, mask: int) -> frozenset[int]:
        return frozenset(i for i in range(self.n) if mask >> i & 1)

    def __call__(self, mask: int, obj: int) -> bool:
        self.raw += 1
        k = (mask, obj)
        ans = self.memo.get(k)
        if ans is None:
            ans = bool(self.oracle(self._set(mask), obj))
            self.memo[k] = ans
        return ans

    def many(self, pairs: Sequence[tuple[int, int]]) -> list[bool]:
        """Answers of (mask, obj) pairs; the unknown ones go to ``oracle.many`` in one batch if it exists."""
        self.raw += len(pairs)
        todo = [k for k in dict.fromkeys(pairs) if k not in self.memo]
        if todo:
            batch = getattr(self.oracle, "many", None)
            if batch is not None:
                ans = list(batch([(self._set(m), o) for m, o in todo]))
            else:
                ans = [self.oracle(self._set(m), o) for m, o in todo]
            for k, a in zip(todo, ans):
                self.memo[k] = bool(a)
        return [self.memo[k] for k in pairs]

    def queries(self) -> MPQueries:
        return MPQueries(raw=self.raw, unique=len(self.memo))


def _seq_of(parent: dict[int, tuple[int, int]], mask: int) -> list[int]:
    seq: list[int] = []
    while mask:
        mask, a = parent[mask]
        seq.append(a)
    return seq[::-1]


def exact(oracle: Callable[[frozenset, int], bool], n_obstacles: int, *, weights: Sequence[float] | None = None,
          lazy: bool = True) -> PlanResult:
    """Optimal sequence by Dijkstra over relocated sets (at most 2^n_obstacles states).

    Minimises the number of relocations (``weights=None``) or the total weight Eq. (3.17). With
    ``lazy=True`` an edge R -> R + {o} is pushed unchecked with its cost and checked when popped (a
    state is closed by its first feasible pop, so the order of closing is Dijkstra's and the first
    closed state where the target is feasible is optimal); ties pop the fewer-relocation state first.

    Args:
      oracle: feasibility ``oracle(relocated, obj) -> bool`` (``oracle.many`` used when ``lazy=False``).
      n_obstacles: N_o.
      weights: phi_i [kg] per obstacle, or None (cost 1 each).
      lazy: lazy edge checks (fewest queries) or whole-frontier batches.

    Returns:
      :class:`PlanResult` (unsolved only if no sequence exists).
    """
    n = check_n_obstacles(n_obstacles)
    w = check_weights(weights, n)
    cost_of = [1.0] * n if w is None else list(w)
    q = _Counted(oracle, n)
    target = n
    parent: dict[int, tuple[int, int]] = {}
    closed: set[int] = set()
    expanded = 0
    if lazy:
        heap: list[tuple[float, int, int, int, int]] = [(0.0, 0, 0, -1, -1)]  # cost, depth, mask, from, action
        while heap:
            c, depth, mask, frm, a = heapq.heappop(heap)
            if mask in closed:
                continue
            if a >= 0 and not q(frm, a):
                continue
            closed.add(mask)
            if a >= 0:
                parent[mask] = (frm, a)
            expanded += 1
            if q(mask, target):
                seq = _seq_of(parent, mask) + [target]
                return PlanResult(tuple(seq), sequence_cost(seq, n, w), True, q.queries(), expanded)
            for o in range(n):
                if not mask >> o & 1 and mask | 1 << o not in closed:
                    heapq.heappush(heap, (c + cost_of[o], depth + 1, mask | 1 << o, mask, o))
    else:
        best: dict[int, float] = {0: 0.0}
        heap2: list[tuple[float, int, int]] = [(0.0, 0, 0)]
        while heap2:
            c, depth, mask = heapq.heappop(heap2)
            if mask in closed or c > best.get(mask, math.inf):
                continue
            closed.add(mask)
            expanded += 1
            free = [o for o in range(n) if not mask >> o & 1 and mask | 1 << o not in closed]
            answers = q.many([(mask, target)] + [(mask, o) for o in free])
            if answers[0]:
                seq = _seq_of(parent, mask) + [target]
                return PlanResult(tuple(seq), sequence_cost(seq, n, w), True, q.queries(), expanded)
            for o, ok in zip(free, answers[1:]):
                m2, c2 = mask | 1 << o, c + cost_of[o]
                if ok and c2 < best.get(m2, math.inf):
                    best[m2] = c2
                    parent[m2] = (mask, o)
                    heapq.heappush(heap2, (c2, depth + 1, m2))
    return PlanResult((), math.inf, False, q.queries(), expanded)


def greedy(oracle: Callable[[frozenset, int], bool], n_obstacles: int, *,
           weights: Sequence[float] | None = None) -> PlanResult:
    """One-step look-ahead greedy: free the target if one relocation can, else relocate the lightest movable.

    At a state: relocate the target if feasible; else among the relocatable obstacles take the lightest
    (lowest index when unweighted) whose relocation makes the target feasible, else the lightest one.
    """
    n = check_n_obstacles(n_obstacles)
    w = check_weights(weights, n)
    cost_of = [1.0] * n if w is None else list(w)
    q = _Counted(oracle, n)
    mask, seq, steps = 0, [], 0
    while True:
        steps += 1
        if q(mask, n):
            seq.append(n)
            return PlanResult(tuple(seq), sequence_cost(seq, n, w), True, q.queries(), steps)
        movable = sorted((o for o in range(n) if not mask >> o & 1 and q(mask, o)), key=lambda o: (cost_of[o], o))
        if not movable:
            return PlanResult(tuple(seq), math.inf, False, q.queries(), steps)
        freeing = [o for o in movable if q(mask | 1 << o, n)]
        o = (freeing or movable)[0]
        seq.append(o)
        mask |= 1 << o


def rnd_b(oracle: Callable[[frozenset, int], bool], n_obstacles: int, *, weights: Sequence[float] | None = None,
          seed: int = 0) -> PlanResult:
    """RND_b (thesis 3.2): random actions, no learning, until the target is relocated.

    At each state an action is drawn uniformly among the objects left that were not found unfeasible
    at this state; a feasible obstacle is relocated, a feasible target ends the search.
    """
    n = check_n_obstacles(n_obstacles)
    w = check_weights(weights, n)
    q = _Counted(oracle, n)
    rng = random.Random(seed)
    seq, solved, steps = _walk(q, n, lambda mask, avail: rng.choice(avail))
    return _result(seq, solved, n, w, q, steps)


def _walk(q: _Counted, n: int, choose: Callable[[int, list[int]], int],
          max_steps: int | None = None) -> tuple[tuple[int, ...], bool, int]:
    """One walk from the empty set: ``choose(mask, avail)`` picks among the objects left that were not
    found unfeasible at this state; a feasible obstacle is relocated, the target ends the walk.

    Returns:
      (sequence, solved, steps).
    """
    mask, seq, bad, steps = 0, [], set(), 0
    while max_steps is None or steps < max_steps:
        avail = [o for o in range(n + 1) if not mask >> o & 1 and o not in bad]
        if not avail:
            break
        a = choose(mask, avail)
        steps += 1
        if not q(mask, a):
            bad.add(a)
            continue
        seq.append(a)
        if a == n:
            return tuple(seq), True, steps
        mask, bad = mask | 1 << a, set()
    return tuple(seq), False, steps


def _result(seq: tuple[int, ...], solved: bool, n: int, w, q: _Counted, expanded: int) -> PlanResult:
    cost = sequence_cost(seq, n, w) if solved else math.inf
    return PlanResult(seq, cost, solved, q.queries(), expanded)


@dataclasses.dataclass(frozen=True)
class DQNConfig:
    """DQN hyper-parameters (small: an MLP on the (n_obstacles,) relocated-set bits).

    Attributes:
      hidden: hidden layer width.
      lr: Adam learning rate.
      gamma: discount (1.0 for the weighted objective, as in the fixed Q-Tree).
      batch: replay minibatch size.
      buffer: replay capacity.
      target_every: gradient steps between target-network copies.
      eps0, eps_min: linear epsilon decay over the query budget.
      max_episodes: episode cap besides the query budget.
    """

    hidden: int = 64
    lr: float = 3e-3
    gamma: float | None = None
    batch: int = 64
    buffer: int = 5000
    target_every: int = 50
    eps0: float = 1.0
    eps_min: float = 0.05
    max_episodes: int = 3000


def dqn(oracle: Callable[[frozenset, int], bool], n_obstacles: int, *, weights: Sequence[float] | None = None,
        query_budget: int = 500, config: DQNConfig = DQNConfig(), seed: int = 0) -> PlanResult:
    """DQN with the Q-Tree's rewards, trained until ``query_budget`` unique oracle queries are spent.

    Episodes follow depth search (an unfeasible action keeps the state and is masked there for the
    rest of the episode); transitions go to a replay buffer; one Adam step per environment step on the
    Huber TD loss against a periodically copied target network. The sequence is read off greedily
    (masking relocated objects and answers already known unfeasible); its queries count too.

    Args:
      oracle: feasibility ``oracle(relocated, obj) -> bool``.
      n_obstacles: N_o.
      weights: phi_i [kg] (reward r2) or None (r1).
      query_budget: unique queries allowed for training (e.g. the Q-Tree's or the exact baseline's).
      config: :class:`DQNConfig`.
      seed: PRNG seed (network init, exploration, minibatches).
    """
    n = check_n_obstacles(n_obstacles)
    w = check_weights(weights, n)
    if isinstance(query_budget, bool) or not isinstance(query_budget, int) or query_budget < 1:
        raise ValueError(f"query_budget must be an int >= 1, got {query_budget!r}")

    import jax
    import jax.numpy as jnp
    import numpy as np
    import optax
    from flax import nnx

    gamma = config.gamma if config.gamma is not None else (0.9 if w is None else 1.0)
    r_obs = [0.0] * n if w is None else [-x for x in w]
    r_bad = R1[1] if w is None else R2_UNFEASIBLE
    q = _Counted(oracle, n)
    m = n + 1

    class Net(nnx.Module):
        def __init__(self, rngs: nnx.Rngs):
            self.l1 = nnx.Linear(n, config.hidden, rngs=rngs)
            self.l2 = nnx.Linear(config.hidden, config.hidden, rngs=rngs)
            self.out = nnx.Linear(config.hidden, m, rngs=rngs)

        def __call__(self, x):
            return self.out(nnx.relu(self.l2(nnx.relu(self.l1(x)))))

    model = Net(nnx.Rngs(seed))
    target_model = nnx.clone(model)
    opt = nnx.Optimizer(model, optax.adam(config.lr), wrt=nnx.Param)

    @nnx.jit
    def train_step(model, opt, target_model, s, a, r, s2, done, mask2):
        q_next = jnp.where(mask2, target_model(s2), -1e9).max(axis=1)
        y = r + gamma * (1.0 - done) * jnp.where(jnp.isfinite(q_next) & (q_next > -1e8), q_next, 0.0)

        def loss_fn(model):
            qsa = jnp.take_along_axis(model(s), a[:, None], axis=1)[:, 0]
            return optax.huber_loss(qsa, jax.lax.stop_gradient(y), delta=10.0).mean()

        loss, grads = nnx.value_and_grad(loss_fn)(model)
        opt.update(model, grads)
        return loss

    @nnx.jit
    def qvalues(model, s):
        return model(s)

    def bits(mask: int) -> np.ndarray:
        return np.array([(mask >> i) & 1 for i in range(n)], dtype=np.float32)

    def avail_mask(mask: int, bad: set[int]) -> np.ndarray:
        return np.array([not (mask >> i & 1) and i not in bad for i in range(m)], dtype=bool)

    rng = np.random.default_rng(seed)
    buf_s = np.zeros((config.buffer, n), np.float32)
    buf_s2 = np.zeros((config.buffer, n), np.float32)
    buf_a = np.zeros(config.buffer, np.int32)
    buf_r = np.zeros(config.buffer, np.float32)
    buf_d = np.zeros(config.buffer, np.float32)
    buf_m2 = np.zeros((config.buffer, m), bool)
    size, ptr, updates, episodes = 0, 0, 0, 0
    while len(q.memo) < query_budget and episodes < config.max_episodes:
        episodes += 1
        frac = min(1.0, len(q.memo) / query_budget)
        eps = config.eps0 + (config.eps_min - config.eps0) * frac
        mask, bad = 0, set()
        for _ in range(2 * m):
            av = avail_mask(mask, bad)
            if not av.any():
                break
            if rng.random() < eps:
                a = int(rng.choice(np.flatnonzero(av)))
            else:
                qv = np.asarray(qvalues(model, jnp.asarray(bits(mask))[None]))[0]
                a = int(np.flatnonzero(av)[np.argmax(qv[av])])
            ok = q(mask, a)
            if not ok:
                r, mask2, done = r_bad, mask, 1.0
                bad.add(a)
            elif a == n:
                r, mask2, done = R_TARGET, mask, 1.0
            else:
                r, mask2, done = r_obs[a], mask | 1 << a, 0.0
            buf_s[ptr], buf_a[ptr], buf_r[ptr], buf_s2[ptr], buf_d[ptr] = bits(mask), a, r, bits(mask2), done
            buf_m2[ptr] = avail_mask(mask2, set())
            ptr = (ptr + 1) % config.buffer
            size = min(size + 1, config.buffer)
            if size >= config.batch:
                idx = rng.integers(0, size, config.batch)
                train_step(model, opt, target_model, jnp.asarray(buf_s[idx]), jnp.asarray(buf_a[idx]),
                           jnp.asarray(buf_r[idx]), jnp.asarray(buf_s2[idx]), jnp.asarray(buf_d[idx]),
                           jnp.asarray(buf_m2[idx]))
                updates += 1
                if updates % config.target_every == 0:
                    nnx.update(target_model, nnx.state(model))
            if ok and a == n:
                break
            if ok:
                mask, bad = mask2, set()
            if len(q.memo) >= query_budget:
                break
    def greedy_choice(mask: int, avail: list[int]) -> int:
        qv = np.asarray(qvalues(model, jnp.asarray(bits(mask))[None]))[0]
        return avail[int(np.argmax(qv[avail]))]

    seq, solved, _ = _walk(q, n, greedy_choice, max_steps=2 * m * m)  # read-off: its queries count too
    return _result(seq, solved, n, w, q, episodes)
