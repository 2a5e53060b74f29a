"""Parametric bootstrap intervals (``identify --bootstrap N``).

Why: where parameters trade off (added mass against fin drag, the friction coefficients
against each other) or sit on a bound, the estimator's distribution is neither normal nor
centred, and a linear interval is the wrong tool. The bootstrap draws that distribution:
replicate b simulates every identify run from the fit (its marker positions at the sample
times, from the fit's start state), adds camera noise as the synth does, iid Gaussian on x
and y with the position noise estimated from that run's own track (runs.position_noise;
on the speed column when the data give one), and refits, warm-started from the fit. The
refits run on the sweep executor (repeated.py). Replicate b draws from
``numpy.random.default_rng([seed, b])``, so the intervals are reproducible and the same on
any executor. Resampling whole experiments instead is degenerate with 4-10 unlike runs.

Interval: the studentized bootstrap (bootstrap-t). Each refit b gives its estimate and its
own linear standard error (uncertainty.gaussian_covariance, the default intervals'); on
the variance-stabilised scale u = h(theta) for a parameter with a positive lower bound
(theta itself otherwise),

    t_b = (u_b - u) / se_b,      [u - q_t(0.975) se,  u - q_t(0.025) se],

with u and se the fit's, mapped back and clipped to the bounds. h makes the standard error
constant: the refits' own (theta_b, se_b) give se ~ theta^k by a log-log fit
(``stabilising_power``), and h = theta^(1-k) / (1-k), log theta at k = 1, with
se_u = se theta^-k. That is Tibshirani's (1988) variance-stabilised bootstrap-t, with the
variance function read off the refits' standard errors instead of a nested bootstrap.
Why not log always: over the coverage study's sets the refits give k about 0.3 for c_m
and c_d3 and 1.9 for K_s, not 1 (README, Uncertainty). Why the t pivot: the
estimator's spread changes with the parameters (a c_m fitted low comes with a smaller
spread than the truth's), and a percentile interval drawn at the estimate inherits the
estimate's spread, not the truth's. That made the bias-corrected percentile interval
cover 0.70-0.85 (README). The t pivot divides each refit's error by that refit's own
standard error, so what carries over from the estimate to the truth is the pivot's
distribution, which depends on the parameters far less, and less still on a scale where
the spread does not change with the parameter.
- percentile / bias-corrected percentile: the estimate's spread (above);
- basic (2 estimate - quantiles): reflects refits piled on a bound to the wrong side of it.
The quantiles of t are its order statistics of rank (N + 1) 0.025 from either end
(``tail_ranks``). A refit without a finite positive standard error is left out. The 2.5%
tails rest on a few refits: use N >= 100 for a reported interval (``MIN_REPLICATES``
refuses fewer than 20).
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any

import numpy as np
from scipy.stats import norm

from werofi_cg.identify.repeated import run_jobs
from werofi_cg.identify.runs import position_noise, speed_noise
from werofi_cg.identify.uncertainty import Uncertainty, default_covariance
from werofi_cg.measurements.dataset import Dataset

Identification = Any  # identify.fit.Identification: not imported, fit.py imports this module

MIN_REPLICATES = 20
RECOMMENDED_REPLICATES = 100  # below it the interval's ends are refits of rank 1 or 2, and as noisy as those
Z95 = 1.959963984540054
METHOD = "studentized (bootstrap-t; variance-stabilised scale for positive parameters)"
# se ~ theta^k outside this: a slope the refits cannot support (1: log, 0: theta itself, 2: 1/theta).
POWER_RANGE = (0.0, 2.0)


def replicate(fit: Identification, index: int) -> Dataset:
    """Replicate ``index``: the identify runs simulated from the fit with new camera noise (docstring)."""
    rng = np.random.default_rng([fit.seed, index])
    experiments = []
    for e in fit.experiments_:
        if e["role"] != "identify":
            continue
        s = e["setup"]
        exp = s.experiment
        pos = e["pos_sim"]
        draw = rng.normal(0.0, 1.0, size=(pos.shape[0], 2))
        sigma = position_noise(exp.t, exp.x, exp.y)
        changes: dict[str, Any] = {"x": pos[:, 0] + sigma * draw[:, 0], "y": pos[:, 1] + sigma * draw[:, 1]}
        if exp.speed is not None:  # the data's own speed: noise of its measured level on the model's speed
            changes["speed"] = np.abs(e["v_sim"] + speed_noise(s) * draw[:, 0])
        experiments.append(dataclasses.replace(exp, **changes))
    return Dataset(name=f"bootstrap replicate {index}", root=Path("."), experiments=tuple(experiments))


def _refit(job: tuple) -> np.ndarray | None:
    """One replicate refitted from the fit: its parameters then their linear standard errors, or None."""
    options, dataset, generated = job
    from werofi_cg.model.compiled import compiled

    try:
        refit = options.fit(dataset, compiled(Path(generated)))
    except RuntimeError:  # fit.FitError (not imported: fit.py imports this module) or a failed evaluation
        return None
    return np.concatenate([[refit.params_[n] for n in refit.names_], refit.uncertainty_.sigma])


def refits(fit: Identification, executor: Any = None) -> tuple[np.ndarray, np.ndarray, int]:
    """The ``bootstrap`` refits: estimates and standard errors (rows, ``names_`` order), and the failures."""
    options = fit.variant(
        start=dict(fit.params_), multistart=0, bootstrap=0, intervals="linear", check_linear=False, verbose=False
    )
    generated = str(fit.model_.generated)
    jobs = [(options, replicate(fit, b), generated) for b in range(fit.bootstrap)]
    out = run_jobs(_refit, jobs, executor)
    n = len(fit.names_)
    rows = np.vstack([r for r in out if r is not None]) if any(r is not None for r in out) else np.zeros((0, 2 * n))
    return rows[:, :n], rows[:, n:], len(out) - rows.shape[0]


def linear_sigma(fit: Identification) -> np.ndarray:
    """The fit's standard errors as its refits compute them (the default linear covariance)."""
    return np.sqrt(np.maximum(np.diag(default_covariance(fit)), 0.0))


