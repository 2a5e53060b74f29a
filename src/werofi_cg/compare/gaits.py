"""One gait of one design: swim from rest until settled, then its servos' loads, power and limits.

The swim runs in chunks until the steady speed settles (model/settle.py, the sweep's rule:
every consecutive pair of cycle means in the second half of the swim within 0.1%); the
servo measures are taken over the last whole CPG cycle (model/servo.py) on the RK4 grid,
mechanical (the inverse dynamics) and electrical (model/servo_loss.py at the loss
parameters given). A job is a small picklable value, so it runs on any executor
(sweep/executor.py: this process, forked workers, Dask); its result depends on the job alone.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from werofi_cg.model.compiled import compiled
from werofi_cg.model.layout import fish_layout
from werofi_cg.model.measures import cycle_means
from werofi_cg.model.servo import evaluate, servo_measures, window_mean
from werofi_cg.model.servo_loss import ServoLoss
from werofi_cg.model.settle import integrate_until_settled
from werofi_cg.model.simulation import experiment_params, initial_state

#: Cycles of servo traces kept for the Fig. 10 figure.
TRACE_CYCLES = 2


@dataclass(frozen=True)
class GaitJob:
    """A design at one frequency: everything its result depends on."""

    design: int  # index of the design in the comparison
    generated: str  # the design's generated folder
    frequency: float  # Hz
    amplitude: float  # the tail-tip amplitude matched [m]
    command: float  # the amplitude that sets the CPG's gamma [m]
    params: tuple[tuple[str, float], ...]  # the matched scale, the user's settings
    loss: tuple[tuple[str, float], ...]  # the servo-loss parameters, the same for every servo
    step: float = 1 / 300
    max_duration: float = 300.0


@dataclass(frozen=True)
class GaitResult:
    """The measures of one job; per-servo values are tuples in the fish's servo order."""

    job: GaitJob
    U: float  # noqa: N815 - steady mean speed of the marker [m/s]
    settled: bool
    duration: float  # simulated time to the end of the cycle U is taken from [s]
    mean_power: tuple[float, ...]  # mechanical [W]
    ptp_power: tuple[float, ...]
    mean_abs_tau: tuple[float, ...]  # [N m]
    peak_abs_tau: tuple[float, ...]
    peak_speed: tuple[float, ...]  # [rad/s]
    peak_angle: tuple[float, ...]  # [rad]
    el_mean: tuple[float, ...]  # electrical, the loss model's [W]
    el_ptp: tuple[float, ...]
    el_peak: tuple[float, ...]
    water: float  # mean power the water takes [W]
    U_cycle: float  # noqa: N815 - the marker's mean speed over the servo measures' CPG cycle [m/s]
    exceeded: tuple[str, ...]  # the servo limits exceeded, one phrase each
    trace_t: tuple[float, ...] = ()  # the last TRACE_CYCLES cycles, from their start [s]
    trace_angle: tuple[tuple[float, ...], ...] = ()  # per servo [rad]
    trace_power: tuple[tuple[float, ...], ...] = ()  # per servo, mechanical [W]
    trace_el: tuple[tuple[float, ...], ...] = ()  # per servo, electrical [W]

    @property
    def cot(self) -> float:
        """Mechanical cost of transport: the servos' total mean power over the mean speed, one CPG cycle [J/m]."""
        return sum(self.mean_power) / self.U_cycle if self.U_cycle > 0 else math.inf

    @property
    def cot_el(self) -> float:
        """Electrical cost of transport, over the same cycle [J/m]."""
        return sum(self.el_mean) / self.U_cycle if self.U_cycle > 0 else math.inf


