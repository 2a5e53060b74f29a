"""Physics of the compiled model: conservation, symmetry, limits, reference values."""

import numpy as np
import pytest
from conftest import HYDRO_ZERO, call

from werofi_cg.model.simulation import initial_state, integrate, simulate

ALL_EFFECTS_OFF = {"c_s": 0.0, "u_cx": 0.0, "u_cy": 0.0, "c_r": 0.0, "c_my": 0.0, "d": 0.0, "c_n": 0.0}


def test_without_water_momentum_is_conserved(model):
    # No external force: linear momentum stays 0 and angular momentum about the CM stays 0
    # while the tail beats, and the fish still wiggles (a non-trivial motion).
    p = model.params(**HYDRO_ZERO, nu1=2.0, nu2=2.0)
    step = 1 / 3000
    states = integrate(model, initial_state(model, p), p, step, 6000)
    lin = np.array([call(model, "momentum", s, p)[0] for s in states[::200]])
    ang = np.array([call(model, "momentum", s, p)[1] for s in states[::200]])
    assert np.abs(lin).max() < 1e-8
    assert np.abs(ang).max() < 1e-8
    assert np.ptp(states[:, 2]) > 0.01  # the head yaws
    assert np.abs(states[:, 7]).max() > 0.1  # the fin joint moves


def test_momentum_function_is_not_trivially_zero(model):
    # Guard for the test above: a moving state has momentum.
    p = model.params()
    x = np.zeros(14)
    x[4] = 0.2
    lin, _ = call(model, "momentum", x, p)
    assert lin[0] == pytest.approx(0.2 * 2.46, rel=1e-12)


def test_mirror_image_of_a_turn():
    # -b from CPG phases (pi, pi) is the mirror image of +b from (0, 0) (MODEL.md Sec. 5).
    left = simulate(bias=0.3, duration=6.0, rate=50.0)
    right = simulate(bias=-0.3, duration=6.0, rate=50.0, cpg0=(np.pi, np.pi))
    np.testing.assert_allclose(right.q[:, 0], left.q[:, 0], atol=1e-10)
    np.testing.assert_allclose(right.q[:, 1:], -left.q[:, 1:], atol=1e-10)
    assert np.abs(left.q[:, 1]).max() > 0.05  # it really turns


def test_same_start_turns_differ():
    # From the same CPG start, -b is not the mirror of +b: the check above is not vacuous.
    left = simulate(bias=0.3, duration=6.0)
    right = simulate(bias=-0.3, duration=6.0)
    assert np.abs(right.q[:, 1] + left.q[:, 1]).max() > 1e-4


def test_bias_zero_swims_straight():
    # Without bias the heading only wobbles (a slow sideslip oscillation of a few degrees)
    # while the turn at b = 0.47 rad sweeps through several radians in the same time.
    straight = simulate(bias=0.0, duration=60.0)
    turn = simulate(bias=0.47, duration=60.0)
    assert np.abs(straight.q[:, 2]).max() < 0.15
    assert abs(straight.y[-1]) < 0.05 * abs(straight.x[-1] - straight.x[0])
    assert straight.turning_radius is None
    assert abs(turn.q[-1, 2] - turn.q[0, 2]) > 5.0
    yaw_rate = (turn.q[-1, 2] - turn.q[-51, 2]) / 1.0
    assert turn.turning_radius == pytest.approx(turn.U / abs(yaw_rate), rel=0.02)


@pytest.mark.parametrize(
    ("frequency", "amplitude", "bias", "expected", "duration"),
    [
        (1.0, 0.085, 0.0, 0.07639, 240.0),
        (2.0, 0.085, 0.0, 0.15341, 60.0),
        (3.0, 0.085, 0.0, 0.23252, 60.0),
        (5.0, 0.090, 0.0, 0.44133, 40.0),
        (2.0, 0.085, 0.47, 0.14825, 60.0),
    ],
)
def test_reference_steady_speeds(frequency, amplitude, bias, expected, duration):
    # MODEL.md Sec. 8: an independent implementation (Kane's method, adaptive integration).
    swim = simulate(frequency=frequency, amplitude=amplitude, bias=bias, duration=duration)
    assert swim.steady.settled
    assert swim.U == pytest.approx(expected, rel=1e-3)


def test_tail_tip_amplitude_is_the_reference(model):
    # MODEL.md Sec. 2: k = 0.67 with Table I amplitudes gives 8.5 cm at the tail tip, head frame,
    # Phi at its rest angle.
    p = model.params()
    x = np.zeros(14)
    x[10:12] = (0.66, 0.57)  # settled amplitudes chi = gamma
    lateral = []
    for xi1 in np.linspace(0, 2 * np.pi, 721):
        x[8], x[9] = xi1, xi1 - 1.197
        _, beta, _ = call(model, "shape", x, p)
        x[3] = beta[1] / 2
        lateral.append(call(model, "shape", x, p)[2][1])
    assert (max(lateral) - min(lateral)) / 2 == pytest.approx(0.085, abs=0.002)


def test_cpg_phase_lock(model):
    # The stable phase lock xi2 - xi1 = -1.197 rad (MODEL.md Sec. 2).
    p = model.params()
    states = integrate(model, initial_state(model, p), p, 1 / 300, 300 * 20)
    lag = np.angle(np.exp(1j * (states[-1, 9] - states[-1, 8])))
    assert lag == pytest.approx(-1.197, abs=2e-3)
    np.testing.assert_allclose(states[-1, 10:12], (0.66, 0.57), rtol=1e-6)
