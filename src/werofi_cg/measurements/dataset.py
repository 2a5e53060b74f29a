"""Read measured swims: a ``dataset.toml`` manifest plus one CSV per experiment.

The format is the contract in ``DATA.md``. Anything that does not fit it is refused
with a :class:`DataError` naming the file, the line (CSV) or key (TOML) and what was
expected, so that a user can fix the data without reading this code.
"""

from __future__ import annotations

import math
import re
import tomllib
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np

from werofi_cg.measurements.estimator import estimate_speed

MANIFEST = "dataset.toml"
DEFAULT_AMPLITUDE_M = 0.085  # the paper's tail-tip amplitude (MODEL.md Sec. 2)
DEFAULT_MARKER = (0.1315, 0.0)  # head CM r_0 in the head frame C_0 (MODEL.md Sec. 5)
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
REQUIRED_COLUMNS = ("t", "x", "y")
OPTIONAL_COLUMNS = ("speed", "A1", "A2", "P1", "P2")
TOP_KEYS = ("name", "defaults", "experiment")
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
)
# name and file identify one experiment, so a default for them makes no sense.
DEFAULT_KEYS = tuple(k for k in EXPERIMENT_KEYS if k not in ("name", "file"))

MIN_TAIL_BEATS = 2.0  # fewer cycles cannot show a settled speed to fit against
MAX_SPREAD_M = 20.0  # far larger than any pool: such numbers are millimetres
MAX_MEDIAN_SPEED = 10.0  # [m/s], ~20x the fastest swim the paper reports
MAX_AMPLITUDE_M = 0.5  # longer than the whole tail: the value must be in cm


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


@dataclass(frozen=True, eq=False, kw_only=True)
class Experiment:
    """One tracked swim and the settings it was recorded with.

    Attributes
    ----------
    name : str
        Unique within the data set.
    file : Path
        The CSV file (manifest folder joined with the manifest's ``file``).
    role : {"identify", "validate"}
        Whether the swim enters the identification (MODEL.md Eq. 22) or is held out.
    frequency_hz : float
        Swing frequency f, i.e. nu_1 = nu_2 unless ``cpg`` overrides them.
    amplitude_m : float or None
        Tail-tip amplitude a; gamma_i = gamma_i_ref * a / 0.085 m (MODEL.md Sec. 2).
    gamma : tuple of float or None
        CPG amplitudes (gamma_1, gamma_2) given directly instead of ``amplitude_m``.
        Exactly one of ``amplitude_m`` and ``gamma`` is set; with neither,
        ``amplitude_m`` becomes 0.085.
    bias_rad : float
        CPG offset b_1 = b_2 (the turning bias).
    marker : tuple of float
        Tracked point in the head frame C_0 [m]; default the head CM.
    heading0_rad : float
        Initial head angle Theta.
    t0_s : float
        Start of the CPG.
    cpg : dict of str to float
        Table I CPG parameters overridden by name (see ``CPG_KEYS``); an override
        takes precedence over what ``frequency_hz``, ``amplitude_m``/``gamma`` and
        ``bias_rad`` imply for that parameter.
    t, x, y : numpy.ndarray
        Sample times [s] and marker world positions [m].
    speed, A1, A2, P1, P2 : numpy.ndarray or None
        Optional columns: marker speed [m/s], reel angles [rad], servo powers [W].
    """

    name: str
    file: Path
    role: Literal["identify", "validate"]
    frequency_hz: float
    amplitude_m: float | None = None
    gamma: tuple[float, float] | None = None
    bias_rad: float = 0.0
    marker: tuple[float, float] = DEFAULT_MARKER
    heading0_rad: float = 0.0
    t0_s: float = 0.0
    cpg: dict[str, float] = field(default_factory=dict)
    t: np.ndarray
    x: np.ndarray
    y: np.ndarray
    speed: np.ndarray | None = None
    A1: np.ndarray | None = None
    A2: np.ndarray | None = None
    P1: np.ndarray | None = None
    P2: np.ndarray | None = None

    def __post_init__(self) -> None:
        if self.amplitude_m is not None and self.gamma is not None:
            raise ValueError(f"experiment {self.name!r}: give amplitude_m or gamma, not both")
        if self.amplitude_m is None and self.gamma is None:
            object.__setattr__(self, "amplitude_m", DEFAULT_AMPLITUDE_M)
        # A frozen record should not hide mutable arrays: keep private read-only copies.
        for col in (*REQUIRED_COLUMNS, *OPTIONAL_COLUMNS):
            value = getattr(self, col)
            if value is not None:
                arr = np.array(value, dtype=float)
                arr.setflags(write=False)
                object.__setattr__(self, col, arr)


