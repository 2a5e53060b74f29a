"""Where the model fails: every test on a fit's residuals, composed into one ``FailureAnalysis``.

Pure data in, typed results out: no model, no CasADi, no text (report/sentences.py says
in words what an analysis shows; report/jsonify.py writes it as JSON).

Tests (``analyse``)
-------------------
error table      excess = error - noise floor per experiment and overall; above the floor
                 (floor.py: by more than max(0.25 points, 5% of the floor)) the model misses
                 something.
trends           the excess against frequency, amplitude, bias and heading over all runs:
                 least-squares slope, its standard error, t = slope / SE and the two-sided
                 t-test p (n - 2 degrees of freedom); significant when p < TREND_P. The
                 excess, not the error, because the noise floor itself falls with speed
                 and so with frequency. On the straight runs the signed mean residual is
                 also fitted by c0 + a cos(heading) + b sin(heading) (F-test), the shape a
                 uniform water current gives: the ground speed gains the current's
                 component along the heading, and a linear slope in heading can miss it.
phase average    r over the segment, its per-cycle mean removed, averaged in PHASE_BINS bins
                 of phase; its rms against a sign-flip test over the cycles (tailbeat.py).
harmonics        the residual's components at k f, k = 1..6, against the noise at nearby
                 non-harmonic frequencies (tailbeat.py); over the experiments, Fisher's
                 method combines the p.
whiteness        Ljung-Box test on the decimated residual (statistics.py); over experiments
                 the statistics add up.
turns            (bias != 0) turning radius and mean heading rate against simulated (turns.py).
at bound         the parameters the fit left on a bound, listed.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from scipy import stats

from werofi_cg.diagnose.floor import above_floor
from werofi_cg.diagnose.residuals import ExperimentResidual, check_records
from werofi_cg.diagnose.statistics import (
    OPTIONAL,
    STARTUP_S,
    TREND_P,
    WHITE_P,
    HeadingCosine,
    LinearTrend,
    Whiteness,
    heading_cosine,
    linear_trend,
    whiteness,
)
from werofi_cg.diagnose.tailbeat import HARMONIC_ORDERS, HARMONIC_P, Harmonics, PhaseAverage, harmonics, phase_average
from werofi_cg.diagnose.turns import BIAS_EPS, TURN_AGREE_PERCENT, Turn, turn
from werofi_cg.measurements.estimator import trapezoid_weights

# The settings the excess is tested against: key, label, unit.
VARIABLES = {
    "frequency_hz": ("frequency", "Hz"),
    "amplitude_m": ("amplitude", "m"),
    "bias_rad": ("bias", "rad"),
    "heading0_rad": ("heading", "rad"),
}
HARMONIC_ODD = (
    "Odd harmonics of the speed (f, 3f, 5f) mean a left-right asymmetry: a symmetric fish's speed "
    "oscillates at even harmonics (2f, 4f, 6f) only."
)
HARMONIC_EVEN = (
    "A residual at an even harmonic means the simulated speed ripple differs from the measured one in size or phase."
)
HARMONIC_NOTE = f"{HARMONIC_ODD} {HARMONIC_EVEN}"
WHITENESS_TEST = "Ljung-Box: H0 the decimated residual after start-up is uncorrelated at lags 1..h"


@dataclass(frozen=True)
class Overall:
    error_percent: float  # the fit's, over the identification runs
    noise_floor_percent: float
    excess_points: float
    misses_something: bool  # floor.above_floor


@dataclass(frozen=True)
class ErrorRow:
    """One row of the error table."""

    name: str
    role: str
    frequency_hz: float
    amplitude_m: float | None  # None: unknown
    bias_rad: float
    heading0_rad: float
    error_percent: float
    noise_floor_percent: float
    excess_points: float
    mean_residual: float  # time-weighted mean of r [m/s]
    rms_residual: float | None  # after start-up [m/s]
    rms_noise: float | None  # rms speed noise after start-up [m/s]
    rms_ratio: float | None
    gaps: tuple[tuple[float, float], ...] | None = field(default=None, metadata=OPTIONAL)  # None: no gaps


@dataclass(frozen=True, kw_only=True)
class Trends:
    """The excess against each setting (``VARIABLES``), and the heading cosine on straight runs."""

    response: str = "excess_points"  # what the trends are of
    threshold_p: float = TREND_P
    frequency_hz: LinearTrend
    amplitude_m: LinearTrend
    bias_rad: LinearTrend
    heading0_rad: LinearTrend
    heading_cosine: HeadingCosine

    def variables(self) -> dict[str, LinearTrend]:
        """The linear trends by setting key, in ``VARIABLES`` order."""
        return {key: getattr(self, key) for key in VARIABLES}


@dataclass(frozen=True)
class CombinedHarmonic:
    """One order k over the experiments: Fisher's method on their p."""

    k: int
    n: int  # experiments with a p at this order
    n_significant: int
    max_z: float | None
    fisher: float | None  # -2 sum ln p
    p: float | None
    significant: bool  # p < HARMONIC_P


