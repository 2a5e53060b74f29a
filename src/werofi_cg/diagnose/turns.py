"""Turns: turning radius and mean heading rate, measured against simulated.

The radius comes from a geometric least-squares circle fit to the beat-averaged marker
track after start-up; the mean heading rate from the total direction change of the
beat-averaged track velocity. Relative error = (sim - meas) / meas.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy import optimize
from scipy.ndimage import uniform_filter1d

from werofi_cg.diagnose.residuals import ExperimentResidual
from werofi_cg.diagnose.statistics import OPTIONAL, STARTUP_S

TURN_AGREE_PERCENT = 5.0
BIAS_EPS = 1e-9  # rad: below this a run counts as straight

MEASURED = {"json_omit": "radius_meas_m"}  # present together with the radius (report/jsonify.py)


def fit_circle(x: np.ndarray, y: np.ndarray) -> tuple[float, float, float]:
    """Centre and radius of the circle nearest to the points (geometric least squares).

    The algebraic (Kasa) fit starts the geometric one; it alone is biased short on arcs.

    Returns
    -------
    xc, yc, radius : float
    """
    design = np.column_stack([x, y, np.ones_like(x)])
    (d, e, g), *_ = np.linalg.lstsq(design, -(x**2 + y**2), rcond=None)
    xc, yc = -d / 2, -e / 2
    r0 = math.sqrt(max(xc**2 + yc**2 - g, 1e-12))

    def dist(c: np.ndarray) -> np.ndarray:
        return np.hypot(x - c[0], y - c[1]) - c[2]

    sol = optimize.least_squares(dist, np.array([xc, yc, r0]), method="lm")
    xc, yc, rad = sol.x
    return float(xc), float(yc), float(abs(rad))


def _beat_average(t: np.ndarray, a: np.ndarray, f: float) -> tuple[np.ndarray, slice]:
    """Moving average over one beat period (removes the head's yaw wiggle), and its valid part."""
    h = float(np.median(np.diff(t)))
    w = max(int(round(1 / (f * h))), 1)
    half = w // 2
    return uniform_filter1d(a, w, mode="nearest"), slice(half, a.size - half if a.size - half > half else None)


@dataclass(frozen=True)
class _Track:
    radius_m: float
    center: tuple[float, float]
    heading_rate: float  # rad/s
    swept_rad: float


def _track(t: np.ndarray, x: np.ndarray, y: np.ndarray, f: float) -> _Track | None:
    xs, valid = _beat_average(t, x, f)
    ys, _ = _beat_average(t, y, f)
    ts, xs, ys = t[valid], xs[valid], ys[valid]
    if ts.size < 5:
        return None
    xc, yc, rad = fit_circle(xs, ys)
    psi = np.unwrap(np.arctan2(np.gradient(ys, ts), np.gradient(xs, ts)))
    # Mean heading rate: the total direction change over the time; ends matter less than a slope fit's.
    return _Track(rad, (xc, yc), float((psi[-1] - psi[0]) / (ts[-1] - ts[0])), float(psi[-1] - psi[0]))


def _rel(sim: float, meas: float) -> float | None:
    if abs(meas) < 1e-12:
        return None
    return 100 * (sim - meas) / meas


@dataclass(frozen=True)
class Turn:
    """One turn's radius and heading rate, measured against simulated (``turn``); or ``skipped``."""

    name: str
    bias_rad: float
    radius_meas_m: float | None = field(default=None, metadata=OPTIONAL)
    radius_sim_m: float | None = field(default=None, metadata=MEASURED)
    radius_error_percent: float | None = field(default=None, metadata=MEASURED)  # None if no measured radius
    heading_rate_meas: float | None = field(default=None, metadata=MEASURED)  # rad/s
    heading_rate_sim: float | None = field(default=None, metadata=MEASURED)
    heading_rate_error_percent: float | None = field(default=None, metadata=MEASURED)
    heading_rate_sim_body: float | None = field(default=None, metadata=MEASURED)  # from theta_sim: a check
    swept_meas_rad: float | None = field(default=None, metadata=MEASURED)
    center_meas: tuple[float, float] | None = field(default=None, metadata=MEASURED)
    center_sim: tuple[float, float] | None = field(default=None, metadata=MEASURED)
    skipped: str | None = field(default=None, metadata=OPTIONAL)


def turn(rec: ExperimentResidual) -> Turn:
    """Turning radius and mean heading rate, measured against simulated (module docstring)."""
    t, f = rec.t, rec.frequency_hz
    mask = t >= STARTUP_S
    enough = mask.sum() >= 5
    meas = _track(t[mask], rec.x[mask], rec.y[mask], f) if enough else None
    sim = _track(t[mask], rec.x_sim[mask], rec.y_sim[mask], f) if enough else None
    if meas is None or sim is None:
        return Turn(rec.name, rec.bias_rad, skipped=f"too few samples after the {STARTUP_S:g} s start-up")
    tt, th = t[mask], rec.theta_sim[mask]
    return Turn(
        rec.name,
        rec.bias_rad,
        radius_meas_m=meas.radius_m,
        radius_sim_m=sim.radius_m,
        radius_error_percent=_rel(sim.radius_m, meas.radius_m),
        heading_rate_meas=meas.heading_rate,
        heading_rate_sim=sim.heading_rate,
        heading_rate_error_percent=_rel(sim.heading_rate, meas.heading_rate),
        heading_rate_sim_body=float((th[-1] - th[0]) / (tt[-1] - tt[0])),
        swept_meas_rad=meas.swept_rad,
        center_meas=meas.center,
        center_sim=sim.center,
    )


__all__ = ["BIAS_EPS", "TURN_AGREE_PERCENT", "Turn", "fit_circle", "turn"]