def run_job(job: GaitJob) -> GaitResult:
    """Swim ``job``'s design at its gait from rest until it settles; its measures (module docstring)."""
    model = compiled(Path(job.generated))
    layout = fish_layout(model)
    p = experiment_params(model, job.frequency, job.command, 0.0, **dict(job.params))
    f = float(p[model.index("nu1")])
    states, speeds, k = integrate_until_settled(model, p, initial_state(model, p), job.step, job.max_duration)
    t = job.step * np.arange(len(states))
    means = cycle_means(t, speeds, f)
    settled = k is not None
    k = k if settled else len(means) - 1
    period = 1.0 / f
    # The servo measures over the last whole CPG cycle up to the end of cycle k (and two for the trace).
    end = int(round((k + 1) * period / job.step))
    start = max(0, end - int(math.ceil((TRACE_CYCLES + 0.2) * period / job.step)))
    window, tw = states[start : end + 1], t[start : end + 1]
    m = servo_measures(model, window, p, tw, f)
    out = evaluate(model, window, p)
    n_servo = len(layout.servos)
    tau, power = out["tau"].reshape(len(tw), n_servo), out["P"].reshape(len(tw), n_servo)
    angle, rate = out["A"].reshape(len(tw), n_servo), out["dA"].reshape(len(tw), n_servo)
    electrical = ServoLoss.same(n_servo, dict(job.loss)).electrical(tau, power)
    t_a, t_b = m.cycle
    inside = (tw >= t_a) & (tw <= t_b)
    el_mean = tuple(window_mean(tw, electrical[:, i], t_a, t_b) for i in range(n_servo))
    peaks = {
        "tau": np.max(np.abs(tau[inside]), axis=0),
        "speed": np.max(np.abs(rate[inside]), axis=0),
        "angle": np.max(np.abs(angle[inside]), axis=0),
        "el": np.max(electrical[inside], axis=0),
    }
    cycles = tw >= t_b - TRACE_CYCLES * (t_b - t_a) - 1e-12
    return GaitResult(
        job=job,
        U=float(means[k]),
        settled=settled,
        duration=(k + 1) * period,
        mean_power=tuple(float(v) for v in m.mean_power),
        ptp_power=tuple(float(v) for v in m.ptp_power),
        mean_abs_tau=tuple(float(v) for v in m.mean_abs_tau),
        peak_abs_tau=tuple(float(v) for v in peaks["tau"]),
        peak_speed=tuple(float(v) for v in peaks["speed"]),
        peak_angle=tuple(float(v) for v in peaks["angle"]),
        el_mean=el_mean,
        el_ptp=tuple(float(np.ptp(electrical[inside, i])) for i in range(n_servo)),
        el_peak=tuple(float(v) for v in peaks["el"]),
        water=window_mean(tw, out["P_water"], t_a, t_b),
        U_cycle=float(m.U),
        exceeded=exceeded(layout, peaks),
        trace_t=tuple(float(v) for v in tw[cycles] - tw[cycles][0]),
        trace_angle=tuple(tuple(float(v) for v in angle[cycles, i]) for i in range(n_servo)),
        trace_power=tuple(tuple(float(v) for v in power[cycles, i]) for i in range(n_servo)),
        trace_el=tuple(tuple(float(v) for v in electrical[cycles, i]) for i in range(n_servo)),
    )


def exceeded(layout, peaks: dict[str, np.ndarray]) -> tuple[str, ...]:
    """Each servo limit the peaks pass: torque, electrical power, speed and angle where the fish gives them."""
    out = []
    for i, s in enumerate(layout.servos):
        checks = [("torque", peaks["tau"][i], s.torque_limit, "N m"), ("power", peaks["el"][i], s.power_limit, "W")]
        if s.speed_limit is not None:
            checks.append(("speed", peaks["speed"][i], s.speed_limit, "rad/s"))
        if s.angle_limit is not None:
            checks.append(("angle", peaks["angle"][i], s.angle_limit, "rad"))
        out += [f"{s.name} {what} {v:.3g} > {lim:.3g} {unit}" for what, v, lim, unit in checks if v > lim]
    return tuple(out)


__all__ = ["GaitJob", "GaitResult", "run_job"]
