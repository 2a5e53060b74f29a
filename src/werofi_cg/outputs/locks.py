"""Lock files: one run per command and folder (or output file), held with ``flock`` for the whole run.

flock rather than an O_EXCL lock file because the kernel drops it when the process dies,
even by SIGKILL, so a crash never leaves the folder "in use". Three details make it safe:

- The lock file is opened with ``O_NOFOLLOW`` and ``O_NONBLOCK`` and must be a regular
  file: a symbolic link planted under its name is refused (it would create or lock the
  file it points to, outside the folder), a FIFO neither hangs the open nor is locked.
- A holder unlinks the file before it unlocks, so a run that opened the old file sees
  that it no longer has that name and takes the lock again on the file there now.
- A lock is held by the open file description, which a forked worker shares: workers
  call :func:`close_inherited` first, so that only the parent holds it and the parent's
  death frees it (sweep/executor.py also makes them die with it).
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import os
import stat
import time

from werofi_cg.outputs.files import OutputError

NOT_REGULAR = "not a regular file where this tool keeps its lock file; remove it"
_held: set[int] = set()  # descriptors of the locks this process holds


class FolderBusyError(OutputError):
    """Another run of the same command holds the folder (or the output file)."""


def close_inherited() -> None:
    """In a forked child: close the lock descriptors inherited from the parent (they stay the parent's)."""
    for fd in list(_held):
        with contextlib.suppress(OSError):
            os.close(fd)
    _held.clear()


class Lock:
    """The flock on ``name`` in the folder open as ``dir_fd``; ``shown`` names it in messages."""

    def __init__(self, dir_fd: int, name: str, shown: str) -> None:
        self.dir_fd, self.name, self.shown = dir_fd, name, shown
        self.fd: int | None = None

    def _open(self) -> int:
        flags = os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW | os.O_NONBLOCK | os.O_CLOEXEC
        try:
            fd = os.open(self.name, flags, 0o644, dir_fd=self.dir_fd)
        except OSError as exc:
            if exc.errno == errno.EISDIR:
                raise OutputError(
                    f"{self.shown}: not a regular file where this tool keeps its lock file; remove it"
                ) from None
            if exc.errno == errno.ELOOP:  # O_NOFOLLOW met a link
                raise OutputError(
                    f"{self.shown}: a symbolic link where this tool keeps its lock file; it is never "
                    "followed: remove it"
                ) from None
            raise OutputError(f"{self.shown}: the lock file cannot be created ({exc.strerror})") from None
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            os.close(fd)
            raise OutputError(f"{self.shown}: {NOT_REGULAR}")
        return fd

    def acquire(self, busy: str, wait_s: float = 0.0) -> None:
        """Take the lock; FolderBusyError(``busy``) when another process holds it for more than ``wait_s``."""
        deadline = time.monotonic() + wait_s
        for _ in range(1000):
            fd = self._open()
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                os.close(fd)
                if time.monotonic() >= deadline:
                    raise FolderBusyError(busy) from None
                time.sleep(0.01)
                continue
            if self._is_current(fd):
                self.fd = fd
                _held.add(fd)
                return
            os.close(fd)  # the holder before us unlinked it meanwhile: lock the file there now
        raise FolderBusyError(busy)

    def _is_current(self, fd: int) -> bool:
        try:
            return os.stat(self.name, dir_fd=self.dir_fd, follow_symlinks=False).st_ino == os.fstat(fd).st_ino
        except FileNotFoundError:
            return False

    def release(self) -> None:
        if self.fd is None:
            return
        if self._is_current(self.fd):  # unlink before unlocking: a run waiting on this file then sees it is stale
            with contextlib.suppress(OSError):
                os.unlink(self.name, dir_fd=self.dir_fd)
        _held.discard(self.fd)
        os.close(self.fd)
        self.fd = None


__all__ = ["FolderBusyError", "Lock", "close_inherited"]
