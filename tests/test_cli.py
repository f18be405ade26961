"""The CLI turns user mistakes into one line on stderr and exit status 2 (no traceback)."""

import os
import sys

import pytest

from jaxclutter import cli

# Every subcommand with an --out folder, with the smallest arguments it accepts.
OUT_COMMANDS = [
    ["reproduce", "--quick", "--only", "kinematics"],
    ["collision", "generate", "--samples", "8", "--quick"],
    ["workspace", "label", "--quick"],
    ["workspace", "train", "--quick"],
    ["workspace", "map", "--quick"],
    ["kinematics", "run", "--quick"],
    ["kinematics", "bench", "--quick"],
    ["kinematics", "fk", "--robot", "planar3", "--q", "q.npy"],
    ["dynamics", "run", "--quick"],
]


def _one_error_line(capsys, command: str) -> str:
    err = capsys.readouterr().err
    assert "Traceback" not in err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith(f"jaxclutter {command}: error: ")
    return lines[0]


@pytest.mark.parametrize("argv", OUT_COMMANDS, ids=lambda a: " ".join(a[:2]))
def test_out_naming_an_existing_file(tmp_path, capsys, argv):
    f = tmp_path / "a_file"
    f.write_text("x")
    assert cli.main([*argv, "--out", str(f)]) == 2
    line = _one_error_line(capsys, argv[0])
    assert "existing file" in line and str(f) in line
    assert f.read_text() == "x"  # untouched


@pytest.mark.parametrize("argv", OUT_COMMANDS[:3], ids=lambda a: " ".join(a[:2]))
def test_out_below_a_file(tmp_path, capsys, argv):
    f = tmp_path / "a_file"
    f.write_text("x")
    assert cli.main([*argv, "--out", str(f / "sub" / "dir")]) == 2
    assert "is a file" in _one_error_line(capsys, argv[0])


@pytest.mark.skipif(sys.platform == "win32" or os.geteuid() == 0, reason="root may write anywhere")
def test_out_in_a_read_only_folder(tmp_path, capsys):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        assert cli.main(["collision", "generate", "--samples", "8", "--quick", "--out", str(ro / "d")]) == 2
        assert "no permission" in _one_error_line(capsys, "collision")
    finally:
        ro.chmod(0o700)


def _ns(ns, func):
    ns.func = func
    return ns


def _patch_command(monkeypatch, func):
    """Makes ``cli.main`` run ``func`` instead of the parsed subcommand."""
    parser = cli.build_parser()
    real_parse = parser.parse_args
    monkeypatch.setattr(cli, "build_parser", lambda: parser)
    monkeypatch.setattr(parser, "parse_args", lambda argv: _ns(real_parse(argv), func))


@pytest.mark.parametrize("exc,expected", [
    (FileExistsError(17, "File exists", "/x/y"), "/x/y: File exists"),
    (NotADirectoryError(20, "Not a directory", "/x/y"), "/x/y: Not a directory"),
    (IsADirectoryError(21, "Is a directory", "/x/y"), "/x/y: Is a directory"),
    (PermissionError(13, "Permission denied", "/x/y"), "/x/y: Permission denied"),
    (FileNotFoundError("robot table /x/y is missing"), "robot table /x/y is missing"),
    (ValueError("samples must be >= 1, got 0"), "samples must be >= 1, got 0"),
], ids=lambda e: type(e).__name__ if isinstance(e, Exception) else "")
def test_user_errors_raised_inside_a_command_are_one_line(tmp_path, capsys, monkeypatch, exc, expected):
    def boom(args):
        raise exc

    _patch_command(monkeypatch, boom)
    assert cli.main(["reproduce", "--out", str(tmp_path / "o")]) == 2
    assert _one_error_line(capsys, "reproduce").endswith(expected)


def test_other_os_errors_are_not_hidden(tmp_path, monkeypatch):
    """A full disk is not the user's typo: it keeps its traceback."""
    import errno

    def boom(args):
        raise OSError(errno.ENOSPC, "No space left on device")

    _patch_command(monkeypatch, boom)
    with pytest.raises(OSError, match="No space"):
        cli.main(["reproduce", "--out", str(tmp_path / "o")])


