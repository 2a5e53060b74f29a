"""Compiled forward sensitivities (werofi_simulate_sens) and the fit's Jacobians built on them."""

import casadi as ca
import numpy as np
import pytest

from werofi_cg.identify import problem
from werofi_cg.identify.fit import Identification
from werofi_cg.identify.runs import setup, tolerance_step
from werofi_cg.measurements.dataset import load_dataset
from werofi_cg.measurements.synth import Spec, make_dataset
from werofi_cg.model.compiled import compiled
from werofi_cg.model.simulation import experiment_params, initial_state

TRUTH = {"c_m": 0.2, "c_f0": 0.1, "c_f12": 0.5, "c_f3": 0.6, "c_d0": 2.0, "c_d12": 6.0, "c_d3": 1.0, "K_s": 1.5}
H = 1 / 300
N_STEPS = 450  # 1.5 s: the fish is accelerating, every term of the dynamics is active


@pytest.fixture(scope="module")
def model():
    return compiled()


def random_case(model, seed):
    """Parameters drawn inside the identification bounds, every effect switched on, a turning gait."""
    rng = np.random.default_rng(seed)
    values = {}
    for name, info in model.param_info.items():
        if info.group == "hydro":
            values[name] = rng.uniform(max(info.lower, 0.05), min(info.upper, 3.0))
    values |= {"c_n": rng.uniform(0.2, 1.0), "c_r": rng.uniform(0.002, 0.02), "c_my": rng.uniform(0.1, 0.5)}
    values |= {"c_s": rng.uniform(0.002, 0.02), "d": rng.uniform(0.01, 0.05), "tau_s": rng.uniform(0.01, 0.06)}
    values |= {"u_cx": rng.uniform(-0.05, 0.05), "u_cy": rng.uniform(-0.05, 0.05)}
    p = experiment_params(model, rng.uniform(1.5, 3.0), 0.085, rng.uniform(-0.3, 0.3), None, **values)
    return p, initial_state(model, p, heading=rng.uniform(-np.pi, np.pi))


def directions(model, cols):
    """dp/dtheta moving the sensitivity parameters ``cols`` by their own size (one direction each)."""
    dp = np.zeros((len(model.sens_parameters), model.sens_directions))
    for j, c in enumerate(cols):
        dp[c, j] = 1.0
    return dp


def central(f, p, i, rel=1e-3):
    """Central difference of f in p[i], Richardson-extrapolated (error O(e^4))."""
    e = rel * max(abs(p[i]), 1e-2)

    def d(step):
        hi, lo = p.copy(), p.copy()
        hi[i] += step
        lo[i] -= step
        return (f(hi) - f(lo)) / (2 * step), step

    (d1, e1), (d2, _) = d(e), d(e / 2)
    return (4 * d2 - d1) / 3, e1


@pytest.mark.parametrize("seed", [0, 1])
def test_state_sensitivities_match_central_differences(model, seed):
    p, x0 = random_case(model, seed)
    ns = model.sens_states
    for start in range(0, len(model.sens_parameters), model.sens_directions):
        cols = list(range(start, min(start + model.sens_directions, len(model.sens_parameters))))
        traj, sens, failed = model.simulate_sens(x0, p, directions(model, cols), H, N_STEPS)
        assert failed == 0
        for j, c in enumerate(cols):
            i = model.sens_parameters[c]
            fd, _ = central(lambda q: model.simulate_steps(x0, q, H, N_STEPS)[0][:, :ns], p, i)
            if not np.any(fd):  # the marker's place moves no state (from a given x0)
                assert not np.any(sens[:, :, j]), model.param_names[i]
                continue
            err = np.max(np.abs(sens[:, :, j] - fd)) / np.max(np.abs(fd))
            assert err < 1e-6, f"{model.param_names[i]}: relative error {err:.2e}"


def test_cpg_state_does_not_depend_on_the_sensitivity_parameters(model):
    # What lets the sensitivities skip x[8:] (codegen/sensitivity.py).
    p, x0 = random_case(model, 2)
    base = model.simulate_steps(x0, p, H, 200)[0][:, model.sens_states :]
    for i in model.sens_parameters:
        q = p.copy()
        q[i] += 0.1
        assert np.array_equal(model.simulate_steps(x0, q, H, 200)[0][:, model.sens_states :], base)


def test_states_equal_werofi_simulate_to_the_last_bit(model):
    p, x0 = random_case(model, 3)
    traj, _, _ = model.simulate_sens(x0, p, directions(model, range(8)), H, N_STEPS)
    assert np.array_equal(traj, model.simulate_steps(x0, p, H, N_STEPS)[0])


