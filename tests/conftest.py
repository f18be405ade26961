"""Shared test set-up.

float64 is enabled for the whole session at import (``jax_enable_x64``), so reference comparisons
can be tight; every test therefore states its dtype explicitly (``jnp.float64`` or ``jnp.float32``)
instead of relying on JAX's default.
"""

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import pytest  # noqa: E402

from jaxclutter import robots  # noqa: E402

import _kin_refs  # noqa: E402  (tests/ is on sys.path: pytest's default "prepend" import mode)


def pytest_collection_modifyitems(config, items):
    """Tests marked ``gpu`` (``pytest -m gpu``) run only where JAX's default backend is a GPU."""
    if jax.default_backend() == "gpu":
        return
    skip = pytest.mark.skip(reason=f"needs a GPU (JAX default backend here: {jax.default_backend()!r})")
    for item in items:
        if "gpu" in item.keywords:
            item.add_marker(skip)


@pytest.fixture(autouse=True)
def _x64_on():
    """Re-enables float64 before every test: a test that switches x64 off with
    ``jax.config.update`` (instead of the ``jax.enable_x64(False)`` context) would otherwise
    silently turn every later float64 comparison into a float32 one."""
    jax.config.update("jax_enable_x64", True)
    yield


MAPS_LIMIT = 30_000
"""Memory mappings of the test process above which the compiled-function caches are dropped after a
test module: every XLA:CPU executable holds mappings, and a whole-suite process that keeps all of them
reaches the kernel's ``vm.max_map_count`` (65,530 by default), where the next compilation's mmap fails
and the process dies with a segmentation fault."""


def _mappings() -> int:
    try:
        with open("/proc/self/maps", "rb") as fh:
            return sum(1 for _ in fh)
    except OSError:  # not Linux: no such limit to watch
        return 0


@pytest.fixture(autouse=True, scope="module")
def _bounded_mappings():
    """After each test module, drops JAX's caches of compiled functions once the process holds more than
    MAPS_LIMIT memory mappings (later modules recompile what they need)."""
    yield
    if _mappings() > MAPS_LIMIT:
        jax.clear_caches()


@pytest.fixture(scope="session")
def jaco2_64():
    """Jaco2 (Table 2.1) in float64."""
    return robots.jaco2(jnp.float64)


@pytest.fixture(scope="session")
def planar3_64():
    """Three-link planar arm in float64."""
    return robots.planar3(jnp.float64)


@pytest.fixture(scope="session")
def random_robots():
    """Seeded random DH robots in float64, every n in 1..8 present (see ``_kin_refs.random_dh_robot``)."""
    return [_kin_refs.random_dh_robot(seed) for seed in range(_kin_refs.N_RANDOM_ROBOTS)]
