"""``tvharness export-fmu --params DIR/params.toml --out X.fmu``: a calibrated FMU
(:mod:`tvharness.export`)."""
from __future__ import annotations

import os
import sys

from ..export import export_fmu
from .args import say


def add_parser(sub):
    p = sub.add_parser("export-fmu", help="write an FMU whose start values are a calibration's (params.toml)")
    p.add_argument("--params", required=True, help="a parameter file: tvharness-params/1 (DIR/params.toml) or SSV 1.0 (DIR/params.ssv)")
    p.add_argument("--out", required=True, help="the calibrated .fmu to write (atomically); an existing file is "
                                                "replaced only when it is an earlier calibrated FMU")
    p.add_argument("--force", action="store_true", help="replace an existing --out whatever it is")
    p.add_argument("--fmu", default=os.environ.get("TV_FMU", "dist/TrackedVehicle.fmu"),
                   help="the plain FMU (default: $TV_FMU, then dist/TrackedVehicle.fmu)")
    p.set_defaults(func=run)


def run(args) -> int:
    r = export_fmu(args.params, args.out, fmu=args.fmu, force=args.force, progress=say)
    print(f"export-fmu: wrote {args.out}: GUID {r['guid']} (the binary's: {r['base_guid']}); "
          f"{len(r['values'])} calibrated start value(s): " +
          ", ".join(f"{k} = {v}" for k, v in sorted(r["values"].items())))
    print("export-fmu: checked: fmpy.validate_fmu finds no problem; starts at the calibrated values; runs "
          "bit for bit like the plain FMU given them", file=sys.stderr)
    return 0