@dataclass(frozen=True)
class Dataset:
    """A named collection of experiments read from one manifest.

    Attributes
    ----------
    name : str
        The manifest's ``name``.
    root : Path
        The folder holding the manifest.
    experiments : tuple of Experiment
        In manifest order.
    """

    name: str
    root: Path
    experiments: tuple[Experiment, ...]

    @property
    def identify(self) -> tuple[Experiment, ...]:
        """Experiments with role ``"identify"``."""
        return tuple(e for e in self.experiments if e.role == "identify")

    @property
    def validate(self) -> tuple[Experiment, ...]:
        """Experiments with role ``"validate"``."""
        return tuple(e for e in self.experiments if e.role == "validate")


# --------------------------------------------------------------------------- manifest

_Fail = Callable[[str], DataError]


def _describe(value: Any) -> str:
    return f"{type(value).__name__} {value!r}"


def _number(value: Any, fail: _Fail, what: str = "a number") -> float:
    # TOML booleans are Python ints; true as a frequency is a typo, not 1 Hz.
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise fail(f"expected {what}, got {_describe(value)}")
    if not math.isfinite(value):
        raise fail(f"expected {what} (finite), got {value!r}")
    return float(value)


def _positive(value: Any, fail: _Fail) -> float:
    number = _number(value, fail, "a number > 0")
    if number <= 0:
        raise fail(f"expected a number > 0, got {value!r}")
    return number


def _amplitude(value: Any, fail: _Fail) -> float:
    number = _positive(value, fail)
    if number > MAX_AMPLITUDE_M:
        raise fail(f"{value!r} m is longer than the tail; looks like centimetres; expected metres")
    return number


def _pair(value: Any, fail: _Fail, positive: bool = False) -> tuple[float, float]:
    what = "a list of two numbers > 0" if positive else "a list of two numbers"

    def ok(v: Any) -> bool:
        is_number = isinstance(v, int | float) and not isinstance(v, bool)
        return is_number and math.isfinite(v) and (v > 0 or not positive)

    if not (isinstance(value, list) and len(value) == 2 and all(map(ok, value))):
        raise fail(f"expected {what}, got {_describe(value)}")
    return float(value[0]), float(value[1])


def _string(value: Any, fail: _Fail) -> str:
    if not isinstance(value, str) or not value.strip():
        raise fail(f"expected a non-empty string, got {_describe(value)}")
    return value


def _role(value: Any, fail: _Fail) -> str:
    if value not in ROLES:
        raise fail(f'expected "identify" or "validate", got {_describe(value)}')
    return value


_PARSERS: dict[str, Callable[[Any, _Fail], Any]] = {
    "name": _string,
    "file": _string,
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
}


def _parse_table(table: Any, allowed: tuple[str, ...], manifest: str, label: str) -> dict[str, Any]:
    """Check one TOML table's keys and value types; ``label`` prefixes the key."""

    def failer(key: str) -> _Fail:
        where = f"{label} key {key!r}" if label else f"key {key!r}"
        return lambda expected: DataError(manifest, where, expected)

    for key in table:
        if key not in allowed:
            raise failer(key)(f"unknown key; allowed keys: {', '.join(allowed)}")
    parsed = {key: _PARSERS[key](value, failer(key)) for key, value in table.items()}
    if "amplitude_m" in parsed and "gamma" in parsed:
        raise failer("gamma")("both 'amplitude_m' and 'gamma' given; expected one of them")
    return parsed


