"""Where the model fails: tests on a fit's residuals whose results a person can read.

Pure data in, numbers and sentences out: no model, no CasADi. The input is one record per
experiment (a dict), as a fit produces it (fit.py, report.py):

    name, role ('identify' | 'validate'), frequency_hz, amplitude_m, bias_rad, heading0_rad,
                                 (amplitude_m may be NaN or None: unknown when gamma sets the CPG)
    t (n,)                       sample times since the CPG started [s] (optional t0_s is subtracted)
    v_meas, v_sim (n,)           measured and simulated resultant speed [m/s]
    x, y, x_sim, y_sim (n,)      measured and simulated marker track [m]
    theta_sim (n,)               simulated head heading Theta [rad]
    error_percent, noise_floor_percent   as in fit.json (MODEL.md Sec. 5, uncertainty.py)
    speed_noise (n,)             std of the measurement noise on the speed at each sample [m/s]

Notation
--------
    r(t) = v_meas(t) - v_sim(t)  the speed residual [m/s]
    f                            the experiment's tail-beat (CPG) frequency [Hz]
    phase                        frac(t f), 0 at the CPG start
    excess                       error_percent - noise_floor_percent [percentage points]
    segment                      the samples after the start-up (t >= STARTUP_S = 3 s), cut to
                                 whole beat cycles C/f, so that every harmonic k f completes
                                 an integer number of periods (no leakage between them)

Tests (``analyse``)
-------------------
error table      excess per experiment and overall; above EXCESS_POINTS the model misses something.
trends           the excess against frequency, amplitude, bias and heading over all runs:
                 least-squares slope, its standard error, t = slope / SE and the two-sided
                 t-test p (n - 2 degrees of freedom); significant when p < TREND_P. The
                 excess, not the error, because the noise floor itself falls with speed
                 and so with frequency. On the straight runs the signed mean residual is
                 also fitted by c0 + a cos(heading) + b sin(heading) (F-test), the shape a
                 uniform water current gives: the ground speed gains the current's
                 component along the heading, and a linear slope in heading can miss it.
phase average    r over the segment, its per-cycle mean removed (slow settling is no
                 tail-beat effect), averaged in PHASE_BINS bins of phase; its rms against
                 a sign-flip test over the cycles (``phase_average``): noise level, ratio
                 and p; significant when p < PHASE_P.
harmonics        least-squares fit of [1, t, cos 2 pi nu t, sin 2 pi nu t] to r on the
                 segment at nu = k f, k = 1..6; amplitude A = hypot(a, b). The noise level
                 sigma is the rms coefficient at the NOISE_BINS nearest non-harmonic grid
                 frequencies m / T (T = C / f, m not a multiple of C), so coloured noise
                 (the speed estimator's smoothing) is measured where it acts. z = A / sigma;
                 under noise alone z^2 / 2 ~ F(2, 2 NOISE_BINS), which gives p; significant
                 when p < HARMONIC_P. Over the experiments, Fisher's method combines the p.
whiteness        Ljung-Box test of H0 "the residual's autocorrelations at lags 1..h are all
                 zero" on the segment's residual, decimated (see ``whiteness``); h = min(10,
                 n / 5); white when p > WHITE_P. Over experiments the statistics add up.
turns            (bias != 0) turning radius from a geometric least-squares circle fit to the
                 beat-averaged marker track after start-up, and mean heading rate from the
                 total direction change of the beat-averaged track velocity, measured
                 against simulated; relative error = (sim - meas) / meas.
at bound         the parameters the fit left on a bound, listed.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
from scipy import optimize, stats
from scipy.ndimage import uniform_filter1d

# The speed estimator's window (numpy/scipy only, no CasADi): its smoothing sets the decimation.
from werofi_cg.measurements.estimator import SPEED_WINDOW_S, trapezoid_weights

STARTUP_S = 3.0  # s: the fish accelerates from rest; the brief's start-up cut
PHASE_BINS = 20
HARMONIC_ORDERS = (1, 2, 3, 4, 5, 6)
NOISE_BINS = 12  # non-harmonic frequencies per harmonic for its noise level
MIN_NOISE_BINS = 4
EXCESS_POINTS = 0.25  # the same threshold as report.summary
TREND_P = 0.01  # four variables are tested: at 0.05 a perfect model would show a "trend" one time in five
HARMONIC_P = 1e-3  # six orders times several experiments: keep false alarms rare
PHASE_P = 1e-3
PHASE_FLIPS = 4000  # sign-flip resamples: the smallest p is 1 / 4001, below PHASE_P
WHITE_P = 0.05
WHITENESS_TARGET_S = 0.1  # s: about 10 Hz, unless the speed estimator's window asks for more (``whiteness``)
LJUNG_BOX_LAGS = 10
TURN_AGREE_PERCENT = 5.0
BIAS_EPS = 1e-9  # rad: below this a run counts as straight
VARIABLES = {
    "frequency_hz": ("frequency", "Hz"),
    "amplitude_m": ("amplitude", "m"),
    "bias_rad": ("bias", "rad"),
    "heading0_rad": ("heading", "rad"),
}
HINTS = {
    "frequency_hz": "an effect that depends on the beat frequency",
    "amplitude_m": "an effect that depends on the tail amplitude",
    "bias_rad": "an effect that depends on the turn bias and its sign",
    "heading0_rad": "a heading-dependent effect such as a water current",
}
ARRAYS = ("t", "v_meas", "v_sim", "x", "y", "x_sim", "y_sim", "theta_sim", "speed_noise")
OPTIONAL_SCALARS = ("amplitude_m",)
SCALARS = ("frequency_hz", "amplitude_m", "bias_rad", "heading0_rad", "error_percent", "noise_floor_percent")
WHITENESS_TEXT = (
    "Ljung-Box test of: the residual after start-up, sampled about one speed-estimator window apart "
    "(0.3 s, so that the estimator's own smoothing of the noise does not correlate neighbours), is "
    "uncorrelated at lags 1..h. White (p > 0.05): no structure in time that the test can see; a "
    "constant offset is not detected by it."
)
HARMONIC_ODD = (
    "Odd harmonics of the speed (f, 3f, 5f) mean a left-right asymmetry: a symmetric fish's speed "
    "oscillates at even harmonics (2f, 4f, 6f) only."
)
HARMONIC_EVEN = (
    "A residual at an even harmonic means the simulated speed ripple differs from the measured one in size or phase."
)
HARMONIC_NOTE = f"{HARMONIC_ODD} {HARMONIC_EVEN}"

Record = dict[str, Any]


# ----------------------------------------------------------------------------------------- input
def check_records(records: list[Record]) -> list[Record]:
    """Validated copies of the records, arrays as float numpy arrays.

    Raises
    ------
    ValueError
        Naming the record and key: a missing key, arrays of unequal length, fewer than 5
        samples, values that are not finite, times not strictly increasing, a bad role or
        a frequency that is not positive.
    """
    if not records:
        raise ValueError("failure: no experiment records")
    out, names = [], set()
    for k, rec in enumerate(records):
        name = str(rec.get("name", f"#{k}"))
        missing = [key for key in ("name", "role", *SCALARS, *ARRAYS) if key not in rec]
        if missing:
            raise ValueError(f"failure: record {name}: missing {', '.join(missing)}")
        if name in names:
            raise ValueError(f"failure: record {name}: name used twice")
        names.add(name)
        if rec["role"] not in ("identify", "validate"):
            raise ValueError(f"failure: record {name}: role {rec['role']!r}, expected 'identify' or 'validate'")
        new = dict(rec)
        for key in SCALARS:
            new[key] = float("nan") if rec[key] is None else float(rec[key])
            # amplitude_m is unknown (NaN or None) when the CPG is set by gamma (DATA.md): left out of its trend.
            if not math.isfinite(new[key]) and key not in OPTIONAL_SCALARS:
                raise ValueError(f"failure: record {name}: {key} is not finite")
        if new["frequency_hz"] <= 0:
            raise ValueError(f"failure: record {name}: frequency_hz must be positive")
        n = None
        for key in ARRAYS:
            a = np.asarray(rec[key], dtype=float).ravel()
            if n is None:
                n = a.size
            if a.size != n:
                raise ValueError(f"failure: record {name}: {key} has {a.size} samples, t has {n}")
            if not np.all(np.isfinite(a)):
                raise ValueError(f"failure: record {name}: {key} has values that are not finite")
            new[key] = a
        if n < 5:
            raise ValueError(f"failure: record {name}: need at least 5 samples, got {n}")
        new["t"] = new["t"] - float(rec.get("t0_s", 0.0))  # time since the CPG started
        if np.any(np.diff(new["t"]) <= 0):
            raise ValueError(f"failure: record {name}: t must be strictly increasing")
        out.append(new)
    return out


def _clean(obj: Any) -> Any:
    """JSON-ready: numpy to Python, NaN and infinity to None (strict JSON has neither)."""
    if isinstance(obj, dict):
        return {str(k): _clean(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple | np.ndarray):
        return [_clean(v) for v in obj]
    if isinstance(obj, bool | np.bool_):
        return bool(obj)
    if isinstance(obj, int | np.integer):
        return int(obj)
    if isinstance(obj, float | np.floating):
        return float(obj) if math.isfinite(obj) else None
    return obj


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
def linear_trend(x: np.ndarray, y: np.ndarray) -> dict[str, Any]:
    """Least-squares line y = intercept + slope x, with the slope's standard error and t-test.

    Parameters
    ----------
    x, y : numpy.ndarray, (n,)

    Returns
    -------
    dict
        n (pairs with finite x and y, the only ones used), varied (at least two distinct
        x), slope, intercept, se, t (= slope / se), p (two-sided, n - 2 degrees of
        freedom) and significant (p < TREND_P). Without
        variation, or with n < 3, the unknown entries are None and significant is False.
    """
    x, y = np.asarray(x, float), np.asarray(y, float)
    known = np.isfinite(x) & np.isfinite(y)  # an unknown setting (amplitude under gamma) is left out
    x, y = x[known], y[known]
    n = x.size
    out: dict[str, Any] = {
        "n": n,
        "varied": bool(np.unique(np.round(x, 12)).size >= 2),
        "slope": None,
        "intercept": None,
        "se": None,
        "t": None,
        "p": None,
        "significant": False,
    }
    if not out["varied"]:
        return out
    xm = x - x.mean()
    sxx = float(xm @ xm)
    slope = float(xm @ (y - y.mean()) / sxx)
    out["slope"], out["intercept"] = slope, float(y.mean() - slope * x.mean())
    if n < 3:
        return out
    rss = float(np.sum((y - out["intercept"] - slope * x) ** 2))
    se = math.sqrt(rss / (n - 2) / sxx)
    out["se"] = se
    if se > 1e-12 * max(abs(slope), 1e-300):
        out["t"] = slope / se
        out["p"] = float(2 * stats.t.sf(abs(out["t"]), n - 2))
    else:  # an exact line: the slope is certain
        out["p"] = 0.0 if slope != 0 else 1.0
    out["significant"] = bool(out["p"] < TREND_P)
    return out


def heading_cosine(heading: np.ndarray, mean_residual: np.ndarray) -> dict[str, Any]:
    """Fit mean_residual = c0 + a cos(heading) + b sin(heading) and F-test (a, b) = 0.

    A uniform current u adds u cos(heading - direction) to the ground speed, so on straight
    runs the mean residual [m/s] follows this curve with amplitude |u|.

    Returns
    -------
    dict
        n, tested (n >= 4 and the headings spread enough), amplitude [m/s], direction
        [rad] (the heading where the residual is largest), F, p, significant (p < TREND_P).
    """
    h, r = np.asarray(heading, float), np.asarray(mean_residual, float)
    out: dict[str, Any] = {
        "n": h.size,
        "tested": False,
        "amplitude": None,
        "direction": None,
        "F": None,
        "p": None,
        "significant": False,
    }
    if h.size < 4:
        return out
    design = np.column_stack([np.ones_like(h), np.cos(h), np.sin(h)])
    sv = np.linalg.svd(design, compute_uv=False)
    if sv[-1] < 1e-3 * sv[0]:  # headings too alike to tell a cosine from a constant
        return out
    beta, *_ = np.linalg.lstsq(design, r, rcond=None)
    rss1 = float(np.sum((r - design @ beta) ** 2))
    rss0 = float(np.sum((r - r.mean()) ** 2))
    dof = h.size - 3
    out.update(
        tested=True, amplitude=float(math.hypot(beta[1], beta[2])), direction=float(math.atan2(beta[2], beta[1]))
    )
    if rss1 <= 1e-30 * max(rss0, 1e-300):
        out.update(F=None, p=0.0 if rss0 > 0 else 1.0)
    else:
        fval = (rss0 - rss1) / 2 / (rss1 / dof)
        out.update(F=fval, p=float(stats.f.sf(fval, 2, dof)))
    out["significant"] = bool(out["p"] < TREND_P)
    return out


# ----------------------------------------------------------------------------------------- residual
def phase_average(t: np.ndarray, r: np.ndarray, f: float, bins: int = PHASE_BINS) -> dict[str, Any]:
    """The residual averaged over the tail-beat phase, and how far it stands out from noise.

    Each cycle's mean is removed first (slow settling is no tail-beat effect); each
    cycle's bin means are then averaged over the cycles into the curve m_b, and their
    scatter over the cycles gives each bin's standard error se_b (for the plot).

    The statistic is the curve's rms about its mean. Its noise level comes from a
    sign-flip test: under noise alone each cycle's deviation vector is as likely negated,
    so the curve is recomputed PHASE_FLIPS times with random signs per cycle (seeded, so
    the analysis is reproducible). Cycles, not bins, are the independent units: the speed
    estimator's 0.3 s smoothing correlates neighbouring bins, and a chi-square over the
    bins would be far too eager. noise = rms of the flipped curves' rms; p = the share
    of flipped curves at least as large (plus one, over PHASE_FLIPS + 1).

    Returns
    -------
    dict
        phase (bin centres), mean, se (per bin; None where empty), cycles, bins_used,
        amplitude (half peak-to-peak [m/s]), rms, noise, ratio (= rms / noise), p,
        significant (p < PHASE_P); or skipped with a reason.
    """
    mask, first, cycles = segment(t, f)
    if cycles < 3:
        return {"skipped": f"fewer than 3 whole beat cycles after the {STARTUP_S:g} s start-up"}
    ts, rs = t[mask], r[mask]
    c = np.clip(np.floor(ts * f + 1e-9).astype(int) - first, 0, cycles - 1)
    b = np.clip(np.floor(((ts * f) % 1.0) * bins).astype(int), 0, bins - 1)
    cyc_mean = np.bincount(c, rs, cycles) / np.maximum(np.bincount(c, minlength=cycles), 1)
    idx = c * bins + b
    cnt = np.bincount(idx, minlength=cycles * bins).reshape(cycles, bins)
    tot = np.bincount(idx, rs - cyc_mean[c], cycles * bins).reshape(cycles, bins)
    have = cnt > 0
    m = np.where(have, tot / np.maximum(cnt, 1), 0.0)  # (cycles, bins); 0 where a cycle has no sample
    n_b = have.sum(axis=0)
    ok = n_b >= 2
    mean = np.where(n_b > 0, m.sum(axis=0) / np.maximum(n_b, 1), np.nan)
    var = np.where(ok, ((m - mean) ** 2 * have).sum(axis=0) / np.maximum(n_b - 1, 1), np.nan)
    se = np.sqrt(var / np.maximum(n_b, 1))
    out: dict[str, Any] = {
        "phase": (np.arange(bins) + 0.5) / bins,
        "mean": mean,
        "se": np.where(ok, se, np.nan),
        "cycles": cycles,
        "bins_used": int(ok.sum()),
    }
    if ok.sum() < 3:
        out["skipped"] = "fewer than 3 phase bins hold samples from two or more cycles"
        return out

    def rms_of(curves: np.ndarray) -> np.ndarray:
        dev = curves[..., ok] - curves[..., ok].mean(axis=-1, keepdims=True)
        return np.sqrt(np.mean(dev**2, axis=-1))

    signs = np.random.default_rng(0).choice([-1.0, 1.0], size=(PHASE_FLIPS, cycles))
    flipped = (signs @ m) / np.maximum(n_b, 1)
    s_obs, s_null = float(rms_of(mean)), rms_of(flipped)
    noise = float(np.sqrt(np.mean(s_null**2)))
    p = float((1 + np.sum(s_null >= s_obs)) / (1 + PHASE_FLIPS))
    out.update(
        amplitude=float((mean[ok].max() - mean[ok].min()) / 2),
        rms=s_obs,
        noise=noise,
        ratio=s_obs / noise if noise > 0 else None,
        p=p,
        significant=bool(p < PHASE_P),
    )
    return out


def harmonics(t: np.ndarray, r: np.ndarray, f: float, orders: tuple[int, ...] = HARMONIC_ORDERS) -> dict[str, Any]:
    """The residual's components at harmonics k f and their significance against noise.

    Returns
    -------
    dict
        cycles, duration_s, and per order k: frequency_hz, amplitude [m/s], phase_rad (r ~
        A cos(2 pi k f t - phase)), noise (the noise's rms coefficient sigma), z = A / sigma,
        p, significant, noise_bins; or skipped with a reason.
    """
    mask, _, cycles = segment(t, f)
    if cycles < 2:
        return {"skipped": f"fewer than 2 whole beat cycles after the {STARTUP_S:g} s start-up", "orders": []}
    ts, rs = t[mask], r[mask]
    if ts.size < 8:
        return {"skipped": "fewer than 8 samples after the start-up", "orders": []}
    span = cycles / f
    nyquist = 0.5 / float(np.median(np.diff(ts)))
    tc = ts - ts.mean()
    # A line is fitted with each sinusoid: slow settling would otherwise leak into low orders.

    def coeffs(nu: float) -> tuple[float, float]:
        w = 2 * math.pi * nu * ts
        design = np.column_stack([np.ones_like(ts), tc, np.cos(w), np.sin(w)])
        beta, *_ = np.linalg.lstsq(design, rs, rcond=None)
        return float(beta[2]), float(beta[3])

    m_max = int(math.floor(0.95 * nyquist * span))
    candidates = np.array([m for m in range(2, m_max + 1) if m % cycles != 0])
    out: dict[str, Any] = {"cycles": cycles, "duration_s": span, "orders": []}
    for k in orders:
        nu = k * f
        entry: dict[str, Any] = {
            "k": k,
            "frequency_hz": nu,
            "amplitude": None,
            "phase_rad": None,
            "noise": None,
            "z": None,
            "p": None,
            "significant": False,
            "noise_bins": 0,
        }
        if nu >= 0.95 * nyquist or candidates.size < MIN_NOISE_BINS:
            entry["skipped"] = (
                "above the sampling's Nyquist frequency"
                if nu >= 0.95 * nyquist
                else "too few non-harmonic frequencies for a noise level"
            )
            out["orders"].append(entry)
            continue
        near = candidates[np.argsort(np.abs(candidates - k * cycles), kind="stable")[:NOISE_BINS]]
        ab = np.array([coeffs(m / span) for m in near])
        sigma = math.sqrt(float(np.mean(ab**2)))  # rms of the cos and sin coefficients
        a, b = coeffs(nu)
        amp = math.hypot(a, b)
        entry.update(amplitude=amp, phase_rad=math.atan2(b, a), noise=sigma, noise_bins=int(near.size))
        if sigma > 0:
            z = amp / sigma
            p = float(stats.f.sf(z * z / 2, 2, 2 * near.size))
            entry.update(z=z, p=p, significant=bool(p < HARMONIC_P))
        out["orders"].append(entry)
    return out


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


def whiteness(t: np.ndarray, r: np.ndarray, f: float, step_s: float | None = None) -> dict[str, Any]:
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

    Returns
    -------
    dict
        step_s, n, lags, statistic, p, white, acf; or skipped with a reason.
    """
    mask, _, cycles = segment(t, f)
    if cycles < 1:
        mask = t >= STARTUP_S
    ts, rs = t[mask], r[mask]
    if ts.size < 2:
        return {"skipped": f"no samples after the {STARTUP_S:g} s start-up"}
    h = float(np.median(np.diff(ts)))
    if step_s is None:
        every = max(round(WHITENESS_TARGET_S / h), round(SPEED_WINDOW_S / h) + 1, 1)
    else:
        every = max(round(step_s / h), 1)
    x = rs[::every]
    lags = min(LJUNG_BOX_LAGS, x.size // 5)
    if x.size < 10 or lags < 1:
        return {"skipped": f"only {x.size} samples {every * h:.2f} s apart after the start-up", "n": int(x.size)}
    q, p, acf = ljung_box(x, lags)
    return {
        "step_s": every * h,
        "n": int(x.size),
        "lags": lags,
        "statistic": q,
        "p": p,
        "white": bool(p > WHITE_P),
        "acf": acf,
    }


# ----------------------------------------------------------------------------------------- turns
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


def _track(t: np.ndarray, x: np.ndarray, y: np.ndarray, f: float) -> dict[str, Any]:
    xs, valid = _beat_average(t, x, f)
    ys, _ = _beat_average(t, y, f)
    ts, xs, ys = t[valid], xs[valid], ys[valid]
    if ts.size < 5:
        return {}
    xc, yc, rad = fit_circle(xs, ys)
    psi = np.unwrap(np.arctan2(np.gradient(ys, ts), np.gradient(xs, ts)))
    # Mean heading rate: the total direction change over the time; ends matter less than a slope fit's.
    return {
        "radius_m": rad,
        "center": [xc, yc],
        "heading_rate": float((psi[-1] - psi[0]) / (ts[-1] - ts[0])),
        "swept_rad": float(psi[-1] - psi[0]),
    }


def _rel(sim: float | None, meas: float | None) -> float | None:
    if sim is None or meas is None or abs(meas) < 1e-12:
        return None
    return 100 * (sim - meas) / meas


def turn(rec: Record) -> dict[str, Any]:
    """Turning radius and mean heading rate, measured against simulated (module docstring).

    Returns
    -------
    dict
        name, radius_meas_m, radius_sim_m, radius_error_percent, heading_rate_meas,
        heading_rate_sim [rad/s], heading_rate_error_percent, heading_rate_sim_body (from
        theta_sim, a check on the track estimate), swept_meas_rad, center_meas, center_sim;
        or skipped with a reason.
    """
    t, f = rec["t"], rec["frequency_hz"]
    mask = t >= STARTUP_S
    out: dict[str, Any] = {"name": rec["name"], "bias_rad": rec["bias_rad"]}
    meas = _track(t[mask], rec["x"][mask], rec["y"][mask], f) if mask.sum() >= 5 else {}
    sim = _track(t[mask], rec["x_sim"][mask], rec["y_sim"][mask], f) if mask.sum() >= 5 else {}
    if not meas or not sim:
        out["skipped"] = f"too few samples after the {STARTUP_S:g} s start-up"
        return out
    tt, th = t[mask], rec["theta_sim"][mask]
    out.update(
        radius_meas_m=meas["radius_m"],
        radius_sim_m=sim["radius_m"],
        radius_error_percent=_rel(sim["radius_m"], meas["radius_m"]),
        heading_rate_meas=meas["heading_rate"],
        heading_rate_sim=sim["heading_rate"],
        heading_rate_error_percent=_rel(sim["heading_rate"], meas["heading_rate"]),
        heading_rate_sim_body=float((th[-1] - th[0]) / (tt[-1] - tt[0])),
        swept_meas_rad=meas["swept_rad"],
        center_meas=meas["center"],
        center_sim=sim["center"],
    )
    return out


# ----------------------------------------------------------------------------------------- sentences
def _join(words: list[str], conjunction: str = "or") -> str:
    """'a', 'a or b', 'a, b or c'."""
    return words[0] if len(words) == 1 else ", ".join(words[:-1]) + f" {conjunction} " + words[-1]


def _sentences_error(a: dict[str, Any]) -> list[str]:
    o = a["overall"]
    err, floor, exc = o["error_percent"], o["noise_floor_percent"], o["excess_points"]
    if exc > EXCESS_POINTS:
        out = [
            f"The model's error ({err:.2f}%) is {exc:.2f} points above the noise floor ({floor:.2f}%): "
            "it misses something."
        ]
    elif exc < -EXCESS_POINTS:
        out = [
            f"The model's error ({err:.2f}%) is {-exc:.2f} points below the noise floor ({floor:.2f}%): "
            "the noise floor may be overestimated, or the fit follows the noise."
        ]
    else:
        out = [
            f"The model's error ({err:.2f}%) is within {EXCESS_POINTS:g} points of the noise floor "
            f"({floor:.2f}%, difference {exc:+.2f}): about what the measurement noise alone gives."
        ]
    ex = a["experiments"]
    roles = {role: [e["excess_points"] for e in ex if e["role"] == role] for role in ("identify", "validate")}
    if roles["identify"] and roles["validate"]:
        vi, vv = float(np.mean(roles["identify"])), float(np.mean(roles["validate"]))
        if vv > vi + EXCESS_POINTS:
            out.append(
                f"The held-out runs are fitted worse than the identification runs (mean excess {vv:.2f} "
                f"against {vi:.2f} points): the fit does not carry over to them."
            )
        else:
            out.append(
                f"The held-out runs are fitted about as well as the identification runs (mean excess "
                f"{vv:.2f} against {vi:.2f} points)."
            )
    worst = max(ex, key=lambda e: e["excess_points"])
    if worst["excess_points"] > EXCESS_POINTS and len(ex) > 1:
        out.append(
            f"The largest excess is in {worst['name']} ({worst['role']}): {worst['error_percent']:.2f}% "
            f"against a floor of {worst['noise_floor_percent']:.2f}%."
        )
    return out


def _sentences_trends(a: dict[str, Any]) -> list[str]:
    tr = a["trends"]
    out, quiet, fixed = [], [], []
    for key, (label, unit) in VARIABLES.items():
        v = tr[key]
        if not v["varied"]:
            fixed.append(label)
        elif v["significant"]:
            how = "grows" if v["slope"] > 0 else "falls"
            sig = f", {abs(v['t']):.1f} SE" if v["t"] is not None else ""
            out.append(
                f"The error above the noise floor {how} with {label} (slope {v['slope']:+.3g} points per "
                f"{unit}{sig}, p = {v['p']:.2g}): {HINTS[key]}."
            )
        elif v["se"] is not None:
            quiet.append(label)
    if quiet:
        out.append(f"No significant trend of the excess with {_join(quiet)} (p >= {TREND_P:g}).")
    if fixed:
        out.append(f"Not varied over the runs, so not tested: {_join(fixed, 'and')}.")
    hc = tr["heading_cosine"]
    if hc["tested"] and hc["significant"]:
        out.append(
            f"On the straight runs the mean speed residual follows the cosine of the heading (amplitude "
            f"{hc['amplitude']:.3g} m/s, largest at heading {hc['direction']:+.2f} rad, p = {hc['p']:.2g}): "
            "what a uniform water current of about that speed in that direction would cause."
        )
    return out


def _sentences_harmonics(a: dict[str, Any]) -> list[str]:
    h = a["harmonics"]
    out = []
    sig = [o for o in h["overall"] if o["significant"]]
    for o in sig:
        k = o["k"]
        what = (
            "a left-right asymmetry the model does not reproduce"
            if k % 2
            else "the simulated speed ripple differs from the measured one in size or phase"
        )
        out.append(
            f"The residual has a significant component at {k} f (z = {o['max_z']:.1f} at most; significant "
            f"in {o['n_significant']} of {o['n']} experiments, combined p = {o['p']:.2g}): {what}."
        )
    tested = [o for o in h["overall"] if o["n"] > 0]
    if tested and not sig:
        out.append(
            f"The residual has no significant component at harmonics "
            f"{tested[0]['k']}-{tested[-1]['k']} of the beat frequency."
        )
    if sig and any(o["k"] % 2 for o in sig):
        out.append(HARMONIC_ODD)
    ph = [p for p in a["phase_average"] if p.get("significant")]
    n_ph = sum(1 for p in a["phase_average"] if "p" in p)
    if ph:
        top = max(ph, key=lambda p: p["ratio"])
        out.append(
            f"Averaged over the tail-beat phase, the residual stands out from noise in {len(ph)} of {n_ph} "
            f"experiments (largest in {top['name']}: {top['amplitude']:.3g} m/s half peak-to-peak, "
            f"{top['ratio']:.1f} times its noise level)."
        )
    elif n_ph:
        out.append("Averaged over the tail-beat phase, the residual does not stand out from noise.")
    return out


def _sentences_whiteness(a: dict[str, Any]) -> list[str]:
    c = a["whiteness"]["combined"]
    if c["n"] == 0:
        return ["Whiteness was not tested: no experiment is long enough after the start-up."]
    test = (
        f"Ljung-Box over {c['n']} experiment{'s' if c['n'] > 1 else ''}: Q = {c['statistic']:.1f} at "
        f"{c['lags']} lags, p = {c['p']:.2g}"
    )
    if c["white"]:
        return [f"Residual is white ({test}): it has no structure in time that this test can see."]
    return [
        f"Residual is not white ({test}; {c['n_not_white']} of {c['n']} experiments fail alone): the "
        "remaining error has structure in time, which noise would not have."
    ]


def _sentences_turns(a: dict[str, Any]) -> list[str]:
    out = []
    for tr in a["turns"]:
        if "skipped" in tr:
            out.append(f"Turn {tr['name']} not analysed: {tr['skipped']}.")
            continue
        rad, rate = tr["radius_error_percent"], tr["heading_rate_error_percent"]
        s = (
            f"Turn {tr['name']}: simulated turning radius {tr['radius_sim_m']:.3g} m against "
            f"{tr['radius_meas_m']:.3g} m measured ({rad:+.1f}%)"
        )
        if rate is not None:
            s += (
                f", mean heading rate {tr['heading_rate_sim']:+.3g} against {tr['heading_rate_meas']:+.3g} "
                f"rad/s ({rate:+.1f}%)"
            )
        if rad < -TURN_AGREE_PERCENT:
            s += ": the model turns more tightly than the fish."
        elif rad > TURN_AGREE_PERCENT:
            s += ": the model turns less tightly than the fish."
        else:
            s += f": they agree within {TURN_AGREE_PERCENT:g}%."
        if abs(tr["swept_meas_rad"]) < 0.5:
            s = (
                s[:-1] + f" (the measured track turns only {abs(tr['swept_meas_rad']):.2f} rad, so the radius is "
                "poorly determined)."
            )
        out.append(s)
    return out


def _sentences_bounds(a: dict[str, Any]) -> list[str]:
    if not a["at_bound"]:
        return []
    names = ", ".join(a["at_bound"])
    return [
        f"On a bound: {names}. {'Its value is' if len(a['at_bound']) == 1 else 'Their values are'} set by the "
        "bound, not by the data."
    ]


def _flags(a: dict[str, Any]) -> list[str]:
    """The tests that point at something the model misses."""
    out = []
    if a["overall"]["excess_points"] > EXCESS_POINTS:
        out.append("error")
    if any(a["trends"][k]["significant"] for k in VARIABLES) or a["trends"]["heading_cosine"]["significant"]:
        out.append("trend")
    if any(o["significant"] for o in a["harmonics"]["overall"]):
        out.append("harmonics")
    if any(p.get("significant") for p in a["phase_average"]):
        out.append("phase")
    c = a["whiteness"]["combined"]
    if c["n"] and not c["white"]:
        out.append("whiteness")
    if any(abs(tr.get("radius_error_percent") or 0) > TURN_AGREE_PERCENT for tr in a["turns"]):
        out.append("turns")
    return out


# ----------------------------------------------------------------------------------------- analyse
def analyse(
    records: list[Record],
    at_bound: list[str],
    error_percent: float,
    noise_floor_percent: float,
    *,
    whiteness_step_s: float | None = None,
) -> dict[str, Any]:
    """Run every test of the module docstring on a fit's experiment records.

    Parameters
    ----------
    records : list of dict
        One per experiment, keys as in the module docstring.
    at_bound : list of str
        Parameters the fit left on a bound.
    error_percent, noise_floor_percent : float
        The fit's overall error and noise floor (identification runs), in percent.
    whiteness_step_s : float, optional
        Spacing of the residual samples in the whiteness test (``whiteness``).

    Returns
    -------
    dict
        JSON-serialisable (NaN and infinity as None): overall, experiments (the error
        table), trends, phase_average, harmonics, whiteness, turns, at_bound, flags (the
        tests that point at a miss), sentences (per test) and verdict (list of str).

    Raises
    ------
    ValueError
        If a record is incomplete or inconsistent (``check_records``).
    """
    recs = check_records(records)
    exps, phase, harm, white, turns = [], [], [], [], []
    for rec in recs:
        t, f = rec["t"], rec["frequency_hz"]
        r = rec["v_meas"] - rec["v_sim"]
        w = trapezoid_weights(t)
        after = t >= STARTUP_S
        rms = float(np.sqrt(np.mean(r[after] ** 2))) if after.any() else None
        noise = float(np.sqrt(np.mean(rec["speed_noise"][after] ** 2))) if after.any() else None
        exps.append(
            {k: rec[k] for k in ("name", "role", *SCALARS)}
            | {
                "excess_points": rec["error_percent"] - rec["noise_floor_percent"],
                "mean_residual": float(np.sum(w * r) / np.sum(w)),
                "rms_residual": rms,
                "rms_noise": noise,
                "rms_ratio": rms / noise if rms is not None and noise else None,
            }
        )
        phase.append({"name": rec["name"]} | phase_average(t, r, f))
        harm.append({"name": rec["name"]} | harmonics(t, r, f))
        white.append({"name": rec["name"]} | whiteness(t, r, f, whiteness_step_s))
        if abs(rec["bias_rad"]) > BIAS_EPS:
            turns.append(turn(rec))

    trends: dict[str, Any] = {"response": "excess_points", "threshold_p": TREND_P}
    excess = np.array([e["excess_points"] for e in exps])
    for key in VARIABLES:
        trends[key] = linear_trend(np.array([e[key] for e in exps]), excess)
    straight = [e for e in exps if abs(e["bias_rad"]) <= BIAS_EPS]
    trends["heading_cosine"] = heading_cosine(
        np.array([e["heading0_rad"] for e in straight]), np.array([e["mean_residual"] for e in straight])
    )

    overall_h = []
    for k in HARMONIC_ORDERS:
        entries = [o for h in harm for o in h["orders"] if o["k"] == k and o["p"] is not None]
        if entries:
            # Fisher's method: -2 sum ln p ~ chi2(2 M) for M independent experiments under noise alone.
            fisher = float(-2 * np.sum(np.log(np.maximum([o["p"] for o in entries], 1e-300))))
            p = float(stats.chi2.sf(fisher, 2 * len(entries)))
            overall_h.append(
                {
                    "k": k,
                    "n": len(entries),
                    "n_significant": sum(o["significant"] for o in entries),
                    "max_z": max(o["z"] for o in entries),
                    "fisher": fisher,
                    "p": p,
                    "significant": bool(p < HARMONIC_P),
                }
            )
        else:
            overall_h.append(
                {"k": k, "n": 0, "n_significant": 0, "max_z": None, "fisher": None, "p": None, "significant": False}
            )

    tested = [w for w in white if "p" in w]
    q, lags = sum(w["statistic"] for w in tested), sum(w["lags"] for w in tested)
    p_all = float(stats.chi2.sf(q, lags)) if tested else None
    combined = {
        "n": len(tested),
        "statistic": q,
        "lags": lags,
        "p": p_all,
        "white": bool(p_all is not None and p_all > WHITE_P),
        "n_not_white": sum(not w["white"] for w in tested),
    }

    a: dict[str, Any] = {
        "startup_s": STARTUP_S,
        "overall": {
            "error_percent": float(error_percent),
            "noise_floor_percent": float(noise_floor_percent),
            "excess_points": float(error_percent) - float(noise_floor_percent),
            "misses_something": float(error_percent) - float(noise_floor_percent) > EXCESS_POINTS,
        },
        "experiments": exps,
        "trends": trends,
        "phase_average": phase,
        "harmonics": {
            "orders": list(HARMONIC_ORDERS),
            "threshold_p": HARMONIC_P,
            "note": HARMONIC_NOTE,
            "experiments": harm,
            "overall": overall_h,
        },
        "whiteness": {
            "test": "Ljung-Box: H0 the decimated residual after start-up is uncorrelated at lags 1..h",
            "threshold_p": WHITE_P,
            "experiments": white,
            "combined": combined,
        },
        "turns": turns,
        "at_bound": [str(n) for n in at_bound],
    }
    a["flags"] = _flags(a)
    a["sentences"] = {
        "error": _sentences_error(a),
        "trends": _sentences_trends(a),
        "harmonics": _sentences_harmonics(a),
        "whiteness": _sentences_whiteness(a),
        "turns": _sentences_turns(a),
        "at_bound": _sentences_bounds(a),
    }
    verdict = [
        s for key in ("error", "trends", "harmonics", "whiteness", "turns", "at_bound") for s in a["sentences"][key]
    ]
    if not a["flags"]:
        verdict.append("Nothing in these tests points to a missing effect: the remaining error looks like noise.")
    a["verdict"] = verdict
    return _clean(a)


# ----------------------------------------------------------------------------------------- plots
def _figure(width: float, height: float) -> Any:
    # A bare Figure with its own Agg canvas: no pyplot state, no global backend switch.
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height))
    FigureCanvasAgg(fig)
    return fig


