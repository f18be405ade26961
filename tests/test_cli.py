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
