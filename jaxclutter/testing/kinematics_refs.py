"""Independent references and random models for the kinematics tests and agreement experiment.

Nothing here uses jaxclutter's JAX kinematics: the references are Pinocchio, pytorch-kinematics,
MuJoCo (all fed the URDF from :func:`jaxclutter.to_urdf` or a robot file), the package's NumPy DH
chain (:mod:`jaxclutter.kinematics.numpy_fk`, itself tested against Pinocchio) and a NumPy product of
a robot's placements and joint motions (any chain), so a bug in the JAX recursion cannot hide in its
own reference.
"""

from __future__ import annotations

import numpy as np

from jaxclutter.kinematics import numpy_fk
from jaxclutter.robot import Robot

__all__ = ["TOL_PIN", "TOL_PK", "TOL_NUMPY", "TOL_AUTODIFF", "TOL_FD", "FD_STEP", "TOL_F32", "N_RANDOM_ROBOTS",
           "random_dh_robot", "random_inertial", "random_q", "numpy_dh_fk", "numpy_jacobian", "numpy_chain_fk",
           "numpy_chain_jacobian", "PinocchioRef",
           "PinocchioChainRef", "PytorchKinematicsRef", "skew_to_vec", "jitted"]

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


def _joint_motion(axis: np.ndarray, q: float, revolute: bool) -> np.ndarray:
    """(4, 4) Rodrigues rotation about a unit axis, or a translation along it."""
    a = np.asarray(axis, float) / np.linalg.norm(axis)
    T = np.eye(4)
    if revolute:
        K = np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])
        T[:3, :3] = np.eye(3) + np.sin(q) * K + (1.0 - np.cos(q)) * K @ K
    else:
        T[:3, 3] = a * q
    return T


