"""The settled speed of a gait (werofi_cg.model.settled): the sweep's rule, a fixed window, exact dU/dtheta.

The derivatives come from the compiled forward sensitivities started at S0 = d x0 / d theta;
they are checked against central differences of the whole chain (start state, swim, marker,
window mean) at the same fixed window and step.
"""

import numpy as np
import pytest

from werofi_cg.errors import SimulationError
from werofi_cg.model.measures import cycle_means
from werofi_cg.model.settle import holds_at, settled_cycle
from werofi_cg.model.settled import Window, direction_matrix, find_window, settled_speed, window_weights
from werofi_cg.model.simulation import experiment_params
from werofi_cg.sweep.gait import GaitSettings, run_gait
from werofi_cg.sweep.grid import Gait

H = 1 / 300


@pytest.mark.parametrize("frequency", [1.0, 1.25, 2.0, 3.3, 4.7])
@pytest.mark.parametrize("cycles", [1, 3])
def test_window_weights_are_the_cycle_means(frequency, cycles):
    # Periods on the grid (1, 2 Hz) and off it (1.25 Hz: 240 steps, 3.3 and 4.7 Hz: fractions).
    rng = np.random.default_rng(7)
    v = rng.normal(1.0, 0.3, 3001)
    means = cycle_means(H * np.arange(v.size), v, frequency)
    for k in (0, 2, 5):
        j0, w = window_weights(H, k / frequency, (k + cycles) / frequency)
        assert w.sum() == pytest.approx(1.0, abs=1e-12)  # a mean of a constant is the constant
        assert w @ v[j0 : j0 + len(w)] == pytest.approx(means[k : k + cycles].mean(), abs=1e-13)


@pytest.mark.parametrize("gait", [(2.0, 0.085, 0.47), (5.0, 0.09, 0.0)])
def test_without_a_window_it_is_the_sweep_s_number(model, gait):
    row = run_gait(Gait(0, *gait), GaitSettings())
    s = settled_speed(model, experiment_params(model, *gait))
    assert s.U == pytest.approx(row.U, rel=1e-12)
    assert s.Sw == pytest.approx(row.Sw, rel=1e-12)
    assert s.settled and s.window.cycles == 1
    assert s.window.end == pytest.approx(row.duration, abs=1e-12)  # the same settled cycle
    assert s.change == pytest.approx(row.change, rel=1e-6)


def test_a_window_over_the_settled_half_averages_those_cycles(model):
    p = experiment_params(model, 4.0, 0.09, 0.0)
    one = find_window(model, p)
    k = one.first_cycle
    three = find_window(model, p, cycles=3)
    assert (three.first_cycle, three.cycles) == (k - 2, 3)
    means = [settled_speed(model, p, Window(4.0, j, 1, H)).U for j in (k - 2, k - 1, k)]
    assert settled_speed(model, p, three).U == pytest.approx(np.mean(means), rel=1e-12)
    with pytest.raises(ValueError, match="settled cycles"):
        find_window(model, p, cycles=k)


def test_the_flag_says_when_a_fixed_window_is_not_settled(model):
    # At 1 Hz the speed still climbs for tens of seconds; cycles 5-6 are far from settled.
    p = experiment_params(model, 1.0, 0.09, 0.0)
    early = settled_speed(model, p, Window(1.0, 6, 1, H))
    late = settled_speed(model, p)
    assert not early.settled and late.settled
    assert early.U < 0.9 * late.U


def test_the_settle_rule_is_one_rule():
    # A ramp that flattens: settled_cycle's k is the first at which holds_at holds.
    means = 1.0 - 0.5 * 0.6 ** np.arange(40)
    k = settled_cycle(means)
    assert k is not None and holds_at(means, k)
    assert not any(holds_at(means, j) for j in range(k))


def finite_difference(model, p, window, weights, e):
    """Central difference of U along ``weights`` at the fixed window, Richardson-extrapolated."""

    def u(h):
        q = p.copy()
        for name, w in weights.items():
            q[model.index(name)] += h * w
        return settled_speed(model, q, window).U

    def d(h):
        return (u(h) - u(-h)) / (2 * h)

    return (4 * d(e / 2) - d(e)) / 3


