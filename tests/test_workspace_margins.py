"""Reachability margins (jaxclutter.workspace.margins): their signs are the 0/1 labels, hand cases,
calibration on known inputs, bad inputs."""

import numpy as np
import pytest

from jaxclutter import robots
from jaxclutter.workspace import label_pairs
from jaxclutter.workspace.dataset import sample_planar3_pairs
from jaxclutter.workspace.jaco2 import jaco2_label_config
from jaxclutter.workspace.jaco2 import sample_jaco2_pairs
from jaxclutter.workspace.margins import calibration, classes_from_margins, margin_pairs


def test_margin_signs_equal_labels_planar3():
    rng = np.random.default_rng(11)
    q0, goal = sample_planar3_pairs(rng, 3000)
    m = margin_pairs(q0, goal)
    c = label_pairs(q0, goal)
    assert m.shape == (3000, 3)
    assert len(np.unique(c)) >= 6  # the sample crosses most class boundaries
    np.testing.assert_array_equal(classes_from_margins(m), c)
    assert m.max() <= 1.0  # every term is at most 1 (joint at the centre, saturated w_m and goal terms)


def test_margin_signs_equal_the_single_instance_rule_float64():
    """The lane-wise labeller takes the margins' signs; vmap of rollout_ok (boolean flags, no margins) is
    the independent rule they must reproduce, here in float64 (the test above runs float32)."""
    import functools

    import jax.numpy as jnp

    from jaxclutter.workspace.labels import LabelConfig, jitted_vmap_labeller

    rng = np.random.default_rng(13)
    q0, goal = (x.astype(np.float64) for x in sample_planar3_pairs(rng, 400))
    vmap_classes = functools.partial(jitted_vmap_labeller(LabelConfig()), robots.planar3(jnp.float64))(q0, goal)
    m = margin_pairs(q0, goal)
    assert m.dtype == np.float64 and len(np.unique(vmap_classes)) >= 4
    np.testing.assert_array_equal(classes_from_margins(m), np.asarray(vmap_classes))
    np.testing.assert_array_equal(label_pairs(q0, goal), np.asarray(vmap_classes))


@pytest.mark.slow
def test_margin_signs_equal_labels_jaco2():
    j = robots.jaco2()
    q0, goal = sample_jaco2_pairs(np.random.default_rng(12), 400, j)
    cfg = jaco2_label_config()
    np.testing.assert_array_equal(classes_from_margins(margin_pairs(q0, goal, cfg, robot=j)),
                                  label_pairs(q0, goal, cfg, robot=j))


def test_margin_hand_cases():
    # A far goal: every algorithm misses by metres, so each margin is the saturated -1.
    m = margin_pairs(np.zeros((1, 3)), np.array([[3.0, 3.0]]))
    np.testing.assert_allclose(m, -1.0)
    # Goal at the start end effector from a safe start (class c8): margins positive, below the
    # joint term of the start configuration (0.5 rad offset of 2.09 rad half range -> 0.76).
    q = np.array([[0.5, 0.5, 0.5]])
    phi = np.cumsum(q[0])
    g = np.array([[np.cos(phi).sum(), np.sin(phi).sum()]])
    m = margin_pairs(q, g)
    assert np.all(m > 0) and np.all(m <= 1 - 0.5 / np.deg2rad(120) + 1e-6)


def test_calibration_known_values_and_bad_inputs():
    t = np.array([[-0.5, 0.5, 0.2], [0.5, -0.5, -0.2]])
    cal = calibration(t, t, bins=4)
    assert cal["F1"]["sign_accuracy"] == 1.0 and cal["F1"]["mae"] == 0.0 and cal["F1"]["r2"] == 1.0
    assert [r["fraction_success"] for r in cal["F1"]["reliability"]] == [None, 0.0, None, 1.0]  # -0.5 in [-0.5, 0), 0.5 in [0.5, 1]
    flipped = calibration(-t, t)
    assert flipped["F2"]["sign_accuracy"] == 0.0
    with pytest.raises(ValueError, match=r"\(N, 3\)"):
        calibration(t[:, :2], t[:, :2])
    with pytest.raises(ValueError, match="margins must have shape"):
        classes_from_margins(np.zeros((2, 2)))
    with pytest.raises(ValueError, match=r"goal must have shape \(B, 3\)"):
        margin_pairs(np.zeros((2, 7)), np.zeros((2, 2)), robot=robots.jaco2())
    with pytest.raises(ValueError, match="goal contains NaN"):
        margin_pairs(np.zeros((2, 3)), np.array([[np.nan, 0.0], [0.0, 0.0]]))
