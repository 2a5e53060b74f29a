"""The ``<experiment>.csv`` half of DATA.md: columns, rows, and whether a track is plausible.

``read_csv`` refuses what cannot be a track (a one-line :class:`DataError` naming the
file and line); ``check_track`` refuses tracks in the wrong units or clock and
returns warnings for tracks that are legal but suspicious.
"""

from __future__ import annotations

import math
import os
import re
import stat
from pathlib import Path

import numpy as np

from werofi_cg import limits
from werofi_cg.errors import UsageError
from werofi_cg.measurements.errors import DataError
from werofi_cg.model import ranges
from werofi_cg.model.ranges import RANGES
from werofi_cg.numbers import is_number, parse_number
from werofi_cg.outputs.files import kind

REQUIRED_COLUMNS = ("t", "x", "y")
OPTIONAL_COLUMNS = ("speed", "A1", "A2", "P1", "P2")

MIN_TAIL_BEATS = 2.0  # fewer cycles cannot show a settled speed to fit against
MIN_SAMPLES = 5  # the speed estimator's shortest window (a cubic needs 4, one more to smooth)
MAX_SPREAD_M = 20.0  # far larger than any pool: such numbers are millimetres
MAX_MEDIAN_SPEED = 10.0  # [m/s], ~20x the fastest swim the paper reports
#: No camera tracking a 1-15 Hz tail beat samples slower than once a second; a median
#: step above this is a track in milliseconds (50 Hz in ms steps by 20 "s").
MAX_MEDIAN_STEP_S = 1.0
#: Times are seconds since the CPG started, and a run lasts at most the accepted
#: duration: a time beyond it is a clock time (Unix epoch ~1.7e9 s) or another unit.
MAX_TIME_S = RANGES["duration"].accepted[1]
#: A whole track inside 1 cm never swam: the slowest operating swim (1 Hz, ~0.076 m/s)
#: covers 1 cm in 0.13 s and the shortest accepted run (2 tail beats) about 15 cm.
MIN_MOVE_M = 0.01
#: A step of the marker longer than this and faster than GLITCH_SPEED is no swim: the
#: fastest operating swim is ~0.5 m/s, the head's yaw adds little, and 1 mm camera noise
#: stays far below 10 cm per sample at any frame rate.
GLITCH_JUMP_M = 0.1
GLITCH_SPEED = 5.0
#: A reel angle beyond this many rad (16 turns) is no servo's: counts or another unit.
MAX_REEL_RAD = 100.0


#: Characters of a data row whose every cell is plain notation: then ``float`` reads exactly
#: numbers.NUMBER's language (no ``_``, no other digits, no nan/inf) and the fast path is safe.
_PLAIN_BYTES = re.compile(rb"[0-9eE+\-., \t\r\n]*")
#: An unknown column's name is quoted only when it looks like one (a file that is no track,
#: say /etc/passwd behind a symbolic link, is never echoed).
_NAME_LIKE = re.compile(r"[A-Za-z][A-Za-z0-9_]{0,23}")


def _field(s: str, column: str, shown: str, where: str, may_be_empty: bool = False) -> float:
    if may_be_empty and not s:
        return math.nan  # a point's column: that point was lost in this frame
    try:
        return parse_number(s, f"column {column!r}")
    except UsageError as exc:
        raise DataError(shown, where, str(exc)) from None


