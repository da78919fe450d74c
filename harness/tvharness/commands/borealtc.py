"""``tvharness borealtc``: the model against real BorealTC runs, report only (no pose
ground truth, no gate): the dataset's two runs (``--data DIR`` or ``$TV_BOREALTC``), or
without them the converted runs this repository ships (``data/borealtc``)."""
from __future__ import annotations

import tempfile
from pathlib import Path

from .. import borealtc
from ..errors import InputError
from .validate import report_and_gate


def add_parser(sub):
    p = sub.add_parser("borealtc", help="run the model against the two real BorealTC runs "
                                        "(report only: no pose ground truth, no gate)")
    p.add_argument("--data", default=None,
                   help="the BorealTC dataset's folder (ASPHALT/, SANDY_LOAM/, ...): its two runs "
                        f"{', '.join(borealtc.RUNS)} (default: $TV_BOREALTC; without it, the converted runs this "
                        "repository ships in data/borealtc)")
    p.add_argument("--fmu", required=True, help="path of TrackedVehicle.fmu")
    p.add_argument("--out", required=True, help="report folder: a new one, or a previous report of this "
                                                "command (replaced atomically); never the data's folder")
    p.add_argument("--no-progress", action="store_true")
    p.set_defaults(func=run)


def run(args) -> int:
    """Write the metadata into a temporary folder and validate it, report-only."""
    data = Path(args.data) if args.data else borealtc.default_data_dir()
    if data is None:
        shipped = borealtc.SHIPPED
        if not shipped.is_dir():
            raise InputError(f"no BorealTC data: give --data DIR (the dataset) or set TV_BOREALTC (the runs "
                             f"this repository ships are not at {shipped})")
        return report_and_gate([shipped], args.fmu, args.out, no_gate=True, no_progress=args.no_progress,
                               command="borealtc")
    if not (data / "ASPHALT").is_dir():
        raise InputError(f"no BorealTC data at {data} (expected ASPHALT/ and SANDY_LOAM/)")
    with tempfile.TemporaryDirectory(prefix="tv-borealtc-") as tmp:
        borealtc.write_metadata(data, tmp)
        return report_and_gate([tmp], args.fmu, args.out, no_gate=True, no_progress=args.no_progress,
                               command="borealtc", inputs=[data])
