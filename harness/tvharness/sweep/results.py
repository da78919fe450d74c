"""Sweep results: one row per case id, written as chunks finish, resumable.

- CSV (``.csv``): rows appended and flushed per chunk with the ``csv`` module; floats
  in their shortest round-trip form (``repr``), so they read back bit for bit.
- Parquet (``.parquet``/``.pq``): rows are collected for up to ``flush_s`` seconds
  (default 2) and then written as a part file in ``<out>.parts/`` (written to a
  temporary name and renamed: a part is complete or absent); when the run ends, or is
  interrupted, the parts are streamed into ``<out>``; a complete sweep removes the
  parts. A ``kill -9`` loses at most the last ``flush_s`` seconds of rows.

Exactly one row per case id: a case that failed and is retried on ``--resume`` gets
a new row, and the failed one is dropped when the run closes (and, should the run be
killed first, when the output is next opened); :func:`read_results` keeps the last
row of an id as well.

Every output has its record (:mod:`.record`: the FMU that made the rows), locked while a
sweep reads or writes the output; ``--resume`` checks it. ``dry=True`` (``--limit 0``)
reads what a resume would read and checks it, and writes nothing.
"""
from __future__ import annotations

import csv
import math
import os
import shutil
import time
from pathlib import Path
from typing import Any, Iterable

from ..outdir import check_parent
from ..errors import OutputError
from .record import OutputRecord
from .spec import STR_COLUMNS, SweepError

PARQUET_SUFFIXES = (".parquet", ".pq")


def _parts_dir(out: Path) -> Path:
    return out.with_name(out.name + ".parts")


def _cell(v: Any):
    """A CSV cell: None empty, floats by repr (numpy scalars as Python numbers), text on one line."""
    if v is None:
        return ""
    if isinstance(v, bool):
        return "True" if v else "False"
    if isinstance(v, float):
        return repr(float(v))
    if isinstance(v, int):
        return str(int(v))
    if hasattr(v, "item"):  # a numpy scalar
        return _cell(v.item())
    return str(v).replace("\r", " ").replace("\n", " | ")


def _parse_cell(v: str) -> Any:
    if v == "":
        return None
    if v in ("True", "False"):
        return v == "True"
    try:
        return int(v)
    except ValueError:
        pass
    try:
        return float(v)
    except ValueError:
        return v


