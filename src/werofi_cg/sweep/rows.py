"""The rows file: one CSV line per gait, appended as gaits arrive, resumable, sorted at the end.

Each line is written with one ``write`` and flushed, so an interrupted sweep leaves at
most one partial last line; resuming drops it and keeps every whole row. Floats are
written with ``repr`` (the shortest text that reads back to the same bits), so a row
read back on resume and written again is unchanged, and the finished file (rewritten
sorted by gait index, atomically) is the same bytes whichever executor computed it and
in whatever order the rows arrived.
"""

from __future__ import annotations

import dataclasses
import errno
import math
import os
from collections.abc import Iterable
from pathlib import Path

from werofi_cg.errors import UsageError
from werofi_cg.numbers import parse_integer, parse_number
from werofi_cg.outputs import write_atomic
from werofi_cg.sweep.gait import Row
from werofi_cg.sweep.grid import Gait

COLUMNS = tuple(f.name for f in dataclasses.fields(Row) if f.name != "extra")
HEADER = ",".join(COLUMNS)
ROWS_FILE = "rows.csv"


def _text(value: object) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    v = float(value)
    return "nan" if math.isnan(v) else repr(v)


def format_row(row: Row) -> str:
    """One CSV line (with its newline) for ``row``."""
    return ",".join(_text(getattr(row, c)) for c in COLUMNS) + "\n"


def parse_row(line: str, where: str) -> Row:
    """A Row from one CSV line of this format; UsageError naming ``where`` otherwise."""
    cells = line.rstrip("\n").split(",")
    if len(cells) != len(COLUMNS):
        raise UsageError(f"{where}: expected {len(COLUMNS)} columns, got {len(cells)}")
    values: dict[str, object] = {}
    try:
        for name, cell in zip(COLUMNS, cells):
            if name == "i":
                values[name] = parse_integer(cell, where)
            elif name == "settled":
                if cell not in ("true", "false"):
                    raise ValueError(cell)
                values[name] = cell == "true"
            else:
                values[name] = float(cell) if cell in ("nan", "inf", "-inf") else parse_number(cell, where)
    except ValueError:
        raise UsageError(f"{where}: not a row of this format ({line.strip()[:60]!r})") from None
    return Row(**values)


#: What a line cut short by an interrupt can hold: the start of a row of this format.
_ROW_CHARS = frozenset(b"0123456789+-.,eEnaitrufls")


def read_rows(path: Path) -> tuple[dict[int, Row], int]:
    """Whole rows of ``path`` by gait index, and the byte length of the whole lines (a partial last one dropped).

    A partial last line is what an interrupt leaves: the start of a row. Anything else there
    (binary junk, text appended by hand) makes the file not a rows file, refused in one line.
    """
    with open(path, "rb") as fh:
        data = fh.read()
    end = data.rfind(b"\n") + 1
    if not set(data[end:]) <= _ROW_CHARS:
        raise UsageError(f"{path}: its last line is not (the start of) a row of this format; not a sweep's rows file")
    try:
        lines = data[:end].decode("utf-8").splitlines()
    except UnicodeDecodeError as exc:
        line = data[: exc.start].count(b"\n") + 1
        raise UsageError(f"{path} line {line}: not UTF-8 text; not a sweep's rows file") from None
    if not lines or lines[0] != HEADER:
        raise UsageError(f"{path}: not a rows file of this sweep version (first line is not {HEADER!r})")
    rows: dict[int, Row] = {}
    for number, line in enumerate(lines[1:], start=2):
        row = parse_row(line, f"{path} line {number}")
        if row.i in rows and format_row(rows[row.i]) != format_row(row):
            raise UsageError(f"{path} line {number}: gait {row.i} appears twice with different values")
        rows[row.i] = row
    return rows, end


def check_against(rows: dict[int, Row], gaits: tuple[Gait, ...], path: Path) -> None:
    """Refuse rows that are not gaits of this grid (another sweep's rows file)."""
    for i, row in rows.items():
        gait = gaits[i] if 0 <= i < len(gaits) else None
        if gait is None or (row.f, row.a, row.b) != (gait.frequency, gait.amplitude, gait.bias):
            raise UsageError(
                f"{path}: row of gait {i} (f {row.f:g}, a {row.a:g}, b {row.b:g}) is not gait {i} of this grid; "
                "resume with the same axes, or start over with --force"
            )


class RowWriter:
    """Appends rows to ``folder/rows.csv`` as they arrive; ``finish`` rewrites it sorted."""

    def __init__(self, folder: Path, resume: bool) -> None:
        self.path = Path(folder) / ROWS_FILE
        self.rows: dict[int, Row] = {}
        if resume and self.path.exists():
            self.rows, end = read_rows(self.path)
            with open(self.path, "r+b") as fh:
                fh.truncate(end)  # the partial line an interrupt may have left
        else:
            write_atomic(self.path, HEADER + "\n")
        self._fd: int | None = os.open(self.path, os.O_WRONLY | os.O_APPEND | os.O_CLOEXEC)

    def append(self, rows: Iterable[Row]) -> None:
        """Write ``rows`` now (one write per row, so a crash leaves whole rows).

        A write that fails part-way (a full disk, ``ulimit -f``) is cut back to the last whole
        row (truncating needs no space) before the error goes on: the file never holds half a row.
        """
        for row in rows:
            if row.i in self.rows:
                continue
            line = format_row(row).encode("utf-8")
            size = os.lseek(self._fd, 0, os.SEEK_END)
            try:
                if os.write(self._fd, line) != len(line):
                    raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(self.path))
            except OSError as exc:
                os.ftruncate(self._fd, size)
                if exc.filename is None:
                    exc.filename = str(self.path)
                raise
            self.rows[row.i] = row

    def finish(self) -> Path:
        """Rewrite the file sorted by gait index, atomically; returns its path."""
        self.close()
        text = HEADER + "\n" + "".join(format_row(self.rows[i]) for i in sorted(self.rows))
        return write_atomic(self.path, text)

    def close(self) -> None:
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None

    def __enter__(self) -> RowWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


__all__ = ["COLUMNS", "HEADER", "ROWS_FILE", "RowWriter", "format_row", "parse_row", "read_rows"]