def _save(fig: Any, path: Path, title: str | None = None) -> Path:
    """Lay out (under ``title``) and write ``fig`` atomically to ``path``."""
    if title is not None:
        fig.suptitle(title)
    fig.tight_layout()
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".png")
    os.close(fd)
    try:
        fig.savefig(tmp, dpi=100, format="png")
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def _label_panel(ax: Any, xlabel: str, ylabel: str) -> None:
    """Axis labels of one small panel in a grid of experiments."""
    ax.set_xlabel(xlabel, fontsize=8)
    ax.set_ylabel(ylabel, fontsize=8)
    ax.tick_params(labelsize=7)


def _grid(n: int, cols: int = 3) -> tuple[int, int]:
    cols = max(1, min(cols, n))
    return math.ceil(n / cols), cols


def _plot_errors(a: dict[str, Any], path: Path) -> Path:
    ex = a["experiments"]
    fig = _figure(8, 0.35 * len(ex) + 1.6)
    ax = fig.add_subplot()
    y = np.arange(len(ex))[::-1]
    colors = ["C0" if e["role"] == "identify" else "C1" for e in ex]
    ax.barh(y, [e["error_percent"] for e in ex], color=colors, height=0.6)
    ax.plot([e["noise_floor_percent"] for e in ex], y, "k|", ms=14, mew=2, label="noise floor")
    ax.set_yticks(y, [e["name"] for e in ex])
    ax.set_xlabel("speed error [%]")
    ax.set_title("Error (bars; blue identify, orange validate) against the noise floor (ticks)")
    ax.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=8)
    return _save(fig, path)


