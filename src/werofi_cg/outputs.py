"""Where the commands write: one atomic file writer and one claim on an output folder.

Every command that writes a set of files into a folder (identify, diagnose, demo) does::

    with claim(args.out, "identify", force=args.force, expected=["fit.json", ...]) as out:
        ...                                  # the work; files go into out.staging
        out.publish()                        # all of them into the folder, the index file last

The rules, enforced here once instead of in each command:

- A folder that holds a data set (a ``dataset.toml``) never receives outputs.
- Each command owns its own files (``OWNED``), recorded after each run in a hidden
  manifest ``.werofi-<command>.json`` with their SHA-256. Without ``force`` an earlier
  output of the command is refused; with ``force`` the command replaces (and removes
  stale ones of) exactly the files its manifest lists, unchanged since. A file it did not
  write (a user's, another command's, or one edited since) is never replaced.
- One run per command and folder at a time: ``fcntl.flock`` on ``.werofi-<command>.lock``,
  held for the whole run. flock rather than an O_EXCL lock file because the kernel drops
  it when the process dies, even by SIGKILL, so a crash never leaves the folder "in use".
- Until ``publish()`` nothing is visible: the files are written into a private staging
  folder inside the output folder (same file system, so each move is one rename). A run
  that fails or is interrupted removes its staging folder, its lock file and the output
  folder when it created it and it is still empty.
"""

from __future__ import annotations

import contextlib
import fcntl
import fnmatch
import hashlib
import json
import os
import shutil
import signal
import tempfile
import threading
import tomllib
from collections.abc import Iterable, Iterator
from pathlib import Path

from werofi_cg.errors import UsageError

DATASET_MANIFEST = "dataset.toml"
# The files each command writes into its output folder (fnmatch patterns).
OWNED: dict[str, tuple[str, ...]] = {
    "identify": ("fit.json", "correlation.csv", "errors.png", "experiment_*.png"),
    "diagnose": ("diagnosis.json", "diagnosis.html", "failure_*.png"),
    "demo": ("turn.png",),
    "synth": (DATASET_MANIFEST, "synth.json", "*.csv"),  # the one command that writes a data set folder
}
# Moved in last: its presence means the rest of the run's files are complete.
INDEX: dict[str, str] = {"identify": "fit.json", "diagnose": "diagnosis.json", "synth": DATASET_MANIFEST}
# Temporary folders of versions before this module; removed under the command's lock.
LEGACY_STAGING: dict[str, str] = {"identify": ".fit-*", "diagnose": ".diagnose-*"}
FORMAT = 1

_published: list[Path] = []  # what this process made visible, for the message of an interrupt


class OutputError(UsageError):
    """An output that must not be written (exit code 2); the message names the file or folder."""


class FolderBusyError(OutputError):
    """Another run of the same command holds the folder."""


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike[str], mode: int = 0o644) -> Iterator[Path]:
    """A temporary path beside ``path`` to write by any means; renamed onto ``path`` when the block ends.

    For writers that want a file name, not data (``fig.savefig``, ``gcc -o``). The name
    keeps ``path``'s suffix, so a format inferred from it is right. On any error, an
    interrupt included, the temporary file is removed and ``path`` is left as it was.
    The file gets ``mode``: mkstemp makes it private, outputs are meant to be read by others.
    """
    path = Path(path)
    fd, name = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=f".tmp{path.suffix}")
    os.close(fd)
    tmp = Path(name)
    try:
        yield tmp
        os.chmod(tmp, mode)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def write_atomic(path: str | os.PathLike[str], data: str | bytes, mode: int = 0o644) -> Path:
    """Write ``data`` (str as UTF-8) to ``path`` through a temporary file and a rename: never a partial file."""
    with atomic_path(path, mode) as tmp, open(tmp, "wb") as fh:
        fh.write(data.encode("utf-8") if isinstance(data, str) else data)
        fh.flush()
        os.fsync(fh.fileno())
    return Path(path)


def published() -> list[Path]:
    """The folders and files this process has published so far (for an interrupt's message)."""
    return list(_published)


def note_published(path: Path) -> None:
    """Record an output written without a claim (a single file), for :func:`published`."""
    _published.append(Path(path))


def _as_path(value: str | os.PathLike[str], option: str) -> Path:
    # Path("") is "." : an empty option would silently mean the current folder.
    if not str(value).strip():
        raise OutputError(f"{option} '': empty path; name a folder or file")
    return Path(value)


def _probe(folder: Path) -> str | None:
    """Why a file cannot be created in ``folder``, or None. os.access is no answer: it says yes
    to root everywhere, and knows nothing of /proc, read-only mounts or full quotas."""
    try:
        fd, name = tempfile.mkstemp(dir=folder, prefix=".werofi-probe-")
    except OSError as exc:
        return exc.strerror or str(exc)
    os.close(fd)
    os.unlink(name)
    return None


def _dataset_in(folder: Path) -> Path | None:
    manifest = folder / DATASET_MANIFEST
    return manifest if manifest.exists() else None


