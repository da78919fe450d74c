"""Scratch space of the harness's processes, cleaned even after a ``kill -9``.

Every process that needs temporary space owns one folder, ``<tmp>/tvharness-<user>/owner-<token>/``
(``<tmp>``: Python's ``tempfile.gettempdir()``, i.e. ``$TMPDIR`` or ``/tmp``; the token is
``<host>-<pid>-<random>``), and holds an exclusive ``flock`` on the ``.lock`` file in it for
as long as it lives. Two kinds of temporaries hang off it:

- folders inside it (:class:`Scratch`, :func:`folder`): a sweep's or a calibration's
  extracted FMU, every :class:`tvharness.fmu.Fmu`'s extraction, a Dask worker's copy of
  the FMU;
- files and folders next to an output, on its file system so that the final
  ``os.replace`` is atomic (:func:`sibling`): ``.<name>.tmp-<token>-<n>`` (the output being
  written: a report folder, a calibrated ``.fmu``, a converted log) and
  ``.<name>.old-<token>-<n>`` (the previous output, until the new one is in place).

Whoever creates scratch space first removes what is stale: every owner folder under the
base whose lock is free (its process is gone, however it ended) and, before writing next to
an output, every temporary in that folder whose owner is gone (:func:`clean_siblings`: its
owner folder's lock is free, or, without the folder, its pid no longer runs on this host;
another host's temporaries on a shared file system are never touched). So a ``kill -9``
leaves its temporaries only until the next run. The owner folder is removed when the
process exits normally (``atexit``). Without ``fcntl`` (Windows) an owner is gone when its
pid no longer exists.
"""
from __future__ import annotations

import atexit
import itertools
import os
import re
import secrets
import shutil
import socket
import tempfile
import time
from pathlib import Path

try:
    import fcntl
except ImportError:  # pragma: no cover - Windows
    fcntl = None  # type: ignore[assignment]

#: an owner folder without a lock file is left alone this long (it may be being created)
GRACE_S = 60.0
#: the temporaries next to an output: .<name>.<kind>-<host>-<pid>-<random>-<n>
SIBLING = re.compile(r"^\.(?P<name>.+)\.(?P<kind>tmp|old)-(?P<host>[A-Za-z0-9]+)-(?P<pid>\d+)-(?P<rand>[0-9a-f]{8})"
                     r"-(?P<n>\d+)$")


def base() -> Path:
    """``<tmp>/tvharness-<user>``: every owner folder of this user."""
    user = os.getuid() if hasattr(os, "getuid") else os.environ.get("USERNAME", "user")
    return Path(tempfile.gettempdir()) / f"tvharness-{user}"


def host() -> str:
    """This machine's name as it appears in tokens (letters and digits)."""
    return re.sub(r"[^A-Za-z0-9]", "", socket.gethostname())[:24] or "host"


class _Owner:
    """This process's owner folder and its lock (made on first use)."""

    def __init__(self):
        self.token = f"{host()}-{os.getpid()}-{secrets.token_hex(4)}"
        b = base()
        b.mkdir(parents=True, exist_ok=True)
        self.path = b / f"owner-{self.token}"
        self.path.mkdir()
        self.fd = os.open(self.path / ".lock", os.O_RDWR | os.O_CREAT, 0o600)
        if fcntl is not None:
            fcntl.flock(self.fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        self.counter = itertools.count()
        self.pid = os.getpid()

    def close(self) -> None:
        if self.fd is not None and self.pid == os.getpid():
            shutil.rmtree(self.path, ignore_errors=True)
            os.close(self.fd)
            self.fd = None


_state: dict = {"owner": None}


def _forget_in_child() -> None:
    # a forked child has its own pid: it makes its own owner folder (the parent's lock,
    # shared through the inherited descriptor, stays the parent's)
    _state["owner"] = None


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_forget_in_child)