class RowWriter:
    """Writes the rows of ``out`` (``.csv`` or ``.parquet``) as chunks finish.

    ``done``: ids of the cases whose row is ``ok`` (skipped on resume); ``failed``: ids
    whose row is an error (run again on resume, their new row replaces the old one).
    ``identity``: the FMU's (``fmu_sha256``, ``fmu_guid``, ``fmu``, ...), checked against the
    output's record on resume and written into the record of a new output; ``dry``: check
    only (see the module doc); ``defer``: read and check only, until :meth:`begin` (the caller
    checks the rows first: a refusal leaves the output exactly as it was).
    """

    def __init__(self, out: str | os.PathLike, columns: list[str], resume: bool,
                 types: dict[str, str] | None = None, flush_s: float = 2.0, identity: dict | None = None,
                 dry: bool = False, defer: bool = False):
        self.out = Path(out)
        self.flush_s = flush_s
        self._buf: dict[str, list] = {c: [] for c in columns}
        self._n_buf = 0
        self._last_flush = time.monotonic()
        self.columns = list(columns)
        self.types = types
        self.fmt = "parquet" if self.out.suffix in PARQUET_SUFFIXES else "csv"
        if self.fmt == "csv" and self.out.suffix != ".csv":
            raise SweepError(f"{out}: the output must end in .csv or .parquet")
        if self.out.is_dir():
            raise SweepError(f"{out} is a folder; the output is a .csv or .parquet file")
        self.done: set[str] = set()
        self.failed: set[str] = set()
        self._replaced: set[str] = set()   # failed ids written again in this run
        self._dups: set[str] = set()       # ids with more than one row on disk
        self._closed = False
        self.dry = dry
        self.pending = None
        try:
            check_parent(self.out)
        except OutputError as e:
            raise SweepError(str(e)) from None
        self.record = None
        if identity is not None and not dry:
            self.out.parent.mkdir(parents=True, exist_ok=True)
        if identity is not None and (not dry or self.out.parent.is_dir()):
            self.record = OutputRecord(self.out, create=not dry)  # locked: one sweep per output
        try:
            self._open(resume, identity, defer)
        except BaseException:
            if self.record is not None:
                self.record.close(remove=self.record.created)
            raise

    def begin(self) -> None:
        """Open the output for writing (after a ``defer``: what was read is read again)."""
        if self.pending is None:
            return
        exists, identity = self.pending
        self.pending = None
        self.done, self.failed, self._dups = set(), set(), set()
        try:
            self._write_open(exists, identity)
        except BaseException:
            if self.record is not None:
                self.record.close(remove=self.record.created)
            raise

    def _open(self, resume: bool, identity: dict | None, defer: bool = False) -> None:
        out = self.out
        parts = _parts_dir(out)
        exists = out.exists() or parts.exists()
        self.created = not exists
        if exists and not resume:
            raise SweepError(f"{out} exists: pass --resume (resume=True) to continue it, or remove it")
        if exists and self.record is not None:
            self.record.check(identity)
        try:
            if self.dry or defer:
                if exists:
                    self._scan_csv(keep_torn=False) if self.fmt == "csv" else self._scan_parquet()
                if defer and not self.dry:
                    self.pending = (exists, identity)
                return
        except OSError as e:
            raise SweepError(f"{out}: cannot read the output ({e.strerror or e})") from None
        self._write_open(exists, identity)

    def _write_open(self, exists: bool, identity: dict | None) -> None:
        out = self.out
        try:
            out.parent.mkdir(parents=True, exist_ok=True)
            if self.fmt == "csv":
                self._open_csv(exists)
            else:
                self._open_parquet()
            if not exists and self.record is not None:
                self.record.write(identity)
        except OSError as e:
            raise SweepError(f"{out}: cannot write the output ({e.strerror or e})") from None

    # -- bookkeeping ------------------------------------------------------------
    def _saw(self, case_id: str, status: str) -> None:
        if case_id in self.done or case_id in self.failed:
            self._dups.add(case_id)
            self.done.discard(case_id)
            self.failed.discard(case_id)
        (self.done if status == "ok" else self.failed).add(case_id)

    # -- CSV ----------------------------------------------------------------------
    def _open_csv(self, exists: bool) -> None:
        tmp = self.out.with_name(self.out.name + ".tmp")
        if tmp.exists():
            tmp.unlink()  # an interrupted compaction: the output itself is intact
        if not exists:
            self._f = open(self.out, "w", newline="", encoding="utf-8")
            self._w = csv.writer(self._f, lineterminator="\n")
            self._w.writerow(self.columns)
            self._f.flush()
            return
        _cut_torn_line(self.out)
        header = self._scan_csv()
        if self._dups:
            self._compact_csv(self._dups)
            self._dups = set()
        self._f = open(self.out, "a", newline="", encoding="utf-8")
        self._w = csv.writer(self._f, lineterminator="\n")
        if header is None:
            self._w.writerow(self.columns)
            self._f.flush()

    def _scan_csv(self, keep_torn: bool = True) -> list | None:
        """Read the ids and statuses of the CSV's rows (``keep_torn=False``: a last line
        without its newline, torn by a kill, is not read); its header (None when empty)."""
        def lines(f):  # one row per line: the writer puts no newline inside a cell
            for line in f:
                if keep_torn or line.endswith("\n"):
                    yield line

        try:
            with open(self.out, newline="", encoding="utf-8") as f:
                r = csv.reader(lines(f))
                header = next(r, None)
                if header is not None and header != self.columns:
                    raise SweepError(f"{self.out}: its columns differ from this sweep's; cannot resume")
                for row in r:
                    if row:
                        self._saw(row[0], row[-1])
        except (UnicodeDecodeError, csv.Error) as e:
            raise SweepError(f"{self.out}: not a sweep output ({e}); cannot resume") from None
        return header

    def _compact_csv(self, ids: set[str]) -> None:
        """Rewrite the CSV keeping only the last row of each id in ``ids`` (atomically)."""
        last: dict[str, int] = {}
        with open(self.out, newline="", encoding="utf-8") as f:
            for i, row in enumerate(csv.reader(f)):
                if row and row[0] in ids:
                    last[row[0]] = i
        tmp = self.out.with_name(self.out.name + ".tmp")
        with open(self.out, newline="", encoding="utf-8") as f, open(tmp, "w", newline="", encoding="utf-8") as g:
            w = csv.writer(g, lineterminator="\n")
            for i, row in enumerate(csv.reader(f)):
                if row and (i == 0 or row[0] not in last or last[row[0]] == i):
                    w.writerow(row)
            g.flush()
            os.fsync(g.fileno())
        os.replace(tmp, self.out)

    # -- Parquet ------------------------------------------------------------------
    def _open_parquet(self) -> None:
        import pyarrow.parquet as pq

        parts = _parts_dir(self.out)
        self._n_part = 0
        if self.out.exists() and not parts.exists():
            # a finished (or older) output: its rows become part 0 of the continued run
            try:
                cols = pq.read_schema(self.out).names
            except Exception as e:  # noqa: BLE001 - not Parquet
                raise SweepError(f"{self.out}: not a Parquet sweep output ({e}); cannot resume") from None
            if cols != self.columns:
                raise SweepError(f"{self.out}: its columns differ from this sweep's; cannot resume")
            parts.mkdir()
            shutil.copyfile(self.out, parts / "part-000000.parquet")
        parts.mkdir(exist_ok=True)
        for p in parts.glob("*.tmp"):
            p.unlink()
        for p in self._part_files():
            try:
                t = pq.read_table(p, columns=["case_id", "status"])
                names = pq.read_schema(p).names
            except Exception:  # noqa: BLE001 - a part cut short by a kill: its cases run again
                p.unlink()
                continue
            if names != self.columns:
                raise SweepError(f"{p}: its columns differ from this sweep's; cannot resume")
            for i, s in zip(t.column("case_id").to_pylist(), t.column("status").to_pylist()):
                self._saw(i, s)
            self._n_part = max(self._n_part, int(p.stem.split("-")[1]) + 1)

    def _scan_parquet(self) -> None:
        """The ids and statuses of a Parquet output, read only (``dry``)."""
        import pyarrow.parquet as pq

        parts = _parts_dir(self.out)
        files = self._part_files() if parts.exists() else [self.out]
        for p in files:
            try:
                names = pq.read_schema(p).names
                t = pq.read_table(p, columns=["case_id", "status"])
            except Exception as e:  # noqa: BLE001 - a part cut short by a kill (run again), or not Parquet
                if p == self.out:
                    raise SweepError(f"{self.out}: not a Parquet sweep output ({e}); cannot resume") from None
                continue
            if names != self.columns:
                raise SweepError(f"{p}: its columns differ from this sweep's; cannot resume")
            for i, s in zip(t.column("case_id").to_pylist(), t.column("status").to_pylist()):
                self._saw(i, s)

    def _part_files(self) -> list[Path]:
        return sorted(_parts_dir(self.out).glob("part-*.parquet"))

    # -- writing ------------------------------------------------------------------
    def write(self, rows: Iterable[dict]) -> None:
        """Append rows (dicts keyed by column; missing columns are empty)."""
        rows = list(rows)
        if not rows:
            return
        self.write_columns({c: [r.get(c) for r in rows] for c in self.columns}, len(rows))

    def write_columns(self, cols: dict[str, list], n: int) -> None:
        """Append ``n`` rows given as columns (lists of equal length; missing columns empty)."""
        if n == 0:
            return
        empty = [None] * n
        data = [cols.get(c, empty) for c in self.columns]
        ids, status = cols["case_id"], cols["status"]
        for i, s in zip(ids, status):
            if i in self.failed:
                self._replaced.add(i)
            elif i in self.done:
                self._dups.add(i)
            self.failed.discard(i)
            (self.done if s == "ok" else self.failed).add(i)
        if self.fmt == "csv":
            self._w.writerows([_cell(v) for v in row] for row in zip(*data))
            self._f.flush()
            return
        for c, v in zip(self.columns, data):
            self._buf[c].extend(v)
        self._n_buf += n
        if time.monotonic() - self._last_flush >= self.flush_s:
            self.flush()

    def flush(self) -> None:
        """Write the collected Parquet rows as a part file now."""
        self._last_flush = time.monotonic()
        if self.fmt == "csv" or not self._n_buf:
            return
        import pyarrow.parquet as pq

        parts = _parts_dir(self.out)
        tmp = parts / f"part-{self._n_part:06d}.tmp"
        pq.write_table(_to_table(self._buf, self.columns, self.types), tmp)
        os.replace(tmp, parts / f"part-{self._n_part:06d}.parquet")  # atomic
        self._n_part += 1
        self._buf = {c: [] for c in self.columns}
        self._n_buf = 0

    def abort(self) -> None:
        """Close without writing what is pending; a file this writer created is removed (and
        its record)."""
        if self._closed:
            return
        self._closed = True
        f = getattr(self, "_f", None)
        if f is not None:
            f.close()
        if self.created and not self.dry:
            if self.out.exists():
                self.out.unlink()
            shutil.rmtree(_parts_dir(self.out), ignore_errors=True)
        if self.record is not None:
            self.record.close(remove=self.created and not self.dry)

    def close(self, complete: bool) -> None:
        """Close; drop rows superseded in this run; for Parquet stream the parts into ``out``
        (always, so partial results stay readable) and remove them when ``complete``."""
        if self._closed:
            return
        if self.dry or self.pending is not None:
            self.abort()
            return
        try:
            self._close(complete)
        finally:
            if self.record is not None:
                self.record.close()

    def _close(self, complete: bool) -> None:
        self._closed = True
        superseded = self._replaced | self._dups
        if self.fmt == "csv":
            self._f.close()
            if superseded:
                self._compact_csv(superseded)
            return
        import pyarrow as pa
        import pyarrow.parquet as pq

        # a complete run without superseded rows writes its last rows straight into the output
        # (its parts are removed next); otherwise they become a part first, so that the parts
        # (what --resume reads) hold every row
        direct = complete and not superseded and self._n_buf > 0
        if not direct:
            self.flush()
        files = self._part_files()
        last: dict[str, tuple[int, int]] = {}
        if superseded:
            for fi, p in enumerate(files):
                for ri, i in enumerate(pq.read_table(p, columns=["case_id"]).column("case_id").to_pylist()):
                    if i in superseded:
                        last[i] = (fi, ri)
        schema = _to_table({}, self.columns, self.types).schema
        tmp = self.out.with_name(self.out.name + ".tmp")
        with pq.ParquetWriter(tmp, schema) as w:
            for fi, p in enumerate(files):
                t = pq.read_table(p)
                if t.schema != schema:
                    t = t.cast(schema)
                if last:
                    ids = t.column("case_id").to_pylist()
                    keep = [i not in last or last[i] == (fi, ri) for ri, i in enumerate(ids)]
                    t = t.filter(pa.array(keep))
                if t.num_rows:
                    w.write_table(t)
            if direct:
                t = _to_table(self._buf, self.columns, self.types)
                w.write_table(t if t.schema == schema else t.cast(schema))
        os.replace(tmp, self.out)
        if complete:
            shutil.rmtree(_parts_dir(self.out), ignore_errors=True)


