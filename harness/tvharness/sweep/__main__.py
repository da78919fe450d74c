"""``python -m tvharness.sweep SPEC --out FILE ...`` (the same as ``python -m tvharness sweep``)."""
import argparse
import sys

from .cli import add_parser

if __name__ == "__main__":
    ap = argparse.ArgumentParser(prog="python -m tvharness.sweep")
    add_parser(ap.add_subparsers(dest="cmd", required=True))
    ns = ap.parse_args(["sweep", *sys.argv[1:]])
    sys.exit(ns.func(ns))
