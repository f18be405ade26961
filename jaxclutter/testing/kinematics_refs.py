"""Independent references and random models for the kinematics tests and agreement experiment.

Nothing here uses jaxclutter's JAX kinematics: the references are Pinocchio, pytorch-kinematics,
MuJoCo (all fed the URDF from :func:`jaxclutter.to_urdf`) and the package's NumPy DH chain
(:mod:`jaxclutter.kinematics.numpy_fk`, itself tested against Pinocchio), so a bug in the JAX
recursion cannot hide in its own reference.
"""

from __future__ import annotations

import numpy as np

from jaxclutter.kinematics import numpy_fk
from jaxclutter.robot import Robot

__all__ = ["TOL_PIN", "TOL_PK", "TOL_NUMPY", "TOL_AUTODIFF", "TOL_FD", "FD_STEP", "TOL_F32", "N_RANDOM_ROBOTS",
           "random_dh_robot", "random_inertial", "random_q", "numpy_dh_fk", "numpy_jacobian", "PinocchioRef",
           "PytorchKinematicsRef", "skew_to_vec", "jitted"]

# --- Named tolerances (float64 unless stated) ------------------------------------------------
TOL_PIN = 1e-12
"""Pinocchio works in float64 on the same URDF; our URDF prints 17 significant digits, so the two
chains differ only by float64 round-off accumulated over <= 8 joints (measured max 2.9e-15)."""

TOL_PK = 3e-6
"""pytorch-kinematics parses URDF origins in float32 (about 4e-7 from Pinocchio, anchors.md) even
when the chain is cast to float64 afterwards: rpy rounded by ~1e-7 rad times lever arms of up to a
few metres, over <= 8 joints. Measured max over 26 robots x 200 q: 8.8e-7 (T), 1.1e-6 (J)
(experiments/kinematics_agreement.py), so 3e-6 is ~1e-6 with a margin of under 3x."""

TOL_NUMPY = 1e-12
"""Plain NumPy 4x4 DH product in float64: round-off only."""

TOL_AUTODIFF = 1e-12
"""Analytic Jacobian vs jax.jacfwd of FK in float64: same function, two derivation routes."""

TOL_FD = 1e-7
"""Central differences with step 1e-5 in float64: truncation O(h^2) ~ 1e-10 times the third
derivative (lengths ~1 m) plus round-off eps/h ~ 2e-11; 1e-7 leaves a wide margin yet catches any
wrong column (errors of order 1e-1)."""

FD_STEP = 1e-5

TOL_F32 = 2e-5
"""float32 results vs the float64 ones: ~1e-7 relative per operation over <= 8 joints of ~1 m."""

N_RANDOM_ROBOTS = 24
"""Seeded random DH robots in the sweeps; seeds 0..7 have n = 1..8, the rest random n in 1..8."""


# --- Random models ----------------------------------------------------------------------------
def random_dh_robot(seed: int, inertial: bool = False) -> Robot:
    """A random revolute DH chain in float64.

    ``a``, ``d`` in [-0.5, 0.5] m, ``alpha``, ``offset`` in [-pi, pi]. Seeds 0..7 give n = seed + 1,
    others a random n in 1..8. Limits are random finite intervals on about half the joints.
    """
    rng = np.random.default_rng(1000 + seed)
    n = seed + 1 if seed < 8 else int(rng.integers(1, 9))
    a = rng.uniform(-0.5, 0.5, n)
    d = rng.uniform(-0.5, 0.5, n)
    alpha = rng.uniform(-np.pi, np.pi, n)
    offset = rng.uniform(-np.pi, np.pi, n)
    limited = rng.random(n) < 0.5
    lo = np.where(limited, rng.uniform(-3.0, -0.5, n), -np.inf)
    hi = np.where(limited, rng.uniform(0.5, 3.0, n), np.inf)
    pi_dh = random_inertial(rng, n) if inertial else None
    return Robot.from_dh(a, alpha, d, offset, lo, hi, inertial=pi_dh, name=f"random{seed}",
                         dtype=np.float64)


def random_inertial(rng: np.random.Generator, n: int) -> np.ndarray:
    """(n, 10) physically valid inertial parameters in the thesis order, about the DH frames.

    Each link is a solid box of random mass and size, randomly rotated and placed: its inertia at
    the centre of mass is positive definite and satisfies the triangle inequality, as MuJoCo
    requires. It is then moved to the frame origin with the parallel-axis theorem.
    """
    out = np.zeros((n, 10))
    for i in range(n):
        m = rng.uniform(0.2, 3.0)
        sx, sy, sz = rng.uniform(0.03, 0.3, 3)
        I_box = m / 12 * np.diag([sy**2 + sz**2, sx**2 + sz**2, sx**2 + sy**2])
        Q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        I_c = Q @ I_box @ Q.T
        c = rng.uniform(-0.2, 0.2, 3)
        L = I_c + m * (c @ c * np.eye(3) - np.outer(c, c))
        out[i] = [m, *(m * c), L[0, 0], L[0, 1], L[0, 2], L[1, 1], L[1, 2], L[2, 2]]
    return out


