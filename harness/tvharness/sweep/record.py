"""The record of a sweep output, and the lock that keeps a second sweep off it.

Next to every output (CSV or Parquet) the sweep that creates it writes ``<out>.sweep.json``:
the format, the SHA-256 and the GUID of the FMU that made the rows, the FMU's path and the
definition's (for messages). ``--resume`` continues an output only when the record names
the same FMU (a row of another model is never mixed in); an output without a record (an
older harness's, or a record removed) is not resumed.

A sweep holds an exclusive ``flock`` on the record for as long as it reads or writes the
output: a second sweep on the same output (two ``--resume`` runs at once) is refused
before it reads a row. The record is never replaced, only written in place under the lock,
so the lock is always on the file every sweep opens. Without ``fcntl`` (Windows) there is
no lock (the identity is still checked).
"""
from __future__ import annotations

import json
import os
from pathlib import Path

from .. import textio
from .spec import SweepError

try:
    import fcntl
except ImportError:  # pragma: no cover - Windows
    fcntl = None  # type: ignore[assignment]

RECORD_FORMAT = "tvharness-sweep-output/1"


def record_path(out) -> Path:
    out = Path(out)
    return out.with_name(out.name + ".sweep.json")


class OutputRecord:
    """The locked record of output ``out`` (see the module doc). ``create``: make the file
    when it is missing (a run that writes); without, a missing record is left missing (a
    run that only checks, ``--limit 0``)."""

    def __init__(self, out, create: bool = True):
        self.out = Path(out)
        self.path = record_path(out)
        self.fd = None
        self.created = False
        flags = os.O_RDWR | (os.O_CREAT if create else 0)
        existed = self.path.exists()
        try:
            self.fd = os.open(self.path, flags, 0o644)
        except FileNotFoundError:
            return
        except OSError as e:
            raise SweepError(f"{self.out}: cannot open its record {self.path.name} ({e.strerror or e})") from None
        self.created = not existed
        if fcntl is not None:
            try:
                fcntl.flock(self.fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                os.close(self.fd)
                self.fd = None
                raise SweepError(f"{self.out}: another sweep is writing this output now (it holds the lock on "
                                 f"{self.path.name}); wait for it, or write to another --out") from None

    def read(self) -> dict | None:
        """The record's content; None when there is none (a new output, or an empty record)."""
        if self.fd is None:
            return None
        os.lseek(self.fd, 0, os.SEEK_SET)
        chunks = []
        while True:
            b = os.read(self.fd, 1 << 16)
            if not b:
                break
            chunks.append(b)
        raw = b"".join(chunks)
        if not raw.strip():
            return None
        try:
            rec = json.loads(raw.decode("utf-8"))
        except (UnicodeDecodeError, ValueError):
            raise SweepError(f"{self.out}: its record {self.path.name} is damaged (not JSON); cannot tell which FMU "
                             "made the rows: write to another --out") from None
        if not isinstance(rec, dict) or rec.get("format") != RECORD_FORMAT:
            raise SweepError(f"{self.out}: {self.path.name} is not a sweep output record ({RECORD_FORMAT})")
        return rec

    def write(self, identity: dict) -> None:
        """Write the record (in place, under the lock)."""
        data = (textio.dumps({"format": RECORD_FORMAT, **identity}) + "\n").encode("utf-8")
        os.lseek(self.fd, 0, os.SEEK_SET)
        os.ftruncate(self.fd, 0)
        os.write(self.fd, data)
        os.fsync(self.fd)

    def check(self, identity: dict) -> None:
        """The rows of the existing output were made by the FMU of ``identity`` (its
        ``fmu_sha256``); a SweepError otherwise, or when there is no record to tell."""
        rec = self.read()
        if rec is None:
            raise SweepError(f"{self.out}: has no record of the FMU that made its rows ({self.path.name} is missing: "
                             "an output of an older tvharness, or the record was removed); resuming could mix the "
                             "rows of two models: write to a new --out")
        if rec.get("fmu_sha256") != identity["fmu_sha256"]:
            raise SweepError(f"{self.out}: its rows were made by another FMU ({rec.get('fmu', '?')}, GUID "
                             f"{rec.get('fmu_guid', '?')}, SHA-256 {str(rec.get('fmu_sha256'))[:16]}...) than --fmu "
                             f"{identity['fmu']} (GUID {identity['fmu_guid']}, SHA-256 "
                             f"{identity['fmu_sha256'][:16]}...): resuming would mix two models' rows; give the same "
                             "FMU, or write to a new --out")

    def close(self, remove: bool = False) -> None:
        """Release the lock; ``remove``: delete the record too (an output that was not kept)."""
        if self.fd is None:
            return
        if remove:
            try:
                self.path.unlink()
            except OSError:
                pass
        os.close(self.fd)
        self.fd = None
