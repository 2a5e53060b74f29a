"""The one reader of JSON files a user hands the tool (``--fit FIT.json``, ``--compare``).

``json.loads`` on a user's file can end in a traceback three ways a message should
cover: a file nested thousands of levels deep (RecursionError), an integer of thousands
of digits (Python refuses to parse one over 4300 digits; a smaller one overflows the
float it is compared as), and a file that is not one (a folder, a FIFO that would block
the read forever, a device that never ends). Each is a one-line UsageError here, naming
the file and, for a syntax error, the line.
"""

from __future__ import annotations

import json
import os
import stat
from pathlib import Path
from typing import Any

from werofi_cg import limits
from werofi_cg.errors import UsageError
from werofi_cg.outputs.files import kind

#: An integer with more digits is no parameter value (a float holds about 308).
MAX_INT_DIGITS = 300


def read_json(path: str | os.PathLike[str], what: str, expected: str = "a fit.json") -> Any:
    """The JSON document of ``path``; UsageError ``<what> <path>: ...`` (one line) for anything else.

    ``expected`` says in messages what the file should have been.
    """
    path = Path(path)
    where = f"{what} {path}"
    try:
        mode = os.stat(path).st_mode
    except FileNotFoundError:
        raise UsageError(f"{where}: no such file") from None
    except OSError as exc:
        raise UsageError(f"{where}: cannot be read ({exc.strerror})") from None
    if not stat.S_ISREG(mode):
        raise UsageError(f"{where}: not a file (it is {kind(mode)}; expected {expected})")
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | os.O_CLOEXEC)
        with os.fdopen(fd, "rb") as fh:
            data = fh.read(int(limits.FILE_BYTES.value()) + 1)
    except OSError as exc:
        raise UsageError(f"{where}: cannot be read ({exc.strerror})") from None
    limits.FILE_BYTES.check(len(data), where, "to read whole")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        raise UsageError(f"{where}: not a text file (expected {expected})") from None

    def integer(digits: str) -> int:
        if len(digits.lstrip("-")) > MAX_INT_DIGITS:
            raise UsageError(f"{where}: holds an integer of {len(digits.lstrip('-'))} digits, beyond a float's range")
        return int(digits)

    try:
        return json.loads(text, parse_int=integer)
    except json.JSONDecodeError as exc:
        raise UsageError(f"{where} line {exc.lineno}: not valid JSON ({exc.msg})") from None
    except RecursionError:
        raise UsageError(f"{where}: nested too deeply to be {expected}") from None


__all__ = ["MAX_INT_DIGITS", "read_json"]
