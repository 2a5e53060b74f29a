"""The claim of an output folder by one run of a command: lock, staging folder, ownership, publish.

See the package docstring (werofi_cg.outputs) for the rules.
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
from collections.abc import Iterable, Iterator
from pathlib import Path

from werofi_cg.outputs.files import (
    DATASET_MANIFEST,
    OutputError,
    as_path,
    check_folder,
    dataset_files,
    note_published,
    write_atomic,
)

# The files each command writes into its output folder (fnmatch patterns).
OWNED: dict[str, tuple[str, ...]] = {
    "identify": ("fit.json", "correlation.csv", "errors.png", "experiment_*.png", "compare_*.png"),
    "diagnose": ("diagnosis.json", "diagnosis.html", "failure_*.png", "refit_*.png"),
    "design": ("design.json", "design.png"),
    "demo": ("turn.png",),
    "synth": (DATASET_MANIFEST, "synth.json", "*.csv"),  # the one command that writes a data set folder
    "compare": ("compare.csv", "compare.json", "verdicts.md", "servo_power.png", "speed_cot.png"),
}
# Moved in last: its presence means the rest of the run's files are complete.
INDEX: dict[str, str] = {
    "identify": "fit.json",
    "diagnose": "diagnosis.json",
    "design": "design.json",
    "synth": DATASET_MANIFEST,
    "compare": "compare.json",
}
# Temporary folders of versions before this module; removed under the command's lock.
LEGACY_STAGING: dict[str, str] = {"identify": ".fit-*", "diagnose": ".diagnose-*"}
FORMAT = 1
# A data set synth wrote before manifests existed is known by its truth file (measurements/formats.py's
# TRUTH; outputs imports no other runtime module, so the names are repeated here).
SYNTH_TRUTH, SYNTH_GENERATOR = "synth.json", "werofi_cg.synth"


class FolderBusyError(OutputError):
    """Another run of the same command holds the folder."""


def _sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            digest.update(chunk)
    return digest.hexdigest()


def _earlier_synth_set(folder: Path) -> dict[str, list[str]]:
    """A data set synth wrote before manifests existed, as synth's own files; {} for any other folder.

    Its synth.json says ``"generator": "werofi_cg.synth"`` and lists the CSVs under
    ``experiments``: those, dataset.toml and synth.json are adopted as they are now (there
    is no earlier hash that would tell an edit), so ``--force`` can regenerate the set. A
    dataset.toml that lists other files than synth.json does (runs added by hand), or
    that cannot be read, makes it a measured set: nothing is adopted, nothing replaced.
    """
    try:
        truth = json.loads((folder / SYNTH_TRUTH).read_text(encoding="utf-8"))
        if truth["generator"] != SYNTH_GENERATOR:
            return {}
        names = [row["file"] for row in truth["experiments"]]
    except (OSError, UnicodeDecodeError, ValueError, KeyError, TypeError):
        return {}
    plain = all(
        isinstance(n, str) and Path(n).name == n and "\0" not in n and not n.startswith(".") and n.endswith(".csv")
        for n in names
    )
    if not names or not plain:
        return {}
    found = dataset_files(folder)
    if found is not None and found[1] != {(folder / n).resolve() for n in names}:
        return {}
    own = {}
    for name in [DATASET_MANIFEST, SYNTH_TRUTH, *names]:
        path = folder / name
        if path.is_file() and not path.is_symlink():
            own[name] = [_sha256(path)]
    return own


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
            if self.command == "synth" and not self.manifest_path.exists():
                self._own = _earlier_synth_set(self.folder)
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
            note_published(self.folder)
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
    return OutputClaim(as_path(folder, option), command, force, expected, option)


__all__ = ["FORMAT", "INDEX", "LEGACY_STAGING", "OWNED", "FolderBusyError", "OutputClaim", "claim"]
