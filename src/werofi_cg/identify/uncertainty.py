"""How sure a fit is: covariance, 95% intervals, parameters the data cannot separate, noise floor.

Covariance (Gauss-Newton / Fisher approximation at the optimum, sandwich form):

    A = J^T W J,   B = sum_e sum_{|k| <= L} (1 - |k|/(L+1)) sum_j g_ej g_e(j+k)^T,
    g_ej = w_ej r_ej J_ej^T,   Cov = A^-1 B A^-1   [x pi/2 for the L1 objective]

J is d v_sim / d lambda at the optimum (CasADi AD through the compiled model), r
the residuals, w the time weights. B is the Newey-West (Bartlett) estimate of the
score's covariance within each experiment: the speed estimator and slow model
error make neighbouring residuals correlated, and plain (J^T J)^-1 s^2 would
then be far too optimistic. L is LAG_S seconds of samples. For Eq. 22 (least
absolute deviations) the covariance of Gaussian errors is pi/2 times that of
least squares. Intervals are lambda +- 1.96 sigma, cut at the bounds; a
parameter on a bound gets a one-sided interval from the bound.

Noise floor: the error the true model would show on this data. Position noise
sigma_pos is estimated from each track's 4th differences; through the linear
speed estimator D it becomes speed noise of std sigma_pos |D_j| at sample j,
whose mean absolute value is sqrt(2/pi) times that. In percent of the mean
measured speed, as the error of MODEL.md Sec. 5.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from werofi_cg.identify.runs import Setup, speed_noise

LAG_S = 0.25
CORRELATED = 0.95
FLAT = 1e-4  # smallest eigenvalue of the correlation matrix below which a direction is "flat"


@dataclass(frozen=True)
class Uncertainty:
    names: list[str]
    sigma: np.ndarray
    covariance: np.ndarray
    correlation: np.ndarray
    ci95: dict[str, tuple[float, float]]
    at_bound: list[str]
    warnings: list[str]


def blocks(setups: list[Setup]) -> tuple[list[int], list[float]]:
    """Samples and sampling rate [Hz] of each experiment: the blocks score_covariance works within."""
    return [s.sample.shape[0] for s in setups], [1 / float(np.median(np.diff(s.t))) for s in setups]


def score_covariance(g: np.ndarray, groups: list[int], rates: list[float]) -> np.ndarray:
    """Newey-West (Bartlett) covariance of sum_j g_j within each experiment (g: n x k)."""
    v = np.zeros((g.shape[1], g.shape[1]))
    start = 0
    for n, rate in zip(groups, rates):
        ge = g[start : start + n]
        lag = max(1, int(round(LAG_S * rate)))
        v += ge.T @ ge
        for k in range(1, min(lag, n - 1) + 1):
            c = ge[:-k].T @ ge[k:]
            v += (1 - k / (lag + 1)) * (c + c.T)
        start += n
    return v


def covariance(
    jac: np.ndarray, res: np.ndarray, weights: np.ndarray, groups: list[int], rates: list[float], l1: bool
) -> np.ndarray:
    """Sandwich covariance of the fitted parameters (module docstring)."""
    a = jac.T @ (jac * weights[:, None])
    b = score_covariance((weights * res)[:, None] * jac, groups, rates)
    a_inv = np.linalg.pinv(a)
    cov = a_inv @ b @ a_inv
    return cov * (math.pi / 2 if l1 else 1.0)


def assess(names: list[str], values: dict[str, float], bounds: dict, cov: np.ndarray) -> Uncertainty:
    """Intervals, bound flags and separability warnings from a covariance."""
    sigma = np.sqrt(np.maximum(np.diag(cov), 0.0))
    denom = np.outer(sigma, sigma)
    corr = np.divide(cov, denom, out=np.zeros_like(cov), where=denom > 0)
    ci, at_bound = {}, []
    for k, n in enumerate(names):
        v, lo_b, hi_b = values[n], bounds[n].lower, bounds[n].upper
        tol = 1e-4 * max(abs(hi_b - lo_b), 1e-12) if math.isfinite(hi_b - lo_b) else 1e-8
        half = 1.96 * sigma[k]
        if abs(v - lo_b) <= tol:
            at_bound.append(n)
            ci[n] = (lo_b, min(hi_b, v + half))
        elif abs(v - hi_b) <= tol:
            at_bound.append(n)
            ci[n] = (max(lo_b, v - half), hi_b)
        else:
            ci[n] = (max(lo_b, v - half), min(hi_b, v + half))
    warnings = []
    for i in range(len(names)):
        for j in range(i + 1, len(names)):
            if abs(corr[i, j]) > CORRELATED:
                warnings.append(
                    f"{names[i]} and {names[j]} are correlated ({corr[i, j]:+.3f}): the data hardly separate them"
                )
    free = [k for k, n in enumerate(names) if n not in at_bound]
    if len(free) > 1:
        sub = corr[np.ix_(free, free)]
        evals, evecs = np.linalg.eigh(sub)
        for val, vec in zip(evals, evecs.T):
            if val < FLAT:
                top = np.argsort(-np.abs(vec))[:3]
                combo = " ".join(f"{vec[t]:+.2f}*{names[free[t]]}" for t in top)
                warnings.append(f"flat direction (eigenvalue {val:.1e}): {combo} is not determined by the data")
    for n in at_bound:
        warnings.append(f"{n} sits on a bound: its interval is one-sided; the model may miss an effect")
    return Uncertainty(names, sigma, cov, corr, ci, at_bound, warnings)


def error_percent(s: Setup, v_sim: np.ndarray) -> float:
    """Mean |v_meas - v_sim| over mean v_meas, time-weighted, in percent (MODEL.md Sec. 5)."""
    return float(100 * np.sum(s.weights * np.abs(s.v_meas - v_sim)) / np.sum(s.weights * s.v_meas))


def noise_floor(setups: list[Setup]) -> tuple[float, list[float]]:
    """Overall and per-experiment noise floor in percent (module docstring)."""
    per, num, den = [], 0.0, 0.0
    for s in setups:
        expected = math.sqrt(2 / math.pi) * speed_noise(s)
        n_e, d_e = float(np.sum(s.weights * expected)), float(np.sum(s.weights * s.v_meas))
        per.append(100 * n_e / d_e)
        num, den = num + n_e, den + d_e
    return 100 * num / den, per
