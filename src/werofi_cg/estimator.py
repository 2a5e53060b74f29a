"""The speed estimator shared by measured and simulated marker tracks (DATA.md).

A Savitzky-Golay derivative is linear in the positions, so it is kept as a sparse
matrix D (vx = D x, vy = D y): the identification applies exactly the same D to
the simulated track inside the NLP, where CasADi differentiates through it.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sps
from scipy.signal import savgol_coeffs, savgol_filter

SPEED_WINDOW_S = 0.1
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


def estimate_speed(t: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Estimate a marker's resultant speed from its sampled track.

    Measured tracks without a ``speed`` column, and the simulated marker tracks they
    are compared with, both go through this one function, so that its smoothing
    cancels in the comparison (DATA.md). For the filter to be truly identical, call
    it on the simulated track *sampled at the measured times*: the window is a fixed
    0.1 s, but its response still depends a little on the sampling rate (below).

    Method: a Savitzky-Golay derivative (``scipy.signal.savgol_filter``,
    ``deriv=1``, polyorder 3, ``mode="interp"``) of x and y on a uniform grid,
    ``speed = hypot(vx, vy)``. The window is 0.1 s of samples rounded to an odd
    number, at least 5 (at most the track length). If the steps deviate from their
    median by more than 1%, x and y are first resampled by linear interpolation
    onto a uniform grid spanning t with (nearly) the median step, and vx, vy are
    interpolated back to t.

    Why these choices: the speed of a swimming fish oscillates at twice the tail-beat
    frequency, 2f = 2-10 Hz for the paper's 1-5 Hz, and that ripple is part of what
    Eq. 22 fits, so the filter must pass it. A cubic over 0.1 s follows it (gain
    relative to the exact derivative 0.998 at 4 Hz and 0.93 at 10 Hz for 50 Hz
    sampling, 0.99 and 0.84 for 300 Hz) while, at camera rates above 50 Hz, it
    averages several samples and so suppresses sample-to-sample pixel noise far
    better than a plain difference; a longer window would cut into the 2f ripple.
    Fixing the window in seconds rather than samples keeps the response in Hz
    nearly independent of the sampling rate. The first and last half-window come
    from a one-sided cubic fit (``mode="interp"``) and are less accurate (about 5%
    of the ripple amplitude for a 4 Hz ripple at 50 Hz, against 0.2% inside).

    Measured -3 dB point of the derivative (gain relative to an exact
    derivative): 15.3 Hz at 50 Hz sampling. There the window is only 5 samples and
    the filter is the 5-point central difference (-x[k+2] + 8x[k+1] - 8x[k-1]
    + x[k-2]) / 12h: it has a zero at the Nyquist frequency but hardly smooths below
    it, so white position noise sigma becomes speed noise of about 0.95 sigma / h
    (0.71 sigma / h for a plain central difference).
    At 60-300 Hz sampling (windows 7-31 samples) the -3 dB point is 11.6-12.1 Hz
    and the noise gain falls as the window grows (0.05 sigma / h at 300 Hz).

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
