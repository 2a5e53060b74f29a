"""The trust-region solver: exact model steps (against the primal LP and the normal equations),
convergence on nonlinear problems with a known answer, and first-order optimality on a bound."""

import numpy as np
import pytest
from scipy.optimize import linprog

from werofi_cg.identify import trust_region
from werofi_cg.identify.trust_region import l1_step, lsq_step, minimize, objective, ray_minimum


def primal_l1(jac, r, c, lo, hi):
    """The L1 model as the plain primal LP: min c^T s, -s <= r + J d <= s."""
    n, m = jac.shape[1], r.size
    a = np.block([[jac, -np.eye(m)], [-jac, -np.eye(m)]])
    res = linprog(
        np.concatenate([np.zeros(n), c]),
        A_ub=a,
        b_ub=np.concatenate([-r, r]),
        bounds=list(zip(lo, hi)) + [(0, None)] * m,
        method="highs",
    )
    return res.fun


@pytest.mark.parametrize("columns", [1500, 10])
@pytest.mark.parametrize("seed", range(6))
def test_l1_step_from_the_dual_is_the_primal_optimum(seed, columns, monkeypatch):
    # columns=10: the dual LP starts with the 10 samples nearest a kink and must add the rest it needs.
    monkeypatch.setattr(trust_region, "COLUMNS", columns)
    rng = np.random.default_rng(seed)
    m, n = 60, 4
    jac, r, c = rng.normal(size=(m, n)), rng.normal(size=m), rng.uniform(0.1, 1.0, m)
    # Half the cases with a box tight enough that some bounds are active.
    half = 0.05 if seed % 2 else 10.0
    lo, hi = -half * rng.uniform(0.5, 1, n), half * rng.uniform(0.5, 1, n)
    delta, value = l1_step(jac, r, c, lo, hi)
    assert np.all(delta >= lo - 1e-12) and np.all(delta <= hi + 1e-12)
    assert value == pytest.approx(objective("l1", c, r + jac @ delta), rel=1e-12)
    assert value == pytest.approx(primal_l1(jac, r, c, lo, hi), rel=1e-9)
    # No random feasible point does better.
    trial = rng.uniform(lo, hi, size=(2000, n))
    assert np.min(np.abs(r[None, :] + trial @ jac.T) @ c) >= value - 1e-12


def test_lsq_step_unbounded_is_the_normal_equations_solution():
    rng = np.random.default_rng(1)
    jac, r, c = rng.normal(size=(50, 3)), rng.normal(size=50), rng.uniform(0.1, 1.0, 50)
    delta, value = lsq_step(jac, r, c, np.full(3, -1e6), np.full(3, 1e6))
    want = -np.linalg.solve(jac.T @ (c[:, None] * jac), jac.T @ (c * r))
    assert delta == pytest.approx(want, rel=1e-8)
    assert value == pytest.approx(objective("lsq", c, r + jac @ want), rel=1e-10)


def decay(t, theta):
    a, b = theta
    return a * np.exp(-b * t)


def problem(y, t):
    def residuals(theta):
        return y - decay(t, theta)

    def jacobian(theta):
        a, b = theta
        e = np.exp(-b * t)
        return np.column_stack([-e, a * t * e]), residuals(theta)

    return residuals, jacobian


@pytest.mark.parametrize("kind", ["l1", "lsq"])
def test_recovers_a_nonlinear_model_from_far_away(kind):
    t = np.linspace(0, 4, 200)
    truth = np.array([2.0, 0.7])
    y = decay(t, truth)
    y[::17] += 0.5  # outliers: L1 ignores them, least squares must not be fooled into failing to converge
    residuals, jacobian = problem(y if kind == "l1" else decay(t, truth), t)
    c = np.full(t.size, 1 / t.size)
    res = minimize(
        kind, residuals, jacobian, np.array([0.3, 3.0]), np.array([0.0, 0.0]), np.array([10.0, 10.0]), c, tol=1e-12
    )
    assert res.success, res.status
    assert res.theta == pytest.approx(truth, rel=1e-6)
    assert res.jacobians < 30