def _plot_trends(a: dict[str, Any], path: Path) -> Path:
    ex = a["experiments"]
    fig = _figure(10, 7)
    for k, (key, (label, unit)) in enumerate(VARIABLES.items()):
        ax = fig.add_subplot(2, 2, k + 1)
        for role, mk in (("identify", "o"), ("validate", "s")):
            pts = [(e[key], e["excess_points"]) for e in ex if e["role"] == role and e[key] is not None]
            if pts:
                ax.plot(*zip(*pts), mk, label=role, color="C0" if role == "identify" else "C1")
        tr = a["trends"][key]
        if tr["varied"] and tr["slope"] is not None:
            known = [e[key] for e in ex if e[key] is not None]
            xs = np.linspace(min(known), max(known), 2)
            ax.plot(xs, tr["intercept"] + tr["slope"] * xs, "r-" if tr["significant"] else "k--", lw=1)
            tt = f", {tr['t']:+.1f} SE" if tr["t"] is not None else ""
            ax.set_title(
                f"{label}: slope {tr['slope']:+.3g} /{unit}{tt}" + (" (significant)" if tr["significant"] else ""),
                fontsize=10,
            )
        else:
            ax.set_title(f"{label}: not varied", fontsize=10)
        ax.axhline(0, color="0.7", lw=0.8)
        ax.set_xlabel(f"{label} [{unit}]")
        ax.set_ylabel("error - noise floor [points]")
        if k == 0:
            ax.legend(fontsize=8)
    return _save(fig, path)