def tail_ranks(t: np.ndarray, alpha: float) -> tuple[float, float]:
    """The order statistics of rank k = floor((n + 1) alpha) from either end of sorted ``t`` (k >= 1).

    Why not ``np.quantile``: a new draw falls between the k-th smallest and the k-th largest of n
    with probability (n + 1 - 2k) / (n + 1), so rank (n + 1) alpha is the one that holds 1 - 2 alpha.
    Linear interpolation at alpha n sits one rank inward for n = 40, where it holds 0.90, not 0.95.
    """
    n = t.size
    k = max(1, tail_rank(n, alpha))
    return float(t[k - 1]), float(t[n - k])


def tail_rank(n: int, alpha: float) -> int:
    """floor((n + 1) alpha): the rank ``tail_ranks`` takes from either end of n, where at least 1."""
    return math.floor((n + 1) * alpha)


def usable(samples: np.ndarray, ses: np.ndarray, positive: bool = False) -> np.ndarray:
    """The refits a pivot can use: a finite estimate (above 0 if ``positive``) with a finite positive standard error."""
    keep = np.isfinite(samples) & np.isfinite(ses) & (ses > 0)
    return keep & (samples > 0) if positive else keep


def stabilising_power(samples: np.ndarray, ses: np.ndarray) -> float:
    """k of se(theta) ~ theta^k over the refits (log-log least squares), clipped to POWER_RANGE; 1 if undetermined."""
    keep = (samples > 0) & (ses > 0)
    x, y = np.log(samples[keep]), np.log(ses[keep])
    if x.size < 3 or np.ptp(x) < 1e-9:
        return 1.0
    k = float(np.polyfit(x, y, 1)[0])
    return float(np.clip(k, *POWER_RANGE)) if math.isfinite(k) else 1.0


def _h(theta: np.ndarray | float, power: float) -> np.ndarray:
    """The scale u = h(theta) on which se(theta) ~ theta^power is constant: log, or theta^(1-k) / (1-k)."""
    theta = np.asarray(theta, dtype=float)
    return np.log(theta) if abs(power - 1.0) < 1e-9 else theta ** (1.0 - power) / (1.0 - power)


def from_pivot_scale(u: np.ndarray, power: float | None) -> np.ndarray:
    """theta of u = h(theta); past the end of h's range, 0 or inf (the caller clips to the bounds)."""
    u = np.asarray(u, dtype=float)
    if power is None:
        return u
    if abs(power - 1.0) < 1e-9:
        return np.exp(u)
    z = (1.0 - power) * u
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(z > 0, np.abs(z) ** (1.0 / (1.0 - power)), 0.0 if power < 1.0 else np.inf)


def on_pivot_scale(
    estimate: float, se: float, samples: np.ndarray, ses: np.ndarray, power: float | None
) -> tuple[float, float, np.ndarray, np.ndarray]:
    """Estimate, its standard error, the refits and theirs on u = h(theta) (``power``; 1: log) or theta (None)."""
    if power is None:
        return estimate, se, samples, ses
    return float(_h(estimate, power)), se * estimate**-power, _h(samples, power), ses * samples**-power


