"""Output folders: the ``--out`` guard and the atomic replacement every command uses.

:func:`check_out` says whether a command may (re)place a folder: only a previous output
of the same command (marked by the file :data:`MARKER`), never an input or a folder
holding one, never the current folder. :func:`write_folder` writes a command's output
into a temporary folder next to it and moves it into place only when all of it has been
written, so a failure never leaves a partial output over a good one; the temporary folders
are this process's scratch (:mod:`tvharness.scratch`): those of a killed run are removed by
the next run that writes into the same folder.
"""
from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

from . import scratch, textio
from .errors import OutputError

#: the file that marks a folder as a command's own output (JSON: format, command, files)
MARKER = ".tvharness-output"
MARKER_FORMAT = "tvharness-output/1"


def _resolve(path, what="--out") -> Path:
    try:
        return Path(path).expanduser().resolve()
    except (OSError, RuntimeError) as e:  # RuntimeError: a symlink loop (Python < 3.13)
        raise OutputError(f"{what} {path}: cannot resolve the path ({e})") from None


def _marker(folder: Path) -> dict | None:
    try:
        m = json.loads((folder / MARKER).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if not isinstance(m, dict) or m.get("format") != MARKER_FORMAT or not isinstance(m.get("command"), str) \
            or not isinstance(m.get("files"), list):
        return None
    return m


def _legacy_marker(folder: Path) -> dict | None:
    """A report written before the marker existed: summary.json says tvharness-report/1
    and every file in the folder is one the report writes (nothing else is replaced)."""
    try:
        summ = json.loads((folder / "summary.json").read_text(encoding="utf-8"))
        figures = [f for e in summ["experiments"] for f in e["figures"].values() if f]
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        return None
    if not isinstance(summ, dict) or summ.get("format") != "tvharness-report/1":
        return None
    files = ["table.md", "table.csv", "summary.json", "report.html"] + [str(f) for f in figures]
    return {"format": MARKER_FORMAT, "command": None, "files": files}


def check_parent(out, what: str = "--out") -> Path:
    """The resolved ``out`` when every existing folder above it is a folder (it can be made
    there); else :class:`OutputError` naming the file in the way."""
    res = _resolve(out, what)
    for p in res.parents:
        try:
            if p.exists():
                if not p.is_dir():
                    raise OutputError(f"{what} {out}: {p} is a file, not a folder: nothing can be written "
                                      "below it")
                break
        except OSError as e:
            raise OutputError(f"{what} {out}: cannot check {p} ({e.strerror or e})") from None
    return res


def check_out(out, command: str, inputs=()) -> Path:
    """The resolved ``out`` if ``command`` may (re)place it; else :class:`OutputError`.

    Refused: the current folder or one of its parents; any input (file or folder) of
    the command, a folder containing one, or an ancestor of one; an existing path that
    is not a folder; an existing non-empty folder without this command's marker
    (:data:`MARKER`, written into every report), or with files the command did not
    write.  Nothing but a previous output of the same command is ever replaced.
    """
    if not str(out).strip():
        raise OutputError("--out is empty: give the report folder, e.g. --out out/report")
    res = check_parent(out)
    cwd = _resolve(Path.cwd(), "the current folder")
    if res == cwd or res in cwd.parents:
        raise OutputError(f"--out {out}: is the current folder{'' if res == cwd else ' or one of its parents'}, "
                          "which the report would replace as a whole; give a folder of its own, "
                          "e.g. --out out/report")
    for p in inputs:
        # as given (a symlinked folder) and resolved (the real file)
        for rp in {Path(os.path.abspath(p)), _resolve(p, "input")}:
            for r in {Path(os.path.abspath(out)), res}:
                if r == rp or r in rp.parents:
                    how = "is" if r == rp else "contains"
                    raise OutputError(f"--out {out}: {how} the input {p}, and the report folder is "
                                      "replaced as a whole; write the report somewhere else")
    if res.is_symlink() or (res.exists() and not res.is_dir()):
        raise OutputError(f"--out {out}: exists and is not a folder; refusing to replace it")
    if res.is_dir():
        try:
            entries = sorted(q.name for q in res.iterdir())
        except OSError as e:
            raise OutputError(f"--out {out}: cannot read the existing folder: {e.strerror}") from None
        if entries:
            m = _marker(res)
            if m is None and command in ("validate", "borealtc"):
                m = _legacy_marker(res)
                if m is not None:
                    m["command"] = command
            if m is None:
                raise OutputError(f"--out {out}: the folder exists and is not a previous report of "
                                  f"'tvharness {command}' (it has no {MARKER}); refusing to replace it: "
                                  "choose a new folder, or remove this one yourself")
            if m["command"] != command:
                raise OutputError(f"--out {out}: is a report of 'tvharness {m['command']}', not of "
                                  f"'tvharness {command}'; refusing to replace it")
            foreign = [e for e in entries if e != MARKER and e not in m["files"]]
            if foreign:
                shown = ", ".join(foreign[:5]) + (f" and {len(foreign) - 5} more" if len(foreign) > 5 else "")
                raise OutputError(f"--out {out}: holds files that 'tvharness {command}' did not write "
                                  f"({shown}); refusing to replace the folder: move them first")
    return res


def write_folder(out, command: str, fill, inputs=()) -> Path:
    """Write a command's output folder atomically and safely.

    ``out`` is checked with :func:`check_out`; ``fill(tmp)`` writes the files into a
    temporary folder next to it; the marker is added and the folder moved into place
    (the previous output, if any, is moved aside and deleted only after the new one is
    in place; on any failure the previous output stays as it was).  An operating-system
    error while writing is an :class:`OutputError` naming the folder.
    """
    res = check_out(out, command, inputs)
    try:
        res.parent.mkdir(parents=True, exist_ok=True)
        scratch.clean_siblings(res.parent, res.name)  # what a killed run left
        tmp = scratch.sibling(res, "tmp")
        tmp.mkdir()
    except OSError as e:
        raise OutputError(f"--out {out}: cannot create the report folder in {res.parent}: "
                          f"{e.strerror or e}") from None
    old = None
    try:
        fill(tmp)
        files = sorted(q.name for q in tmp.iterdir())
        textio.write_json(tmp / MARKER, {"format": MARKER_FORMAT, "command": command, "files": files})
        check_out(out, command, inputs)  # again: something may have appeared meanwhile
        if res.exists():
            old = scratch.sibling(res, "old")
            os.replace(res, old)
        try:
            os.replace(tmp, res)
        except BaseException:
            if old is not None:
                os.replace(old, res)
                old = None
            raise
    except OSError as e:
        shutil.rmtree(tmp, ignore_errors=True)
        raise OutputError(f"--out {out}: cannot write the report: {e.strerror or e}"
                          + (f" ({e.filename})" if getattr(e, "filename", None) else "")) from None
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)
    return res