def _plot_residuals(recs: list[Record], path: Path) -> Path:
    rows, cols = _grid(len(recs))
    fig = _figure(4.2 * cols, 2.5 * rows)
    for k, rec in enumerate(recs):
        ax = fig.add_subplot(rows, cols, k + 1)
        t, r, s = rec["t"], rec["v_meas"] - rec["v_sim"], rec["speed_noise"]
        ax.fill_between(t, -2 * s, 2 * s, color="0.85", lw=0, label="±2 std noise")
        ax.plot(t, r, lw=0.6, color="C0")
        ax.axvspan(t[0], min(STARTUP_S, t[-1]), color="C3", alpha=0.08, lw=0)
        after = t >= STARTUP_S
        if after.sum() > 10:  # scale to the tested part: the estimator's end rows are noisier
            lim = 1.15 * max(float(np.percentile(np.abs(r[after]), 99.5)), 2.5 * float(s[after].max()), 1e-9)
            ax.set_ylim(-lim, lim)
        ax.set_title(f"{rec['name']} ({rec['role']}, {rec['frequency_hz']:g} Hz)", fontsize=9)
        _label_panel(ax, "t [s]", "r [m/s]")
    return _save(fig, path, "Residual speed v_meas - v_sim (shaded red: start-up, not tested)")


