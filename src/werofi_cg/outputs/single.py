"""Single output files the user names (``simulate --out FILE.csv``, ``--servo-figure``, ``effect new``).

The folder discipline of claims.py, for one file in a folder the command does not own:

- :func:`claim_file` checks the path before any work and holds it: a per-file lock
  (``.werofi-<command>.<hash of the name>.lock``, flock, so a second run into the same
  file exits 2 "in use" while the first works) until :func:`publish_file` or the exit.
- The file is never a symbolic link, a folder, a FIFO or a device, never a measurement
  listed by the ``dataset.toml`` beside it, and it is replaced only when the folder's
  ownership manifest (``.werofi-<command>.json``, ownership.py) lists it with its
  present hash, and only with ``force``: a file the command did not write, or one edited
  since, is never replaced. Files of versions before the manifest carry no record and are
  treated as the user's.
- Publishing writes a temporary file and renames it over the name (files.py), then records
  its hash, under a short lock of the folder's manifest shared by all runs of the command.
"""

from __future__ import annotations

import atexit
import contextlib
import hashlib
import os
import stat
import sys
from collections.abc import Callable, Iterator
from pathlib import Path

import werofi_cg.outputs.ownership as ownership
from werofi_cg.outputs.files import (
    OutputError,
    as_path,
    atomic_path,
    dataset_files,
    kind,
    lstat,
    note_published,
    probe,
    write_atomic_at,
)
from werofi_cg.outputs.locks import Lock
from werofi_cg.outputs.ownership import entry_mode, sha256_at

_claims: dict[str, FileClaim] = {}


def _warn(line: str) -> None:
    sys.stderr.write(line + "\n")


class FileClaim:
    """One run's hold on one output file (see the module docstring)."""

    def __init__(self, path: Path, command: str, force: bool, option: str) -> None:
        self.path, self.command, self.force, self.option = path, command, force, option
        self.parent = path.parent if str(path.parent) else Path(".")
        self.name = path.name
        self._dir: int | None = None
        self._lock: Lock | None = None

    @property
    def where(self) -> str:
        return f"{self.option} {self.path}"

    def check(self, warn: Callable[[str], None]) -> None:
        """Refuse, touching nothing, a path that can never be this command's output."""
        found = lstat(self.path, self.option)
        if found is not None and stat.S_ISDIR(found.st_mode):
            raise OutputError(f"{self.where} is a folder; expected a file name")
        if not self.parent.is_dir():
            raise OutputError(f"{self.where}: folder {self.parent} does not exist")
        if not ownership.owned_by(self.command, self.name):
            patterns = " or ".join(ownership.OWNED[self.command])
            raise OutputError(f"{self.where}: expected a file name like {patterns}")
        if found is not None and not stat.S_ISREG(found.st_mode):
            raise OutputError(f"{self.where} is {kind(found.st_mode)}; an output is never written over one")
        if why := probe(self.parent):
            raise OutputError(f"{self.where}: folder {self.parent} is not writable ({why})")
        in_set = dataset_files(self.parent)
        if in_set is not None:
            manifest, files = in_set
            if files is None or self.path.resolve() in files:
                raise OutputError(
                    f"{self.where}: part of the data set {manifest}; a measurement is never overwritten, "
                    "not even with --force"
                )
            if found is None:
                warn(
                    f"{self.command}: warning: {self.where}: a new file in the folder of the data set {manifest} "
                    "(not listed by it, but easily taken for a measurement)"
                )

    def acquire(self) -> None:
        self._dir = os.open(self.parent, os.O_RDONLY | os.O_DIRECTORY | os.O_CLOEXEC)
        digest = hashlib.sha256(self.name.encode("utf-8", "surrogateescape")).hexdigest()[:16]
        name = f".werofi-{self.command}.{digest}.lock"
        self._lock = Lock(self._dir, name, str(self.parent / name))
        self._lock.acquire(f"{self.where}: in use by another {self.command} run; wait for it or choose another file")
        self._check_replace(ownership.read_manifest(self._dir, self.command, f"{self.option} {self.parent}"))

    def _check_replace(self, own: dict[str, list[str]]) -> None:
        mode = entry_mode(self._dir, self.name)
        if mode is None:
            return
        if not stat.S_ISREG(mode):
            raise OutputError(f"{self.where} is {kind(mode)}; an output is never written over one")
        if self.name not in own:
            raise OutputError(
                f"{self.where} exists and was not written by {self.command} (no record of it in "
                f"{ownership.manifest_name(self.command)}); it is not replaced, not even with --force: move it away"
            )
        if not self.force:
            raise OutputError(f"{self.where} exists; pass --force to overwrite it")
        if sha256_at(self._dir, self.name) not in own[self.name]:
            raise OutputError(
                f"{self.where} was changed since {self.command} wrote it; it is not replaced, move it away"
            )

    def record(self) -> None:
        """Check again and record the file's hash in the manifest, under the manifest's lock."""
        name = f".werofi-{self.command}.lock"
        manifest_lock = Lock(self._dir, name, str(self.parent / name))
        manifest_lock.acquire(f"{self.option} {self.parent}: its {self.command} record is held by another run", 10.0)
        try:
            own = ownership.read_manifest(self._dir, self.command, f"{self.option} {self.parent}")
            own = {n: h for n, h in own.items() if entry_mode(self._dir, n) is not None}  # forget removed files
            own[self.name] = [sha256_at(self._dir, self.name)]
            ownership.write_manifest(self._dir, self.command, own)
        finally:
            manifest_lock.release()

    def release(self) -> None:
        if self._lock is not None:
            self._lock.release()
            self._lock = None
        if self._dir is not None:
            os.close(self._dir)
            self._dir = None
        if _claims.get(_key(self.path)) is self:
            del _claims[_key(self.path)]


