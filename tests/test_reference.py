"""The generated equations against an independent numerical Lagrangian (tests/reference_lagrangian.py).

The reference builds T and V from positions only and takes every derivative of Lagrange's
equations numerically (complex step and Richardson-extrapolated differences); forces enter
by virtual work. It shares no code with codegen/.
"""

import numpy as np
import pytest
import reference_lagrangian as ref
from conftest import call, random_state


def random_params(rng: np.random.Generator, model) -> dict[str, float]:
    p = dict(ref.DEFAULTS)
    for name in ("c_m", "c_f0", "c_f12", "c_f3", "c_d0", "c_d12", "c_d3", "K_s"):
        p[name] = rng.uniform(0.05, 3.0)
    p.update(
        c_s=rng.uniform(0.001, 0.05),
        u_cx=rng.uniform(-0.2, 0.2),
        u_cy=rng.uniform(-0.2, 0.2),
        c_r=rng.uniform(0.01, 0.5),
        c_my=rng.uniform(0.1, 2.0),
        d=rng.uniform(0.01, 0.1),
        c_n=rng.uniform(0.5, 6.0),
        tau_s=rng.uniform(0.01, 0.08),
        nu1=rng.uniform(1, 4),
        nu2=rng.uniform(1, 4),
        gamma1=rng.uniform(0.3, 0.8),
        gamma2=rng.uniform(0.3, 0.8),
        b1=rng.uniform(-0.4, 0.4),
        b2=rng.uniform(-0.4, 0.4),
        k1=rng.uniform(0.5, 0.8),
        k2=rng.uniform(0.5, 0.8),
        marker_x=rng.uniform(0, 0.2),
        marker_y=rng.uniform(-0.02, 0.02),
    )
    return p


def test_reference_layout_is_ours(model):
    assert ref.STATE == model.state_names
    assert set(ref.PARAMS) == set(model.param_names)


@pytest.mark.parametrize("seed", range(6))
def test_ddq_matches_numerical_lagrangian_all_effects_on(model, seed):
    rng = np.random.default_rng(seed)
    p = random_params(rng, model)
    x = random_state(rng)
    got = call(model, "ode", x, model.params(**p))[0]
    want = ref.xdot(x, p)
    np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-9 * np.abs(want).max())


@pytest.mark.parametrize("seed", range(3))
def test_ddq_matches_at_a_straight_tail(model, seed):
    # beta = 0 exactly (chi = 0, b = 0) and just off it: no division by beta anywhere.
    rng = np.random.default_rng(100 + seed)
    p = random_params(rng, model) | {"b1": 0.0, "b2": 0.0}
    for chi in (0.0, 1e-12, 1e-7):
        x = random_state(rng, beta_zero=True)
        x[10:12] = chi
        got = call(model, "ode", x, model.params(**p))[0]
        want = ref.xdot(x, p)
        assert np.isfinite(got).all()
        np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-9 * np.abs(want).max())


def test_energy_momentum_marker_match_reference(model):
    rng = np.random.default_rng(7)
    p = random_params(rng, model)
    x = random_state(rng)
    pv = model.params(**p)
    t_kin, v_pot = call(model, "energy", x, pv)
    assert t_kin == pytest.approx(ref.energies(x, p)[0], rel=1e-10)
    assert v_pot == pytest.approx(ref.energies(x, p)[1], rel=1e-10)
    lin, ang = call(model, "momentum", x, pv)
    ref_lin, ref_ang = ref.momentum(x, p)
    np.testing.assert_allclose(lin, ref_lin, rtol=1e-10, atol=1e-12)
    assert ang == pytest.approx(ref_ang, rel=1e-10)
    pos, vel, speed = call(model, "marker", x, pv)
    ref_pos, ref_vel = ref.marker(x, p)
    np.testing.assert_allclose(pos, ref_pos, rtol=1e-12)
    np.testing.assert_allclose(vel, ref_vel, rtol=1e-12)
    assert speed == pytest.approx(np.hypot(*ref_vel), rel=1e-12)
