"""``tvharness crosscheck --out DIR``: the FMU(s) in the FMI cross-check layout
(:mod:`tvharness.crosscheck`)."""
from __future__ import annotations

import os
from pathlib import Path

from ..crosscheck import write_crosscheck

FMU3_DEFAULT = "dist/fmi3/TrackedVehicle.fmu"


def add_parser(sub):
    p = sub.add_parser("crosscheck", help="write the FMI cross-check layout (fmus/<version>/<cs|me>/<platform>/"
                                          "<tool>/<version>/TrackedVehicle/: FMU, _in.csv, _ref.opt, _ref.csv, ReadMe.md)")
    p.add_argument("--fmu", default=os.environ.get("TV_FMU", "dist/TrackedVehicle.fmu"),
                   help="the FMI 2.0 FMU (default: $TV_FMU, then dist/TrackedVehicle.fmu)")
    p.add_argument("--fmu3", default=None,
                   help=f"the FMI 3.0 FMU (default: {FMU3_DEFAULT} when it exists; 'none': leave it out)")
    p.add_argument("--out", required=True, help="the folder to write (a new one, or an earlier crosscheck output)")
    p.set_defaults(func=run)


def run(args) -> int:
    fmus = [("--fmu", args.fmu)]
    fmu3 = args.fmu3 if args.fmu3 is not None else (FMU3_DEFAULT if Path(FMU3_DEFAULT).is_file() else None)
    if fmu3 and fmu3 != "none":
        fmus.append(("--fmu3", fmu3))
    made = write_crosscheck(args.out, fmus)
    for m in made:
        sizes = ", ".join(f"{n} {s / 1e3:.0f} kB" for n, s in sorted(m["sizes"].items()))
        print(f"crosscheck: {m['folder']}: FMI {m['fmi']} {m['kind']}, {m['rows']} reference rows ({sizes})")
    print(f"crosscheck: check with: python -m fmpy.cross_check.validate_vendor_repo {args.out}")
    return 0
