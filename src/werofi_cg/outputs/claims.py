"""The claim of an output folder by one run of a command: lock, staging folder, ownership, publish.

See the package docstring (werofi_cg.outputs) for the rules. Every change to the folder
goes through a descriptor of it (``dir_fd``) and plain file names checked by
ownership.py, so nothing is deleted, replaced or created outside it, whatever links
or names it holds.
"""

from __future__ import annotations

import contextlib
import os
import secrets
import signal
import stat
import sys
import threading
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path

import werofi_cg.outputs.ownership as ownership
from werofi_cg.outputs.files import (
    DATASET_MANIFEST,
    OutputError,
    as_path,
    check_folder,
    dataset_above,
    note_published,
)
from werofi_cg.outputs.locks import FolderBusyError, Lock
from werofi_cg.outputs.ownership import OWNED, entry_mode, sha256_at

# Moved in last: its presence means the rest of the run's files are complete.
INDEX: dict[str, str] = {
    "identify": "fit.json",
    "diagnose": "diagnosis.json",
    "design": "design.json",
    "synth": DATASET_MANIFEST,
}
#: Inside a staging folder: its own name, which proves it was made by a run of this tool.
STAGING_MARK = ".werofi-staging"
# A data set synth wrote before manifests existed is known by its truth file (measurements/formats.py's
# TRUTH; outputs imports no other runtime module, so the names are repeated here).
SYNTH_TRUTH, SYNTH_GENERATOR = "synth.json", "werofi_cg.synth"
FORMAT = ownership.FORMAT


def _warn(line: str) -> None:
    sys.stderr.write(line + "\n")


def _earlier_synth_set(folder: Path) -> bool:
    """Whether ``folder`` holds a data set synth wrote before ownership manifests (its synth.json says so)."""
    import json

    try:
        with open(folder / SYNTH_TRUTH, "rb") as fh:
            return json.loads(fh.read(2**24).decode("utf-8")).get("generator") == SYNTH_GENERATOR
    except (OSError, UnicodeDecodeError, ValueError, AttributeError, RecursionError):
        return False


@contextlib.contextmanager
def _signals_held() -> Iterator[None]:
    """Hold SIGINT and SIGTERM while the folder changes, so it is never left half-published."""
    held = {signal.SIGINT, signal.SIGTERM}
    in_main = threading.current_thread() is threading.main_thread()
    old = signal.pthread_sigmask(signal.SIG_BLOCK, held) if in_main else None
    try:
        yield
    finally:
        if old is not None:
            signal.pthread_sigmask(signal.SIG_SETMASK, old)  # a pending signal is delivered here


