"""One measured experiment as the model sees it: parameters, start state, sample operators.

``Setup`` is built once per experiment and holds everything the identification
needs that does not depend on the fitted parameters: the parameter vector with
the experiment's CPG settings, the initial state (at rest, marker on the first
sample, MODEL.md Sec. 2 / DATA.md), the RK4 grid, the sparse matrix taking the
simulated states to the sample times, the measured speed and the speed
estimator (the same for both tracks). Sample times may be irregular (dropped
frames, jitter, gaps): the RK4 grid is interpolated at the actual times, the
estimator fits the actual times, and gaps (``Setup.gaps``) get no weight.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sps

from werofi_cg.errors import UsageError
from werofi_cg.measurements.dataset import Experiment
from werofi_cg.measurements.estimator import (
    UNIFORM_JITTER,
    estimate_speed,
    find_gaps,
    segments,
    trapezoid_weights,
    velocity_operator,
)
from werofi_cg.model import ranges, steps
from werofi_cg.model.compiled import CompiledModel
from werofi_cg.model.simulation import experiment_params, initial_state, integrate, marker_track, measured_step


@dataclass(frozen=True)
class Setup:
    """Fixed inputs of one experiment's simulation and comparison."""

    experiment: Experiment
    p: np.ndarray  # parameter vector before the free parameters are set
    x0: np.ndarray
    step: float
    n_steps: int
    sample: sps.csr_matrix  # (n_samples, n_steps + 1): grid states -> sample times (cubic, steps.py)
    weights: np.ndarray  # trapezoid weights of the samples [s]: sum_j w_j e_j ~ integral e dt
    v_meas: np.ndarray  # measured resultant speed at the samples
    velocity: sps.csr_matrix | None  # speed estimator, None when the CSV gives the speed
    gaps: tuple[tuple[float, float], ...] = ()  # (start, end) [s] of gaps the comparison skips
    # Variance [m^2/s^2] added under the simulated speed's square root (Identification.noise_bias): camera
    # noise biases the measured |D (p + n)| upward by about var / 2v, which the noise-free track lacks.
    speed_noise_var: np.ndarray | float = 0.0

    @property
    def t(self) -> np.ndarray:
        return self.experiment.t

    @property
    def name(self) -> str:
        return self.experiment.name


def _start(model: CompiledModel, exp: Experiment, params: dict[str, float]) -> tuple[np.ndarray, np.ndarray]:
    """Parameter vector and initial state of ``exp`` under baseline ``params`` (by name)."""
    values = dict(params)
    values.update({"marker_x": exp.marker[0], "marker_y": exp.marker[1]})
    values.update(exp.cpg)
    p = experiment_params(model, exp.frequency_hz, exp.amplitude_m, exp.bias_rad, exp.gamma, **values)
    x0 = initial_state(model, p, heading=exp.heading0_rad, marker=(float(exp.x[0]), float(exp.y[0])))
    return p, x0


def setup(model: CompiledModel, exp: Experiment, step: float, params: dict[str, float]) -> Setup:
    """The fixed part of experiment ``exp`` under baseline ``params`` (by name)."""
    p, x0 = _start(model, exp, params)
    tau = np.asarray(exp.t, dtype=float) - exp.t0_s  # time since the CPG started
    n_steps = max(ranges.check_steps(float(tau[-1]), step, f"experiment {exp.name}", UsageError), 1)
    sample = sample_operator(tau, step, n_steps)
    if exp.speed is not None:
        v_meas, velocity = np.asarray(exp.speed, dtype=float), None
    else:
        v_meas, velocity = estimate_speed(exp.t, exp.x, exp.y), velocity_operator(exp.t)
    weights = trapezoid_weights(exp.t)
    return Setup(exp, p, x0, step, n_steps, sample, weights, v_meas, velocity, find_gaps(exp.t))


def tolerance_step(model: CompiledModel, exp: Experiment, params: dict[str, float], tol: float) -> float:
    """The RK4 step for ``exp`` that keeps its marker within ``tol`` m at ``params``, by step doubling.

    Measured once, at the start of a fit: the step then stays fixed whatever the parameters, so
    the objective stays smooth in them (``step_error`` checks it again at the optimum). With
    regular samples, every candidate step puts each sample on a node.
    """
    p, x0 = _start(model, exp, params)
    duration = max(float(exp.t[-1] - exp.t0_s), steps.MAX_STEP)
    dt = np.diff(np.asarray(exp.t, dtype=float))
    regular = dt.size > 0 and np.max(np.abs(dt - np.median(dt))) <= UNIFORM_JITTER * np.median(dt)
    what = f"experiment {exp.name} at --tol {tol:g}"
    return measured_step(model, x0, p, duration, tol, float(np.median(dt)) if regular else None, what)


