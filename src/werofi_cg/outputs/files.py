"""Single files: the atomic writer, operating-system errors as one line, and the checks of an output path.

Every file the tool writes goes through :func:`write_atomic_at` (or :func:`atomic_path`
for writers that want a file name): the data go into a new temporary file created with
``O_CREAT | O_EXCL | O_NOFOLLOW`` under a fixed-length name no user would choose
(``.werofi-tmp-<16 hex>``, so a 255-byte target name cannot make it too long), are
flushed to disk, and the file is renamed onto the target. A rename replaces the target's
directory entry and never follows a symbolic link there, so a write can neither end
half-done nor land outside the folder.
"""

from __future__ import annotations

import contextlib
import errno
import os
import secrets
import stat
import tomllib
from collections.abc import Iterator
from pathlib import Path

from werofi_cg.errors import UsageError

DATASET_MANIFEST = "dataset.toml"
TEMP_PREFIX = ".werofi-tmp-"
#: Errors a user's system or paths cause (a full disk, a file-size limit, a long name, no
#: permission, a folder or a FIFO where a file was meant); they end in one line, not a traceback.
USER_ERRNOS = {
    errno.ENOSPC: "no space left on the device",
    errno.EDQUOT: "disk quota exceeded",
    errno.EFBIG: "file too large for the file system or the process's limit (ulimit -f)",
    errno.ENAMETOOLONG: "file name too long (at most 255 bytes per name, 4096 per path)",
    errno.EACCES: "permission denied",
    errno.EPERM: "operation not permitted",
    errno.EROFS: "read-only file system",
    errno.EISDIR: "is a folder, not a file",
    errno.ENOTDIR: "a part of the path is not a folder",
    errno.ELOOP: "too many symbolic links, or a symbolic link where none is followed",
    errno.ENXIO: "a FIFO or device without a reader",
    errno.ETXTBSY: "the file is busy",
    errno.EMFILE: "too many open files",
    errno.EIO: "input/output error of the device",
}

_published: list[Path] = []  # what this process made visible, for the message of an interrupt


class OutputError(UsageError):
    """An output that must not be written (exit code 2); the message names the file or folder."""


def os_error_message(exc: BaseException) -> str | None:
    """One line for an OSError a user's system causes (see USER_ERRNOS), None for any other error.

    The line names the path (both for a rename) and the errno's name, e.g.
    ``out/fit.json: no space left on the device (ENOSPC)``.
    """
    if not isinstance(exc, OSError) or exc.errno not in USER_ERRNOS:
        return None
    names = [str(n) for n in (exc.filename, exc.filename2) if n not in (None, "")]
    where = " -> ".join(_short(n) for n in names) if names else "a file"
    return f"{where}: {USER_ERRNOS[exc.errno]} ({errno.errorcode[exc.errno]})"


def _short(path: str, limit: int = 160) -> str:
    # A path over PATH_MAX is the error itself: show its ends, not 4 kB of it.
    return path if len(path) <= limit else f"{path[:60]}...{path[-60:]} ({len(path)} characters)"


def _temp_name(suffix: str = "") -> str:
    suffix = suffix if len(suffix) <= 16 and "/" not in suffix else ""
    return f"{TEMP_PREFIX}{secrets.token_hex(8)}{suffix}"


def write_atomic_at(dir_fd: int, name: str, data: bytes, mode: int = 0o644) -> None:
    """Write ``data`` to ``name`` in the folder open as ``dir_fd``: a new temporary file, fsync, rename."""
    tmp = _temp_name()
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW | os.O_CLOEXEC, mode, dir_fd=dir_fd)
    try:
        try:
            view = memoryview(data)
            while view:
                view = view[os.write(fd, view) :]
            os.fchmod(fd, mode)  # the umask may have taken bits outputs are meant to have
            os.fsync(fd)
        finally:
            os.close(fd)
        os.replace(tmp, name, src_dir_fd=dir_fd, dst_dir_fd=dir_fd)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp, dir_fd=dir_fd)
        raise


@contextlib.contextmanager
def open_folder(folder: str | os.PathLike[str]) -> Iterator[int]:
    """A descriptor of ``folder`` (symbolic links in the path followed: it is the user's choice), closed after."""
    fd = os.open(folder, os.O_RDONLY | os.O_DIRECTORY | os.O_CLOEXEC)
    try:
        yield fd
    finally:
        os.close(fd)


def write_atomic(path: str | os.PathLike[str], data: str | bytes, mode: int = 0o644) -> Path:
    """Write ``data`` (str as UTF-8) to ``path`` through a temporary file and a rename: never a partial file."""
    path = Path(path)
    blob = data.encode("utf-8") if isinstance(data, str) else bytes(data)
    with open_folder(path.parent if str(path.parent) else ".") as dir_fd:
        write_atomic_at(dir_fd, path.name, blob, mode)
    return path


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike[str], mode: int = 0o644) -> Iterator[Path]:
    """A temporary path beside ``path`` to write by any means; renamed onto ``path`` when the block ends.

    For writers that want a file name, not data (``fig.savefig``, ``gcc -o``). The name
    keeps ``path``'s suffix, so a format inferred from it is right. On any error, an
    interrupt included, the temporary file is removed and ``path`` is left as it was.
    """
    path = Path(path)
    tmp = path.parent / _temp_name(path.suffix)
    os.close(os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW | os.O_CLOEXEC, 0o600))
    try:
        yield tmp
        os.chmod(tmp, mode)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def published() -> list[Path]:
    """The folders and files this process has published so far (for an interrupt's message)."""
    return list(_published)


