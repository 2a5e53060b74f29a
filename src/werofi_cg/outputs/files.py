"""Single files: the atomic writer, and the checks that refuse an output file or folder before any work."""

from __future__ import annotations

import contextlib
import os
import tempfile
import tomllib
from collections.abc import Iterator
from pathlib import Path

from werofi_cg.errors import UsageError

DATASET_MANIFEST = "dataset.toml"

_published: list[Path] = []  # what this process made visible, for the message of an interrupt


class OutputError(UsageError):
    """An output that must not be written (exit code 2); the message names the file or folder."""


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
    """Record an output written (a single file, or a folder a claim published), for :func:`published`."""
    _published.append(Path(path))


def as_path(value: str | os.PathLike[str], option: str) -> Path:
    """``value`` as a Path; an empty one is refused (Path("") is ".", silently the current folder)."""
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
    out = as_path(folder, option)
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


def dataset_files(folder: Path) -> tuple[Path, set[Path] | None] | None:
    """The data set manifest of ``folder`` and the files it lists (None: unreadable); None when there is none."""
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
    path = as_path(path, option)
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
    found = dataset_files(parent)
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


__all__ = ["DATASET_MANIFEST", "OutputError", "as_path", "atomic_path", "check_file", "check_folder"]
__all__ += ["dataset_files", "note_published", "published", "write_atomic"]
