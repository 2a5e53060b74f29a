"""A sweep from start (or resume) to the sorted rows file, with progress on stderr.

The output folder is held for the whole run (outputs.LiveClaim: the flock on
``.werofi-sweep.lock``, which the kernel drops when the process dies, so a killed sweep
never leaves the folder "in use"; the ownership record of its files). ``sweep.json``
records the settings a sweep started with, before the first gait: a resumed sweep must
have the same grid, parameters and model, or its rows would mix two fish. Rows are
appended as tasks complete (rows.py); at the end the rows file is rewritten sorted and
``sweep.json`` marked complete.
"""

from __future__ import annotations

import contextlib
import json
import sys
import time
from collections.abc import Callable, Iterator
from dataclasses import asdict
from pathlib import Path
from typing import Any, TextIO

from werofi_cg.errors import UsageError
from werofi_cg.outputs import LiveClaim, os_error_message, write_atomic
from werofi_cg.sweep.executor import plan_tasks
from werofi_cg.sweep.gait import GaitSettings, Row
from werofi_cg.sweep.grid import Grid
from werofi_cg.sweep.rows import ROWS_FILE, RowWriter, check_against, read_rows

SETTINGS_FILE = "sweep.json"
FORMAT = 1


#: Every file a sweep writes into its folder, those written as it goes first (outputs.LiveClaim).
FILES = (ROWS_FILE, SETTINGS_FILE, "speed_map.png", "swimming_number.png", "table.md")


def _valid(path: Path) -> None:
    """Refuse (one line) a rows or settings file that is not of this format: it is not a sweep's."""
    if path.name == ROWS_FILE:
        read_rows(path)
    else:
        read_settings(path)


def _has_rows(folder: Path) -> bool:
    try:
        with open(folder / ROWS_FILE, "rb") as fh:
            return fh.read(1 << 16).count(b"\n") > 1  # the header and at least one whole row
    except OSError:
        return False


@contextlib.contextmanager
def hold_folder(folder: Path, resume: bool = False, force: bool = False) -> Iterator[Path]:
    """Create ``folder`` if needed and hold it for one sweep (outputs.LiveClaim); FolderBusyError when held.

    The earlier sweep's files are checked as the outputs discipline says (ownership, format);
    a sweep that fails before its first row removes what it created, a later one leaves whole
    rows to ``--resume``.
    """
    claim = LiveClaim(folder, "sweep", FILES, FILES[:2], _valid, resume, force)
    claim.worth_keeping = _has_rows
    with claim:
        try:
            yield folder
        except OSError as exc:  # a full disk, ulimit -f: one line, and what is left to resume from
            if (line := os_error_message(exc)) is None:
                raise
            kept = f"; the whole rows so far stay in {folder / ROWS_FILE}: --resume once that is fixed"
            raise UsageError(line + (kept if _has_rows(folder) else "")) from None


def check_folder_for(folder: str, resume: bool, force: bool) -> Path:
    """The checks of :func:`hold_folder` before any work (nothing touched); the folder as a Path."""
    if resume and force:
        raise UsageError("--resume and --force exclude each other: continue the sweep, or start over")
    return LiveClaim(folder, "sweep", FILES, FILES[:2], _valid, resume, force).check()


def read_settings(path: Path) -> dict[str, Any]:
    """The settings record of ``path`` (sweep.json); a one-line UsageError when it is not one."""
    try:
        with open(path, "rb") as fh:
            old = json.loads(fh.read(2**22).decode("utf-8"))
        return {k: old[k] for k in ("format", "axes", "settings")}
    except (OSError, ValueError, KeyError, TypeError, RecursionError):
        raise UsageError(f"{path} is not a settings record of a sweep; start over with --force") from None


def settings_record(grid: Grid, settings: GaitSettings) -> dict[str, Any]:
    """What determines the rows: the axes, the gait settings and the model (JSON-able)."""
    return {
        "format": FORMAT,
        "axes": {"frequency": grid.frequency, "amplitude": grid.amplitude, "bias": grid.bias},
        "settings": {k: v for k, v in asdict(settings).items() if k != "params"} | {"params": dict(settings.params)},
    }


def _normal(record: dict[str, Any]) -> str:
    return json.dumps(record, sort_keys=True)