def _plot_phase(a: dict[str, Any], path: Path) -> Path:
    ph = a["phase_average"]
    rows, cols = _grid(len(ph))
    fig = _figure(4.2 * cols, 2.5 * rows)
    for k, p in enumerate(ph):
        ax = fig.add_subplot(rows, cols, k + 1)
        if "mean" in p:
            mean = np.array([np.nan if v is None else v for v in p["mean"]])
            se = np.array([np.nan if v is None else v for v in p["se"]])
            ax.errorbar(
                p["phase"],
                mean,
                yerr=2 * se,
                fmt="o-",
                ms=3,
                lw=0.8,
                capsize=2,
                color="C3" if p.get("significant") else "C0",
            )
            ax.axhline(0, color="0.6", lw=0.8)
        title = p["name"]
        if p.get("ratio") is not None:
            title += f": {p['ratio']:.1f} x noise" + (" (significant)" if p["significant"] else "")
        elif "skipped" in p:
            title += " (skipped)"
        ax.set_title(title, fontsize=9)
        _label_panel(ax, "tail-beat phase", "r [m/s]")
    return _save(
        fig, path, f"Residual averaged over the tail-beat phase ({PHASE_BINS} bins, ±2 SE, after {STARTUP_S:g} s)"
    )


def _plot_harmonics(a: dict[str, Any], path: Path) -> Path:
    hs = a["harmonics"]["experiments"]
    orders = a["harmonics"]["orders"]
    z = np.full((len(hs), len(orders)), np.nan)
    sig = np.zeros_like(z, dtype=bool)
    for i, h in enumerate(hs):
        for o in h.get("orders", []):
            if o["z"] is not None:
                j = orders.index(o["k"])
                z[i, j], sig[i, j] = o["z"], o["significant"]
    fig = _figure(1.1 * len(orders) + 3, 0.4 * len(hs) + 1.8)
    ax = fig.add_subplot()
    vmax = max(float(np.nanmax(z)) if np.isfinite(z).any() else 1.0, 6.0)
    im = ax.imshow(np.nan_to_num(z, nan=0.0), cmap="Reds", vmin=0, vmax=vmax, aspect="auto")
    for i in range(z.shape[0]):
        for j in range(z.shape[1]):
            txt = "-" if not np.isfinite(z[i, j]) else f"{z[i, j]:.1f}" + ("*" if sig[i, j] else "")
            ax.text(
                j,
                i,
                txt,
                ha="center",
                va="center",
                fontsize=8,
                color="white" if np.isfinite(z[i, j]) and z[i, j] > 0.6 * vmax else "black",
            )
    ax.set_xticks(range(len(orders)), [f"{k} f" for k in orders])
    ax.set_yticks(range(len(hs)), [h["name"] for h in hs])
    ax.set_title(
        f"Residual at harmonics of the beat frequency: z = amplitude / noise (* p < {HARMONIC_P:g})", fontsize=10
    )
    fig.colorbar(im, ax=ax, label="z")
    return _save(fig, path)


