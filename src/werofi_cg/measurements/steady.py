"""Steady-gait tables (docs/data.md, Steady-gait tables): one settled gait per row, no time series.

A manifest names them in ``[[steady]]`` entries (``file``, relative to the manifest, and
``role``); a ``role`` column overrides the entry's per row, and an empty cell keeps it (then
the entry's, then ``[defaults]``'s). Columns:

    required  frequency_hz, amplitude_m, bias_rad, speed_mps, speed_sd_mps
    optional  swimming_number, radius_m, P1_mean_w, P2_mean_w, P1_ptp_w, P2_ptp_w, role, source

``speed_sd_mps`` is the standard uncertainty of the row's cycle-mean speed: without it there is
no honest interval, so it is required and must be > 0. Cells are plain ASCII decimal or
scientific numbers (``0.085``, ``5e-3``); ``source`` is free text, quoted when it holds a comma.
Comment lines are refused: where a number comes from belongs in ``source``.

The same gait (f, a, b) in two rows, of one table or of two, is a repeated measurement when
the speeds agree within their expanded uncertainty (E_n <= 1: |U1 - U2| <= 2 sqrt(sd1^2 + sd2^2),
the coverage factor 2 of metrology's comparisons): kept, with a warning, since both rows then
enter a fit. Beyond it the two cannot both be right, and the table is refused.
"""

from __future__ import annotations

import csv
import functools
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from werofi_cg.errors import UsageError
from werofi_cg.measurements.errors import DataError
from werofi_cg.measurements.manifest import ROLES, describe
from werofi_cg.measurements.tracks import read_text
from werofi_cg.model import build, ranges
from werofi_cg.numbers import parse_number

REQUIRED = ("frequency_hz", "amplitude_m", "bias_rad", "speed_mps", "speed_sd_mps")
OPTIONAL_NUMBERS = ("swimming_number", "radius_m", "P1_mean_w", "P2_mean_w", "P1_ptp_w", "P2_ptp_w")
COLUMNS = (*REQUIRED, *OPTIONAL_NUMBERS, "role", "source")
ENTRY_KEYS = ("file", "role")
#: The ``[defaults]`` CPG settings a table's rows share (docs/data.md); nu, gamma and b are the row's gait.
CONTROLLER_KEYS = ("delta12", "delta21", "mu12", "mu21", "alpha")
#: Two results of one gait conflict beyond this many combined standard uncertainties (E_n > 1).
COVERAGE = 2.0
#: A given swimming number further than this (relative) from speed / (f L) is warned about.
SW_TOLERANCE = 0.05
MAX_SPEED_MPS = 10.0  # ~20x the fastest swim the paper reports: above it, mm/s
MAX_POWER_W = 1000.0  # a hobby servo draws tens of watts: above it, mW
MAX_SOURCE_LENGTH = 1000
#: Plain decimal or scientific notation, ASCII only; ``float`` would also read 0_1, nan, inf, Unicode digits.
_PAIRS = (("P1_mean_w", "P2_mean_w"), ("P1_ptp_w", "P2_ptp_w"))


@dataclass(frozen=True, kw_only=True)
class SteadyRow:
    """One settled gait as measured. Units SI; optional columns None where not given.

    ``file`` and ``line`` say where it was read, for messages and reports.
    """

    file: str
    line: int
    frequency_hz: float
    amplitude_m: float
    bias_rad: float
    speed_mps: float
    speed_sd_mps: float
    role: str
    swimming_number: float | None = None
    radius_m: float | None = None
    P1_mean_w: float | None = None  # noqa: N815 - the column's name
    P2_mean_w: float | None = None  # noqa: N815
    P1_ptp_w: float | None = None  # noqa: N815
    P2_ptp_w: float | None = None  # noqa: N815
    source: str = ""

    @property
    def gait(self) -> tuple[float, float, float]:
        """(frequency [Hz], amplitude [m], bias [rad])."""
        return self.frequency_hz, self.amplitude_m, self.bias_rad


@dataclass(frozen=True, kw_only=True)
class SteadyTable:
    """One ``[[steady]]`` table: its rows in file order and the settings they share.

    ``marker`` and ``cpg`` are the data set's ``[defaults]`` (the head CM and Table I
    where it gives none): a table's rows carry no marker or CPG settings of their own.
    """

    file: Path
    shown: str
    role: str | None
    rows: tuple[SteadyRow, ...]
    marker: tuple[float, float]
    cpg: dict[str, float] = field(default_factory=dict)
    warnings: tuple[str, ...] = ()


@functools.cache
def body_length() -> float:
    """The body length L of Sw = U / (f L) [m], from the manifest (no compiled library needed)."""
    return float(build.manifest()["chain"]["body_length"])


def _cell(text: str, column: str, shown: str, where: str) -> float | None:
    if not text.strip():
        return None
    try:
        return parse_number(text, f"column {column!r}")  # plain ASCII notation, finite (werofi_cg.numbers)
    except UsageError as exc:
        raise DataError(shown, where, str(exc)) from None


