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

Interval: the bias-corrected percentile interval (Efron's BC) of the N refits,

    z0 = Phi^-1(share of refits below the estimate, ties counted half),
    [q(Phi(2 z0 - 1.96)), q(Phi(2 z0 + 1.96))],   q the refits' quantiles.

Chosen over the alternatives for what this model does:
- percentile: keeps the bounds and is invariant under any monotone reparametrisation, but a
  median-biased estimator (the valley's far side pulls refits one way) shifts it by the bias
  instead of correcting it; BC keeps both properties and removes the median bias;
- basic (2 estimate - quantiles): corrects the bias but reflects refits piled on a bound to
  the wrong side of it (an estimate on a bound gets a zero-width interval);
- studentized: needs a standard error per refit, and the linear one is what fails here.
BC assumes a monotone transform makes the estimator normal with constant variance; it
ignores the acceleration (no jackknife over 4-10 unlike runs). Its 2.5% tails rest on a
few refits: use N >= 100 for a reported interval (``MIN_REPLICATES`` refuses fewer than 20).

Not yet calibrated (python -m bench.coverage --intervals bootstrap, README: Uncertainty): over
20 sets its intervals are about 60% as wide as the default linear ones and cover 0.70-0.85,
because the estimator's spread at the estimate is not its spread at the truth.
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
from werofi_cg.identify.uncertainty import Uncertainty
from werofi_cg.measurements.dataset import Dataset

Identification = Any  # identify.fit.Identification: not imported, fit.py imports this module

MIN_REPLICATES = 20
Z95 = 1.959963984540054
METHOD = "bias-corrected percentile"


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
    """One replicate refitted from the fit; its parameters in ``names_`` order, or None if it failed."""
    options, dataset, generated = job
    from werofi_cg.model.compiled import compiled

    try:
        refit = options.fit(dataset, compiled(Path(generated)))
    except RuntimeError:  # fit.FitError (not imported: fit.py imports this module) or a failed evaluation
        return None
    return np.array([refit.params_[n] for n in refit.names_])


def refits(fit: Identification, executor: Any = None) -> tuple[np.ndarray, int]:
    """The fit's ``bootstrap`` refits (rows in ``names_`` order, failures dropped) and the failures."""
    options = fit.variant(start=dict(fit.params_), multistart=0, bootstrap=0, intervals="linear", verbose=False)
    generated = str(fit.model_.generated)
    jobs = [(options, replicate(fit, b), generated) for b in range(fit.bootstrap)]
    out = run_jobs(_refit, jobs, executor)
    rows = [r for r in out if r is not None]
    return (np.vstack(rows) if rows else np.zeros((0, len(fit.names_)))), len(out) - len(rows)


def bc_interval(estimate: float, samples: np.ndarray, z: float = Z95) -> tuple[float, float]:
    """The bias-corrected percentile interval of ``samples`` about ``estimate`` (module docstring)."""
    samples = np.sort(samples[np.isfinite(samples)])
    n = samples.size
    below = (np.sum(samples < estimate) + 0.5 * np.sum(samples == estimate)) / n
    below = min(max(below, 0.5 / n), 1 - 0.5 / n)  # a finite z0 when every refit lies on one side
    z0 = norm.ppf(below)
    lo_q, hi_q = norm.cdf(2 * z0 - z), norm.cdf(2 * z0 + z)
    return float(np.quantile(samples, lo_q)), float(np.quantile(samples, hi_q))


def apply_bootstrap(fit: Identification, executor: Any = None) -> Uncertainty:
    """The fit's uncertainty with bootstrap intervals for every free parameter (kind "bootstrap")."""
    unc = fit.uncertainty_
    samples, failed = refits(fit, executor)
    ci, kind = dict(unc.ci95), dict(unc.kind)
    warnings = list(unc.warnings)
    if samples.shape[0] >= MIN_REPLICATES:
        for k, name in enumerate(fit.names_):
            ci[name] = bc_interval(fit.params_[name], samples[:, k])
            kind[name] = "bootstrap"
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
    }
    return dataclasses.replace(unc, ci95=ci, kind=kind, warnings=warnings, bootstrap=record)


__all__ = ["METHOD", "MIN_REPLICATES", "apply_bootstrap", "bc_interval", "refits", "replicate"]
