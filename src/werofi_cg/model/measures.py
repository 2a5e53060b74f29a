"""The measures of a swim (MODEL.md Sec. 5): cycle means, the steady speed, the turning radius.

The steady speed U is the mean resultant speed of the marker over the last whole tail-beat
cycle, once consecutive cycle means differ by less than 0.1%; the turning radius is U over
the mean yaw rate of the last cycle.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from werofi_cg.model.compiled import CompiledModel

SETTLE_TOL = 1e-3


@dataclass(frozen=True)
class SteadySpeed:
    """Cycle-mean speeds and the steady speed taken from them."""

    U: float
    settled: bool
    change: float  # relative change between the last two cycle means
    cycle_means: np.ndarray


def cycle_means(t: np.ndarray, v: np.ndarray, frequency: float) -> np.ndarray:
    """Mean of v over each whole cycle [k/f, (k+1)/f) by the trapezoid rule on the fine grid."""
    cum = np.concatenate([[0.0], np.cumsum(np.diff(t) * (v[1:] + v[:-1]) / 2)])
    period = 1.0 / frequency
    n = int(math.floor((t[-1] - t[0]) / period + 1e-9))
    edges = t[0] + period * np.arange(n + 1)
    return np.diff(np.interp(edges, t, cum)) / period


def steady_speed(t: np.ndarray, speed: np.ndarray, frequency: float) -> SteadySpeed:
    """Steady speed U: the last whole cycle's mean, settled if it moved < 0.1% from the one before."""
    means = cycle_means(t, speed, frequency)
    if len(means) < 2:
        return SteadySpeed(float(means[-1]) if len(means) else float("nan"), False, float("inf"), means)
    change = abs(means[-1] - means[-2]) / max(abs(means[-1]), 1e-300)
    return SteadySpeed(float(means[-1]), bool(change < SETTLE_TOL), float(change), means)


def turning_radius(
    model: CompiledModel, p: np.ndarray, t_fine: np.ndarray, states: np.ndarray, u: float, freq: float
) -> float | None:
    """U over the mean yaw rate of the last whole cycle; None for a straight swim (no bias)."""
    if not (abs(p[model.index("b1")]) > 0 or abs(p[model.index("b2")]) > 0):
        return None
    period = 1.0 / freq
    k = int(math.floor(t_fine[-1] / period + 1e-9))
    if k < 1:
        return None
    return radius_over_cycle(t_fine, states[:, model.state_index("Theta")], u, (k - 1) * period, period)


def radius_over_cycle(t: np.ndarray, theta: np.ndarray, u: float, start: float, period: float) -> float:
    """U over the mean yaw rate of the cycle [start, start + period]; inf where the heading does not change."""
    dtheta = float(np.interp(start + period, t, theta) - np.interp(start, t, theta))
    return u / abs(dtheta / period) if dtheta != 0 else math.inf
