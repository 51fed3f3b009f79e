"""`handpilot` command line: discovers its sub-commands so each feature owns its own module.

A top-level command is a module `app/commands/<name>.py`; a command group (`bench`, `train`,
`eval`, `sim`, `models`, `glove`, `gestures`, `config`) is a package `app/commands/<group>/`
whose modules are its sub-commands. Every command module defines:

    NAME: str                 # the word typed on the command line (may contain '-')
    HELP: str                 # one line for --help
    def register(parser: argparse.ArgumentParser) -> None   # add its arguments
    def main(args: argparse.Namespace) -> int               # run it, return the exit code

Command modules import their heavy dependencies inside `main`, so `handpilot --help` and
`--version` stay fast and never fail because an optional package (pyrealsense2, sklearn) is
missing.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import pkgutil
import sys
from types import ModuleType

from app import __version__
import app.commands as _commands_pkg


def _iter_modules(package: ModuleType) -> list[ModuleType]:
    modules = []
    for info in sorted(pkgutil.iter_modules(package.__path__), key=lambda i: i.name):
        if info.name.startswith("_"):
            continue
        modules.append(importlib.import_module(f"{package.__name__}.{info.name}"))
    return modules


def _add_command(subparsers: argparse._SubParsersAction, module: ModuleType) -> None:
    parser = subparsers.add_parser(module.NAME, help=module.HELP, description=module.HELP)
    module.register(parser)
    parser.set_defaults(_main=module.main)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="handpilot", description="Fly a drone with hand gestures.")
    parser.add_argument("--version", action="version", version=f"handpilot {__version__}")
    parser.add_argument("-v", "--verbose", action="count", default=0, help="more logging (-vv for debug)")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    for module in _iter_modules(_commands_pkg):
        if hasattr(module, "__path__"):  # a command group
            group = subparsers.add_parser(module.NAME, help=module.HELP, description=module.HELP)
            if hasattr(module, "register"):
                module.register(group)
            group_sub = group.add_subparsers(dest="subcommand", metavar="SUBCOMMAND")
            for sub in _iter_modules(module):
                _add_command(group_sub, sub)
            group.set_defaults(_main=getattr(module, "main", None), _group=group)
        else:
            _add_command(subparsers, module)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    level = logging.WARNING - 10 * min(args.verbose, 2)
    logging.basicConfig(level=level, format="%(levelname)s %(name)s: %(message)s", stream=sys.stderr)
    func = getattr(args, "_main", None)
    if func is None:
        target = getattr(args, "_group", parser)
        target.print_help()
        return 2
    try:
        return int(func(args) or 0)
    except KeyboardInterrupt:
        return 130
    except Exception as exc:  # a clear message, not a traceback, for operator-facing errors
        from app.errors import HandPilotError

        if isinstance(exc, HandPilotError):
            print(f"handpilot: error: {exc}", file=sys.stderr)
            return 2
        raise


if __name__ == "__main__":
    raise SystemExit(main())
