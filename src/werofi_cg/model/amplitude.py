"""Equal amplitude for any fish: the actuation scale that puts the tail tip at amplitude a.

Amplitude, for every fish (docs/fishes.md, Amplitude): half the lateral excursion of the tail
tip (the end of the last link) in the head frame, over one steady CPG cycle at a reference
frequency, with every passive joint at its rest angle (``layout.tip_amplitude``). It is the
shape the servos command, not the shape the water bends, so it is the same definition for a
wire-driven elastic fish and a serial one, and for WE-Rofi it is the reading its wire gain
k = 0.67 was chosen by (8.5 cm with Table I's gamma, docs/model.md).

Each fish names what is scaled to reach it (its file's ``[amplitude] scale``): ``cpg``, the
CPG amplitudes gamma_i = gamma_ref_i a_cmd / a_ref (WE-Rofi: the wire ratios are hardware),
or a drive gain (the RobotShark-like fish's k_servo: the servo angle over the CPG output,
the CPG at the command of a). ``match_amplitude`` solves tip(scale) = a by the secant method
within the scale's reach, which the servos' angle limits and the geometry bound: an
amplitude beyond it is a ``UsageError`` naming the fish and its largest amplitude.
The reference frequency matters only when a servo effect depends on frequency
(servo_bandwidth: the reels fall short of their command as f rises).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from werofi_cg.errors import UsageError
from werofi_cg.model.chunks import over_states
from werofi_cg.model.compiled import CompiledModel
from werofi_cg.model.layout import at_rest, fish_layout
from werofi_cg.model.servo import last_cycle
from werofi_cg.model.simulation import experiment_params, initial_state, integrate

#: The CPG settles its phase lock with a time constant of about 1.6 s (docs/model.md): 30 s leaves e^-19.
SETTLE_S = 30.0
#: Samples per CPG cycle on which the tip's extremes are found (then refined by a parabola).
SAMPLES = 200
REL_TOL = 1e-6
MAX_ITER = 40


@dataclass(frozen=True)
class Matched:
    """The actuation that puts ``model``'s tail tip at ``amplitude``: pass ``command`` as the swim's
    amplitude and ``params`` as its parameters."""

    amplitude: float  # the target a [m]
    scale: str  # "cpg" or a drive gain's name
    value: float  # the scale's value: a_cmd [m] for "cpg", else the gain
    command: float  # the amplitude that sets the CPG's gamma [m]
    params: tuple[tuple[str, float], ...]  # the gain, for a drive-gain scale
    tip: float  # the tail-tip amplitude reached [m]
    reference_frequency: float  # [Hz]
    peak_angle: tuple[float, ...]  # each servo's largest |angle| over the cycle [rad]


def _steady_cycle(model: CompiledModel, p: np.ndarray, frequency: float) -> np.ndarray:
    """States over the last whole CPG cycle after SETTLE_S, SAMPLES per cycle."""
    step = 1.0 / (SAMPLES * frequency)
    n = int(math.ceil((SETTLE_S + 1.2 / frequency) / step))
    states = integrate(model, initial_state(model, p), p, step, n)
    t = step * np.arange(n + 1)
    xi1 = states[:, model.state_index("xi1")]
    t_a, _ = last_cycle(t, xi1)
    return states[t >= t_a - step]


def _refined_extreme(y: np.ndarray, sign: float) -> float:
    """The extreme of sign * y on a periodic sampling, refined by a parabola through its neighbours."""
    k = int(np.argmax(sign * y))
    if 0 < k < len(y) - 1:
        a, b, c = y[k - 1], y[k], y[k + 1]
        denom = a - 2 * b + c
        if denom != 0:
            return float(b - (a - c) ** 2 / (8 * denom))
    return float(y[k])


def _tip(model: CompiledModel, states: np.ndarray, p: np.ndarray) -> tuple[float, tuple[float, ...]]:
    """The tail-tip amplitude of ``states`` (refined extremes) and each servo's peak |angle|."""
    tip_y = over_states(model, "shape", at_rest(model, states, p), p)["tip"][:, 1]
    amplitude = (_refined_extreme(tip_y, 1.0) - _refined_extreme(tip_y, -1.0)) / 2
    angles = over_states(model, "shape", states, p)["A"].reshape(len(states), -1)
    return amplitude, tuple(float(v) for v in np.max(np.abs(angles), axis=0))


