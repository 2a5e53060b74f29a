"""The speed estimator: exact on polynomials, the documented frequency and noise response."""

import numpy as np
import pytest
from scipy.optimize import brentq
from scipy.signal import savgol_filter

from werofi_cg.measurements.estimator import estimate_speed, velocity_operator


def ripple_gain(rate: float, freq: float) -> float:
    t = np.arange(0.0, 12.0, 1.0 / rate)
    v = velocity_operator(t) @ np.sin(2 * np.pi * freq * t)
    inner = slice(t.size // 4, -t.size // 4)
    return float(np.abs(v[inner]).max() / (2 * np.pi * freq))


def test_exact_on_lines_and_parabolas_ends_included():
    t = np.arange(0.0, 2.0, 0.02)
    np.testing.assert_allclose(estimate_speed(t, 0.3 - 0.12 * t, 0.05 * t), np.hypot(0.12, 0.05), rtol=1e-9)
    np.testing.assert_allclose(estimate_speed(t, 0.1 * t**2, 0 * t), 0.2 * t, atol=1e-9)


def test_operator_is_savitzky_golay():
    rng = np.random.default_rng(0)
    for rate, window in ((50, 15), (300, 91)):
        t = np.arange(0.0, 5.0, 1 / rate)
        x = rng.normal(size=t.size)
        want = savgol_filter(x, window, 3, deriv=1, delta=1 / rate, mode="interp")
        np.testing.assert_allclose(velocity_operator(t) @ x, want, atol=1e-9)


@pytest.mark.parametrize(("rate", "f3db"), [(50, 4.23), (300, 4.12)])
def test_3db_frequency_as_documented(rate, f3db):
    assert brentq(lambda f: ripple_gain(rate, f) - 2**-0.5, 2.0, 8.0) == pytest.approx(f3db, abs=0.01)
    assert ripple_gain(rate, 2.0) > 0.97


def test_noise_gain_as_documented():
    rng = np.random.default_rng(1)
    t = np.arange(0.0, 60.0, 0.02)
    noise = rng.normal(0, 1e-3, t.size)
    v = velocity_operator(t) @ noise
    assert np.std(v[100:-100]) == pytest.approx(0.152e-3 / 0.02, rel=0.05)


def test_nonuniform_times_exact_on_a_line_and_close_on_a_swim():
    rng = np.random.default_rng(1)
    h = 0.02
    t = np.arange(0.0, 6.0, h) + rng.uniform(-0.1, 0.1, 300) * h
    np.testing.assert_allclose(estimate_speed(t, -0.15 * t, 0.05 * t), np.hypot(0.15, 0.05), rtol=1e-9)
    uniform = np.linspace(t[0], t[-1], t.size)
    x = lambda s: -0.15 * s + 0.01 * np.sin(2 * np.pi * 2 * s)  # noqa: E731
    on_grid = estimate_speed(uniform, x(uniform), 0 * uniform)
    off_grid = estimate_speed(t, x(t), 0 * t)
    assert np.abs(np.interp(t, uniform, on_grid) - off_grid)[20:-20].max() < 2e-3


def test_rejects_bad_input():
    t = np.arange(10.0)
    with pytest.raises(ValueError, match="equal length"):
        estimate_speed(t, t[:-1], t)
    with pytest.raises(ValueError, match="at least 5"):
        estimate_speed(t[:4], t[:4], t[:4])
    with pytest.raises(ValueError, match="increasing"):
        estimate_speed(t[::-1], t, t)


def test_irregular_branch_is_the_uniform_filter_on_uniform_times():
    # The generalised filter (used when steps vary by > 1%) reduces to Savitzky-Golay exactly.
    from werofi_cg.measurements.estimator import _irregular_operator, _uniform_operator

    for rate in (10, 50, 300):
        t = np.arange(0.0, 5.0, 1 / rate)
        uniform = _uniform_operator(t.size, 1 / rate).toarray()
        np.testing.assert_allclose(_irregular_operator(t, 1 / rate).toarray(), uniform, atol=1e-11)


def test_operators_are_canonical_for_casadi():
    rng = np.random.default_rng(2)
    for t in (np.arange(0.0, 3.0, 0.02), np.sort(rng.uniform(0.0, 3.0, 150)), np.r_[0:2:0.02, 3:5:0.02]):
        d = velocity_operator(t)
        assert d.has_canonical_format and d.has_sorted_indices