def check_folder(folder: str | os.PathLike[str], option: str = "--out", allow_dataset: bool = False) -> Path:
    """Refuse, without touching anything, an output folder that can never be used.

    Empty path, an existing non-folder, a missing parent, a data set folder, a folder
    that cannot be written. Cheap: call it before any work, then :func:`claim` it.
    """
    out = _as_path(folder, option)
    if out.exists() and not out.is_dir():
        raise OutputError(f"{option} {out}: exists and is not a folder")
    parent = out if out.is_dir() else (out.parent if str(out.parent) else Path("."))
    if not parent.is_dir():
        raise OutputError(f"{option} {out}: folder {parent} does not exist")
    if out.is_dir() and not allow_dataset and (manifest := _dataset_in(out)):
        raise OutputError(f"{option} {out}: holds a data set ({manifest}); write the outputs into another folder")
    if why := _probe(parent):
        raise OutputError(f"{option} {out}: folder {parent} is not writable ({why})")
    return out


def _dataset_files(folder: Path) -> tuple[Path, set[Path]] | None:
    """The data set manifest of ``folder`` and the files it lists; None when there is none."""
    manifest = _dataset_in(folder)
    if manifest is None:
        return None
    try:
        table = tomllib.loads(manifest.read_text(encoding="utf-8"))
        rows = table.get("experiment", [])
        files = {(folder / row["file"]).resolve() for row in rows if isinstance(row.get("file"), str)}
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError, AttributeError, TypeError):
        files = None  # unreadable: every file of the folder may belong to it
    return manifest, files


def check_file(path: str | os.PathLike[str], force: bool, option: str = "--out", header: str | None = None) -> Path:
    """Refuse, before any work, a single output file that must not be (over)written.

    Without ``force`` an existing file is refused. With it, a file that is part of a data
    set (listed by the ``dataset.toml`` beside it) is still refused, and so is a file
    whose first line is not ``header`` (when given): it was not written by this command.
    """
    path = _as_path(path, option)
    parent = path.parent if str(path.parent) else Path(".")
    if path.is_dir():
        raise OutputError(f"{option} {path} is a folder; expected a file name")
    if not parent.is_dir():
        raise OutputError(f"{option} {path}: folder {parent} does not exist")
    if why := _probe(parent):
        raise OutputError(f"{option} {path}: folder {parent} is not writable ({why})")
    if not path.exists():
        return path
    if not force:
        raise OutputError(f"{option} {path} exists; pass --force to overwrite it")
    found = _dataset_files(parent)
    if found is not None:
        manifest, files = found
        if files is None or path.resolve() in files:
            raise OutputError(
                f"{option} {path}: part of the data set {manifest}; a measurement is never overwritten, "
                "not even with --force"
            )
    if header is not None:
        with open(path, "rb") as fh:
            first = fh.readline(len(header) + 2).rstrip(b"\r\n")
        if first != header.encode():
            raise OutputError(
                f"{option} {path}: not written by this command (its first line is not {header!r}); "
                "it is not replaced, not even with --force"
            )
    return path


