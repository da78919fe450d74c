"""Command line: ``python -m tvharness <command>`` or ``tvharness <command>``.

This package holds every command: one module each in :data:`MODULES` (imported
statically: a missing dependency is an ImportError at start, never a silently missing
command), each with ``add_parser(subparsers)``, which registers its parser and sets
``func`` (taking the parsed args, returning the exit code). A command parses, calls the
harness's domain functions and I/O helpers, and prints: nothing outside this package
parses arguments or prints (``harness/tests/test_house_rules.py``).

:func:`main` is the one place where errors become exit codes (see
:mod:`tvharness.errors`): an :class:`~tvharness.errors.InputError` (a bad file, value,
option or environment) is its message and exit 2; Ctrl-C is exit 130, SIGTERM exit 143
(both unwind: every temporary file and folder is removed on the way out); anything else
is a bug in tvharness, reported as one (where to report it, and the traceback) with
exit 3.  A subcommand returns 0 or 1 (1: a gated experiment over its threshold).
"""
from __future__ import annotations

import argparse
import signal
import sys
import threading
import traceback

from ..errors import EXIT_BAD_INPUT, EXIT_INTERNAL, EXIT_INTERRUPTED, InputError

#: where an internal error (a bug) is to be reported
REPORT_BUGS_TO = ("the TrackedVehicle project's issue tracker (with the command line, the "
                  "message and the traceback below)")

from . import (bench, borealtc, calibrate, calibrate_table, crosscheck, crossval, crossval_table, export, export_ssp,
               generate, imports, linearize, manoeuvres, sweep, track, track_study, validate)

MODULES = {"manoeuvres": manoeuvres, "validate": validate, "generate": generate,
           "borealtc": borealtc, "sweep": sweep, "bench": bench,
           "linearize": linearize, "track": track, "track-study": track_study, "import": imports,
           "calibrate": calibrate, "calibrate-table": calibrate_table, "crossval": crossval,
           "crossval-table": crossval_table, "export-fmu": export, "export-ssp": export_ssp, "crosscheck": crosscheck}
SUBCOMMANDS = list(MODULES)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="tvharness", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="command", required=True)
    for mod in MODULES.values():
        mod.add_parser(sub)
    return p


class Terminated(KeyboardInterrupt):
    """SIGTERM: unwind like Ctrl-C (the ``finally`` blocks remove what the command made)."""


def _on_sigterm(signum, frame):
    raise Terminated()


def main(argv=None) -> int:
    old = None
    if threading.current_thread() is threading.main_thread():
        old = signal.signal(signal.SIGTERM, _on_sigterm)
    try:
        return _main(argv)
    finally:
        if old is not None:
            signal.signal(signal.SIGTERM, old)


def _main(argv) -> int:
    try:
        parser = build_parser()
        try:
            args = parser.parse_args(argv)
        except SystemExit as e:  # argparse: --help (0) or a bad option (2, its message printed)
            return int(e.code or 0) if isinstance(e.code, int) or e.code is None else EXIT_BAD_INPUT
        return int(args.func(args) or 0)
    except InputError as e:
        print(f"error: {e}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except ModuleNotFoundError as e:
        if not str(e.name).startswith(__package__):
            print(f"error: the Python package '{e.name}' is missing from this environment: install "
                  "the pinned requirements (make venv, or pip install -r requirements.txt)", file=sys.stderr)
            return EXIT_BAD_INPUT
        return _internal(e)
    except Terminated:
        print("terminated (SIGTERM)", file=sys.stderr)
        return 128 + signal.SIGTERM
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except Exception as e:  # a bug: say so, and where to report it
        return _internal(e)


def _internal(e: BaseException) -> int:
    tb = traceback.extract_tb(e.__traceback__)
    where = f" at {tb[-1].filename}:{tb[-1].lineno}" if tb else ""
    print(f"internal error (a bug in tvharness, not in your input): {type(e).__name__}: {e}{where}\n"
          f"please report it to {REPORT_BUGS_TO}", file=sys.stderr)
    traceback.print_exception(e, file=sys.stderr)
    return EXIT_INTERNAL


if __name__ == "__main__":
    sys.exit(main())
