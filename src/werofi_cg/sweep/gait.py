"""One gait of a sweep: swim from rest until the steady speed settles, and measure it.

The settle rule (which cycle's mean is the steady speed U) and the chunked integration
are ``werofi_cg.model.settle``'s, shared with the settled speed a fit compares with
steady-gait tables (``werofi_cg.model.settled``). A gait that never settles keeps its last
whole cycle's mean, marked ``settled = False``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from werofi_cg.model import servo
from werofi_cg.model.compiled import CompiledModel, compiled
from werofi_cg.model.measures import cycle_means, radius_over_cycle
from werofi_cg.model.settle import (
    CHUNK_S,
    DEFAULT_MAX_DURATION,
    DEFAULT_STEP,
    MIN_CYCLES,
    holds_at,
    integrate_until_settled,
    settled_cycle,
)
from werofi_cg.model.simulation import experiment_params, initial_state
from werofi_cg.sweep.grid import Gait

#: The servo columns (werofi_cg.model.servo): mean power and peak-to-peak power per servo, and COT.
SERVO_COLUMNS = ("P1", "P2", "PTP1", "PTP2", "COT")


@dataclass(frozen=True)
class GaitSettings:
    """Everything besides the gait that determines a row; picklable, sent to every worker."""

    params: tuple[tuple[str, float], ...] = ()  # overrides by name: the fit's, then --set
    step: float = DEFAULT_STEP
    max_duration: float = DEFAULT_MAX_DURATION
    duration: float | None = None  # a fixed duration instead of settling (benchmarks)
    model_hash: str | None = None  # the C the rows were computed with (generated/manifest.json)
    generated: str | None = None  # the model's generated folder when not the library's (--effects)


@dataclass(frozen=True)
class Row:
    """The measures of one gait (the rows file's columns, see rows.py)."""

    i: int
    f: float
    a: float
    b: float
    U: float  # noqa: N815 - the paper's symbol
    settled: bool
    Sw: float  # noqa: N815
    turning_radius: float  # m; inf for a straight gait (b = 0)
    P1: float = math.nan  # noqa: N815
    P2: float = math.nan  # noqa: N815
    PTP1: float = math.nan  # noqa: N815
    PTP2: float = math.nan  # noqa: N815
    COT: float = math.nan  # noqa: N815
    duration: float = math.nan  # simulated time up to the end of the cycle U is taken from [s]
    change: float = math.nan  # relative change between that cycle's mean and the one before
    extra: dict[str, Any] = field(default_factory=dict, compare=False, repr=False)


def check_model(settings: GaitSettings, model: CompiledModel) -> None:
    """Refuse to compute rows with another C than the sweep started with (a stale remote worker)."""
    have = model.manifest.get("c_sha256")
    if settings.model_hash is not None and have != settings.model_hash:
        raise RuntimeError(f"this worker's model (c_sha256 {have}) is not the sweep's ({settings.model_hash})")


def servo_columns(model: CompiledModel, states: np.ndarray, p: np.ndarray, t: np.ndarray, frequency: float) -> dict:
    """Per-servo mean power, peak-to-peak power [W] and COT [J/m] over the steady cycles ``states`` (at ``t``).

    werofi_cg.model.servo takes them over the last whole CPG cycle of the states given
    (MODEL.md Sec. 6), here the cycle U is taken from, on the RK4 grid (PTP on the step
    grid is the true max - min; the paper's sensors sampled at 50 Hz). NaN when the
    model has no servo function (a model generated before it, e.g. an --effects folder).
    """
    try:
        m = servo.servo_measures(model, states, p, t, frequency)
    except ValueError:
        return dict.fromkeys(SERVO_COLUMNS, math.nan)
    values = (*m.mean_power, *m.ptp_power, m.cot)
    return dict(zip(SERVO_COLUMNS, (float(v) for v in values)))


def run_gait(gait: Gait, settings: GaitSettings, model: CompiledModel | None = None) -> Row:
    """Swim ``gait`` from rest (MODEL.md Sec. 2) until it settles or the time is up; its row."""
    model = model or compiled()
    p = experiment_params(model, gait.frequency, gait.amplitude, gait.bias, **dict(settings.params))
    x0 = initial_state(model, p)
    f = float(p[model.index("nu1")])
    states, v, k = integrate_until_settled(model, p, x0, settings.step, settings.max_duration, settings.duration)
    t = settings.step * np.arange(len(v))
    means = cycle_means(t, v, f)
    if len(means) == 0:
        return Row(gait.i, gait.frequency, gait.amplitude, gait.bias, math.nan, False, math.nan, math.nan)
    settled = k is not None
    if k is None:
        k = len(means) - 1
        settled = settings.duration is not None and holds_at(means, k)
    u = float(means[k])
    change = float(abs(means[k] - means[k - 1]) / abs(means[k])) if k >= 1 else math.inf
    period = 1.0 / f
    theta = states[:, model.state_index("Theta")]
    radius = radius_over_cycle(t, theta, u, k * period, period) if gait.bias != 0 else math.inf
    steady = (t >= (k - 1) * period - 1e-12) & (t <= (k + 1) * period + 1e-12) if k >= 1 else t >= 0
    servo = servo_columns(model, states[steady], p, t[steady], f)
    return Row(
        gait.i,
        gait.frequency,
        gait.amplitude,
        gait.bias,
        u,
        bool(settled),
        u / (f * model.body_length),
        radius,
        **servo,
        duration=(k + 1) * period,
        change=change,
    )


# CHUNK_S, MIN_CYCLES, holds_at and settled_cycle are settle.py's, named here for the sweep's callers.
__all__ = ["CHUNK_S", "MIN_CYCLES", "GaitSettings", "Row", "holds_at", "run_gait", "settled_cycle"]
