"""Serial revolute chains in standard Denavit-Hartenberg form.

Conventions (fixed project-wide):

* Joint space: ``q``, ``qd``, ``qdd`` [rad, rad/s, rad/s^2], ``tau`` [N m]; ``n`` joints.
* Poses ``T_a_b`` (4, 4) give the pose of frame b in frame a, so ``p_a = T_a_b @ p_b``.
  Rotations ``R_a_b`` (3, 3), positions ``p`` (3,) [m].
* Standard DH (thesis Table 2.1): ``A_i = Rz(theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i)`` with
  ``theta_i = q_i + offset_i``. Frame 0 is the base, frame n the end effector (flange).
* Quaternions are (w, x, y, z) with w >= 0 (the thesis's eta >= 0, Eq. 2.6).
* 6-vectors and Jacobian rows are [linear; angular]; Jacobians are (6, n) in the base frame.
* Inertial parameters per link, thesis order
  ``pi_i = [m, mc_x, mc_y, mc_z, l_xx, l_xy, l_xz, l_yy, l_yz, l_zz]``, first moment and inertia about
  the origin of DH frame i (the frame after A_i), expressed in that frame.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

Array = jax.Array


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class Robot:
    """A serial chain of revolute joints in standard DH form.

    Attributes:
      a: (n,) DH link lengths [m].
      alpha: (n,) DH link twists [rad].
      d: (n,) DH link offsets along z [m].
      offset: (n,) joint-angle offsets, ``theta = q + offset`` [rad].
      lower: (n,) lower joint limits in q [rad]; ``-inf`` for an unlimited joint.
      upper: (n,) upper joint limits in q [rad]; ``+inf`` for an unlimited joint.
      inertial: (n, 10) inertial parameters per link in the DH frames (see module docstring),
        or None when the robot carries no dynamics.
      name: a label (static).
      qd_max: (n,) joint speed limits, ``|qd_i| <= qd_max_i`` [rad/s] (``+inf``: unrated), or None
        when the model has no ratings.
      tau_max: (n,) joint torque limits, ``|tau_i| <= tau_max_i`` [N m] (``+inf``: unrated), or None.
        Both are bounds on the DH joint variables; a sign flip between another joint convention and
        DH (``q_DH = sign q + offset``) leaves a symmetric bound unchanged.
    """

    a: Array
    alpha: Array
    d: Array
    offset: Array
    lower: Array
    upper: Array
    inertial: Array | None = None
    name: str = dataclasses.field(default="robot", metadata=dict(static=True))
    qd_max: Array | None = None
    tau_max: Array | None = None

    @property
    def n(self) -> int:
        """Number of joints (static: taken from the array shape)."""
        return int(self.a.shape[-1])

    @property
    def has_limits(self) -> np.ndarray:
        """(n,) bool: joints whose both limits are finite (host-side, concrete robots only)."""
        return np.isfinite(np.asarray(self.lower)) & np.isfinite(np.asarray(self.upper))

    @staticmethod
    def from_dh(
        a: Any,
        alpha: Any,
        d: Any,
        offset: Any = None,
        lower: Any = None,
        upper: Any = None,
        inertial: Any = None,
        name: str = "robot",
        dtype: Any = None,
        qd_max: Any = None,
        tau_max: Any = None,
    ) -> "Robot":
        """Builds a robot from DH arrays, checking them.

        Args:
          a, alpha, d: (n,) DH parameters [m, rad, m].
          offset: (n,) joint offsets [rad]; zeros if None.
          lower, upper: (n,) joint limits [rad]; unlimited (+-inf) if None.
          inertial: (n, 10) inertial parameters in the DH frames, or None.
          name: label.
          dtype: floating dtype of the arrays; float64 if x64 is enabled, else float32.
          qd_max: (n,) joint speed limits [rad/s] (+inf for an unrated joint), or None.
          tau_max: (n,) joint torque limits [N m] (+inf for an unrated joint), or None.

        Raises:
          ValueError: naming the argument, for unequal lengths, non-finite DH values, NaN limits,
            lower > upper, or speed/torque limits that are not > 0.
        """
        if dtype is None:
            dtype = jnp.float64 if jax.config.jax_enable_x64 else jnp.float32
        arrs = {}
        for key, val in (("a", a), ("alpha", alpha), ("d", d)):
            v = np.asarray(val, dtype=np.float64)
            if v.ndim != 1:
                raise ValueError(f"Robot.from_dh: {key} must be 1-D (n,), got shape {v.shape}")
            if not np.all(np.isfinite(v)):
                raise ValueError(f"Robot.from_dh: {key} contains non-finite values: {v}")
            arrs[key] = v
        n = arrs["a"].shape[0]
        if n == 0:
            raise ValueError("Robot.from_dh: a robot needs at least one joint (a is empty)")
        for key in ("alpha", "d"):
            if arrs[key].shape[0] != n:
                raise ValueError(
                    f"Robot.from_dh: DH arrays must have equal length; a has {n}, {key} has "
                    f"{arrs[key].shape[0]}"
                )
        defaults = {"offset": 0.0, "lower": -np.inf, "upper": np.inf}
        for key, val in (("offset", offset), ("lower", lower), ("upper", upper)):
            v = np.full(n, defaults[key]) if val is None else np.asarray(val, dtype=np.float64)
            if v.shape != (n,):
                raise ValueError(f"Robot.from_dh: {key} must have shape ({n},), got {v.shape}")
            if np.any(np.isnan(v)):
                raise ValueError(f"Robot.from_dh: {key} contains NaN: {v}")
            arrs[key] = v
        if not np.all(np.isfinite(arrs["offset"])):
            raise ValueError(f"Robot.from_dh: offset must be finite, got {arrs['offset']}")
        bad = np.nonzero(arrs["lower"] > arrs["upper"])[0]
        if bad.size:
            raise ValueError(
                f"Robot.from_dh: lower > upper for joint(s) {bad.tolist()}: "
                f"lower={arrs['lower'][bad].tolist()}, upper={arrs['upper'][bad].tolist()}"
            )
        inert = None
        if inertial is not None:
            inert = np.asarray(inertial, dtype=np.float64)
            if inert.shape != (n, 10):
                raise ValueError(f"Robot.from_dh: inertial must have shape ({n}, 10), got {inert.shape}")
            if not np.all(np.isfinite(inert)):
                raise ValueError("Robot.from_dh: inertial contains non-finite values")
            inert = jnp.asarray(inert, dtype)
        ratings = {}
        for key, val in (("qd_max", qd_max), ("tau_max", tau_max)):
            if val is None:
                ratings[key] = None
                continue
            v = np.asarray(val, dtype=np.float64)
            if v.shape != (n,):
                raise ValueError(f"Robot.from_dh: {key} must have shape ({n},), got {v.shape}")
            if not np.all(v > 0):  # also refuses NaN
                raise ValueError(f"Robot.from_dh: {key} must be > 0 (inf for unrated), got {v.tolist()}")
            ratings[key] = jnp.asarray(v, dtype)
        return Robot(
            a=jnp.asarray(arrs["a"], dtype),
            alpha=jnp.asarray(arrs["alpha"], dtype),
            d=jnp.asarray(arrs["d"], dtype),
            offset=jnp.asarray(arrs["offset"], dtype),
            lower=jnp.asarray(arrs["lower"], dtype),
            upper=jnp.asarray(arrs["upper"], dtype),
            inertial=inert,
            name=name,
            qd_max=ratings["qd_max"],
            tau_max=ratings["tau_max"],
        )

    def astype(self, dtype: Any) -> "Robot":
        """Returns the same robot with every array cast to ``dtype``."""
        return jax.tree_util.tree_map(lambda x: jnp.asarray(x, dtype), self)


def check_q(robot: Robot, q: Array, name: str = "q") -> Array:
    """Checks a single joint vector at trace time and returns it as an array.

    Args:
      robot: the chain.
      q: (n,) joint vector.
      name: argument name for the error message.

    Raises:
      ValueError: if ``q`` is not (n,) or (when concrete) contains NaN/inf.
    """
    q = jnp.asarray(q)
    if q.shape != (robot.n,):
        raise ValueError(f"{name} must have shape ({robot.n},) for robot '{robot.name}', got {q.shape}")
    if not jnp.issubdtype(q.dtype, jnp.floating):
        q = q.astype(robot.a.dtype)
    if not isinstance(q, jax.core.Tracer) and not np.all(np.isfinite(np.asarray(q))):
        raise ValueError(f"{name} contains NaN or inf: {np.asarray(q)}")
    return q
