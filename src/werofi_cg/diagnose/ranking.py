"""Which missing effect explains a fit's failure: score tests at the fit, then confirming refits.

Notation (all at the baseline fit lambda^):
    r        residuals v_meas - v_sim, W = diag(w) the time weights
    J0       d r / d lambda for the baseline parameters that are not on a bound
    J_E      d r / d phi for an effect's parameters phi, at phi = 0
    P        the W-orthogonal projection off the columns of J0:
             P J_E = J_E - J0 (J0^T W J0)^-1 J0^T W J_E

P J_E is the part of the effect's speed signature that no re-tuning of the baseline
can mimic. The score test (Lagrange multiplier) of phi = 0 uses it:

    s = (P J_E)^T W r,   LM = s^T V^-1 s  ~ chi2(k) under phi = 0,

with V the Newey-West covariance of the score contributions (the speed estimator's
correlated noise, see uncertainty.py). The Gauss-Newton step
delta = -((P J_E)^T W P J_E)^-1 (P J_E)^T W r (kept inside the effect's bounds)
predicts the residual after the effect is added, r + P J_E delta, and so the
predicted error. Per effect also: the share ||P J_E phi_t||^2 / ||J_E phi_t||^2 of its
signature at a typical value phi_t that re-tuning cannot mimic; ``distinguishable``
when data with the effect at phi_t would pass the refit's own test with probability >=
DETECT: this residual, cleared of the signature's direction, stands for the noise; carrying
-P J_E phi_t on top, the Laplace likelihood ratio (below) of taking it out is the
noncentrality lambda of the refit's LR ~ chi2(k, lambda), and
P(LR > -SIGNIFICANT_DAIC + 2k) is ``detection_probability``; ``typical_score`` is that
signature's LM statistic. ``absorbed_by`` the baseline
parameters a fit without the effect shifts to mimic it,
bias = (J0^T W J0)^-1 J0^T W J_E phi_t.

The best candidates by predicted gain are then refitted with their parameters
freed. Information criterion for Eq. 22 (Laplace errors) with correlated residuals:
Delta AIC = 2 n_eff ln(S_after / S_before) + 2 k, S = sum w |r|, n_eff the number of
samples divided by the residuals' long-run variance inflation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.stats import chi2, ncx2

from werofi_cg.identify.fit import Identification
from werofi_cg.identify.uncertainty import blocks, score_covariance

SIGNIFICANT_DAIC = -10.0  # strong evidence (Burnham & Anderson)
DETECT = 0.9  # distinguishable: a refit would confirm the effect at its typical value this often


@dataclass(frozen=True, eq=False)
class Linearization:
    """The residual, its weights and its Jacobian at the fit; the Newey-West blocks (uncertainty.blocks)."""

    names: list[str]  # baseline names, then every effect parameter
    jac: np.ndarray  # (n, len(names)) d r / d lambda
    r: np.ndarray
    w: np.ndarray
    groups: list[int]
    rates: list[float]


def linearize(fit: Identification) -> Linearization:
    """Residual Jacobian at the fit with respect to the baseline and every effect parameter at 0."""
    model = fit.model_
    effect_params = [
        p for names in model.effects.values() for p in names if p not in fit.fix and p not in fit.extra_free
    ]
    probe = fit.variant(effect_params, verbose=False)
    prob = probe.build(model, fit.setups_)
    jac, r = prob.speed_jacobian(prob.theta(fit.params_))
    groups, rates = blocks(fit.setups_)
    return Linearization(
        list(prob.names), np.asarray(jac) / prob.scale, np.asarray(r).ravel(), prob.weights, groups, rates
    )


def effective_samples(r: np.ndarray, groups: list[int], rates: list[float]) -> float:
    """Samples / long-run variance inflation of the residuals (>= 1 per experiment)."""
    n_eff = 0.0
    start = 0
    for n, rate in zip(groups, rates):
        e = r[start : start + n] - r[start : start + n].mean()
        var = float(e @ e) / n
        lrv = score_covariance(e[:, None], [n], [rate])[0, 0] / n
        n_eff += n * var / lrv if lrv > 0 else n
        start += n
    return max(n_eff, 1.0)


@dataclass(frozen=True)
class ScoreTest:
    """One effect scored at the baseline fit (module docstring)."""

    effect: str
    parameters_tested: list[str]
    predicted_gain: float  # error before - predicted error after [percentage points]
    predicted_error_percent: float
    predicted_parameters: dict[str, float]  # the Gauss-Newton step, inside the bounds
    score_statistic: float  # LM
    p_value: float
    unmimicable_share: float  # of the signature at the typical value
    typical: dict[str, float]
    distinguishable: bool  # detection_probability >= DETECT
    detection_probability: float
    typical_score: float  # LM of the signature at the typical value
    typical_delta_aic: float
    absorbed_by: list[str]  # largest bias first
    absorbed_bias: dict[str, float]
    would_show_it: str  # what data would show the effect


@dataclass(frozen=True)
class _Baseline:
    """What every effect's test shares: the baseline columns, their normal matrix, the score covariance's inputs."""

    cols: list[int]
    j0: np.ndarray
    a0_inv: np.ndarray
    denom: float  # sum w v_meas
    err_before: float
    n_eff: float


def _bounded_step(a_e: np.ndarray, s: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """The Gauss-Newton step -a_e^-1 s, kept inside [lo, hi] (one-sided effects are >= 0).

    A component that the bounds clip is fixed at 0 and the others are solved again.
    """
    delta = -np.linalg.lstsq(a_e, s, rcond=None)[0]
    clipped = np.clip(delta, lo, hi)
    if not np.allclose(clipped, delta):
        keep = np.isclose(clipped, delta)
        delta = np.zeros_like(delta)
        if keep.any():
            delta[keep] = -np.linalg.lstsq(a_e[np.ix_(keep, keep)], s[keep], rcond=None)[0]
            delta = np.clip(delta, lo, hi)
    return delta


def _detection(lin: Linearization, sig_p: np.ndarray, k_e: int, n_eff: float) -> tuple[float, float]:
    """The refit's likelihood ratio on data with the effect at its typical value, and its detection chance.

    The refit's own criterion on data that had the effect at its typical value: the residual,
    cleared of any trace of this signature, stands for the noise; with the effect it would carry
    -sig_p on top, which the refit takes out. Its likelihood-ratio statistic is the noncentrality
    of the refit's LR, hence the chance that the refit confirms the effect.
    """
    w, r = lin.w, lin.r
    along = float(np.sum(w * r * sig_p)) / max(float(np.sum(w * sig_p**2)), 1e-300)
    noise = r - along * sig_p
    s_noise = float(np.sum(w * np.abs(noise)))
    s_with = float(np.sum(w * np.abs(noise - sig_p)))
    lr_t = max(2 * n_eff * math.log(max(s_with, 1e-300) / max(s_noise, 1e-300)), 0.0)
    p_detect = float(ncx2.sf(-SIGNIFICANT_DAIC + 2 * k_e, k_e, lr_t)) if lr_t > 0 else 0.0
    return lr_t, p_detect


def _score_test(fit: Identification, lin: Linearization, base: _Baseline, effect: str, params: list[str]) -> ScoreTest:
    """One effect's score test, predicted step, distinguishability and absorbing parameters (module docstring)."""
    model = fit.model_
    w, r, j0 = lin.w, lin.r, base.j0
    je = lin.jac[:, [lin.names.index(p) for p in params]]
    proj = je - j0 @ (base.a0_inv @ (j0.T @ (w[:, None] * je)))
    g = (w * r)[:, None] * proj
    s = g.sum(axis=0)
    v = score_covariance(g, lin.groups, lin.rates)
    lo = np.array([model.param_info[p].lower for p in params])
    hi = np.array([model.param_info[p].upper for p in params])
    delta = _bounded_step(proj.T @ (w[:, None] * proj), s, lo, hi)
    lm = float(s @ np.linalg.pinv(v) @ s) if np.any(delta != 0) else 0.0
    err_pred = 100 * float(np.sum(w * np.abs(r + proj @ delta))) / base.denom
    typical = np.array([model.param_info[p].typical or 0.0 for p in params])
    sig_t = je @ typical
    sig_p = proj @ typical
    share = float(np.sum(w * sig_p**2) / max(np.sum(w * sig_t**2), 1e-300))
    s_t = ((w * sig_p)[:, None] * proj).sum(axis=0)
    lm_t = float(s_t @ np.linalg.pinv(v) @ s_t) if np.any(typical) else 0.0
    lr_t, p_detect = _detection(lin, sig_p, len(params), base.n_eff)
    bias = base.a0_inv @ (j0.T @ (w * sig_t))
    sigma = dict(zip(fit.names_, fit.uncertainty_.sigma))
    absorbed = {}
    for k, col in enumerate(base.cols):
        name = lin.names[col]
        if abs(bias[k]) > max(2 * sigma.get(name, 0.0), 0.1 * abs(fit.params_[name])) * 0.25:
            absorbed[name] = float(bias[k])
    return ScoreTest(
        effect=effect,
        parameters_tested=params,
        predicted_gain=base.err_before - err_pred,
        predicted_error_percent=err_pred,
        predicted_parameters=dict(zip(params, (float(d) for d in delta))),
        score_statistic=lm,
        p_value=float(chi2.sf(lm, len(params))) if lm > 0 else 1.0,
        unmimicable_share=share,
        typical=dict(zip(params, typical.tolist())),
        distinguishable=bool(p_detect >= DETECT),
        detection_probability=p_detect,
        typical_score=lm_t,
        typical_delta_aic=2 * len(params) - lr_t,
        absorbed_by=sorted(absorbed, key=lambda n: -abs(absorbed[n])),
        absorbed_bias=absorbed,
        would_show_it=model.effect_reveal.get(effect, ""),
    )


