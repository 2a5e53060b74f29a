"""The gaits a design may suggest, what the servos need for them, and their linear blocks at the fit.

The grid spans MODEL.md Sec. 9's operating range (frequency, amplitude, bias). Each gait is
swum once from rest at the fitted parameters (``simulate``), for the suggested duration and at
the data set's rate, with the data set's marker. From that swim come the servo measures
(werofi_cg.model.servo, over the last whole CPG cycle on the RK4 grid) and a noise-free
Experiment, whose Setup is what the fit would see of it (columns.py takes its Jacobian).

Servo limits (MODEL.md Sec. 9, assumed defaults): 1.0 N m peak torque and 12 W peak power per
servo. The model's power is mechanical power at the reel, a lower bound of the electrical power
the limit is about: a gait whose mechanical peak already exceeds the limit is refused, one below
it may still exceed it electrically (the suggestion records its peaks).

In still water the speed of a swim does not depend on its initial heading (the dynamics are
invariant under rotations of the pool), so headings are probed only when a current matters
(a candidate or a fitted parameter of ``water_current``); otherwise a suggestion's heading is
chosen afterwards to spread the runs around the circle (``spread_heading``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from werofi_cg.errors import SimulationError
from werofi_cg.identify.runs import Setup, setup, speed_noise, tolerance_step
from werofi_cg.measurements.dataset import Experiment
from werofi_cg.model import ranges
from werofi_cg.model.compiled import CompiledModel
from werofi_cg.model.simulation import simulate
from werofi_cg.model.steps import DEFAULT_TOL

#: Grid defaults within the operating range: the paper's amplitudes Amp-1..5.
FREQUENCIES = tuple(1.0 + 0.5 * k for k in range(9))  # 1 .. 5 Hz
AMPLITUDES = (0.055, 0.065, 0.07, 0.08, 0.09)
BIASES = (0.0, 0.25, 0.5)  # a turn to the right swims like the mirrored turn to the left
HEADINGS = tuple(k * math.pi / 4 for k in range(8))


@dataclass(frozen=True)
class ServoLimits:
    """Per-servo peak limits (MODEL.md Sec. 9's assumed defaults)."""

    torque_nm: float = 1.0
    power_w: float = 12.0


@dataclass(frozen=True)
class Gait:
    """One run the fish can swim: the DATA.md keys of an experiment."""

    frequency_hz: float
    amplitude_m: float
    bias_rad: float = 0.0
    heading0_rad: float = 0.0


def grid(
    frequencies: tuple[float, ...] = FREQUENCIES,
    amplitudes: tuple[float, ...] = AMPLITUDES,
    biases: tuple[float, ...] = BIASES,
    headings: tuple[float, ...] = (0.0,),
) -> list[Gait]:
    """Every combination, each checked against the operating range (never outside it)."""
    out = []
    for f in frequencies:
        for a in amplitudes:
            for b in biases:
                for h in headings:
                    for key, v in (("frequency", f), ("amplitude", a), ("bias", b)):
                        if ranges.check(key, v, f"design grid {key}") is not None:
                            raise ValueError(f"design grid: {key} {v:g} is outside the operating range")
                    out.append(Gait(float(f), float(a), float(b), float(h)))
    return out


@dataclass(frozen=True, eq=False)
class Probe:
    """One gait swum at the fit: its servo peaks and, when within the limits, its Setup."""

    gait: Gait
    peak_torque_nm: float  # max |tau| over the last CPG cycle, the larger servo
    peak_power_w: float  # max mechanical power over the last CPG cycle, the larger servo
    feasible: bool
    setup: Setup | None = None


def _experiment(gait: Gait, duration: float, rate: float, marker: tuple[float, float], params: dict) -> tuple:
    swim = simulate(
        frequency=gait.frequency_hz,
        amplitude=gait.amplitude_m,
        bias=gait.bias_rad,
        duration=duration,
        rate=rate,
        heading0=gait.heading0_rad,
        **(params | {"marker_x": marker[0], "marker_y": marker[1]}),
    )
    exp = Experiment(
        name="probe",
        file=Path("probe.csv"),
        role="identify",
        frequency_hz=gait.frequency_hz,
        amplitude_m=gait.amplitude_m,
        bias_rad=gait.bias_rad,
        marker=marker,
        heading0_rad=gait.heading0_rad,
        t=swim.t,
        x=swim.x,
        y=swim.y,
    )
    return swim, exp


def probe(
    model: CompiledModel,
    gaits: list[Gait],
    params: dict[str, float],
    duration: float,
    rate: float,
    marker: tuple[float, float],
    limits: ServoLimits,
    step: float | None = None,
    tol: float = DEFAULT_TOL,
) -> list[Probe]:
    """Swim every gait at ``params`` (noise-free, from rest); a Setup for those within the servo limits."""
    out: list[Probe] = []
    for g in gaits:
        try:
            swim, exp = _experiment(g, duration, rate, marker, params)
            m = swim.servo
        except (SimulationError, ValueError):
            out.append(Probe(g, math.nan, math.nan, False))
            continue
        cycle = (m.t >= m.cycle[0] - 1e-12) & (m.t <= m.cycle[1] + 1e-12)
        torque = float(np.max(np.abs(m.tau[cycle])))
        power = float(np.max(m.P[cycle]))
        ok = torque <= limits.torque_nm and power <= limits.power_w
        s = setup(model, exp, step or tolerance_step(model, exp, params, tol), params) if ok else None
        out.append(Probe(g, torque, power, ok, s))
    return out


def row_norm(s: Setup) -> np.ndarray:
    """|row| of the speed estimator at each sample: the speed noise per metre of position noise."""
    if s.velocity is None:
        return np.ones(s.v_meas.size)
    return np.sqrt(np.asarray(s.velocity.multiply(s.velocity).sum(axis=1)).ravel())


def position_noise_of(setups: list[Setup]) -> float:
    """The data set's position noise [m]: the median over its runs of speed_noise / |estimator row|."""
    runs = [s for s in setups if s.velocity is not None]
    values = [float(np.median(speed_noise(s) / np.maximum(row_norm(s), 1e-300))) for s in runs]
    return float(np.median(values)) if values else 0.0


def spread_heading(taken: list[float]) -> float:
    """The heading (multiple of 45 degrees) farthest from every heading already ``taken``."""
    if not taken:
        return 0.0

    def gap(h: float) -> float:
        return min(abs((h - t + math.pi) % (2 * math.pi) - math.pi) for t in taken)

    return max(HEADINGS, key=lambda h: (round(gap(h), 9), -h))
