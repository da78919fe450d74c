"""Errors raised for bad experiment files.

Every problem with an input file is reported as :class:`ExperimentError`, whose
message starts with ``file:line:column:`` (1-based; 0 when not applicable) so that
editors and CI logs can jump to it.  The CLI turns it into exit code 2.
"""
from __future__ import annotations

import os

EXIT_OK = 0
EXIT_GATE = 1
EXIT_BAD_INPUT = 2


class ExperimentError(Exception):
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
