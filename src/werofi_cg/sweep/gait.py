"""One gait of a sweep: swim from rest until the steady speed settles, and measure it.

The swim is integrated in chunks, each continuing from the last state of the one
before (one C call per chunk, never a re-simulation from 0), so a fast gait stops
after a few seconds while a slow one goes on, up to ``max_duration``. The RK4 loop is
deterministic per step, so the states, and hence every number of the row, are the same
bits as one long ``simulate`` of that length and whatever process runs the gait.

Settling (MODEL.md Sec. 5: consecutive cycle means differ by < 0.1%). That rule on the
last two cycles alone is met while the speed is still drifting: measured on the Table III
model, at 1 Hz and 8.5 cm it first holds at 28 s with U 0.34% below its value at 600 s,
and at 5 Hz and 9 cm at 4.4 s, 0.9% above it, at the crest of an overshoot. So a gait
counts as settled at the first cycle k (k >= MIN_CYCLES) for which the rule holds for
every pair of consecutive cycles in the second half of the swim so far, cycles
ceil(k/2)..k; U is the mean of cycle k. The stopping cycle depends on the gait only,
never on the chunk length. A gait that never settles keeps its last whole cycle's mean,
marked ``settled = False``.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from werofi_cg.model import ranges, servo
from werofi_cg.model.compiled import CompiledModel, compiled
from werofi_cg.model.measures import SETTLE_TOL, cycle_means, radius_over_cycle
from werofi_cg.model.simulation import experiment_params, initial_state, integrate
from werofi_cg.sweep.grid import Gait

#: Simulated seconds per C call. Only the cost of overshooting the settling cycle depends on it.
CHUNK_S = 5.0
#: At least this many whole cycles before a gait may count as settled (the start-up transient).
MIN_CYCLES = 4
#: The servo columns (werofi_cg.model.servo): mean power and peak-to-peak power per servo, and COT.
SERVO_COLUMNS = ("P1", "P2", "PTP1", "PTP2", "COT")


@dataclass(frozen=True)
class GaitSettings:
    """Everything besides the gait that determines a row; picklable, sent to every worker."""

    params: tuple[tuple[str, float], ...] = ()  # overrides by name: the fit's, then --set
    step: float = 1 / 300
    max_duration: float = 300.0
    duration: float | None = None  # a fixed duration instead of settling (benchmarks)
    model_hash: str | None = None  # the C the rows were computed with (generated/manifest.json)
    generated: str | None = None  # the model's generated folder when not the library's (--effects)


@dataclass(frozen=True)
class Row:
    """The measures of one gait (the rows file's columns, see rows.py)."""

    i: int
    f: float
    a: float
    b: float
    U: float  # noqa: N815 - the paper's symbol
    settled: bool
    Sw: float  # noqa: N815
    turning_radius: float  # m; inf for a straight gait (b = 0)
    P1: float = math.nan  # noqa: N815
    P2: float = math.nan  # noqa: N815
    PTP1: float = math.nan  # noqa: N815
    PTP2: float = math.nan  # noqa: N815
    COT: float = math.nan  # noqa: N815
    duration: float = math.nan  # simulated time up to the end of the cycle U is taken from [s]
    change: float = math.nan  # relative change between that cycle's mean and the one before
    extra: dict[str, Any] = field(default_factory=dict, compare=False, repr=False)


def check_model(settings: GaitSettings, model: CompiledModel) -> None:
    """Refuse to compute rows with another C than the sweep started with (a stale remote worker)."""
    have = model.manifest.get("c_sha256")
    if settings.model_hash is not None and have != settings.model_hash:
        raise RuntimeError(f"this worker's model (c_sha256 {have}) is not the sweep's ({settings.model_hash})")


@functools.lru_cache(maxsize=16)
def _speed_map(model: CompiledModel, n: int) -> Any:
    # One CasADi map per chunk length, reused across the chunks and gaits of a process.
    return model.function("marker").map(n)


def _speeds(model: CompiledModel, states: np.ndarray, p: np.ndarray) -> np.ndarray:
    return np.asarray(_speed_map(model, states.shape[0])(states.T, p)[2]).ravel()


def settled_cycle(means: np.ndarray) -> int | None:
    """The first cycle k >= MIN_CYCLES whose consecutive-mean changes stay < 0.1% over cycles ceil(k/2)..k."""
    if len(means) <= MIN_CYCLES:
        return None
    change = np.abs(np.diff(means)) / np.maximum(np.abs(means[1:]), 1e-300)
    index = np.arange(len(means))
    bad = np.concatenate([[True], ~(change < SETTLE_TOL)])  # cycle 0 has no predecessor
    last_bad = np.maximum.accumulate(np.where(bad, index, 0))
    ok = (index >= MIN_CYCLES) & (last_bad < (index + 1) // 2)
    return int(np.argmax(ok)) if ok.any() else None


def holds_at(means: np.ndarray, k: int) -> bool:
    """Whether the settling rule holds at cycle k (for a fixed-duration swim: at its last cycle)."""
    if k < MIN_CYCLES:
        return False
    j = np.arange((k + 1) // 2, k + 1)
    return bool(np.all(np.abs(means[j] - means[j - 1]) / np.abs(means[j]) < SETTLE_TOL))


def servo_columns(model: CompiledModel, states: np.ndarray, p: np.ndarray, t: np.ndarray, frequency: float) -> dict:
    """Per-servo mean power, peak-to-peak power [W] and COT [J/m] over the steady cycles ``states`` (at ``t``).

    werofi_cg.model.servo takes them over the last whole CPG cycle of the states given
    (MODEL.md Sec. 6), here the cycle U is taken from, on the RK4 grid (PTP on the step
    grid is the true max - min; the paper's sensors sampled at 50 Hz). NaN when the
    model has no servo function (a model generated before it, e.g. an --effects folder).
    """
    try:
        m = servo.servo_measures(model, states, p, t, frequency)
    except ValueError:
        return dict.fromkeys(SERVO_COLUMNS, math.nan)
    values = (*m.mean_power, *m.ptp_power, m.cot)
    return dict(zip(SERVO_COLUMNS, (float(v) for v in values)))


def _integrate_until_settled(
    model: CompiledModel, p: np.ndarray, x0: np.ndarray, settings: GaitSettings, frequency: float
) -> tuple[np.ndarray, np.ndarray, int | None]:
    """States and marker speeds on the step grid from t = 0, and the settled cycle (None: not settled)."""
    step = settings.step
    total = settings.duration if settings.duration is not None else settings.max_duration
    n_max = ranges.check_steps(total, step, "--max-duration")
    chunk = max(1, round(CHUNK_S / step))
    chunks, speeds = [x0[None, :]], [_speeds(model, x0[None, :], p)]
    done, k = 0, None
    while done < n_max:
        n = min(chunk, n_max - done)
        traj = integrate(model, chunks[-1][-1], p, step, n)[1:]
        chunks.append(traj)
        speeds.append(_speeds(model, traj, p))
        done += n
        if settings.duration is None:
            v = np.concatenate(speeds)
            k = settled_cycle(cycle_means(step * np.arange(done + 1), v, frequency))
            if k is not None:
                break
    return np.vstack(chunks), np.concatenate(speeds), k


def run_gait(gait: Gait, settings: GaitSettings, model: CompiledModel | None = None) -> Row:
    """Swim ``gait`` from rest (MODEL.md Sec. 2) until it settles or the time is up; its row."""
    model = model or compiled()
    p = experiment_params(model, gait.frequency, gait.amplitude, gait.bias, **dict(settings.params))
    x0 = initial_state(model, p)
    f = float(p[model.index("nu1")])
    states, v, k = _integrate_until_settled(model, p, x0, settings, f)
    t = settings.step * np.arange(len(v))
    means = cycle_means(t, v, f)
    if len(means) == 0:
        return Row(gait.i, gait.frequency, gait.amplitude, gait.bias, math.nan, False, math.nan, math.nan)
    settled = k is not None
    if k is None:
        k = len(means) - 1
        settled = settings.duration is not None and holds_at(means, k)
    u = float(means[k])
    change = float(abs(means[k] - means[k - 1]) / abs(means[k])) if k >= 1 else math.inf
    period = 1.0 / f
    theta = states[:, model.state_index("Theta")]
    radius = radius_over_cycle(t, theta, u, k * period, period) if gait.bias != 0 else math.inf
    steady = (t >= (k - 1) * period - 1e-12) & (t <= (k + 1) * period + 1e-12) if k >= 1 else t >= 0
    servo = servo_columns(model, states[steady], p, t[steady], f)
    return Row(
        gait.i,
        gait.frequency,
        gait.amplitude,
        gait.bias,
        u,
        bool(settled),
        u / (f * model.body_length),
        radius,
        **servo,
        duration=(k + 1) * period,
        change=change,
    )


__all__ = ["GaitSettings", "Row", "run_gait", "settled_cycle"]