def _header(lines: list[tuple[int, str]], shown: str, extra: tuple[str, ...] = ()) -> list[str]:
    allowed = (*REQUIRED_COLUMNS, *OPTIONAL_COLUMNS, *extra)
    head_line, head = lines[0]
    names = [c.strip().strip('"') for c in head.split(",")]
    where = f"line {head_line}"
    if all(is_number(c) for c in names):
        raise DataError(
            shown,
            where,
            f"no header; expected a first line naming the columns (required {','.join(REQUIRED_COLUMNS)}), got numbers",
        )
    if not any(name in allowed for name in names):
        raise DataError(
            shown,
            where,
            f"not the header of a track (it names none of the columns {','.join(allowed)}); is this the right file?",
        )
    for k, name in enumerate(names, start=1):
        if name not in allowed and name[-2:] in ("_x", "_y") and _NAME_LIKE.fullmatch(name):
            raise DataError(shown, where, f"column {name!r} names a point {name[:-2]!r} that [points] does not declare")
        if name not in allowed:
            said = repr(name) if _NAME_LIKE.fullmatch(name) else f"#{k} (not shown: it does not look like a name)"
            raise DataError(shown, where, f"unknown column {said}; allowed columns: {','.join(allowed)}")
        if names.count(name) > 1:
            raise DataError(shown, where, f"column {name!r} appears twice")
    for name in REQUIRED_COLUMNS:
        if name not in names:
            raise DataError(shown, where, f"missing column {name!r}; required columns: {','.join(REQUIRED_COLUMNS)}")
    return names


def _rows(
    lines: list[tuple[int, str]], names: list[str], shown: str, plain: bool, extra: tuple[str, ...] = ()
) -> list[list[float]]:
    rows: list[list[float]] = []
    it = names.index("t")
    prev_t = ""
    for number, line in lines:
        fields = [f.strip() for f in line.split(",")]
        where = f"line {number}"
        if len(fields) != len(names):
            raise DataError(
                shown,
                where,
                f"expected {len(names)} comma-separated fields ({','.join(names)}), got {len(fields)}",
            )
        try:
            values = [float(f) for f in fields] if plain else None
        except ValueError:
            values = None
        if values is None or not all(map(math.isfinite, values)):
            values = [_field(f, col, shown, where, col in extra) for f, col in zip(fields, names, strict=True)]
        if rows and values[it] <= rows[-1][it]:
            found = f"duplicate time {prev_t}" if values[it] == rows[-1][it] else f"{fields[it]} after {prev_t}"
            raise DataError(shown, where, f"column 't' must be strictly increasing ({found})")
        if "speed" in names and values[names.index("speed")] < 0:
            raise DataError(
                shown,
                where,
                f"column 'speed' must be >= 0 (a resultant speed), got {fields[names.index('speed')]}",
            )
        prev_t = fields[it]
        rows.append(values)
    return rows


def _fail(shown: str):
    return lambda message: DataError(shown, "", message)


def _read_bytes(path: Path, shown: str) -> bytes:
    """The bytes of a track file: a regular file (a FIFO would hang, a device never end), bounded in size and rows."""
    try:
        found = os.stat(path)  # a symbolic link into the data set is followed: it is the user's
    except FileNotFoundError:
        raise DataError(shown, "", "not found; expected a CSV file relative to the manifest folder") from None
    except OSError as exc:
        raise DataError(shown, "", f"cannot be read ({exc.strerror})") from None
    if not stat.S_ISREG(found.st_mode):
        raise DataError(shown, "", f"is {kind(found.st_mode)}, not a file; expected a CSV file")
    limits.FILE_BYTES.check(found.st_size, "", f"to read whole ({limits.size(found.st_size)})", _fail(shown))
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | os.O_CLOEXEC)
        with os.fdopen(fd, "rb") as fh:
            if not stat.S_ISREG(os.fstat(fh.fileno()).st_mode):  # replaced since the stat
                raise DataError(shown, "", "is not a regular file; expected a CSV file")
            data = fh.read(found.st_size + 1)
    except OSError as exc:
        raise DataError(shown, "", f"cannot be read ({exc.strerror})") from None
    lines = max(data.count(b"\n"), data.count(b"\r"))  # CRLF, LF or a lone CR per line
    limits.check_rows(lines, "", _fail(shown))
    return data


def read_text(path: Path, shown: str) -> str:
    """The text of a data set's CSV: a regular file within werofi_cg.limits' bounds, UTF-8 (a BOM dropped)."""
    try:
        return _read_bytes(path, shown).decode("utf-8-sig")  # -sig: spreadsheets write a BOM
    except UnicodeDecodeError:
        raise DataError(shown, "", "expected a UTF-8 text file") from None


