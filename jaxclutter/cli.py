"""Command-line interface: ``jaxclutter <command> ...``.

Each capability adds its subcommands through a ``register(subparsers)`` function listed in
:data:`COMMANDS`; this module only wires them together and turns bad input (a ValueError, or an OS error caused by a
path the user gave, e.g. ``--out`` naming a file) into one line on stderr and exit status 2.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
from pathlib import Path

# "module:function" registering subcommands; later chapters append their line.
COMMANDS: list[str] = [
    "jaxclutter.kinematics.cli:register",
    "jaxclutter.collision.cli:register",
    "jaxclutter.workspace.cli:register",
    "jaxclutter.dynamics.cli:register",
    "jaxclutter.identification.cli:register",
    "jaxclutter.planning.cli:register",
]


def _cmd_reproduce(args: argparse.Namespace) -> int:
    from jaxclutter.reproduce import run
    from jaxclutter.utils.report import tqdm_progress

    with tqdm_progress() as progress:  # bars and status lines on stderr
        page = run(Path(args.out), quick=args.quick, only=args.only, progress=progress)
    print(f"report written to {page} and {page.with_suffix('.md')}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="jaxclutter", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="command", required=True)
    r = sub.add_parser("reproduce", help="run every chapter's experiment; write report.md and report.html")
    r.add_argument("--quick", action="store_true", help="small sizes (minutes on 2 CPU cores)")
    r.add_argument("--out", default="runs/reproduce", help="output folder (default runs/reproduce)")
    r.add_argument("--only", nargs="*", help="chapter keys to run (default: all)")
    r.set_defaults(func=_cmd_reproduce)
    for target in COMMANDS:
        mod, fn = target.split(":")
        getattr(importlib.import_module(mod), fn)(sub)
    return p


# OS errors that a user's path causes (``--out`` naming a file, a folder that cannot be written, ...):
# reported in one line like a ValueError. Others (a full disk, an I/O error) keep their traceback.
USER_OS_ERRORS = (FileNotFoundError, FileExistsError, NotADirectoryError, IsADirectoryError, PermissionError)


def check_out_folder(out: str | os.PathLike) -> None:
    """Raises a ValueError / PermissionError naming ``--out`` unless it is, or can become, a writable folder.

    Checked before a command starts, so a mistyped ``--out`` fails at once and not after minutes of work.
    """
    path = Path(out)
    if path.exists() and not path.is_dir():
        raise ValueError(f"--out {out} is an existing file, expected a folder (or a path to create one)")
    parent = path
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir():
        raise ValueError(f"--out {out}: {parent} is a file, so no folder can be made below it")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise PermissionError(f"--out {out}: no permission to write in {parent}")


def _one_line(err: BaseException) -> str:
    if isinstance(err, OSError) and err.filename is not None and err.strerror:
        where = f"{err.filename}" + (f" -> {err.filename2}" if err.filename2 is not None else "")
        return f"{where}: {err.strerror}"
    return str(err)


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        if getattr(args, "out", None) is not None:
            check_out_folder(args.out)
        return int(args.func(args) or 0)
    except (ValueError, *USER_OS_ERRORS) as err:
        print(f"jaxclutter {args.command}: error: {_one_line(err)}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
