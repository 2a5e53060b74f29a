"""Fixed-step Euler and semi-implicit Euler on the compiled ode (model/fixed_step.py): reproduction studies.

The paper simulates at 1/300 s and does not name its integrator. Explicit Euler at that step
makes the passive fin swing by itself and the fish swim faster; the accurate solution (RK4)
and the semi-implicit step do not. Why: the fin's mode (Phi against K_s, damped by the water
in proportion to the speed) has eigenvalues lambda = -r +- i w with w ~ 74 rad/s and a small
r, and explicit Euler grows such a mode once h > 2 r / |lambda|^2.
"""

from __future__ import annotations

import numpy as np
import pytest

from werofi_cg.errors import UsageError
from werofi_cg.model.fixed_step import integrate_fixed_step, simulate_fixed_step
from werofi_cg.model.simulation import experiment_params, initial_state

WINDOW = (20.0, 40.0)  # the mean over 20-40 s of docs/model.md's reference table


def run(frequency, step, integrator, amplitude=0.09, bias=0.0):
    s = simulate_fixed_step(frequency, amplitude, bias, WINDOW[1], step, integrator)
    return s.mean_speed(*WINDOW), s.fin_excursion(*WINDOW)


@pytest.fixture(scope="module")
def at_1hz():
    return {
        ("rk4", 300): run(1.0, 1 / 300, "rk4"),
        ("euler", 300): run(1.0, 1 / 300, "euler"),
        ("euler", 600): run(1.0, 1 / 600, "euler"),
        ("euler", 1200): run(1.0, 1 / 1200, "euler"),
        ("semi-implicit", 300): run(1.0, 1 / 300, "semi-implicit"),
    }


def test_explicit_euler_at_the_paper_s_step_inflates_the_speed_at_1hz(at_1hz):
    u_rk4, fin_rk4 = at_1hz[("rk4", 300)]
    u_euler, fin_euler = at_1hz[("euler", 300)]
    assert u_euler > 1.8 * u_rk4  # about twice (0.164 against 0.081 m/s)
    assert fin_euler > 0.25 and fin_rk4 < 0.01  # the fin swings by itself: |Phi - beta_2/2| ~ 0.28 rad


def test_the_artefact_vanishes_with_a_stable_step(at_1hz):
    u_rk4, fin_rk4 = at_1hz[("rk4", 300)]
    for key in (("semi-implicit", 300), ("euler", 1200)):
        u, fin = at_1hz[key]
        assert u == pytest.approx(u_rk4, rel=0.01), key
        assert fin < 2 * fin_rk4 + 1e-3, key
    # At 1 Hz 1/600 s is not yet enough (the fin is least damped at the slowest gait) ...
    assert at_1hz[("euler", 600)][0] > 1.3 * u_rk4
    # ... on the turn at 2 Hz it is, as at 2 Hz and above.
    turn_rk4 = run(2.0, 1 / 300, "rk4", 0.085, 0.47)
    turn_300 = run(2.0, 1 / 300, "euler", 0.085, 0.47)
    turn_600 = run(2.0, 1 / 600, "euler", 0.085, 0.47)
    assert turn_300[0] > 1.4 * turn_rk4[0] and turn_300[1] > 0.25
    assert turn_600[0] == pytest.approx(turn_rk4[0], rel=0.02) and turn_600[1] < 0.05


def fin_mode_critical_step(model, states, p, every=3):
    """Explicit Euler's largest stable step 2 r / |lambda|^2 for the fin's mode, along ``states``.

    The Jacobian of the mechanical block by central differences (a test's independent estimate).
    """
    ode = model.function("ode")
    steps = []
    for x in states[::every]:
        jac = np.zeros((8, 8))
        for k in range(8):
            e = np.zeros_like(x)
            e[k] = 1e-6
            jac[:, k] = (np.asarray(ode(x + e, p)).ravel()[:8] - np.asarray(ode(x - e, p)).ravel()[:8]) / 2e-6
        lam = np.linalg.eigvals(jac)
        fin = lam[np.argmax(np.abs(lam.imag))]
        steps.append(2 * abs(fin.real) / abs(fin) ** 2)
    return np.array(steps)


def test_the_fin_mode_explains_which_steps_are_stable(model):
    # Frozen-time eigenvalues along one settled cycle (RK4): at 1 Hz the critical step is below
    # 1/600 s all along (so 1/600 s still swings the fin), at 2 Hz above it on average.
    for f in (1.0, 2.0):
        s = simulate_fixed_step(f, 0.09, 0.0, 40.0, 1 / 300, "rk4")
        h = fin_mode_critical_step(model, s.states[-int(300 / f) :], s.p)
        assert h.max() < 1 / 300  # unstable all along at the paper's step
        assert h.min() > 1 / 2400  # and stable all along at 1/2400 s
        if f == 1.0:
            assert h.max() < 1 / 600
        else:
            assert np.mean(h) > 1 / 600


def test_one_step_is_the_formula(model):
    p = experiment_params(model, 3.0, 0.09, 0.3, k1=1.2, k2=1.2)
    x0 = integrate_fixed_step(model, initial_state(model, p), p, 1 / 300, 200, "rk4")[-1]  # a moving fish
    h = 1 / 300
    xdot = np.asarray(model.function("ode")(x0, p)).ravel()
    euler = integrate_fixed_step(model, x0, p, h, 1, "euler")[1]
    np.testing.assert_allclose(euler, x0 + h * xdot, rtol=1e-14, atol=1e-14)
    semi = integrate_fixed_step(model, x0, p, h, 1, "semi-implicit")[1]
    names = model.state_names
    for q, v in (("X", "dX"), ("Theta", "dTheta"), ("Phi", "dPhi"), ("chi1", "dchi1")):
        iq, iv = names.index(q), names.index(v)
        assert semi[iv] == pytest.approx(euler[iv], abs=1e-14)  # rates: the explicit step
        assert semi[iq] == pytest.approx(x0[iq] + h * euler[iv], abs=1e-14)  # coordinates: the new rate
    assert semi[names.index("xi1")] == pytest.approx(euler[names.index("xi1")], abs=1e-14)


@pytest.mark.parametrize("integrator", ["euler", "semi-implicit"])
def test_first_order_convergence(model, integrator):
    # One second at 2 Hz, at steps where the fin is stable: the error in position halves with the
    # step (the lightly damped fin's own rate reaches that rate later, at smaller steps).
    p = experiment_params(model, 2.0, 0.085, 0.2)
    x0 = initial_state(model, p)
    i_x = model.state_index("X")
    exact = integrate_fixed_step(model, x0, p, 1 / 8000, 8000, "rk4")[-1, i_x]
    errors = [abs(integrate_fixed_step(model, x0, p, 1 / n, n, integrator)[-1, i_x] - exact) for n in (2000, 4000)]
    assert errors[0] / errors[1] == pytest.approx(2.0, rel=0.05)


def test_refusals(model):
    with pytest.raises(UsageError, match="integrator must be one of euler, semi-implicit, rk4"):
        simulate_fixed_step(2.0, duration=1.0, integrator="leapfrog")
    with pytest.raises(UsageError, match="must not exceed the duration"):
        simulate_fixed_step(2.0, duration=0.001, step=0.01)
    with pytest.raises(UsageError, match="frequency"):
        simulate_fixed_step(40.0, duration=1.0)
    swim = simulate_fixed_step(2.0, duration=2.0)
    with pytest.raises(ValueError, match="start < end"):
        swim.mean_speed(1.0, 3.0)