# --------------------------------------------------------------- jaxclutter kinematics fk | ik
TOL_FK = 1e-12
"""The CLI's float64 FK against jc.fk in float64 on the same rows: the same code, round-off of the file I/O only."""


def _random_q(robot, rng, count):
    import numpy as np

    lo = np.where(np.isfinite(np.asarray(robot.lower)), np.asarray(robot.lower), -np.pi)
    hi = np.where(np.isfinite(np.asarray(robot.upper)), np.asarray(robot.upper), np.pi)
    return rng.uniform(lo, hi, (count, robot.n))


@pytest.mark.parametrize("fmt_in, fmt_out", [("npy", "npz"), ("csv", "csv")])
def test_kinematics_fk_round_trip_matches_jc_fk(tmp_path, capsys, fmt_in, fmt_out):
    import jax.numpy as jnp
    import numpy as np

    import jaxclutter as jc

    robot = jc.robots.jaco2(jnp.float64)
    q = _random_q(robot, np.random.default_rng(0), 5)
    src = tmp_path / f"q.{fmt_in}"
    if fmt_in == "npy":
        np.save(src, q)
    else:
        src.write_text("q1,q2,q3,q4,q5,q6,q7\n" + "\n".join(",".join(f"{x:.17g}" for x in row) for row in q) + "\n")
    out = tmp_path / "out"
    assert cli.main(["kinematics", "fk", "--robot", "jaco2", "--q", str(src), "--out", str(out),
                     "--format", fmt_out]) == 0
    assert "5 configurations" in capsys.readouterr().out
    if fmt_out == "npz":
        with np.load(out / "fk.npz") as z:
            q_back, T, J = z["q"], z["T"], z["J"]
    else:
        lines = (out / "fk.csv").read_text().splitlines()
        header = lines[0].split(",")
        assert header[:8] == ["q_1", "q_2", "q_3", "q_4", "q_5", "q_6", "q_7", "T_1_1"] and header[-1] == "J_6_7"
        table = np.loadtxt(lines[1:], delimiter=",", ndmin=2)
        q_back, T, J = table[:, :7], table[:, 7:23].reshape(5, 4, 4), table[:, 23:].reshape(5, 6, 7)
    np.testing.assert_array_equal(q_back, q)
    for k in range(5):
        np.testing.assert_allclose(T[k], np.asarray(jc.fk(robot, jnp.asarray(q[k]))), atol=TOL_FK, rtol=0)
        np.testing.assert_allclose(J[k], np.asarray(jc.jacobian(robot, jnp.asarray(q[k]))), atol=TOL_FK, rtol=0)


@pytest.mark.parametrize("robot_name, task, cols", [("planar3", "position2d", 2), ("jaco2", "pose", 7)])
def test_kinematics_ik_reaches_fk_goals(tmp_path, capsys, robot_name, task, cols):
    """Goals are FK images of random configurations; starts lie 0.3 rad (per joint, std) from them."""
    import jax.numpy as jnp
    import numpy as np

    import jaxclutter as jc

    robot = getattr(jc.robots, robot_name)(jnp.float64)
    rng = np.random.default_rng(1)
    q_goal = rng.uniform(-1.0, 1.0, (6, robot.n))
    q0 = q_goal + rng.normal(0.0, 0.3, q_goal.shape)
    T = np.stack([np.asarray(jc.fk(robot, jnp.asarray(q))) for q in q_goal])
    quat = np.stack([np.asarray(jc.rotation_to_quat(jnp.asarray(t[:3, :3]))) for t in T])
    goal = T[:, :2, 3] if cols == 2 else np.concatenate([T[:, :3, 3], quat], axis=1)
    np.save(tmp_path / "goals.npy", goal)
    np.savez(tmp_path / "q0.npz", q0=q0)
    out = tmp_path / "out"
    assert cli.main(["kinematics", "ik", "--robot", robot_name, "--goals", str(tmp_path / "goals.npy"),
                     "--q0", str(tmp_path / "q0.npz"), "--out", str(out)]) == 0
    assert f"{task} CLIK" in capsys.readouterr().out
    with np.load(out / "ik.npz") as z:
        res = {k: z[k] for k in z.files}
    assert res["reached"].all(), res["pos_err"]
    tol = jc.CLIKConfig().tol_pos
    for k in range(6):  # the written q really reaches the goal (independently of the rollout's own errors)
        p = np.asarray(jc.fk(robot, jnp.asarray(res["q"][k])))[:cols if cols < 7 else 3, 3]
        assert np.linalg.norm(p - goal[k, :len(p)]) <= tol
    assert (res["pos_err"] <= tol).all() and res["q"].shape == (6, robot.n)
    np.testing.assert_array_equal(res["q0"], q0)


