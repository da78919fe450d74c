"""Sweep-owned scratch folders, cleaned even after a ``kill -9``.

Every sweep process (the parent, a Dask worker process) works in one folder under
``<tmp>/tvharness-sweep-<user>/`` (``<tmp>`` is Python's ``tempfile.gettempdir()``,
i.e. ``$TMPDIR`` or ``/tmp``), and holds an exclusive ``flock`` on a ``.lock`` file in
it for as long as it lives; local worker processes use sub-folders of their parent's.
Creating a folder first removes every folder whose lock is free: its owner is gone
(however it ended), so nothing is left behind after the next run. Without ``fcntl``
(Windows) stale folders are removed only when their owner's pid no longer exists.
"""
from __future__ import annotations

import os
import shutil
import tempfile
import time
from pathlib import Path

try:
    import fcntl
except ImportError:  # pragma: no cover - Windows
    fcntl = None  # type: ignore[assignment]

#: a folder without a lock file is left alone this long (it may be being created)
GRACE_S = 60.0


def base() -> Path:
    user = os.getuid() if hasattr(os, "getuid") else os.environ.get("USERNAME", "user")
    return Path(tempfile.gettempdir()) / f"tvharness-sweep-{user}"


def _owner_gone(d: Path) -> bool:
    lock = d / ".lock"
    if not lock.exists():
        try:
            return time.time() - d.stat().st_mtime > GRACE_S
        except OSError:
            return False
    if fcntl is not None:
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
    try:
        pid = int(d.name.split("-")[1])
    except (IndexError, ValueError):
        return False
    try:
        import psutil
        return not psutil.pid_exists(pid)
    except ImportError:  # pragma: no cover
        return False


def clean_stale() -> list[Path]:
    """Remove the folders of sweep processes that are gone; returns them."""
    removed = []
    b = base()
    if not b.is_dir():
        return removed
    for d in b.iterdir():
        if d.is_dir() and _owner_gone(d):
            shutil.rmtree(d, ignore_errors=True)
            if not d.exists():
                removed.append(d)
    return removed


class Scratch:
    """A folder under :func:`base` owned (locked) by this process until :meth:`close`."""

    def __init__(self, kind: str = "run"):
        clean_stale()
        b = base()
        b.mkdir(parents=True, exist_ok=True)
        self.path = Path(tempfile.mkdtemp(prefix=f"{kind}-{os.getpid()}-", dir=b))
        self._fd = os.open(self.path / ".lock", os.O_RDWR | os.O_CREAT, 0o600)
        if fcntl is not None:
            fcntl.flock(self._fd, fcntl.LOCK_EX | fcntl.LOCK_NB)

    def close(self) -> None:
        if self._fd is not None:
            shutil.rmtree(self.path, ignore_errors=True)
            os.close(self._fd)
            self._fd = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
