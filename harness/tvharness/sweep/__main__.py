"""``python -m tvharness.sweep SPEC --out FILE ...`` (the same as ``python -m tvharness sweep``)."""
import sys

from ..commands import main

if __name__ == "__main__":
    sys.exit(main(["sweep", *sys.argv[1:]]))
