"""The model's settled speed of a gait, and its exact derivatives, for comparing with steady tables.

Notation (docs/model.md, What is measured):

    f                 the gait's nominal frequency nu_1 [Hz]; cycle k is [k/f, (k+1)/f) from the CPG start
    v(t; theta)       the marker's resultant speed of a swim from rest, on the RK4 grid t_j = j h
    W = [t_a, t_b]    the averaging window: cycles k0 .. k0 + n - 1, t_a = k0/f, t_b = (k0 + n)/f
    U(theta)          = 1/(t_b - t_a) * integral_W v dt       (trapezoid on the grid, as cycle_means)
    dU/dtheta         = 1/(t_b - t_a) * integral_W dv/dtheta dt

Without a window, W is found by the settle rule (``werofi_cg.model.settle``, the rule of
``sweep``): the one cycle k at which the gait has settled, so that U is the sweep's number (to
rounding, 1e-14). A fit fixes W (and the step h) once, at its start, as it fixes the step of
its tracks: U is then a smooth function of the parameters, which the settle rule's own choice
of k, jumping from one cycle to the next as the parameters move, is not. ``SettledSpeed.settled``
says whether the rule still holds at W's last cycle at the parameters evaluated; where it no
longer does, the fit should choose W again (``find_window``) and carry on.

dU/dtheta comes from the compiled forward sensitivities (``CompiledModel.simulate_sens``,
``marker_sens``), started at S0 = d x0/d theta (``start_sensitivity``: the wire gains move
Phi's rest angle at a biased start), never from finite differences. A direction is a parameter
name or a combination ``{"k1": 1.0, "k2": 1.0}`` (the wire gain freed as one value); any
parameter with compiled sensitivities may appear (``model.sens_parameters``). The swim is
placed by O_0, not by a tracked point: where the fish starts does not change its speed.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from werofi_cg.errors import SimulationError
from werofi_cg.model.chunks import over_states
from werofi_cg.model.compiled import CompiledModel
from werofi_cg.model.measures import cycle_means
from werofi_cg.model.settle import DEFAULT_MAX_DURATION, DEFAULT_STEP, holds_at, integrate_until_settled
from werofi_cg.model.simulation import initial_state, integrate
from werofi_cg.model.start_sensitivity import start_sensitivity

Direction = str | Mapping[str, float]


@dataclass(frozen=True)
class Window:
    """The whole cycles a settled speed averages, and the RK4 step it is computed with.

    Attributes
    ----------
    frequency : the gait's nominal frequency nu_1 [Hz] (one cycle is 1/frequency s).
    first_cycle : k0, the first cycle averaged (cycle 0 starts with the CPG).
    cycles : n >= 1, the number of whole cycles averaged.
    step : the RK4 step h [s].
    """

    frequency: float
    first_cycle: int
    cycles: int
    step: float

    def __post_init__(self) -> None:
        if not (self.frequency > 0 and self.step > 0 and self.first_cycle >= 0 and self.cycles >= 1):
            raise ValueError(f"not a window: {self}")

    @property
    def start(self) -> float:
        """t_a [s]."""
        return self.first_cycle / self.frequency

    @property
    def end(self) -> float:
        """t_b [s]."""
        return (self.first_cycle + self.cycles) / self.frequency

    @property
    def n_steps(self) -> int:
        """RK4 steps from the start to the end of the window."""
        return int(math.ceil(self.end / self.step - 1e-9))


@dataclass(frozen=True)
class SettledSpeed:
    """The settled speed of one gait at one parameter vector.

    Attributes
    ----------
    U : the mean marker speed over the window [m/s].
    Sw : the swimming number U / (f L).
    dU : (n_directions,) dU/dtheta along the directions asked for [m/s per unit of theta].
    window : the window U was averaged over.
    settled : whether the settle rule holds at the window's last cycle at these parameters.
    change : relative change between the window's last cycle mean and the one before.
    """

    U: float  # noqa: N815 - the paper's symbol
    Sw: float  # noqa: N815
    dU: np.ndarray  # noqa: N815
    window: Window
    settled: bool
    change: float


def window_weights(step: float, start: float, end: float) -> tuple[int, np.ndarray]:
    """Node j0 and weights w with w @ v[j0 : j0 + len(w)] = the window mean of v on the grid t_j = j h.

    The mean is ``measures.cycle_means``'s: the cumulative trapezoid, linearly interpolated at
    ``start`` and ``end``, differenced and divided by end - start. It is linear in v, so the same
    weights average the speed and its sensitivities.
    """
    a, b = start / step, end / step
    ja, jb = int(math.floor(a)), int(math.floor(b))
    sa, sb = a - ja, b - jb
    w = np.zeros(jb - ja + 2)
    # cum_jb - cum_ja: half weight at both ends, full in between (nothing when ja == jb).
    if jb > ja:
        w[0] += 0.5
        w[1 : jb - ja] += 1.0
        w[jb - ja] += 0.5
    # The interpolated parts of the interval after jb and after ja.
    w[jb - ja] += sb / 2
    w[jb - ja + 1] += sb / 2
    w[0] -= sa / 2
    w[1] -= sa / 2
    return ja, w * step / (end - start)


def find_window(
    model: CompiledModel,
    p: np.ndarray,
    step: float = DEFAULT_STEP,
    max_duration: float = DEFAULT_MAX_DURATION,
    cycles: int = 1,
) -> Window:
    """The window the settle rule picks for the gait of ``p``: it ends at the settled cycle k.

    ``cycles`` > 1 averages cycles k - cycles + 1 .. k; they must lie in the settled half
    ceil(k/2)..k, where the rule says the speed no longer drifts.

    Raises
    ------
    SimulationError
        The gait has not settled within ``max_duration``, or the swim blew up.
    """
    x0 = initial_state(model, p)
    _, _, k = integrate_until_settled(model, p, x0, step, max_duration, what="max_duration")
    frequency = float(p[model.index("nu1")])
    if k is None:
        raise SimulationError(
            f"the gait at {frequency:g} Hz has not settled within {max_duration:g} s "
            "(consecutive cycle means within 0.1% over the second half of the swim)"
        )
    settled = k + 1 - (k + 1) // 2  # cycles ceil(k/2)..k
    if not 1 <= cycles <= settled:
        raise ValueError(f"cycles = {cycles}: the settled cycles are {(k + 1) // 2}..{k}, at most {settled}")
    return Window(frequency, k - cycles + 1, cycles, step)


def direction_matrix(model: CompiledModel, directions: Sequence[Direction]) -> np.ndarray:
    """d p[sens_parameters] / d theta, shape (len(model.sens_parameters), len(directions)).

    Raises
    ------
    ValueError
        A parameter without compiled sensitivities, or a weight that is not a finite number.
    """
    allowed = [model.param_names[i] for i in model.sens_parameters]
    dp = np.zeros((len(allowed), len(directions)))
    for j, direction in enumerate(directions):
        weights = {direction: 1.0} if isinstance(direction, str) else dict(direction)
        if not weights:
            raise ValueError(f"direction {j} is empty; expected a parameter name or {{name: weight}}")
        for name, weight in weights.items():
            if name not in allowed:
                raise ValueError(
                    f"no compiled sensitivity to {name!r}; the settled speed can be differentiated in: "
                    + ", ".join(allowed)
                )
            if not math.isfinite(float(weight)):
                raise ValueError(f"direction {j}: weight of {name!r} must be finite, got {weight!r}")
            dp[allowed.index(name), j] += float(weight)
    return dp


def _sensitivity_passes(
    model: CompiledModel, x0: np.ndarray, p: np.ndarray, dp: np.ndarray, window: Window, j0: int, w: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """States over the swim and dU for every column of ``dp``, K = model.sens_directions at a time."""
    k, n = model.sens_directions, window.n_steps
    nodes = slice(j0, j0 + len(w))
    d_u = np.zeros(dp.shape[1])
    states = None
    for first in range(0, dp.shape[1], k):
        block = np.zeros((dp.shape[0], k))
        cols = dp[:, first : first + k]
        block[:, : cols.shape[1]] = cols
        s0 = start_sensitivity(model, x0, p, block, anchored=False)
        traj, straj, failed = model.simulate_sens(x0, p, block, window.step, n, with_start=True, s0=s0)
        if failed:
            raise SimulationError(f"the sensitivities blew up at t = {failed * window.step:.4g} s (NaN)")
        out = model.marker_sens(traj[nodes], straj[nodes], p, block)
        d_u[first : first + cols.shape[1]] = (w @ out["dspeed"])[: cols.shape[1]]
        states = traj
    return states, d_u


def settled_speed(
    model: CompiledModel,
    p: np.ndarray,
    window: Window | None = None,
    directions: Sequence[Direction] = (),
    step: float = DEFAULT_STEP,
    max_duration: float = DEFAULT_MAX_DURATION,
) -> SettledSpeed:
    """The settled speed of the gait of ``p`` (``simulation.experiment_params``), and dU along ``directions``.

    Parameters
    ----------
    model : the compiled model.
    p : its parameter vector: the gait (nu, gamma, b) and every other parameter.
    window : the cycles to average, fixed by a fit; None: the settle rule's (``find_window``).
    directions : parameter names or {name: weight} combinations to differentiate U in.
    step, max_duration : for ``find_window`` when no window is given.

    Raises
    ------
    SimulationError
        The swim blew up, or (without a window) the gait never settled.
    """
    p = np.asarray(p, dtype=float)
    if window is None:
        window = find_window(model, p, step, max_duration)
    if abs(float(p[model.index("nu1")]) - window.frequency) > 1e-12 * window.frequency:
        raise ValueError(f"the window is for {window.frequency:g} Hz, the gait runs at {p[model.index('nu1')]:g} Hz")
    x0 = initial_state(model, p)
    j0, w = window_weights(window.step, window.start, window.end)
    w = w[: window.n_steps + 1 - j0]  # a window ending on a node has a last weight of 0 beyond it
    if directions:
        states, d_u = _sensitivity_passes(model, x0, p, direction_matrix(model, directions), window, j0, w)
    else:
        states, d_u = integrate(model, x0, p, window.step, window.n_steps), np.zeros(0)
    v = over_states(model, "marker", states, p)["speed"]
    u = float(w @ v[j0 : j0 + len(w)])
    means = cycle_means(window.step * np.arange(len(v)), v, window.frequency)
    last = window.first_cycle + window.cycles - 1
    change = float(abs(means[last] - means[last - 1]) / abs(means[last])) if last >= 1 else math.inf
    scale = 1.0 / (window.frequency * model.body_length)
    return SettledSpeed(u, u * scale, d_u, window, holds_at(means, last), change)


__all__ = ["Direction", "SettledSpeed", "Window", "direction_matrix", "find_window", "settled_speed", "window_weights"]
