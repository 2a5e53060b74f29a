"""The ``dataset.toml`` half of DATA.md: keys, value types, and reading the TOML.

Every check names the manifest and the key (``[[experiment]] #2 (turn) key 'gamma'``)
in a one-line :class:`DataError`. Range checks against MODEL.md Sec. 9 happen once
the experiment's keys are merged with ``[defaults]`` (``dataset.py``).
"""

from __future__ import annotations

import math
import os
import re
import stat
import tomllib
from collections.abc import Callable
from pathlib import Path
from typing import Any

from werofi_cg import limits
from werofi_cg.measurements.errors import DataError
from werofi_cg.measurements.sources import SOURCE_KEYS, SOURCE_PARSERS
from werofi_cg.model.ranges import RANGES
from werofi_cg.outputs.files import kind

MANIFEST = "dataset.toml"
ROLES = ("identify", "validate")
CPG_KEYS = (
    "delta12",
    "delta21",
    "mu12",
    "mu21",
    "alpha",
    "nu1",
    "nu2",
    "gamma1",
    "gamma2",
    "b1",
    "b2",
)
TOP_KEYS = ("name", "defaults", "experiment", "steady", "fixed", "fixed_reason", "points", "calibration")
#: Top-level keys that are tables of their own, each read by its module (dataset, steady, fixed, points, calibration).
TABLE_KEYS = ("defaults", "experiment", "steady", "fixed", "fixed_reason", "points", "calibration")
EXPERIMENT_KEYS = (
    "name",
    "file",
    "role",
    "frequency_hz",
    "amplitude_m",
    "gamma",
    "bias_rad",
    "marker",
    "heading0_rad",
    "t0_s",
    "sample_rate_hz",
    *CPG_KEYS,
    *SOURCE_KEYS,  # a tracking tool's file and the points it holds (sources.py)
)
# name and file identify one experiment, so a default for them makes no sense.
DEFAULT_KEYS = tuple(k for k in EXPERIMENT_KEYS if k not in ("name", "file"))
#: The accepted upper tail-tip amplitude (MODEL.md Sec. 9); above it a value is refused.
MAX_AMPLITUDE_M = RANGES["amplitude"].accepted[1]
#: Experiment names become output file names (experiment_<name>.png): one path component.
MAX_NAME_LENGTH = 100
#: ... and at most this many bytes in UTF-8 (100 emoji are 400): experiment_<name>.png must fit in 255.
MAX_NAME_BYTES = 200
#: A path of the manifest's ``file`` key: each part at most 255 bytes, the whole well inside PATH_MAX.
MAX_PATH_BYTES = 3000
MAX_MANIFEST_BYTES = 16 * 2**20
_UNSAFE_NAME = re.compile(r"[/\\:\x00-\x1f\x7f]")

Fail = Callable[[str], DataError]


def describe(value: Any) -> str:
    text = repr(value)
    if len(text) > 60:  # a 400-digit integer or a long string: its start is enough to recognise it
        text = (
            f"{text[:40]}... ({len(text)} characters)"
            if not isinstance(value, int)
            else f"an integer of {_digits(value)} digits"
        )
    return f"{type(value).__name__} {text}"


def _digits(value: int) -> int:
    return int(abs(value).bit_length() * math.log10(2)) + 1  # str() of a huge int may itself be refused


def _number(value: Any, fail: Fail, what: str = "a number") -> float:
    # TOML booleans are Python ints; true as a frequency is a typo, not 1 Hz.
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise fail(f"expected {what}, got {describe(value)}")
    if isinstance(value, int) and abs(value) > 2**1000:  # float() would overflow
        raise fail(f"expected {what}, got an integer of {_digits(value)} digits, beyond a float's range")
    if not math.isfinite(value):
        raise fail(f"expected {what} (finite), got {value!r}")
    return float(value)


def _positive(value: Any, fail: Fail) -> float:
    number = _number(value, fail, "a number > 0")
    if number <= 0:
        raise fail(f"expected a number > 0, got {value!r}")
    return number


def _amplitude(value: Any, fail: Fail) -> float:
    number = _positive(value, fail)
    # Only where the value in cm would be a valid amplitude; the range check says the rest.
    if number > MAX_AMPLITUDE_M and RANGES["amplitude"].accepted[0] <= number / 100 <= MAX_AMPLITUDE_M:
        raise fail(f"{value!r} m is longer than the tail; looks like centimetres; expected metres")
    return number


def _pair(value: Any, fail: Fail, positive: bool = False) -> tuple[float, float]:
    what = "a list of two numbers > 0" if positive else "a list of two numbers"

    def ok(v: Any) -> bool:
        is_number = (
            isinstance(v, int | float) and not isinstance(v, bool) and not (isinstance(v, int) and abs(v) > 2**1000)
        )
        return is_number and math.isfinite(v) and (v > 0 or not positive)

    if not (isinstance(value, list) and len(value) == 2 and all(map(ok, value))):
        raise fail(f"expected {what}, got {describe(value)}")
    return float(value[0]), float(value[1])


def _string(value: Any, fail: Fail) -> str:
    if not isinstance(value, str) or not value.strip():
        raise fail(f"expected a non-empty string, got {describe(value)}")
    return value


