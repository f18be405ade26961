"""Sharded batch execution equals single-device execution (8 forced host devices, subprocess)."""

import os
import subprocess
import sys
import textwrap

import pytest

WORKER = textwrap.dedent(
    """
    import jax, numpy as np, jax.numpy as jnp
    jax.config.update("jax_enable_x64", True)
    assert jax.device_count() == 8, jax.devices()
    from jaxclutter import robots
    from jaxclutter.ik import CLIKConfig, clik_rollout
    from jaxclutter.parallel import make_mesh, map_batched, pad_batch, replicate, shard_batch
    import optax

    ROLLOUT_ATOL = 1e-8
    robot = robots.planar3(jnp.float64)
    cfg = CLIKConfig(task="position2d", secondary="manipulability", horizon=40)
    f = jax.jit(jax.vmap(lambda q, g: clik_rollout(robot, q, g, cfg).q[-1]))
    k1, k2 = jax.random.split(jax.random.PRNGKey(0))
    B = 203  # not a multiple of 8: exercises padding
    q0 = jax.random.uniform(k1, (B, 3), jnp.float64, -2.0, 2.0)
    goal = jax.random.uniform(k2, (B, 2), jnp.float64, -2.5, 2.5)
    ref = map_batched(f, q0, goal)
    for n in (2, 8):
        mesh = make_mesh(n)
        out = map_batched(f, q0, goal, mesh=mesh, chunk=64)
        assert out.shape == ref.shape, (out.shape, ref.shape)
        # Per-sample work is independent of the sharding, but XLA:CPU vectorises a different batch
        # shape differently (ulp-level rounding), which a 40-step rollout amplifies: float64 keeps
        # that far below the tolerance.
        np.testing.assert_allclose(out, ref, rtol=0, atol=ROLLOUT_ATOL)

    # Data-parallel gradient step: replicated params, batch-sharded data, global-mean loss.
    def loss(params, x, y):
        h = jnp.tanh(x @ params["w1"] + params["b1"])
        return jnp.mean((h @ params["w2"] - y) ** 2)

    kp, kx = jax.random.split(jax.random.PRNGKey(1))
    params = {"w1": jax.random.normal(kp, (5, 16)), "b1": jnp.zeros(16), "w2": jnp.ones((16, 1)) * 0.1}
    params = jax.tree_util.tree_map(lambda a: a.astype(jnp.float32), params)
    x = jax.random.normal(kx, (256, 5), jnp.float32); y = jnp.sin(x[:, :1])
    tx = optax.adam(1e-2)

    @jax.jit
    def step(p, s, x, y):
        g = jax.grad(loss)(p, x, y)
        u, s = tx.update(g, s, p)
        return optax.apply_updates(p, u), s

    p1, s1 = params, tx.init(params)
    for _ in range(5):
        p1, s1 = step(p1, s1, x, y)
    mesh = make_mesh(8)
    p8, s8 = replicate(params, mesh), replicate(tx.init(params), mesh)
    xs, ys = shard_batch((x, y), mesh)
    for _ in range(5):
        p8, s8 = step(p8, s8, xs, ys)
    assert len(p8["w1"].sharding.device_set) == 8
    for k in params:
        np.testing.assert_allclose(np.asarray(p8[k]), np.asarray(p1[k]), rtol=1e-5, atol=1e-6)

    # Chapter 5 entry points with a mesh: label_pairs (float64 inputs) and data-parallel training.
    from jaxclutter.workspace import label_pairs
    from jaxclutter.workspace.labels import LabelConfig
    from jaxclutter.workspace.evaluation import Candidate, train_classifier

    lcfg = LabelConfig(horizon=60)
    kq, kg = jax.random.split(jax.random.PRNGKey(2))
    lo = np.deg2rad(-120.0)
    qq = np.asarray(jax.random.uniform(kq, (157, 3), jnp.float64, lo, -lo))
    gg = np.asarray(jax.random.uniform(kg, (157, 2), jnp.float64, -3.0, 3.0))
    c1 = label_pairs(qq, gg, lcfg)
    c8 = label_pairs(qq, gg, lcfg, chunk=64, mesh=make_mesh(8))
    assert np.array_equal(c1, c8), (c1 != c8).sum()
    X = np.concatenate([qq, gg], 1).astype(np.float32)
    tcfg = Candidate(encoding="kinematic", batch_size=64, epochs=2, hidden=(16, 16, 16))
    r1 = train_classifier(tcfg, X, c1, X[:32], c1[:32])
    r8 = train_classifier(tcfg, X, c1, X[:32], c1[:32], mesh=make_mesh(8))
    from flax import nnx

    l1 = jax.tree_util.tree_leaves(nnx.state(r1.model, nnx.Param))
    l8 = jax.tree_util.tree_leaves(nnx.state(r8.model, nnx.Param))
    assert len(l8[0].sharding.device_set) == 8
    for a, b in zip(l1, l8):
        np.testing.assert_allclose(np.asarray(b), np.asarray(a), rtol=1e-4, atol=1e-5)

    # The engine's host-stream path with a mesh: every streamed batch is split over the 8 devices.
    from jaxclutter import learn

    class Lin(nnx.Module):
        def __init__(self, rngs):
            self.l = nnx.Linear(5, 8, rngs=rngs)

        def __call__(self, x):
            return self.l(x)

    stream = learn.StreamData(lambda ep: learn.array_batches(X, c1 - 1, 64, shuffle_seed=ep), 2)
    s1 = learn.fit(Lin, stream, None, learn.TrainConfig(epochs=2))
    s8 = learn.fit(Lin, stream, None, learn.TrainConfig(epochs=2), mesh=make_mesh(8))
    for a, b in zip(learn.parameter_leaves(s1.model), learn.parameter_leaves(s8.model), strict=True):
        np.testing.assert_allclose(b, a, rtol=1e-4, atol=1e-5)
    print("OK")
    """
)


def _run(code: str) -> subprocess.CompletedProcess:
    env = dict(os.environ)
    env["XLA_FLAGS"] = (env.get("XLA_FLAGS", "") + " --xla_force_host_platform_device_count=8").strip()
    env["JAX_PLATFORMS"] = "cpu"
    return subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=600)


def test_sharded_equals_single_device():
    res = _run(WORKER)
    assert res.returncode == 0 and res.stdout.strip().endswith("OK"), res.stdout + res.stderr


def test_bad_inputs():
    from jaxclutter.parallel import make_mesh, pad_batch, shard_batch

    with pytest.raises(ValueError, match="n_devices"):
        make_mesh(10_000)
    with pytest.raises(ValueError, match="leading axes differ"):
        import numpy as np

        pad_batch((np.zeros((3, 2)), np.zeros((4, 2))), 2)


def test_map_batched_pads_the_tail_and_compiles_once():
    import jax
    import numpy as np

    from jaxclutter.parallel import map_batched

    calls = []
    f = jax.jit(lambda x: 2 * x)

    def fn(x):
        calls.append(x.shape)
        return f(x)

    x = np.arange(157, dtype=np.float32)[:, None]
    seen = []
    out = map_batched(fn, x, chunk=64, progress=seen.append)
    np.testing.assert_array_equal(out, 2 * x)
    assert set(calls) == {(64, 1)}  # the 29-row tail is padded to the chunk shape
    assert seen == [64, 128, 157]
    with pytest.raises(ValueError, match="chunk"):
        map_batched(fn, x, chunk=0)
