"""``tvharness sweep``: the command line.

Exit codes: 0 every case ran, 1 some cases failed (their count is printed; the rows
hold the reasons), 2 a bad input (definition, option, FMU, output, scheduler; a
message, never a traceback), 130 / 143 interrupted by SIGINT / SIGTERM (the rows so
far are kept; ``--resume`` continues), 3 an internal error (a bug: please report it
with the command and the message).
"""
from __future__ import annotations

import argparse
import os
import signal
import sys
import traceback
from pathlib import Path

from .. import sweep as sweep_pkg
from ..errors import EXIT_BAD_INPUT, EXIT_OK
from ..sweep.execute import MAX_WORKERS, Interrupted, run_sweep
from ..sweep.spec import DEFAULT_CASE_TIMEOUT, MAX_CHUNK, MAX_SAMPLES, SweepError, load_spec
from .args import int_in, seconds

EXIT_FAILED = 1
EXIT_INTERNAL = 3


def add_parser(subparsers) -> argparse.ArgumentParser:
    pkg_doc = sweep_pkg.__doc__
    p = subparsers.add_parser(
        "sweep", help="run a parameter study (grid / Monte-Carlo / inputs / experiments)",
        description=pkg_doc.split("\n\n")[0], epilog=__doc__.split("\n\n", 1)[1],
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("spec", help="sweep definition (.toml or .json), see docs/sweep.md")
    p.add_argument("--fmu", default=os.environ.get("TV_FMU", "dist/TrackedVehicle.fmu"))
    p.add_argument("--out", required=True, help="result file: .csv or .parquet")
    p.add_argument("--workers", type=int_in(0, MAX_WORKERS), default=None,
                   help="local worker processes (default: CPU count; 0 = in this process)")
    p.add_argument("--scheduler", default=None, help="dask.distributed scheduler, e.g. tcp://host:8786")
    p.add_argument("--scheduler-timeout", type=seconds, default=10.0,
                   help="seconds to reach the scheduler (default 10)")
    p.add_argument("--resume", action="store_true", help="continue an interrupted sweep in --out")
    p.add_argument("--chunk-size", type=int_in(1, MAX_CHUNK), default=None, help="cases per task")
    p.add_argument("--samples", type=int_in(1, MAX_SAMPLES), default=None, help="override [sweep] samples")
    p.add_argument("--limit", type=int_in(0, 10**12), default=None,
                   help="run at most N of the missing cases (0: check the definition, the FMU and the output; "
                        "write nothing)")
    p.add_argument("--case-timeout", type=seconds, default=None,
                   help="stop a case after this many seconds of wall time (its row: status error; default "
                        f"[sweep] case_timeout, else {DEFAULT_CASE_TIMEOUT:g})")
    p.add_argument("--no-progress", action="store_true")
    p.set_defaults(func=main)
    return p


def _on_sigterm(signum, frame):
    raise Interrupted(signum)


def main(args: argparse.Namespace) -> int:
    installed = None
    try:
        installed = signal.signal(signal.SIGTERM, _on_sigterm)
    except ValueError:  # not the main thread
        pass
    try:
        return _main(args)
    except Interrupted as e:  # before or after the run
        return 128 + e.signum
    except KeyboardInterrupt:
        return 130
    finally:
        if installed is not None:
            signal.signal(signal.SIGTERM, installed)


def _main(args: argparse.Namespace) -> int:
    try:
        overrides = {}
        if args.samples is not None:
            overrides["samples"] = args.samples
        if args.case_timeout is not None:
            overrides["case_timeout"] = args.case_timeout
        spec = load_spec(args.spec, **overrides)
        res = run_sweep(spec, args.fmu, args.out, workers=args.workers, scheduler=args.scheduler,
                        resume=args.resume, chunk_size=args.chunk_size, progress=not args.no_progress,
                        limit=args.limit, connect_timeout=args.scheduler_timeout)
    except SweepError as e:
        print(f"sweep: {e}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except (KeyboardInterrupt, SystemExit):
        raise
    except Exception:  # noqa: BLE001 - a bug, not an input mistake
        print("sweep: internal error (a bug in tvharness, not in your input); please report it with "
              "the command line and this message:\n" + traceback.format_exc(), file=sys.stderr)
        return EXIT_INTERNAL
    if args.limit == 0:
        print(f"checked (--limit 0): the definition ({res.n_cases} cases), the FMU and {res.out} "
              + (f"({res.n_skipped} cases done there, every row a case of this definition made by this FMU)"
                 if res.n_skipped or Path(res.out).exists() else "(new)") + "; nothing run, nothing written")
        return EXIT_OK
    workers = args.workers if args.workers is not None else os.cpu_count()
    where = f"scheduler {args.scheduler}" if args.scheduler else f"{workers} local worker(s)"
    print(f"{res.n_run} cases run ({res.n_failed} failed), {res.n_skipped} already done, "
          f"{res.n_cases} in the sweep; {res.wall_s:.2f} s, {res.rate:.1f} cases/s on {where}; "
          f"rows in {res.out}")
    if res.interrupted:
        name = signal.Signals(res.signal or signal.SIGINT).name
        print(f"interrupted ({name}): the rows above are kept; rerun with --resume to continue",
              file=sys.stderr)
        return 128 + int(res.signal or signal.SIGINT)
    if res.n_failed:
        print(f"sweep: {res.n_failed} of {res.n_run} cases failed (status column of {res.out}); "
              "--resume retries them", file=sys.stderr)
        return EXIT_FAILED
    return EXIT_OK