def _read_manifest(manifest: Path, shown: str) -> dict[str, Any]:
    if not manifest.is_file():
        raise DataError(
            shown,
            "",
            f"manifest not found; expected a folder holding {MANIFEST} or the path of a {MANIFEST} file",
        )
    try:
        with manifest.open("rb") as fh:
            return tomllib.load(fh)
    except tomllib.TOMLDecodeError as exc:
        # Python 3.11's TOMLDecodeError has no lineno; the position is in its text.
        found = re.search(r"line (\d+)", str(exc))
        raise DataError(shown, f"line {found[1]}" if found else "", f"expected valid TOML ({exc})") from None
    except UnicodeDecodeError:
        raise DataError(shown, "", "expected a UTF-8 text file") from None


def load_dataset(path: str | Path, require_identify: bool = True) -> Dataset:
    """Read and check a data set.

    Parameters
    ----------
    path : str or Path
        The data set folder, or its ``dataset.toml`` file.
    require_identify : bool
        Refuse a set without any ``role = "identify"`` experiment. Pass False to read
        validate-only sets (e.g. to simulate or compare them).

    Returns
    -------
    Dataset
        Experiments in manifest order, with ``[defaults]`` applied.

    Raises
    ------
    DataError
        If anything does not fit DATA.md; the message names file, line or key.
    """
    path = Path(path)
    manifest_path = path / MANIFEST if path.is_dir() else path
    manifest = str(manifest_path)
    root = manifest_path.parent
    doc = _read_manifest(manifest_path, manifest)

    top = _parse_table(
        {k: v for k, v in doc.items() if k not in ("defaults", "experiment")},
        TOP_KEYS,
        manifest,
        "",
    )
    if "name" not in top:
        raise DataError(manifest, "key 'name'", "missing; expected the data set's name")
    raw_defaults = doc.get("defaults", {})
    if not isinstance(raw_defaults, dict):
        raise DataError(
            manifest,
            "key 'defaults'",
            f"expected a [defaults] table, got {_describe(raw_defaults)}",
        )
    defaults = _parse_table(raw_defaults, DEFAULT_KEYS, manifest, "[defaults]")
    tables = doc.get("experiment")
    if not isinstance(tables, list) or not tables or not all(isinstance(e, dict) for e in tables):
        found = "none" if tables is None else _describe(tables)
        raise DataError(
            manifest,
            "key 'experiment'",
            f"expected one or more [[experiment]] tables, got {found}",
        )

    experiments: list[Experiment] = []
    seen: dict[str, int] = {}
    for number, table in enumerate(tables, start=1):
        label = f"[[experiment]] #{number}"
        if isinstance(table.get("name"), str):
            label += f" ({table['name']})"
        own = _parse_table(table, EXPERIMENT_KEYS, manifest, label)
        experiment = _build_experiment(own, defaults, root, manifest, label)
        if experiment.name in seen:
            raise DataError(
                manifest,
                f"{label} key 'name'",
                f"duplicate experiment name {experiment.name!r} (also "
                f"[[experiment]] #{seen[experiment.name]}); expected unique names",
            )
        seen[experiment.name] = number
        experiments.append(experiment)

    dataset = Dataset(name=top["name"], root=root, experiments=tuple(experiments))
    if require_identify and not dataset.identify:
        raise DataError(
            manifest,
            "key 'role'",
            'no experiment has role = "identify"; expected at least one to identify the parameters from',
        )
    return dataset


_REQUIRED_KEYS = {
    "name": "a unique name",
    "file": "the CSV file name",
    "frequency_hz": "the swing frequency in Hz",
    "role": '"identify" or "validate"',
}