def _header(names: list[str], shown: str, where: str) -> list[str]:
    names = [n.strip() for n in names]
    for name in names:
        if name not in COLUMNS:
            raise DataError(shown, where, f"unknown column {name!r}; allowed columns: {','.join(COLUMNS)}")
        if names.count(name) > 1:
            raise DataError(shown, where, f"column {name!r} appears twice")
    for name in REQUIRED:
        if name not in names:
            hint = " (the standard uncertainty of the steady speed, > 0)" if name == "speed_sd_mps" else ""
            raise DataError(shown, where, f"missing column {name!r}{hint}; required columns: {','.join(REQUIRED)}")
    return names


def _check_row(values: dict[str, Any], shown: str, where: str) -> list[str]:
    """Units and ranges of one row's numbers (docs/model.md, Ranges); returns its warnings."""

    def refuse(expected: str) -> DataError:
        return DataError(shown, where, expected)

    def fail(column: str) -> ranges.Fail:
        return lambda expected: DataError(shown, where, f"column {column!r}: {expected}")

    for column in REQUIRED:
        if values[column] is None:
            raise DataError(shown, where, f"column {column!r} is empty; every row needs it")
    said: list[str | None] = [
        ranges.check(key, values[column], f"column {column!r}", refuse)
        for key, column in (("frequency", "frequency_hz"), ("amplitude", "amplitude_m"), ("bias", "bias_rad"))
    ]
    u, sd = values["speed_mps"], values["speed_sd_mps"]
    if not u > 0:
        raise fail("speed_mps")(f"expected a settled speed > 0 m/s, got {u:g}")
    if u > MAX_SPEED_MPS:
        raise fail("speed_mps")(f"{u:g} looks like millimetres per second; expected m/s")
    if not sd > 0:
        raise fail("speed_sd_mps")(f"expected the speed's standard uncertainty > 0 m/s, got {sd:g}")
    if sd >= 0.5 * u:
        said.append(f"column 'speed_sd_mps' = {sd:g} m/s is half the speed or more: the row hardly constrains a fit")
    for column in ("swimming_number", "radius_m"):
        if values[column] is not None and not values[column] > 0:
            raise fail(column)(f"expected a number > 0, got {values[column]:g}")
    sw = values["swimming_number"]
    if sw is not None:
        implied = u / (values["frequency_hz"] * body_length())
        if abs(sw - implied) > SW_TOLERANCE * implied:
            said.append(
                f"column 'swimming_number' = {sw:g} but speed_mps / (f L) = {implied:.4g} "
                f"with L = {body_length():g} m; the speed is what a fit uses"
            )
    if values["radius_m"] is not None and values["bias_rad"] == 0:
        said.append(
            "column 'radius_m' given for a straight gait (bias_rad = 0): the model's straight gait does not turn"
        )
    for pair in _PAIRS:
        given = [c for c in pair if values[c] is not None]
        if len(given) == 1:
            other = pair[1] if given[0] == pair[0] else pair[0]
            raise DataError(shown, where, f"column {given[0]!r} without {other!r}; expected both servos or neither")
    for column in ("P1_mean_w", "P2_mean_w", "P1_ptp_w", "P2_ptp_w"):
        value = values[column]
        if value is not None and abs(value) > MAX_POWER_W:
            raise fail(column)(f"{value:g} looks like milliwatts; expected W")
        if value is not None and column.endswith("ptp_w") and value < 0:
            raise fail(column)(f"a peak-to-peak power is >= 0, got {value:g}")
    return [f"{shown} {where}: {w}" for w in said if w]


def _role(cell: str, fallback: str | None, shown: str, where: str) -> str:
    role = cell.strip() or fallback
    if role is None:
        raise DataError(
            shown, where, "no role: give the [[steady]] entry a role or fill the 'role' column (identify or validate)"
        )
    if role not in ROLES:
        raise DataError(shown, where, f'column \'role\' must be "identify" or "validate", got {role!r}')
    return role


def read_steady(path: Path, shown: str, role: str | None) -> tuple[tuple[SteadyRow, ...], list[str]]:
    """The rows of one steady table and its warnings; ``role`` is the entry's (or [defaults]') role.

    Raises
    ------
    DataError
        One line naming the file, the line and the column.
    """
    text = read_text(path, shown)  # a regular file, bounded, UTF-8 (tracks.py)
    lines = [(n, s) for n, s in enumerate(text.splitlines(), start=1) if s.strip()]
    if not lines:
        raise DataError(shown, "line 1", f"empty file; expected a header line {','.join(REQUIRED)},...")
    rows: list[SteadyRow] = []
    warnings: list[str] = []
    names: list[str] | None = None
    for number, line in lines:
        where = f"line {number}"
        if line.lstrip().startswith("#"):
            raise DataError(
                shown, where, "comment lines are not part of the format; say where a number comes from in 'source'"
            )
        try:
            (fields,) = list(csv.reader([line], strict=True, skipinitialspace=True))
        except (csv.Error, ValueError) as exc:
            raise DataError(shown, where, f'expected comma-separated fields, text quoted with " ({exc})') from None
        if names is None:
            names = _header(fields, shown, where)
            continue
        if len(fields) != len(names):
            raise DataError(
                shown, where, f"expected {len(names)} comma-separated fields ({','.join(names)}), got {len(fields)}"
            )
        cells = dict(zip(names, fields, strict=True))
        values = {c: _cell(cells.get(c, ""), c, shown, where) for c in (*REQUIRED, *OPTIONAL_NUMBERS)}
        warnings += _check_row(values, shown, where)
        source = cells.get("source", "").strip()
        if len(source) > MAX_SOURCE_LENGTH:
            raise DataError(shown, where, f"column 'source' has {len(source)} characters; at most {MAX_SOURCE_LENGTH}")
        row_role = _role(cells.get("role", ""), role, shown, where)
        rows.append(SteadyRow(file=shown, line=number, role=row_role, source=source, **values))
    if not rows:
        raise DataError(shown, f"line {lines[0][0]}", "a header but no rows; expected one row per settled gait")
    return tuple(rows), warnings


