"""`handpilot config check FILE`: validate a configuration file (exit 0 valid, 2 invalid)."""

from __future__ import annotations

import argparse
import sys

NAME = "check"
HELP = "validate a YAML configuration file: exit 0 if valid, 2 with the reason if not"


def register(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("file", metavar="FILE", help="the YAML configuration to check")


def main(args: argparse.Namespace) -> int:
    from app.config import load_config
    from app.errors import ConfigError

    try:
        load_config(args.file)
    except ConfigError as exc:
        print(f"handpilot: invalid configuration: {exc}", file=sys.stderr)
        return 2
    print(f"{args.file}: OK")
    return 0