class OutputClaim:
    """A command's hold on its output folder: lock, staging folder, ownership (see :func:`claim`)."""

    def __init__(
        self,
        folder: Path,
        command: str,
        force: bool,
        expected: Iterable[str] = (),
        option: str = "--out",
        warn: Callable[[str], None] = _warn,
    ) -> None:
        if command not in OWNED:
            raise ValueError(f"unknown command {command!r}; known: {', '.join(OWNED)}")
        self.folder, self.command, self.force, self.option, self.warn = folder, command, force, option, warn
        self.expected = list(expected)
        self.lock_path = folder / f".werofi-{command}.lock"
        self.manifest_path = folder / ownership.manifest_name(command)
        self.staging: Path | None = None
        self.created = False
        self.done = False
        self._dir: int | None = None
        self._staging_fd: int | None = None
        self._lock: Lock | None = None
        self._own: dict[str, list[str]] = {}

    @property
    def where(self) -> str:
        return f"{self.option} {self.folder}"

    # ------------------------------------------------------------ acquiring
    def __enter__(self) -> OutputClaim:
        check_folder(self.folder, self.option, allow_dataset=self.command == "synth")
        try:
            self._acquire()
            self._own = ownership.read_manifest(self._dir, self.command, self.where)
            if self.command == "synth":
                self._check_synth_folder()
            for name in self.expected:
                self._check_replace(name)
            if not self.force:
                # A run would remove the earlier run's files it does not write again.
                for name in sorted(self._own):
                    self._check_replace(name)
            self._remove_stale_staging()
            self._make_staging()
        except BaseException:
            self._release()
            raise
        if self.command != "synth" and (above := dataset_above(self.folder)) is not None:
            self.warn(
                f"{self.command}: warning: {self.where} lies inside the data set folder {above.parent} "
                "(outputs beside measurements are easily taken for them)"
            )
        return self

    def _acquire(self) -> None:
        for _ in range(20):  # each retry means another run removed the folder meanwhile
            try:
                os.mkdir(self.folder)
                self.created = True
            except FileExistsError:
                pass
            except OSError as exc:
                raise OutputError(f"{self.where}: cannot create the folder ({exc.strerror})") from None
            try:
                self._dir = os.open(self.folder, os.O_RDONLY | os.O_DIRECTORY | os.O_CLOEXEC)
            except FileNotFoundError:
                continue  # a run that created the folder removed it again: create it ourselves
            except OSError as exc:
                raise OutputError(f"{self.where}: cannot be opened ({exc.strerror})") from None
            self._lock = Lock(self._dir, self.lock_path.name, str(self.lock_path))
            busy = f"{self.where}: in use by another {self.command} run; wait for it or choose another folder"
            self._lock.acquire(busy)
            return
        raise FolderBusyError(f"{self.where}: created and removed again by other {self.command} runs meanwhile")

    def _check_synth_folder(self) -> None:
        for other in OWNED:
            if other != "synth" and entry_mode(self._dir, ownership.manifest_name(other)) is not None:
                raise OutputError(
                    f"{self.where}: holds the outputs of {other} ({ownership.manifest_name(other)}); "
                    "a data set gets a folder of its own"
                )
        if not self._own and entry_mode(self._dir, DATASET_MANIFEST) is not None and _earlier_synth_set(self.folder):
            raise OutputError(
                f"{self.where}: a data set synth wrote before it kept an ownership record "
                f"({ownership.manifest_name('synth')}); whether it was edited since cannot be told, so it is never "
                "replaced, not even with --force: move it away or choose another folder"
            )

    def _check_replace(self, name: str) -> None:
        """Refuse when publishing ``name`` would replace a file that is not ours to replace."""
        if not ownership.plain_name(name):
            raise RuntimeError(f"{self.command}: {name!r} is not a plain file name")
        mode = entry_mode(self._dir, name)
        if mode is None:
            return
        where = f"{self.where}: {name}"
        if name not in self._own:
            other = ownership.others(self._dir, self.command).get(name)
            owner = f"written by {other}" if other else f"not written by an earlier {self.command} run"
            raise OutputError(
                f"{where} exists and is {owner}; it is not replaced, move it away or choose another folder"
            )
        if not self.force:
            raise OutputError(f"{where} exists; pass --force to overwrite it")
        if not stat.S_ISREG(mode) or sha256_at(self._dir, name) not in self._own[name]:
            raise OutputError(f"{where} was changed since {self.command} wrote it; it is not replaced, move it away")

    def _remove_stale_staging(self) -> None:
        """Remove staging folders of dead runs of this command, and only those.

        We hold the command's lock, so a staging folder of this command is from a dead run;
        one is ours when it is a real folder of this user, named so, holding its own name in
        its mark file and nothing but regular files. Anything else is left as it is.
        """
        prefix = f".werofi-{self.command}.staging-"
        for name in os.listdir(self._dir):
            if not name.startswith(prefix):
                continue
            try:
                st = os.stat(name, dir_fd=self._dir, follow_symlinks=False)
                if not stat.S_ISDIR(st.st_mode) or st.st_uid != os.getuid():
                    continue
                fd = os.open(name, os.O_RDONLY | os.O_DIRECTORY | os.O_NOFOLLOW | os.O_CLOEXEC, dir_fd=self._dir)
            except OSError:
                continue
            try:
                if self._is_our_staging(fd, name):
                    for entry in os.listdir(fd):
                        os.unlink(entry, dir_fd=fd)
                    os.rmdir(name, dir_fd=self._dir)
            except OSError:
                pass  # left for the user; it never blocks a run
            finally:
                os.close(fd)

    @staticmethod
    def _is_our_staging(fd: int, name: str) -> bool:
        try:
            entries = os.listdir(fd)
            if STAGING_MARK not in entries:
                return False
            if not all(stat.S_ISREG(os.stat(e, dir_fd=fd, follow_symlinks=False).st_mode) for e in entries):
                return False
            mark = os.open(STAGING_MARK, os.O_RDONLY | os.O_NOFOLLOW | os.O_NONBLOCK | os.O_CLOEXEC, dir_fd=fd)
            with os.fdopen(mark, "rb") as fh:
                return fh.read(256) == name.encode()
        except OSError:
            return False

    def _make_staging(self) -> None:
        for _ in range(100):
            name = f".werofi-{self.command}.staging-{secrets.token_hex(8)}"
            try:
                os.mkdir(name, 0o700, dir_fd=self._dir)  # mkdir never follows a link: it fails on any entry
                break
            except FileExistsError:
                continue
        self._staging_fd = os.open(name, os.O_RDONLY | os.O_DIRECTORY | os.O_NOFOLLOW | os.O_CLOEXEC, dir_fd=self._dir)
        self.staging = self.folder / name
        mark = os.open(
            STAGING_MARK, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW, 0o600, dir_fd=self._staging_fd
        )
        with os.fdopen(mark, "wb") as fh:
            fh.write(name.encode())

    # ------------------------------------------------------------ publishing
    def path(self, name: str) -> Path:
        """Where to write the output file ``name`` before :meth:`publish`."""
        if self.staging is None or self.done:
            raise RuntimeError("the claim is not active")
        return self.staging / name

    def _staged(self) -> list[str]:
        names = []
        for name in sorted(os.listdir(self._staging_fd)):
            if name.startswith(".werofi-") or name.startswith("."):
                continue  # the mark, and temporary files of writers
            if not stat.S_ISREG(os.stat(name, dir_fd=self._staging_fd, follow_symlinks=False).st_mode):
                raise RuntimeError(f"{self.command} staged {name}, which is not a regular file")
            if not ownership.owned_by(self.command, name):
                raise RuntimeError(f"{self.command} staged {name}, which is not one of its outputs (OWNED)")
            names.append(name)
        return names

    def publish(self) -> list[Path]:
        """Move every file of the staging folder into the output folder; returns their paths.

        With ``force``, earlier outputs of this command that the new run did not write are
        removed. The index file (fit.json, diagnosis.json) is removed first and moved in
        last, and the manifest lists old and new files at every step, so an interrupted
        publish (a power cut: signals are held meanwhile) never leaves an index beside
        files of another run nor a file of ours unrecorded.
        """
        if self.staging is None or self.done:
            raise RuntimeError("the claim is not active")
        names = self._staged()
        for name in names:
            self._check_replace(name)
        index = INDEX.get(self.command)
        last = [index] if index in names else []
        new = {name: [sha256_at(self._staging_fd, name)] for name in names}
        # An earlier file that was changed since (or is gone) is no longer ours: neither removed nor listed.
        old = {n: h for n, h in self._own.items() if n in new or sha256_at(self._dir, n) in h}
        d, s = self._dir, self._staging_fd
        with _signals_held():
            ownership.write_manifest(
                d, self.command, {n: sorted(set(old.get(n, []) + new.get(n, []))) for n in old | new}
            )
            if index in old and entry_mode(d, index) is not None:
                os.unlink(index, dir_fd=d)
            for name in [n for n in names if n not in last]:
                os.replace(name, name, src_dir_fd=s, dst_dir_fd=d)
            for name in old:
                if name not in new:
                    with contextlib.suppress(FileNotFoundError):
                        os.unlink(name, dir_fd=d)
            for name in last:
                os.replace(name, name, src_dir_fd=s, dst_dir_fd=d)
            ownership.write_manifest(d, self.command, new)
            self._own = new
            self.done = True
            note_published(self.folder)
        return [self.folder / n for n in names]

    # ------------------------------------------------------------ releasing
    def __exit__(self, *exc: object) -> None:
        self._release()

    def _release(self) -> None:
        if self._staging_fd is not None:
            with contextlib.suppress(OSError):
                for entry in os.listdir(self._staging_fd):
                    os.unlink(entry, dir_fd=self._staging_fd)  # only files: writers make no folders there
            with contextlib.suppress(OSError):
                os.rmdir(self.staging.name, dir_fd=self._dir)
            os.close(self._staging_fd)
            self._staging_fd, self.staging = None, None
        if self._lock is not None:
            self._lock.release()
            self._lock = None
        if self._dir is not None:
            os.close(self._dir)
            self._dir = None
        if self.created and not self.done:
            with contextlib.suppress(OSError):
                os.rmdir(self.folder)  # only when empty: another run may have entered it meanwhile


def claim(
    folder: str | os.PathLike[str],
    command: str,
    force: bool = False,
    expected: Iterable[str] = (),
    option: str = "--out",
) -> OutputClaim:
    """Claim ``folder`` (created if missing) for one run of ``command`` (a key of ``OWNED``); a context manager.

    ``force`` replaces this command's earlier outputs, only those its manifest lists,
    unchanged. ``expected`` names files the run will write, known in advance: they are
    checked on entry, so that a refusal never comes after a long fit (every published file
    is checked again by publish). ``option`` names the folder in messages. On entry,
    OutputError (exit code 2) for a folder or an earlier output that must not be used,
    FolderBusyError when another run of ``command`` holds the folder.
    """
    return OutputClaim(as_path(folder, option), command, force, expected, option)


__all__ = ["FORMAT", "INDEX", "OWNED", "STAGING_MARK", "FolderBusyError", "OutputClaim", "claim"]
