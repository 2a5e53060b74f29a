"""The FMU's variables: one table that the modelDescription.xml and the FMU's C are both written from.

Every variable is a Real with a value reference unique among the Reals, in this order:

    states        X .. dchi2 of the manifest, local, continuous; calculated at initialization
    derivatives   der(X) .. der(dchi2), local, continuous
    outputs       x, y (the marker's world position, as the CSV columns), speed (the marker's),
                  heading (Theta), fin_angle (Phi, the passive fin joint), tau1, tau2 (reel
                  torques), P1, P2 (servo powers)
    parameters    every model parameter but the six the gait sets, tunable, with unit, start,
                  min and max (min/max: the range the runtime accepts, model/ranges.py, else
                  the manifest's minimum)
    gait          frequency_hz, amplitude_m, bias_rad, tunable parameters: they set
                  nu1 = nu2, gamma_i = gamma_ref_i a / a_ref and b1 = b2 as a data set's
                  experiment keys do. Parameters, not inputs: the CPG takes them as
                  constants of its equations, and a jump in the bias moves the reels at once
                  (an input would let a tool interpolate it between communication points)
    calculated    nu1, nu2, gamma1, gamma2, b1, b2: what the gait set, read only
    start pose    heading0_rad, x0_m, y0_m: the start (Theta, nose O_0), fixed
    step_s        co-simulation's RK4 step, tunable; its start is the runtime's step for the
                  fish at its start parameters and gait (model/simulation.py swim_step)
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from werofi_cg.model import ranges, steps
from werofi_cg.model.compiled import CompiledModel

#: The model parameters the gait sets (and the gait variable that sets each).
GAIT_SET = ("nu1", "nu2", "gamma1", "gamma2", "b1", "b2")
GAIT = (
    ("frequency_hz", "Hz", "frequency", "swing frequency f: nu1 = nu2 = f"),
    ("amplitude_m", "m", "amplitude", "commanded tail-tip amplitude a (head frame): gamma_i = gamma_ref_i a / a_ref"),
    ("bias_rad", "rad", "bias", "CPG bias b: b1 = b2 = b (b > 0 turns the fish clockwise)"),
)
POSE = (
    ("heading0_rad", "rad", "start heading Theta (the fish swims toward -X_0, at Theta + pi)"),
    ("x0_m", "m", "start position of the nose O_0 (head frame origin), world x"),
    ("y0_m", "m", "start position of the nose O_0 (head frame origin), world y"),
)
OUTPUTS = (
    ("x", "m", "marker", "pos", 0, "the marker's world position x (the CSV column x)"),
    ("y", "m", "marker", "pos", 1, "the marker's world position y (the CSV column y)"),
    ("speed", "m/s", "marker", "speed", 0, "the marker's resultant speed"),
    ("heading", "rad", "state", "Theta", 0, "head angle Theta"),
    ("fin_angle", "rad", "state", "Phi", 0, "passive fin joint angle Phi (L3 relative to L2)"),
    ("tau1", "N m", "servo", "tau", 0, "reel torque of servo 1"),
    ("tau2", "N m", "servo", "tau", 1, "reel torque of servo 2"),
    ("P1", "W", "servo", "P", 0, "mechanical power of servo 1"),
    ("P2", "W", "servo", "P", 1, "mechanical power of servo 2"),
)


@dataclass(frozen=True)
class Variable:
    """One Real of the FMU; ``role`` and ``index`` say what the C reads or writes for it."""

    name: str
    causality: str  # local, output, parameter, calculatedParameter
    variability: str  # continuous, tunable, fixed
    description: str
    unit: str | None
    role: str  # state, derivative, output, param, gait, calc, pose, step
    index: int  # state, parameter, gait, pose or output index
    start: float | None = None
    minimum: float | None = None
    maximum: float | None = None
    initial: str | None = None  # exact, calculated (None: FMI's default for the combination)
    derivative: int | None = None  # 1-based ModelVariables index of the state it is the derivative of


def _unit(unit: str) -> str | None:
    return None if unit in ("-", "") else unit


def _rate(unit: str) -> str:
    """The unit of a state's time derivative: m -> m/s, m/s -> m/s2."""
    return unit[: -len("/s")] + "/s2" if unit.endswith("/s") else unit + "/s"


def _bounds(model: CompiledModel, name: str) -> tuple[float | None, float | None]:
    """What the runtime accepts: the ranges table for the CPG's rows, else the manifest's minimum."""
    row = ranges.CPG_ROWS.get(name)
    if row is not None and row != "amplitude":
        lo, hi = ranges.RANGES[row].accepted
        return max(lo, model.param_info[name].minimum), hi
    low = model.param_info[name].minimum
    return (low if math.isfinite(low) else None), None


def table(
    model: CompiledModel, start: dict[str, float], gait: tuple[float, float, float], step: float
) -> list[Variable]:
    """The FMU's variables for ``model`` with parameter starts ``start`` (all of them), the gait's and the step's."""
    state, units = model.state_names, model.manifest["state_units"]
    out = [
        Variable(s, "local", "continuous", f"state {s}", _unit(u), "state", i, initial="calculated")
        for i, (s, u) in enumerate(zip(state, units))
    ]
    out += [
        Variable(f"der({s})", "local", "continuous", f"d{s}/dt", _rate(u), "derivative", i, derivative=i + 1)
        for i, (s, u) in enumerate(zip(state, units))
    ]
    out += [
        Variable(n, "output", "continuous", d, _unit(u), "output", k) for k, (n, u, _, _, _, d) in enumerate(OUTPUTS)
    ]
    for i, name in enumerate(model.param_names):
        if name in GAIT_SET:
            continue
        info = model.param_info[name]
        lo, hi = _bounds(model, name)
        out.append(
            Variable(name, "parameter", "tunable", info.description, _unit(info.unit), "param", i, start[name], lo, hi)
        )
    for k, (name, unit, row, what) in enumerate(GAIT):
        lo, hi = ranges.RANGES[row].accepted
        out.append(Variable(name, "parameter", "tunable", what, unit, "gait", k, gait[k], lo, hi))
    for name in GAIT_SET:
        i = model.index(name)
        info = model.param_info[name]
        what = f"{info.description}: set by the gait, read only"
        out.append(
            Variable(name, "calculatedParameter", "tunable", what, _unit(info.unit), "calc", i, initial="calculated")
        )
    for k, (name, unit, what) in enumerate(POSE):
        out.append(Variable(name, "parameter", "fixed", what, unit, "pose", k, 0.0))
    out.append(
        Variable(
            "step_s",
            "parameter",
            "tunable",
            "co-simulation's RK4 step: each communication interval is split into equal steps of at most this",
            "s",
            "step",
            0,
            step,
            steps.MIN_STEP,
            steps.MAX_STEP,
        )
    )
    return out


def state_dependencies(model: CompiledModel, var: Variable) -> list[int]:
    """The state indices an output or derivative depends on (the manifest's exact sparsity)."""
    deps = model.manifest["dependencies"]
    if var.role == "derivative":
        return deps["ode"]["xdot"][var.index]
    _, _, source, key, row, _ = OUTPUTS[var.index]
    if source == "state":
        return [model.state_index(key)]
    return deps[source][key][row]
