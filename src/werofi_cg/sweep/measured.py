"""The measured points of Fig. 7: each experiment's steady speed, from its track.

Measured runs are short (10-60 s, MODEL.md Sec. 9) and the fish has not always
settled, so the measured steady speed is the mean resultant speed over the whole
tail-beat cycles of the second half of the run after the CPG start: long enough to
average the ripple and the camera noise, late enough to leave out the start-up.
The speed is the track's own ``speed`` column when it has one, else the project's
estimator (DATA.md), as everywhere else.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from werofi_cg.measurements.dataset import Experiment, load_dataset
from werofi_cg.measurements.estimator import estimate_speed
from werofi_cg.model import ranges


@dataclass(frozen=True)
class MeasuredPoint:
    """One experiment's gait and measured steady speed."""

    name: str
    f: float
    a: float
    b: float
    U: float  # noqa: N815 - the paper's symbol
    Sw: float  # noqa: N815


def frequency_of(exp: Experiment) -> float:
    """The swing frequency the experiment ran at (a CPG override of nu_1 wins, as in the simulation)."""
    return float(exp.cpg.get("nu1", exp.frequency_hz))


def steady_of(exp: Experiment) -> float:
    """Mean measured speed over the whole cycles in the second half of the run (NaN when there are none)."""
    t = np.asarray(exp.t, dtype=float)
    v = exp.speed if exp.speed is not None else estimate_speed(t, exp.x, exp.y)
    period = 1.0 / frequency_of(exp)
    start = max(exp.t0_s, t[0]) + (t[-1] - max(exp.t0_s, t[0])) / 2
    n = int(math.floor((t[-1] - start) / period + 1e-9))
    if n < 1:
        return math.nan
    edges = start + period * np.array([0, n])
    cum = np.concatenate([[0.0], np.cumsum(np.diff(t) * (v[1:] + v[:-1]) / 2)])
    lo, hi = np.interp(edges, t, cum)
    return float((hi - lo) / (n * period))


def amplitude_of(exp: Experiment) -> float:
    """The experiment's tail-tip amplitude, or the one its CPG amplitude gamma_1 stands for."""
    if exp.amplitude_m is not None:
        return float(exp.amplitude_m)
    return ranges.equivalent_amplitude(exp.gamma[0], 0)


def measured_points(path: str | Path, body_length: float) -> list[MeasuredPoint]:
    """Every experiment of the data set at ``path`` (identify and validate roles) as a measured point."""
    data = load_dataset(path, require_identify=False)
    out = []
    for exp in data.experiments:
        u = steady_of(exp)
        f = frequency_of(exp)
        out.append(MeasuredPoint(exp.name, f, amplitude_of(exp), float(exp.bias_rad), u, u / (f * body_length)))
    return out


__all__ = ["MeasuredPoint", "measured_points", "steady_of"]