def test_stops_on_a_bound_at_a_first_order_point():
    t = np.linspace(0, 4, 200)
    y = decay(t, np.array([2.0, 0.7]))
    residuals, jacobian = problem(y, t)
    c = np.full(t.size, 1 / t.size)
    lb, ub = np.array([0.0, 0.0]), np.array([1.5, 10.0])  # the true amplitude is out of reach
    res = minimize("l1", residuals, jacobian, np.array([1.0, 1.0]), lb, ub, c)
    assert res.success
    assert res.theta[0] == pytest.approx(1.5, abs=1e-12)
    # No feasible neighbour is better.
    for db in (-1e-4, 1e-4):
        for da in (-1e-4, 0.0):
            assert objective("l1", c, residuals(res.theta + [da, db])) >= res.objective - 1e-12


def test_a_simulation_that_blows_up_is_a_rejected_step():
    t = np.linspace(0, 1, 50)
    y = decay(t, np.array([1.0, 1.0]))
    residuals, jacobian = problem(y, t)
    c = np.full(t.size, 1 / t.size)
    start, lb, ub = np.array([3.0, 0.1]), np.array([0.0, 0.0]), np.array([5.0, 5.0])
    points = []  # every point simulated, by either call

    def logged(fn):
        return lambda th: points.append(np.array(th)) or fn(th)

    minimize("lsq", logged(residuals), logged(jacobian), start, lb, ub, c)
    first = points[1]  # where the first step goes (points[0] is the start): make the simulation fail around it
    blown = []

    def fragile(theta):
        if np.max(np.abs(theta - first)) < 1e-3:
            blown.append(theta)
            return np.full(t.size, np.nan)
        return residuals(theta)

    def fragile_jacobian(theta):
        return jacobian(theta)[0], fragile(theta)

    res = minimize("lsq", fragile, fragile_jacobian, start, lb, ub, c, tol=1e-12)
    assert blown
    assert res.success and res.theta == pytest.approx([1.0, 1.0], rel=1e-6)


@pytest.mark.parametrize("kind", ["l1", "lsq"])
def test_line_search_minimum_is_exact(kind):
    # m(t) + e t^2 along a ray, against a fine grid: the piecewise-linear (or quadratic) model is minimised exactly.
    rng = np.random.default_rng(5)
    r, b, c = rng.normal(size=300), rng.normal(size=300), rng.uniform(0.1, 1.0, 300)
    grid = np.linspace(0, 1, 200001)
    for e in (1e-3, 1.0, 30.0):
        t = ray_minimum(kind, r, b, c, e)
        assert 0 <= t <= 1
        value = objective(kind, c, r + t * b) + e * t * t
        best = min(objective(kind, c, r + g * b) + e * g * g for g in grid[::50])
        assert value <= best + 1e-12
        # and no point of the fine grid near t does better
        near = grid[np.abs(grid - t) < 1e-3]
        assert value <= min(objective(kind, c, r + g * b) + e * g * g for g in near) + 1e-12


def test_no_simulation_is_repeated():
    # A sensitivity pass also gives the residuals: no residual pass where a Jacobian was taken, no Jacobian twice.
    t = np.linspace(0, 4, 400)
    rng = np.random.default_rng(2)
    y = decay(t, np.array([2.0, 0.7])) + 0.01 * rng.standard_normal(t.size)
    residuals, jacobian = problem(y, t)
    c = np.full(t.size, 1 / t.size)
    log = []

    def logged(kind, fn):
        return lambda th: log.append((kind, th.tobytes())) or fn(th)

    start, lb, ub = np.array([0.5, 3.0]), np.zeros(2), np.full(2, 10.0)
    res = minimize("l1", logged("r", residuals), logged("j", jacobian), start, lb, ub, c, tol=1e-12)
    assert res.success
    jacobians = [p for k, p in log if k == "j"]
    assert len(set(jacobians)) == len(jacobians)
    for i, (kind, point) in enumerate(log):
        if kind == "r":
            assert ("j", point) not in log[:i]
    # Some accepted trials were simulated with their Jacobian at once (no residual pass first).
    assert sum(("r", p) not in log for p in jacobians) > 1
