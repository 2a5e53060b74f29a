"""The error, noise floor and leave-one-out error of a steady table (measurements/steady_error.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from werofi_cg.measurements.steady_error import (
    improves_beyond_floor,
    leave_one_out,
    noise_floor,
    row_errors,
    table_error,
)

# The paper's four points and the Table III model's settled speeds at them (data/paper/).
MEASURED = np.array([0.2916, 0.1899, 0.5082, 0.58])
SD = 0.05 * MEASURED


def test_errors_by_hand():
    modelled = np.array([0.1458, 0.1899 * 1.1, 0.5082, 0.58 * 0.75])
    np.testing.assert_allclose(row_errors(MEASURED, modelled), [-50.0, 10.0, 0.0, -25.0], atol=1e-12)
    assert table_error(MEASURED, modelled) == pytest.approx(85.0 / 4)
    assert math.isnan(table_error(MEASURED, [0.2, np.nan, 0.5, 0.6]))  # a failed swim is not a small error


def test_the_floor_is_a_right_model_s_error():
    # 5% sd on every row: F = sqrt(2/pi) * 5% = 3.99%; and the mean error of the true speeds under
    # normal noise of that sd comes out at F (200000 draws: standard error ~0.005 points).
    assert noise_floor(MEASURED, SD) == pytest.approx(100 * 0.05 * math.sqrt(2 / math.pi))
    rng = np.random.default_rng(3)
    sd = MEASURED * np.array([0.02, 0.03, 0.05, 0.05])
    draws = MEASURED + sd * rng.standard_normal((200_000, 4))
    errors = np.mean(np.abs(MEASURED - draws) / draws, axis=1)  # error of the right model on each table
    floor = noise_floor(MEASURED, sd)
    # Relative to the measured speed, which is noisy too: the expectation is F (1 + 2 (s/U)^2 + ...),
    # 0.5% above F at s = 5% of U.
    assert 100 * errors.mean() == pytest.approx(floor, rel=0.01)
    assert 100 * errors.mean() != pytest.approx(100 * np.mean(sd / MEASURED), rel=0.05)  # not the plain sd


def ols_predict(x, y):
    def predict(kept, i):
        a = np.column_stack([np.ones(len(kept)), x[list(kept)]])
        coef = np.linalg.lstsq(a, y[list(kept)], rcond=None)[0]
        return coef[0] + coef[1] * x[i]

    return predict


def test_leave_one_out_against_the_hat_matrix():
    # For least squares the held-out residual is e_i / (1 - h_ii) with h the hat matrix (Cook 1977):
    # an independent derivation of what leave_one_out computes by refitting.
    x = np.array([1.0, 2.0, 4.0, 5.0, 2.5])
    y = np.array([0.19, 0.26, 0.51, 0.58, 0.33])
    a = np.column_stack([np.ones_like(x), x])
    hat = a @ np.linalg.solve(a.T @ a, a.T)
    residual = y - hat @ y
    held_out = y - residual / (1 - np.diag(hat))
    loo = leave_one_out(y, ols_predict(x, y))
    np.testing.assert_allclose(loo.predicted, held_out, rtol=1e-12)
    assert loo.error == pytest.approx(np.mean(100 * np.abs(residual / (1 - np.diag(hat))) / y))


def test_with_nothing_to_fit_leave_one_out_is_the_error():
    modelled = np.array([0.148, 0.082, 0.338, 0.441])
    loo = leave_one_out(MEASURED, lambda kept, i: modelled[i])
    assert loo.error == pytest.approx(table_error(MEASURED, modelled), rel=1e-14)


def test_a_fitted_right_model_sits_below_the_floor_and_its_loo_above():
    # What the module docstring says about fitted models, checked on a right linear model.
    rng = np.random.default_rng(11)
    x = np.array([1.0, 2.0, 4.0, 5.0])
    truth = 0.05 + 0.1 * x
    sd = 0.01
    fitted, held = [], []
    for _ in range(3000):
        y = truth + sd * rng.standard_normal(4)
        a = np.column_stack([np.ones_like(x), x])
        fitted.append(table_error(y, a @ np.linalg.lstsq(a, y, rcond=None)[0]))
        held.append(leave_one_out(y, ols_predict(x, y)).error)
    floor = noise_floor(truth, np.full(4, sd))
    assert np.mean(fitted) < floor * math.sqrt(2 / 4) * 1.05
    assert np.mean(held) > floor * math.sqrt(4 / 2) * 0.95


def test_the_stop_rule_and_refusals():
    assert improves_beyond_floor(40.9, 3.6, 4.0) and not improves_beyond_floor(26.4, 24.0, 4.0)
    with pytest.raises(ValueError, match="> 0"):
        table_error([0.2, 0.0], [0.2, 0.1])
    with pytest.raises(ValueError, match="3 values for 4 rows"):
        row_errors(MEASURED, MEASURED[:3])
    with pytest.raises(ValueError, match="uncertainties"):
        noise_floor(MEASURED, [0.01, 0.0, 0.01, 0.01])
    with pytest.raises(ValueError, match="at least 2"):
        leave_one_out([0.2], lambda kept, i: 0.2)
