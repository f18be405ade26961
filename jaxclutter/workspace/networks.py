"""Networks of the chapter-5 evaluation: one tanh MLP (Eq. 5.2-5.4) over a named input encoding.

:class:`Net` maps u = [q0; goal] (Eq. 5.2) through a fixed, parameter-free encoding and 4 linear
layers (3 hidden, tanh, ``W ~ N(0, 1/n_in)`` as Eq. 5.3, which the thesis calls Xavier and Flax
LeCun-normal) to ``n_out`` outputs: 8 logits (Table 5.1 classes c_i at index i - 1, softmax Eq. 5.4,
trained on the negative log-likelihood of Eq. 5.5, :func:`jaxclutter.learn.softmax_ce`) or 3 margins
(:mod:`jaxclutter.workspace.margins`). Encodings (:data:`ENCODINGS`):

* ``raw`` (planar3): the thesis's input, u scaled to [-1, 1] (:data:`INPUT_SCALE`).
* ``kinematic`` (planar3): ``raw`` plus fixed, parameter-free functions of u, so the first layer need
  not learn the arm's forward kinematics: cos/sin of the absolute link angles, the start
  end-effector position and the goal offset from it (both over the 3 m reach).
* ``segment`` (planar3): ``kinematic`` plus the goal radius, the distance from the base of the
  straight task-space segment from the start end effector to the goal (every CLIK rollout of the
  three algorithms tracks that segment: the null-space terms leave the task velocity unchanged) and
  cos/sin of the relative joint angles q2, q3 (on which w_m depends).
* ``raw_jaco2`` / ``kinematic_jaco2`` (Jaco2, u = [q0 (7); goal (3)]): u scaled by the sampling box;
  the kinematic one adds cos/sin of every joint, the goal's offset from the shoulder and its norm.
"""

from __future__ import annotations

from typing import Sequence

import jax
import jax.numpy as jnp
import numpy as np
from flax import nnx

INPUT_SCALE = np.array([np.deg2rad(120.0)] * 3 + [3.0, 3.0], np.float32)
"""planar3's u = [q0; goal] is divided by this (joint limit [rad], goal extent [m]): inputs in [-1, 1]."""

_List = getattr(nnx, "List", list)  # nnx.List since flax 0.12; a plain list before

_SHOULDER = np.array([0.0, 0.0, 0.2755], np.float32)  # jaco2.SHOULDER (no import cycle)
_JACO2_SCALE = np.array([np.pi] * 7 + [1.0, 1.0, 1.0], np.float32)


def _raw(u: jax.Array) -> jax.Array:
    return u / jnp.asarray(INPUT_SCALE, u.dtype)


def _kinematic(u: jax.Array) -> jax.Array:
    x = _raw(u)
    phi = jnp.cumsum(u[..., :3], axis=-1)  # absolute link angles of the planar arm
    c, s = jnp.cos(phi), jnp.sin(phi)
    p = jnp.stack([c.sum(-1), s.sum(-1)], axis=-1) / 3.0  # end effector at q0, 1 m links, / reach
    return jnp.concatenate([x, c, s, p, x[..., 3:] - p], axis=-1)


def _segment(u: jax.Array) -> jax.Array:
    x = _kinematic(u)
    phi = jnp.cumsum(u[..., :3], axis=-1)
    p = jnp.stack([jnp.cos(phi).sum(-1), jnp.sin(phi).sum(-1)], -1)
    g = u[..., 3:5]
    d = g - p
    t = jnp.clip(-(p * d).sum(-1, keepdims=True) / jnp.maximum((d * d).sum(-1, keepdims=True), 1e-6), 0.0, 1.0)
    dmin = jnp.linalg.norm(p + t * d, axis=-1, keepdims=True)
    radius = jnp.linalg.norm(g, axis=-1, keepdims=True)
    return jnp.concatenate([x, radius / 3, dmin / 3, jnp.cos(u[..., 1:3]), jnp.sin(u[..., 1:3])], -1)


def _jaco2_kinematic(u: jax.Array) -> jax.Array:
    x = u / jnp.asarray(_JACO2_SCALE, u.dtype)
    off = u[..., 7:10] - jnp.asarray(_SHOULDER, u.dtype)
    return jnp.concatenate([x, jnp.cos(u[..., :7]), jnp.sin(u[..., :7]), off,
                            jnp.linalg.norm(off, axis=-1, keepdims=True)], -1)


ENCODINGS = {
    "raw": (5, _raw),
    "kinematic": (5, _kinematic),
    "segment": (5, _segment),
    "raw_jaco2": (10, lambda u: u / jnp.asarray(_JACO2_SCALE, u.dtype)),
    "kinematic_jaco2": (10, _jaco2_kinematic),
}
"""name -> (width of u, encoding function u (..., width) -> features (..., f))."""


def encoding_width(encoding: str) -> tuple[int, int]:
    """(width of u, number of encoded features) of an encoding."""
    if encoding not in ENCODINGS:
        raise ValueError(f"encoding must be one of {sorted(ENCODINGS)}, got {encoding!r}")
    w, fn = ENCODINGS[encoding]
    return w, int(jax.eval_shape(fn, jax.ShapeDtypeStruct((1, w), jnp.float32)).shape[-1])


class Net(nnx.Module):
    """u (..., width) -> (..., n_out): encoding, 3 tanh hidden layers, a linear output (Eq. 5.2-5.4).

    Args:
      hidden: the 3 hidden widths. encoding: a key of :data:`ENCODINGS`. n_out: 8 (class logits) or
      3 (margins). rngs: NNX random streams.
    """

    def __init__(self, hidden: Sequence[int], encoding: str, n_out: int = 8, *, rngs: nnx.Rngs):
        self.width, n_in = encoding_width(encoding)
        if len(hidden) != 3 or min(hidden) < 1:
            raise ValueError(f"hidden must give 3 positive widths (4 layers), got {tuple(hidden)}")
        self.encoding = encoding
        init = nnx.initializers.lecun_normal()  # Eq. (5.3): variance 1 / n_in
        sizes = (n_in, *hidden, n_out)
        self.layers = _List([nnx.Linear(a, b, kernel_init=init, rngs=rngs) for a, b in zip(sizes[:-1], sizes[1:])])

    def __call__(self, u: jax.Array) -> jax.Array:
        x = ENCODINGS[self.encoding][1](u)
        for layer in self.layers[:-1]:
            x = jnp.tanh(layer(x))
        return self.layers[-1](x)


def n_parameters(model: nnx.Module) -> int:
    """Number of trainable scalars."""
    return int(sum(np.prod(x.shape) for x in jax.tree_util.tree_leaves(nnx.state(model, nnx.Param))))
