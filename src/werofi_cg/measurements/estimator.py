"""The speed estimator shared by measured and simulated marker tracks (DATA.md).

A Savitzky-Golay derivative is linear in the positions, so it is kept as a sparse
matrix D (vx = D x, vy = D y): the identification applies exactly the same D to
the simulated track inside the NLP, where CasADi differentiates through it.
Irregular times (dropped frames, jitter, gaps) get the same local cubic fit over
the actual times; gaps split the track (``find_gaps``).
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


def _canonical(m: sps.spmatrix) -> sps.csr_matrix:
    """CSR with sorted indices and no duplicates: what ``casadi.DM`` requires of ``.T.tocsc()``."""
    m = sps.csr_matrix(m)
    m.sum_duplicates()  # also sorts the indices
    m.sort_indices()
    return m


def _gap_threshold(t: np.ndarray) -> float:
    # An interval the estimator's window cannot bridge: longer than SPEED_WINDOW_S and
    # than the window the median step implies (at low rates 5 samples span more).
    step = float(np.median(np.diff(t)))
    return max(SPEED_WINDOW_S, (_window(step, max(t.size, 5)) - 1) * step)


def _gap_mask(t: np.ndarray) -> np.ndarray:
    """True for each interval t[i] -> t[i+1] that is a gap."""
    t = np.asarray(t, dtype=float)
    if t.size < 2:
        return np.zeros(0, dtype=bool)
    return np.diff(t) > _gap_threshold(t)


def find_gaps(t: np.ndarray) -> tuple[tuple[float, float], ...]:
    """(start, end) times [s] of the gaps in ``t``: intervals longer than the estimator's window.

    The speed estimator fits no polynomial across a gap and the trapezoid weights
    give a gap no weight, so the speed comparison is split there.
    """
    t = np.asarray(t, dtype=float)
    return tuple((float(t[i]), float(t[i + 1])) for i in np.flatnonzero(_gap_mask(t)))


def segments(t: np.ndarray) -> list[tuple[int, int]]:
    """[start, stop) index ranges of the runs of samples between gaps (``find_gaps``)."""
    cuts = np.flatnonzero(_gap_mask(t)) + 1
    edges = [0, *cuts.tolist(), t.size]
    return list(zip(edges[:-1], edges[1:], strict=True))


def _windows(ts: np.ndarray, span: float, margin: float) -> tuple[np.ndarray, np.ndarray]:
    """[lo, hi) sample indices of each sample's window within one segment ``ts``.

    The window is t_k +- span/2, shifted to stay inside the segment (one-sided at its
    ends, as savgol's ``mode="interp"`` fits the first/last window), and widened by
    samples to at least 5 (a cubic plus one) where dropped frames thinned it. The
    ``margin`` (half a median step) puts the window's edges between samples, so that
    jittered times do not flip samples in and out of it.
    """
    n = ts.size
    centre_lo = ts - span / 2
    lo_t = np.where(centre_lo < ts[0], ts[0], centre_lo - margin)
    hi_t = np.where(centre_lo < ts[0], ts[0] + span + margin, ts + span / 2 + margin)
    late = ts + span / 2 > ts[-1]
    lo_t = np.where(late, np.maximum(ts[-1] - span - margin, ts[0]), lo_t)
    hi_t = np.where(late, ts[-1], hi_t)
    lo = np.searchsorted(ts, lo_t, side="left")
    hi = np.searchsorted(ts, hi_t, side="right")
    need = min(SPEED_POLYORDER + 2, n)
    short = hi - lo < need
    if short.any():
        k = np.flatnonzero(short)
        lo[k] = np.clip(k - need // 2, 0, n - need)
        hi[k] = lo[k] + need
    return lo, hi


def _local_fit_rows(ts: np.ndarray, step: float, block: int = 2048) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Rows, columns, values of the local-cubic derivative at each sample of segment ``ts``.

    Row k: the least-squares polynomial of degree min(3, m - 1) through the m samples of
    its window, in s = (t - t_k) / half, differentiated at s = 0: pinv(V)[1] / half. The
    window spans what the uniform filter spans at the median ``step``, so that regular
    stretches of an irregular track see the same filter as a regular track.
    """
    n = ts.size
    half = (_window(step, n) // 2) * step
    lo, hi = _windows(ts, 2 * half, 0.5 * step)
    degree = min(SPEED_POLYORDER, n - 1)
    rows, cols, vals = [], [], []
    for b in range(0, n, block):  # blocks bound the (block, width, degree + 1) arrays
        k = np.arange(b, min(b + block, n))
        width = int((hi[k] - lo[k]).max())
        idx = lo[k, None] + np.arange(width)[None, :]
        mask = idx < hi[k, None]
        idx = np.minimum(idx, n - 1)
        s = (ts[idx] - ts[k, None]) / half
        v = np.where(mask[..., None], s[..., None] ** np.arange(degree + 1), 0.0)
        coef = np.linalg.pinv(v)[:, 1, :] / half if degree >= 1 else np.zeros_like(s)
        rows.append(np.broadcast_to(k[:, None], idx.shape)[mask])
        cols.append(idx[mask])
        vals.append(coef[mask])
    return np.concatenate(rows), np.concatenate(cols), np.concatenate(vals)


def _irregular_operator(t: np.ndarray, step: float) -> sps.csr_matrix:
    """The Savitzky-Golay derivative generalised to the actual times, segment by segment."""
    rows, cols, vals = [], [], []
    for a, b in segments(t):
        if b - a == 1:  # an isolated sample: no derivative (its trapezoid weight is 0)
            continue
        r, c, v = _local_fit_rows(t[a:b], step)
        rows.append(r + a)
        cols.append(c + a)
        vals.append(v)
    n = t.size
    if not rows:
        return sps.csr_matrix((n, n))
    data = (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols)))
    return _canonical(sps.coo_matrix(data, shape=(n, n)))


def velocity_operator(t: np.ndarray) -> sps.csr_matrix:
    """The sparse matrix D with (vx, vy) = (D x, D y) for samples at times ``t``.

    Canonical CSR (sorted indices, no duplicates), as ``casadi.DM`` needs.
    """
    t = _check(t)
    dt = np.diff(t)
    step = float(np.median(dt))
    if np.max(np.abs(dt - step)) <= UNIFORM_JITTER * step:
        return _canonical(_uniform_operator(t.size, step))
    return _irregular_operator(t, step)


def trapezoid_weights(t: np.ndarray) -> np.ndarray:
    """Each sample's share [s] of a time integral: sum_j w_j e_j ~ integral e dt (Eq. 22's error).

    A gap (``find_gaps``) is not integrated across: its interval has weight 0.
    """
    t = np.asarray(t, dtype=float)
    dt = np.diff(t)
    dt = np.where(_gap_mask(t), 0.0, dt)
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
    over a window of SPEED_WINDOW_S = 0.3 s (an odd number of samples, at least 5),
    ``speed = hypot(vx, vy)``. If the steps deviate from their median by more than
    1% (dropped frames, jitter, gaps), the same filter is generalised to the actual
    times: at each sample a least-squares cubic in time over the samples within the
    uniform filter's half-width (0.14 s at 50 Hz), differentiated there; windows are
    one-sided at the ends. Gaps longer than the window (``find_gaps``) split the
    track into segments, and no window crosses a gap. On uniform times this is the
    uniform filter exactly; it stays linear in x and y (a sparse operator).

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
        Sample times [s], strictly increasing, at least 5 of them (any spacing).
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
