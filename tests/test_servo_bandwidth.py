"""servo_bandwidth's physics: the reels follow the CPG through a first-order lag.

1. Driven by the CPG, the model's reel angle agrees with a separately integrated lag
   dy/dt = (A_cmd - y) / tau_s of the CPG's own output (scipy, from the CPG equations of
   the independent reference, tests/reference_lagrangian.py) once both have settled.
   The model's closed form uses the nominal frequency nu; the phase-locked CPG runs a
   little off it, which is most of the remaining difference.
2. The reel amplitude falls with f as 1/sqrt(1 + (2 pi f tau_s)^2), the bias unchanged.
3. Mirror symmetry still holds with the effect on. (At tau_s = 0 the model is bit-identical
   to the one before the effect: tests/test_golden.py; energy balance: tests/test_servo.py.)
"""

import numpy as np
import pytest
import reference_lagrangian as ref
from scipy.integrate import solve_ivp

from werofi_cg import simulate
from werofi_cg.model.chunks import over_states
from werofi_cg.model.simulation import experiment_params, initial_state

TAU = 0.04
STEP = 1 / 600


def swim(model, frequency: float, bias: float, tau_s: float, duration: float):
    """Times, states, parameters and the model's reel angles A (n, 2) of a straight-ahead swim from rest."""
    p = experiment_params(model, frequency, 0.085, bias, None, tau_s=tau_s)
    n = int(round(duration / STEP))
    states = model.simulate_steps(initial_state(model, p), p, STEP, n, with_start=True)[0]
    return STEP * np.arange(n + 1), states, p, over_states(model, "shape", states, p)["A"]


def command(model, states: np.ndarray, p: np.ndarray) -> np.ndarray:
    """The CPG's output chi_i cos(xi_i) + b_i (n, 2): what the reels are told to do."""
    xi = states[:, [model.state_index("xi1"), model.state_index("xi2")]]
    chi = states[:, [model.state_index("chi1"), model.state_index("chi2")]]
    return chi * np.cos(xi) + p[[model.index("b1"), model.index("b2")]]


def test_reel_is_a_first_order_lag_of_the_cpg_output(model):
    f, b, duration = 3.0, 0.2, 14.0
    t, states, p, reel = swim(model, f, b, TAU, duration)
    names = dict(zip(model.param_names, p))

    def rhs(_, z):
        cpg, y = z[:6], z[6:]
        a_cmd = cpg[2:4] * np.cos(cpg[:2]) + b
        return np.concatenate([ref._cpg_rhs(cpg, names), (a_cmd - y) / TAU])

    z0 = np.concatenate([np.zeros(6), [b, b]])  # the lag starts where the command does, at the bias
    sol = solve_ivp(rhs, (0, t[-1]), z0, t_eval=t, rtol=1e-10, atol=1e-12, method="DOP853")
    settled = t >= 12.0
    lagged = sol.y[6:].T[settled]
    amplitude = states[settled][:, model.state_index("chi1")].max()
    err = np.abs(reel[settled] - lagged).max() / amplitude
    # 0.13% when measured: the 0.26% frequency offset below shifts atan(w tau_s) by 1.3 mrad.
    assert err < 0.01, f"reel vs integrated lag: {100 * err:.2f}% of the amplitude"
    # Not vacuous: the reels are far from the command they lag.
    assert np.abs(command(model, states, p)[settled] - lagged).max() > 0.3 * amplitude
    # The closed form's nu against the CPG's own frequency: the CPG runs off nu by a fraction
    # of a percent, and the lag of a sine at that frequency is what the integration gives.
    xi1 = states[settled][:, model.state_index("xi1")]
    actual = (xi1[-1] - xi1[0]) / (t[settled][-1] - t[settled][0]) / (2 * np.pi)
    assert 1e-3 < abs(actual / f - 1) < 2e-2


@pytest.mark.parametrize("tau_s", [TAU, 0.1])
def test_reel_amplitude_rolls_off_as_a_first_order_lag(model, tau_s):
    ratios = []
    for f in (1.0, 2.0, 3.0, 4.0, 5.0):
        t, states, p, reel = swim(model, f, 0.3, tau_s, 10.0)
        last = t >= 10.0 - 2.0 / f  # two whole cycles, long settled
        cmd = command(model, states, p)[last]
        for i in range(2):
            got = np.ptp(reel[last, i]) / np.ptp(cmd[:, i])
            want = 1 / np.sqrt(1 + (2 * np.pi * f * tau_s) ** 2)
            assert got == pytest.approx(want, rel=2e-3), (f, i)
            # The bias passes unchanged: the reel swings about the same centre as the command.
            centre = (reel[last, i].max() + reel[last, i].min()) / 2
            assert centre == pytest.approx(0.3, abs=2e-3 * np.ptp(cmd[:, i]))
        ratios.append(got)
    assert all(np.diff(ratios) < 0)  # the higher f, the shorter the reels fall


def test_mirror_image_of_a_turn_with_slow_servos():
    # -b from CPG phases (pi, pi) mirrors +b from (0, 0) with the servos lagging too.
    kwargs = {"duration": 6.0, "rate": 50.0, "tau_s": 0.06, "d": 0.02}
    left = simulate(bias=0.3, **kwargs)
    right = simulate(bias=-0.3, cpg0=(np.pi, np.pi), **kwargs)
    np.testing.assert_allclose(right.q[:, 0], left.q[:, 0], atol=1e-10)
    np.testing.assert_allclose(right.q[:, 1:], -left.q[:, 1:], atol=1e-10)
    assert np.abs(left.q[:, 1]).max() > 0.02  # it really turns
    off = simulate(bias=0.3, duration=6.0, rate=50.0)
    assert np.abs(off.q[:, 1] - left.q[:, 1]).max() > 1e-3  # and the servos change the turn
