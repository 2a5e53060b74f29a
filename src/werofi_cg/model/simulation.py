"""Simulate a swim with the compiled model.

``simulate`` sets up the experiment of MODEL.md Sec. 2 and 5 (CPG from rest,
fish at rest with the fin at its rest angle), picks the RK4 step for the
tolerance (steps.py), integrates with the compiled RK4 loop (one C call), and
returns the marker track and q at the output rate with the measures of
measures.py (U, Sw = U / (f L), the turning radius).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

import numpy as np

from werofi_cg.errors import SimulationError, UsageError
from werofi_cg.model import ranges, steps
from werofi_cg.model.chunks import over_states
from werofi_cg.model.compiled import CompiledModel, compiled
from werofi_cg.model.fingerprint import dynamics_fingerprint
from werofi_cg.model.measures import SteadySpeed, steady_speed, turning_radius
from werofi_cg.model.servo import ServoMeasures, evaluate, servo_measures

#: Beyond these the state has blown up (a swimming fish stays far inside).
BLOWUP = {"position": 1e3, "rate": 1e4}
#: State groups by name (the manifest's state list), never by raw index.
POSITION = ("X", "Y")
Q = ("X", "Y", "Theta", "Phi")
Q_RATES = ("dX", "dY", "dTheta", "dPhi")


def state_index(model: CompiledModel, *names: str) -> list[int]:
    """Indices of the named states in the model's state vector (generated/manifest.json)."""
    try:
        return [model.state_names.index(n) for n in names]
    except ValueError:
        raise ValueError(f"unknown state in {names}; the model's states: {', '.join(model.state_names)}") from None


@dataclass(frozen=True)
class Swim:
    """A simulated swim: marker track and q at the output times, and its measures."""

    t: np.ndarray
    x: np.ndarray
    y: np.ndarray
    speed: np.ndarray
    q: np.ndarray  # (n, 4): X, Y, Theta, Phi
    states: np.ndarray  # (n, 14) full state at the output times
    frequency: float
    steady: SteadySpeed
    swimming_number: float
    turning_radius: float | None  # m; None when it does not turn
    p: np.ndarray
    warnings: tuple[str, ...] = ()  # settings outside the operating range (MODEL.md Sec. 9)
    tail_t: np.ndarray | None = None  # the fine RK4 grid over the last two tail beats, for the servo measures
    tail_states: np.ndarray | None = None
    model: CompiledModel | None = field(default=None, repr=False, compare=False)  # the model that swam
    step: float = 0.0  # the RK4 step [s]
    step_source: str = "fixed"  # "fixed" (given), "table" or "measured" (from the tolerance, steps.py)

    @property
    def U(self) -> float:  # noqa: N802 - the paper's symbol
        return self.steady.U

    @functools.cached_property
    def servo(self) -> ServoMeasures:
        """Servo torque and power over the last whole CPG cycle (MODEL.md Sec. 6), on the RK4 grid.

        Computed on first access: most callers of ``simulate`` never need it.
        """
        return servo_measures(self.model or compiled(), self.tail_states, self.p, self.tail_t, self.frequency)

    def servo_track(self) -> dict[str, np.ndarray]:
        """tau, P, A (each (n, 2)) at the output times."""
        out = evaluate(self.model or compiled(), self.states, self.p)
        return {k: out[k] for k in ("tau", "P", "A")}


def _check_positive(name: str, value: float) -> float:
    v = float(value)
    if not math.isfinite(v) or v <= 0:
        raise UsageError(f"{name} must be a positive number, got {value!r}")
    return v


def experiment_params(
    model: CompiledModel,
    frequency: float,
    amplitude: float | None,
    bias: float,
    gamma: tuple[float, float] | None = None,
    **params: float,
) -> np.ndarray:
    """Parameter vector for a swim at ``frequency`` Hz, tail amplitude ``amplitude`` m and ``bias`` rad.

    ``amplitude`` sets gamma_i = gamma_ref_i * a / a_ref (MODEL.md Sec. 2) unless ``gamma`` is
    given (None: a = a_ref of the manifest); explicit ``params`` (any parameter by name) win over both.
    """
    frequency = _check_positive("frequency", frequency)
    if gamma is None:
        amp = _check_positive("amplitude", model.a_ref if amplitude is None else amplitude)
        gamma = tuple(g * amp / model.a_ref for g in model.gamma_ref)
    values = {
        "nu1": frequency,
        "nu2": frequency,
        "gamma1": gamma[0],
        "gamma2": gamma[1],
        "b1": float(bias),
        "b2": float(bias),
    }
    values.update(params)
    return model.params(**values)


