"""Errors and exit codes.

Every mistake in what the user gave -- a file, a value, an option, the environment --
is an :class:`InputError`: the CLI prints its message and exits with
:data:`EXIT_BAD_INPUT` (2), never a traceback.  A problem in an input file is an
:class:`ExperimentError`, whose message starts with ``file:line:column:`` (1-based; 0
when not applicable) so that editors and CI logs can jump to it.  An output folder
the command may not write or replace is an :class:`OutputError`. An FMU that is not usable
here (no binary for this platform: ``tvharness.fmu.BadFmuError``) or that refuses to be
instantiated (:class:`FmuRefusedError`) is an input too.

Exit codes (the same for every command):

- 0 (:data:`EXIT_OK`) done; every gated experiment within its thresholds;
- 1 (:data:`EXIT_GATE`) an experiment with ``gate: true`` is over a threshold;
- 2 (:data:`EXIT_BAD_INPUT`) a bad input: file, value, option or environment;
- 3 (:data:`EXIT_INTERNAL`) an internal error, a bug in tvharness (reported as one);
- 130 (:data:`EXIT_INTERRUPTED`) interrupted (Ctrl-C).
"""
from __future__ import annotations

import os

EXIT_OK = 0
EXIT_GATE = 1
EXIT_BAD_INPUT = 2
EXIT_INTERNAL = 3
EXIT_INTERRUPTED = 130


class InputError(Exception):
    """A mistake in what the user gave (exit 2); ``str()`` is the whole message."""


class ExperimentError(InputError):
    """A bad experiment file: names the file, the line and the column."""

    def __init__(self, path, line: int, column: int, message: str, column_name: str | None = None):
        self.path = os.fspath(path)
        self.line = int(line)
        self.column = int(column)
        self.column_name = column_name
        self.message = message
        super().__init__(str(self))

    def __str__(self) -> str:
        col = f" (column '{self.column_name}')" if self.column_name else ""
        return f"{self.path}:{self.line}:{self.column}: {self.message}{col}"


class OutputError(InputError):
    """An output folder that may not be written or replaced (names it and why)."""


#: names of the fmi2Status values, for messages
FMI2_STATUS = ("fmi2OK", "fmi2Warning", "fmi2Discard", "fmi2Error", "fmi2Fatal", "fmi2Pending")


class FmuError(RuntimeError):
    """An FMI call failed. The message holds the FMI function, the status it returned and
    what the FMU logged during the call (``function``, ``status``, ``log`` and ``where``
    are kept as attributes)."""

    def __init__(self, function: str, status: int | None, log=(), where: str = ""):
        self.function = function
        self.status = status
        self.log = [str(m) for m in log]
        self.where = where
        if status is None:
            st = "failed"
        elif 0 <= status < len(FMI2_STATUS):
            st = f"returned {FMI2_STATUS[status]}"
        else:
            st = f"returned the invalid status {status}"
        at = f" {where}" if where else ""
        said = "; the FMU logged: " + " | ".join(self.log) if self.log else "; the FMU logged nothing"
        super().__init__(f"{function}{at} {st}{said}")


class FmuRefusedError(FmuError, InputError):
    """``fmi2Instantiate`` refused the FMU given (another GUID, its
    ``resources/start_values.toml`` edited or out of range, ...): a problem of the input
    FMU, exit 2 with the FMU's own message."""