def _plot_whiteness(a: dict[str, Any], path: Path) -> Path:
    ws = a["whiteness"]["experiments"]
    rows, cols = _grid(len(ws))
    fig = _figure(4.2 * cols, 2.3 * rows)
    for k, w in enumerate(ws):
        ax = fig.add_subplot(rows, cols, k + 1)
        if "acf" in w:
            lags = np.arange(1, len(w["acf"]) + 1) * w["step_s"]
            ax.bar(lags, w["acf"], width=0.6 * w["step_s"], color="C0" if w["white"] else "C3")
            band = 1.96 / math.sqrt(w["n"])
            ax.axhline(band, color="0.5", ls="--", lw=0.8)
            ax.axhline(-band, color="0.5", ls="--", lw=0.8)
            ax.set_title(f"{w['name']}: p = {w['p']:.2g}" + (" (white)" if w["white"] else " (not white)"), fontsize=9)
        else:
            ax.set_title(f"{w['name']} (skipped)", fontsize=9)
        ax.axhline(0, color="0.6", lw=0.8)
        _label_panel(ax, "lag [s]", "autocorrelation")
    return _save(fig, path, "Autocorrelation of the decimated residual after start-up (dashed: ±1.96/sqrt(n))")


def _plot_turns(a: dict[str, Any], recs: list[Record], path: Path) -> Path:
    by_name = {r["name"]: r for r in recs}
    turns = [t for t in a["turns"] if "skipped" not in t]
    rows, cols = _grid(len(turns), 2)
    fig = _figure(5 * cols, 4.5 * rows)
    circle = np.linspace(0, 2 * math.pi, 200)
    for k, tr in enumerate(turns):
        rec = by_name[tr["name"]]
        ax = fig.add_subplot(rows, cols, k + 1)
        ax.plot(rec["x"], rec["y"], color="0.5", lw=1, label="measured")
        ax.plot(rec["x_sim"], rec["y_sim"], color="C0", lw=1, label="simulated")
        for (cx, cy), rad, col in (
            (tr["center_meas"], tr["radius_meas_m"], "0.3"),
            (tr["center_sim"], tr["radius_sim_m"], "C0"),
        ):
            ax.plot(cx + rad * np.cos(circle), cy + rad * np.sin(circle), ls=":", color=col, lw=0.8)
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_title(
            f"{tr['name']}: R {tr['radius_sim_m']:.3g} m sim, {tr['radius_meas_m']:.3g} m meas "
            f"({tr['radius_error_percent']:+.1f}%)",
            fontsize=9,
        )
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.legend(fontsize=8)
    return _save(fig, path, "Turns: marker tracks and fitted circles (dotted)")


