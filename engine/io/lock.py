"""The lock a run holds on its output folder, which names its holder."""
from __future__ import annotations

import fcntl
import json
import os
import socket
from pathlib import Path

from .identity import utc_now
from .names import LOCK
from .safedir import Dir, FolderError


def describe_holder(info: dict) -> str:
    return (f"pid {info.get('pid')} on {info.get('host')}, `{info.get('command', '?')}`, "
            f"since {info.get('started_utc', '?')}")


class FolderLock:
    """An exclusive ``flock`` on ``<folder>/_lock``, which names its holder.

    The kernel drops the lock when its process dies, however it dies, so a lock file left
    by a killed run is stale by construction: the next run takes it over and says so.
    """

    def __init__(self, folder: Dir, command: str, log):
        self.dir = folder
        self.command = command
        self.log = log
        self.fd: int | None = None

    @property
    def path(self) -> Path:
        return self.dir.path / LOCK

    def acquire(self) -> None:
        while True:
            fd = self.dir.open_file(LOCK, os.O_RDWR, create=True)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                holder = self._read(fd)
                os.close(fd)
                raise FolderError(
                    f"{self.dir.path} is in use by another run ({describe_holder(holder)}): wait for it to "
                    f"finish, or give another --out") from None
            now = self.dir.lstat(LOCK)
            if now is not None and now.st_ino == os.fstat(fd).st_ino:
                break
            os.close(fd)  # the holder removed the file as we opened it: try the new one
        previous = self._read(fd)
        if previous:
            self.log(f"note: took over the lock left in {self.dir.path} by {describe_holder(previous)}: "
                     f"that process is gone")
        info = {"host": socket.gethostname(), "pid": os.getpid(), "command": self.command,
                "started_utc": utc_now()}
        os.ftruncate(fd, 0)
        os.pwrite(fd, json.dumps(info).encode(), 0)
        os.fsync(fd)
        self.fd = fd

    @staticmethod
    def _read(fd: int) -> dict:
        try:
            raw = os.pread(fd, 4096, 0)
            holder = json.loads(raw) if raw.strip() else {}
            return holder if isinstance(holder, dict) else {"pid": "?", "host": "?"}
        except (OSError, ValueError):
            return {"pid": "?", "host": "?"}

    def release(self) -> None:
        if self.fd is not None:
            try:
                self.dir.unlink(LOCK)
            except (OSError, FolderError):
                pass  # someone replaced it: not ours to remove; the flock goes with the descriptor
            os.close(self.fd)
            self.fd = None


def lock_holder(folder) -> dict | None:
    """Who holds the folder's lock now (``folder`` a path or a ``Dir``), or None (also for a
    ``_lock`` that is not a file)."""
    if not isinstance(folder, Dir):
        with Dir.open(Path(folder).resolve()) as opened:
            return lock_holder(opened)
    try:
        fd = folder.open_file(LOCK, os.O_RDONLY)
    except (OSError, FolderError):
        return None
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
        except BlockingIOError:
            return FolderLock._read(fd)
        fcntl.flock(fd, fcntl.LOCK_UN)
        return None
    finally:
        os.close(fd)
