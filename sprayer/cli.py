"""Entry point of the `sprayer` command.

Each module in `sprayer.commands` registers its own subcommand, so a new job
is added by adding a module, without touching this file.
"""
from __future__ import annotations

import argparse
import importlib
import pkgutil
import sys

from sprayer import commands


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="sprayer",
        description="Orchard precision sprayer: PLC program, soft PLC, LiDAR gateway, lab tests.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for info in sorted(pkgutil.iter_modules(commands.__path__), key=lambda m: m.name):
        module = importlib.import_module(f"{commands.__name__}.{info.name}")
        module.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    return int(args.func(args) or 0)


if __name__ == "__main__":
    sys.exit(main())