def _build_experiment(
    own: dict[str, Any], defaults: dict[str, Any], root: Path, manifest: str, label: str
) -> Experiment:
    merged = dict(defaults)
    # amplitude_m and gamma are alternatives: an experiment naming either one
    # replaces whichever of them [defaults] set.
    if "amplitude_m" in own or "gamma" in own:
        merged.pop("amplitude_m", None)
        merged.pop("gamma", None)
    merged.update(own)
    for key, expected in _REQUIRED_KEYS.items():
        if key not in merged:
            hint = "" if key in ("name", "file") else " (nor in [defaults])"
            raise DataError(manifest, f"{label} key {key!r}", f"missing{hint}; expected {expected}")

    csv_path = root / merged["file"]
    if not csv_path.is_file():
        raise DataError(
            manifest,
            f"{label} key 'file'",
            f"{merged['file']!r} not found; expected a CSV file relative to the manifest folder",
        )
    columns = _read_csv(csv_path, merged["file"], merged["frequency_hz"])
    return Experiment(
        name=merged["name"],
        file=csv_path,
        role=merged["role"],
        frequency_hz=merged["frequency_hz"],
        amplitude_m=merged.get("amplitude_m"),
        gamma=merged.get("gamma"),
        bias_rad=merged.get("bias_rad", 0.0),
        marker=merged.get("marker", DEFAULT_MARKER),
        heading0_rad=merged.get("heading0_rad", 0.0),
        t0_s=merged.get("t0_s", 0.0),
        cpg={k: merged[k] for k in CPG_KEYS if k in merged},
        **columns,
    )


# --------------------------------------------------------------------------- CSV


def _read_csv(path: Path, shown: str, frequency_hz: float) -> dict[str, np.ndarray]:
    """Read and check one experiment's CSV; ``shown`` is its name in messages."""
    allowed = (*REQUIRED_COLUMNS, *OPTIONAL_COLUMNS)
    try:
        text = path.read_text(encoding="utf-8-sig")  # -sig: spreadsheets write a BOM
    except UnicodeDecodeError:
        raise DataError(shown, "", "expected a UTF-8 text file") from None
    lines = [(n, s) for n, s in enumerate(text.splitlines(), start=1) if s.strip()]
    if not lines:
        raise DataError(shown, "line 1", "empty file; expected a header line t,x,y,...")

    head_line, head = lines[0]
    names = [c.strip().strip('"') for c in head.split(",")]
    head_fail = f"line {head_line}"
    if all(_is_float(c) for c in names):
        raise DataError(
            shown,
            head_fail,
            f"no header; expected a first line naming the columns (required {','.join(REQUIRED_COLUMNS)}), got numbers",
        )
    for name in names:
        if name not in allowed:
            raise DataError(
                shown,
                head_fail,
                f"unknown column {name!r}; allowed columns: {','.join(allowed)}",
            )
        if names.count(name) > 1:
            raise DataError(shown, head_fail, f"column {name!r} appears twice")
    for name in REQUIRED_COLUMNS:
        if name not in names:
            raise DataError(
                shown,
                head_fail,
                f"missing column {name!r}; required columns: {','.join(REQUIRED_COLUMNS)}",
            )

    rows: list[list[float]] = []
    it = names.index("t")
    prev_t = ""
    for number, line in lines[1:]:
        fields = [f.strip() for f in line.split(",")]
        where = f"line {number}"
        if len(fields) != len(names):
            raise DataError(
                shown,
                where,
                f"expected {len(names)} comma-separated fields ({','.join(names)}), got {len(fields)}",
            )
        values = [_field(s, col, shown, where) for s, col in zip(fields, names, strict=True)]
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

    span = f"lines {lines[1][0]}-{lines[-1][0]}" if len(rows) > 1 else head_fail
    if len(rows) < 2:
        raise DataError(shown, span, f"expected at least 2 data rows, got {len(rows)}")
    data = np.array(rows)
    columns = {name: data[:, i] for i, name in enumerate(names)}
    _check_track(columns, shown, span, frequency_hz)
    return columns


def _is_float(s: str) -> bool:
    try:
        float(s)
    except ValueError:
        return False
    return True


def _field(s: str, column: str, shown: str, where: str) -> float:
    try:
        value = float(s)
    except ValueError:
        raise DataError(shown, where, f"column {column!r} must be a number, got {s!r}") from None
    if not math.isfinite(value):
        raise DataError(shown, where, f"column {column!r} must be a finite number, got {s!r}")
    return value


def _check_track(c: dict[str, np.ndarray], shown: str, span: str, frequency_hz: float) -> None:
    """Plausibility checks on a whole track (units, length)."""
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
                shown,
                span,
                f"column {name!r} spans {spread:g}, which looks like millimetres; expected metres",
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


__all__ = ["DataError", "Dataset", "Experiment", "estimate_speed", "load_dataset"]