def read_csv(path: Path, shown: str, extra: tuple[str, ...] = ()) -> tuple[dict[str, np.ndarray], str]:
    """One experiment's columns by name, and the ``lines a-b`` span that messages cite.

    ``shown`` is the file's name in messages. Refuses what is not a regular file, a file
    over the size and row bounds of werofi_cg.limits (before reading it), malformed files,
    numbers in any but plain ASCII notation (numbers.py) and fewer than MIN_SAMPLES rows;
    the plausibility of the track is ``check_track``'s job. ``extra``: further allowed columns
    whose empty cells read as NaN (points.py's ``<point>_x, <point>_y``).
    """
    data = _read_bytes(path, shown)
    try:
        text = data.decode("utf-8-sig")  # -sig: spreadsheets write a BOM
    except UnicodeDecodeError:
        raise DataError(shown, "", "expected a UTF-8 text file") from None
    lines = [(n, s) for n, s in enumerate(text.splitlines(), start=1) if s.strip()]
    if not lines:
        raise DataError(shown, "line 1", "empty file; expected a header line t,x,y,...")
    names = _header(lines, shown, extra)
    body = data[data.find(b"\n") + 1 :] if b"\n" in data else b""
    rows = _rows(lines[1:], names, shown, plain=_PLAIN_BYTES.fullmatch(body) is not None, extra=extra)
    span = f"lines {lines[1][0]}-{lines[-1][0]}" if len(rows) > 1 else f"line {lines[0][0]}"
    if len(rows) < 2:
        raise DataError(shown, span, f"expected at least 2 data rows, got {len(rows)}")
    if len(rows) < MIN_SAMPLES:
        raise DataError(
            shown,
            span,
            f"expected at least {MIN_SAMPLES} data rows (the speed estimator's shortest window), got {len(rows)}",
        )
    data = np.array(rows)
    return {name: data[:, i] for i, name in enumerate(names)}, span


def check_clock(t: np.ndarray, shown: str, span: str, sample_rate_hz: float | None) -> list[str]:
    """Refuse times in another unit or clock; warn when the spacing contradicts sample_rate_hz.

    The record's duration (last t - first t) is checked against MODEL.md Sec. 9 (refused
    above 3600 s, warned outside 10-60 s) before the clock, so that a long record is
    not mistaken for a clock time. Rule: times are seconds since the CPG started, so (1) a median step above
    MAX_MEDIAN_STEP_S (1 s) is milliseconds (or worse); (2) any |t| above MAX_TIME_S
    (the accepted run length, 3600 s) is a clock time such as Unix epoch seconds;
    (3) with ``sample_rate_hz`` given, a median step more than 10x off 1/rate is a
    unit slip (refused) and more than 5% off a wrong rate (warned; the times count).
    """

    def fail(expected: str) -> DataError:
        return DataError(shown, span, expected)

    step = float(np.median(np.diff(t)))
    if step > MAX_MEDIAN_STEP_S:
        raise DataError(
            shown,
            span,
            f"column 't' steps by a median {step:g} s, which looks like milliseconds; expected seconds",
        )
    said = ranges.check("duration", float(t[-1] - t[0]), "the track's duration (last t - first t)", fail)
    warnings = [f"{shown}: {said}"] if said else []
    first, last = float(t[0]), float(t[-1])
    worst = first if abs(first) >= abs(last) else last
    if abs(worst) > MAX_TIME_S:
        raise DataError(
            shown,
            span,
            f"column 't' reaches {worst:.6g} s, which looks like a clock or epoch time; expected seconds "
            f"since the CPG started (|t| <= {MAX_TIME_S:g} s): subtract the start time",
        )
    if sample_rate_hz is None:
        return warnings
    ratio = step * sample_rate_hz
    if not 0.1 <= ratio <= 10.0:
        unit = "milliseconds" if ratio > 10 else "a different unit"
        raise DataError(
            shown,
            span,
            f"column 't' steps by a median {step:g} s but sample_rate_hz = {sample_rate_hz:g} means "
            f"{1 / sample_rate_hz:g} s; looks like {unit}; expected seconds",
        )
    if abs(ratio - 1.0) > 0.05:
        warnings.append(
            f"{shown}: column 't' steps by a median {step:g} s ({1 / step:.4g} Hz), not the "
            f"{sample_rate_hz:g} Hz of sample_rate_hz; the times are used"
        )
    return warnings


