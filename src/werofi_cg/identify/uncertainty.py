"""How sure a fit is: covariance, 95% intervals, parameters the data cannot separate, noise floor.

Linear (sandwich) covariance of an M-estimator at the optimum, in theta or lambda units:

    H = sum_j c_j psi'_j J_j J_j^T,     B = LRV( c_j psi_j J_j ),     Cov = H^-1 B H^-1

J is d v_sim / d lambda at the optimum (CasADi AD through the compiled model), r the
residuals, c the time weights. For Eq. 22 (least absolute deviations) psi = sign(r) and
psi' = 2 f_j(0), the density of the residual at 0 (estimated: ``density_at_zero``); for
least squares psi = 2 r, psi' = 2. The old form, r in the score times pi/2, holds only
for independent Gaussian residuals: the speed estimator's residuals are neither
independent nor is the correlation of their signs that of their values.

LRV is the long-run covariance of the score within each experiment (``long_run_covariance``).
The estimator is a Savitzky-Golay derivative over SPEED_WINDOW_S: camera noise through it
is correlated over one whole window, with a positive lobe at short lags and a negative
lobe after, and not at all beyond (measured on synthetic data: the sign's autocorrelation
is +0.52 at one sample, -0.30 at six, below 0.01 past fourteen at 50 Hz). A Bartlett
kernel over 0.25 s weights the positive lobe more than the negative one and overstated
the score's variance 2.4-fold (9-fold with r in the score); a flat-top kernel (weight 1
up to one window, tapering to 0 over a second window, the second catching slower model
error) is within about 10% of Monte Carlo. ``score_covariance`` (Bartlett, LAG_S) is
kept for the diagnosis's effective sample size and score tests.

Intervals are lambda +- 1.96 sigma cut at the bounds ("linear"); a parameter on a
bound gets a one-sided interval from the bound. A default fit takes sigma from
``gaussian_covariance`` (the first form); ``Identification(intervals="auto")`` from
``sandwich``. Measured by ``python -m bench.coverage`` (README: Uncertainty) where the data
determine the parameters (c_m, c_d3, K_s and lateral added mass free): the first form covers
0.97-0.985, the calibrated sandwich 0.90-0.94 with intervals about 25% narrower. profile.py
replaces those a linear interval cannot be trusted for ("profile"), bootstrap.py all of them
("bootstrap"); ``Uncertainty.kind`` says which is which.

Noise floor: the error the true model would show on this data. Position noise
sigma_pos is estimated from each track's 4th differences; through the linear
speed estimator D it becomes speed noise of std sigma_pos |D_j| at sample j,
whose mean absolute value is sqrt(2/pi) times that. In percent of the mean
measured speed, as the error of MODEL.md Sec. 5.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
import scipy.sparse as sps

from werofi_cg.identify.runs import Setup, speed_noise
from werofi_cg.measurements.estimator import SPEED_WINDOW_S

IntervalKind = Literal["linear", "profile", "bootstrap"]
LAG_S = 0.25  # Bartlett lags of score_covariance (the diagnosis's effective sample size)
FLAT_S = SPEED_WINDOW_S  # long_run_covariance: full weight over one estimator window ...
TAPER_S = SPEED_WINDOW_S  # ... then down to 0 over another
CORRELATED = 0.95
FLAT = 1e-4  # smallest eigenvalue of the correlation matrix below which a direction is "flat"
Z95 = 1.959963984540054
EXCESS = 2.0  # combine: an empirical/model variance ratio above this is misfit, not scatter


@dataclass(frozen=True)
class Uncertainty:
    names: list[str]
    sigma: np.ndarray
    covariance: np.ndarray
    correlation: np.ndarray
    ci95: dict[str, tuple[float, float]]
    at_bound: list[str]
    warnings: list[str]
    kind: dict[str, IntervalKind] = field(default_factory=dict)  # which method made each ci95
    linear_ci95: dict[str, tuple[float, float]] = field(default_factory=dict)  # the sandwich's, always
    why: dict[str, str] = field(default_factory=dict)  # why a linear interval was not trusted
    bootstrap: dict | None = None  # the bootstrap's settings and spread when it made the intervals (bootstrap.py)


@dataclass(frozen=True)
class Sandwich:
    """The parts of the linear covariance (module docstring), in the units of the Jacobian given."""

    hessian: np.ndarray  # H
    score: np.ndarray  # B
    covariance: np.ndarray  # H^-1 B H^-1


def blocks(setups: list[Setup]) -> tuple[list[int], list[float]]:
    """Samples and sampling rate [Hz] of each experiment: the blocks score_covariance works within."""
    return [s.sample.shape[0] for s in setups], [1 / float(np.median(np.diff(s.t))) for s in setups]


def score_covariance(g: np.ndarray, groups: list[int], rates: list[float]) -> np.ndarray:
    """Newey-West (Bartlett, LAG_S) covariance of sum_j g_j within each experiment (g: n x k)."""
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


def long_run_covariance(g: np.ndarray, groups: list[int], rates: list[float]) -> np.ndarray:
    """Flat-top kernel covariance of sum_j g_j within each experiment, made positive semi-definite.

    A flat top up to one estimator window leaves the window's correlation unweighted, which a
    Bartlett kernel cannot (module docstring); the kernel is not positive definite itself, so
    negative eigenvalues (sampling noise of a near cancellation) are set to 0.
    """
    v = np.zeros((g.shape[1], g.shape[1]))
    start = 0
    for n, rate in zip(groups, rates):
        ge = g[start : start + n]
        flat, taper = max(1, int(round(FLAT_S * rate))), max(1, int(round(TAPER_S * rate)))
        v += ge.T @ ge
        for k in range(1, min(flat + taper, n - 1) + 1):
            c = ge[:-k].T @ ge[k:]
            v += (1.0 if k <= flat else 1 - (k - flat) / (taper + 1)) * (c + c.T)
        start += n
    evals, evecs = np.linalg.eigh((v + v.T) / 2)
    return (evecs * np.maximum(evals, 0.0)) @ evecs.T


def density_at_zero(r: np.ndarray, scale: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """f_j(0), the density of each residual at 0, for residuals r_j = scale_j z_j with z alike.

    A Gaussian kernel estimate of the z density at 0 (Silverman's bandwidth, time weights),
    divided by scale_j (the speed noise the estimator's row gives sample j). Estimated rather
    than assumed Gaussian: model error makes the residual's shape whatever it is.
    """
    scale = np.where(scale > 0, scale, 1.0)
    z = r / scale
    w = weights / weights.sum()
    mean = float(w @ z)
    sd = math.sqrt(max(float(w @ (z - mean) ** 2), 1e-300))
    q25, q75 = np.quantile(z, [0.25, 0.75])
    spread = min(sd, (q75 - q25) / 1.349) if q75 > q25 else sd
    h = 0.9 * spread * z.size ** (-0.2)
    f0 = float(w @ np.exp(-0.5 * (z / h) ** 2)) / (h * math.sqrt(2 * math.pi))
    return f0 / scale


def noise_correlation(s: Setup) -> sps.csr_matrix | None:
    """Correlation of the speed residuals camera noise alone causes in one experiment, or None.

    The speed error is the velocity noise along the motion, u_i . (D n)_i, with n white in x and
    y: Cov_ij = sigma^2 (D D^T)_ij (u_i . u_j). Zero beyond one estimator window. None when the
    data give the speed (no D).
    """
    if s.velocity is None:
        return None
    d = s.velocity
    vx, vy = d @ s.experiment.x, d @ s.experiment.y
    speed = np.maximum(np.hypot(vx, vy), 1e-12)
    ux, uy = vx / speed, vy / speed
    c = (d @ d.T).tocoo()
    diag = np.sqrt(np.maximum(c.diagonal(), 1e-300))
    rho = c.data * (ux[c.row] * ux[c.col] + uy[c.row] * uy[c.col]) / (diag[c.row] * diag[c.col])
    return sps.csr_matrix((np.clip(rho, -1.0, 1.0), (c.row, c.col)), shape=c.shape)


def noise_score_covariance(
    g: np.ndarray, setups: list[Setup], l1: bool, noise: np.ndarray | None = None
) -> np.ndarray | None:
    """B if the residuals are camera noise through the estimator (``noise_correlation``), or None.

    For L1 the score holds sign(r): E[sign r_i sign r_j] = (2/pi) arcsin(rho_ij) for Gaussian
    residuals; for least squares it holds r itself (``noise`` the per-sample std). Exact given
    the estimator, so without the sampling noise of a kernel estimate, whose near-cancellation of
    the window's positive and negative lobes makes it vary by +-40% from one data set to the next.
    """
    v = np.zeros((g.shape[1], g.shape[1]))
    start = 0
    for s in setups:
        n = s.sample.shape[0]
        rho = noise_correlation(s)
        if rho is None:
            return None
        ge = g[start : start + n]
        if l1:
            k = rho.copy()
            k.data = (2 / math.pi) * np.arcsin(k.data)
        else:
            sd = sps.diags(noise[start : start + n])
            k = sd @ rho @ sd
        v += ge.T @ (k @ ge)
        start += n
    return v


def combine(model: np.ndarray, empirical: np.ndarray) -> np.ndarray:
    """The noise model's B, plus what the residuals show beyond it (model error, slow misfit).

    In coordinates where ``model`` is the identity, the empirical B's eigenvalues scatter about 1
    when the model is right; only those above EXCESS (misfit, not scatter) add their excess.
    """
    evals, evecs = np.linalg.eigh(model)
    keep = evals > 1e-12 * max(float(evals.max()), 1e-300)
    root = evecs[:, keep] * np.sqrt(evals[keep])
    inv = evecs[:, keep] / np.sqrt(evals[keep])
    lam, q = np.linalg.eigh(inv.T @ empirical @ inv)
    extra = (q * np.where(lam > EXCESS, lam - 1.0, 0.0)) @ q.T
    return model + root @ extra @ root.T


def sandwich(
    jac: np.ndarray,
    res: np.ndarray,
    weights: np.ndarray,
    groups: list[int],
    rates: list[float],
    l1: bool,
    noise_scale: np.ndarray | None = None,
    setups: list[Setup] | None = None,
) -> Sandwich:
    """H, B and H^-1 B H^-1 (module docstring); ``noise_scale`` the per-sample speed noise.

    With ``setups``, B is the noise model's (``noise_score_covariance``) plus any excess the
    residuals show (``combine``); without, the flat-top kernel estimate alone.
    """
    scale = np.ones_like(res) if noise_scale is None else noise_scale
    if l1:
        curv = 2 * density_at_zero(res, scale, weights)
        psi = np.sign(res)
    else:
        curv, psi = np.full_like(res, 2.0), 2 * res
    h = jac.T @ (jac * (weights * curv)[:, None])
    g = (weights * psi)[:, None] * jac
    b = long_run_covariance(g, groups, rates)
    if setups is not None:
        g_model = (2 * weights)[:, None] * jac if not l1 else weights[:, None] * jac
        model = noise_score_covariance(g_model, setups, l1, scale)
        if model is not None:
            b = combine(model, b)
    h_inv = np.linalg.pinv(h)
    return Sandwich(hessian=h, score=b, covariance=h_inv @ b @ h_inv)


def default_covariance(fit: Any) -> np.ndarray:
    """The default intervals' covariance (gaussian_covariance) of a fit at its optimum, lambda units.

    ``fit`` is an identify.fit.Identification with ``jacobian_`` set (not imported: fit.py imports
    this module through intervals.py). One place for it: the fit, the bootstrap's pivot and the
    coverage study's "legacy" column must be the same covariance.
    """
    groups, rates = blocks(fit.setups_)
    return gaussian_covariance(
        fit.jacobian_, fit.residuals(), fit.problem_.weights, groups, rates, fit.objective == "l1"
    )


def gaussian_covariance(
    jac: np.ndarray, res: np.ndarray, weights: np.ndarray, groups: list[int], rates: list[float], l1: bool
) -> np.ndarray:
    """The first covariance of this project: A^-1 B A^-1 [x pi/2 for L1], A = J^T W J, B Bartlett-weighted
    over LAG_S of w r J. Kept as the default linear intervals: it overstates the score's variance
    (module docstring), which today covers a bias of the fitted estimate that the calibrated sandwich
    does not (python -m bench.coverage)."""
    a = jac.T @ (jac * weights[:, None])
    b = score_covariance((weights * res)[:, None] * jac, groups, rates)
    a_inv = np.linalg.pinv(a)
    return a_inv @ b @ a_inv * (math.pi / 2 if l1 else 1.0)


def assess(names: list[str], values: dict[str, float], bounds: dict, cov: np.ndarray) -> Uncertainty:
    """Intervals, bound flags and separability warnings from a covariance."""
    sigma = np.sqrt(np.maximum(np.diag(cov), 0.0))
    denom = np.outer(sigma, sigma)
    corr = np.divide(cov, denom, out=np.zeros_like(cov), where=denom > 0)
    ci, at_bound = {}, []
    for k, n in enumerate(names):
        v, lo_b, hi_b = values[n], bounds[n].lower, bounds[n].upper
        tol = 1e-4 * max(abs(hi_b - lo_b), 1e-12) if math.isfinite(hi_b - lo_b) else 1e-8
        half = Z95 * sigma[k]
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
    kind: dict[str, IntervalKind] = {n: "linear" for n in names}
    return Uncertainty(names, sigma, cov, corr, ci, at_bound, warnings, kind, dict(ci))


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