def match_amplitude(
    model: CompiledModel, amplitude: float, reference_frequency: float = 1.0, **params: float
) -> Matched:
    """The actuation of ``model`` whose tail tip reaches ``amplitude`` [m] at ``reference_frequency`` [Hz].

    ``params``: other parameters by name (effects on, a fit's values). Raises UsageError when
    the fish cannot reach the amplitude (a servo's angle limit, or the geometry).
    """
    layout = fish_layout(model)
    scale = layout.amplitude_scale
    if not any(s.drive == "cpg" for s in layout.servos):
        raise UsageError(f"{layout.name}: no servo follows the CPG, so its amplitude is set in its file, not matched")
    cache: dict[float, tuple[float, tuple[float, ...]]] = {}
    if scale == "cpg":

        def tip(value: float) -> tuple[float, tuple[float, ...]]:
            p = experiment_params(model, reference_frequency, value, 0.0, **params)
            return _tip(model, _steady_cycle(model, p, reference_frequency), p)

        start = amplitude
    else:
        p0 = experiment_params(model, reference_frequency, amplitude, 0.0, **params)
        states = _steady_cycle(model, p0, reference_frequency)
        i = model.index(scale)

        def tip(value: float) -> tuple[float, tuple[float, ...]]:
            p = p0.copy()
            p[i] = value
            return _tip(model, states, p)

        start = float(p0[i])
    value = _solve(lambda v: cache.setdefault(v, tip(v)), amplitude, start, layout, scale)
    reached, peaks = cache[value]
    extra = () if scale == "cpg" else ((scale, value),)
    return Matched(
        amplitude=amplitude,
        scale=scale,
        value=value,
        command=value if scale == "cpg" else amplitude,
        params=extra,
        tip=reached,
        reference_frequency=reference_frequency,
        peak_angle=peaks,
    )


def _solve(
    tip: Callable[[float], tuple[float, tuple[float, ...]]], target: float, start: float, layout, scale: str
) -> float:
    """The scale whose tip amplitude is ``target``: secant steps from ``start``, bracketed by the reach."""
    a0, peaks = tip(start)
    if not (a0 > 0):
        raise UsageError(f"{layout.name}: its tail tip does not move at {scale} = {start:g}")
    limits = [(s, peak) for s, peak in zip(layout.servos, peaks) if s.angle_limit is not None and peak > 0]
    reach = min((start * s.angle_limit / peak for s, peak in limits), default=math.inf)
    lo, hi = 0.0, reach
    x0, f0 = start, a0 - target
    x1 = min(start * target / a0, 0.999 * reach) if math.isfinite(reach) else start * target / a0
    for _ in range(MAX_ITER):
        f1 = tip(x1)[0] - target
        if abs(f1) <= REL_TOL * target:
            return x1
        if f1 < 0:
            lo = max(lo, x1)
        else:
            hi = min(hi, x1)
        step = f1 * (x1 - x0) / (f1 - f0) if f1 != f0 else math.inf
        x0, f0 = x1, f1
        x1 = x1 - step
        if not (lo < x1 < hi):  # outside the bracket (or a flat spot): bisect, or grow an open one
            x1 = (lo + hi) / 2 if math.isfinite(hi) else 2 * max(x0, lo)
        if math.isfinite(reach) and x1 >= reach * (1 - 1e-12):
            x1 = reach
        if lo >= reach * (1 - 1e-9):
            break
    best = tip(reach)[0] if math.isfinite(reach) else math.nan
    if math.isfinite(reach) and best < target:
        servo = min(limits, key=lambda item: start * item[0].angle_limit / item[1])[0]
        raise UsageError(
            f"--amplitude {target:g}: {layout.name} reaches at most {best:.4g} m at {reference_note(scale)} "
            f"(servo {servo.name} at its {math.degrees(servo.angle_limit):.3g} deg limit)"
        )
    raise UsageError(f"--amplitude {target:g}: {layout.name}'s tail tip cannot be brought to it by {scale}")


def reference_note(scale: str) -> str:
    return "its CPG amplitudes' reach" if scale == "cpg" else f"the reach of {scale}"


__all__ = ["Matched", "match_amplitude"]