def t_interval(
    estimate: float,
    se: float,
    samples: np.ndarray,
    ses: np.ndarray,
    bounds: tuple[float, float],
    z: float = Z95,
) -> tuple[float, float]:
    """The studentized bootstrap interval about ``estimate`` (module docstring), inside ``bounds``."""
    lo_b, hi_b = bounds
    keep = usable(samples, ses, positive=lo_b > 0)
    samples, ses = samples[keep], ses[keep]
    if samples.size < 2 or not (math.isfinite(se) and se > 0):
        return float(lo_b), float(hi_b)
    power = stabilising_power(samples, ses) if lo_b > 0 else None
    u, se_u, u_b, se_b = on_pivot_scale(estimate, se, samples, ses, power)
    q_lo, q_hi = tail_ranks(np.sort((u_b - u) / se_b), norm.cdf(-z))
    ends = from_pivot_scale(np.array([u - q_hi * se_u, u - q_lo * se_u]), power)
    return float(np.clip(ends[0], lo_b, hi_b)), float(np.clip(ends[1], lo_b, hi_b))


def apply_bootstrap(fit: Identification, executor: Any = None) -> Uncertainty:
    """The fit's uncertainty with bootstrap intervals for every free parameter (kind "bootstrap")."""
    unc = fit.uncertainty_
    samples, ses, failed = refits(fit, executor)
    ci, kind = dict(unc.ci95), dict(unc.kind)
    warnings = list(unc.warnings)
    se = linear_sigma(fit)
    if samples.shape[0] >= MIN_REPLICATES:
        bounds = zip(fit.problem_.lower * fit.problem_.scale, fit.problem_.upper * fit.problem_.scale)
        for k, (name, bound) in enumerate(zip(fit.names_, bounds)):
            n_usable = int(np.sum(usable(samples[:, k], ses[:, k])))
            if n_usable < MIN_REPLICATES or not (math.isfinite(se[k]) and se[k] > 0):
                warnings.append(f"bootstrap: {name} has {n_usable} refits with a standard error; it stays linear")
                continue
            ci[name] = t_interval(fit.params_[name], float(se[k]), samples[:, k], ses[:, k], bound)
            kind[name] = "bootstrap"
        n = samples.shape[0]
        rank = tail_rank(n, norm.cdf(-Z95))
        if rank < 1:  # the tails are the extremes
            warnings.append(
                f"bootstrap: with {n} refits the tails are their extremes, which hold {(n - 1) / (n + 1):.3f}, "
                "not 0.95: use N >= 39 (100 recommended)"
            )
        elif n < RECOMMENDED_REPLICATES:
            warnings.append(
                f"bootstrap: with {n} refits the interval's ends rest on the refits of rank {rank} from either end; "
                f"use N >= {RECOMMENDED_REPLICATES} for an interval to report"
            )
    else:
        warnings.append(
            f"bootstrap: only {samples.shape[0]} of {fit.bootstrap} refits converged; the intervals stay linear"
        )
    if failed:
        warnings.append(f"bootstrap: {failed} of {fit.bootstrap} refits did not converge and are left out")
    spread = samples.std(axis=0, ddof=1) if samples.shape[0] > 1 else np.full(len(fit.names_), math.nan)
    record = {
        "replicates": int(fit.bootstrap),
        "converged": int(samples.shape[0]),
        "seed": int(fit.seed),
        "method": METHOD,
        "noise": "iid Gaussian on x, y at each run's estimated position noise (as the synth)",
        "sd": {n: float(v) for n, v in zip(fit.names_, spread)},
        # the pivot's standard errors and the refits themselves, for a histogram or another interval
        "pivot_se": {n: float(v) for n, v in zip(fit.names_, se)},
        "estimates": {n: samples[:, k].tolist() for k, n in enumerate(fit.names_)},
        "standard_errors": {n: ses[:, k].tolist() for k, n in enumerate(fit.names_)},
    }
    return dataclasses.replace(unc, ci95=ci, kind=kind, warnings=warnings, bootstrap=record)


__all__ = [
    "METHOD",
    "POWER_RANGE",
    "MIN_REPLICATES",
    "RECOMMENDED_REPLICATES",
    "apply_bootstrap",
    "from_pivot_scale",
    "linear_sigma",
    "on_pivot_scale",
    "refits",
    "replicate",
    "stabilising_power",
    "t_interval",
    "tail_rank",
    "tail_ranks",
    "usable",
]