def _experiment_name(value: Any, fail: Fail) -> str:
    name = _string(value, fail)
    expected = (
        f"expected a name of at most {MAX_NAME_LENGTH} characters without path separators, '..' "
        "or control characters (it becomes part of output file names)"
    )
    if len(name) > MAX_NAME_LENGTH:
        raise fail(f"{len(name)} characters; {expected}")
    if len(name.encode("utf-8", "surrogatepass")) > MAX_NAME_BYTES:
        raise fail(
            f"{len(name.encode('utf-8', 'surrogatepass'))} bytes in UTF-8 (a file name holds at most 255); {expected}"
        )
    if _UNSAFE_NAME.search(name) or ".." in name or name.strip() != name or name in (".",):
        raise fail(f"{name!r} is not safe as a file name; {expected}")
    return name


def _file(value: Any, fail: Fail) -> str:
    path = _string(value, fail)
    expected = "expected a CSV file's path relative to the manifest folder"
    if "\0" in path:
        raise fail(f"holds a NUL character; {expected}")
    if Path(path).is_absolute():
        raise fail(f"an absolute path; {expected}")
    parts = path.encode("utf-8", "surrogatepass").split(b"/")
    if len(parts[0]) + sum(len(p) + 1 for p in parts[1:]) > MAX_PATH_BYTES or max(map(len, parts)) > 255:
        raise fail(f"a path too long for the file system (at most 255 bytes per name); {expected}")
    return path


def _role(value: Any, fail: Fail) -> str:
    if value not in ROLES:
        raise fail(f'expected "identify" or "validate", got {describe(value)}')
    return value


PARSERS: dict[str, Callable[[Any, Fail], Any]] = {
    "name": _string,
    "file": _file,
    "role": _role,
    "frequency_hz": _positive,
    "amplitude_m": _amplitude,
    "gamma": lambda v, fail: _pair(v, fail, positive=True),
    "bias_rad": _number,
    "marker": _pair,
    "heading0_rad": _number,
    "t0_s": _number,
    "sample_rate_hz": _positive,
    **{k: _number for k in CPG_KEYS},
    **SOURCE_PARSERS,
}
EXPERIMENT_PARSERS = {**PARSERS, "name": _experiment_name}


def failer(manifest: str, label: str, key: str) -> Fail:
    """A DataError builder for ``key`` of the table ``label`` ("" for the top level)."""
    where = f"{label} key {key!r}" if label else f"key {key!r}"
    return lambda expected: DataError(manifest, where, expected)


def parse_table(
    table: Any,
    allowed: tuple[str, ...],
    manifest: str,
    label: str,
    parsers: dict[str, Callable[[Any, Fail], Any]] = PARSERS,
) -> dict[str, Any]:
    """Check one TOML table's keys and value types; ``label`` prefixes the key."""
    for key in table:
        if key not in allowed:
            raise failer(manifest, label, key)(f"unknown key; allowed keys: {', '.join(allowed)}")
    parsed = {key: parsers[key](value, failer(manifest, label, key)) for key, value in table.items()}
    if "amplitude_m" in parsed and "gamma" in parsed:
        raise failer(manifest, label, "gamma")("both 'amplitude_m' and 'gamma' given; expected one of them")
    return parsed


def read_manifest(manifest: Path, shown: str) -> dict[str, Any]:
    """The TOML document of ``manifest`` (``shown`` names it in messages)."""
    try:
        mode = os.stat(manifest).st_mode
    except OSError:
        mode = None
    if mode is None or stat.S_ISDIR(mode):
        raise DataError(
            shown,
            "",
            f"manifest not found; expected a folder holding {MANIFEST} or the path of a {MANIFEST} file",
        )
    if not stat.S_ISREG(mode):
        raise DataError(shown, "", f"is {kind(mode)}, not a file; expected a {MANIFEST} file")
    try:
        fd = os.open(manifest, os.O_RDONLY | os.O_NONBLOCK | os.O_CLOEXEC)
        with os.fdopen(fd, "rb") as fh:
            data = fh.read(MAX_MANIFEST_BYTES + 1)
    except OSError as exc:
        raise DataError(shown, "", f"cannot be read ({exc.strerror})") from None
    if len(data) > MAX_MANIFEST_BYTES:
        raise DataError(shown, "", f"over {MAX_MANIFEST_BYTES // 2**20} MiB; expected a manifest of a data set")
    try:
        # A BOM, as editors on Windows write one, is no part of the document (TOML itself has no rule for it).
        doc = tomllib.loads(data.decode("utf-8").removeprefix("\ufeff"))
    except tomllib.TOMLDecodeError as exc:
        # Python 3.11's TOMLDecodeError has no lineno; the position is in its text.
        found = re.search(r"line (\d+)", str(exc))
        raise DataError(shown, f"line {found[1]}" if found else "", f"expected valid TOML ({exc})") from None
    except UnicodeDecodeError:
        raise DataError(shown, "", "expected a UTF-8 text file") from None
    except RecursionError:
        raise DataError(shown, "", "nested too deeply; expected a manifest of a data set") from None
    except ValueError:  # Python refuses to read an integer of over 4300 digits
        text = data.decode("utf-8", "replace")
        found = re.search(r"\d{4300,}", text)
        line = f"line {text[: found.start()].count(chr(10)) + 1}" if found else ""
        raise DataError(shown, line, "an integer of thousands of digits; expected a number") from None
    if isinstance(doc.get("experiment"), list):
        limits.EXPERIMENTS.check(
            len(doc["experiment"]),
            "key 'experiment'",
            "(each one read and simulated)",
            lambda m: DataError(shown, "", m),
        )
    return doc


def experiment_label(number: int, table: dict[str, Any]) -> str:
    """``[[experiment]] #N (name)``, the name shortened so that a huge one cannot flood the line."""
    label = f"[[experiment]] #{number}"
    name = table.get("name")
    if isinstance(name, str):
        label += f" ({name if len(name) <= 40 else name[:37] + '...'})"
    return label
