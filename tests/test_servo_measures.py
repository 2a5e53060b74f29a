"""The runtime's servo measures (werofi_cg.model.servo) and the Fig. 10-like figure.

On the states a ``simulate`` returns (50 Hz output): the steady cycle is the CPG's own
period (checked against the reel angle's zero crossings, not the phase it was found
from), the servos' mean total power equals the water's over it, COT is (P1 + P2) / U
with U the swim's steady speed, and the compiled chunk function is built once per model.
"""

from __future__ import annotations

import numpy as np
import pytest

from werofi_cg.model.chunks import chunk_function
from werofi_cg.model.servo import servo_measures, window_mean
from werofi_cg.model.simulation import simulate
from werofi_cg.report.servo_figure import servo_figure


@pytest.fixture(scope="module")
def swim():
    return simulate(frequency=2.0, duration=40.0)


@pytest.fixture(scope="module")
def measures(model, swim):
    return servo_measures(model, swim.states, swim.p, swim.t, swim.frequency)


def upward_crossings(t: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Times where y crosses 0 upward, linearly interpolated."""
    k = np.flatnonzero((y[:-1] < 0) & (y[1:] >= 0))
    return t[k] - y[k] * (t[k + 1] - t[k]) / (y[k + 1] - y[k])


def test_the_cycle_is_the_reel_angles_period_not_one_over_nu(measures):
    t_a, t_b = measures.cycle
    crossings = upward_crossings(measures.t, measures.A[:, 0])
    period = np.diff(crossings[-4:]).mean()
    assert t_b - t_a == pytest.approx(period, rel=1e-4)
    assert abs((t_b - t_a) * 2.0 - 1) > 1e-3


def test_mean_servo_power_is_the_water_power(measures):
    water = window_mean(measures.t, measures.P_water, *measures.cycle)
    assert measures.total_power == pytest.approx(water, rel=1e-2)
    assert all(ptp > abs(mean) for ptp, mean in zip(measures.ptp_power, measures.mean_power))
    assert all(tau > 0 for tau in measures.mean_abs_tau)


def test_cost_of_transport_is_total_power_over_speed(measures, swim):
    assert measures.U == pytest.approx(swim.U, rel=2e-3)
    assert measures.cot == pytest.approx(measures.total_power / measures.U, rel=1e-12)
    assert measures.tau.shape == measures.P.shape == measures.A.shape == (len(swim.t), 2)


def test_the_compiled_chunk_function_is_built_once_per_model(model, swim, measures):
    first = chunk_function(model, "servo")
    again = servo_measures(model, swim.states[-200:], swim.p, swim.t[-200:], swim.frequency)
    assert chunk_function(model, "servo") is first
    assert again.mean_power == pytest.approx(measures.mean_power, rel=1e-9)


def test_states_shorter_than_a_cycle_are_refused(model, swim):
    with pytest.raises(ValueError, match="less than one whole CPG cycle"):
        servo_measures(model, swim.states[-10:], swim.p, swim.t[-10:], swim.frequency)


def test_figure_is_written(measures, tmp_path):
    path = servo_figure(measures, tmp_path / "servo.png", "2 Hz")
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert [p.name for p in tmp_path.iterdir()] == ["servo.png"]  # no temporary left behind


def test_reference_servo_power_at_1hz(model):
    # The README's numbers (Table III, EI = 0.05 N m^2, 1 Hz, 8.5 cm, 240 s, 50 Hz samples).
    swim = simulate(frequency=1.0, duration=240.0)
    m = servo_measures(model, swim.states, swim.p, swim.t, swim.frequency)
    assert swim.steady.settled
    np.testing.assert_allclose(m.mean_power, (0.32345, -0.31159), rtol=1e-3)
    np.testing.assert_allclose(m.ptp_power, (1.4332, 0.69045), rtol=1e-3)
    np.testing.assert_allclose(m.mean_abs_tau, (0.21880, 0.12251), rtol=1e-3)
    assert m.cot == pytest.approx(0.15525, rel=1e-3)