def _bad(tmp_path, name, content):
    path = tmp_path / name
    if isinstance(content, bytes):
        path.write_bytes(content)
    else:
        path.write_text(content)
    return str(path)


URDF_TIAGO = "tests/fixtures/tiago_dual/tiago_dual.urdf"


def test_kinematics_fk_of_one_arm_of_a_urdf_matches_pinocchio(tmp_path, capsys):
    """``--robot FILE --base-link --tip-link``: the right arm of the two-armed TIAGo++, against Pinocchio."""
    import numpy as np

    import _kin_refs as R
    from jaxclutter import robots

    robot = robots.from_urdf(URDF_TIAGO, "torso_lift_link", "arm_right_tool_link")
    q = R.random_q(robot, np.random.default_rng(4), 3)
    np.save(tmp_path / "q.npy", q)
    assert cli.main(["kinematics", "fk", "--robot", URDF_TIAGO, "--base-link", "torso_lift_link",
                     "--tip-link", "arm_right_tool_link", "--q", str(tmp_path / "q.npy"), "--out", str(tmp_path)]) == 0
    with np.load(tmp_path / "fk.npz") as z:
        T, J = z["T"], z["J"]
    ref = R.PinocchioChainRef(open(URDF_TIAGO).read(), robot)
    for k in range(len(q)):
        T_p, J_p = ref.fk_jac(q[k])
        np.testing.assert_allclose(T[k], T_p, atol=R.TOL_PIN)
        np.testing.assert_allclose(J[k], J_p, atol=R.TOL_PIN)
    assert "written to" in capsys.readouterr().out


@pytest.mark.parametrize("make_argv, expected", [
    (lambda t: ["fk", "--robot", "planar3", "--q", str(t / "missing.npy")], "missing.npy: no such file"),
    (lambda t: ["fk", "--robot", "planar3", "--q", _bad(t, "q.txt", "0,0,0\n")], "unknown file kind '.txt'"),
    (lambda t: ["fk", "--robot", "planar3", "--q", _bad(t, "q.csv", "0,0\n1,1\n")],
     "rows have 2 columns, expected 3"),
    (lambda t: ["fk", "--robot", "planar3", "--q", _bad(t, "q.csv", "0,0,0\n1,nan,1\n")], "1 of 2 rows hold NaN"),
    (lambda t: ["fk", "--robot", "planar3", "--q", _bad(t, "q.csv", "0,0,0\n1,x,1\n")], "cannot read it"),
    (lambda t: ["fk", "--robot", "planar3", "--q", _bad(t, "q.npz", b"not a zip file")], "cannot read it"),
    (lambda t: ["fk", "--robot", "planar3", "--q", _bad(t, "q.csv", "# nothing\n")], "no rows"),
    (lambda t: ["fk", "--robot", "ur5", "--q", _bad(t, "q.csv", "0,0,0\n")], "robot must be one of jaco2, planar3"),
    (lambda t: ["fk", "--robot", "arm.urdf", "--q", _bad(t, "q.csv", "0,0,0\n")], "robot file 'arm.urdf' does not exist"),
    (lambda t: ["fk", "--robot", "planar3", "--tip-link", "x", "--q", _bad(t, "q.csv", "0,0,0\n")],
     "base_link / tip_link pick a chain of a robot file"),
    (lambda t: ["fk", "--robot", URDF_TIAGO, "--tip-link", "nope", "--q", _bad(t, "q.csv", "0,0,0\n")],
     "tip_link 'nope' is not a link of the file"),
    (lambda t: ["ik", "--robot", "planar3", "--goals", _bad(t, "g.csv", "1,1,1,1\n")],
     "rows have 4 columns, expected 2 or 3 or 7"),
    (lambda t: ["ik", "--robot", "planar3", "--goals", _bad(t, "g.csv", "1,1\n2,1\n1,0\n"),
                "--q0", _bad(t, "q0.csv", "0,0.5,0.5\n0,0.5,0.5\n")], "2 rows, expected 1"),
], ids=["missing", "suffix", "columns", "nan", "text", "corrupt-npz", "empty", "robot", "urdf", "tip-on-bundled",
        "tip-not-a-link", "goal-columns",
        "q0-rows"])