def check_resumable(folder: Path, record: dict[str, Any]) -> None:
    """Refuse to resume rows computed with other settings (the first differing key is named)."""
    path = folder / SETTINGS_FILE
    if not path.exists():
        raise UsageError(f"--resume: {path} is missing, so the rows' settings are unknown; start over with --force")
    old = read_settings(path)
    new = json.loads(_normal(record))
    for key, was, now in _differences(old, new):
        raise UsageError(
            f"--resume: {path}: the rows were computed with other settings ({key} was {json.dumps(was)}, "
            f"now {json.dumps(now)}); resume with the same options, or start over with --force"
        )


def _differences(old: dict[str, Any], new: dict[str, Any], prefix: str = "") -> Iterator[tuple[str, Any, Any]]:
    """(dotted key, old value, new value) of every leaf that differs."""
    for key in sorted(set(old) | set(new)):
        a, b = old.get(key), new.get(key)
        if isinstance(a, dict) and isinstance(b, dict):
            yield from _differences(a, b, f"{prefix}{key}.")
        elif a != b:
            yield f"{prefix}{key}", a, b


class Progress:
    """Gaits done / total and the rate, on stderr, at most once a second (and at the end)."""

    def __init__(self, total: int, done: int, workers: int, stream: TextIO | None = None) -> None:
        self.total, self.done, self.start_done = total, done, done
        self.workers, self.stream = workers, stream if stream is not None else sys.stderr
        self.start = self.last = time.perf_counter()
        self.unsettled = 0

    def update(self, rows: list[Row]) -> None:
        self.done += len(rows)
        self.unsettled += sum(not r.settled for r in rows)
        now = time.perf_counter()
        if now - self.last >= 1.0 and self.done < self.total:
            self.last = now
            rate = (self.done - self.start_done) / (now - self.start)
            eta = (self.total - self.done) / rate if rate > 0 else float("inf")
            self._say(f"{self.done}/{self.total} gaits, {rate:.3g} gaits/s, about {eta:.0f} s to go")

    def finish(self) -> float:
        wall = time.perf_counter() - self.start
        rate = (self.done - self.start_done) / wall if wall > 0 else float("inf")
        self._say(
            f"{self.done}/{self.total} gaits in {wall:.2f} s ({rate:.3g} gaits/s on {self.workers} workers); "
            f"{self.unsettled} of the new ones not settled"
        )
        return wall

    def _say(self, text: str) -> None:
        self.stream.write(f"sweep: {text}\n")
        self.stream.flush()


def run_sweep(
    grid: Grid,
    settings: GaitSettings,
    executor: Any,
    folder: Path,
    resume: bool = False,
    task_seconds: float = 1.0,
    progress: Callable[[int, int, int], Progress] | None = Progress,
) -> dict[int, Row]:
    """Compute every gait of ``grid`` not yet in ``folder/rows.csv``; all rows by gait index.

    The caller holds the folder (``hold_folder``) and owns ``executor``.
    """
    record = settings_record(grid, settings)
    if resume and (folder / "rows.csv").exists():
        check_resumable(folder, record)
    with RowWriter(folder, resume) as writer:
        check_against(writer.rows, grid.gaits, writer.path)
        write_atomic(folder / SETTINGS_FILE, json.dumps(record | {"complete": False}, indent=1) + "\n")
        todo = [g for g in grid.gaits if g.i not in writer.rows]
        if resume and writer.rows:
            sys.stderr.write(f"sweep: resuming: {len(writer.rows)} of {len(grid)} gaits already in {writer.path}\n")
        tasks = plan_tasks(todo, settings, task_seconds, executor.workers)
        shown = progress(len(grid), len(writer.rows), executor.workers) if progress else None
        for rows in executor.run(tasks, settings):
            writer.append(rows)
            if shown:
                shown.update(rows)
        wall = shown.finish() if shown else None
        writer.finish()
    summary = {"complete": True, "gaits": len(grid), "tasks": len(tasks), "wall_s_last_run": wall}
    write_atomic(folder / SETTINGS_FILE, json.dumps(record | summary, indent=1) + "\n")
    return writer.rows


__all__ = ["FILES", "Progress", "check_folder_for", "hold_folder", "read_settings", "run_sweep", "settings_record"]