def initial_state(
    model: CompiledModel,
    p: np.ndarray,
    heading: float = 0.0,
    position: tuple[float, float] = (0.0, 0.0),
    marker: tuple[float, float] | None = None,
    cpg: tuple[float, float] = (0.0, 0.0),
) -> np.ndarray:
    """At rest, CPG at (xi = cpg, chi = 0), Phi at its rest angle beta_2(0)/2.

    ``position`` places O_0; ``marker`` instead places the marker point there.
    """
    i_x, i_y, i_theta, i_phi, i_xi1, i_xi2 = state_index(model, "X", "Y", "Theta", "Phi", "xi1", "xi2")
    x0 = np.zeros(len(model.state_names))
    x0[i_theta] = heading
    x0[i_xi1], x0[i_xi2] = cpg
    beta = over_states(model, "shape", x0, p)["beta"][0]
    x0[i_phi] = beta[1] / 2
    if marker is not None:
        m = np.array([p[model.index("marker_x")], p[model.index("marker_y")]])
        c, s = math.cos(heading), math.sin(heading)
        position = (marker[0] - (c * m[0] - s * m[1]), marker[1] - (s * m[0] + c * m[1]))
    x0[i_x], x0[i_y] = position
    return x0


def integrate(model: CompiledModel, x0: np.ndarray, p: np.ndarray, step: float, n_steps: int) -> np.ndarray:
    """States at steps 0..n_steps, shape (n_steps + 1, 14); raises on NaN or blow-up."""
    states, failed = model.simulate_steps(x0, p, step, n_steps, with_start=True)
    traj = states[1:]
    first = failed
    if not first:
        pos, rates = state_index(model, *POSITION), state_index(model, *Q_RATES)
        big_pos, big_rate = np.abs(traj[:, pos]), np.abs(traj[:, rates])
        # The common case costs two reductions; the first bad step is only looked for when there is one.
        if big_pos.max() > BLOWUP["position"] or big_rate.max() > BLOWUP["rate"]:
            bad = (big_pos.max(axis=1) > BLOWUP["position"]) | (big_rate.max(axis=1) > BLOWUP["rate"])
            first = int(np.argmax(bad)) + 1
    if first:
        raise SimulationError(
            f"the integration blew up at t = {first * step:.4g} s (NaN or runaway state): "
            f"the step {step:g} s is too coarse for these dynamics; try a smaller --step"
        )
    return states


