"""Command-line interface: ``jaxclutter <command> ...``.

Each capability adds its subcommands through a ``register(subparsers)`` function listed in
:data:`COMMANDS`; this module only wires them together and turns bad input into one-line errors.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from pathlib import Path

# "module:function" registering subcommands; later chapters append their line.
COMMANDS: list[str] = [
    "jaxclutter.collision.cli:register",
    "jaxclutter.priority.cli:register",
    "jaxclutter.dynamics.cli:register",
    "jaxclutter.planning.cli:register",
]


def _cmd_reproduce(args: argparse.Namespace) -> int:
    from jaxclutter.reproduce import run

    report = run(Path(args.out), quick=args.quick, only=args.only, progress=lambda s: print(s, flush=True))
    print(f"report written to {report}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="jaxclutter", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="command", required=True)
    r = sub.add_parser("reproduce", help="run every chapter's experiment and write a Markdown report")
    r.add_argument("--quick", action="store_true", help="small sizes (minutes on 2 CPU cores)")
    r.add_argument("--out", default="runs/reproduce", help="output folder (default runs/reproduce)")
    r.add_argument("--only", nargs="*", help="chapter keys to run (default: all)")
    r.set_defaults(func=_cmd_reproduce)
    for target in COMMANDS:
        mod, fn = target.split(":")
        getattr(importlib.import_module(mod), fn)(sub)
    return p


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except (ValueError, FileNotFoundError) as err:
        print(f"jaxclutter {args.command}: error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
