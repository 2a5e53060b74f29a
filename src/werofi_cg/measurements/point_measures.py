"""What fit.json reports of a tracked point (docs/design/tracked-points.md): its error and its amplitude.

Both are taken on the point's offset from the marker, o(t) = point(t) - marker(t), in the world
frame, over the samples where the point was kept (its own NaNs dropped):

    rms_error_m = sqrt(mean(|o_measured - o_model|^2))                (dx^2 + dy^2 per sample)
    amplitude   = half the range of o . n over the second half of the run,

with n(t) the unit normal to the marker's direction of travel averaged over one tail-beat
cycle (a centred mean of its velocity over 1/f), so that a turn has one too. That is the
world-frame amplitude an overhead camera sees: the head's recoil takes about 40% off the
head-frame amplitude a of docs/model.md (Actuation). Measured and modelled amplitudes use the
same samples and the same n (the measured track's), so they differ only by the point's path.
A range grows with noise (its extremes are noise's too): compare paths by ``rms_error_m``.
"""

from __future__ import annotations

import numpy as np

from werofi_cg.measurements.estimator import velocity_operator


def travel_normal(t: np.ndarray, marker: np.ndarray, frequency_hz: float) -> np.ndarray:
    """(n, 2) unit normals (+90 degrees) to the marker's velocity averaged over one cycle at ``t``.

    NaN within half a cycle of either end, where no whole cycle is centred on the sample (a
    one-sided mean would turn n by the path's curvature over half a cycle).
    """
    d = velocity_operator(t)
    v = np.column_stack([d @ marker[:, 0], d @ marker[:, 1]])
    period = 1.0 / frequency_hz
    csum = np.vstack([np.zeros(2), np.cumsum(v[:-1] * np.diff(t)[:, None], axis=0)])  # integral of v dt
    lo = np.searchsorted(t, t - period / 2, side="left")
    hi = np.searchsorted(t, t + period / 2, side="right") - 1
    span = np.maximum(t[hi] - t[lo], 1e-12)
    mean = (csum[hi] - csum[lo]) / span[:, None]
    unit = mean / np.maximum(np.hypot(mean[:, 0], mean[:, 1]), 1e-12)[:, None]
    whole = (t - period / 2 >= t[0]) & (t + period / 2 <= t[-1])
    unit[~whole] = np.nan
    return np.column_stack([-unit[:, 1], unit[:, 0]])


def rms_error(offset_measured: np.ndarray, offset_model: np.ndarray) -> float:
    """sqrt(mean(dx^2 + dy^2)) over the samples where both are finite [m]."""
    diff = offset_measured - offset_model
    kept = np.all(np.isfinite(diff), axis=1)
    return float(np.sqrt(np.mean(np.sum(diff[kept] ** 2, axis=1))))


def lateral_amplitude(t: np.ndarray, offset: np.ndarray, normal: np.ndarray) -> float:
    """Half the range of offset . normal over the second half of the run (the point's kept samples) [m]."""
    late = t >= (t[0] + t[-1]) / 2
    lateral = np.sum(offset * normal, axis=1)[late]
    lateral = lateral[np.isfinite(lateral)]
    return float((lateral.max() - lateral.min()) / 2) if lateral.size else float("nan")