def claim_file(
    path: str | os.PathLike[str],
    command: str,
    force: bool = False,
    option: str = "--out",
    warn: Callable[[str], None] = _warn,
) -> Path:
    """Check ``path`` as an output file of ``command`` and hold it until :func:`publish_file` (or the exit).

    OutputError (exit code 2) for a path that must not be written, FolderBusyError when
    another run of ``command`` holds it; call it before any work.
    """
    path = as_path(path, option)
    if command not in ownership.OWNED:
        raise ValueError(f"unknown command {command!r}")
    if (earlier := _claims.get(_key(path))) is not None:
        earlier.release()  # a run before in this process (a test, the demo) that ended without publishing
    held = FileClaim(path, command, force, option)
    held.check(warn)
    try:
        held.acquire()
    except BaseException:
        held.release()
        raise
    _claims[_key(path)] = held
    return path


def _key(path: str | os.PathLike[str]) -> str:
    return os.path.abspath(path)


def _claimed(path: str | os.PathLike[str]) -> FileClaim:
    held = _claims.get(_key(path))
    if held is None:
        raise RuntimeError(f"{path} was not claimed (claim_file) before the work")
    return held


@contextlib.contextmanager
def publishing(path: str | os.PathLike[str], mode: int = 0o644) -> Iterator[Path]:
    """A temporary path to write the claimed ``path`` by any means (``savefig``); published when the block ends."""
    held = _claimed(path)
    try:
        with atomic_path(held.path, mode) as tmp:
            yield tmp
            held._check_replace(ownership.read_manifest(held._dir, held.command, f"{held.option} {held.parent}"))
        held.record()
        note_published(held.path)
    finally:
        held.release()


def publish_file(path: str | os.PathLike[str], data: str | bytes, mode: int = 0o644) -> Path:
    """Write the claimed ``path`` atomically, record it as the command's own and release it."""
    held = _claimed(path)
    try:
        held._check_replace(ownership.read_manifest(held._dir, held.command, f"{held.option} {held.parent}"))
        write_atomic_at(held._dir, held.name, data.encode("utf-8") if isinstance(data, str) else data, mode)
        held.record()
        note_published(held.path)
    finally:
        held.release()
    return held.path


@atexit.register
def _release_all() -> None:
    for held in list(_claims.values()):
        held.release()


__all__ = ["FileClaim", "claim_file", "publish_file", "publishing"]
