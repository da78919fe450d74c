"""The user's text files, read and written the same way by every command.

Reading (every error an :class:`~tvharness.errors.ExperimentError`, the harness's error of
an input file: it names the file and, where it applies, the line and column,
``file:line:column: message``):

- :func:`read_text`: the bytes of a file as UTF-8 text; a byte-order mark (Excel's
  "CSV UTF-8", Notepad) is dropped, an undecodable byte is an error at its line:column;
- :func:`parse_document`: JSON (duplicate keys refused) or TOML text as a dict, nested at
  most :data:`MAX_DEPTH` levels (deeper is refused before any checker or message has to
  recurse into it, however deep the parser itself got);
- :func:`csv_rows`: the rows of CSV text with their line numbers (a cell longer than
  :data:`MAX_CELL` characters is refused at its line; blank lines at the end are dropped;
  ``comments``: lines starting with ``#`` are skipped).

Writing: :func:`dumps` / :func:`write_json` write strict JSON (RFC 8259) only: a NaN or
an infinity -- a metric without data, a value that overflowed -- is written as ``null``
(never the tokens ``NaN``/``Infinity``, which no strict parser reads), numpy scalars and
arrays as numbers and lists, anything else not JSON an error (a bug, not a silent
``str()``). Every JSON file the harness writes goes through it
(``harness/tests/test_harness_fuzz_hostile.py`` checks the sources).
"""
from __future__ import annotations

import csv
import errno
import io
import json
import math
import os
import re
import sys
import tomllib
from pathlib import Path

from .errors import ExperimentError

#: the deepest nesting of tables/arrays a definition or metadata file may have
MAX_DEPTH = 32
#: the longest CSV cell (characters); a number is a few dozen
MAX_CELL = 4096


#: an input file that cannot be read as the text it should be (line and column 0 when they
#: do not apply)
TextFileError = ExperimentError


# --------------------------------------------------------------------------- reading
def read_bytes(path, what: str = "file", reported=None) -> bytes:
    """The bytes of ``path``; a TextFileError (naming ``reported``, default ``path``) saying
    why they cannot be read."""
    where = path if reported is None else reported
    try:
        return Path(path).read_bytes()
    except OSError as e:
        why = {errno.ELOOP: "a symbolic link loop", errno.ENOENT: "not found",
               errno.EISDIR: "a folder, not a file", errno.EACCES: "permission denied"}.get(
            e.errno, e.strerror or str(e))
        raise TextFileError(where, 0, 0, f"cannot read the {what} {path}: {why}") from None
    except ValueError as e:  # an embedded NUL in the path
        raise TextFileError(repr(str(path)), 0, 0, f"not a valid path: {e}") from None


def decode(path, raw: bytes) -> str:
    """UTF-8 text of ``raw`` (a byte-order mark dropped); an undecodable byte is an error
    at its line:column."""
    try:
        return raw.decode("utf-8-sig")
    except UnicodeDecodeError as e:
        start = e.start
        line = raw.count(b"\n", 0, start) + 1
        col = start - (raw.rfind(b"\n", 0, start) + 1) + 1
        raise TextFileError(path, line, col, f"not UTF-8 text: byte 0x{raw[start]:02x} cannot be decoded "
                                             "(save the file as UTF-8)") from None


def read_text(path, what: str = "file") -> str:
    """:func:`read_bytes` then :func:`decode`."""
    return decode(path, read_bytes(path, what))


class _DuplicateKey(Exception):
    def __init__(self, key):
        self.key = key


def _no_duplicates(pairs):
    d = {}
    for k, v in pairs:
        if k in d:
            raise _DuplicateKey(k)
        d[k] = v
    return d


def depth(v, limit: int = MAX_DEPTH) -> int:
    """How deeply ``v`` nests lists and dicts (a scalar: 0), counted up to ``limit + 1``
    (without recursion: any depth is safe)."""
    deepest = 0
    stack = [(v, 0)]
    while stack:
        x, d = stack.pop()
        if isinstance(x, (dict, list, tuple)):
            d += 1
            if d > deepest:
                deepest = d
                if d > limit:
                    return d
            stack.extend((y, d) for y in (x.values() if isinstance(x, dict) else x))
    return deepest