def marker_track(model: CompiledModel, states: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World position (n, 2) and speed (n,) of the marker from the model's own velocities.

    Through the generated ``marker_map<n>`` (one C loop per chunk of states, chunks.py).
    """
    out = over_states(model, "marker", states, p)
    return out["pos"], out["speed"]


def _check_ranges(
    model: CompiledModel,
    frequency: float,
    amplitude: float | None,
    bias: float,
    gamma: tuple[float, float] | None,
    params: dict[str, float],
) -> list[str]:
    """MODEL.md Sec. 9 on a swim's settings: refuse outside accepted, return the warnings."""
    said = [ranges.check("frequency", float(frequency), "frequency")]
    if gamma is None:
        a = model.a_ref if amplitude is None else float(amplitude)
        said.append(ranges.check("amplitude", a, "amplitude"))
    else:
        said += [ranges.check_cpg(f"gamma{i + 1}", float(g), f"gamma[{i}]") for i, g in enumerate(gamma)]
    said.append(ranges.check("bias", float(bias), "bias"))
    for name, value in params.items():
        if name in ranges.CPG_ROWS:
            said.append(ranges.check_cpg(name, float(value), name))
    if "marker_x" in params or "marker_y" in params:
        defaults = model.defaults()
        marker = (params.get("marker_x", defaults["marker_x"]), params.get("marker_y", defaults["marker_y"]))
        said.append(ranges.check_marker(marker, "marker_x, marker_y"))
    return [w for w in said if w]


def swim_step(
    model: CompiledModel, p: np.ndarray, x0: np.ndarray, duration: float, tol: float, dt: float | None
) -> tuple[float, str]:
    """The RK4 step that keeps the marker within ``tol`` m over the swim, and where it came from.

    The gait table (steps.py) where it was measured: the library model at its own physical
    parameters, from rest with the CPG at phase 0 (or pi: the mirror image). Otherwise measured by step doubling on
    this very swim, with candidate steps that put the samples ``dt`` apart on nodes.
    """
    if not (tol > 0 and math.isfinite(tol)):
        raise UsageError(f"tol must be a positive number of metres, got {tol!r}")
    i_xi = state_index(model, "xi1", "xi2")
    gait = _gait(model, p)
    xi = x0[i_xi]
    # From phases (pi, pi) a swim is the mirror image of one from (0, 0) with -b, which the table holds.
    if gait is not None and (np.all(xi == 0.0) or np.all(xi == math.pi)):
        step = steps.table_step(dynamics_fingerprint(model), *gait, duration, tol)
        if step is not None:
            return step, "table"

    return measured_step(model, x0, p, duration, tol, dt, f"--tol {tol:g}"), "measured"


def measured_step(
    model: CompiledModel, x0: np.ndarray, p: np.ndarray, duration: float, tol: float, dt: float | None, what: str
) -> float:
    """``steps.measure_step`` on this run from ``x0``; ``what`` names it in a refusal of too many steps."""

    def markers(step: float, n_steps: int) -> np.ndarray:
        ranges.check_steps(duration, step, what)
        return marker_track(model, integrate(model, x0, p, step, n_steps), p)[0]

    return steps.measure_step(markers, duration, tol, steps.base_step(dt))


def _gait(model: CompiledModel, p: np.ndarray) -> tuple[float, float, float] | None:
    """(f, a, b) when ``p`` is a plain gait of the model at its own physical parameters, else None."""
    nominal, gait = _nominal(model)
    i_nu1, i_nu2, i_g1, i_g2, i_b1, i_b2 = gait
    a = model.a_ref * float(p[i_g1]) / model.gamma_ref[0]
    same = np.array_equal(np.delete(p, gait), nominal)
    if not (same and p[i_nu1] == p[i_nu2] and p[i_b1] == p[i_b2]):
        return None
    if not math.isclose(float(p[i_g2]), model.gamma_ref[1] * a / model.a_ref, rel_tol=1e-12):
        return None
    return float(p[i_nu1]), a, float(p[i_b1])


@functools.cache
def _nominal(model: CompiledModel) -> tuple[np.ndarray, list[int]]:
    """The model's default parameters less the gait's, and the gait's indices (cached per model)."""
    gait = [model.index(n) for n in ("nu1", "nu2", "gamma1", "gamma2", "b1", "b2")]
    return np.delete(model.params(), gait), gait


def simulate(
    frequency: float = 2.0,
    amplitude: float | None = None,
    bias: float = 0.0,
    duration: float = 40.0,
    rate: float = 50.0,
    step: float | None = None,
    tol: float = steps.DEFAULT_TOL,
    heading0: float = 0.0,
    position0: tuple[float, float] = (0.0, 0.0),
    gamma: tuple[float, float] | None = None,
    cpg0: tuple[float, float] = (0.0, 0.0),
    **params: float,
) -> Swim:
    """Simulate one swim from rest (MODEL.md Sec. 2) and measure it.

    Parameters
    ----------
    frequency, amplitude, bias : swing frequency [Hz], tail-tip amplitude a [m] (None: the
        manifest's a_ref, 0.085 m), CPG offset b [rad].
    duration, rate : simulated time [s], output rate [Hz].
    step, tol : a fixed RK4 step [s]; without one, the step that keeps the marker within
        ``tol`` m of the converged track over the swim (``swim_step``; ``Swim.step`` says which).
    heading0, position0 : initial Theta [rad] and position of O_0 [m].
    gamma : CPG amplitudes instead of ``amplitude``.
    cpg0 : initial CPG phases (xi_1, xi_2); (pi, pi) mirrors (0, 0).
    **params : any model parameter by name (generated/manifest.json), e.g. ``c_d0=2.0``.

    Returns
    -------
    Swim with arrays ``t, x, y, speed`` (marker, output rate), ``q`` (n, 4), the measures and
    ``warnings`` (settings outside the operating range of MODEL.md Sec. 9).

    Raises
    ------
    UsageError
        A value outside the accepted range of MODEL.md Sec. 9, more than 1e8 RK4 steps, or
        state arrays (fine grid plus output samples, 14 x 8 bytes each) above 1 GiB; a run
        shorter than 1.1 tail beats or of fewer than 2 output samples; a heading over 1000 rad.

    Over 60 lines: most of it is this docstring and the checks of MODEL.md Sec. 9 before any work.
    """
    model = compiled()
    duration = _check_positive("duration", duration)
    rate = _check_positive("rate", rate)
    if step is not None:
        step = _check_positive("step", step)
        if step > duration:
            raise UsageError(f"step {step:g} s must not exceed the duration {duration:g} s")
    p = experiment_params(model, frequency, amplitude, bias, gamma, **params)
    warnings = _check_ranges(model, frequency, amplitude, bias, gamma, params)
    # Refused before a tolerance is measured, and again once the step (the grid's size) is known.
    said = [w for w in [ranges.check("duration", duration, "duration")] if w]
    said += [
        w
        for w in (ranges.check("heading", heading0, "heading0"), ranges.check_rate(rate, duration, frequency, "rate"))
        if w
    ]
    ranges.check_cycles(duration, float(p[model.index("nu1")]), "duration")
    n_out = int(min(math.floor(duration * rate) + 1, 2**62))
    ranges.check_memory(1, n_out, "duration x rate")
    x0 = initial_state(model, p, heading0, position0, cpg=cpg0)
    source = "fixed"
    if step is None:
        step, source = swim_step(model, p, x0, duration, tol, 1.0 / rate)
        step = min(step, duration)
    n_steps = ranges.check_steps(duration, step, "duration")
    ranges.check_memory(n_steps, n_out, "duration x rate")
    states = integrate(model, x0, p, step, n_steps)
    t_fine = step * np.arange(n_steps + 1)
    pos_fine, speed_fine = marker_track(model, states, p)

    t_out = np.arange(0.0, duration + 1e-9, 1.0 / rate)
    t_out = t_out[t_out <= t_fine[-1] + 1e-12]
    ratio = 1.0 / (rate * step)
    if abs(ratio - round(ratio)) < 1e-9:  # output times on the RK4 grid: the track is already there
        on_grid = np.round(t_out / step).astype(int)
        out_states, pos, speed = states[on_grid], pos_fine[on_grid], speed_fine[on_grid]
    else:  # the marker too by 4th-order interpolation: it is as smooth as the states
        nodes, w = _output_weights(duration, rate, step, n_steps)
        out = np.einsum("mk,mkj->mj", w, np.column_stack([states, pos_fine, speed_fine])[nodes])
        out_states, pos, speed = out[:, : states.shape[1]], out[:, -3:-1], out[:, -1]
    freq = float(p[model.index("nu1")])
    steady = steady_speed(t_fine, speed_fine, freq)
    sw = steady.U / (freq * model.body_length)
    radius = turning_radius(model, p, t_fine, states, steady.U, freq)
    q = out_states[:, state_index(model, *Q)]
    tail = max(len(t_fine) - int(math.ceil(2.2 / (freq * step))) - 2, 0)  # two beats and a margin: the CPG runs fast
    return Swim(
        t_out,
        pos[:, 0],
        pos[:, 1],
        speed,
        q,
        out_states,
        freq,
        steady,
        sw,
        radius,
        p,
        (*warnings, *said),
        t_fine[tail:],
        states[tail:],
        model,
        step,
        source,
    )


@functools.lru_cache(maxsize=32)
def _output_weights(duration: float, rate: float, step: float, n_steps: int) -> tuple[np.ndarray, np.ndarray]:
    """``steps.cubic_weights`` at the output times; the same for every swim of one length, rate and step."""
    t_out = np.arange(0.0, duration + 1e-9, 1.0 / rate)
    nodes, w = steps.cubic_weights(t_out[t_out <= step * n_steps + 1e-12], step, n_steps)
    nodes.flags.writeable = w.flags.writeable = False
    return nodes, w
