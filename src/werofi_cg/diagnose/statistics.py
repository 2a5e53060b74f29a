"""Statistical tests on a fit's residuals: trends over the runs, whiteness in time.

Pure numpy and scipy: no model, no CasADi.

Notation
--------
    r(t) = v_meas(t) - v_sim(t)  the speed residual [m/s]
    f                            the experiment's tail-beat (CPG) frequency [Hz]
    segment                      the samples after the start-up (t >= STARTUP_S = 3 s), cut to
                                 whole beat cycles C/f, so that every harmonic k f completes
                                 an integer number of periods (no leakage between them)
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy import stats

# The speed estimator's window (numpy/scipy only, no CasADi): its smoothing sets the decimation.
from werofi_cg.measurements.estimator import SPEED_WINDOW_S

STARTUP_S = 3.0  # s: the fish accelerates from rest; the brief's start-up cut
TREND_P = 0.01  # four variables are tested: at 0.05 a perfect model would show a "trend" one time in five
WHITE_P = 0.05
WHITENESS_TARGET_S = 0.1  # s: about 10 Hz, unless the speed estimator's window asks for more (``whiteness``)
LJUNG_BOX_LAGS = 10

# JSON field metadata (report/jsonify.py): left out when None, or when the named field is None.
OPTIONAL = {"json_omit": "none"}


def segment(t: np.ndarray, f: float) -> tuple[np.ndarray, int, int]:
    """The samples after start-up that lie in whole beat cycles.

    Returns
    -------
    mask : numpy.ndarray of bool, (n,)
    first : int
        Index of the first whole cycle (cycle c covers c/f <= t < (c+1)/f).
    cycles : int
        Number of whole cycles C (0 if none fits).
    """
    first = math.ceil(STARTUP_S * f - 1e-9)
    last = math.floor(t[-1] * f + 1e-9) - 1  # the last cycle that ends within the record
    cycles = max(last - first + 1, 0)
    mask = (t * f >= first - 1e-9) & (t * f < first + cycles - 1e-9)
    return mask, first, cycles


# ----------------------------------------------------------------------------------------- trends
@dataclass(frozen=True)
class LinearTrend:
    """Least-squares line y = intercept + slope x (``linear_trend``); None where unknown."""

    n: int  # pairs with finite x and y, the only ones used
    varied: bool  # at least two distinct x
    slope: float | None = None
    intercept: float | None = None
    se: float | None = None  # the slope's standard error
    t: float | None = None  # slope / se
    p: float | None = None  # two-sided, n - 2 degrees of freedom
    significant: bool = False  # p < TREND_P


def linear_trend(x: np.ndarray, y: np.ndarray) -> LinearTrend:
    """Least-squares line y = intercept + slope x, with the slope's standard error and t-test.

    Without variation in x, or with n < 3, the unknown entries are None and significant is
    False. x or y that are not finite (an unknown setting: amplitude under gamma) are left out.
    """
    x, y = np.asarray(x, float), np.asarray(y, float)
    known = np.isfinite(x) & np.isfinite(y)
    x, y = x[known], y[known]
    n = x.size
    varied = bool(np.unique(np.round(x, 12)).size >= 2)
    if not varied:
        return LinearTrend(n, varied)
    xm = x - x.mean()
    sxx = float(xm @ xm)
    slope = float(xm @ (y - y.mean()) / sxx)
    intercept = float(y.mean() - slope * x.mean())
    if n < 3:
        return LinearTrend(n, varied, slope, intercept)
    rss = float(np.sum((y - intercept - slope * x) ** 2))
    se = math.sqrt(rss / (n - 2) / sxx)
    t = None
    if se > 1e-12 * max(abs(slope), 1e-300):
        t = slope / se
        p = float(2 * stats.t.sf(abs(t), n - 2))
    else:  # an exact line: the slope is certain
        p = 0.0 if slope != 0 else 1.0
    return LinearTrend(n, varied, slope, intercept, se, t, p, bool(p < TREND_P))


@dataclass(frozen=True)
class HeadingCosine:
    """mean_residual = c0 + a cos(heading) + b sin(heading), F-tested (``heading_cosine``)."""

    n: int
    tested: bool = False  # n >= 4 and the headings spread enough
    amplitude: float | None = None  # hypot(a, b) [m/s]
    direction: float | None = None  # the heading where the residual is largest [rad]
    f_statistic: float | None = field(default=None, metadata={"json_key": "F"})
    p: float | None = None
    significant: bool = False  # p < TREND_P


def heading_cosine(heading: np.ndarray, mean_residual: np.ndarray) -> HeadingCosine:
    """Fit mean_residual = c0 + a cos(heading) + b sin(heading) and F-test (a, b) = 0.

    A uniform current u adds u cos(heading - direction) to the ground speed, so on straight
    runs the mean residual [m/s] follows this curve with amplitude |u|.
    """
    h, r = np.asarray(heading, float), np.asarray(mean_residual, float)
    if h.size < 4:
        return HeadingCosine(h.size)
    design = np.column_stack([np.ones_like(h), np.cos(h), np.sin(h)])
    sv = np.linalg.svd(design, compute_uv=False)
    if sv[-1] < 1e-3 * sv[0]:  # headings too alike to tell a cosine from a constant
        return HeadingCosine(h.size)
    beta, *_ = np.linalg.lstsq(design, r, rcond=None)
    rss1 = float(np.sum((r - design @ beta) ** 2))
    rss0 = float(np.sum((r - r.mean()) ** 2))
    dof = h.size - 3
    fval = None
    if rss1 <= 1e-30 * max(rss0, 1e-300):
        p = 0.0 if rss0 > 0 else 1.0
    else:
        fval = (rss0 - rss1) / 2 / (rss1 / dof)
        p = float(stats.f.sf(fval, 2, dof))
    amplitude, direction = float(math.hypot(beta[1], beta[2])), float(math.atan2(beta[2], beta[1]))
    return HeadingCosine(h.size, True, amplitude, direction, fval, p, bool(p < TREND_P))


# ----------------------------------------------------------------------------------------- whiteness
def ljung_box(x: np.ndarray, lags: int) -> tuple[float, float, np.ndarray]:
    """Ljung-Box statistic Q = n (n + 2) sum_k rho_k^2 / (n - k), k = 1..lags, and its chi2 p.

    Returns
    -------
    Q : float
    p : float
        chi2(lags) survival function at Q: the chance of a Q this large if x is white.
    acf : numpy.ndarray, (lags,)
        The autocorrelations rho_1 .. rho_lags about the mean.
    """
    x = np.asarray(x, float) - np.mean(x)
    n = x.size
    c0 = float(x @ x)
    if c0 <= 0:
        return 0.0, 1.0, np.zeros(lags)
    acf = np.array([float(x[:-k] @ x[k:]) / c0 for k in range(1, lags + 1)])
    q = float(n * (n + 2) * np.sum(acf**2 / (n - np.arange(1, lags + 1))))
    return q, float(stats.chi2.sf(q, lags)), acf


@dataclass(frozen=True, eq=False)
class Whiteness:
    """One experiment's Ljung-Box test (``whiteness``); a skipped test has ``skipped`` and maybe n."""

    name: str
    step_s: float | None = field(default=None, metadata=OPTIONAL)  # spacing of the tested samples [s]
    skipped: str | None = field(default=None, metadata=OPTIONAL)
    n: int | None = field(default=None, metadata=OPTIONAL)
    lags: int | None = field(default=None, metadata=OPTIONAL)
    statistic: float | None = field(default=None, metadata=OPTIONAL)  # Q
    p: float | None = field(default=None, metadata=OPTIONAL)
    white: bool | None = field(default=None, metadata=OPTIONAL)  # p > WHITE_P
    acf: np.ndarray | None = field(default=None, metadata=OPTIONAL)


