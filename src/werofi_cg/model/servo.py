"""Servo torque and power along a simulated swim (MODEL.md Sec. 6, the paper's Sec. V).

The generated ``servo(x, p)`` is the wires' inverse dynamics: with beta as two more
coordinates of the same Lagrangian (spine energy 1/2 (EI_i / lh_i) beta_i^2, the
fin spring depending on beta_2) it returns what the wires must supply along the
state, the reel torques tau_D1 = k1 (Q_beta1 - Q_beta2), tau_D2 = k2 Q_beta2 and
the servo powers P_i = tau_Di dA_i/dt. This is mechanical power at the reel: a
real servo draws more (electrical losses), which is what the paper measured.

The measures are taken over the last whole *CPG* cycle of the states given: the
coupled oscillators do not run at exactly the commanded nu (at 1 Hz, 8.5 cm about
0.8% faster), so a window of 1/nu would cut the power's oscillation off-cycle and
bias the mean. The cycle is found from the unwrapped phase xi_1, which advances by
exactly 2 pi per tail beat.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from werofi_cg.errors import UsageError
from werofi_cg.model.chunks import over_states
from werofi_cg.model.compiled import CompiledModel


@dataclass(frozen=True)
class ServoMeasures:
    """Per-sample servo quantities and their measures over one steady cycle.

    Arrays are (n, 2) per servo (``P_water`` is (n,)); the scalars per servo are
    tuples (servo 1, servo 2). ``cot`` is (P1 + P2) / U in J/m, U the marker's mean
    speed over the same cycle.
    """

    t: np.ndarray
    tau: np.ndarray  # reel torques tau_D1, tau_D2 [N m]
    P: np.ndarray  # noqa: N815 - the paper's symbol; mechanical servo power [W]
    A: np.ndarray  # noqa: N815 - reel angles [rad]
    P_water: np.ndarray  # noqa: N815 - power the water (and every effect) takes [W]
    cycle: tuple[float, float]  # the steady cycle [t_a, t_b] the measures are taken over
    mean_power: tuple[float, float]  # [W]
    ptp_power: tuple[float, float]  # max - min over the cycle [W]
    mean_abs_tau: tuple[float, float]  # [N m]
    U: float  # noqa: N815 - mean marker speed over the cycle [m/s]
    cot: float  # (P1 + P2) / U [J/m]

    @property
    def total_power(self) -> float:
        """P1 + P2 averaged over the cycle [W]."""
        return self.mean_power[0] + self.mean_power[1]


def evaluate(model: CompiledModel, states: np.ndarray, p: np.ndarray) -> dict[str, np.ndarray]:
    """The servo function's outputs (Q_beta, tau, P, A, dA, P_water) at every state (n, 14), n rows each.

    One C loop per chunk of states (the generated ``servo_map<n>``): nothing is
    evaluated in Python per sample.
    """
    return over_states(model, "servo", states, p)


def last_cycle(t: np.ndarray, xi1: np.ndarray) -> tuple[float, float]:
    """[t_a, t_b]: the last whole CPG cycle, where the phase xi_1 has advanced by exactly 2 pi.

    t_b is the last sample; t_a where xi_1 was 2 pi lower (linear interpolation of the
    monotonic phase between samples). Raises ValueError when the states span less.
    """
    if xi1[-1] - xi1[0] < 2 * math.pi:  # a UsageError (a ValueError): a run too short is the user's to lengthen
        raise UsageError(
            f"the run spans {(xi1[-1] - xi1[0]) / (2 * math.pi):.3g} CPG cycles, less than one whole CPG cycle, "
            "which the servo measures need: raise the duration"
        )
    if np.any(np.diff(xi1) <= 0):
        raise ValueError("the CPG phase xi_1 does not advance monotonically")
    return float(np.interp(xi1[-1] - 2 * math.pi, xi1, t)), float(t[-1])


def window_mean(t: np.ndarray, y: np.ndarray, t_a: float, t_b: float) -> float:
    """Mean of y over [t_a, t_b] by the trapezoid rule on the samples, the window's ends interpolated."""
    inside = (t > t_a) & (t < t_b)
    tw = np.concatenate([[t_a], t[inside], [t_b]])
    yw = np.concatenate([[np.interp(t_a, t, y)], y[inside], [np.interp(t_b, t, y)]])
    return float(np.sum(np.diff(tw) * (yw[1:] + yw[:-1]) / 2) / (t_b - t_a))


def servo_measures(
    model: CompiledModel, states: np.ndarray, p: np.ndarray, t: np.ndarray, frequency: float
) -> ServoMeasures:
    """Torques, powers and reel angles along ``states`` (n, 14) at times ``t``, and their steady-cycle measures.

    ``frequency`` is the commanded swing frequency nu [Hz]; the cycle itself is the
    last whole CPG cycle of the states (see the module docstring), which it must be
    close to (within 10%). Pass states of a settled swim that end in steady swimming;
    PTP (max - min, the paper's Sec. V) is over the samples given, so sample finely
    enough (the paper sensed at 50 Hz).
    """
    t = np.asarray(t, dtype=float)
    states = np.asarray(states, dtype=float)
    if states.shape[0] != t.shape[0] or states.shape[0] < 3:
        raise ValueError(f"need at least 3 states matching t; got {states.shape[0]} states and {t.shape[0]} times")
    values = evaluate(model, states, p)
    t_a, t_b = last_cycle(t, states[:, model.state_index("xi1")])
    # The marker only over the cycle and the sample before it (that is all U needs).
    near = slice(max(int(np.searchsorted(t, t_a)) - 1, 0), len(t))
    speed = over_states(model, "marker", states[near], p)["speed"]
    if abs((t_b - t_a) * frequency - 1) > 0.1:
        raise ValueError(f"the CPG cycle {t_b - t_a:.4g} s is far from 1/frequency = {1 / frequency:.4g} s")
    inside = (t >= t_a) & (t <= t_b)
    power, tau = values["P"], values["tau"]
    mean = tuple(window_mean(t, power[:, i], t_a, t_b) for i in range(2))
    ptp = tuple(float(power[inside, i].max() - power[inside, i].min()) for i in range(2))
    mean_tau = tuple(window_mean(t, np.abs(tau[:, i]), t_a, t_b) for i in range(2))
    speed = window_mean(t[near], speed, t_a, t_b)
    return ServoMeasures(
        t=t,
        tau=tau,
        P=power,
        A=values["A"],
        P_water=values["P_water"],
        cycle=(t_a, t_b),
        mean_power=mean,
        ptp_power=ptp,
        mean_abs_tau=mean_tau,
        U=speed,
        cot=(mean[0] + mean[1]) / speed if speed > 0 else math.inf,
    )
