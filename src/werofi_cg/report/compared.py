"""The models of a before/after comparison: a fit before, fits after, on one data set's runs.

Plain containers over fitted or evaluated ``Identification`` objects; report/comparison.py
builds them and says what they show, report/comparison_figures.py draws them.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import cached_property
from typing import TYPE_CHECKING, Any

import numpy as np

from werofi_cg.diagnose.tailbeat import PhaseAverage, phase_average

if TYPE_CHECKING:
    from werofi_cg.identify.fit import Identification


@dataclass(frozen=True, eq=False)
class Run:
    """One experiment under one model: the arrays the figures need."""

    name: str
    role: str
    frequency_hz: float
    t: np.ndarray  # since the CPG started [s]
    v_meas: np.ndarray  # [m/s]
    v_sim: np.ndarray
    noise: np.ndarray  # std of the measurement noise on the speed [m/s]
    error_percent: float
    floor_percent: float

    @property
    def residual(self) -> np.ndarray:
        return self.v_meas - self.v_sim

    @property
    def excess(self) -> float:
        return self.error_percent - self.floor_percent


def runs_of(fit: Identification) -> dict[str, Run]:
    """The experiments of a fitted or evaluated ``Identification``, in its order."""
    from werofi_cg.identify.runs import speed_noise

    out = {}
    for e in fit.experiments_:
        s = e["setup"]
        exp = s.experiment
        out[e["name"]] = Run(
            e["name"],
            e["role"],
            float(exp.frequency_hz),
            np.asarray(s.t, dtype=float) - float(exp.t0_s),
            np.asarray(s.v_meas, dtype=float),
            np.asarray(e["v_sim"], dtype=float).ravel(),
            np.asarray(speed_noise(s), dtype=float),
            float(e["error_percent"]),
            float(e["noise_floor_percent"]),
        )
    return out


@dataclass(frozen=True, eq=False)
class Compared:
    """One model of a comparison: its label (legend, axes) and its fit (an ``Identification``)."""

    label: str
    fit: Any
    delta_aic: float | None = None  # against the model before, where it is meaningful

    @cached_property
    def runs(self) -> dict[str, Run]:
        return runs_of(self.fit)

    @property
    def legend(self) -> str:
        aic = "" if self.delta_aic is None else f", Delta AIC {self.delta_aic:.0f}"
        return f"{self.label}: {self.fit.error_percent_:.2f}%{aic}"


@dataclass(frozen=True, eq=False)
class Comparison:
    """``models[0]`` before, ``models[1]`` the best fit after, then any other fits after."""

    models: tuple[Compared, ...]
    change: str  # what the fits after add, for titles: "water_current (u_cx, u_cy)"
    confirmed: bool = True  # False: a diagnosis that confirmed no effect (models[1] is the closest)
    absorbed_by: tuple[str, ...] = ()  # the parameters the ranking says absorb the effect before
    param_info: Mapping[str, Any] = field(default_factory=dict)  # model.param_info: units, bounds, defaults

    def __post_init__(self) -> None:
        if len(self.models) < 2:
            raise ValueError("comparison: need a model before and at least one after")
        names = [list(m.runs) for m in self.models]
        if any(n != names[0] for n in names):
            raise ValueError("comparison: the fits hold different experiments; compare fits of one data set")

    @property
    def before(self) -> Compared:
        return self.models[0]

    @property
    def best(self) -> Compared:
        return self.models[1]

    @property
    def worst_run(self) -> str:
        """The run the model before fits worst: the largest error above its floor."""
        return max(self.before.runs.values(), key=lambda r: r.excess).name

    @cached_property
    def phases(self) -> dict[str, tuple[PhaseAverage, PhaseAverage]]:
        """Each run's residual over the tail-beat phase, before and under the best fit after."""
        out = {}
        for name, rb in self.before.runs.items():
            ra = self.best.runs[name]
            out[name] = (
                phase_average(rb.t, rb.residual, rb.frequency_hz, name=name),
                phase_average(ra.t, ra.residual, ra.frequency_hz, name=name),
            )
        return out

    def headline(self) -> str:
        b, a = self.before.fit, self.best.fit
        what = f"With {self.change}" if self.confirmed else f"No effect confirmed; the closest, {self.change}"
        return (
            f"{what}: speed error {b.error_percent_:.2f}% → {a.error_percent_:.2f}% over the identify runs "
            f"(noise floor {b.noise_floor_percent_:.2f}%)"
        )


def parameter_names(c: Comparison) -> list[str]:
    """The parameters of the model before, then those any fit after adds."""
    names = list(c.before.fit.names_)
    for m in c.models[1:]:
        names += [n for n in m.fit.names_ if n not in names]
    return names


def interval(m: Compared, name: str) -> tuple[float, float, float] | None:
    """(value, lower, upper) of a fitted parameter's 95% interval; None where the model does not fit it."""
    if name not in m.fit.params_:
        return None
    lo, hi = m.fit.uncertainty_.ci95[name]
    return float(m.fit.params_[name]), float(lo), float(hi)


def moved(c: Comparison, name: str) -> bool:
    """The value before lies outside the interval under the best fit after, or the other way round."""
    a, b = interval(c.best, name), interval(c.before, name)
    if a is None or b is None:
        return False
    return not (a[1] <= b[0] <= a[2]) or not (b[1] <= a[0] <= b[2])


__all__ = ["Compared", "Comparison", "Run", "interval", "moved", "parameter_names", "runs_of"]
