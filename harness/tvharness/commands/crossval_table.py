"""``tvharness crossval-table FOLDER [--out FILE]``: the README's cross-validated table, the
folds of every crossval folder under FOLDER pooled (:func:`tvharness.calibrate.cvreport.combined`)."""
from __future__ import annotations

import sys
from pathlib import Path

from ..calibrate.cvreport import combined, folders, table_markdown


def add_parser(sub):
    p = sub.add_parser("crossval-table", help="the table of the crossval studies in a folder (one per "
                                              "crossval --out DIR under it), their folds pooled",
                       description=__doc__)
    p.add_argument("folder", help="the folder of the crossval studies (one sub-folder each)")
    p.add_argument("--out", help="also write the table here")
    p.set_defaults(func=run)


def run(args) -> int:
    dirs = folders(args.folder)
    if not dirs:
        print(f"error: no crossval study (*/summary.json of tvharness-crossval/1) under {args.folder}",
              file=sys.stderr)
        return 2
    text = ("Leave-one-run-out cross-validation: median over the left-out runs (every model fitted on the "
            "fold's training runs only).\n\n" + table_markdown(combined(dirs)))
    print(text, end="")
    if args.out:
        Path(args.out).write_text(text)
    return 0
