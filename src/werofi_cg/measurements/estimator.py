"""The speed estimator shared by measured and simulated marker tracks (DATA.md).

A Savitzky-Golay derivative is linear in the positions, so it is kept as a sparse
matrix D (vx = D x, vy = D y): the identification applies exactly the same D to
the simulated track inside the NLP, where CasADi differentiates through it.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sps
from scipy.signal import savgol_coeffs, savgol_filter

SPEED_WINDOW_S = 0.3
SPEED_POLYORDER = 3
UNIFORM_JITTER = 0.01


def _check(t: np.ndarray) -> np.ndarray:
    t = np.asarray(t, dtype=float)
    if t.ndim != 1:
        raise ValueError("estimate_speed: t must be a 1-D array")
    if t.size < 5:
        raise ValueError(f"estimate_speed: need at least 5 samples, got {t.size}")
    if not np.all(np.isfinite(t)):
        raise ValueError("estimate_speed: t, x, y must be finite")
    if np.any(np.diff(t) <= 0):
        raise ValueError("estimate_speed: t must be strictly increasing")
    return t


def _window(step: float, n: int) -> int:
    window = round(SPEED_WINDOW_S / step)
    window = max(window + (window % 2 == 0), 5)
    if window > n:
        window = n - (n % 2 == 0)  # largest odd length that fits
    return window


def _uniform_operator(n: int, step: float) -> sps.csr_matrix:
    """savgol_filter(., window, 3, deriv=1, delta=step, mode="interp") as an n x n sparse matrix."""
    window = _window(step, n)
    half = window // 2
    # Edge rows come from the polynomial fitted to the first/last window samples only.
    edge = savgol_filter(np.eye(window), window, SPEED_POLYORDER, deriv=1, delta=step, axis=0, mode="interp")
    coef = savgol_coeffs(window, SPEED_POLYORDER, deriv=1, delta=step, use="dot")
    rows, cols, vals = [], [], []
    for k in range(n):
        if k < half:
            cs, vs = np.arange(window), edge[k]
        elif k >= n - half:
            cs, vs = np.arange(n - window, n), edge[window - (n - k)]
        else:
            cs, vs = np.arange(k - half, k + half + 1), coef
        rows.append(np.full(window, k))
        cols.append(cs)
        vals.append(vs)
    return sps.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(n, n))


def _interp_matrix(x_new: np.ndarray, x_old: np.ndarray) -> sps.csr_matrix:
    """np.interp(x_new, x_old, .) as a sparse matrix."""
    j = np.clip(np.searchsorted(x_old, x_new, side="right") - 1, 0, x_old.size - 2)
    w = np.clip((x_new - x_old[j]) / (x_old[j + 1] - x_old[j]), 0.0, 1.0)
    rows = np.repeat(np.arange(x_new.size), 2)
    cols = np.column_stack([j, j + 1]).ravel()
    vals = np.column_stack([1 - w, w]).ravel()
    return sps.csr_matrix((vals, (rows, cols)), shape=(x_new.size, x_old.size))


def velocity_operator(t: np.ndarray) -> sps.csr_matrix:
    """The sparse matrix D with (vx, vy) = (D x, D y) for samples at times ``t``."""
    t = _check(t)
    dt = np.diff(t)
    step = float(np.median(dt))
    if np.max(np.abs(dt - step)) <= UNIFORM_JITTER * step:
        return _uniform_operator(t.size, step)
    # A grid that ends exactly at t[-1] avoids extrapolating at the last sample.
    n = max(round((t[-1] - t[0]) / step) + 1, 5)
    grid = np.linspace(t[0], t[-1], n)
    forward = _interp_matrix(grid, t)
    back = _interp_matrix(t, grid)
    return (back @ _uniform_operator(n, float(grid[1] - grid[0])) @ forward).tocsr()


def trapezoid_weights(t: np.ndarray) -> np.ndarray:
    """Each sample's share [s] of a time integral: sum_j w_j e_j ~ integral e dt (Eq. 22's error)."""
    dt = np.diff(t)
    w = np.zeros_like(t)
    w[:-1] += dt / 2
    w[1:] += dt / 2
    return w


def estimate_speed(t: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Estimate a marker's resultant speed from its sampled track.

    Measured tracks without a ``speed`` column, and the simulated marker tracks they
    are compared with, both go through this one function (as the sparse operator
    ``velocity_operator``), so that its smoothing cancels in the comparison (DATA.md).

    Method: a Savitzky-Golay derivative (polyorder 3, ``mode="interp"``) of x and y
    over a window of SPEED_WINDOW_S = 0.3 s (an odd number of samples, at least 5)
    on a uniform grid, ``speed = hypot(vx, vy)``. If the steps deviate from their
    median by more than 1%, x and y are first resampled by linear interpolation
    onto a uniform grid spanning t, and vx, vy are interpolated back to t.

    Why 0.3 s: because both tracks are filtered alike, the filter may smooth the
    speed ripple (at twice the tail-beat frequency) without biasing the fit; what it
    must do is keep camera noise from dominating the comparison. Measured with
    ``velocity_operator``: at 50 Hz sampling, white position noise sigma becomes
    velocity noise of std 0.152 sigma/h (0.0076 m/s per mm), against 0.95 sigma/h for
    a 0.1 s window; the -3 dB point is 4.23 Hz at 50 Hz sampling and 4.12 Hz at
    300 Hz (gain 0.98 at 2 Hz, 0.75 at 4 Hz). A cubic differentiates polynomials up
    to degree 3 exactly, ends included.

    Parameters
    ----------
    t : numpy.ndarray
        Sample times [s], strictly increasing, at least 5 of them.
    x, y : numpy.ndarray
        Marker positions [m] at ``t``.

    Returns
    -------
    numpy.ndarray
        Speed [m/s] at ``t``.

    Raises
    ------
    ValueError
        If the arrays differ in length, are too short, not finite, or t is not
        strictly increasing.
    """
    t = _check(t)
    x, y = (np.asarray(a, dtype=float) for a in (x, y))
    if not (x.ndim == y.ndim == 1 and t.size == x.size == y.size):
        raise ValueError("estimate_speed: t, x, y must be 1-D arrays of equal length")
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y))):
        raise ValueError("estimate_speed: t, x, y must be finite")
    d = velocity_operator(t)
    return np.hypot(d @ x, d @ y)