def numpy_chain_fk(robot: Robot, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Joint frames (n, 4, 4) and the tool frame (4, 4) in the world by multiplying 4x4 matrices of
    the robot's placements and joint motions (Rodrigues), independent of the step-frame recursion."""
    T = np.asarray(robot.T_base, float)
    frames = []
    for i in range(robot.n):
        T = T @ np.asarray(robot.T_parent_joint[i], float) @ _joint_motion(np.asarray(robot.axis[i]), q[i],
                                                                            bool(robot.revolute[i]))
        frames.append(T)
    return np.stack(frames), T @ np.asarray(robot.T_tool, float)


def numpy_chain_jacobian(robot: Robot, q: np.ndarray) -> np.ndarray:
    """(6, n) geometric Jacobian at the tool origin from :func:`numpy_chain_fk`: revolute column
    ``[a x (p_tool - p_i); a]``, prismatic ``[a; 0]`` with a the world axis through joint frame i's origin."""
    frames, tool = numpy_chain_fk(robot, q)
    cols = []
    for i, F in enumerate(frames):
        a = F[:3, :3] @ np.asarray(robot.axis[i], float)
        cols.append(np.concatenate([np.cross(a, tool[:3, 3] - F[:3, 3]), a]) if robot.revolute[i]
                    else np.concatenate([a, np.zeros(3)]))
    return np.stack(cols, axis=1)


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


class PinocchioChainRef:
    """Pinocchio on a robot file: the joints outside our chain locked at q = 0 (``buildReducedModel``,
    which also lumps their links' inertias into the moving parents, as our importer does), every
    result expressed in our base frame (the chain's ``link_names[0]``) and in our joint order.

    Continuous joints (nq = 2 in Pinocchio: cos, sin) are mapped from our angles. With ``in_world``
    the results stay in Pinocchio's world frame (the URDF's root), for robots exported with ``T_base``.
    """

    def __init__(self, urdf: str, robot: Robot, in_world: bool = False):
        import pinocchio as pin

        self.pin = pin
        full = pin.buildModelFromXML(urdf)
        keep = set(robot.joint_names)
        lock = [full.getJointId(nm) for nm in full.names[1:] if nm not in keep]
        self.model = pin.buildReducedModel(full, lock, pin.neutral(full)) if lock else full
        self.data = self.model.createData()
        m = self.model
        self.jid = [m.getJointId(nm) for nm in robot.joint_names]
        if any(j >= m.njoints for j in self.jid):
            raise KeyError(f"joints {robot.joint_names} not all in the Pinocchio model")
        self.vidx = [m.idx_vs[j] for j in self.jid]
        self.tool = m.getFrameId(robot.tool_name)
        self.base = m.getFrameId(robot.link_names[0])
        if self.tool >= m.nframes or self.base >= m.nframes:
            raise KeyError(f"frames {robot.tool_name} / {robot.link_names[0]} not in the Pinocchio model")
        pin.framesForwardKinematics(m, self.data, pin.neutral(m))
        # constant: everything above the base is locked
        self.T_world_base = np.eye(4) if in_world else self.data.oMf[self.base].homogeneous.copy()
        self.n = robot.n

    def q_pin(self, q: np.ndarray) -> np.ndarray:
        m = self.model
        out = self.pin.neutral(m)
        for k, j in enumerate(self.jid):
            iq = m.idx_qs[j]
            if m.nqs[j] == 2:
                out[iq:iq + 2] = [np.cos(q[k]), np.sin(q[k])]
            else:
                out[iq] = q[k]
        return out

    def v_pin(self, v: np.ndarray) -> np.ndarray:
        out = np.zeros(self.model.nv)
        out[self.vidx] = v
        return out

    @property
    def gravity_in_base(self) -> np.ndarray:
        """(3,) Pinocchio's gravity in our base frame: the g0 to give our dynamics."""
        return self.T_world_base[:3, :3].T @ np.asarray(self.model.gravity.linear)

    def fk_jac(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(T_base_tool (4, 4), J (6, n) [linear; angular] at the tool origin, base axes)."""
        pin, m, d = self.pin, self.model, self.data
        qp = self.q_pin(np.asarray(q, float))
        pin.computeJointJacobians(m, d, qp)
        pin.updateFramePlacements(m, d)
        Rb = self.T_world_base[:3, :3]
        T = np.linalg.inv(self.T_world_base) @ d.oMf[self.tool].homogeneous
        J = np.asarray(pin.getFrameJacobian(m, d, self.tool, pin.LOCAL_WORLD_ALIGNED)).reshape(6, m.nv)[:, self.vidx]
        return T, np.concatenate([Rb.T @ J[:3], Rb.T @ J[3:]])

    def rnea(self, q, qd, qdd) -> np.ndarray:
        tau = self.pin.rnea(self.model, self.data, self.q_pin(q), self.v_pin(qd), self.v_pin(qdd))
        return np.asarray(tau)[self.vidx]

    def mass_matrix(self, q) -> np.ndarray:
        M = np.asarray(self.pin.crba(self.model, self.data, self.q_pin(q)))
        M = np.triu(M) + np.triu(M, 1).T
        return M[np.ix_(self.vidx, self.vidx)]

    def regressor(self, q, qd, qdd) -> np.ndarray:
        """(n, 10 n) in our parameter order (thesis order per link, our joint order)."""
        from jaxclutter.dynamics.inertia import PIN_ORDER

        Y = np.asarray(self.pin.computeJointTorqueRegressor(self.model, self.data, self.q_pin(q), self.v_pin(qd),
                                                             self.v_pin(qdd)))
        cols = [10 * v + PIN_ORDER for v in self.vidx]  # joint v's parameters, pinocchio -> thesis order
        return np.concatenate([Y[np.ix_(self.vidx, c)] for c in cols], axis=1)

    def inertial(self) -> np.ndarray:
        """(n, 10) the reduced model's joint inertias, thesis order, about the joint frames."""
        from jaxclutter.dynamics.inertia import PIN_ORDER

        return np.stack([np.asarray(self.model.inertias[j].toDynamicParameters())[PIN_ORDER] for j in self.jid])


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
    """``jax.jit(f)`` for ``f(robot, *args)``, compiled once per shape: the static labels (name,
    joint and link names, DH record) are replaced by fixed ones and the ratings and joint-side terms
    (``qd_max``, ``tau_max``, ``armature``, ``damping``, ``friction``, which no kinematics or rigid-body
    dynamics reads) dropped, so robots of equal n and joint types share one compilation (the robot is then traced: the general form of :mod:`jaxclutter.core.chain`). For loops in tests; the
    eager path is tested separately against it."""
    import dataclasses

    import jax

    if f not in _JIT_CACHE:
        _JIT_CACHE[f] = jax.jit(f)
    g = _JIT_CACHE[f]

    def call(robot, *args):
        return g(dataclasses.replace(robot, name="jitted", joint_names=(), link_names=(), tool_name="t", dh=None,
                                     dropped_joints=(), notes=(), qd_max=None, tau_max=None, armature=None,
                                     damping=None, friction=None), *args)

    return call