def _cut_torn_line(path: Path) -> None:
    """A kill in the middle of a write leaves a torn last line: cut it."""
    with open(path, "r+b") as f:
        f.seek(0, os.SEEK_END)
        pos = f.tell()
        if pos == 0:
            return
        f.seek(pos - 1)
        if f.read(1) == b"\n":
            return
        while pos > 0:
            start = max(0, pos - (1 << 16))
            f.seek(start)
            i = f.read(pos - start).rfind(b"\n")
            if i >= 0:
                f.truncate(start + i + 1)
                return
            pos = start
        f.truncate(0)


def _to_table(cols: dict[str, list], columns: list[str], types: dict[str, str] | None = None):
    import pyarrow as pa

    n = len(next(iter(cols.values()))) if cols else 0
    arrays = []
    for c in columns:
        vals = cols.get(c, [None] * n)
        kind = (types or {}).get(c)
        if kind is None:  # infer (no definition at hand)
            if c in STR_COLUMNS:
                kind = "str"
            else:
                ks = {type(v) for v in vals if v is not None}
                kind = "bool" if ks and ks <= {bool} else "int" if ks and ks <= {int} else "float"
        if kind == "str":
            arrays.append(pa.array([None if v is None else str(v) for v in vals], type=pa.string()))
        elif kind == "bool":
            arrays.append(pa.array(vals, type=pa.bool_()))
        elif kind == "int":
            arrays.append(pa.array(vals, type=pa.int64()))
        else:
            arrays.append(pa.array([math.nan if v is None else float(v) for v in vals], type=pa.float64()))
    return pa.table(arrays, names=columns)


def read_results(path: str | os.PathLike) -> list[dict]:
    """Rows of a sweep output (CSV or Parquet), numbers as Python numbers, sorted by case id;
    one row per id (the last written)."""
    path = Path(path)
    if path.suffix in PARQUET_SUFFIXES:
        import pyarrow.parquet as pq

        rows = pq.read_table(path).to_pylist()
    else:
        with open(path, newline="", encoding="utf-8") as f:
            rows = [{k: _parse_cell(v) for k, v in r.items()} for r in csv.DictReader(f)]
    by_id = {}
    for r in rows:
        by_id[r["case_id"]] = r
    return [by_id[k] for k in sorted(by_id)]