DIRECTIONS = {
    "wire gain (k1 = k2)": {"k1": 1.0, "k2": 1.0},
    "k1": {"k1": 1.0},
    "tau_s": {"tau_s": 1.0},
    "c_d0": {"c_d0": 1.0},
    "K_s": {"K_s": 1.0},
    "marker_x": {"marker_x": 1.0},
    "marker_y": {"marker_y": 1.0},
}


def test_sensitivities_match_central_differences(model):
    # A turn (so that k moves Phi's rest angle at the start) with the servo lag on.
    extra = {"k1": 1.3, "k2": 1.1, "tau_s": 0.03, "marker_x": 0.05, "marker_y": 0.01}
    p = experiment_params(model, 3.0, 0.08, 0.35, **extra)
    window = find_window(model, p)
    s = settled_speed(model, p, window, list(DIRECTIONS.values()))
    assert s.dU.shape == (len(DIRECTIONS),)
    for j, (name, weights) in enumerate(DIRECTIONS.items()):
        fd = finite_difference(model, p, window, weights, 1e-4 if name != "tau_s" else 1e-5)
        assert s.dU[j] == pytest.approx(fd, rel=1e-5, abs=1e-9), name
    # Not trivially zero: each direction moves the speed.
    assert np.all(np.abs(s.dU[[0, 1, 2, 5]]) > 1e-3)


def test_more_directions_than_one_pass_holds(model):
    p = experiment_params(model, 5.0, 0.09, 0.2, tau_s=0.02)
    window = find_window(model, p)
    names = ["c_m", "c_f0", "c_f12", "c_f3", "c_d0", "c_d12", "c_d3", "K_s", "k1", "k2", "tau_s"]
    assert len(names) > model.sens_directions
    many = settled_speed(model, p, window, names)
    few = settled_speed(model, p, window, names[-3:])
    np.testing.assert_allclose(many.dU[-3:], few.dU, rtol=1e-12)
    assert many.U == few.U == settled_speed(model, p, window).U


def test_at_tau_s_zero_the_roll_off_is_a_time_shift(model):
    # d/dtau of the lag atan(w tau) is w at 0 and the gain 1/sqrt(1 + (w tau)^2) is flat there:
    # to first order tau_s is then servo_delay's d, and a time shift of a settled gait is no
    # change of its speed. So at 0 the score of tau_s is d's, and tiny beside its slope at 0.03 s.
    for f in (1.0, 5.0):
        gains = {"k1": 1.2, "k2": 1.2}
        p0 = experiment_params(model, f, 0.09, 0.0, **gains)
        window = find_window(model, p0)
        at_zero = settled_speed(model, p0, window, ["tau_s", "d"])
        typical = settled_speed(model, experiment_params(model, f, 0.09, 0.0, tau_s=0.03, **gains), window, ["tau_s"])
        assert at_zero.dU[0] == pytest.approx(at_zero.dU[1], rel=1e-9, abs=1e-12)
        assert abs(at_zero.dU[0]) < 0.01 * abs(typical.dU[0])
        assert typical.dU[0] < 0 and typical.U < at_zero.U  # the roll-off slows the fish


def test_refusals(model):
    p = experiment_params(model, 2.0, 0.085, 0.0)
    with pytest.raises(ValueError, match="no compiled sensitivity to 'gamma1'"):
        direction_matrix(model, ["gamma1"])
    with pytest.raises(ValueError, match="empty"):
        direction_matrix(model, [{}])
    with pytest.raises(ValueError, match="window is for 3 Hz"):
        settled_speed(model, p, Window(3.0, 10, 1, H))
    with pytest.raises(ValueError, match="not a window"):
        Window(2.0, 3, 0, H)
    with pytest.raises(SimulationError, match="not settled within 2 s"):
        find_window(model, p, max_duration=2.0)
