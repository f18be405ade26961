"""Chapter 5 on the 7-DoF Jaco2 (jaxclutter.workspace.jaco2 and label_pairs(robot=...)).

Reference: ``jaxclutter.testing.numpy_reference.label_pairs_dh_np``, a NumPy implementation on the
package's NumPy DH chain (``jaxclutter.kinematics.numpy_fk``) with a finite-difference manipulability
gradient in float64, sharing no code with the lane-wise JAX rollouts.
"""

import numpy as np
import pytest

from jaxclutter import robots
from jaxclutter.workspace import label_pairs
from jaxclutter.workspace.jaco2 import (Q0_MAPS, REACH, SHOULDER, W_MIN, jaco2_label_config, sample_jaco2_pairs,
                                        sampling_box, slice_goals, volume_fractions)
from jaxclutter.testing.numpy_reference import dh_position_and_jacobian, label_pairs_dh_np

N_REF = 300
"""Pairs checked against the NumPy reference (about 10 s of NumPy, 25 s of compilation)."""


def _dh(robot):
    return {k: np.asarray(getattr(robot, k), float) for k in ("a", "alpha", "d", "offset")}


@pytest.mark.slow
def test_jaco2_labels_match_numpy_reference():
    j = robots.jaco2()
    cfg = jaco2_label_config()
    rng = np.random.default_rng(5)
    q0, goal = sample_jaco2_pairs(rng, N_REF, j)
    lo, hi = sampling_box(j)
    # Half of the goals reachable (FK of another configuration), so successes occur as well.
    goal[: N_REF // 2] = dh_position_and_jacobian(_dh(j), rng.uniform(lo, hi, (N_REF // 2, 7)))[0]
    ours = label_pairs(q0, goal, cfg, robot=j)
    ref = label_pairs_dh_np(_dh(j), np.asarray(j.lower), np.asarray(j.upper), q0.astype(float),
                            goal.astype(float), cfg)
    assert ours.shape == (N_REF,) and ours.dtype == np.int32
    assert len(np.unique(ref)) >= 4, np.bincount(ref)  # the sample exercises several classes
    np.testing.assert_array_equal(ours, ref)


def test_dh_reference_matches_jaxclutter_forward_kinematics():
    from jaxclutter.kinematics.forward import position_and_jacobian

    j = robots.jaco2()
    q = np.random.default_rng(0).uniform(-2, 2, (4, 7))
    p, J = dh_position_and_jacobian(_dh(j), q)
    for b in range(4):
        pj, _, Jj = position_and_jacobian(robots.jaco2(np.float32), q[b].astype(np.float32))
        np.testing.assert_allclose(p[b], np.asarray(pj), atol=1e-5)  # float32 FK against float64
        np.testing.assert_allclose(J[b], np.asarray(Jj)[:3], atol=1e-5)


@pytest.mark.parametrize("q0, goal, match", [
    (np.zeros((2, 7)), np.zeros((2, 2)), r"goal must have shape \(B, 3\).*jaco2"),
    (np.zeros((2, 3)), np.zeros((2, 3)), r"q0 must have shape \(B, 7\)"),
    (np.zeros((2, 7)), np.array([[0, 0, np.nan], [0, 0, 0]]), "goal contains NaN"),
    (np.full((2, 7), np.inf), np.zeros((2, 3)), "q0 contains NaN or inf"),
])
def test_jaco2_bad_inputs(q0, goal, match):
    with pytest.raises(ValueError, match=match):
        label_pairs(q0, goal, jaco2_label_config(), robot=robots.jaco2())


def test_planar_goal_of_width_3_is_rejected():
    with pytest.raises(ValueError, match=r"goal must have shape \(B, 2\).*planar3"):
        label_pairs(np.zeros((2, 3)), np.zeros((2, 3)))
    with pytest.raises(ValueError, match="robot must be a jaxclutter Robot"):
        label_pairs(np.zeros((2, 3)), np.zeros((2, 2)), robot="jaco2")


def test_sampling_slices_and_threshold_documented_values():
    j = robots.jaco2()
    q0, goal = sample_jaco2_pairs(np.random.default_rng(0), 1000, j)
    lo, hi = sampling_box(j)
    assert np.all((q0 >= lo - 1e-6) & (q0 <= hi + 1e-6)) and np.all(np.abs(goal - SHOULDER) <= REACH)
    g = slice_goals(4, "xz_y0")
    assert g.shape == (16, 3) and np.all(g[:, 1] == 0.0) and np.allclose(g[:4, 0], SHOULDER[0] + [-.75, -.25, .25, .75])
    assert jaco2_label_config().w_min == W_MIN
    with pytest.raises(ValueError, match="slice must be one of"):
        slice_goals(4, "yz")
    for q in Q0_MAPS.values():  # the map starts keep every constraint themselves
        assert np.all((np.asarray(q) >= np.asarray(j.lower)) & (np.asarray(q) <= np.asarray(j.upper)))


@pytest.mark.slow
def test_volume_fractions_far_goals_and_bad_q0():
    with pytest.raises(ValueError, match=r"q0 must have shape \(7,\)"):
        volume_fractions(np.zeros(3), 10)
    v = volume_fractions(Q0_MAPS["q0_pos"], 2000, seed=1)
    assert v["union"] == 1.0 and 0 < v["union_m3"] < (2 * REACH) ** 3
    assert max(v["no_optimization"], v["manipulability"], v["joint_limits"]) <= 1.0


def test_labeller_runs_on_a_urdf_arm_with_the_3d_position_task():
    """The chapter-5 labeller on the Franka Panda read from its URDF: the lane-wise labeller (concrete
    chain constants) gives the classes of vmap(label_pair) (the single-instance CLIK step, robot traced)."""
    import jax

    import _arms
    from jaxclutter.kinematics import fk
    from jaxclutter.workspace.labels import jitted_vmap_labeller, task_of

    panda = _arms.arm("panda")
    assert task_of(panda) == "position"
    cfg = jaco2_label_config(horizon=60, gain=20.0)  # short: the error shrinks by 0.8 per step
    rng = np.random.default_rng(8)
    lo, hi = sampling_box(panda)
    q0 = rng.uniform(lo, hi, (48, 7))
    goal = np.stack([np.asarray(fk(panda, q))[:3, 3] for q in rng.uniform(lo, hi, (48, 7))])
    goal[::3] += rng.uniform(-0.3, 0.3, goal[::3].shape)  # some goals moved off the sampled poses
    with jax.enable_x64(True):
        ours = label_pairs(q0, goal, cfg, robot=panda)
        ref = np.asarray(jitted_vmap_labeller(cfg)(panda, q0, goal))
    np.testing.assert_array_equal(ours, ref)
    assert len(np.unique(ours)) >= 3, np.bincount(ours)