def check_track(c: dict[str, np.ndarray], shown: str, span: str, frequency_hz: float) -> list[str]:
    """Plausibility of a whole track (units, length); returns warnings for a track that never moves."""
    t, x, y = c["t"], c["x"], c["y"]
    beats = (t[-1] - t[0]) * frequency_hz
    if beats < MIN_TAIL_BEATS:
        raise DataError(
            shown,
            span,
            f"{t[-1] - t[0]:g} s at frequency_hz = {frequency_hz:g} is "
            f"{beats:.3g} tail beats; expected at least {MIN_TAIL_BEATS:g}",
        )
    for name, v in (("x", x), ("y", y)):
        spread = float(v.max() - v.min())
        if spread > MAX_SPREAD_M:
            raise DataError(
                shown, span, f"column {name!r} spans {spread:g}, which looks like millimetres; expected metres"
            )
    step_speed = float(np.median(np.hypot(np.diff(x), np.diff(y)) / np.diff(t)))
    if step_speed > MAX_MEDIAN_SPEED:
        raise DataError(
            shown,
            span,
            f"columns 'x','y' move a median {step_speed:g} per second, which looks like millimetres; expected metres",
        )
    if "speed" in c:
        median = float(np.median(c["speed"]))
        if median > MAX_MEDIAN_SPEED:
            raise DataError(
                shown,
                span,
                f"column 'speed' has median {median:g}, which looks like millimetres per second; expected m/s",
            )
    if "speed" in c and not np.any(c["speed"]):
        raise DataError(
            shown,
            span,
            "column 'speed' is 0 in every row: nothing to compare with (the error is relative to the mean speed); "
            "drop the column to have the speed estimated from x, y",
        )
    moved = math.hypot(float(np.ptp(x)), float(np.ptp(y)))
    if moved == 0.0:
        raise DataError(shown, span, "x and y are the same in every row: the marker never moved; nothing to fit")
    for name in ("A1", "A2"):
        if name in c and (peak := float(np.max(np.abs(c[name])))) > MAX_REEL_RAD:
            raise DataError(
                shown,
                span,
                f"column {name!r} reaches {peak:g} rad, {peak / (2 * math.pi):.3g} turns of the reel; "
                f"expected a reel angle in rad (|A| <= {MAX_REEL_RAD:g})",
            )
    warnings = _glitches(c, shown)
    for name in ("A1", "A2"):
        if name in c and (peak := float(np.max(np.abs(c[name])))) > 2 * math.pi:
            warnings.append(f"{shown}: column {name!r} reaches {peak:g} rad, more than a whole turn: degrees?")
    if moved < MIN_MOVE_M:
        return warnings + [
            f"{shown}: the track never moves (x, y within {1000 * moved:.3g} mm, below {100 * MIN_MOVE_M:g} cm): "
            "a lost tracker or a tethered fish? The model swims freely"
        ]
    return warnings


def _glitches(c: dict[str, np.ndarray], shown: str) -> list[str]:
    """A warning for marker jumps no fish makes (a tracker that latched onto something else for a frame)."""
    t, x, y = c["t"], c["x"], c["y"]
    jump = np.hypot(np.diff(x), np.diff(y))
    bad = np.flatnonzero((jump > GLITCH_JUMP_M) & (jump / np.diff(t) > GLITCH_SPEED))
    if bad.size == 0:
        return []
    k = int(bad[0])
    return [
        f"{shown}: the marker jumps {jump[k]:.3g} m in {t[k + 1] - t[k]:.3g} s at t = {t[k + 1]:g} s "
        f"({jump[k] / (t[k + 1] - t[k]):.3g} m/s; {bad.size} such jump(s)): a tracking glitch? Those samples "
        "are fitted as measured"
    ]
