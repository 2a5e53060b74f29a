"""Servo torque and power (MODEL.md Sec. 6): physics checks of the generated ``servo`` function.

1. Energy over whole cycles: in a settled swim the stored energies (bodies, fin spring,
   spine, isotropic added mass) return each cycle, so the servos' mean power equals the
   power the water (drag, lateral added mass, every effect) takes.
2. The torques are the inverse dynamics of the independent numerical Lagrangian
   (tests/reference_lagrangian.py, beta as coordinates), at random states with every
   effect on.
3. In vacuum the servos' work equals the change of the total energy (kinetic, fin
   spring, spine) all along a swim.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import reference_lagrangian as ref
from conftest import HYDRO_ZERO, call, random_state
from test_reference import random_params

from werofi_cg.model.servo import evaluate
from werofi_cg.model.simulation import experiment_params, initial_state, integrate

ARC = 0.08  # lh_1 = lh_2 [m], MODEL.md Sec. 1


def mapped(model, name: str, states: np.ndarray, p: np.ndarray) -> list[np.ndarray]:
    """A compiled function over the rows of ``states``: its outputs, one row per state."""
    out = model.function(name).map(states.shape[0])(states.T, p)
    out = out if isinstance(out, tuple) else (out,)
    return [np.asarray(o).T.squeeze() for o in out]


def swim(model, p: np.ndarray, duration: float, step: float) -> tuple[np.ndarray, np.ndarray]:
    """Times and states of a swim from rest with the compiled RK4 loop."""
    n = int(round(duration / step))
    return step * np.arange(n + 1), integrate(model, initial_state(model, p), p, step, n)


def cycle_mean(t: np.ndarray, y: np.ndarray, t_a: float, t_b: float) -> float:
    """Mean of y over [t_a, t_b]: cumulative trapezoid, interpolated at both ends."""
    cum = np.concatenate([[0.0], np.cumsum(np.diff(t) * (y[1:] + y[:-1]) / 2)])
    return float(np.diff(np.interp([t_a, t_b], t, cum))[0] / (t_b - t_a))


# --- 1. servo work = water work over whole cycles ------------------------------------------


def effects_on(model) -> dict[str, float]:
    """Every effect at its typical value (the manifest's), a current included."""
    return {n: info.typical for n, info in model.param_info.items() if info.group == "effect"}


@pytest.mark.parametrize("case", ["table3", "all_effects", "servo_bandwidth"])
def test_servo_power_equals_water_power_over_whole_cycles(model, case):
    # servo_bandwidth alone, strongly: the reels lag and fall 40% short of the command, and the
    # power is the torque times the reel's own rate, not the command's.
    extra = {"all_effects": effects_on(model), "servo_bandwidth": {"tau_s": 0.1}}.get(case, {})
    p = experiment_params(model, 2.0, 0.085, 0.0, **extra)
    t, states = swim(model, p, 60.0, 1 / 300)
    out = evaluate(model, states, p)
    # Whole cycles of the CPG itself: its phase xi_1 advances by exactly 2 pi per beat, and
    # the coupled oscillators do not run at nu (here the cycle is ~0.4% short of 1/nu).
    xi1 = states[:, model.state_index("xi1")]
    n_cycles = 10
    t_a, t_b = np.interp(xi1[-1] - 2 * np.pi * n_cycles, xi1, t), t[-1]
    period = (t_b - t_a) / n_cycles
    assert abs(period * 2.0 - 1) > 1e-3  # the CPG is off nu: a 1/nu window would be wrong
    servo = cycle_mean(t, out["P"].sum(axis=1), t_a, t_b)
    water = cycle_mean(t, out["P_water"], t_a, t_b)
    assert water > 0
    # P1 and P2 are each far larger than their sum (the spine passes power between them).
    assert max(abs(cycle_mean(t, out["P"][:, i], t_a, t_b)) for i in range(2)) > 3 * abs(servo)
    assert servo == pytest.approx(water, rel=1e-2)


# --- 2. the torques against the reference Lagrangian ---------------------------------------


def spine_params(rng: np.random.Generator) -> dict[str, float]:
    return {"EI_1": rng.uniform(0.01, 0.2), "EI_2": rng.uniform(0.01, 0.2)}


@pytest.mark.parametrize("seed", range(6))
def test_torques_match_numerical_lagrangian_all_effects_on(model, seed):
    rng = np.random.default_rng(200 + seed)
    p = random_params(rng, model) | spine_params(rng)
    x = random_state(rng)
    q_beta, tau, power, _, _, _ = call(model, "servo", x, model.params(**p))
    want = ref.wires(x, p)
    scale = np.abs(want["Q_beta"]).max()
    np.testing.assert_allclose(q_beta, want["Q_beta"], rtol=1e-8, atol=1e-9 * scale)
    np.testing.assert_allclose(tau, want["tau"], rtol=1e-8, atol=1e-9 * scale)
    np.testing.assert_allclose(power, want["P"], rtol=1e-8, atol=1e-9 * np.abs(want["P"]).max())


def test_torques_match_at_a_straight_tail(model):
    rng = np.random.default_rng(300)
    p = random_params(rng, model) | spine_params(rng) | {"b1": 0.0, "b2": 0.0}
    for chi in (0.0, 1e-12, 1e-7):
        x = random_state(rng, beta_zero=True)
        x[10:12] = chi
        q_beta = call(model, "servo", x, model.params(**p))[0]
        want = ref.wires(x, p)["Q_beta"]
        assert np.isfinite(q_beta).all()
        np.testing.assert_allclose(q_beta, want, rtol=1e-8, atol=1e-9 * np.abs(want).max())


def test_spine_stiffness_adds_its_elastic_torque_only(model):
    # EI enters Q_beta as (EI / lh) beta and nothing else: the motion (ode) does not see it.
    rng = np.random.default_rng(301)
    x = random_state(rng)
    soft, stiff = model.params(EI_1=0.0, EI_2=0.0), model.params(EI_1=0.05, EI_2=0.11)
    beta = call(model, "shape", x, soft)[1]
    diff = call(model, "servo", x, stiff)[0] - call(model, "servo", x, soft)[0]
    np.testing.assert_allclose(diff, np.array([0.05, 0.11]) / ARC * beta, rtol=1e-10)
    np.testing.assert_array_equal(call(model, "ode", x, soft)[0], call(model, "ode", x, stiff)[0])


# --- 3. vacuum: servo work = energy change ------------------------------------------------


def stored_energy(model, states: np.ndarray, p: np.ndarray) -> np.ndarray:
    """T + fin spring + spine along ``states``: kinetic and spring from ``energy``, spine by hand."""
    kinetic, spring = mapped(model, "energy", states, p)
    beta = mapped(model, "shape", states, p)[1]
    ei = p[model.index("EI_1")], p[model.index("EI_2")]
    return kinetic + spring + 0.5 * (ei[0] * beta[:, 0] ** 2 + ei[1] * beta[:, 1] ** 2) / ARC


def simpson_cumulative(y: np.ndarray, h: float) -> np.ndarray:
    """Integral of y from the first sample to every even sample, composite Simpson (O(h^4))."""
    return np.concatenate([[0.0], np.cumsum(h / 3 * (y[0:-2:2] + 4 * y[1:-1:2] + y[2::2]))])


def damper_power(model, states: np.ndarray, p: np.ndarray, reel_rate: np.ndarray) -> np.ndarray:
    """c_s (dPhi - dbeta_2/2)^2, the PF damper's dissipation, from the state by hand."""
    k1, k2 = p[model.index("k1")], p[model.index("k2")]
    dbeta2 = k2 * reel_rate[:, 1] - k1 * reel_rate[:, 0]
    return p[model.index("c_s")] * (states[:, model.state_index("dPhi")] - dbeta2 / 2) ** 2


def work_balance(model, p: np.ndarray, step: float, duration: float) -> tuple[np.ndarray, np.ndarray]:
    """(|servo work - energy change - damper loss|, running max of the stored energy) at every 2nd step."""
    t, states = swim(model, p, duration, step)
    out = evaluate(model, states, p)
    supplied = out["P"].sum(axis=1) - damper_power(model, states, p, out["dA"])
    work = simpson_cumulative(supplied, step)
    energy = stored_energy(model, states[::2], p)
    return np.abs(work - (energy - energy[0])), np.maximum.accumulate(energy)


VACUUM = HYDRO_ZERO  # no added mass, no drag; the effects are off by default


@pytest.mark.parametrize(
    "case",
    [
        {},  # the paper's fish in vacuum, turning bias for a prestressed spine
        {"c_s": 0.02, "d": 0.03, "EI_1": 0.08, "EI_2": 0.03},  # a damped fin joint, lagging servos
        {"tau_s": 0.08, "EI_1": 0.08},  # servos of limited bandwidth: reels lagging and short of the command
        {"tau_s": 0.05, "d": 0.02, "c_s": 0.01},  # both servo effects and the damper at once
    ],
    ids=["vacuum", "vacuum_damped_fin", "vacuum_servo_bandwidth", "vacuum_bandwidth_delay_damper"],
)
def test_vacuum_servo_work_is_the_energy_change(model, case):
    p = experiment_params(model, 2.0, 0.085, 0.2, **VACUUM, **case)
    step = 1 / 8000
    err, scale = work_balance(model, p, step, 5.0)
    assert scale[-1] > 0.05  # J: the swim stores and returns real energy
    assert np.all(err <= 1e-8 * scale), f"worst relative {np.max(err / scale):.3g}"
    # The remainder is the integrator's (RK4 and Simpson, O(h^4)), not a missing term:
    # it falls about 16-fold when the step is halved.
    coarse, _ = work_balance(model, p, 2 * step, 5.0)
    assert np.max(coarse) > 8 * np.max(err)


def test_vacuum_swim_is_free_of_water_power(model):
    # With all hydrodynamics and effects off, nothing takes power from the fish.
    p = experiment_params(model, 2.0, 0.085, 0.2, **VACUUM)
    x = random_state(np.random.default_rng(5))
    assert math.isclose(call(model, "servo", x, p)[5], 0.0, abs_tol=1e-15)
