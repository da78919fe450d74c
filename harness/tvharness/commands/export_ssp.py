"""``tvharness export-ssp --params P --fmu F --out X.ssp``: the FMU and a parameter set as
an SSP 1.0 package (:mod:`tvharness.ssp`)."""
from __future__ import annotations

import os

from ..calibrate.params import load_params
from ..fmu import check_fmu
from ..ssp import write_ssp


def add_parser(sub):
    p = sub.add_parser("export-ssp", help="write an SSP 1.0 package: the FMU under resources/ and a parameter set "
                                          "(params.toml or .ssv) bound to it as an SSV")
    p.add_argument("--params", required=True, help="a parameter file: tvharness-params/1 (params.toml) or SSV 1.0 (.ssv)")
    p.add_argument("--fmu", default=os.environ.get("TV_FMU", "dist/TrackedVehicle.fmu"),
                   help="the FMU to package (default: $TV_FMU, then dist/TrackedVehicle.fmu)")
    p.add_argument("--out", required=True, help="the .ssp file to write (atomically); an existing file is replaced "
                                                "only when it is an SSP package")
    p.add_argument("--force", action="store_true", help="replace an existing --out whatever it is")
    p.add_argument("--component", default="vehicle", help="the component's name in the SSD (default: vehicle)")
    p.set_defaults(func=run)


def run(args) -> int:
    check_fmu(args.fmu)   # a clear message for a missing or broken FMU, before the file is checked against it
    pf = load_params(args.params, args.fmu)
    r = write_ssp(pf.parameters, args.fmu, args.out, source=args.params, component=args.component, force=args.force)
    print(f"export-ssp: wrote {args.out} ({r['bytes']} bytes): {r['ssd']} (component '{r['component']}', "
          f"{r['fmu']}), {r['ssv']} with {len(r['parameters'])} parameter(s): "
          + ", ".join(f"{k} = {v}" for k, v in sorted(r["parameters"].items())))
    print("export-ssp: the SSD and the SSV validate against the SSP 1.0 schemas (fmpy's)")
    return 0