def note_published(path: Path) -> None:
    """Record an output written (a single file, or a folder a claim published), for :func:`published`."""
    _published.append(Path(path))


def as_path(value: str | os.PathLike[str], option: str) -> Path:
    """``value`` as a Path; an empty one is refused (Path("") is ".", silently the current folder)."""
    if not str(value).strip():
        raise OutputError(f"{option} '': empty path; name a folder or file")
    if "\0" in str(value):
        raise OutputError(f"{option}: the path holds a NUL character")
    return Path(value)


def kind(mode: int) -> str:
    """What a file of ``st_mode`` is, in words (for "is a FIFO, not a file")."""
    for test, name in (
        (stat.S_ISDIR, "a folder"),
        (stat.S_ISFIFO, "a FIFO (named pipe)"),
        (stat.S_ISCHR, "a character device"),
        (stat.S_ISBLK, "a block device"),
        (stat.S_ISSOCK, "a socket"),
        (stat.S_ISLNK, "a symbolic link"),
    ):
        if test(mode):
            return name
    return "a regular file"


def lstat(path: Path, option: str) -> os.stat_result | None:
    """``os.lstat`` of ``path``; None when nothing is there; a one-line OutputError for a path that cannot be."""
    try:
        return os.lstat(path)
    except FileNotFoundError:
        return None
    except OSError as exc:
        raise OutputError(f"{option} {_short(str(path))}: {USER_ERRNOS.get(exc.errno, exc.strerror)}") from None


def probe(folder: Path) -> str | None:
    """Why a file cannot be created in ``folder``, or None. os.access is no answer: it says yes
    to root everywhere, and knows nothing of /proc, read-only mounts or full quotas."""
    name = _temp_name()
    try:
        os.close(os.open(folder / name, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW, 0o600))
    except OSError as exc:
        return USER_ERRNOS.get(exc.errno, exc.strerror or str(exc))
    os.unlink(folder / name)
    return None


def dataset_manifest_in(folder: Path) -> Path | None:
    manifest = folder / DATASET_MANIFEST
    return manifest if os.path.lexists(manifest) else None


def dataset_above(folder: Path) -> Path | None:
    """The ``dataset.toml`` of the nearest folder above ``folder`` (resolved) that holds one, or None."""
    for parent in Path(os.path.realpath(folder)).parents:
        if (found := dataset_manifest_in(parent)) is not None:
            return found
    return None


def check_folder(folder: str | os.PathLike[str], option: str = "--out", allow_dataset: bool = False) -> Path:
    """Refuse, without touching anything, an output folder that can never be used.

    Empty path, an existing non-folder, a symbolic link to nothing, a missing parent, a
    data set folder, a folder that cannot be written. Cheap: call it before any work,
    then :func:`claim` it.
    """
    out = as_path(folder, option)
    found = lstat(out, option)
    if found is not None and stat.S_ISLNK(found.st_mode) and not out.exists():
        raise OutputError(f"{option} {out}: a symbolic link to {os.readlink(out)!r}, which does not exist")
    if found is not None and not out.is_dir():
        raise OutputError(f"{option} {out}: exists and is not a folder (it is {kind(os.stat(out).st_mode)})")
    parent = out if out.is_dir() else (out.parent if str(out.parent) else Path("."))
    if not parent.is_dir():
        raise OutputError(f"{option} {out}: folder {parent} does not exist")
    if out.is_dir() and not allow_dataset and (manifest := dataset_manifest_in(out)):
        raise OutputError(f"{option} {out}: holds a data set ({manifest}); write the outputs into another folder")
    if why := (probe(out) if out.is_dir() else _probe_folder(out)):
        raise OutputError(f"{option} {out}: folder {parent} is not writable ({why})")
    return out


def _probe_folder(out: Path) -> str | None:
    """Why ``out`` (missing) cannot be created, or None: it is made and removed again, nothing beside it."""
    try:
        os.mkdir(out, 0o700)
    except FileExistsError:
        return None  # another run made it meanwhile: the claim will tell
    except OSError as exc:
        return USER_ERRNOS.get(exc.errno, exc.strerror or str(exc))
    with contextlib.suppress(OSError):
        os.rmdir(out)  # only while empty: a run that entered it meanwhile keeps it
    return None


def dataset_files(folder: Path) -> tuple[Path, set[Path] | None] | None:
    """The data set manifest of ``folder`` and the files it lists (None: unreadable); None when there is none."""
    manifest = dataset_manifest_in(folder)
    if manifest is None:
        return None
    try:
        if not manifest.is_file() or manifest.stat().st_size > 16 * 2**20:
            raise ValueError
        table = tomllib.loads(manifest.read_text(encoding="utf-8-sig"))
        rows = table.get("experiment", [])
        files = {(folder / row["file"]).resolve() for row in rows if isinstance(row.get("file"), str)}
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError, AttributeError, TypeError, ValueError):
        files = None  # unreadable: every file of the folder may belong to it
    return manifest, files


__all__ = ["DATASET_MANIFEST", "OutputError", "as_path", "atomic_path", "check_folder", "dataset_above"]
__all__ += ["dataset_files", "kind", "lstat", "note_published", "open_folder", "os_error_message", "probe"]
__all__ += ["published", "write_atomic", "write_atomic_at"]