def owner() -> _Owner:
    """This process's owner (its folder created, and stale ones removed, on first use)."""
    o = _state["owner"]
    if o is None or o.pid != os.getpid():
        clean_stale()
        o = _state["owner"] = _Owner()
        atexit.register(o.close)
    return o


def token() -> str:
    return owner().token


def _lock_free(lock: Path) -> bool:
    """True when nobody holds ``lock`` (its owner is gone); False when held or unreadable."""
    if fcntl is None:
        return False
    try:
        fd = os.open(lock, os.O_RDWR)
    except OSError:
        return False
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        return False  # held: the owner is alive
    finally:
        os.close(fd)
    return True


def _pid_running(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OSError):
        return True
    return True


def _owner_gone(d: Path) -> bool:
    lock = d / ".lock"
    if lock.exists():
        if fcntl is not None:
            return _lock_free(lock)
    else:
        try:
            if time.time() - d.stat().st_mtime <= GRACE_S:
                return False
        except OSError:
            return False
    m = re.match(r"^[a-z]+-(?:[A-Za-z0-9]+-)?(\d+)-", d.name)
    if m is None:
        return lock.exists() is False
    return not _pid_running(int(m.group(1)))


def legacy_base() -> Path:
    """Where the sweep kept its scratch folders before this module (``run-<pid>-...``)."""
    return base().with_name(base().name.replace("tvharness-", "tvharness-sweep-", 1))


def clean_stale() -> list[Path]:
    """Remove the owner folders under :func:`base` (and the sweep's older scratch folders
    under :func:`legacy_base`) whose process is gone; returns them."""
    removed = []
    for b in (base(), legacy_base()):
        if not b.is_dir():
            continue
        for d in b.iterdir():
            if d.is_dir() and _owner_gone(d):
                shutil.rmtree(d, ignore_errors=True)
                if not d.exists():
                    removed.append(d)
    return removed


def folder(kind: str) -> Path:
    """A new folder for this process (inside its owner folder): removed with it, or by
    :func:`remove`."""
    return Path(tempfile.mkdtemp(prefix=f"{kind}-", dir=owner().path))


def remove(path) -> None:
    shutil.rmtree(path, ignore_errors=True)


class Scratch:
    """A folder of this process's scratch space (see :func:`folder`) until :meth:`close`."""

    def __init__(self, kind: str = "run"):
        self.path = folder(kind)

    def close(self) -> None:
        if self.path is not None:
            remove(self.path)
            self.path = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def sibling(target, kind: str = "tmp") -> Path:
    """The name of a temporary next to ``target`` (``kind`` "tmp" or "old"), owned by this
    process (see the module doc); nothing is created."""
    target = Path(target)
    o = owner()
    return target.parent / f".{target.name}.{kind}-{o.token}-{next(o.counter)}"


def sibling_owner_gone(name: str) -> bool:
    """Whether ``name`` is a temporary of :func:`sibling` whose owner is gone."""
    m = SIBLING.match(name)
    if m is None or m["host"] != host():
        return False
    tok = f"{m['host']}-{m['pid']}-{m['rand']}"
    o = _state["owner"]
    if o is not None and o.token == tok and o.pid == os.getpid():
        return False
    lock = base() / f"owner-{tok}" / ".lock"
    if lock.exists() and fcntl is not None:
        return _lock_free(lock)
    return not _pid_running(int(m["pid"]))


def clean_siblings(folder_path, name: str | None = None) -> list[Path]:
    """Remove the temporaries (:func:`sibling`) in ``folder_path`` whose owner is gone
    (only those of the output ``name`` when given); returns them."""
    removed = []
    try:
        entries = list(Path(folder_path).iterdir())
    except OSError:
        return removed
    for p in entries:
        m = SIBLING.match(p.name)
        if m is None or (name is not None and m["name"] != name) or not sibling_owner_gone(p.name):
            continue
        try:
            if p.is_dir() and not p.is_symlink():
                shutil.rmtree(p)
            else:
                p.unlink()
            removed.append(p)
        except OSError:
            pass
    return removed
