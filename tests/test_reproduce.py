"""The kinematics and dynamics chapters of ``jaxclutter reproduce`` and the CLI's error handling."""

import json

import pytest

from jaxclutter.cli import main
from jaxclutter.ik.experiment import KinematicsConfig, run


def test_kinematics_chapter_writes_metrics_and_figures(tmp_path):
    cfg = KinematicsConfig(n_planar=64, n_jaco=16, n_unreachable=32, horizon=300, seed=1)
    m = run(cfg, tmp_path)
    saved = json.loads((tmp_path / "metrics.json").read_text())
    assert saved["planar3"]["none"]["success_rate"] == m["planar3"]["none"]["success_rate"]
    for name in ("planar3", "jaco2"):
        for sec in ("none", "manipulability", "joint_limits"):
            s = m[name][sec]
            # Reachable goals (FK images of joint vectors inside the limits) are reached.
            assert s["success_rate"] >= 0.9, (name, sec, s)
            assert s["iterations_per_s"] > 0
    # Every goal 3.2-4 m away is beyond the 3 m reach and must be reported as a failure.
    assert m["planar3"]["unreachable_reported_failed_rate"] == 1.0
    assert m["planar3"]["manipulability"]["w_m_final_mean"] > m["planar3"]["none"]["w_m_final_mean"]
    assert (tmp_path / "clik_convergence.png").stat().st_size > 0
    assert (tmp_path / "planar3_example.png").stat().st_size > 0
    assert "| jaco2 | pose | none |" in (tmp_path / "report.md").read_text()


def test_dynamics_chapter_writes_metrics_and_tables(tmp_path):
    """planar3 (3 revolute joints, z-axes parallel to gravity): n_b = 3 n - 2 = 7; Y pi equals rnea."""
    from jaxclutter.dynamics.experiment import DynamicsConfig, run as run_dynamics

    cfg = DynamicsConfig(robot="planar3", samples=200, n_check=20, n_stack=50)
    m = run_dynamics(cfg, tmp_path)
    saved = json.loads((tmp_path / "metrics.json").read_text())
    assert saved["planar3"]["n_b"] == m["planar3"]["n_b"] == 7
    assert saved["config"]["samples"] == 200
    assert m["regressor_check"]["max_abs_Ypi_minus_rnea_Nm"] < 1e-9 * max(1.0, m["regressor_check"]["max_abs_tau_Nm"])
    assert "n_b = 7" in (tmp_path / "base_parameters_planar3.md").read_text()
    assert "Regressor check" in (tmp_path / "report.md").read_text()
    with pytest.raises(ValueError, match="robot must be one of"):
        run_dynamics(DynamicsConfig(robot="ur5"), tmp_path / "bad")
    assert not (tmp_path / "bad").exists()


def test_cli_rejects_unknown_chapter(tmp_path, capsys):
    assert main(["reproduce", "--quick", "--only", "no_such_chapter", "--out", str(tmp_path)]) == 2
    assert "unknown chapter" in capsys.readouterr().err


def test_cli_help_lists_subcommands(capsys):
    with pytest.raises(SystemExit):
        main(["--help"])
    out = capsys.readouterr().out
    for cmd in ("reproduce", "workspace", "dynamics", "collision"):
        assert cmd in out


def test_npz_bytes_round_trip_stored_and_deflated(tmp_path):
    import numpy as np

    from jaxclutter.utils.io import atomic_write_bytes, npz_bytes

    arrays = {"a": np.arange(1000, dtype=np.int16), "b": np.linspace(0, 1, 7), "s": np.asarray('{"k": 1}')}
    sizes = {}
    for level in (None, 1, 6):
        path = atomic_write_bytes(tmp_path / f"x{level}.npz", npz_bytes(arrays, level))
        sizes[level] = path.stat().st_size
        with np.load(path) as z:
            assert set(z.files) == set(arrays)
            for k, v in arrays.items():
                np.testing.assert_array_equal(z[k], v)
    assert sizes[6] < sizes[None] and sizes[1] < sizes[None]
