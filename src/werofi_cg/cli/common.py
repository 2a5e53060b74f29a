"""What every command line shares: one-line errors with exit code 2, atomic output."""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path

from werofi_cg.errors import SimulationError, UsageError

EXIT_USAGE = 2


class Parser(argparse.ArgumentParser):
    """argparse, but a usage error is one line and exit code 2."""

    def error(self, message: str) -> None:  # noqa: D102
        sys.stderr.write(f"{self.prog}: error: {message}\n")
        sys.exit(EXIT_USAGE)


def run(main: Callable[[list[str] | None], int], argv: list[str] | None = None) -> int:
    """Run ``main``; a user error becomes one line on stderr and exit code 2, never a traceback."""
    from werofi_cg.measurements.dataset import DataError

    try:
        return main(argv)
    except (UsageError, DataError, SimulationError) as exc:
        prog = Path(sys.argv[0]).stem if sys.argv and sys.argv[0] else "werofi_cg"
        sys.stderr.write(f"{prog}: error: {exc}\n")
        return EXIT_USAGE


def check_writable(path: Path, force: bool = True) -> Path:
    """Fail early (before any work) when ``path`` cannot be written."""
    path = Path(path)
    parent = path.parent if str(path.parent) else Path(".")
    if path.is_dir():
        raise UsageError(f"output {path} is a folder; expected a file name")
    if not parent.is_dir():
        raise UsageError(f"output {path}: folder {parent} does not exist")
    if not os.access(parent, os.W_OK) or (path.exists() and not os.access(path, os.W_OK)):
        raise UsageError(f"output {path} is not writable")
    if path.exists() and not force:
        raise UsageError(f"output {path} exists; pass --force to overwrite it")
    return path


def write_atomic(path: Path, data: str | bytes) -> None:
    """Write to a temporary file beside ``path``, then rename: never a partial file."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent if str(path.parent) else ".", prefix=f".{path.name}.")
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data.encode() if isinstance(data, str) else data)
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def parse_sets(items: list[str]) -> dict[str, float]:
    """``NAME=VALUE`` pairs from --set into a dict (names are checked by the model)."""
    out: dict[str, float] = {}
    for item in items:
        name, sep, value = item.partition("=")
        if not sep or not name:
            raise UsageError(f"--set {item!r}: expected NAME=VALUE, e.g. --set c_d0=2.0")
        try:
            out[name.strip()] = float(value)
        except ValueError:
            raise UsageError(f"--set {item!r}: VALUE must be a number") from None
    return out