def test_marker_sensitivities_match_central_differences(model):
    p, x0 = random_case(model, 4)
    traj, sens, _ = model.simulate_sens(x0, p, directions(model, range(8)), H, N_STEPS)
    zero = np.zeros((N_STEPS, model.sens_states, model.sens_directions))
    for key in ("pos", "vel", "speed"):
        # Along the state: d marker(x(t)) / d theta = (d marker / dx) S.
        m = model.marker_sens(traj, sens, p, directions(model, range(8)))
        for j in range(8):
            i = model.sens_parameters[j]

            def f(q, key=key):
                states = model.simulate_steps(x0, q, H, N_STEPS)[0]
                return model.marker_sens(states, zero, q, directions(model, []))[key]

            fd, _ = central(f, p, i)
            d = m["d" + key][..., j]
            assert np.max(np.abs(d - fd)) <= 1e-6 * np.max(np.abs(fd)), f"d{key}/d{model.param_names[i]}"


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    specs = [Spec("f1.50", 1.5, heading=0.0), Spec("f2.25", 2.25, heading=1.2), Spec("turn", 2.0, b=0.47)]
    folder = make_dataset(tmp_path_factory.mktemp("sens") / "set", specs, TRUTH, noise=0.001, seed=1, duration=6.0)
    return load_dataset(folder)


def problems(model, dataset, objective="l1", extra_free=()):
    fit = Identification(verbose=False, objective=objective, extra_free=list(extra_free))
    setups = [setup(model, e, tolerance_step(model, e, {}, fit.step_tol), {}) for e in dataset.identify]
    compiled_prob = fit.build(model, setups)
    names, info = fit.free, fit.check(model)
    args = (model, setups, names, compiled_prob.scale)
    bounds = [np.array([getattr(info[n], k) for n in names]) for k in ("lower", "upper", "start")]
    casadi_prob = problem.build_problem(*args, *bounds, objective, route="casadi")
    return compiled_prob, casadi_prob


@pytest.mark.parametrize("objective", ["l1", "lsq-position"])
def test_problem_jacobians_equal_casadi_ad(model, runs, objective):
    # Ten free parameters: two passes of eight directions, the second padded.
    ours, ref = problems(model, runs, objective, extra_free=("u_cx", "c_s"))
    assert ours.route == "compiled" and ref.route == "casadi"
    theta = ours.theta0 * np.linspace(0.8, 1.2, ours.theta0.size) + 0.01
    for got, want in [(ours.speed_jacobian(theta), ref.speed_jacobian(theta))] + (
        [(ours.objective_jacobian(theta), ref.objective_jacobian(theta))] if objective != "l1" else []
    ):
        jac, r = np.asarray(want[0]), np.asarray(want[1]).ravel()
        assert np.max(np.abs(got[0] - jac)) <= 1e-10 * np.max(np.abs(jac))
        assert np.max(np.abs(got[1] - r)) <= 1e-12
    assert np.max(np.abs(np.asarray(ours.residuals(theta)).ravel() - np.asarray(ref.residuals(theta)).ravel())) < 1e-12


def test_ipopt_graph_differentiates_through_the_compiled_jacobian(model, runs):
    # The NLP's residuals are a CasADi Function whose Jacobian is the compiled one.
    ours, _ = problems(model, runs)
    theta = ca.MX.sym("theta", ours.theta0.size)
    jac = ca.Function("j", [theta], [ca.jacobian(ours.residuals(theta), theta)])
    th = ours.theta0 * 1.1
    assert np.array_equal(np.asarray(jac(th)), ours.speed_jacobian(th)[0])
    calls = ours.evaluator.counts["jacobians"]
    jac(th)  # the last Jacobian is kept: asking again at the same theta runs nothing
    assert ours.evaluator.counts["jacobians"] == calls


def test_fit_reaches_the_casadi_routes_optimum(model, runs, monkeypatch):
    fast = Identification(verbose=False).fit(runs)
    assert fast.problem_.route == "compiled"
    monkeypatch.setattr(problem, "ROUTE", "casadi")
    ref = Identification(verbose=False).fit(runs)
    assert ref.problem_.route == "casadi"
    assert fast.objective_value_ == pytest.approx(ref.objective_value_, rel=1e-8)
    for name, value in ref.params_.items():
        assert fast.params_[name] == pytest.approx(value, rel=1e-3), name
    np.testing.assert_allclose(fast.jacobian_, ref.jacobian_, rtol=1e-6, atol=1e-9 * np.abs(ref.jacobian_).max())


@pytest.mark.parametrize("isa", ["base", "avx2"])
def test_every_instruction_set_variant_gives_the_same_bits(model, isa, monkeypatch):
    # The same operations in the same order, whichever vector width the CPU runs them at.
    p, x0 = random_case(model, 5)
    dp = directions(model, range(8))
    want = model.simulate_sens(x0, p, dp, H, 200)
    monkeypatch.setenv("WEROFI_SENS_ISA", isa)
    got = model.simulate_sens(x0, p, dp, H, 200)
    assert np.array_equal(got[0], want[0]) and np.array_equal(got[1], want[1])
