"""Profile intervals where a linear interval cannot be trusted.

Why: this model's parameters trade off (added mass against fin drag, the friction
coefficients against each other). Along such a valley the objective is far from the
quadratic a linear interval assumes, and the linear interval can exclude a truth the
data do not reject. The profile follows the valley: for parameter k at value t, the
others are refitted (a constrained refit),

    S_k(t) = min over theta_-k of S(theta),      S = sum_j c_j |r_j|  (Eq. 22)

and the interval is {t : D_k(t) <= 3.84}, the chi2(1) 95% point, with

    D_k(t) = 2 kappa_k (S_k(t) - S_min),    kappa_k = (H^-1)_kk / (H^-1 B H^-1)_kk.

That is the Laplace likelihood ratio 2 n_k ln(S_k / S_min) of Eq. 22 to first order, with
the effective sample size n_k = kappa_k S_min chosen so that D's curvature at the optimum
is the sandwich covariance's (uncertainty.py): the profile supplies the valley's shape,
the sandwich the scale that correlated, non-Laplace residuals give. (The diagnosis's
n_eff, from the residuals' own autocorrelation, is not that scale: the estimator's
residuals have a long-run variance near 0, so it overstates the information.)

A linear interval is trusted unless (``distrust``): the parameter sits on a bound, it
correlates with another beyond CORRELATED_PROFILE, or the curvature check fails: along
the linear valley direction, D at the linear interval's ends is not within CURVATURE of
3.84 (the objective there is not the quadratic the interval assumes).

Cost: each profile point is a constrained refit by the fit's own trust region (exact
compiled Jacobians), warm-started from the nearest point already refitted plus the
valley direction, and run until its predicted decrease is below 1e-6 of S_min and
S_TOL / kappa (D known to 0.02 or better). It has to converge: an unconverged refit errs
on one side (S_k too high) and makes the interval too narrow (python -m bench.coverage;
``ProfileCost.unconverged`` counts them, and the fit warns). An end is bracketed from the
linear end by the quadratic extrapolation of D, then found by interpolating sqrt(D),
which is linear in t for a quadratic profile: typically 2-4 refits per end.

A refit that reaches a lower objective than the fit's shows the fit stopped in a
shallower valley; ``ProfileCost.lowest`` keeps that point, and the fit restarts from it
(intervals.py).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace
from typing import Literal

import numpy as np

from werofi_cg.identify import trust_region
from werofi_cg.identify.problem import Problem
from werofi_cg.identify.uncertainty import Uncertainty

IntervalMode = Literal["linear", "auto", "profile"]
INTERVAL_MODES: tuple[IntervalMode, ...] = ("linear", "auto", "profile")

CHI2_95 = 3.841458820694124  # chi2(1) 95% point
Z95 = 1.959963984540054
CORRELATED_PROFILE = 0.9
CURVATURE = (0.75, 1.33)  # D at the linear ends, relative to CHI2_95, that a linear interval passes
D_TOL = 0.25  # an end is found when |D - 3.84| is below this
MAX_REFITS = 6  # per end
REFIT_ITER = 60  # trust-region iterations per refit
S_TOL = 0.01  # a refit's S_k is converged when its predicted decrease is below S_TOL / kappa (D: 0.02)


@dataclass
class ProfileCost:
    """What the profiles cost: refits, simulations, wall time."""

    refits: int = 0
    simulations: int = 0
    seconds: float = 0.0
    lower_objective: list[str] = field(default_factory=list)  # parameters whose profile beat S_min
    lowest: np.ndarray | None = None  # theta of the lowest objective a refit reached below S_min
    unconverged: int = 0  # refits the trust region left short of its tolerance (their S_k errs high)
    lowest_s: float = math.inf


@dataclass(frozen=True)
class _Point:
    """One profile point: offset from the optimum, objective, refitted theta."""

    offset: float
    s: float
    theta: np.ndarray


def _bracket(done: list[_Point], kappa: float, s_min: float) -> tuple | None:
    """(|offset|, D) of the farthest point below 3.84 and the nearest at or above it, or None."""
    devs = [(abs(p.offset), 2 * kappa * (p.s - s_min)) for p in done]
    above = [p for p in devs if p[1] >= CHI2_95]
    return (max(p for p in devs if p[1] < CHI2_95), min(above)) if above else None


def _crossing(a: tuple, b: tuple, margin: float) -> float:
    """|offset| where sqrt(D) reaches sqrt(3.84) on the line through a and b, kept ``margin`` inside."""
    frac = (math.sqrt(CHI2_95) - math.sqrt(a[1])) / max(math.sqrt(b[1]) - math.sqrt(a[1]), 1e-12)
    return a[0] + (b[0] - a[0]) * min(max(frac, margin), 1 - margin)


@dataclass
class Profiler:
    """Profiles of the parameters of ``prob`` around the optimum ``theta`` (theta units)."""

    prob: Problem
    theta: np.ndarray
    hessian: np.ndarray  # H, theta units
    score: np.ndarray  # B, theta units
    at_bound: np.ndarray  # bool per parameter
    cost: ProfileCost = field(default_factory=ProfileCost)

    def __post_init__(self) -> None:
        self.s_min = self._objective(self.theta)

    # ------------------------------------------------------------ linear pieces
    def _sub(self, k: int) -> np.ndarray:
        """Parameters off their bounds, and k: the ones the local quadratic is about."""
        keep = ~self.at_bound
        keep[k] = True
        return np.flatnonzero(keep)

    def local(self, k: int) -> tuple[float, float, np.ndarray]:
        """kappa_k, the linear standard deviation of theta_k, and the valley direction d (d_k = 1)."""
        sub = self._sub(k)
        h_inv = np.linalg.pinv(self.hessian[np.ix_(sub, sub)])
        v = h_inv @ self.score[np.ix_(sub, sub)] @ h_inv
        i = int(np.flatnonzero(sub == k)[0])
        d = np.zeros(self.theta.size)
        if h_inv[i, i] > 0:
            d[sub] = h_inv[:, i] / h_inv[i, i]
        var = float(v[i, i])
        kappa = float(h_inv[i, i]) / var if var > 0 else math.nan
        return kappa, math.sqrt(max(var, 0.0)), d

    def _objective(self, theta: np.ndarray) -> float:
        return self._value(self._residuals(theta))

    def distrust(self, k: int, correlation: np.ndarray) -> str | None:
        """Why the linear interval of parameter k is not to be trusted, or None (module docstring)."""
        name = self.prob.names[k]
        if self.at_bound[k]:
            return f"{name} sits on a bound"
        others = [j for j in range(self.theta.size) if j != k and not self.at_bound[j]]
        if others:
            j = max(others, key=lambda j: abs(correlation[k, j]))
            if abs(correlation[k, j]) > CORRELATED_PROFILE:
                return f"correlated with {self.prob.names[j]} ({correlation[k, j]:+.3f})"
        kappa, sd, d = self.local(k)
        if not (math.isfinite(kappa) and sd > 0):
            return "not determined by the data"
        for side in (-1.0, 1.0):
            point = self.theta + side * Z95 * sd * d
            if np.any(point < self.prob.lower) or np.any(point > self.prob.upper):
                return "the linear interval's end leaves the bounds"
            ratio = 2 * kappa * (self._objective(point) - self.s_min) / CHI2_95
            if not CURVATURE[0] <= ratio <= CURVATURE[1]:
                return f"curvature: the objective at the linear end is {ratio:.2f} times the quadratic's"
        return None

    # ------------------------------------------------------------ profile points
    def refit(self, k: int, value: float, warm: np.ndarray, s_tol: float) -> _Point:
        """S_k(value): the others refitted from ``warm`` by the trust region, theta_k held at ``value``.

        The objective and Jacobians are the fit's own (exact, compiled); it stops when the
        predicted decrease falls below both ``s_tol`` and 1e-6 of S_min.
        """
        self.cost.refits += 1
        prob = self.prob
        others = np.array([j for j in range(self.theta.size) if j != k], dtype=int)
        if others.size == 0:  # one free parameter: its profile is the objective itself
            theta = self.theta.copy()
            theta[k] = value
            return _Point(value - self.theta[k], self._objective(theta), theta)

        def full(x: np.ndarray) -> np.ndarray:
            theta = self.theta.copy()
            theta[others], theta[k] = x, value
            return theta

        def residuals(x: np.ndarray) -> np.ndarray:
            self.cost.simulations += 1
            return np.asarray(prob.objective_residuals(full(x))).ravel()

        def jacobian(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            self.cost.simulations += 1
            jac, r = prob.objective_jacobian(full(x))
            return np.asarray(jac)[:, others], np.asarray(r).ravel()

        lo, hi = prob.lower[others], prob.upper[others]
        x0 = np.clip(np.asarray(warm, dtype=float)[others], lo, hi)
        tol = min(1e-6, s_tol / max(self.s_min, 1e-300))
        res = trust_region.minimize(prob.kind, residuals, jacobian, x0, lo, hi, prob.c, tol=tol, max_iter=REFIT_ITER)
        s = res.objective if math.isfinite(res.objective) else math.inf
        self.cost.unconverged += not res.success
        theta = full(res.theta)
        if s < min(self.s_min, self.cost.lowest_s):
            self.cost.lowest, self.cost.lowest_s = theta, s
        return _Point(value - self.theta[k], s, theta)

    def _residuals(self, theta: np.ndarray) -> np.ndarray:
        self.cost.simulations += 1
        return np.asarray(self.prob.residuals(theta)).ravel()

    def _value(self, r: np.ndarray) -> float:
        return trust_region.objective(self.prob.kind, self.prob.c, r) if np.all(np.isfinite(r)) else math.inf

    def end(self, k: int, side: float) -> float:
        """The end of parameter k's profile interval on ``side`` (+1 up, -1 down), theta units."""
        kappa, sd, d = self.local(k)
        bound = self.prob.upper[k] if side > 0 else self.prob.lower[k]
        t_hat = self.theta[k]
        room = abs(bound - t_hat)
        if not (math.isfinite(kappa) and sd > 0) or room <= 1e-12 * max(1.0, abs(bound)):
            return float(bound)
        done = [_Point(0.0, self.s_min, self.theta)]
        offset = min(Z95 * sd, room)
        for _ in range(MAX_REFITS):
            near = min(done, key=lambda p: abs(abs(p.offset) - offset))
            prev = [p for p in done if p is not near]
            # Warm start: along the valley as the last two points trace it, else as the quadratic says.
            slope = (near.theta - prev[-1].theta) / (near.offset - prev[-1].offset) if prev else d
            warm = np.clip(near.theta + (side * offset - near.offset) * slope, self.prob.lower, self.prob.upper)
            point = self.refit(k, t_hat + side * offset, warm, S_TOL / kappa)
            if point.s < self.s_min:
                if self.prob.names[k] not in self.cost.lower_objective:
                    self.cost.lower_objective.append(self.prob.names[k])
                point = replace(point, s=self.s_min)
            done.append(point)
            dev = 2 * kappa * (point.s - self.s_min)
            if abs(dev - CHI2_95) <= D_TOL:
                return float(t_hat + side * offset)
            bracket = _bracket(done, kappa, self.s_min)
            if bracket is None:
                if offset >= room:
                    return float(bound)  # the data do not reject the bound
                grow = math.sqrt(CHI2_95 / max(dev, 1e-3 * CHI2_95)) * 1.15
                offset = min(offset * min(grow, 4.0), room)
                continue
            offset = _crossing(*bracket, 0.05)
        # Out of refits: the sqrt(D) interpolation inside the bracket, not the last point inside
        # (which errs narrow).
        bracket = _bracket(done, kappa, self.s_min)
        if bracket is None:
            return float(t_hat + side * max(abs(p.offset) for p in done))
        return float(t_hat + side * _crossing(*bracket, 0.0))

    def interval(self, k: int) -> tuple[float, float]:
        """Profile interval of parameter k, in theta units."""
        t0 = time.perf_counter()
        out = (self.end(k, -1.0), self.end(k, 1.0))
        self.cost.seconds += time.perf_counter() - t0
        return out


