"""Read measured swims: a ``dataset.toml`` manifest plus one CSV per experiment.

The format is the contract in ``DATA.md``. A data set holds tracks (``[[experiment]]``),
steady-gait tables (``[[steady]]``, read by ``steady.py``) or both, and may hold parameters
(``[fixed]``, ``fixed.py``). Anything that does not fit it is refused
with a :class:`DataError` naming the file, the line (CSV) or key (TOML) and what was
expected, so that a user can fix the data without reading this code. Values are
checked against the ranges of MODEL.md Sec. 9 (``werofi_cg.model.ranges``): outside
the accepted range refused, outside the operating range kept with a warning
(``Dataset.warnings``). The TOML half lives in ``manifest.py``, the CSV half in
``tracks.py``; their public names are re-exported here.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np

from werofi_cg.measurements.calibration import Calibration, parse_calibration
from werofi_cg.measurements.checks import check_power, check_settings, check_times, shared_file_warnings
from werofi_cg.measurements.errors import DataError
from werofi_cg.measurements.estimator import estimate_speed, find_gaps
from werofi_cg.measurements.fixed import Fixed, parse_fixed
from werofi_cg.measurements.manifest import (
    CPG_KEYS,
    DEFAULT_KEYS,
    EXPERIMENT_KEYS,
    EXPERIMENT_PARSERS,
    MANIFEST,
    MAX_AMPLITUDE_M,
    ROLES,
    TABLE_KEYS,
    TOP_KEYS,
    describe,
    experiment_label,
    parse_table,
    read_manifest,
)
from werofi_cg.measurements.points import parse_points
from werofi_cg.measurements.reading import Context, Reading
from werofi_cg.measurements.sources import read_source
from werofi_cg.measurements.steady import SteadyRow, SteadyTable, load_steady
from werofi_cg.measurements.tracks import (
    MAX_MEDIAN_SPEED,
    MAX_SPREAD_M,
    MIN_SAMPLES,
    MIN_TAIL_BEATS,
    OPTIONAL_COLUMNS,
    REQUIRED_COLUMNS,
    check_clock,
    check_track,
)
from werofi_cg.model import ranges
from werofi_cg.model.points import BodyPoint

#: The reference tail-tip amplitude a_ref, read from generated/manifest.json (MODEL.md Sec. 2).
DEFAULT_AMPLITUDE_M = ranges.a_ref()
DEFAULT_MARKER = (0.1315, 0.0)  # head CM r_0 in the head frame C_0 (MODEL.md Sec. 5)


@dataclass(frozen=True, eq=False, kw_only=True)
class Experiment:
    """One tracked swim and the settings it was recorded with.

    Attributes
    ----------
    name : str
        Unique within the data set; safe as part of a file name.
    file : Path
        The CSV file (manifest folder joined with the manifest's ``file``).
    role : {"identify", "validate"}
        Whether the swim enters the identification (MODEL.md Eq. 22) or is held out.
    frequency_hz : float
        Swing frequency f, i.e. nu_1 = nu_2 unless ``cpg`` overrides them.
    amplitude_m : float or None
        Tail-tip amplitude a; gamma_i = gamma_i_ref * a / a_ref (MODEL.md Sec. 2).
    gamma : tuple of float or None
        CPG amplitudes (gamma_1, gamma_2) given directly instead of ``amplitude_m``.
        Exactly one of ``amplitude_m`` and ``gamma`` is set; with neither,
        ``amplitude_m`` becomes the manifest's a_ref (0.085 m).
    bias_rad : float
        CPG offset b_1 = b_2 (the turning bias).
    marker : tuple of float
        Tracked point in the head frame C_0 [m]; default the head CM.
    heading0_rad : float
        Initial head angle Theta.
    t0_s : float
        Start of the CPG.
    sample_rate_hz : float or None
        The manifest's (informative) camera rate; the CSV times are what counts.
    cpg : dict of str to float
        Table I CPG parameters overridden by name (see ``CPG_KEYS``); an override
        takes precedence over what ``frequency_hz``, ``amplitude_m``/``gamma`` and
        ``bias_rad`` imply for that parameter.
    t, x, y : numpy.ndarray
        Sample times [s] and marker world positions [m].
    speed, A1, A2, P1, P2 : numpy.ndarray or None
        Optional columns: marker speed [m/s], reel angles [rad], servo powers [W].
    warnings : tuple of str
        Legal but suspicious settings or data found while reading (one line each).
    points : dict of str to numpy.ndarray
        World positions (n, 2) [m] of the extra points it tracks (the data set's ``[points]``),
        at the times ``t``; NaN where that point was lost.
    reading : Reading or None
        What the reader made of the file: frames in it, dropped and why (sources.py).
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
    sample_rate_hz: float | None = None
    cpg: dict[str, float] = field(default_factory=dict)
    t: np.ndarray
    x: np.ndarray
    y: np.ndarray
    speed: np.ndarray | None = None
    A1: np.ndarray | None = None
    A2: np.ndarray | None = None
    P1: np.ndarray | None = None
    P2: np.ndarray | None = None
    warnings: tuple[str, ...] = ()
    points: dict[str, np.ndarray] = field(default_factory=dict)
    reading: Reading | None = None

    def __post_init__(self) -> None:
        if self.amplitude_m is not None and self.gamma is not None:
            raise ValueError(f"experiment {self.name!r}: give amplitude_m or gamma, not both")
        if self.amplitude_m is None and self.gamma is None:
            object.__setattr__(self, "amplitude_m", ranges.a_ref())
        # A frozen record should not hide mutable arrays: keep private read-only copies.
        for col in (*REQUIRED_COLUMNS, *OPTIONAL_COLUMNS):
            value = getattr(self, col)
            if value is not None:
                arr = np.array(value, dtype=float)
                arr.setflags(write=False)
                object.__setattr__(self, col, arr)
        tracks = {name: np.array(xy, dtype=float) for name, xy in self.points.items()}
        for arr in tracks.values():
            arr.setflags(write=False)
        object.__setattr__(self, "points", tracks)

    @property
    def gaps(self) -> tuple[tuple[float, float], ...]:
        """(start, end) times [s] of gaps in ``t`` longer than the speed estimator's window."""
        return find_gaps(self.t)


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
        In manifest order; empty for a set of steady tables only.
    warnings : tuple of str
        Every experiment's warnings, the steady tables', then those about the set as a whole.
    steady : tuple of SteadyTable
        The ``[[steady]]`` tables in manifest order (steady.py); empty without any.
    fixed : Fixed
        The parameters the set holds, and why (``[fixed]``, ``fixed_reason``; fixed.py).
    points : dict of str to BodyPoint
        The ``[points]`` table: body points tracked beside the marker (points.py).
    calibration : Calibration or None
        The ``[calibration]`` of pixel tracks (calibration.py).
    """

    name: str
    root: Path
    experiments: tuple[Experiment, ...]
    warnings: tuple[str, ...] = ()
    steady: tuple[SteadyTable, ...] = ()
    fixed: Fixed = Fixed()
    points: dict[str, BodyPoint] = field(default_factory=dict)
    calibration: Calibration | None = None

    @property
    def steady_rows(self) -> tuple[SteadyRow, ...]:
        """Every steady table's rows, tables in manifest order."""
        return tuple(r for t in self.steady for r in t.rows)

    @property
    def identify(self) -> tuple[Experiment, ...]:
        """Experiments with role ``"identify"``."""
        return tuple(e for e in self.experiments if e.role == "identify")

    @property
    def validate(self) -> tuple[Experiment, ...]:
        """Experiments with role ``"validate"``."""
        return tuple(e for e in self.experiments if e.role == "validate")


def load_dataset(
    path: str | Path, require_identify: bool = True, parameters: dict[str, tuple[str, float]] | None = None
) -> Dataset:
    """Read and check a data set.

    Parameters
    ----------
    path : str or Path
        The data set folder, or its ``dataset.toml`` file.
    require_identify : bool
        Refuse a set without any ``role = "identify"`` experiment (a track: steady rows
        do not count, since the fit does not read them yet). Pass False to read
        validate-only sets (e.g. to simulate or compare them).
    parameters : dict, optional
        Name -> (group, minimum) of the model's parameters, which ``[fixed]`` may name;
        default the library model's (``fixed.library_parameters``).

    Returns
    -------
    Dataset
        Experiments in manifest order, with ``[defaults]`` applied, and the warnings.

    Raises
    ------
    DataError
        If anything does not fit DATA.md; the message names file, line or key.
    """
    path = Path(path)
    manifest_path = path / MANIFEST if path.is_dir() else path
    manifest = str(manifest_path)
    root = manifest_path.parent
    doc = read_manifest(manifest_path, manifest)
    top, defaults, tables = _top_level(doc, manifest)

    points, point_warnings = parse_points(doc.get("points"), manifest)
    calibration = parse_calibration(doc.get("calibration"), manifest)
    experiments = _experiments(tables, defaults, root, Context(manifest, points, calibration))
    marker = defaults.get("marker", DEFAULT_MARKER)
    steady, steady_warnings = load_steady(doc.get("steady"), root, manifest, defaults, marker)
    fixed = parse_fixed(doc, manifest, parameters)
    warnings = point_warnings + list(calibration.warnings if calibration else ())
    warnings += [w for e in experiments for w in e.warnings] + steady_warnings
    warnings += shared_file_warnings(experiments, manifest)
    dataset = Dataset(top["name"], root, tuple(experiments), tuple(warnings), steady, fixed, points, calibration)
    if require_identify and not dataset.identify:
        only = " (its [[steady]] tables are not read by this command)" if steady and not experiments else ""
        raise DataError(
            manifest,
            "key 'role'",
            f'no experiment has role = "identify"{only}; expected at least one to identify the parameters from',
        )
    return dataset


def _experiments(tables: list[dict], defaults: dict[str, Any], root: Path, ctx: Context) -> list[Experiment]:
    """The ``[[experiment]]`` tables as experiments, in manifest order; names must be unique."""
    manifest = ctx.manifest
    experiments: list[Experiment] = []
    seen: dict[str, int] = {}
    for number, table in enumerate(tables, start=1):
        label = experiment_label(number, table)
        own = parse_table(table, EXPERIMENT_KEYS, manifest, label, EXPERIMENT_PARSERS)
        experiment = _build_experiment(own, defaults, root, ctx, label)
        if experiment.name in seen:
            raise DataError(
                manifest,
                f"{label} key 'name'",
                f"duplicate experiment name {experiment.name!r} (also "
                f"[[experiment]] #{seen[experiment.name]}); expected unique names",
            )
        seen[experiment.name] = number
        experiments.append(experiment)
    return experiments


def _top_level(doc: dict[str, Any], manifest: str) -> tuple[dict[str, Any], dict[str, Any], list[dict]]:
    """The top-level keys, the parsed ``[defaults]`` and the raw ``[[experiment]]`` tables."""
    top = parse_table({k: v for k, v in doc.items() if k not in TABLE_KEYS}, TOP_KEYS, manifest, "")
    if "name" not in top:
        raise DataError(manifest, "key 'name'", "missing; expected the data set's name")
    raw_defaults = doc.get("defaults", {})
    if not isinstance(raw_defaults, dict):
        raise DataError(manifest, "key 'defaults'", f"expected a [defaults] table, got {describe(raw_defaults)}")
    defaults = parse_table(raw_defaults, DEFAULT_KEYS, manifest, "[defaults]")
    tables = doc.get("experiment")
    if tables is None and "steady" in doc:
        return top, defaults, []  # steady tables only (steady.py checks them)
    if not isinstance(tables, list) or not tables or not all(isinstance(e, dict) for e in tables):
        found = "none" if tables is None else describe(tables)
        raise DataError(
            manifest, "key 'experiment'", f"expected one or more [[experiment]] or [[steady]] tables, got {found}"
        )
    return top, defaults, tables


_REQUIRED_KEYS = {
    "name": "a unique name",
    "file": "the CSV file name",
    "frequency_hz": "the swing frequency in Hz",
    "role": '"identify" or "validate"',
}


def _build_experiment(
    own: dict[str, Any], defaults: dict[str, Any], root: Path, ctx: Context, label: str
) -> Experiment:
    manifest = ctx.manifest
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
    # A value's key is where the user wrote it: the experiment's table or [defaults].
    where = {k: (label if k in own else "[defaults]") for k in merged}
    warnings = check_settings(merged, where, manifest)

    csv_path = root / merged["file"]
    if not os.path.lexists(csv_path):  # anything else there is read_csv's to name (a folder, a FIFO)
        raise DataError(
            manifest,
            f"{label} key 'file'",
            f"{merged['file']!r} not found; expected a CSV file relative to the manifest folder",
        )
    shown = merged["file"]
    columns, span, points, reading, source_warnings = read_source(csv_path, shown, merged, label, ctx)
    warnings += source_warnings
    warnings += check_clock(columns["t"], shown, span, merged.get("sample_rate_hz"))
    warnings += check_track(columns, shown, span, merged["frequency_hz"])
    check_power(columns, shown, span)
    warnings += check_times(columns["t"], merged.get("t0_s", 0.0), shown, span, manifest, where)
    experiment = Experiment(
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
        sample_rate_hz=merged.get("sample_rate_hz"),
        cpg={k: merged[k] for k in CPG_KEYS if k in merged},
        points=points,
        reading=reading,
        **columns,
    )
    gaps = experiment.gaps
    if gaps:
        total = sum(b - a for a, b in gaps)
        first = ", ".join(f"{a:.3f}-{b:.3f} s" for a, b in gaps[:3]) + (" ..." if len(gaps) > 3 else "")
        warnings.append(
            f"{shown}: {len(gaps)} gap(s) in column 't' ({total:.3g} s in all: {first}); "
            "the speed comparison is split there"
        )
    object.__setattr__(experiment, "warnings", tuple(warnings))
    return experiment


__all__ = [
    "CPG_KEYS",
    "DEFAULT_AMPLITUDE_M",
    "DEFAULT_KEYS",
    "DEFAULT_MARKER",
    "EXPERIMENT_KEYS",
    "MANIFEST",
    "MAX_AMPLITUDE_M",
    "MAX_MEDIAN_SPEED",
    "MAX_SPREAD_M",
    "MIN_SAMPLES",
    "MIN_TAIL_BEATS",
    "OPTIONAL_COLUMNS",
    "REQUIRED_COLUMNS",
    "ROLES",
    "TOP_KEYS",
    "DataError",
    "Dataset",
    "Experiment",
    "Fixed",
    "SteadyRow",
    "SteadyTable",
    "estimate_speed",
    "load_dataset",
]