def score_tests(fit: Identification, lin: Linearization) -> list[ScoreTest]:
    """One score test per effect of the library (module docstring), best predicted gain first."""
    at_bound = fit.uncertainty_.at_bound
    cols = [k for k, n in enumerate(lin.names) if n in fit.names_ and n not in at_bound]
    j0 = lin.jac[:, cols]
    v_meas = np.concatenate([s.v_meas for s in fit.setups_])
    denom = float(np.sum(lin.w * v_meas))
    base = _Baseline(
        cols=cols,
        j0=j0,
        a0_inv=np.linalg.pinv(j0.T @ (lin.w[:, None] * j0)),
        denom=denom,
        err_before=100 * float(np.sum(lin.w * np.abs(lin.r))) / denom,
        n_eff=effective_samples(lin.r, lin.groups, lin.rates),
    )
    entries = []
    for effect, params in fit.model_.effects.items():
        params = [p for p in params if p in lin.names]
        if params:
            entries.append(_score_test(fit, lin, base, effect, params))
    entries.sort(key=lambda e: -e.predicted_gain)
    return entries


def delta_aic(fit_before: Identification, fit_after: Identification, k: int) -> float:
    """Delta AIC of Eq. 22 (Laplace likelihood) with correlated residuals (module docstring)."""
    r0, r1 = fit_before.residuals(), fit_after.residuals()
    w = fit_before.problem_.weights
    groups, rates = blocks(fit_before.setups_)
    n_eff = effective_samples(r0, groups, rates)
    s0, s1 = float(np.sum(w * np.abs(r0))), float(np.sum(w * np.abs(r1)))
    return 2 * n_eff * math.log(max(s1, 1e-300) / max(s0, 1e-300)) + 2 * k
