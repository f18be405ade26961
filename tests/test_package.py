"""Tests of the public face of ``jaxclutter`` (``jaxclutter/__init__.py``): lazy subpackages, exports."""

import subprocess
import sys

import jax
import jax.numpy as jnp
import numpy as np
import pytest

LAZY = ("dynamics", "identification", "planning", "collision", "workspace", "learn")
TOL = 1e-5  # float32 round-off of a 3-link chain (unit-scale lengths)


def test_lazy_subpackages_not_imported_until_touched():
    """A fresh interpreter: ``import jaxclutter`` loads none of them, attribute access loads each."""
    code = (
        "import sys, jaxclutter as jc\n"
        f"lazy = {LAZY!r}\n"
        "before = [n for n in lazy if 'jaxclutter.' + n in sys.modules]\n"
        "assert not before, before\n"
        "assert 'flax' not in sys.modules and 'mujoco' not in sys.modules\n"
        "for n in lazy:\n"
        "    mod = getattr(jc, n)\n"
        "    assert mod is sys.modules['jaxclutter.' + n], n\n"
        "assert callable(jc.dynamics.rnea) and callable(jc.collision.generate)\n"
        "assert callable(jc.workspace.label_pairs)\n"
        "assert callable(jc.planning.load_scenario) and callable(jc.learn.fit)\n"
        "assert callable(jc.identification.run) and callable(jc.identification.IdentificationConfig.quick)\n"
        "print('ok')\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=False)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "ok"


def test_dir_and_all_list_the_lazy_subpackages():
    import jaxclutter as jc

    for name in LAZY:
        assert name in jc.__all__
        assert name in dir(jc)


def test_unknown_attribute_raises_attribute_error():
    import jaxclutter as jc

    with pytest.raises(AttributeError, match="no_such_thing"):
        jc.no_such_thing  # noqa: B018


def test_position_and_jacobian_exported_beside_its_batch_form():
    import jaxclutter as jc
    from jaxclutter.kinematics import position_and_jacobian

    assert jc.position_and_jacobian is position_and_jacobian
    assert "position_and_jacobian" in jc.__all__ and "position_and_jacobian_batch" in jc.__all__
    robot = jc.robots.planar3()
    q = jnp.array([0.1, -0.4, 0.7], robot.a.dtype)
    p, R, J = jc.position_and_jacobian(robot, q)
    T = jc.fk(robot, q)
    J_lin = jax.jacfwd(lambda x: jc.fk(robot, x)[:3, 3])(q)  # independent: autodiff of the position
    np.testing.assert_allclose(np.asarray(p), np.asarray(T[:3, 3]), atol=TOL)
    np.testing.assert_allclose(np.asarray(R), np.asarray(T[:3, :3]), atol=TOL)
    np.testing.assert_allclose(np.asarray(J[:3]), np.asarray(J_lin), atol=TOL)
    np.testing.assert_allclose(np.asarray(J), np.asarray(jc.jacobian(robot, q)), atol=TOL)


@pytest.mark.parametrize("package", ["kinematics", "ik", "dynamics"])
def test_chapter_faces_resolve_every_name_in_all(package):
    """Every name a chapter's ``__all__`` lists is an attribute, and its experiment/config are reachable."""
    import importlib

    mod = importlib.import_module(f"jaxclutter.{package}")
    missing = [name for name in mod.__all__ if not hasattr(mod, name)]
    assert not missing, missing
    assert len(set(mod.__all__)) == len(mod.__all__)


def test_chapter_configs_have_quick_variants():
    import jaxclutter as jc

    for cfg in (jc.ik.KinematicsConfig, jc.dynamics.DynamicsConfig, jc.kinematics.BenchConfig):
        full, quick = cfg(), cfg.quick()
        assert type(quick) is cfg and quick != full