def apply_profiles(unc: Uncertainty, profiler: Profiler, scale: np.ndarray, mode: IntervalMode) -> Uncertainty:
    """``unc`` with profile intervals for every parameter ``mode`` asks for ("auto": the distrusted)."""
    ci, kind, why = dict(unc.ci95), dict(unc.kind), dict(unc.why)
    warnings = list(unc.warnings)
    for k, name in enumerate(unc.names):
        reason = "requested" if mode == "profile" else profiler.distrust(k, unc.correlation)
        if reason is None:
            continue
        lo, hi = profiler.interval(k)
        ci[name] = (float(lo * scale[k]), float(hi * scale[k]))
        kind[name], why[name] = "profile", reason
        kappa, sd, _ = profiler.local(k)
        profiled = math.isfinite(kappa) and sd > 0  # else end() returned the bounds without a profile
        if profiled and lo <= profiler.prob.lower[k] and hi >= profiler.prob.upper[k]:
            warnings.append(
                f"{name} is not determined by these data: its profile stays under the 95% threshold from "
                "bound to bound, so its interval is the whole bound range (for one of the eight baseline "
                f"coefficients, python -m werofi_cg.design DATASET --candidates {name} suggests runs that "
                "would determine it)"
            )
    if profiler.cost.unconverged:
        warnings.append(
            f"{profiler.cost.unconverged} of {profiler.cost.refits} profile refits stopped short of convergence: "
            "the profile intervals may be too narrow"
        )
    for name in profiler.cost.lower_objective:
        warnings.append(f"the profile of {name} reached a lower objective than the fit: the fit is not at the optimum")
    return replace(unc, ci95=ci, kind=kind, why=why, warnings=warnings)