def check_out_file(out, suffix: str, is_ours=None, force: bool = False, inputs=(), what: str = "--out",
                   ours: str = "an earlier output of this command") -> Path:
    """The resolved ``out`` when a command may write its single output file there (an
    ``.fmu``, an ``.ssp``): its name ends in ``suffix``; not a folder, not below a file, not
    an input; an existing file only when ``is_ours(path)`` says it is an earlier output of
    the command (``ours`` names it in the message), or with ``force``. :class:`OutputError`
    otherwise."""
    out = Path(out)
    if out.suffix.lower() != suffix:
        raise OutputError(f"{what} {out}: the file name must end in {suffix}")
    res = check_parent(out, what)
    for p in inputs:
        if _resolve(p, "input") == res:
            raise OutputError(f"{what} {out}: is the input {p}; write the output somewhere else")
    if out.is_dir():
        raise OutputError(f"{what} {out}: is a folder")
    if (out.exists() or out.is_symlink()) and not force and not (is_ours is not None and is_ours(out)):
        raise OutputError(f"{what} {out}: exists and is not {ours}; refusing to replace "
                          "it (choose another name, or --force to replace it)")
    return res


def write_file(out, fill) -> Path:
    """Write a single output file atomically: ``fill(tmp)`` writes a temporary next to
    ``out`` (this process's scratch: a killed run's is removed by the next one), then it is
    renamed into place; on any failure nothing of it is left. Check ``out`` first
    (:func:`check_out_file`)."""
    out = Path(out)
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise OutputError(f"--out {out}: cannot create its folder ({e.strerror or e})") from None
    scratch.clean_siblings(out.parent, out.name)
    tmp = scratch.sibling(out)
    try:
        fill(tmp)
        os.replace(tmp, out)
    except OSError as e:
        raise OutputError(f"--out {out}: cannot write it ({e.strerror or e})") from None
    finally:
        tmp.unlink(missing_ok=True)
    return out