@dataclass(frozen=True)
class HarmonicsSummary:
    orders: tuple[int, ...]
    threshold_p: float
    note: str
    experiments: tuple[Harmonics, ...]
    overall: tuple[CombinedHarmonic, ...]


@dataclass(frozen=True)
class CombinedWhiteness:
    """The Ljung-Box statistics of the tested experiments added up."""

    n: int  # experiments tested
    statistic: float
    lags: int
    p: float | None
    white: bool  # p > WHITE_P
    n_not_white: int


@dataclass(frozen=True)
class WhitenessSummary:
    test: str
    threshold_p: float
    experiments: tuple[Whiteness, ...]
    combined: CombinedWhiteness


@dataclass(frozen=True)
class FailureAnalysis:
    """Everything ``analyse`` found; ``flags`` names the tests that point at something missed."""

    startup_s: float
    overall: Overall
    experiments: tuple[ErrorRow, ...]
    trends: Trends
    phase_average: tuple[PhaseAverage, ...]
    harmonics: HarmonicsSummary
    whiteness: WhitenessSummary
    turns: tuple[Turn, ...]
    at_bound: tuple[str, ...]
    flags: tuple[str, ...]


def _error_row(rec: ExperimentResidual) -> ErrorRow:
    t, r = rec.t, rec.residual
    w = trapezoid_weights(t)
    after = t >= STARTUP_S
    rms = float(np.sqrt(np.mean(r[after] ** 2))) if after.any() else None
    noise = float(np.sqrt(np.mean(rec.speed_noise[after] ** 2))) if after.any() else None
    return ErrorRow(
        rec.name,
        rec.role,
        rec.frequency_hz,
        rec.amplitude_m,
        rec.bias_rad,
        rec.heading0_rad,
        rec.error_percent,
        rec.noise_floor_percent,
        rec.error_percent - rec.noise_floor_percent,
        float(np.sum(w * r) / np.sum(w)),
        rms,
        noise,
        rms / noise if rms is not None and noise else None,
        rec.gaps or None,
    )


def _trends(rows: Sequence[ErrorRow]) -> Trends:
    excess = np.array([e.excess_points for e in rows])

    def setting(key: str) -> np.ndarray:
        return np.array([np.nan if getattr(e, key) is None else getattr(e, key) for e in rows], dtype=float)

    straight = [e for e in rows if abs(e.bias_rad) <= BIAS_EPS]
    cosine = heading_cosine(np.array([e.heading0_rad for e in straight]), np.array([e.mean_residual for e in straight]))
    return Trends(**{key: linear_trend(setting(key), excess) for key in VARIABLES}, heading_cosine=cosine)


def _combine_harmonics(harm: Sequence[Harmonics]) -> tuple[CombinedHarmonic, ...]:
    out = []
    for k in HARMONIC_ORDERS:
        entries = [o for h in harm for o in h.orders if o.k == k and o.p is not None]
        if not entries:
            out.append(CombinedHarmonic(k, 0, 0, None, None, None, False))
            continue
        # Fisher's method: -2 sum ln p ~ chi2(2 M) for M independent experiments under noise alone.
        fisher = float(-2 * np.sum(np.log(np.maximum([o.p for o in entries], 1e-300))))
        p = float(stats.chi2.sf(fisher, 2 * len(entries)))
        out.append(
            CombinedHarmonic(
                k,
                len(entries),
                sum(o.significant for o in entries),
                max(o.z for o in entries),
                fisher,
                p,
                bool(p < HARMONIC_P),
            )
        )
    return tuple(out)


