"""The backend rule table (:mod:`jaxclutter.backends`): complete, valid, and what the entry points read.

The behaviour of each "auto" choice through the entry points is tested in tests/test_batched.py
(``test_auto_backend_rules``) and tests/test_workspace.py; here the table itself.
"""

from __future__ import annotations

import jax
import pytest

from jaxclutter import backends as bk

PLATFORMS = ("cpu", "gpu", "tpu")


def test_every_operation_resolves_to_a_real_backend_everywhere():
    for op in bk.OPERATIONS:
        for platform in PLATFORMS:
            for concrete in (True, False):
                for n in (1, 3, 4, 7):
                    for secondary in ("none", "manipulability", "joint_limits"):
                        for layout in bk.LAYOUTS:
                            got = bk.auto_backend(op, platform=platform, concrete=concrete, layout=layout, n=n,
                                                  secondary=secondary)
                            assert got in bk.BACKENDS and got != "auto"
    assert {r.op for r in bk.RULES} == set(bk.OPERATIONS)


def test_rules_as_documented():
    auto = bk.auto_backend
    assert auto("fk_jacobian", platform="gpu", layout="soa") == "pallas"
    assert auto("fk_jacobian", platform="gpu", layout="aos") == "vmap"
    assert auto("fk_jacobian", platform="gpu", layout="soa", concrete=False) == "vmap"
    assert auto("fk_jacobian", platform="cpu", layout="soa") == "vmap"
    assert auto("clik", platform="gpu", n=7, secondary="none") == "pallas"
    assert auto("clik", platform="gpu", n=3, secondary="none") == "vmap"
    assert auto("clik", platform="gpu", n=3, secondary="joint_limits") == "vmap"
    assert auto("clik", platform="gpu", n=3, secondary="manipulability") == "pallas"
    assert auto("clik", platform="gpu", n=7, concrete=False) == "vmap"
    assert auto("clik", platform="cpu", n=3) == "lanes"
    assert auto("clik", platform="cpu", n=7, concrete=False) == "vmap"
    assert auto("labeller", platform="cpu") == "lanes"
    assert auto("labeller", platform="gpu") == "vmap"
    assert bk.rule_for("clik", platform="gpu", n=3, secondary="manipulability").secondary == "manipulability"


def test_platform_is_read_at_call_time(monkeypatch):
    monkeypatch.setattr(jax, "default_backend", lambda: "gpu")
    assert bk.auto_backend("labeller") == "vmap"
    monkeypatch.setattr(jax, "default_backend", lambda: "cpu")
    assert bk.auto_backend("labeller") == "lanes"


def test_bad_names_raise():
    with pytest.raises(ValueError, match="op must be one of"):
        bk.auto_backend("fk")
    with pytest.raises(ValueError, match="backend must be one of"):
        bk.check_backend("cuda")
