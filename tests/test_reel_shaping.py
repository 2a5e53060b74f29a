"""The effect interface's reel shaping: gains (real or complex) and lags, exact rates, refusals.

An effect may scale the reel's oscillation by a gain and lag its phase, both functions of
the parameters and the CPG amplitudes chi (a describing function, effects/base.py). The
reel angle's rate and acceleration enter the Lagrangian (through beta), so they must be
the exact time derivatives along the CPG: checked here against SymPy's own total
derivative of the reel angle along the CPG's right-hand side, with servo_delay,
servo_bandwidth and the amplitude-dependent examples/effects/servo_slew.py on at once.
"""

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
import sympy as sp

from codegen.chain import WEROFI
from codegen.context import build_context
from codegen.cpg import cpg
from codegen.effects import EffectError, library, parameter_layout
from codegen.effects.base import Effect, Terms, effect_param
from codegen.kinematics import chain_kinematics
from codegen.loads import gather
from codegen.parameters import STATE

EXAMPLES = Path(__file__).resolve().parents[1] / "examples" / "effects"
CPG_STATE = ("xi1", "xi2", "chi1", "chi2", "dchi1", "dchi2")


def setting(effects):
    params = parameter_layout(effects)
    p = {q.name: sp.Symbol(q.name) for q in params}
    xs = {n: sp.Symbol(n) for n in STATE}
    kin = chain_kinematics(WEROFI)
    ctx = build_context(WEROFI, kin, p, xs)
    return p, xs, ctx, gather(effects, ctx, tuple(kin.coordinate_index))


@pytest.fixture(scope="module")
def shaped():
    effects = library([EXAMPLES])
    p, xs, _, gathered = setting(effects)
    return p, xs, cpg(xs, p, gathered.lags, gathered.gains), {q.name: q.default for q in parameter_layout(effects)}


def resolved(expr, definitions):
    """``expr`` with every named intermediate replaced by its definition (latest first)."""
    for sym, value in reversed(definitions):
        expr = expr.xreplace({sym: value})
    return expr


def values(rng, defaults):
    """Servo effects on, the CPG mid-transient: chi in the slew limiter's transition, moving."""
    vals = dict(defaults) | {"nu1": 3.0, "nu2": 2.7, "tau_s": 0.04, "d": 0.02, "t_60": 0.12, "b1": 0.2, "b2": 0.1}
    state = dict(zip(CPG_STATE, [*rng.uniform(0, 2 * np.pi, 2), *rng.uniform(0.4, 0.8, 2), *rng.uniform(-2, 2, 2)]))
    return vals, state


@pytest.mark.parametrize("seed", range(3))
def test_reel_rates_are_the_exact_derivatives_along_the_cpg(shaped, seed):
    p, xs, terms, defaults = shaped
    vals, state = values(np.random.default_rng(seed), defaults)
    env = {p[k]: v for k, v in vals.items() if k in p} | {xs[k]: v for k, v in state.items()}
    rhs = dict(zip((xs[n] for n in CPG_STATE), terms.rhs))
    for osc, (a, da, dda) in enumerate(terms.reel):
        full = resolved(a, terms.definitions)
        d_true = sp.Add(*[sp.diff(full, s) * f for s, f in rhs.items()])
        dd_true = sp.Add(*[sp.diff(d_true, s) * f for s, f in rhs.items()])
        for got, want, what in [(da, d_true, "rate"), (dda, dd_true, "acceleration")]:
            got_v = float(resolved(got, terms.definitions).xreplace(env))
            want_v = float(want.xreplace(env))
            assert got_v == pytest.approx(want_v, rel=1e-11, abs=1e-12), (osc, what)


def test_reel_angle_is_the_product_of_the_complex_gains(shaped):
    # chi Re(N e^{j xi}) + b with N the product of the three servos' responses, by hand.
    p, xs, terms, defaults = shaped
    vals, state = values(np.random.default_rng(7), defaults)
    env = {p[k]: v for k, v in vals.items() if k in p} | {xs[k]: v for k, v in state.items()}
    for i in range(2):
        nu, chi, xi = vals[f"nu{i + 1}"], state[f"chi{i + 1}"], state[f"xi{i + 1}"]
        w = 2 * np.pi * nu
        rho = 6 * nu * chi * vals["t_60"]
        u = 2 * rho / np.pi
        slew = (1 + (np.pi * rho / 4) ** 12) ** (-1 / 12) * np.exp(-1j * np.arctan(0.48 * u**6 / (1 + 0.48 * u**5)))
        n = np.exp(-1j * w * vals["d"]) / (1 + 1j * w * vals["tau_s"]) * slew
        want = chi * (n * np.exp(1j * xi)).real + vals[f"b{i + 1}"]
        got = float(resolved(terms.reel[i][0], terms.definitions).xreplace(env))
        assert got == pytest.approx(want, rel=1e-13)
        assert abs(n) < 0.9  # the servos really shape it (the bandwidth alone takes 17-19%)


def test_without_servo_effects_the_reel_is_the_command():
    # No gain, no lag: phi_D = chi cos(xi) + b, with no named gain or lag at all.
    lib = [e for e in library() if e.name not in ("servo_delay", "servo_bandwidth")]
    p, xs, _, gathered = setting(lib)
    terms = cpg(xs, p, gathered.lags, gathered.gains)
    assert terms.reel[0][0] == xs["chi1"] * sp.cos(xs["xi1"]) + p["b1"]
    assert not [s for s, _ in terms.definitions if "reel" in s.name]


def _effect(field: str, make):
    """A one-off effect whose ``field`` is ``make(ctx)``."""

    @dataclass(frozen=True)
    class Odd(Effect):
        name = "odd"
        parameters = (effect_param("c_odd", "-", 1.0, "odd", 0.1),)

        def terms(self, ctx):
            return Terms(**{field: make(ctx)})

    return Odd()


@pytest.mark.parametrize(
    ("field", "make", "message"),
    [
        ("reel_gain", lambda ctx: (1 + ctx.p["c_odd"] * ctx.rate["Theta"],) * 2, "uses dTheta"),
        ("reel_phase_lag", lambda ctx: (ctx.p["c_odd"] * ctx.links[1].w[0],) * 2, "may depend on parameters"),
        ("reel_gain", lambda ctx: ((1, 0, 0), (1, 0)), "a complex reel_gain is a pair"),
        ("reel_gain", lambda ctx: (1,), "reel_gain needs 2 components"),
    ],
)
def test_reel_fields_that_cannot_be_differentiated_through_the_cpg_are_refused(field, make, message):
    effects = (*library(), _effect(field, make))
    with pytest.raises(EffectError, match=message) as err:
        setting(effects)
    assert "\n" not in str(err.value)