def parse_document(path, text: str, kind: str | None = None, what: str = "file") -> dict:
    """``text`` parsed as JSON (``kind="json"``, or a ``.json`` path) or TOML (else): a dict.
    Syntax errors, duplicate JSON keys, a top level that is not a table/object and a
    nesting deeper than :data:`MAX_DEPTH` are TextFileErrors at their line:column."""
    kind = kind or ("json" if Path(path).suffix.lower() == ".json" else "toml")
    if not text.strip():
        raise TextFileError(path, 1, 1, f"empty {what}")
    try:
        if kind == "json":
            data = json.loads(text, object_pairs_hook=_no_duplicates)
        else:
            data = tomllib.loads(text)
    except json.JSONDecodeError as e:
        raise TextFileError(path, e.lineno, e.colno, f"invalid JSON: {e.msg}") from None
    except tomllib.TOMLDecodeError as e:
        m = re.search(r"line (\d+), column (\d+)", str(e))
        ln, col = (int(m.group(1)), int(m.group(2))) if m else (1, 0)
        raise TextFileError(path, ln, col, f"invalid TOML: {e}") from None
    except _DuplicateKey as e:
        hits = [m.start() for m in re.finditer(r'"' + re.escape(str(e.key)) + r'"\s*:', text)]
        pos = hits[1] if len(hits) > 1 else (hits[0] if hits else 0)
        line, col = _position(text, pos)
        raise TextFileError(path, line, col, f"duplicate key '{e.key}' (JSON keeps only the last one; "
                                             "say it once)") from None
    except RecursionError:
        raise TextFileError(path, 1, 1, f"{kind.upper()} nested too deeply (at most {MAX_DEPTH} levels of "
                                        "tables and arrays)") from None
    if not isinstance(data, dict):
        raise TextFileError(path, 1, 1, f"the {what} must be a {'JSON object' if kind == 'json' else 'TOML table'}"
                                        f", not {type(data).__name__}")
    d = depth(data)
    if d > MAX_DEPTH:
        raise TextFileError(path, 1, 1, f"{kind.upper()} nested more than {MAX_DEPTH} levels deep (tables and "
                                        "arrays inside each other): no definition of this harness needs that")
    return data


def load_document(path, what: str = "file", kind: str | None = None) -> tuple[dict, str]:
    """``(data, text)`` of a JSON or TOML file (:func:`read_text` + :func:`parse_document`)."""
    text = read_text(path, what)
    return parse_document(path, text, kind, what), text


def _position(text: str, pos: int) -> tuple[int, int]:
    return text.count("\n", 0, pos) + 1, pos - (text.rfind("\n", 0, pos) + 1) + 1


def csv_rows(path, text: str, comments: bool = False) -> list[tuple[int, list[str]]]:
    """``[(line, cells), ...]`` of CSV ``text`` (1-based line numbers of the file): blank
    lines at the end dropped (a trailing empty line of an export), ``comments`` lines
    starting with ``#`` skipped; a cell of more than :data:`MAX_CELL` characters or a CSV
    syntax error is a TextFileError at its line."""
    reader = csv.reader(io.StringIO(text, newline=""))
    rows = []
    old = csv.field_size_limit()
    csv.field_size_limit(MAX_CELL)
    try:
        start = 1
        while True:
            try:
                cells = next(reader)
            except StopIteration:
                break
            except csv.Error as e:
                msg = str(e)
                if "field larger than field limit" in msg:
                    msg = f"a cell of more than {MAX_CELL} characters (not a number)"
                raise TextFileError(path, reader.line_num, 0, f"not a CSV file: {msg}") from None
            line, start = start, reader.line_num + 1
            if comments and cells and cells[0].lstrip().startswith("#"):
                continue
            rows.append((line, cells))
    finally:
        csv.field_size_limit(old)
    while rows and not any(c.strip() for c in rows[-1][1]):
        rows.pop()
    return rows


# --------------------------------------------------------------------------- writing
def strict(o):
    """``o`` as plain JSON values: NaN and infinities None, numpy scalars and arrays Python
    numbers and lists, tuples lists, Paths strings; TypeError on anything else."""
    if isinstance(o, dict):
        return {_key(k): strict(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [strict(v) for v in o]
    if isinstance(o, bool) or o is None or isinstance(o, str):
        return o
    if isinstance(o, int):
        return int(o)
    if isinstance(o, float):
        return float(o) if math.isfinite(o) else None
    if isinstance(o, os.PathLike):
        return os.fspath(o)
    np = sys.modules.get("numpy")
    if np is not None:
        if isinstance(o, np.ndarray):
            return strict(o.tolist())
        if isinstance(o, np.bool_):
            return bool(o)
        if isinstance(o, np.integer):
            return int(o)
        if isinstance(o, np.floating):
            return strict(float(o))
    raise TypeError(f"cannot write {type(o).__name__} as JSON: {o!r:.60}")


def _key(k):
    if isinstance(k, str):
        return k
    if isinstance(k, (bool, int, float)) or k is None:
        return json.dumps(strict(k))
    raise TypeError(f"cannot write a key of type {type(k).__name__} as JSON")


def dumps(o, indent: int | None = 1, ensure_ascii: bool = False) -> str:
    """Strict JSON text of ``o`` (see the module doc)."""
    return json.dumps(strict(o), indent=indent, ensure_ascii=ensure_ascii, allow_nan=False)


def write_json(path, o, indent: int | None = 1) -> None:
    """``path`` holds the strict JSON of ``o`` and a final newline."""
    Path(path).write_text(dumps(o, indent=indent) + "\n", encoding="utf-8")
