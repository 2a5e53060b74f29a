"""The one error the data reader raises (kept apart so manifest, tracks and dataset share it)."""

from __future__ import annotations

import re
from pathlib import Path


class DataError(ValueError):
    """Data that does not fit DATA.md.

    ``str()`` is one line: ``<file> <line N | key K>: <what was expected>``.

    Parameters
    ----------
    file : str or Path
        The offending file, as the user gave it or relative to the manifest folder.
    where : str
        ``"line 17"``, ``"key 'name'"`` and the like; empty if the whole file is meant.
    expected : str
        What was found and what was expected instead.
    """

    def __init__(self, file: str | Path, where: str, expected: str) -> None:
        self.file = str(file)
        self.where = where
        self.expected = expected
        head = f"{self.file} {where}" if where else self.file
        # Callers print this in one log line; stray newlines (e.g. from a value
        # quoted back to the user) would break that.
        super().__init__(re.sub(r"\s*\n\s*", " ", f"{head}: {expected}"))