def whiteness(t: np.ndarray, r: np.ndarray, f: float, step_s: float | None = None, *, name: str = "") -> Whiteness:
    """Ljung-Box test that the residual after start-up is white, on a decimated residual.

    What is tested: H0 "the residual samples, taken step_s apart, are uncorrelated at
    lags 1..h (h = min(10, n / 5))". Rejected (p <= WHITE_P) when the residual has
    structure in time: a periodic error, a slow drift, anything the model does
    systematically wrong; a constant offset alone is not detected (it is in the excess).

    Why decimate, and by how much: measurement noise reaches the speed through the
    estimator's Savitzky-Golay derivative (estimator.py), whose 0.3 s window correlates
    neighbouring samples of pure noise. Samples 0.1 s (10 Hz) apart are still correlated,
    rho = -0.41 at 50 Hz, enough to reject a perfect model; samples one whole window apart
    share no position sample, so their noise is independent. The default step is
    therefore the larger of WHITENESS_TARGET_S and one estimator window plus a sample
    (0.32 s at 50 Hz). A measured speed column without that smoothing passes as well.

    Parameters
    ----------
    step_s : float, optional
        Sample spacing of the tested series [s]; default as above.
    name : str
        The experiment's name, carried into the result.
    """
    mask, _, cycles = segment(t, f)
    if cycles < 1:
        mask = t >= STARTUP_S
    ts, rs = t[mask], r[mask]
    if ts.size < 2:
        return Whiteness(name, skipped=f"no samples after the {STARTUP_S:g} s start-up")
    h = float(np.median(np.diff(ts)))
    if step_s is None:
        every = max(round(WHITENESS_TARGET_S / h), round(SPEED_WINDOW_S / h) + 1, 1)
    else:
        every = max(round(step_s / h), 1)
    x = rs[::every]
    lags = min(LJUNG_BOX_LAGS, x.size // 5)
    if x.size < 10 or lags < 1:
        return Whiteness(name, skipped=f"only {x.size} samples {every * h:.2f} s apart after the start-up", n=x.size)
    q, p, acf = ljung_box(x, lags)
    return Whiteness(name, every * h, None, x.size, lags, q, p, bool(p > WHITE_P), acf)


__all__ = [
    "STARTUP_S",
    "TREND_P",
    "WHITE_P",
    "HeadingCosine",
    "LinearTrend",
    "Whiteness",
    "heading_cosine",
    "linear_trend",
    "ljung_box",
    "segment",
    "whiteness",
]
