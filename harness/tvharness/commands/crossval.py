"""``tvharness crossval DEFINITION --fmu F --out DIR``: leave-one-run-out cross-validation of a
calibration definition (:mod:`tvharness.calibrate.crossval`; also ``calibrate --cross-validate loo``).
Exit codes: 0 every fold ran, 1 a fold failed (its row says why), 2 bad input (nothing run,
nothing written), 130 interrupted (the folds done written, marked so)."""
from __future__ import annotations

import os
import signal
import sys

from ..calibrate.crossval import crossval
from ..calibrate.cvreport import table_markdown
from ..errors import EXIT_INTERRUPTED
from .args import int_in, say, seconds


def add_parser(sub):
    p = sub.add_parser("crossval", help="leave-one-run-out cross-validation of a calibration definition: each run "
                                        "of each terrain scored by a calibration on all the others, against B_eff "
                                        "and the current regression fitted on the same runs",
                       description=__doc__.splitlines()[0])
    p.add_argument("spec", help="calibration definition (docs/calibrate.md); its experiments and test runs together "
                                "are the runs left out one at a time")
    add_common(p)
    p.set_defaults(func=main)


def add_common(p) -> None:
    p.add_argument("--fmu", default=os.environ.get("TV_FMU", "dist/TrackedVehicle.fmu"))
    p.add_argument("--out", required=True, help="output folder: a new one, or an earlier output of crossval")
    p.add_argument("--workers", type=int_in(0, 256), default=None,
                   help="local worker processes, one fold each at a time (default: the CPU count, at most the "
                        "folds; 0 = this process)")
    p.add_argument("--scheduler", default=None, help="a dask.distributed scheduler instead, e.g. tcp://host:8786")
    p.add_argument("--scheduler-timeout", type=seconds, default=10.0)
    p.add_argument("--no-progress", action="store_true")


def _on_sigterm(signum, frame):
    raise KeyboardInterrupt


def main(args) -> int:
    old = None
    try:
        old = signal.signal(signal.SIGTERM, _on_sigterm)
    except ValueError:
        pass
    try:
        o = crossval(args.spec, args.fmu, args.out, workers=args.workers, scheduler=args.scheduler,
                     connect_timeout=args.scheduler_timeout, progress=not args.no_progress, log=say)
    finally:
        if old is not None:
            signal.signal(signal.SIGTERM, old)
    print_summary(o)
    return o.code


def print_summary(o) -> None:
    s = o.summary
    print(table_markdown(s), end="")
    for r in o.records:
        if r.get("status") == "failed":
            print(f"crossval: fold {r['fold'] + 1} ({r['terrain']}/{r['run']}) failed: {r.get('error', '?')}",
                  file=sys.stderr)
    print(f"crossval: {s['folds_done']} of {s['folds_planned']} folds, {s['wall_s']:.0f} s ({s['where']})")
    if o.records:
        print(f"report: {o.out}/report.html")
    if o.code == EXIT_INTERRUPTED:
        print("crossval: interrupted: " + (f"the {len(o.records)} folds done are in {o.out} (marked so)" if o.records
                                           else "no fold finished; nothing written"), file=sys.stderr)