def plots(analysis: dict[str, Any], records: list[Record], outdir: Path) -> list[Path]:
    """Write the figures of an analysis as PNG files into ``outdir`` (created if missing).

    Files: failure_errors, failure_trends, failure_residuals, failure_phase,
    failure_harmonics, failure_whiteness and, if there are turns, failure_turns (.png),
    each written to a temporary file and moved into place.

    Returns
    -------
    list of pathlib.Path
        The files written, in that order.
    """
    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    recs = check_records(records)
    paths = [
        _plot_errors(analysis, outdir / "failure_errors.png"),
        _plot_trends(analysis, outdir / "failure_trends.png"),
        _plot_residuals(recs, outdir / "failure_residuals.png"),
        _plot_phase(analysis, outdir / "failure_phase.png"),
        _plot_harmonics(analysis, outdir / "failure_harmonics.png"),
        _plot_whiteness(analysis, outdir / "failure_whiteness.png"),
    ]
    if any("skipped" not in t for t in analysis["turns"]):
        paths.append(_plot_turns(analysis, recs, outdir / "failure_turns.png"))
    return paths


# ----------------------------------------------------------------------------------------- for the page
def _f(v: float | None, spec: str) -> str:
    return "-" if v is None else format(v, spec)


def report_tables(analysis: dict[str, Any]) -> dict[str, list[list[str]]]:
    """Tables for ``html_report.write_html``, named like the sections of ``report_sections``."""
    a = analysis
    err = [
        [
            "experiment",
            "role",
            "f [Hz]",
            "a [m]",
            "b [rad]",
            "heading [rad]",
            "error [%]",
            "floor [%]",
            "excess [points]",
            "rms r / rms noise",
        ]
    ]
    err += [
        [
            e["name"],
            e["role"],
            f"{e['frequency_hz']:g}",
            _f(e["amplitude_m"], "g"),
            f"{e['bias_rad']:g}",
            f"{e['heading0_rad']:g}",
            f"{e['error_percent']:.2f}",
            f"{e['noise_floor_percent']:.2f}",
            f"{e['excess_points']:+.2f}",
            _f(e["rms_ratio"], ".2f"),
        ]
        for e in a["experiments"]
    ]
    o = a["overall"]
    err.append(
        [
            "all identify",
            "",
            "",
            "",
            "",
            "",
            f"{o['error_percent']:.2f}",
            f"{o['noise_floor_percent']:.2f}",
            f"{o['excess_points']:+.2f}",
            "",
        ]
    )
    trend = [["variable", "slope [points/unit]", "SE", "slope / SE", "p", "significant"]]
    for key, (label, unit) in VARIABLES.items():
        tr = a["trends"][key]
        trend.append(
            [
                f"{label} [{unit}]",
                _f(tr["slope"], "+.3g"),
                _f(tr["se"], ".3g"),
                _f(tr["t"], "+.2f"),
                _f(tr["p"], ".2g"),
                ("yes" if tr["significant"] else "no") if tr["varied"] else "not varied",
            ]
        )
    harm = [["experiment"] + [f"{k} f: z (A [m/s])" for k in a["harmonics"]["orders"]]]
    for h in a["harmonics"]["experiments"]:
        cells = {
            o["k"]: ("-" if o["z"] is None else f"{o['z']:.1f}{'*' if o['significant'] else ''} ({o['amplitude']:.2g})")
            for o in h.get("orders", [])
        }
        harm.append([h["name"]] + [cells.get(k, "-") for k in a["harmonics"]["orders"]])
    harm.append(["combined p"] + [_f(o["p"], ".2g") for o in a["harmonics"]["overall"]])
    white = [["experiment", "step [s]", "n", "lags", "Q", "p", "white"]]
    for w in a["whiteness"]["experiments"]:
        if "p" in w:
            white.append(
                [
                    w["name"],
                    f"{w['step_s']:.3g}",
                    str(w["n"]),
                    str(w["lags"]),
                    f"{w['statistic']:.1f}",
                    f"{w['p']:.2g}",
                    "yes" if w["white"] else "no",
                ]
            )
        else:
            white.append([w["name"], "", "", "", "", "", w["skipped"]])
    out = {
        "Error against the noise floor": err,
        "Error against the experiments' settings": trend,
        "Residual at harmonics of the beat frequency": harm,
        "Whiteness of the residual": white,
    }
    if a["turns"]:
        turns = [
            [
                "experiment",
                "R meas [m]",
                "R sim [m]",
                "R error [%]",
                "rate meas [rad/s]",
                "rate sim [rad/s]",
                "rate error [%]",
            ]
        ]
        turns += [
            [
                t["name"],
                _f(t.get("radius_meas_m"), ".3g"),
                _f(t.get("radius_sim_m"), ".3g"),
                _f(t.get("radius_error_percent"), "+.1f"),
                _f(t.get("heading_rate_meas"), "+.3g"),
                _f(t.get("heading_rate_sim"), "+.3g"),
                _f(t.get("heading_rate_error_percent"), "+.1f"),
            ]
            for t in a["turns"]
        ]
        out["Turns"] = turns
    return out