def _sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            digest.update(chunk)
    return digest.hexdigest()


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
        self, folder: Path, command: str, force: bool, expected: Iterable[str] = (), option: str = "--out"
    ) -> None:
        if command not in OWNED:
            raise ValueError(f"unknown command {command!r}; known: {', '.join(OWNED)}")
        self.folder, self.command, self.force, self.option = folder, command, force, option
        self.expected = list(expected)
        self.lock_path = folder / f".werofi-{command}.lock"
        self.manifest_path = folder / f".werofi-{command}.json"
        self.staging: Path | None = None
        self.created = False
        self.done = False
        self._fd: int | None = None
        self._own: dict[str, list[str]] = {}

    # ------------------------------------------------------------ acquiring
    def __enter__(self) -> OutputClaim:
        check_folder(self.folder, self.option, allow_dataset=self.command == "synth")
        try:
            self._acquire()
            self._own = self._read_manifest(self.manifest_path)
            for name in self.expected:
                self._check_replace(name)
            if not self.force:
                # A run would remove the earlier run's files it does not write again.
                for name in sorted(self._own):
                    self._check_replace(name)
            self._remove_stale_staging()
            self.staging = Path(tempfile.mkdtemp(dir=self.folder, prefix=f".werofi-{self.command}.staging-"))
        except BaseException:
            self._release()
            raise
        return self

    def _acquire(self) -> None:
        for _ in range(20):  # each retry means another run removed the lock file meanwhile
            try:
                os.mkdir(self.folder)
                self.created = True
            except FileExistsError:
                pass
            except OSError as exc:
                raise OutputError(f"{self.option} {self.folder}: cannot create the folder ({exc.strerror})") from None
            try:
                fd = os.open(self.lock_path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644)
            except FileNotFoundError:
                continue  # a run that created the folder removed it again: create it ourselves
            except OSError as exc:
                raise OutputError(f"{self.option} {self.folder}: not writable ({exc.strerror})") from None
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                os.close(fd)
                raise FolderBusyError(
                    f"{self.option} {self.folder}: in use by another {self.command} run; wait for it or choose "
                    "another folder"
                ) from None
            # The holder before us unlinks the file before it unlocks: a lock on an unlinked
            # file is no lock, so take it again on the file that is there now.
            try:
                same = os.fstat(fd).st_ino == os.stat(self.lock_path).st_ino
            except FileNotFoundError:
                same = False
            if same:
                self._fd = fd
                return
            os.close(fd)
        raise FolderBusyError(f"{self.option} {self.folder}: in use by other {self.command} runs")

    def _read_manifest(self, path: Path) -> dict[str, list[str]]:
        if not path.exists():
            return {}
        try:
            record = json.loads(path.read_text(encoding="utf-8"))
            files = record["files"]
            if not all(isinstance(k, str) and isinstance(v, list) for k, v in files.items()):
                raise TypeError
        except (OSError, UnicodeDecodeError, ValueError, KeyError, TypeError, AttributeError):
            raise OutputError(
                f"{self.option} {self.folder}: {path.name} is not a manifest this tool wrote; "
                "move it away or choose another folder"
            ) from None
        return files

    def _others(self) -> dict[str, str]:
        """File name -> the other command whose manifest lists it."""
        out = {}
        for command in OWNED:
            if command != self.command:
                path = self.folder / f".werofi-{command}.json"
                with contextlib.suppress(OutputError):
                    out |= {name: command for name in self._read_manifest(path)}
        return out

    def _check_replace(self, name: str) -> None:
        """Refuse when publishing ``name`` would replace a file that is not ours to replace."""
        target = self.folder / name
        if not (target.exists() or target.is_symlink()):
            return
        where = f"{self.option} {self.folder}: {name}"
        if name not in self._own:
            other = self._others().get(name)
            owner = f"written by {other}" if other else f"not written by an earlier {self.command} run"
            raise OutputError(
                f"{where} exists and is {owner}; it is not replaced, move it away or choose another folder"
            )
        if not self.force:
            raise OutputError(f"{where} exists; pass --force to overwrite it")
        if not target.is_file() or target.is_symlink() or _sha256(target) not in self._own[name]:
            raise OutputError(f"{where} was changed since {self.command} wrote it; it is not replaced, move it away")

    def _remove_stale_staging(self) -> None:
        # We hold the command's lock, so staging folders of this command are from dead runs.
        patterns = [f".werofi-{self.command}.staging-*", LEGACY_STAGING.get(self.command)]
        for entry in self.folder.iterdir():
            if (
                entry.is_dir()
                and not entry.is_symlink()
                and any(p and fnmatch.fnmatchcase(entry.name, p) for p in patterns)
            ):
                shutil.rmtree(entry, ignore_errors=True)

    # ------------------------------------------------------------ publishing
    def path(self, name: str) -> Path:
        """Where to write the output file ``name`` before :meth:`publish`."""
        if self.staging is None or self.done:
            raise RuntimeError("the claim is not active")
        return self.staging / name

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
        names = sorted(e.name for e in self.staging.iterdir() if e.is_file() and not e.name.startswith("."))
        for name in names:
            if not any(fnmatch.fnmatchcase(name, p) for p in OWNED[self.command]):
                raise RuntimeError(f"{self.command} staged {name}, which is not one of its outputs (OWNED)")
            self._check_replace(name)
        index = INDEX.get(self.command)
        last = [index] if index in names else []
        new = {name: [_sha256(self.staging / name)] for name in names}
        old = {n: h for n, h in self._own.items() if (self.folder / n).is_file()}
        # An earlier file that was changed since is no longer ours: neither removed nor listed.
        old = {n: h for n, h in old.items() if n in new or _sha256(self.folder / n) in h}
        with _signals_held():
            self._write_manifest({n: sorted(set(old.get(n, []) + new.get(n, []))) for n in old | new})
            if index in old:
                (self.folder / index).unlink()
            for name in [n for n in names if n not in last]:
                os.replace(self.staging / name, self.folder / name)
            for name in old:
                if name not in new:
                    (self.folder / name).unlink(missing_ok=True)
            for name in last:
                os.replace(self.staging / name, self.folder / name)
            self._write_manifest(new)
            self._own = new
            self.done = True
            _published.append(self.folder)
        return [self.folder / n for n in names]

    def _write_manifest(self, files: dict[str, list[str]]) -> None:
        record = {"format": FORMAT, "command": self.command, "files": files}
        write_atomic(self.manifest_path, json.dumps(record, indent=1, sort_keys=True) + "\n")

    # ------------------------------------------------------------ releasing
    def __exit__(self, *exc: object) -> None:
        self._release()

    def _release(self) -> None:
        if self.staging is not None:
            shutil.rmtree(self.staging, ignore_errors=True)
            self.staging = None
        if self._fd is not None:
            # Unlink before unlocking: a run waiting on this file then sees it is stale.
            with contextlib.suppress(FileNotFoundError):
                os.unlink(self.lock_path)
            os.close(self._fd)
            self._fd = None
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
    return OutputClaim(_as_path(folder, option), command, force, expected, option)


__all__ = ["FolderBusyError", "OutputClaim", "OutputError", "atomic_path", "check_file", "check_folder", "claim"]
__all__ += ["note_published", "published", "write_atomic"]