def test_kinematics_bad_inputs_are_one_line(tmp_path, capsys, make_argv, expected):
    assert cli.main(["kinematics", *make_argv(tmp_path), "--out", str(tmp_path / "out")]) == 2
    assert expected in _one_error_line(capsys, "kinematics")
    assert not (tmp_path / "out" / "fk.npz").exists() and not (tmp_path / "out" / "ik.npz").exists()


def test_dynamics_base_params_writes_its_table(tmp_path, capsys):
    assert cli.main(["dynamics", "base-params", "--robot", "planar3", "--samples", "200", "--out", str(tmp_path)]) == 0
    text = (tmp_path / "base_parameters_planar3.md").read_text()
    assert "n_b = 7" in text and text.strip() in capsys.readouterr().out
    assert "n_b = 7" in (tmp_path / "report.html").read_text()  # the run folder's page
    assert cli.main(["dynamics", "base-params", "--robot", "ur5"]) == 2
    assert "robot must be one of" in _one_error_line(capsys, "dynamics")


def test_kinematics_bench_quick_writes_json_markdown_and_report(tmp_path, capsys, monkeypatch):
    """The CLI runs the package's benchmark (sizes shrunk here to keep the test short) into --out."""
    import json

    from jaxclutter.kinematics import benchmark

    for key, value in dict(sizes=(4,), robots=("planar3",), repeats=1, rounds=1, min_sample_s=0.0, clik_batch=8,
                           clik_horizon=3, numpy_clik_batch=8).items():
        monkeypatch.setitem(benchmark.QUICK, key, value)
    out = tmp_path / "bench"
    assert cli.main(["kinematics", "bench", "--quick", "--skip-competitors", "--host-devices", "1",
                     "--out", str(out)]) == 0
    result = json.loads((out / "bench_kinematics.json").read_text())
    assert result["config"]["sizes"] == [4] and result["config"]["competitors"] is False
    assert [r["batch"] for r in result["fk_jacobian"]] == [4] and result["fk_jacobian"][0]["numpy_maxdiff"] < 1e-5
    assert {(r["robot"], r["secondary"]) for r in result["clik"]} == {("planar3", "none"), ("planar3", "manipulability")}
    assert "| planar3 | 4 |" in (out / "bench_kinematics.md").read_text()
    assert "Kinematics benchmark" in (out / "report.html").read_text()
    assert f"wrote {out / 'bench_kinematics.json'}" in capsys.readouterr().out


def test_kinematics_bench_host_devices_after_jax_started_is_one_line(tmp_path, capsys):
    import jax

    jax.devices()  # the backend is up: the CPU can no longer be split
    assert cli.main(["kinematics", "bench", "--quick", "--host-devices", "2", "--out", str(tmp_path)]) == 2
    assert "JAX has already started" in _one_error_line(capsys, "kinematics")
    assert not (tmp_path / "bench_kinematics.json").exists()
