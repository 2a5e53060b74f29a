"""The multistart's screen (identify/starts.py): where its points fall and which it keeps."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
from scipy.stats import qmc

from werofi_cg.errors import UsageError
from werofi_cg.identify.starts import MIN_SEPARATION, screen_size, screened, to_box


def test_the_screen_is_log_uniform_over_positive_bounds_and_uniform_across_zero():
    u = qmc.Sobol(2, scramble=True, seed=1).random_base2(12)
    lower, upper = np.array([0.01, -0.3]), np.array([10.0, 0.3])
    x = to_box(u, lower, upper)
    assert np.all(x >= lower) and np.all(x <= upper)
    # Log-uniform on [0.01, 10]: a third of the points per decade, the median at the geometric centre.
    decades = np.histogram(np.log10(x[:, 0]), bins=[-2, -1, 0, 1])[0] / len(x)
    assert decades == pytest.approx([1 / 3] * 3, abs=0.01)
    assert np.median(x[:, 0]) == pytest.approx(np.sqrt(0.01 * 10.0), rel=0.02)
    # Uniform on [-0.3, 0.3] (a current): as many points below zero as above, the mean at zero.
    assert np.mean(x[:, 1] < 0) == pytest.approx(0.5, abs=0.01)
    assert np.mean(x[:, 1]) == pytest.approx(0.0, abs=0.005)


def test_screen_sizes_are_powers_of_two_and_grow_with_the_starts():
    assert [screen_size(n) for n in (1, 4, 5, 8, 20)] == [64, 64, 128, 128, 512]


def _problem(residuals):
    return SimpleNamespace(
        names=("a", "b"),
        lower=np.array([0.01, 0.01]),
        upper=np.array([10.0, 10.0]),
        kind="l1",
        c=np.array([1.0, 1.0]),
        objective_residuals=residuals,
    )


def test_the_screen_keeps_the_lowest_points_apart_from_each_other():
    # Two valleys, a shallow one at (0.1, 0.1) and a deep one at (3, 3): sum |log theta - log centre|.
    def residuals(theta):
        shallow = np.log(theta / 0.1)
        deep = np.log(theta / 3.0)
        return deep if np.abs(deep).sum() < np.abs(shallow).sum() + 0.5 else shallow + 0.25

    prob = _problem(residuals)
    taken, m = screened(prob, 4, seed=7)
    assert m == 64 and len(taken) == 4
    values = [np.abs(residuals(t)).sum() for t in taken]
    u = qmc.Sobol(2, scramble=True, seed=7).random_base2(6)
    every = np.array([np.abs(residuals(p)).sum() for p in to_box(u, prob.lower, prob.upper)])
    assert values[0] == pytest.approx(every.min())  # the lowest point of the screen is the first extra start
    assert values == sorted(values)
    # The deep valley is found, and the kept points are not neighbours in the unit cube,
    # though the four lowest of the screen are.
    assert np.all(np.abs(np.log(taken[0] / 3.0)) < 0.6)

    def closest(cube):
        return min(np.linalg.norm(p - q) for i, p in enumerate(cube) for q in cube[i + 1 :])

    assert closest([(np.log(t) - np.log(0.01)) / np.log(1000.0) for t in taken]) >= MIN_SEPARATION - 1e-9
    assert closest(u[np.argsort(every)[:4]]) < MIN_SEPARATION
    # The same seed gives the same starts; another seed other ones.
    again, _ = screened(prob, 4, seed=7)
    other, _ = screened(prob, 4, seed=8)
    assert all(np.array_equal(p, q) for p, q in zip(taken, again))
    assert not np.array_equal(taken[0], other[0])


def test_a_point_whose_simulation_is_not_finite_is_never_a_start():
    def residuals(theta):
        return np.array([np.nan, 0.0]) if theta[0] < 1.0 else np.log(theta)

    taken, _ = screened(_problem(residuals), 3, seed=0)
    assert len(taken) == 3 and all(t[0] >= 1.0 for t in taken)
    assert screened(_problem(residuals), 0, seed=0) == ([], 0)
    # Nowhere finite: no extra start at all, rather than starts the fit cannot begin from.
    assert screened(_problem(lambda theta: np.array([np.inf, 0.0])), 3, seed=0) == ([], 64)


def test_a_screen_over_an_infinite_bound_is_refused():
    prob = _problem(np.log)
    prob.upper = np.array([10.0, np.inf])
    with pytest.raises(UsageError, match=r"--multistart: b has an infinite bound"):
        screened(prob, 2, seed=0)


def test_the_screen_gets_a_fit_out_of_the_valley_its_start_is_stuck_in(two_runs):
    # Started at a soft fin spring (K_s = 0.05), the fit stays there, 38% above the optimum the
    # default start reaches. Four screened starts find that optimum, for each of four seeds.
    from conftest import TRUTH

    from werofi_cg.identify.fit import Identification
    from werofi_cg.report.fit_report import fit_record

    fix = {n: v for n, v in TRUTH.items() if n not in ("c_m", "c_d3", "K_s")}
    best = Identification(fix=fix, verbose=False).fit(two_runs).objective_value_
    stuck = Identification(fix=fix, start={"K_s": 0.05}, verbose=False)
    assert stuck.variant().fit(two_runs).objective_value_ > 1.2 * best
    for seed in range(4):
        fit = stuck.variant(multistart=4, seed=seed).fit(two_runs)
        assert fit.objective_value_ == pytest.approx(best, rel=1e-6)
        assert fit.best_start_ >= 1 and fit.screened_ == 64
        assert fit.params_["K_s"] == pytest.approx(TRUTH["K_s"], rel=0.1)
    solver = fit_record(fit)["solver"]
    assert solver["screened_points"] == 64 and solver["best_start"] == fit.best_start_ >= 1
    assert fit_record(stuck.variant().fit(two_runs))["solver"]["screened_points"] == 0