def repeated_gaits(rows: list[SteadyRow]) -> list[str]:
    """Warnings for gaits given twice with agreeing speeds; DataError when they disagree (module docstring)."""
    warnings = []
    seen: dict[tuple[float, float, float], SteadyRow] = {}
    for row in rows:
        first = seen.setdefault(row.gait, row)
        if first is row:
            continue
        here, there = f"{row.file} line {row.line}", f"{first.file} line {first.line}"
        gait = f"{row.frequency_hz:g} Hz, {row.amplitude_m:g} m, {row.bias_rad:g} rad"
        combined = math.hypot(row.speed_sd_mps, first.speed_sd_mps)
        gap = abs(row.speed_mps - first.speed_mps)
        if gap > COVERAGE * combined:
            raise DataError(
                row.file,
                f"line {row.line}",
                f"the gait {gait} is also at {there} with speed {first.speed_mps:g} m/s, not {row.speed_mps:g}: "
                f"{gap / combined:.2g} combined standard uncertainties apart (more than {COVERAGE:g}); "
                "expected one value per gait or repeats that agree",
            )
        same = (row.speed_mps, row.speed_sd_mps) == (first.speed_mps, first.speed_sd_mps)
        kind = "the same values" if same else "speeds that agree within their uncertainties"
        note = "; a copy? It counts twice in a fit" if same else "; both rows enter a fit as repeated measurements"
        if row.role != first.role:
            note += f" (roles {first.role} and {row.role}: the held-out row is not held out)"
        warnings.append(f"{here}: the gait {gait} is also at {there}, with {kind}{note}")
    return warnings


def load_steady(
    entries: Any, root: Path, manifest: str, defaults: dict[str, Any], marker: tuple[float, float]
) -> tuple[tuple[SteadyTable, ...], list[str]]:
    """The manifest's ``[[steady]]`` tables, read and checked, and every warning about them.

    ``defaults`` is the parsed ``[defaults]`` (its role and CPG settings apply), ``marker``
    the data set's tracked point.
    """
    if entries is None:
        return (), []
    if not isinstance(entries, list) or not entries or not all(isinstance(e, dict) for e in entries):
        raise DataError(manifest, "key 'steady'", f"expected one or more [[steady]] tables, got {describe(entries)}")
    tables: list[SteadyTable] = []
    warnings: list[str] = []
    files: dict[Path, int] = {}
    # The controller's settings apply; the gait's own (nu, gamma, b) are each row's columns.
    cpg = {k: defaults[k] for k in CONTROLLER_KEYS if k in defaults}
    for number, entry in enumerate(entries, start=1):
        label = f"[[steady]] #{number}"
        for key in entry:
            if key not in ENTRY_KEYS:
                raise DataError(manifest, f"{label} key {key!r}", f"unknown key; allowed keys: {', '.join(ENTRY_KEYS)}")
        name = entry.get("file")
        if not isinstance(name, str) or not name.strip():
            raise DataError(
                manifest, f"{label} key 'file'", f"expected the table's CSV file name, got {describe(name)}"
            )
        role = entry.get("role", defaults.get("role"))
        if "role" in entry and entry["role"] not in ROLES:
            raise DataError(
                manifest, f"{label} key 'role'", f'expected "identify" or "validate", got {describe(entry["role"])}'
            )
        path = root / name
        if not os.path.lexists(path):  # a folder or FIFO there is read_text's to name
            raise DataError(
                manifest,
                f"{label} key 'file'",
                f"{name!r} not found; expected a CSV file relative to the manifest folder",
            )
        if path.resolve() in files:
            raise DataError(
                manifest,
                f"{label} key 'file'",
                f"{name!r} is already [[steady]] #{files[path.resolve()]}; expected each table once",
            )
        files[path.resolve()] = number
        rows, said = read_steady(path, name, role)
        tables.append(
            SteadyTable(file=path, shown=name, role=role, rows=rows, marker=marker, cpg=cpg, warnings=tuple(said))
        )
        warnings += said
    warnings += repeated_gaits([r for t in tables for r in t.rows])
    return tuple(tables), warnings


__all__ = ["COLUMNS", "OPTIONAL_NUMBERS", "REQUIRED", "SteadyRow", "SteadyTable", "load_steady", "read_steady"]
