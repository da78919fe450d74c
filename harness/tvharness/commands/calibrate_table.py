"""``tvharness calibrate-table FOLDER [--out FILE]``: the README's real-data table, one row
per calibration folder under FOLDER (:mod:`tvharness.calibrate.table`)."""
from __future__ import annotations

import sys
from pathlib import Path

from ..calibrate.table import folders, table_text


def add_parser(sub):
    p = sub.add_parser("calibrate-table", help="the table of the calibrations in a folder (one row per "
                                               "calibrate --out DIR under it)", description=__doc__)
    p.add_argument("folder", help="the folder of the calibrations (one sub-folder per terrain)")
    p.add_argument("--out", help="also write the table here")
    p.set_defaults(func=run)


def run(args) -> int:
    dirs = folders(args.folder)
    if not dirs:
        print(f"error: no calibration (*/summary.json) under {args.folder}", file=sys.stderr)
        return 2
    text = table_text(dirs)
    print(text, end="")
    if args.out:
        Path(args.out).write_text(text)
    return 0