def step_error(model: CompiledModel, s: Setup, p: np.ndarray) -> float:
    """Step-doubling estimate [m] of the marker error of ``s``'s step at parameters ``p``."""
    coarse = marker_track(model, integrate(model, s.x0, p, s.step, s.n_steps), p)[0]
    fine = marker_track(model, integrate(model, s.x0, p, s.step / 2, 2 * s.n_steps), p)[0]
    return steps.doubling_estimate(coarse, fine)


def step_errors(
    model: CompiledModel, setups: list[Setup], params: dict[str, float], tol: float | None
) -> tuple[dict[str, float], list[str]]:
    """``step_error`` of each experiment at ``params`` (by name), and a warning for each above ``tol``.

    A fit measures its steps at the start; this says whether they still hold at the optimum.
    """
    errors, warnings = {}, []
    for s in setups:
        p = s.p.copy()
        for name, value in params.items():
            p[model.index(name)] = value
        err = errors[s.name] = step_error(model, s, p)
        if tol is not None and err > tol:
            warnings.append(
                f"experiment {s.name}: at the fitted parameters its step {s.step:.4g} s keeps the marker "
                f"within {1e3 * err:.3g} mm, not the --tol {1e3 * tol:g} mm measured at the start; "
                "refit with a smaller --tol or a fixed --step"
            )
    return errors, warnings


def sample_operator(tau: np.ndarray, step: float, n_steps: int) -> sps.csr_matrix:
    """The RK4 grid states 0..n_steps at times ``tau`` (any spacing), by cubic interpolation.

    Canonical CSR (sorted indices, no duplicates), as ``casadi.DM`` needs. Times before
    0 (the CPG start) take state 0: the fish is at rest until then.
    """
    nodes, w = steps.cubic_weights(tau, step, n_steps)
    rows = np.repeat(np.arange(tau.size), 4)
    sample = sps.csr_matrix((w.ravel(), (rows, nodes.ravel())), shape=(tau.size, n_steps + 1))
    sample.eliminate_zeros()
    sample.sum_duplicates()
    sample.sort_indices()
    return sample


def position_noise(t: np.ndarray, x: np.ndarray, y: np.ndarray) -> float:
    """Position noise std [m] of a track, from its 4th differences (robust, MAD-based).

    White noise of std s gives 4th differences of std s sqrt(70); a swimming fish's own
    motion contributes (2 pi f_speed h)^4 of its amplitude, negligible at camera rates.
    At irregular times the 4th divided differences within each segment between gaps,
    each divided by the norm of its coefficients, play that role (std s each): plain
    differences would read the motion between jittered times as noise.
    """
    t = np.asarray(t, dtype=float)
    dt = np.diff(t)
    step = float(np.median(dt))
    if np.max(np.abs(dt - step)) > UNIFORM_JITTER * step:
        z = np.concatenate([_divided4(t, x), _divided4(t, y)])
        return float(1.4826 * np.median(np.abs(z - np.median(z))))
    d4 = np.concatenate([np.diff(x, 4), np.diff(y, 4)])
    mad = np.median(np.abs(d4 - np.median(d4)))
    return float(1.4826 * mad / math.sqrt(70.0))


def _divided4(t: np.ndarray, v: np.ndarray) -> np.ndarray:
    """4th divided differences of v over each 5 consecutive samples of a segment, unit noise gain."""
    v = np.asarray(v, dtype=float)
    out = []
    for a, b in segments(t):
        if b - a < 5:
            continue
        ts = np.lib.stride_tricks.sliding_window_view(t[a:b], 5)  # (m, 5)
        vs = np.lib.stride_tricks.sliding_window_view(v[a:b], 5)
        diff = ts[:, :, None] - ts[:, None, :]
        np.einsum("kii->ki", diff)[:] = 1.0  # the product skips m = i
        c = 1.0 / np.prod(diff, axis=2)  # divided-difference coefficients c_i = 1 / prod (t_i - t_m)
        out.append(np.sum(c * vs, axis=1) / np.linalg.norm(c, axis=1))
    return np.concatenate(out) if out else np.zeros(1)


def speed_noise(s: Setup) -> np.ndarray:
    """Std of the speed error that position noise alone causes at each sample [m/s]."""
    exp = s.experiment
    if s.velocity is None:  # a speed column: its own noise, again from 4th differences
        d4 = np.diff(s.v_meas, 4)
        sigma = 1.4826 * np.median(np.abs(d4 - np.median(d4))) / math.sqrt(70.0)
        return np.full(s.v_meas.size, sigma)
    sigma = position_noise(exp.t, exp.x, exp.y)
    # The speed error is the velocity noise along the direction of motion: std sigma |row of D|.
    row_norm = np.sqrt(np.asarray(s.velocity.multiply(s.velocity).sum(axis=1)).ravel())
    return sigma * row_norm
