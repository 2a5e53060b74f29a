"""Each effect of the library changes the motion as its physics says, and is differentiable at 0."""

import casadi as ca
import numpy as np
import pytest

from werofi_cg.model.simulation import experiment_params, initial_state, integrate, simulate

MODERATE = {"c_s": 0.01, "u_cx": 0.05, "u_cy": -0.03, "c_r": 0.05, "c_my": 0.5, "d": 0.05, "c_n": 2.0}


def test_library_is_the_six_of_model_md(model):
    assert set(model.effects) >= {
        "pf_damping",
        "water_current",
        "head_yaw_damping",
        "lateral_added_mass",
        "servo_delay",
        "fin_aoa_force",
    }
    assert model.effects["water_current"] == ("u_cx", "u_cy")
    for names in model.effects.values():
        for name in names:
            assert model.param_info[name].default == 0.0  # off by default


@pytest.mark.parametrize("name", sorted(MODERATE))
def test_each_effect_changes_the_motion(name):
    off = simulate(duration=6.0)
    on = simulate(duration=6.0, **{name: MODERATE[name]})
    moved = np.hypot(on.x - off.x, on.y - off.y).max()
    assert moved > 1e-4, f"{name} moved the marker by only {moved:.2e} m"


def test_water_current_is_galilean(model):
    # Drag sees the relative velocity and added mass is unchanged, so a fish that starts drifting
    # with a uniform current moves exactly as in still water plus the current: X(t) + u t.
    u = np.array([0.05, -0.03])
    still = experiment_params(model, 2.0, 0.085, 0.0)
    current = experiment_params(model, 2.0, 0.085, 0.0, u_cx=u[0], u_cy=u[1])
    x0 = initial_state(model, still)
    x0_drift = x0.copy()
    x0_drift[4:6] = u
    n = 3000
    a = integrate(model, x0, still, 1 / 300, n)
    b = integrate(model, x0_drift, current, 1 / 300, n)
    t = np.arange(n + 1) / 300
    np.testing.assert_allclose(b[:, :2], a[:, :2] + np.outer(t, u), atol=1e-10)
    np.testing.assert_allclose(b[:, 2:4], a[:, 2:4], atol=1e-10)
    assert np.abs(a[:, :2] - integrate(model, x0, current, 1 / 300, n)[:, :2]).max() > 0.1  # not vacuous


def test_head_yaw_damping_calms_the_yaw():
    off = simulate(duration=10.0, rate=300.0)
    on = simulate(duration=10.0, rate=300.0, c_r=0.05)
    last = off.t > 9.0
    yaw_off = np.ptp(np.gradient(off.q[last, 2], off.t[last]))
    yaw_on = np.ptp(np.gradient(on.q[last, 2], on.t[last]))
    assert yaw_on < 0.97 * yaw_off


def test_servo_delay_is_a_time_shift_once_settled():
    d = 0.05
    off = simulate(duration=20.0, rate=300.0)
    on = simulate(duration=20.0, rate=300.0, d=d)
    window = (off.t > 15.0) & (off.t < 19.0)
    shifted = np.interp(off.t[window] - d, off.t, off.speed)
    lag_error = np.abs(on.speed[window] - shifted).max()
    no_lag_error = np.abs(on.speed[window] - off.speed[window]).max()
    assert lag_error < 0.1 * no_lag_error


def test_fin_aoa_force_adds_thrust():
    off = simulate(duration=30.0)
    on = simulate(duration=30.0, c_n=2.0)
    assert on.U > 1.01 * off.U


def test_lateral_added_mass_and_pf_damping_are_in_the_mass_and_force(model):
    # lateral added mass enters M; pf damping enters F only, on the Phi row.
    rng = np.random.default_rng(0)
    x = np.concatenate([rng.normal(size=8) * 0.3, [1.0, 0.2, 0.5, 0.4, 0.1, -0.1]])
    p0 = model.params()
    m0, f0 = (np.asarray(v) for v in model.function("eom")(x, p0))
    m1, f1 = (np.asarray(v) for v in model.function("eom")(x, model.params(c_my=0.5)))
    assert np.abs(m1 - m0).max() > 1e-3
    np.testing.assert_allclose(m1, m1.T, atol=1e-12)
    m2, f2 = (np.asarray(v) for v in model.function("eom")(x, model.params(c_s=0.01)))
    np.testing.assert_array_equal(m2, m0)
    assert np.abs(f2 - f0)[:3].max() < 1e-15 < abs(f2 - f0)[3]


def test_motion_is_differentiable_in_every_effect_at_zero(model):
    # d(state after 2 s)/d(effect parameters) at 0, by CasADi AD through the compiled rk4.
    p0 = experiment_params(model, 2.0, 0.085, 0.0)
    x0 = initial_state(model, p0)
    names = [n for names in model.effects.values() for n in names]
    idx = [model.index(n) for n in names]
    theta = ca.MX.sym("theta", len(idx))
    p = ca.MX(ca.DM(p0))
    for k, i in enumerate(idx):
        p[i] = theta[k]
    traj = model.function("rk4").mapaccum(600)(x0, p, 1 / 300)
    jac = ca.Function("sens", [theta], [ca.jacobian(traj[:, -1], theta)])
    sens = np.asarray(jac(np.zeros(len(idx))))
    assert np.isfinite(sens).all()
    for k, name in enumerate(names):
        assert np.abs(sens[:, k]).max() > 1e-6, f"no sensitivity to {name}"
