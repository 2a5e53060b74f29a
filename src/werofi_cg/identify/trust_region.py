"""Trust-region Gauss-Newton for Eq. 22 (L1) and its least-squares variants.

Notation
--------
    theta           the scaled parameters, lb <= theta <= ub
    r(theta), J     residuals (N,) and their Jacobian (N, n); n << N
    c_j             objective weights, c = w / T (trapezoid weights over total time)
    F(theta)        sum_j c_j |r_j|  ("l1")   or   sum_j c_j r_j^2  ("lsq")
    m(delta)        the same with r replaced by r + J delta (the Gauss-Newton model)
    Delta           trust-region radius (infinity norm, in scaled units)

Each iteration minimises m exactly over the box max(lb - theta, -Delta) <= delta <=
min(ub - theta, Delta); the step is accepted when the ratio rho = (F(theta) -
F(theta + delta)) / (F(theta) - m(delta)) exceeds ETA, and the radius follows rho
(Nocedal & Wright, Algorithm 4.1). The model's minimum is exact, so "predicted decrease
below tol * F" is first-order stationarity of the bounded problem and the stopping test.

What an iteration simulates (``minimize``):

- The trial point: its residuals only, or, after a step the model predicted well (rho >
  SPECULATE_ABOVE), its Jacobian at once: one sensitivity pass gives both, and an
  accepted point then costs one pass instead of a residual pass and a Jacobian.
- When rho < LINE_SEARCH_BELOW: one point on the step's line. The model missed
  e = F(theta + delta) - m(delta) at the step's end, which the Gauss-Newton model lacks
  as curvature (sum_j c_j sign(r_j) d^2 r_j, large along a valley the data hardly
  determine); m(t delta) + e t^2 is minimised over 0 <= t <= 1 exactly (``ray_minimum``)
  and that point tried, with its Jacobian. The radius stays at the step where the
  corrected model predicted that point well, else it shrinks to the point.
- After STUCK steps pinned at a radius that does not grow (a valley the LP model is
  linear along): the reweighted least-squares step (``irls_step``), halved until it does
  better. It used to be tried at every step that reached the radius, and its trials were
  mostly rejected: on the nine-run bench 46 residual passes are now 10 (README,
  Performance).

Why not an interior-point method on the whole NLP (``solver="ipopt"`` in fit.py): Eq. 22
is an LP once linearised, and an interior point spends many iterations (each a
simulation Jacobian) driving the complementarity of one slack per sample: 151 against
this method's 13 on the nine-run bench (README), whose LPs with fixed J take milliseconds.

The L1 model in its dual form
-----------------------------
min over l <= delta <= u of sum c_j |r_j + J_j delta|, with l <= 0 <= u, equals (minimax
theorem, |z| = max over |y| <= 1 of y z)

    max over y, g+, g-  of  r^T y + l^T g+ - u^T g-
    s.t.  J^T y - g+ + g- = 0,   -c <= y <= c,   g+, g- >= 0,

an LP with n equality rows and N + 2n bounded columns, which the dual simplex of HiGHS
solves fast; delta is the multiplier vector of the n equality rows. A sample whose
linearised residual cannot change sign inside the box has y_j = c_j sign(r_j) fixed: it
moves to the right-hand side (``_fold``), and near convergence, where the box is small,
most columns go. The primal model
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
STALL_ITER = 5  # ... and the objective fell by less than tol (relative) over this many iterations
DUALITY_TOL = 1e-9  # relative to F
# No presolve: it finds nothing to remove in these LPs and costs a third of the solve.
HIGHS = {"primal_feasibility_tolerance": 1e-10, "dual_feasibility_tolerance": 1e-10, "presolve": False}
COLUMNS, COLUMN_ROUNDS = 1500, 6  # the dual LP's first columns, the rounds that may add some (l1_step)
LINE_SEARCH_BELOW = 0.25  # rho under which the step's own line is searched (minimize)
SPECULATE_ABOVE = 0.75  # rho over which the next trial takes its Jacobian at once
STUCK = 2  # steps at an unchanged radius before the reweighted least-squares step is tried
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
    # An elementwise product and a pairwise sum, not BLAS's dot: a threaded dot of this size waits
    # for OpenBLAS's threads, which the simulation threads keep busy (20x slower under load).
    return float(np.sum(c * np.abs(r))) if kind == "l1" else float(np.sum(c * r * r))


def finite_objective(kind: Kind, c: np.ndarray, r: np.ndarray, jac: np.ndarray | None = None) -> float:
    """The objective, or inf where the residuals (or the Jacobian given) are not finite: a failed simulation."""
    ok = np.all(np.isfinite(r)) and (jac is None or np.all(np.isfinite(jac)))
    return objective(kind, c, r) if ok else np.inf


def _fold(jac: np.ndarray, r: np.ndarray, c: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> tuple:
    """The samples whose linearised residual may change sign inside the box, and how near a kink each is.

    Over the box, r_j + J_j delta lies in r_j + J_j m +- |J_j| w (m, w: the box's centre and
    half-width). Where that range excludes 0, |r_j + J_j delta| = s_j (r_j + J_j delta) is linear
    in delta, s_j the sign at the centre. Returns (q, s): q_j = |r_j + J_j m| / (|J_j| w), <= 1
    for a sample that may change sign, and s.
    """
    mid, half = (lo + hi) / 2, (hi - lo) / 2
    centre = r + jac @ mid
    with np.errstate(divide="ignore", invalid="ignore"):
        q = np.abs(centre) / (np.abs(jac) @ half)
    return np.where(np.isnan(q), np.inf, q), np.sign(centre)


def _folded(jac: np.ndarray, r: np.ndarray, c: np.ndarray, sign: np.ndarray, columns: np.ndarray) -> tuple:
    """The samples outside ``columns`` with their sign fixed: a gradient g and a constant k."""
    fixed = ~columns
    signed = c[fixed] * sign[fixed]
    return jac[fixed].T @ signed, float(np.sum(signed * r[fixed]))


def _l1_primal(jac: np.ndarray, r: np.ndarray, c: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """The L1 model as the primal LP, a slack for each sample that may change sign in the box."""
    q, sign = _fold(jac, r, c, lo, hi)
    free = q <= 1
    g, _ = _folded(jac, r, c, sign, free)
    jf, rf = jac[free], r[free]
    n, m = jac.shape[1], rf.size
    eye = sps.identity(m, format="csr")
    a = sps.vstack([sps.hstack([sps.csr_matrix(jf), -eye]), sps.hstack([sps.csr_matrix(-jf), -eye])])
    bounds = list(zip(lo, hi)) + [(0.0, None)] * m
    cost = np.concatenate([g, c[free]])
    res = linprog(cost, A_ub=a.tocsc(), b_ub=np.concatenate([-rf, rf]), bounds=bounds, method="highs", options=HIGHS)
    if res.status != 0:
        raise RuntimeError(f"the L1 step's linear programme failed: {res.message}")
    return np.clip(res.x[:n], lo, hi)


def _l1_dual(
    jac: np.ndarray, r: np.ndarray, c: np.ndarray, lo: np.ndarray, hi: np.ndarray, g: np.ndarray, cols
) -> tuple:
    """The dual LP over the samples ``cols``, the others in g: (delta, its dual value without k) or None."""
    n = jac.shape[1]
    f = max(objective("l1", c, r), 1e-300)
    cf = c[cols]
    # Costs scaled to O(1) (the dual objective is of the size of F): HiGHS's tolerances are absolute.
    cost = -np.concatenate([r[cols], lo, -hi]) / f
    a_eq = np.hstack([jac[cols].T, -np.eye(n), np.eye(n)])
    bounds = np.column_stack([np.concatenate([-cf, np.zeros(2 * n)]), np.concatenate([cf, np.full(2 * n, np.inf)])])
    res = linprog(cost, A_eq=a_eq, b_eq=-g, bounds=bounds, method="highs-ds", options=HIGHS)
    if res.status != 0:
        return None
    return np.clip(np.asarray(res.eqlin.marginals, dtype=float) * f, lo, hi), -float(res.fun) * f


def l1_step(
    jac: np.ndarray,
    r: np.ndarray,
    c: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
) -> tuple[np.ndarray, float]:
    """argmin and min of sum c |r + J delta| over lo <= delta <= hi (lo <= 0 <= hi), exactly.

    Samples whose sign cannot change inside the box are folded into a gradient (``_fold``), so
    the dual LP (module docstring) has a column for each of the others only; of those, at first
    only the COLUMNS nearest a kink. Folding a sample with a fixed sign s_j can only lower the
    model (s_j z <= |z|), so when every folded sample has that sign at the LP's delta, delta is
    optimal for the whole model; otherwise those that do not join the columns and it is solved again.
    """
    f = max(objective("l1", c, r), 1e-300)
    q, sign = _fold(jac, r, c, lo, hi)
    free = q <= 1
    cols = free if free.sum() <= COLUMNS else q <= np.partition(q, COLUMNS)[COLUMNS]
    for _ in range(COLUMN_ROUNDS):
        g, k = _folded(jac, r, c, sign, cols)
        solved = _l1_dual(jac, r, c, lo, hi, g, cols)
        if solved is None:
            break
        delta, dual_value = solved
        z = r + jac @ delta
        wrong = ~cols & (sign * z < 0)
        if not wrong.any():
            value = objective("l1", c, z)
            if value - (dual_value + k) <= DUALITY_TOL * f:
                return delta, value
            break
        cols = cols | wrong
    delta = _l1_primal(jac, r, c, lo, hi)
    return delta, objective("l1", c, r + jac @ delta)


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


def ray_minimum(kind: Kind, r: np.ndarray, b: np.ndarray, c: np.ndarray, e: float) -> float:
    """argmin over 0 <= t <= 1 of m(t) + e t^2, m(t) = the model along the ray, sum c |r + t b| (or squares).

    e = F(theta + delta) - m(1) > 0 is what the simulation showed the model to miss at the
    step's end: taken as a curvature the linearisation lacks (second-order correction).
    For "l1" the minimum is exact: m is piecewise linear with a kink at each t_j = -r_j / b_j.
    """
    if kind == "lsq":
        return float(np.clip(-np.sum(c * r * b) / (np.sum(c * b * b) + e), 0.0, 1.0))
    with np.errstate(divide="ignore", invalid="ignore"):
        kinks = -r / b
    inside = (kinks > 0) & (kinks < 1)
    order = np.argsort(kinks[inside])
    t = np.concatenate([[0.0], kinks[inside][order], [1.0]])
    # Slope of m on each interval between kinks: it rises by 2 c_j |b_j| at kink j.
    start_sign = np.where(r != 0, np.sign(r), np.sign(b))
    slope = np.concatenate([[np.sum(c * b * start_sign)], 2 * (c * np.abs(b))[inside][order]]).cumsum()
    value = np.concatenate([[0.0], np.cumsum(slope * np.diff(t))])  # m(t) - m(0) at the interval ends
    # Each interval's stationary point of m + e t^2, clipped into it; the ends are candidates too.
    stat = np.clip(-slope / (2 * e), t[:-1], t[1:])
    cand = np.concatenate([t, stat])
    vals = np.concatenate([value + e * t**2, value[:-1] + slope * (stat - t[:-1]) + e * stat**2])
    return float(cand[np.argmin(vals)])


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

    Over 60 lines: the trust-region loop (trial, ratio test, line search, radius update, stopping) reads
    best in one place.
    """
    step_fn = l1_step if kind == "l1" else lsq_step

    def trial(point: np.ndarray, with_jacobian: bool) -> tuple[float, np.ndarray | None, np.ndarray]:
        """F at ``point``; with its Jacobian when asked (one sensitivity pass gives both)."""
        jac_new, r_new = jacobian(point) if with_jacobian else (None, residuals(point))
        return finite_objective(kind, c, r_new, jac_new), jac_new, r_new

    theta = np.clip(np.asarray(theta0, dtype=float), lb, ub)
    jac, r = jacobian(theta)
    n_jac = 1
    if not (np.all(np.isfinite(r)) and np.all(np.isfinite(jac))):
        return Result(theta, float("nan"), "stalled", 0, n_jac)
    f = objective(kind, c, r)
    radius, status, t0 = DELTA0, "max_iterations", time.perf_counter()
    it = 0
    history: list[float] = []
    speculate, stuck = True, 0
    pred = np.inf
    for it in range(1, max_iter + 1):
        lo, hi = np.maximum(lb - theta, -radius), np.minimum(ub - theta, radius)
        delta, m = step_fn(jac, r, c, lo, hi)
        pred = f - m
        if pred <= tol * f:
            status = "converged"
            break
        # After a step the model predicted well, the next is likely accepted: its Jacobian is taken
        # with its value, and the residual-only pass an accepted point would need first is saved.
        old_radius = radius
        point = np.clip(theta + delta, lb, ub)  # theta + (lb - theta) need not round to lb
        f_new, jac_new, r_new = trial(point, speculate)
        n_jac += jac_new is not None
        rho = (f - f_new) / pred
        size = float(np.max(np.abs(delta)))
        accept = point if rho > ETA else None
        searched = rho < LINE_SEARCH_BELOW and np.isfinite(f_new)
        if searched:
            # The model missed e = f_new - m at the step's end: e t^2 is the curvature it lacks
            # along the step. The model plus e t^2 is minimised on the step's line, exactly, and
            # that point tried (with its Jacobian: it is usually accepted).
            t = ray_minimum(kind, r, jac @ delta, c, f_new - m)
            point = np.clip(theta + t * delta, lb, ub)
            f_ls, jac_ls, r_ls = trial(point, True)
            n_jac += 1
            if f_ls < min(f, f_new):
                accept, f_new, jac_new, r_new = point, f_ls, jac_ls, r_ls
            # Where the corrected model predicted the line's point well, the radius stays at the step:
            # shrinking it to t * size would make every later step in a curved valley short (a
            # geometric zigzag). Where it did not, the model holds only nearer: t * size.
            ls_pred = f - objective(kind, c, r + t * (jac @ delta)) - (f_new - m) * t * t
            kept = f_ls < f and ls_pred > 0 and (f - f_ls) / ls_pred > SPECULATE_ABOVE
            radius = size if kept else (max(t, 0.1) * size if f_ls < f else SHRINK * t * size)
        elif rho < 0.25:
            radius = SHRINK * size
        elif rho > 0.75 and size > 0.99 * radius:
            radius = min(GROW * radius, DELTA_MAX)
        # Steps pinned at a radius that does not grow, STUCK times running: walking
        # down a valley the LP model is linear along. Try the reweighted step, halved until better.
        pinned = accept is not None and size > 0.99 * min(old_radius, np.max(hi - lo) / 2) and radius <= old_radius
        stuck = stuck + 1 if pinned else 0
        if kind == "l1" and stuck >= STUCK:
            quad = irls_step(jac, r, c, np.maximum(lb - theta, -DELTA_MAX), np.minimum(ub - theta, DELTA_MAX))
            for _ in range(IRLS_HALVINGS):
                point = np.clip(theta + quad, lb, ub)
                f_quad, jac_q, r_q = trial(point, False)
                if f_quad < min(f, f_new):
                    accept, f_new, jac_new, r_new = point, f_quad, jac_q, r_q
                    radius, stuck = max(radius, float(np.max(np.abs(quad)))), 0
                    break
                quad = quad / 2
        speculate = accept is not None and not searched and rho > SPECULATE_ABOVE
        if accept is not None:
            theta = accept
            if jac_new is None:
                jac, r = jacobian(theta)
                n_jac += 1
            else:
                jac, r = jac_new, r_new
            f = objective(kind, c, r)
        if verbose:
            sys.stderr.write(
                f"\r  {label} iteration {it:3d}  objective {f:.8g}  predicted decrease "
                f"{pred:.2e}  radius {radius:.1e}  ({time.perf_counter() - t0:.1f} s)"
            )
            sys.stderr.flush()
        history.append(f)
        if len(history) > STALL_ITER and pred <= ACCEPTABLE * f and history[-STALL_ITER - 1] - f <= tol * f:
            # Creeping along a direction the data hardly determine: the objective no longer moves.
            status = "acceptable"
            break
        if radius < DELTA_MIN:
            status = "acceptable" if pred <= ACCEPTABLE * f else "stalled"
            break
    if status == "max_iterations" and pred <= ACCEPTABLE * f:
        # Out of iterations while creeping down a valley the data hardly determine (the relative
        # decrease per STALL_ITER steps above tol, the model's below ACCEPTABLE): as stationary as
        # "acceptable" says, not a failure.
        status = "acceptable"
    if verbose:
        sys.stderr.write("\n")
    return Result(theta, f, status, it, n_jac)
