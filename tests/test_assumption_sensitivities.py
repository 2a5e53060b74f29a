"""Sensitivities to the assumptions (wire gains k1, k2; the marker's place) and to tau_s.

The compiled sensitivities cover them (codegen/sensitivity.py), and because both assumptions
move the start state (Phi(0) = beta_2(0)/2 depends on k, O_0 on the marker when the swim is
anchored at its first tracked point), the sensitivities start at S0 = d x0 / d theta
(werofi_cg.model.start_sensitivity). Checked against central differences of the whole
chain: initial_state at the perturbed parameters, then the simulation, then the marker.
"""

import ctypes

import numpy as np
import pytest

from werofi_cg.model.compiled import CompiledModel
from werofi_cg.model.simulation import experiment_params, initial_state
from werofi_cg.model.start_sensitivity import start_jacobian, start_sensitivity

H = 1 / 300
N_STEPS = 450  # 1.5 s from rest: the fish accelerates, the turn has begun
ASSUMPTIONS = ("k1", "k2", "marker_x", "marker_y")
ANCHOR = (0.3, -0.1)  # the first tracked point the swim starts from


def case(model: CompiledModel, tau_s: float, heading: float = 0.8) -> tuple[np.ndarray, np.ndarray]:
    """A turning gait (so that Phi(0) != 0) at gains and a marker away from their defaults."""
    extra = {"k1": 1.3, "k2": 1.1, "marker_x": 0.05, "marker_y": 0.02, "tau_s": tau_s, "c_d0": 1.5}
    p = experiment_params(model, 3.0, 0.08, 0.35, None, **extra)
    return p, initial_state(model, p, heading=heading, marker=ANCHOR)


def simulate_sens(model: CompiledModel, x0, s0, p, dp, n_steps):
    """werofi_simulate_sens from S0 (the C API; CompiledModel.simulate_sens starts at S = 0)."""
    lib = ctypes.CDLL(str(model.library))
    dptr = np.ctypeslib.ndpointer(dtype=np.float64, flags="C_CONTIGUOUS")
    fn = lib.werofi_simulate_sens
    fn.argtypes = [dptr, dptr, dptr, dptr, ctypes.c_double, ctypes.c_long, dptr, dptr]
    fn.restype = ctypes.c_int
    traj = np.zeros((n_steps, len(model.state_names)))
    straj = np.zeros((n_steps, model.sens_states, model.sens_directions))
    args = [np.ascontiguousarray(a, dtype=float) for a in (x0, s0, p, dp)]
    assert fn(*args, H, n_steps, traj, straj) == 0
    return traj, straj


def directions(model: CompiledModel, names) -> np.ndarray:
    dp = np.zeros((len(model.sens_parameters), model.sens_directions))
    for j, name in enumerate(names):
        dp[model.sens_parameters.index(model.index(name)), j] = 1.0
    return dp


def central(f, p, i, step):
    """Central difference in p[i], Richardson-extrapolated."""

    def d(e):
        hi, lo = p.copy(), p.copy()
        hi[i] += e
        lo[i] -= e
        return (f(hi) - f(lo)) / (2 * e)

    return (4 * d(step / 2) - d(step)) / 3


def test_the_assumptions_and_tau_s_have_compiled_sensitivities(model):
    names = {model.param_names[i] for i in model.sens_parameters}
    assert set(ASSUMPTIONS) | {"tau_s"} <= names


@pytest.mark.parametrize("anchored", [True, False])
def test_start_jacobian_is_the_derivative_of_initial_state(model, anchored):
    p, _ = case(model, 0.04, heading=2.2)
    kwargs = {"heading": 2.2, "marker": ANCHOR} if anchored else {"heading": 2.2, "position": ANCHOR}
    x0 = initial_state(model, p, **kwargs)
    jac = start_jacobian(model, x0, p, anchored)
    for name in (*ASSUMPTIONS, "tau_s", "d", "c_d0", "gamma1", "b1"):
        i = model.index(name)
        fd = central(lambda q: initial_state(model, q, **kwargs), p, i, 1e-4)
        np.testing.assert_allclose(jac[:, i], fd, atol=1e-10, err_msg=name)
    i_phi = model.state_index("Phi")
    assert abs(jac[i_phi, model.index("k1")]) > 0.1  # the turning bias makes Phi(0) depend on k
    assert bool(np.abs(jac[:2, model.index("marker_x")]).max() > 0.5) == anchored


def test_a_start_that_is_not_at_rest_is_refused(model):
    p, x0 = case(model, 0.04)
    x0 = x0.copy()
    x0[model.state_index("chi1")] = 0.3
    with pytest.raises(ValueError, match="chi1"):
        start_jacobian(model, x0, p, True)


@pytest.mark.parametrize("tau_s", [0.0, 0.04])
def test_track_sensitivities_from_s0_match_central_differences(model, tau_s):
    p, x0 = case(model, tau_s)
    names = (*ASSUMPTIONS, "tau_s", "c_d0")
    dp = directions(model, names)
    s0 = start_sensitivity(model, x0, p, dp, anchored=True)
    traj, sens = simulate_sens(model, x0, s0, p, dp, N_STEPS)
    at = np.vstack([x0, traj])
    s_at = np.concatenate([s0[None], sens])
    m = model.marker_sens(at, s_at, p, dp)

    def track(q):
        start = initial_state(model, q, heading=0.8, marker=ANCHOR)
        states = np.vstack([start, model.simulate_steps(start, q, H, N_STEPS)[0]])
        zero = np.zeros((states.shape[0], model.sens_states, model.sens_directions))
        out = model.marker_sens(states, zero, q, dp)
        return np.concatenate([states[:, : model.sens_states].ravel(), out["pos"].ravel(), out["speed"][1:]])

    for j, name in enumerate(names):
        i = model.index(name)
        # (the speed |v| has no derivative at rest, the start: from the first step on)
        got = np.concatenate([s_at[:, :, j].ravel(), m["dpos"][:, :, j].ravel(), m["dspeed"][1:, j]])
        fd = central(track, p, i, 1e-4 if name != "tau_s" else 1e-5)
        err = np.max(np.abs(got - fd)) / np.max(np.abs(fd))
        assert err < 1e-6, f"{name}: relative error {err:.2e}"
    # The anchored marker does not move at t = 0, whatever the marker's place in the head.
    assert np.max(np.abs(m["dpos"][0, :, :4])) < 1e-12


def test_without_s0_the_gain_sensitivity_is_wrong(model):
    # What S0 is for: from S = 0 the sensitivity misses the fin's start angle (and the marker's place).
    p, x0 = case(model, 0.04)
    dp = directions(model, ASSUMPTIONS)
    s0 = start_sensitivity(model, x0, p, dp, anchored=True)
    _, right = simulate_sens(model, x0, s0, p, dp, N_STEPS)
    _, wrong = simulate_sens(model, x0, np.zeros_like(s0), p, dp, N_STEPS)
    for j in range(len(ASSUMPTIONS)):
        assert np.max(np.abs(right[:, :, j] - wrong[:, :, j])) > 1e-2 * np.max(np.abs(right[:, :, j]))
