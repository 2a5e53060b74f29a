"""Trust-region Gauss-Newton for Eq. 22 (L1) and its least-squares variants.

Notation
--------
    theta           the scaled parameters, lb <= theta <= ub
    r(theta), J     residuals (N,) and their Jacobian (N, n); n << N
    c_j             objective weights, c = w / T (trapezoid weights over total time)
    F(theta)        sum_j c_j |r_j|  ("l1")   or   sum_j c_j r_j^2  ("lsq")
    m(delta)        the same with r replaced by r + J delta (the Gauss-Newton model)
    Delta           trust-region radius (infinity norm, in scaled units)

Each iteration takes one simulation Jacobian and minimises m exactly over the box
max(lb - theta, -Delta) <= delta <= min(ub - theta, Delta); the step is accepted when
the ratio rho = (F(theta) - F(theta + delta)) / (F(theta) - m(delta)) exceeds ETA, and
the radius follows rho (Nocedal & Wright, Algorithm 4.1). The model's minimum is exact,
so "predicted decrease below tol * F" is first-order stationarity of the bounded
problem and the stopping test.

Why not an interior-point method on the whole NLP (``solver="ipopt"`` in fit.py): Eq. 22
is an LP once linearised, and an interior point spends many iterations (each a
simulation Jacobian) driving the complementarity of one slack per sample: 176 against
this method's 11 on the nine-run bench (README), whose LPs with fixed J take milliseconds.

The L1 model in its dual form
-----------------------------
min over l <= delta <= u of sum c_j |r_j + J_j delta|, with l <= 0 <= u, equals (minimax
theorem, |z| = max over |y| <= 1 of y z)

    max over y, g+, g-  of  r^T y + l^T g+ - u^T g-
    s.t.  J^T y - g+ + g- = 0,   -c <= y <= c,   g+, g- >= 0,

an LP with n equality rows and N + 2n bounded columns, which the dual simplex of HiGHS
solves fast; delta is the multiplier vector of the n equality rows. The primal model
value at the recovered delta is checked against the dual optimum (strong duality), and
the primal LP (2N rows) is solved instead should they differ.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

import numpy as np
import scipy.sparse as sps
from scipy.optimize import linprog, lsq_linear

Kind = Literal["l1", "lsq"]
ETA = 0.01  # accept a step that achieves this share of the predicted decrease
SHRINK, GROW = 0.25, 2.0
DELTA0, DELTA_MAX, DELTA_MIN = 1.0, 1e3, 1e-10
ACCEPTABLE = 1e-6  # relative predicted decrease good enough when progress stops
STALL_ITER, STALL_CHANGE = 5, 1e-6  # ... i.e. the objective fell by < 1e-6 relative over 5 iterations
DUALITY_TOL = 1e-9  # relative to F
HIGHS = {"primal_feasibility_tolerance": 1e-10, "dual_feasibility_tolerance": 1e-10}
IRLS_FLOOR = 1e-2  # reweighting uses |r| but not below this share of the median |r|
IRLS_HALVINGS = 4


@dataclass
class Result:
    theta: np.ndarray
    objective: float
    status: str  # "converged", "acceptable" (progress stopped, model nearly stationary),
    #              "max_iterations", "stalled" (no progress far from stationarity)
    iterations: int  # accepted and rejected steps
    jacobians: int

    @property
    def success(self) -> bool:
        return self.status in ("converged", "acceptable")


def objective(kind: Kind, c: np.ndarray, r: np.ndarray) -> float:
    return float(c @ np.abs(r)) if kind == "l1" else float(c @ r**2)


def _l1_primal(jac: np.ndarray, r: np.ndarray, c: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    n, m = jac.shape[1], r.size
    eye = sps.identity(m, format="csr")
    a = sps.vstack([sps.hstack([sps.csr_matrix(jac), -eye]), sps.hstack([sps.csr_matrix(-jac), -eye])])
    cost = np.concatenate([np.zeros(n), c])
    bounds = list(zip(lo, hi)) + [(0.0, None)] * m
    res = linprog(cost, A_ub=a.tocsc(), b_ub=np.concatenate([-r, r]), bounds=bounds, method="highs", options=HIGHS)
    if res.status != 0:
        raise RuntimeError(f"the L1 step's linear programme failed: {res.message}")
    return np.clip(res.x[:n], lo, hi)


def l1_step(
    jac: np.ndarray,
    r: np.ndarray,
    c: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
) -> tuple[np.ndarray, float]:
    """argmin and min of sum c |r + J delta| over lo <= delta <= hi (lo <= 0 <= hi), exactly."""
    n = jac.shape[1]
    f = max(objective("l1", c, r), 1e-300)
    # Costs scaled to O(1) (the dual objective is of the size of F): HiGHS's tolerances are absolute.
    cost = -np.concatenate([r, lo, -hi]) / f
    a_eq = np.hstack([jac.T, -np.eye(n), np.eye(n)])
    bounds = np.column_stack([np.concatenate([-c, np.zeros(2 * n)]), np.concatenate([c, np.full(2 * n, np.inf)])])
    res = linprog(cost, A_eq=a_eq, b_eq=np.zeros(n), bounds=bounds, method="highs-ds", options=HIGHS)
    if res.status != 0:
        delta = _l1_primal(jac, r, c, lo, hi)
        return delta, objective("l1", c, r + jac @ delta)
    dual_value = -float(res.fun) * f
    delta = np.clip(np.asarray(res.eqlin.marginals, dtype=float) * f, lo, hi)
    value = objective("l1", c, r + jac @ delta)
    if value - dual_value > DUALITY_TOL * f:
        delta = _l1_primal(jac, r, c, lo, hi)
        value = objective("l1", c, r + jac @ delta)
    return delta, value


def lsq_step(
    jac: np.ndarray,
    r: np.ndarray,
    c: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
) -> tuple[np.ndarray, float]:
    """argmin and min of sum c (r + J delta)^2 over lo <= delta <= hi, exactly (BVLS)."""
    sq = np.sqrt(c)
    res = lsq_linear(sq[:, None] * jac, -sq * r, bounds=(lo, hi), method="bvls")
    delta = np.clip(res.x, lo, hi)
    return delta, objective("lsq", c, r + jac @ delta)


def irls_step(jac: np.ndarray, r: np.ndarray, c: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """The weighted least-squares step of the majorizer |z| <= (z^2 + r^2) / (2 |r|) of the L1 model.

    The LP model is linear along a valley of the objective and so only reaches the trust
    region's edge; this quadratic model carries the curvature the kinks of many samples
    add up to (iteratively reweighted least squares), and so walks down a valley in few steps.
    """
    floor = IRLS_FLOOR * max(float(np.median(np.abs(r))), 1e-300)
    return lsq_step(jac, r, c / np.maximum(np.abs(r), floor), lo, hi)[0]


def minimize(
    kind: Kind,
    residuals: Callable[[np.ndarray], np.ndarray],
    jacobian: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]],
    theta0: np.ndarray,
    lb: np.ndarray,
    ub: np.ndarray,
    c: np.ndarray,
    tol: float = 1e-9,
    max_iter: int = 100,
    label: str = "",
    verbose: bool = False,
) -> Result:
    """Minimise F (module docstring) from theta0 inside [lb, ub].

    ``residuals(theta)`` -> r; ``jacobian(theta)`` -> (J, r). A trial point whose
    simulation is not finite counts as a rejected step.

    Over 60 lines: the trust-region loop (trial, ratio test, radius update, stopping) reads best in one place.
    """
    step_fn = l1_step if kind == "l1" else lsq_step

    def trial(point: np.ndarray) -> float:
        r_new = residuals(point)
        return objective(kind, c, r_new) if np.all(np.isfinite(r_new)) else np.inf

    theta = np.clip(np.asarray(theta0, dtype=float), lb, ub)
    jac, r = jacobian(theta)
    n_jac = 1
    if not (np.all(np.isfinite(r)) and np.all(np.isfinite(jac))):
        return Result(theta, float("nan"), "stalled", 0, n_jac)
    f = objective(kind, c, r)
    radius, status, t0 = DELTA0, "max_iterations", time.perf_counter()
    it = 0
    history: list[float] = []
    for it in range(1, max_iter + 1):
        lo, hi = np.maximum(lb - theta, -radius), np.minimum(ub - theta, radius)
        delta, m = step_fn(jac, r, c, lo, hi)
        pred = f - m
        if pred <= tol * f:
            status = "converged"
            break
        f_new = trial(theta + delta)
        rho = (f - f_new) / pred
        size = float(np.max(np.abs(delta)))
        if rho < 0.25:
            radius = SHRINK * size
        elif rho > 0.75 and size > 0.99 * radius:
            radius = min(GROW * radius, DELTA_MAX)
        accept = theta + delta if rho > ETA else None
        if kind == "l1" and size > 0.99 * min(radius, np.max(hi - lo) / 2):
            # The LP step reached the radius, or did poorly and the radius shrank below it: try
            # the reweighted least-squares step, halved until it does better than the LP step.
            quad = irls_step(jac, r, c, np.maximum(lb - theta, -DELTA_MAX), np.minimum(ub - theta, DELTA_MAX))
            for _ in range(IRLS_HALVINGS):
                f_quad = trial(theta + quad)
                if f_quad < min(f, f_new):
                    accept, f_new = theta + quad, f_quad
                    radius = max(radius, float(np.max(np.abs(quad))))
                    break
                quad = quad / 2
        if accept is not None:
            theta = np.clip(accept, lb, ub)
            jac, r = jacobian(theta)
            n_jac += 1
            f = objective(kind, c, r)
        if verbose:
            sys.stderr.write(
                f"\r  {label} iteration {it:3d}  objective {f:.8g}  predicted decrease "
                f"{pred:.2e}  radius {radius:.1e}  ({time.perf_counter() - t0:.1f} s)"
            )
            sys.stderr.flush()
        history.append(f)
        if len(history) > STALL_ITER and pred <= ACCEPTABLE * f and history[-STALL_ITER - 1] - f <= STALL_CHANGE * f:
            # Creeping along a direction the data hardly determine: the objective no longer moves.
            status = "acceptable"
            break
        if radius < DELTA_MIN:
            status = "acceptable" if pred <= ACCEPTABLE * f else "stalled"
            break
    if verbose:
        sys.stderr.write("\n")
    return Result(theta, f, status, it, n_jac)
