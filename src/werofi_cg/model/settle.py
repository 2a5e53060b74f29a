"""When a swim from rest has settled: the one rule ``sweep`` and the settled speed share.

Settling (docs/model.md, What is measured: consecutive cycle means differ by < 0.1%). That
rule on the last two cycles alone is met while the speed is still drifting: measured on the
Table III model, at 1 Hz and 8.5 cm it first holds at 28 s with U 0.34% below its value at
600 s, and at 5 Hz and 9 cm at 4.4 s, 0.9% above it, at the crest of an overshoot. So a gait
counts as settled at the first cycle k (k >= MIN_CYCLES) for which the rule holds for every
pair of consecutive cycles in the second half of the swim so far, cycles ceil(k/2)..k; U is
the mean of cycle k. Cycles are whole periods 1/f of the nominal frequency f = nu_1 from the
CPG start, their means taken by ``measures.cycle_means``.

The swim is integrated in chunks, each continuing from the last state of the one before
(one C call per chunk, never a re-simulation from 0), so a fast gait stops after a few
seconds while a slow one goes on, up to ``max_duration``. The RK4 loop is deterministic per
step, so the states, and hence the settled cycle, are the same bits as one long swim of that
length, whatever the chunk length and whatever process runs the gait.
"""

from __future__ import annotations

import functools
from typing import Any

import numpy as np

from werofi_cg.model import ranges
from werofi_cg.model.compiled import CompiledModel
from werofi_cg.model.measures import SETTLE_TOL, cycle_means
from werofi_cg.model.simulation import integrate

#: Simulated seconds per C call. Only the cost of overshooting the settling cycle depends on it.
CHUNK_S = 5.0
#: At least this many whole cycles before a gait may count as settled (the start-up transient).
MIN_CYCLES = 4
#: The RK4 step of a settled gait unless told otherwise (``sweep``'s default).
DEFAULT_STEP = 1 / 300
#: Simulated time after which a gait that has not settled is given up [s] (``sweep``'s default).
DEFAULT_MAX_DURATION = 300.0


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
    if k < MIN_CYCLES or k >= len(means):
        return False
    j = np.arange((k + 1) // 2, k + 1)
    return bool(np.all(np.abs(means[j] - means[j - 1]) / np.abs(means[j]) < SETTLE_TOL))


@functools.lru_cache(maxsize=16)
def _speed_map(model: CompiledModel, n: int) -> Any:
    # One CasADi map per chunk length, reused across the chunks and gaits of a process.
    return model.function("marker").map(n)


def marker_speeds(model: CompiledModel, states: np.ndarray, p: np.ndarray) -> np.ndarray:
    """The marker's resultant speed at every row of ``states`` (n, nx), from the model's own velocities."""
    return np.asarray(_speed_map(model, states.shape[0])(states.T, p)[2]).ravel()


def integrate_until_settled(
    model: CompiledModel,
    p: np.ndarray,
    x0: np.ndarray,
    step: float = DEFAULT_STEP,
    max_duration: float = DEFAULT_MAX_DURATION,
    duration: float | None = None,
    what: str = "--max-duration",
) -> tuple[np.ndarray, np.ndarray, int | None]:
    """States and marker speeds on the step grid from t = 0, and the settled cycle (None: not settled).

    Parameters
    ----------
    model, p, x0 : the compiled model, its parameter vector and the start state (at rest).
    step : the RK4 step [s].
    max_duration : simulated time after which an unsettled gait is given up [s].
    duration : a fixed duration instead of settling (benchmarks); the cycle is then None.
    what : how a refusal of too many steps names the duration.

    Returns
    -------
    states (n + 1, nx), speeds (n + 1,) at t = step * arange(n + 1), and the settled cycle.
    """
    frequency = float(p[model.index("nu1")])
    total = duration if duration is not None else max_duration
    n_max = ranges.check_steps(total, step, what)
    chunk = max(1, round(CHUNK_S / step))
    chunks, speeds = [x0[None, :]], [marker_speeds(model, x0[None, :], p)]
    done, k = 0, None
    while done < n_max:
        n = min(chunk, n_max - done)
        traj = integrate(model, chunks[-1][-1], p, step, n)[1:]
        chunks.append(traj)
        speeds.append(marker_speeds(model, traj, p))
        done += n
        if duration is None:
            v = np.concatenate(speeds)
            k = settled_cycle(cycle_means(step * np.arange(done + 1), v, frequency))
            if k is not None:
                break
    return np.vstack(chunks), np.concatenate(speeds), k


__all__ = [
    "CHUNK_S",
    "DEFAULT_MAX_DURATION",
    "DEFAULT_STEP",
    "MIN_CYCLES",
    "holds_at",
    "integrate_until_settled",
    "marker_speeds",
    "settled_cycle",
]