def random_q(robot: Robot, rng: np.random.Generator, count: int) -> np.ndarray:
    """(count, n) random joints inside the limits ([-pi, pi] where unlimited), float64."""
    lo = np.where(np.isfinite(np.asarray(robot.lower)), np.asarray(robot.lower), -np.pi)
    hi = np.where(np.isfinite(np.asarray(robot.upper)), np.asarray(robot.upper), np.pi)
    return rng.uniform(lo, hi, (count, robot.n))


# --- NumPy reference ----------------------------------------------------------------------------
def numpy_dh_fk(robot: Robot, q: np.ndarray) -> np.ndarray:
    """(n + 1, 4, 4) frames 0..n of one configuration q (n,), float64 (:func:`numpy_fk.dh_frames`)."""
    return numpy_fk.dh_frames(robot, q)


def numpy_jacobian(robot: Robot, q: np.ndarray) -> np.ndarray:
    """(6, n) geometric Jacobian at q (n,), float64: column i = [z_{i-1} x (p_n - p_{i-1}); z_{i-1}]
    (:func:`numpy_fk.dh_position_and_jacobian`)."""
    return numpy_fk.dh_position_and_jacobian(robot, q)[2]


# --- Library references on the exported URDF -----------------------------------------------------
class PinocchioRef:
    """Pinocchio model built from a URDF string; FK/Jacobian of frame ``ee_link``."""

    def __init__(self, urdf: str, frame: str = "ee_link"):
        import pinocchio as pin

        self.pin = pin
        self.model = pin.buildModelFromXML(urdf)
        self.data = self.model.createData()
        self.fid = self.model.getFrameId(frame)
        if self.fid >= self.model.nframes:
            raise KeyError(f"frame {frame} not in the Pinocchio model")

    def fk_jac(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(T (4, 4), J (6, n) [linear; angular], LOCAL_WORLD_ALIGNED = base axes at the ee point)."""
        pin = self.pin
        q = np.asarray(q, float)
        pin.forwardKinematics(self.model, self.data, q)
        pin.updateFramePlacements(self.model, self.data)
        T = self.data.oMf[self.fid].homogeneous.copy()
        J = pin.computeFrameJacobian(self.model, self.data, q, self.fid, pin.LOCAL_WORLD_ALIGNED)
        return T, np.asarray(J).reshape(6, self.model.nv).copy()  # n = 1 comes back as (6,)


class PytorchKinematicsRef:
    """pytorch-kinematics serial chain (float64 after parsing) from a URDF string, end ``ee_link``."""

    def __init__(self, urdf: str, end: str = "ee_link"):
        import pytorch_kinematics as pk
        import torch

        self.torch = torch
        self.chain = pk.build_serial_chain_from_urdf(urdf.encode(), end).to(dtype=torch.float64)

    def fk_jac(self, qs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Batched: qs (B, n) -> (T (B, 4, 4), J (B, 6, n))."""
        th = self.torch.as_tensor(np.asarray(qs, float), dtype=self.torch.float64)
        T = self.chain.forward_kinematics(th).get_matrix().numpy()
        J = self.chain.jacobian(th).numpy()
        return T, J


def skew_to_vec(S: np.ndarray) -> np.ndarray:
    """(3,) vector of a (3, 3) skew matrix (its antisymmetric part)."""
    A = 0.5 * (S - S.T)
    return np.array([A[2, 1], A[0, 2], A[1, 0]])


# --- Compiled wrappers (speed only) ---------------------------------------------------------------
_JIT_CACHE: dict = {}


def jitted(f):
    """``jax.jit(f)`` for ``f(robot, *args)``, compiled once per shape: the static robot name is
    replaced by a fixed one so robots of equal n share one compilation. For loops in tests; the
    eager path is tested separately against it."""
    import dataclasses

    import jax

    if f not in _JIT_CACHE:
        _JIT_CACHE[f] = jax.jit(f)
    g = _JIT_CACHE[f]

    def call(robot, *args):
        return g(dataclasses.replace(robot, name="jitted"), *args)

    return call
