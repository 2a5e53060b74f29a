"""One experiment's residual as a fit leaves it: the input of the failure analysis.

``ExperimentResidual`` holds the measured and simulated speed and track of one experiment
with its settings; constructing one validates it (``check``). ``check_records`` also takes
mappings with the same keys (a record read from JSON, or built by hand in a test) and
names the record and key of whatever is wrong.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

ARRAYS = ("t", "v_meas", "v_sim", "x", "y", "x_sim", "y_sim", "theta_sim", "speed_noise")
SCALARS = ("frequency_hz", "amplitude_m", "bias_rad", "heading0_rad", "error_percent", "noise_floor_percent")
ROLES = ("identify", "validate")


@dataclass(frozen=True, eq=False)
class ExperimentResidual:
    """One experiment's measured and simulated motion (arrays of n samples, n >= 5).

    ``t`` is the time since the CPG started [s]: a mapping's optional ``t0_s`` is subtracted
    (``check_records``). ``amplitude_m`` is None when unknown (the CPG set by gamma, DATA.md).
    ``gaps`` are (start, end) times of gaps in the track [s], if the data set names them.
    """

    name: str
    role: str  # 'identify' | 'validate'
    frequency_hz: float
    amplitude_m: float | None
    bias_rad: float
    heading0_rad: float
    error_percent: float  # as in fit.json (MODEL.md Sec. 5)
    noise_floor_percent: float
    t: np.ndarray = field(repr=False)  # sample times since the CPG started [s]
    v_meas: np.ndarray = field(repr=False)  # measured resultant speed [m/s]
    v_sim: np.ndarray = field(repr=False)  # simulated resultant speed [m/s]
    x: np.ndarray = field(repr=False)  # measured marker track [m]
    y: np.ndarray = field(repr=False)
    x_sim: np.ndarray = field(repr=False)  # simulated marker track [m]
    y_sim: np.ndarray = field(repr=False)
    theta_sim: np.ndarray = field(repr=False)  # simulated head heading Theta [rad]
    speed_noise: np.ndarray = field(repr=False)  # std of the measurement noise on the speed [m/s]
    gaps: tuple[tuple[float, float], ...] = ()

    def __post_init__(self) -> None:
        check(self)

    @property
    def residual(self) -> np.ndarray:
        """r = v_meas - v_sim [m/s]."""
        return self.v_meas - self.v_sim


def check(rec: ExperimentResidual) -> None:
    """Normalise ``rec`` in place (floats, float arrays, unknown amplitude as None) and validate it.

    Raises
    ------
    ValueError
        Naming the record and field: arrays of unequal length, fewer than 5 samples, values
        that are not finite, times not strictly increasing, a bad role or a frequency that
        is not positive.
    """
    name = rec.name
    put = object.__setattr__  # frozen: this is the one place that sets the normalised values
    if rec.role not in ROLES:
        raise ValueError(f"failure: record {name}: role {rec.role!r}, expected 'identify' or 'validate'")
    for key in SCALARS:
        value = getattr(rec, key)
        value = float("nan") if value is None else float(value)
        if key == "amplitude_m":
            put(rec, key, value if math.isfinite(value) else None)
        elif not math.isfinite(value):
            raise ValueError(f"failure: record {name}: {key} is not finite")
        else:
            put(rec, key, value)
    if rec.frequency_hz <= 0:
        raise ValueError(f"failure: record {name}: frequency_hz must be positive")
    n = None
    for key in ARRAYS:
        a = np.asarray(getattr(rec, key), dtype=float).ravel()
        n = a.size if n is None else n
        if a.size != n:
            raise ValueError(f"failure: record {name}: {key} has {a.size} samples, t has {n}")
        if not np.all(np.isfinite(a)):
            raise ValueError(f"failure: record {name}: {key} has values that are not finite")
        put(rec, key, a)
    if n < 5:
        raise ValueError(f"failure: record {name}: need at least 5 samples, got {n}")
    if np.any(np.diff(rec.t) <= 0):
        raise ValueError(f"failure: record {name}: t must be strictly increasing")
    put(rec, "gaps", tuple((float(a), float(b)) for a, b in rec.gaps))


def from_mapping(rec: Mapping[str, Any], k: int = 0) -> ExperimentResidual:
    """An ``ExperimentResidual`` from a mapping with the field names as keys.

    Optional keys: ``gaps``, and ``t0_s``, the CPG start in the clock of ``t`` and ``gaps``.
    """
    name = str(rec.get("name", f"#{k}"))
    missing = [key for key in ("name", "role", *SCALARS, *ARRAYS) if key not in rec]
    if missing:
        raise ValueError(f"failure: record {name}: missing {', '.join(missing)}")
    names = {f.name for f in dataclasses.fields(ExperimentResidual)}
    values = {key: rec[key] for key in names if key in rec} | {"name": name}
    t0 = float(rec.get("t0_s", 0.0))  # t and gaps become times since the CPG started
    values["t"] = np.asarray(rec["t"], dtype=float).ravel() - t0
    values["gaps"] = tuple((a - t0, b - t0) for a, b in rec.get("gaps", ()))
    return ExperimentResidual(**values)


def check_records(records: Sequence[ExperimentResidual | Mapping[str, Any]]) -> list[ExperimentResidual]:
    """The records as validated ``ExperimentResidual``s (mappings converted by ``from_mapping``).

    Raises
    ------
    ValueError
        No records, a name used twice, or what ``check`` and ``from_mapping`` refuse.
    """
    if not records:
        raise ValueError("failure: no experiment records")
    out, names = [], set()
    for k, rec in enumerate(records):
        new = rec if isinstance(rec, ExperimentResidual) else from_mapping(rec, k)
        if new.name in names:
            raise ValueError(f"failure: record {new.name}: name used twice")
        names.add(new.name)
        out.append(new)
    return out


__all__ = ["ARRAYS", "SCALARS", "ExperimentResidual", "check", "check_records", "from_mapping"]
