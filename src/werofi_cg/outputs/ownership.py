"""The ownership manifest ``.werofi-<command>.json``: which files of a folder a command wrote, and their hashes.

A manifest is only believed after it passed every check here: it is a regular file (never
read through a symbolic link), under 1 MiB, UTF-8 JSON of this tool's format
(``{"format": 1, "command": C, "files": {name: [sha256, ...]}}``), written for the
command reading it, and every name it lists is one plain file name in the folder (no
``/``, not ``..``, not one of the tool's own ``.werofi-*``) that matches one of the command's own output patterns
(``OWNED``). A manifest that fails one of them is refused whole with one line naming
it; nothing it lists is replaced or removed. Anyone who can write into a shared output
folder can still write a manifest, but it can name only files of that folder that the
command itself would write, and only unchanged (the hash) ones are ever replaced.
"""

from __future__ import annotations

import fnmatch
import hashlib
import json
import os
import re
import stat

from werofi_cg.outputs.files import DATASET_MANIFEST, OutputError, write_atomic_at

# The files each command writes into its output folder (fnmatch patterns).
OWNED: dict[str, tuple[str, ...]] = {
    "identify": ("fit.json", "correlation.csv", "errors.png", "experiment_*.png", "compare_*.png"),
    "diagnose": ("diagnosis.json", "diagnosis.html", "failure_*.png", "refit_*.png"),
    "design": ("design.json", "design.png"),
    "demo": ("turn.png",),
    "synth": (DATASET_MANIFEST, "synth.json", "*.csv"),  # the one command that writes a data set folder
    "sweep": ("rows.csv", "sweep.json", "speed_map.png", "swimming_number.png", "table.md"),
    # Commands that write single files the user names, into any folder (outputs/single.py).
    "simulate": ("*",),
    "effect": ("*.py",),
    "fmu": ("*.fmu",),
}
FORMAT = 1
MAX_MANIFEST_BYTES = 2**20
_SHA256 = re.compile(r"[0-9a-f]{64}")
#: A hash list of a file that is being appended to (sweep's rows.csv) rather than written whole.
GROWING = "growing"


def manifest_name(command: str) -> str:
    return f".werofi-{command}.json"


def plain_name(name: object) -> bool:
    """Whether ``name`` is one file name inside a folder: no separator, not ``.``/``..``, not the tool's own."""
    return (
        isinstance(name, str)
        and 0 < len(name.encode("utf-8", "surrogateescape")) <= 255
        and "/" not in name
        and "\0" not in name
        and name not in (".", "..")
        and not name.startswith(".werofi-")
    )


def owned_by(command: str, name: str) -> bool:
    """Whether ``name`` is one of ``command``'s output names (OWNED)."""
    return plain_name(name) and any(fnmatch.fnmatchcase(name, p) for p in OWNED[command])


def sha256_at(dir_fd: int, name: str) -> str | None:
    """SHA-256 of the regular file ``name`` in ``dir_fd``; None when it is anything else (a link, a FIFO, gone)."""
    try:
        fd = os.open(name, os.O_RDONLY | os.O_NOFOLLOW | os.O_NONBLOCK | os.O_CLOEXEC, dir_fd=dir_fd)
    except OSError:
        return None
    try:
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            return None
        digest = hashlib.sha256()
        while chunk := os.read(fd, 1 << 20):
            digest.update(chunk)
        return digest.hexdigest()
    finally:
        os.close(fd)


def entry_mode(dir_fd: int, name: str) -> int | None:
    """``st_mode`` of ``name`` itself (a link is not followed), None when there is none."""
    try:
        return os.stat(name, dir_fd=dir_fd, follow_symlinks=False).st_mode
    except FileNotFoundError:
        return None


def read_manifest(dir_fd: int, command: str, where: str) -> dict[str, list[str]]:
    """The files ``command``'s manifest in ``dir_fd`` lists, each checked (see the module docstring); {} when none.

    ``where`` begins the message (``--out out``). OutputError when the manifest is not believed.
    """
    name = manifest_name(command)
    mode = entry_mode(dir_fd, name)
    if mode is None:
        return {}

    def refuse(why: str) -> OutputError:
        return OutputError(
            f"{where}: {name} is not a manifest this tool wrote ({why}); move it away or choose another folder"
        )

    if not stat.S_ISREG(mode):
        raise refuse("it is not a regular file")
    try:
        fd = os.open(name, os.O_RDONLY | os.O_NOFOLLOW | os.O_NONBLOCK | os.O_CLOEXEC, dir_fd=dir_fd)
        with os.fdopen(fd, "rb") as fh:
            data = fh.read(MAX_MANIFEST_BYTES + 1)
    except OSError as exc:
        raise refuse(f"it cannot be read: {exc.strerror}") from None
    if len(data) > MAX_MANIFEST_BYTES:
        raise refuse(f"over {MAX_MANIFEST_BYTES // 2**20} MiB")
    try:
        record = json.loads(data.decode("utf-8"))
    except (UnicodeDecodeError, ValueError, RecursionError):
        raise refuse("not UTF-8 JSON") from None
    if not isinstance(record, dict) or not isinstance(record.get("files"), dict):
        raise refuse("no 'files' object")
    if record.get("format") != FORMAT or record.get("command") != command:
        raise refuse(f"expected format {FORMAT} and command {command!r}")
    files: dict[str, list[str]] = {}
    for key, hashes in record["files"].items():
        if not owned_by(command, key):
            shown = key if len(key) <= 60 else key[:57] + "..."
            raise OutputError(
                f"{where}: {name} lists {shown!r}, which is not a file {command} writes into this folder; "
                "the manifest is not believed and nothing it lists is replaced: move it away"
            )
        good = isinstance(hashes, list) and 0 < len(hashes) <= 64
        if not good or not all(isinstance(h, str) and (_SHA256.fullmatch(h) or h == GROWING) for h in hashes):
            raise refuse(f"the entry of {key!r} is not a list of SHA-256 hashes")
        files[key] = list(hashes)
    return files


def write_manifest(dir_fd: int, command: str, files: dict[str, list[str]]) -> None:
    record = {"format": FORMAT, "command": command, "files": files}
    write_atomic_at(dir_fd, manifest_name(command), (json.dumps(record, indent=1, sort_keys=True) + "\n").encode())


def others(dir_fd: int, command: str) -> dict[str, str]:
    """File name -> the other command whose (believable) manifest in ``dir_fd`` lists it."""
    found: dict[str, str] = {}
    for other in OWNED:
        if other != command:
            try:
                found |= {name: other for name in read_manifest(dir_fd, other, "")}
            except OutputError:
                pass
    return found


__all__ = ["FORMAT", "GROWING", "OWNED", "entry_mode", "manifest_name", "others", "owned_by", "plain_name"]
__all__ += ["read_manifest", "sha256_at", "write_manifest"]
