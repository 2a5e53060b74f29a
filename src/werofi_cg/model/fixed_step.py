"""Fixed-step first-order integrators on the compiled ``ode``, for reproducing the paper's own numbers.

The paper names its simulation step (1/300 s), not its integrator. The tool integrates with
RK4 at a step chosen for a tolerance (``simulation.simulate``); this module integrates the same
compiled right-hand side xdot = ode(x, p) with the two integrators a reimplementation is most
likely to have used, so that a reproduction study can see what each makes of the model:

    "euler"          x_{n+1} = x_n + h ode(x_n)
    "semi-implicit"  v_{n+1} = v_n + h a(x_n);  q_{n+1} = q_n + h v_{n+1}   (symplectic Euler)
    "rk4"            the compiled RK4 loop (werofi_simulate), for comparison in the same terms

In "semi-implicit", each coordinate takes its new rate: (X, Y, Theta, Phi) with (dX, dY,
dTheta, dPhi), the CPG amplitudes chi_i with dchi_i; the CPG phases xi_i, first-order, step
explicitly. Measured with the Table III model (mean over 20-40 s): explicit Euler at 1/300 s
makes the passive fin swing by itself (|Phi - beta_2/2| about 0.28 rad, against 0.004-0.15 rad
in the accurate solution) and the fish swim faster, twice as fast at 1 Hz. The fin's mode,
lambda = -r +- i w with w ~ 74 rad/s and r growing with the speed (the water damps it), lies
outside explicit Euler's stability region once h > 2 r / |lambda|^2: the artefact is gone at
1/600 s from 2 Hz up, but at 1 Hz only at 1/1200 s (r ~ 3.3/s there), and at 1/300 s with the
semi-implicit step (``tests/test_fixed_step.py``, ``python -m bench.paper_points``).

The loop is a CasADi ``mapaccum`` of one step over chunks of CHUNK steps: the compiled ``ode``
called from CasADi's virtual machine, no SymPy and no Python per step.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field
from typing import Any, Literal, get_args

import casadi as ca
import numpy as np

from werofi_cg.errors import SimulationError, UsageError
from werofi_cg.model import ranges
from werofi_cg.model.chunks import over_states
from werofi_cg.model.compiled import CompiledModel, compiled
from werofi_cg.model.measures import SteadySpeed, steady_speed
from werofi_cg.model.settled import window_weights
from werofi_cg.model.simulation import experiment_params, initial_state

Integrator = Literal["euler", "semi-implicit", "rk4"]
INTEGRATORS: tuple[str, ...] = get_args(Integrator)
CHUNK = 1000  # steps per call of the CasADi loop
#: (coordinate, its rate) pairs that the semi-implicit step advances with the new rate.
SECOND_ORDER = (("X", "dX"), ("Y", "dY"), ("Theta", "dTheta"), ("Phi", "dPhi"), ("chi1", "dchi1"), ("chi2", "dchi2"))


@functools.lru_cache(maxsize=8)
def _loop(model: CompiledModel, integrator: str, n: int) -> Any:
    """The CasADi function (x0, p, h) -> states after steps 1..n, shape (nx, n)."""
    x = ca.MX.sym("x", len(model.state_names))
    p = ca.MX.sym("p", len(model.param_names))
    h = ca.MX.sym("h")
    euler = x + h * model.function("ode")(x, p)
    if integrator == "semi-implicit":
        parts = [euler[i] for i in range(x.shape[0])]
        for q, v in SECOND_ORDER:
            i_q, i_v = model.state_index(q), model.state_index(v)
            parts[i_q] = x[i_q] + h * euler[i_v]
        euler = ca.vertcat(*parts)
    step = ca.Function(f"{integrator.replace('-', '_')}_step", [x, p, h], [euler], ["x", "p", "h"], ["xf"])
    return step.mapaccum(f"{step.name()}_loop", n)


def integrate_fixed_step(
    model: CompiledModel, x0: np.ndarray, p: np.ndarray, step: float, n_steps: int, integrator: Integrator
) -> np.ndarray:
    """States at steps 0..n_steps, shape (n_steps + 1, nx), by ``integrator`` at the fixed ``step``.

    Raises
    ------
    UsageError
        An unknown integrator.
    SimulationError
        The integration produced NaN or inf (a step beyond the integrator's stability).
    """
    if integrator not in INTEGRATORS:
        raise UsageError(f"integrator must be one of {', '.join(INTEGRATORS)}, got {integrator!r}")
    x0 = np.asarray(x0, dtype=float)
    if integrator == "rk4":
        states, failed = model.simulate_steps(x0, p, step, n_steps, with_start=True)
    else:
        states = np.empty((n_steps + 1, x0.size))
        states[0] = x0
        done = 0
        while done < n_steps:
            n = min(CHUNK, n_steps - done)
            block = np.asarray(_loop(model, integrator, n)(states[done], p, step)).T
            states[done + 1 : done + n + 1] = block
            done += n
            if not np.all(np.isfinite(block)):
                break
        bad = ~np.all(np.isfinite(states[: done + 1]), axis=1)
        failed = int(np.argmax(bad)) if bad.any() else 0
    if failed:
        raise SimulationError(f"{integrator} at a {step:g} s step blew up at t = {failed * step:.4g} s (NaN or inf)")
    return states


@dataclass(frozen=True)
class FixedStepSwim:
    """A swim from rest on the fixed step grid: states, marker speed, and the measures of a reproduction."""

    t: np.ndarray
    states: np.ndarray
    speed: np.ndarray
    p: np.ndarray
    frequency: float
    step: float
    integrator: str
    model: CompiledModel = field(repr=False, compare=False)

    def mean_speed(self, start: float, end: float) -> float:
        """Mean marker speed over [start, end] [m/s] (trapezoid on the grid)."""
        if not 0 <= start < end <= self.t[-1] + 1e-9:
            raise ValueError(f"expected 0 <= start < end <= {self.t[-1]:g} s, got {start:g}, {end:g}")
        j0, w = window_weights(self.step, start, end)
        w = w[: self.t.size - j0]
        return float(w @ self.speed[j0 : j0 + w.size])

    def fin_excursion(self, start: float, end: float) -> float:
        """max |Phi - beta_2/2| over [start, end] [rad]: how far the passive fin leaves its spring's rest."""
        inside = (self.t >= start - 1e-12) & (self.t <= end + 1e-12)
        beta = over_states(self.model, "shape", self.states[inside], self.p)["beta"]
        phi = self.states[inside, self.model.state_index("Phi")]
        return float(np.max(np.abs(phi - beta[:, 1] / 2)))

    @property
    def steady(self) -> SteadySpeed:
        """The last whole cycle's mean speed and whether it had settled (``measures.steady_speed``)."""
        return steady_speed(self.t, self.speed, self.frequency)


def simulate_fixed_step(
    frequency: float = 2.0,
    amplitude: float | None = None,
    bias: float = 0.0,
    duration: float = 40.0,
    step: float = 1 / 300,
    integrator: Integrator = "euler",
    model: CompiledModel | None = None,
    **params: float,
) -> FixedStepSwim:
    """One swim from rest (docs/model.md, Actuation) by a fixed-step integrator: for reproduction studies.

    Parameters
    ----------
    frequency, amplitude, bias : the gait [Hz, m (None: a_ref), rad].
    duration, step : simulated time and the fixed step [s].
    integrator : "euler", "semi-implicit" or "rk4" (module docstring).
    model : the compiled model; default the library's.
    **params : any model parameter by name, e.g. ``k1=1.4``.

    Raises
    ------
    UsageError
        A gait outside the accepted range, a bad step or duration, more than 1e8 steps.
    SimulationError
        The integration blew up.
    """
    model = model if model is not None else compiled()
    for name, value in (("duration", duration), ("step", step)):
        if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
            raise UsageError(f"{name} must be a positive number of seconds, got {value!r}")
    if step > duration:
        raise UsageError(f"step {step:g} s must not exceed the duration {duration:g} s")
    ranges.check("frequency", float(frequency), "frequency")
    ranges.check("amplitude", float(model.a_ref if amplitude is None else amplitude), "amplitude")
    ranges.check("bias", float(bias), "bias")
    n_steps = ranges.check_steps(duration, step, "duration")
    ranges.check_memory(n_steps, 0, "duration")
    p = experiment_params(model, frequency, amplitude, bias, **params)
    states = integrate_fixed_step(model, initial_state(model, p), p, step, n_steps, integrator)
    speed = over_states(model, "marker", states, p)["speed"]
    t = step * np.arange(n_steps + 1)
    return FixedStepSwim(t, states, speed, p, float(p[model.index("nu1")]), float(step), integrator, model)


__all__ = ["INTEGRATORS", "FixedStepSwim", "Integrator", "integrate_fixed_step", "simulate_fixed_step"]
