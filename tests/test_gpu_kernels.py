"""The Pallas kernels compiled for and run on a GPU, against the float64 NumPy references.

Run with ``pytest -m gpu`` on a machine with a CUDA GPU; without one every test here is skipped
(``conftest.py`` skips items marked ``gpu``). The same kernels in interpret mode, and their CUDA
lowering, are tested on the CPU in tests/test_batched.py.

* FK + Jacobian (``position_and_jacobian_batch(backend="pallas")``), both layouts, float32, against
  the NumPy DH product and NumPy Jacobian (``_kin_refs``) in float64, and on URDF arms (the Panda, the
  TIAGo++ torso and left arm with its prismatic joint) against the NumPy product of their placements;
* CLIK rollouts (``clik_rollout_batch(backend="pallas")``), float32, every step of the kernel's
  trajectory against one float64 NumPy step of Eq. (2.27) from the same configuration
  (``test_clik.numpy_clik_step``), so rounding does not accumulate over the horizon.
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np
import pytest

from jaxclutter import backends, robots
from jaxclutter.ik import CLIKConfig, clik_rollout_batch
from jaxclutter.kinematics import position_and_jacobian_batch

import _arms
import _kin_refs
from test_clik import numpy_clik_step

pytestmark = pytest.mark.gpu

TOL_GPU_FKJ = 5e-6
"""float32 kernel vs float64 NumPy, FK + J of chains up to ~2 m: up to 8 joints of float32 rounding
(eps 1.2e-7) in the sin/cos polynomials and the recursion, O(1) values; the same kernel in interpret
mode on the CPU measured <= 4.1e-7 on these robots (GPU FMA contraction changes rounding, not its size)."""

TOL_GPU_CLIK_STEP = 1e-4
"""One float32 kernel step vs the float64 NumPy step from the same (float32) configuration [rad]:
float32 rounding of J, the error and the damped solve (condition up to ~1e2 here), plus the NumPy
reference's central-difference manipulability gradient; the same kernel in interpret mode on the CPU
measured <= 1.3e-5 (Jaco2 pose, 64 starts x 6 steps)."""

BATCH = 1000 + 37  # several kernel programs and a partial last block


def _robots():
    return [("jaco2", robots.jaco2), ("planar3", robots.planar3),
            ("random8", lambda dt: _kin_refs.random_dh_robot(7).astype(dt)),
            ("panda", lambda dt: _arms.arm("panda", dt)), ("tiago_left", lambda dt: _arms.arm("tiago_left", dt))]


def _numpy_fk_jac(robot64, q):
    if robot64.dh is not None:
        return _kin_refs.numpy_dh_fk(robot64, q)[-1], _kin_refs.numpy_jacobian(robot64, q)
    return _kin_refs.numpy_chain_fk(robot64, q)[1], _kin_refs.numpy_chain_jacobian(robot64, q)


@pytest.mark.parametrize("layout", ["aos", "soa"])
@pytest.mark.parametrize("name,make", _robots(), ids=lambda x: x if isinstance(x, str) else "")
def test_fk_jacobian_kernel_on_gpu_matches_numpy(name, make, layout):
    robot32, robot64 = make(jnp.float32), make(jnp.float64)
    q = _kin_refs.random_q(robot64, np.random.default_rng(11), BATCH)
    x = jnp.asarray(q if layout == "aos" else q.T, jnp.float32)
    p, R, J = (np.asarray(o, np.float64) for o in
               position_and_jacobian_batch(robot32, x, layout=layout, backend="pallas"))
    if layout == "soa":
        p, R, J = (np.moveaxis(o, -1, 0) for o in (p, R, J))
    q32 = np.asarray(x if layout == "aos" else x.T, np.float64)  # the angles the kernel saw
    for b in range(0, BATCH, 37):
        T, J_ref = _numpy_fk_jac(robot64, q32[b])
        np.testing.assert_allclose(p[b], T[:3, 3], atol=TOL_GPU_FKJ)
        np.testing.assert_allclose(R[b], T[:3, :3], atol=TOL_GPU_FKJ)
        np.testing.assert_allclose(J[b], J_ref, atol=TOL_GPU_FKJ)
    assert backends.auto_backend("fk_jacobian", layout=layout) == ("pallas" if layout == "soa" else "vmap")


CLIK_CASES = [("jaco2", "pose", s) for s in ("none", "manipulability", "joint_limits")] + \
             [("planar3", "position2d", s) for s in ("none", "manipulability", "joint_limits")] + \
             [("panda", "pose", "manipulability"), ("tiago_left", "position", "joint_limits")]


@pytest.mark.parametrize("name,task,secondary", CLIK_CASES)
def test_clik_kernel_on_gpu_matches_numpy_steps(name, task, secondary):
    make = dict(_robots())[name]
    robot32, robot64 = make(jnp.float32), make(jnp.float64)
    rng = np.random.default_rng(12)
    q0 = _kin_refs.random_q(robot64, rng, BATCH) if name in _arms.ARMS else rng.uniform(-1.5, 1.5, (BATCH, robot64.n))
    if task == "pose":
        quat = rng.normal(size=(BATCH, 4))
        goal = np.concatenate([rng.uniform(-0.4, 0.4, (BATCH, 3)), quat / np.linalg.norm(quat, axis=1, keepdims=True)], 1)
    else:
        goal = rng.uniform(-2.0, 2.0, (BATCH, 2 if task == "position2d" else 3))
    cfg = CLIKConfig(horizon=6, task=task, secondary=secondary)
    out = clik_rollout_batch(robot32, jnp.asarray(q0, jnp.float32), jnp.asarray(goal, jnp.float32), cfg,
                             backend="pallas")
    traj, g32 = np.asarray(out.q, np.float64), np.asarray(jnp.asarray(goal, jnp.float32), np.float64)
    if task == "pose":
        g32[:, 3:] /= np.linalg.norm(g32[:, 3:], axis=1, keepdims=True)
    assert np.isfinite(traj).all()
    worst = 0.0
    for b in range(0, BATCH, 61):
        for t in range(cfg.horizon):
            ref = numpy_clik_step(robot64, traj[b, t], g32[b], cfg)
            worst = max(worst, float(np.abs(traj[b, t + 1] - ref).max()))
    assert worst < TOL_GPU_CLIK_STEP