def _combine_whiteness(white: Sequence[Whiteness]) -> CombinedWhiteness:
    tested = [w for w in white if w.p is not None]
    q, lags = sum(w.statistic for w in tested), sum(w.lags for w in tested)
    p_all = float(stats.chi2.sf(q, lags)) if tested else None
    white_all = bool(p_all is not None and p_all > WHITE_P)
    return CombinedWhiteness(len(tested), q, lags, p_all, white_all, sum(not w.white for w in tested))


def _flags(a: FailureAnalysis) -> tuple[str, ...]:
    """The tests that point at something the model misses."""
    out = []
    if a.overall.misses_something:
        out.append("error")
    if any(tr.significant for tr in a.trends.variables().values()) or a.trends.heading_cosine.significant:
        out.append("trend")
    if any(o.significant for o in a.harmonics.overall):
        out.append("harmonics")
    if any(p.significant for p in a.phase_average):
        out.append("phase")
    c = a.whiteness.combined
    if c.n and not c.white:
        out.append("whiteness")
    if any(abs(tr.radius_error_percent or 0) > TURN_AGREE_PERCENT for tr in a.turns):
        out.append("turns")
    return tuple(out)


def analyse(
    records: Sequence[ExperimentResidual | Mapping[str, Any]],
    at_bound: Sequence[str],
    error_percent: float,
    noise_floor_percent: float,
    *,
    whiteness_step_s: float | None = None,
) -> FailureAnalysis:
    """Run every test of the module docstring on a fit's experiment records.

    Parameters
    ----------
    records : list of ExperimentResidual (or mappings with its field names)
        One per experiment.
    at_bound : list of str
        Parameters the fit left on a bound.
    error_percent, noise_floor_percent : float
        The fit's overall error and noise floor (identification runs), in percent.
    whiteness_step_s : float, optional
        Spacing of the residual samples in the whiteness test (statistics.whiteness).

    Raises
    ------
    ValueError
        If a record is incomplete or inconsistent (residuals.check_records).
    """
    recs = check_records(records)
    rows = tuple(_error_row(rec) for rec in recs)
    phase = tuple(phase_average(r.t, r.residual, r.frequency_hz, name=r.name) for r in recs)
    harm = tuple(harmonics(r.t, r.residual, r.frequency_hz, name=r.name) for r in recs)
    white = tuple(whiteness(r.t, r.residual, r.frequency_hz, whiteness_step_s, name=r.name) for r in recs)
    err, floor = float(error_percent), float(noise_floor_percent)
    a = FailureAnalysis(
        startup_s=STARTUP_S,
        overall=Overall(err, floor, err - floor, above_floor(err, floor)),
        experiments=rows,
        trends=_trends(rows),
        phase_average=phase,
        harmonics=HarmonicsSummary(HARMONIC_ORDERS, HARMONIC_P, HARMONIC_NOTE, harm, _combine_harmonics(harm)),
        whiteness=WhitenessSummary(WHITENESS_TEST, WHITE_P, white, _combine_whiteness(white)),
        turns=tuple(turn(r) for r in recs if abs(r.bias_rad) > BIAS_EPS),
        at_bound=tuple(str(n) for n in at_bound),
        flags=(),
    )
    return replace(a, flags=_flags(a))


__all__ = [
    "HARMONIC_EVEN",
    "HARMONIC_NOTE",
    "HARMONIC_ODD",
    "VARIABLES",
    "CombinedHarmonic",
    "CombinedWhiteness",
    "ErrorRow",
    "FailureAnalysis",
    "HarmonicsSummary",
    "Overall",
    "Trends",
    "WhitenessSummary",
    "analyse",
]