def report_sections(analysis: dict[str, Any], figures: list[Path]) -> list[tuple[str, list[str], list[Path]]]:
    """Sections for ``html_report.write_html``: the verdict first, then one per test with its figures.

    Parameters
    ----------
    figures : list of pathlib.Path
        What ``plots`` returned; each goes to its section by file name.
    """
    by = {Path(p).stem: Path(p) for p in figures}

    def fig(*names: str) -> list[Path]:
        return [by[n] for n in names if n in by]

    s = analysis["sentences"]
    sections = [
        ("Verdict", list(analysis["verdict"]), []),
        (
            "Error against the noise floor",
            s["error"]
            + [
                "Error: mean |v_meas - v_sim| over mean v_meas; noise floor: the error the true model "
                "would show on this data; excess = error - floor, in percentage points."
            ],
            fig("failure_errors"),
        ),
        (
            "Error against the experiments' settings",
            s["trends"]
            + [f"Least-squares slope of the excess over all runs; significant when the t-test gives p < {TREND_P:g}."],
            fig("failure_trends"),
        ),
        (
            "Residual speed over time",
            ["r = v_meas - v_sim. The grey band is ±2 std of the measurement noise on the speed."],
            fig("failure_residuals"),
        ),
        (
            "Residual at harmonics of the beat frequency",
            [x for x in s["harmonics"] if x != HARMONIC_ODD]  # the full note follows
            + [
                HARMONIC_NOTE,
                f"z = amplitude / noise level at neighbouring non-harmonic frequencies; * marks p < {HARMONIC_P:g}.",
            ],
            fig("failure_phase", "failure_harmonics"),
        ),
        ("Whiteness of the residual", s["whiteness"] + [WHITENESS_TEXT], fig("failure_whiteness")),
    ]
    if analysis["turns"]:
        sections.append(("Turns", s["turns"], fig("failure_turns")))
    sections.append(("Parameters on a bound", s["at_bound"] or ["No parameter sits on a bound."], []))
    return sections


def dumps(analysis: dict[str, Any]) -> str:
    """The analysis as strict JSON text (no NaN)."""
    return json.dumps(analysis, indent=1, allow_nan=False)


__all__ = [
    "analyse",
    "check_records",
    "dumps",
    "fit_circle",
    "harmonics",
    "heading_cosine",
    "linear_trend",
    "ljung_box",
    "phase_average",
    "plots",
    "report_sections",
    "report_tables",
    "segment",
    "turn",
    "whiteness",
]
