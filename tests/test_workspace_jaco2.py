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


SPATIAL4_URDF = """<robot name="spatial4">
  <link name="base"/><link name="l1"/><link name="l2"/><link name="l3"/><link name="l4"/><link name="tool"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><origin xyz="0 0 0.1"/>
    <axis xyz="0 0 1"/><limit lower="-2.5" upper="2.5" effort="10" velocity="1"/></joint>
  <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/><origin xyz="0 0.05 0.2" rpy="0.2 0 0"/>
    <axis xyz="0 1 0"/><limit lower="-2" upper="2" effort="10" velocity="1"/></joint>
  <joint name="j3" type="continuous"><parent link="l2"/><child link="l3"/><origin xyz="0.3 0 0"/>
    <axis xyz="0 1 0"/></joint>
  <joint name="j4" type="revolute"><parent link="l3"/><child link="l4"/><origin xyz="0.25 0 0"/>
    <axis xyz="0 0 1"/><limit lower="-1.5" upper="1.5" effort="10" velocity="1"/></joint>
  <joint name="flange" type="fixed"><parent link="l4"/><child link="tool"/><origin xyz="0.2 0 0"/></joint>
</robot>"""
"""A small redundant spatial arm in URDF (y axes, an rpy placement, a continuous joint, a fixed tool
joint): on the 3-D position task n = 4 leaves a null space, and keeps the lane-wise labeller's
compilation small."""


def test_labeller_runs_on_a_urdf_arm_with_the_3d_position_task():
    """The chapter-5 labeller on an arm read from a URDF: the lane-wise labeller (concrete chain
    constants) gives the classes of vmap(label_pair) (the single-instance CLIK step, robot traced)."""
    import jax

    from jaxclutter.kinematics import fk
    from jaxclutter.workspace.labels import jitted_vmap_labeller, task_of

    arm = robots.from_urdf(SPATIAL4_URDF, dtype=np.float64)
    assert task_of(arm) == "position" and arm.n == 4
    cfg = jaco2_label_config(horizon=60, gain=20.0, w_min=0.005)  # short: the error shrinks by 0.8 per step; w_min below this arm's typical 0.03
    rng = np.random.default_rng(8)
    lo, hi = sampling_box(arm)
    q0 = rng.uniform(lo, hi, (48, 4))
    q_goal = np.clip(q0 + rng.normal(0.0, 0.6, q0.shape), lo, hi)  # moves of ~1 rad: some leave the limits
    goal = np.stack([np.asarray(fk(arm, q))[:3, 3] for q in q_goal])
    goal[::3] += rng.uniform(-0.3, 0.3, goal[::3].shape)  # some goals moved off the sampled poses
    with jax.enable_x64(True):
        ours = label_pairs(q0, goal, cfg, robot=arm)
        ref = np.asarray(jitted_vmap_labeller(cfg)(arm, q0, goal))
    np.testing.assert_array_equal(ours, ref)
    assert len(np.unique(ours)) >= 3, np.bincount(ours)
