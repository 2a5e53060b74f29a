"""A folder whose files a run writes in place as it goes (sweep: rows appended as gaits arrive, resumable).

The folder discipline of claims.py without a staging folder, since the rows must survive
an interrupt for ``--resume``:

- One run at a time (the command's flock, locks.py); every change through a descriptor of
  the folder and plain names, every write atomic (files.py) or an append to a file of ours.
- The ownership manifest lists the command's files; one being appended to is recorded as
  ``growing`` (ownership.GROWING) from before its first byte until the run ends, and is
  believed only after the command's own ``valid`` check of its content (the rows file
  format). Every other file is believed by its hash.
- Without ``resume`` or ``force`` an earlier run's file is refused; ``force`` removes the
  earlier run's files (listed, unchanged) before the first new one; ``resume`` keeps the
  growing ones. A file the command did not write is never replaced or removed.
- A run that fails before it has work worth keeping (``worth_keeping``) removes what it
  created; one interrupted later leaves whole rows to resume from.
"""

from __future__ import annotations

import contextlib
import os
import stat
import sys
from collections.abc import Callable, Sequence
from pathlib import Path

import werofi_cg.outputs.ownership as ownership
from werofi_cg.outputs.files import OutputError, as_path, check_folder, dataset_above, kind
from werofi_cg.outputs.locks import FolderBusyError, Lock
from werofi_cg.outputs.ownership import GROWING, entry_mode, sha256_at

Valid = Callable[[Path], None]  # raises a one-line UsageError when the file is not the command's format


class LiveClaim:
    """One run's hold on a folder written in place (see the module docstring); a context manager.

    Parameters
    ----------
    folder : the output folder (created if missing).
    command : a key of ownership.OWNED.
    files : every file the run may write, ``growing`` ones first.
    growing : the names appended to as the run goes, and ``valid`` the check of their content.
    resume, force : continue the earlier run, or start over.
    """

    def __init__(
        self,
        folder: str | os.PathLike[str],
        command: str,
        files: Sequence[str],
        growing: Sequence[str],
        valid: Valid,
        resume: bool = False,
        force: bool = False,
        option: str = "--out",
    ) -> None:
        self.folder = as_path(folder, option)
        self.command, self.files, self.growing, self.valid = command, list(files), list(growing), valid
        self.resume, self.force, self.option = resume, force, option
        self.created, self.keep = False, False
        #: Called on failure: whether the folder holds work worth resuming (then nothing is removed).
        self.worth_keeping: Callable[[Path], bool] = lambda folder: False
        self._dir: int | None = None
        self._lock: Lock | None = None
        self._own: dict[str, list[str]] = {}
        self._absent: set[str] = set()

    @property
    def where(self) -> str:
        return f"{self.option} {self.folder}"

    # ------------------------------------------------------------ checks
    def check(self) -> Path:
        """The checks of ``__enter__`` without the lock: call before any work (nothing is touched)."""
        check_folder(self.folder, self.option)
        if not self.folder.is_dir():
            return self.folder
        self._dir = os.open(self.folder, os.O_RDONLY | os.O_DIRECTORY | os.O_CLOEXEC)
        try:
            self._check()
        finally:
            os.close(self._dir)
            self._dir = None
        return self.folder

    def _check(self) -> None:
        self._own = ownership.read_manifest(self._dir, self.command, self.where)
        present = [n for n in self.files if entry_mode(self._dir, n) is not None]
        ours = [n for n in present if n in self._own]
        if ours and not (self.resume or self.force):
            raise OutputError(
                f"{self.where}: holds an earlier {self.command} ({self.folder / ours[0]}); pass --resume to "
                "continue it or --force to start over"
            )
        for name in present:
            self._check_one(name, legacy=not self._own)

    def _check_one(self, name: str, legacy: bool) -> None:
        where = f"{self.where}: {name}"
        mode = entry_mode(self._dir, name)
        if not stat.S_ISREG(mode):
            raise OutputError(f"{where} is {kind(mode)}; it is never replaced, move it away")
        hashes = self._own.get(name)
        growing = name in self.growing
        if hashes is None:
            # A resumable file of a run before manifests: its content is its only credential, and
            # resuming keeps what it holds (rows are only appended), so --resume may take it; --force never.
            if not (legacy and self.resume and growing):
                other = ownership.others(self._dir, self.command).get(name)
                owner = f"written by {other}" if other else f"not written by an earlier {self.command} run"
                raise OutputError(
                    f"{where} exists and is {owner}; it is not replaced, move it away or choose another folder"
                )
        elif not (growing and (self.resume or GROWING in hashes)):
            if sha256_at(self._dir, name) not in hashes:
                raise OutputError(
                    f"{where} was changed since {self.command} wrote it; it is not replaced, move it away"
                )
            return
        self.valid(self.folder / name)  # the format is the proof (raises a one-line error)

    # ------------------------------------------------------------ holding
    def __enter__(self) -> LiveClaim:
        check_folder(self.folder, self.option)
        try:
            os.mkdir(self.folder)
            self.created = True
        except FileExistsError:
            pass
        try:
            self._dir = os.open(self.folder, os.O_RDONLY | os.O_DIRECTORY | os.O_CLOEXEC)
            lock = f".werofi-{self.command}.lock"
            self._lock = Lock(self._dir, lock, str(self.folder / lock))
            self._lock.acquire(f"{self.where}: in use by another {self.command}; wait for it or choose another folder")
            self._check()
            if self.force:
                for name in [n for n in self.files if n in self._own and entry_mode(self._dir, n) is not None]:
                    os.unlink(name, dir_fd=self._dir)  # start over: the earlier run's files go first
                self._own = {}
            self._own = {n: h for n, h in self._own.items() if entry_mode(self._dir, n) is not None}
            self._absent = {n for n in self.files if entry_mode(self._dir, n) is None}
            ownership.write_manifest(self._dir, self.command, self._own | {n: [GROWING] for n in self.growing})
        except BaseException:
            self._release(failed=True)
            raise
        if (above := dataset_above(self.folder)) is not None:
            sys.stderr.write(f"{self.command}: warning: {self.where} lies inside the data set folder {above.parent}\n")
        return self

    def seal(self) -> None:
        """Record every file of ``files`` now present with its hash: the run is complete."""
        own = {n: [d] for n in self.files if (d := sha256_at(self._dir, n)) is not None}
        ownership.write_manifest(self._dir, self.command, own)

    def __exit__(self, kind_: object, exc: object, tb: object) -> None:
        if kind_ is None:
            self.seal()
        self._release(failed=kind_ is not None)

    def _release(self, failed: bool) -> None:
        holding = self._dir is not None and self._lock is not None and self._lock.fd is not None
        if failed and holding and self._absent and not self.keep:
            self.keep = self.worth_keeping(self.folder)
        if failed and not self.keep and holding and self._absent:
            # Nothing worth resuming: remove what this run created, and restore its record.
            for name in self._absent:
                with contextlib.suppress(OSError):
                    os.unlink(name, dir_fd=self._dir)
            if self._own:
                ownership.write_manifest(self._dir, self.command, self._own)
            else:
                with contextlib.suppress(OSError):
                    os.unlink(ownership.manifest_name(self.command), dir_fd=self._dir)
        if self._lock is not None:
            self._lock.release()
            self._lock = None
        if self._dir is not None:
            os.close(self._dir)
            self._dir = None
        if self.created and failed and not self.keep:
            with contextlib.suppress(OSError):
                os.rmdir(self.folder)


__all__ = ["FolderBusyError", "LiveClaim"]
