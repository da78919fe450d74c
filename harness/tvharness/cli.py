"""Command line: ``python -m tvharness <command>`` or ``tvharness <command>``.

Subcommands are the modules of this package in :data:`MODULES` (imported statically:
a missing dependency is an ImportError at start, never a silently missing command);
each exposes ``add_parser(subparsers)``, which registers its parser and sets ``func``
(taking the parsed args, returning the exit code).
"""
from __future__ import annotations

import argparse
import sys

from . import bench, borealtc, generate, manoeuvres, sweep, validate

MODULES = {"manoeuvres": manoeuvres, "validate": validate, "generate": generate,
           "borealtc": borealtc, "sweep": sweep, "bench": bench}
SUBCOMMANDS = list(MODULES)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="tvharness", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="command", required=True)
    for mod in MODULES.values():
        mod.add_parser(sub)
    return p


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    return int(args.func(args) or 0)


if __name__ == "__main__":
    sys.exit(main())
