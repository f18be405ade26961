"""Backends of the batched entry points: their names, the input checks and the one "auto" rule table.

Three batched computations come in several implementations of the same maths:

* ``"fk_jacobian"``: :func:`jaxclutter.kinematics.position_and_jacobian_batch`;
* ``"clik"``: :func:`jaxclutter.ik.clik_rollout_batch`;
* ``"labeller"``: the chapter-5 batch labeller ``labels.make_jitted_labeller`` of the workspace package.

Backends (:data:`BACKENDS`): ``"pallas"`` a hand-written Pallas (Triton) kernel, GPU only (or
``interpret=True`` for tests); ``"lanes"`` the same lane-wise code (:mod:`jaxclutter.core.lanes`) as
ordinary XLA operations; ``"vmap"`` ``jax.vmap`` of the single-instance function. ``"auto"`` asks
:func:`auto_backend`, which walks :data:`RULES` top to bottom and takes the first row of the
computation whose conditions all hold. The rows encode where each backend was measured faster
(numbers and commands: RESULTS.md, "Throughput: FK + Jacobian and CLIK" and "Throughput of
``label_pairs``"); a traced robot or config always gets ``"vmap"``, since the kernels compile the
robot's DH constants and the config's gains in.

Example::

    >>> from jaxclutter import backends
    >>> backends.auto_backend("clik", platform="cpu", n=7)
    'lanes'
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp

from jaxclutter.robot import Array, Robot

BACKENDS = ("auto", "pallas", "lanes", "vmap")
"""Backend names accepted by the batched entry points."""

LAYOUTS = ("aos", "soa")
"""Batch layouts of :func:`check_batch`: batch first (B, n) or batch last (n, B)."""

OPERATIONS = ("fk_jacobian", "clik", "labeller")
"""The computations that have an "auto" rule (module docstring)."""


@dataclasses.dataclass(frozen=True)
class Rule:
    """One row of :data:`RULES`: ``backend`` for ``op`` when every condition that is not None holds.

    Attributes:
      op: one of :data:`OPERATIONS`.
      backend: "pallas", "lanes" or "vmap".
      platform: ``jax.default_backend()`` must equal it ("cpu", "gpu", ...), or None for any.
      concrete: whether robot and config must be concrete (True) or traced (False), or None for either.
      layout: the batch layout ("aos" / "soa"), or None for any.
      min_joints: the chain needs at least this many joints, or None.
      secondary: the CLIK secondary objective, or None for any.
    """

    op: str
    backend: str
    platform: str | None = None
    concrete: bool | None = None
    layout: str | None = None
    min_joints: int | None = None
    secondary: str | None = None

    def matches(self, op: str, platform: str, concrete: bool, layout: str | None, n: int | None,
                secondary: str | None) -> bool:
        """True when the row is for ``op`` and all its conditions hold for these facts."""
        return (self.op == op
                and (self.platform is None or self.platform == platform)
                and (self.concrete is None or self.concrete == concrete)
                and (self.layout is None or self.layout == layout)
                and (self.min_joints is None or (n is not None and n >= self.min_joints))
                and (self.secondary is None or self.secondary == secondary))


RULES: tuple[Rule, ...] = (
    # FK + Jacobian: the kernel only in the batch-last layout (batch-first writes are strided and
    # lose to vmap); XLA's vmap everywhere else, CPU included.
    Rule("fk_jacobian", "pallas", platform="gpu", concrete=True, layout="soa"),
    Rule("fk_jacobian", "vmap"),
    # CLIK rollouts: the kernel on a GPU for chains of more than 3 joints, and for shorter chains with
    # the manipulability objective; vmap for the other short-chain cases; the lane-wise scan off the GPU.
    Rule("clik", "vmap", concrete=False),
    Rule("clik", "pallas", platform="gpu", min_joints=4),
    Rule("clik", "pallas", platform="gpu", secondary="manipulability"),
    Rule("clik", "vmap", platform="gpu"),
    Rule("clik", "lanes"),
    # Chapter-5 labeller (3-joint arm, three rollouts per pair): lane-wise on the CPU, vmap elsewhere.
    Rule("labeller", "lanes", platform="cpu"),
    Rule("labeller", "vmap"),
)
"""The "auto" rule table (first matching row wins; each computation ends in a catch-all row)."""


def rule_for(op: str, *, platform: str | None = None, concrete: bool = True, layout: str | None = None,
             n: int | None = None, secondary: str | None = None) -> Rule:
    """The first row of :data:`RULES` that applies.

    Args:
      op: one of :data:`OPERATIONS`.
      platform: the platform to decide for; default ``jax.default_backend()`` (read at call time).
      concrete: False when the robot or the config is traced (a ``jit`` argument).
      layout: batch layout ("fk_jacobian"). n: number of joints. secondary: CLIK secondary objective.

    Raises:
      ValueError: for an unknown ``op``.
    """
    if op not in OPERATIONS:
        raise ValueError(f"op must be one of {OPERATIONS}, got {op!r}")
    platform = jax.default_backend() if platform is None else platform
    for rule in RULES:
        if rule.matches(op, platform, concrete, layout, n, secondary):
            return rule
    raise AssertionError(f"RULES has no catch-all row for {op!r}")  # pragma: no cover (table invariant)


def auto_backend(op: str, **facts) -> str:
    """The backend "auto" resolves to: ``rule_for(op, **facts).backend`` (same arguments)."""
    return rule_for(op, **facts).backend


def is_concrete(*trees) -> bool:
    """True when no leaf of the pytrees is traced (so it can be compiled into a kernel)."""
    return not any(isinstance(x, jax.core.Tracer) for t in trees for x in jax.tree_util.tree_leaves(t))


def check_backend(backend: str) -> None:
    """Raises a ValueError for a backend name not in :data:`BACKENDS`."""
    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")


def check_batch(robot: Robot, q: Array, layout: str, name: str = "q") -> Array:
    """Checks a batch of joint vectors and returns it as a float array.

    Args:
      robot: the chain. q: (B, n) ("aos") or (n, B) ("soa") joint angles [rad].
      layout: one of :data:`LAYOUTS`. name: argument name for the messages.

    Raises:
      ValueError: wrong layout name, shape, integer dtype, or (when concrete) NaN/inf.
    """
    if layout not in LAYOUTS:
        raise ValueError(f"layout must be one of {LAYOUTS}, got {layout!r}")
    q = jnp.asarray(q)
    want = f"(B, {robot.n})" if layout == "aos" else f"({robot.n}, B)"
    axis = 1 if layout == "aos" else 0
    if q.ndim != 2 or q.shape[axis] != robot.n:
        raise ValueError(f"{name} must have shape {want} for layout {layout!r} of a {robot.n}-joint robot, "
                         f"got {q.shape}")
    if not jnp.issubdtype(q.dtype, jnp.floating):
        raise ValueError(f"{name} must be a float array, got dtype {q.dtype}")
    if not isinstance(q, jax.core.Tracer):
        with jax.ensure_compile_time_eval():  # a concrete q closed over inside jit: still checked eagerly
            finite = bool(jnp.isfinite(q).all())  # on the device: only the flag comes back
        if not finite:
            raise ValueError(f"{name} contains NaN or inf")
    return q


def check_kernel_launch(block: int, interpret: bool, x) -> None:
    """Checks a Pallas (Triton) launch: ``block`` a power of 2, and a GPU or interpret mode when the
    kernel is called eagerly (``x`` concrete). Under ``jit`` (``x`` traced) the platform is not checked:
    the trace may be lowered for another one, e.g. ``.lower(lowering_platforms=("cuda",))`` on a CPU host.

    Raises:
      ValueError: naming what is wrong.
    """
    if block < 1 or block & (block - 1):
        raise ValueError(f"block must be a power of 2, got {block}")
    if not interpret and jax.default_backend() != "gpu" and not isinstance(x, jax.core.Tracer):
        raise ValueError(f"backend='pallas' needs a GPU (default backend here: {jax.default_backend()!r}); "
                         "use backend='auto' or 'vmap', or interpret=True for testing")
