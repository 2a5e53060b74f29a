"""The RK4 step from a tolerance on the marker track, and the grid states sampled at any time.

A swim is integrated with one fixed step; ``tol`` bounds how far its marker may be
from the converged track at any time of the swim (default 0.1 mm). The step comes
from one of two places:

- **Measured, by step doubling** (``measure_step``): the swim is integrated at h and
  h/2 and compared at the nodes they share; the error at h is taken as twice their
  difference, and the largest h of the ladder within ``tol`` is used. Twice, not the
  16/15 of a clean h^4: near RK4's stability limit the error here does not fall
  monotonically (``python -m bench.step_table`` measures how the estimate fares on
  every gait of its grid and on random ones). This works for any parameters and
  effects, and costs about three swims.
- **From the gait** (``table_step``): for the library model at its own physical
  parameters, a table of the step each gait needs, measured by ``python -m
  bench.step_table`` against a 1/1200 s run over a grid of frequency x amplitude x
  bias x duration. The step is the smallest of the table's cell corners around the
  gait, divided by ``SAFETY``. It costs nothing, which is what a single swim needs;
  it is used only where it was measured (a model whose dynamics at its defaults are the ones it
  was measured on, ``fingerprint.py``; gait within the grid; ``tol`` the table's) and the step is
  measured otherwise.

Near the coarse end the error stops following h^4 (a fast fin mode sits close to
RK4's stability limit; 1/25 s diverges at 2 Hz), which is why the ladder starts at
``MAX_STEP`` and why both the table and the doubling estimate are conservative.
"""

from __future__ import annotations

import functools
import json
import math
from collections.abc import Callable
from pathlib import Path

import numpy as np

from werofi_cg.errors import SimulationError

DEFAULT_TOL = 1e-4  # m of marker position, anywhere along the swim
MAX_STEP = 1 / 50  # s: the ladder's coarsest step; 1/25 s is beyond RK4's stability at 2 Hz
MIN_STEP = 1e-5  # s: below this the tolerance is refused as unreachable
SAFETY = 1.1  # the table's step is divided by this
DOUBLING_FACTOR = 2.0  # error at h <= this x |x_h - x_{h/2}| (convergence ratio >= 2; bench/step_table.py)
LADDER = (1, 2, 3, 4, 5, 6, 8, 10, 12, 16, 20, 24, 32, 40, 48, 64, 80, 96, 128, 160, 192, 256, 320, 384, 512)
TABLE_PATH = Path(__file__).with_name("step_table.json")


def base_step(dt: float | None) -> float:
    """The coarsest candidate step, so that samples ``dt`` apart fall on nodes where that is cheap.

    ``dt`` above MAX_STEP is divided into equal steps of at most MAX_STEP; below it, the largest
    multiple of ``dt`` up to MAX_STEP (every few samples on a node, the rest interpolated).
    None (irregular samples): MAX_STEP.
    """
    if dt is None or not (dt > 0 and math.isfinite(dt)):
        return MAX_STEP
    if dt >= MAX_STEP:
        return dt / math.ceil(dt / MAX_STEP - 1e-9)
    return dt * max(math.floor(MAX_STEP / dt + 1e-9), 1)


def doubling_estimate(coarse: np.ndarray, fine: np.ndarray) -> float:
    """The marker error [m] of a run at h from its positions (n, 2) and those of the same run at h/2.

    They are compared at the nodes they share (every second node of the fine run).
    """
    n = min(coarse.shape[0], (fine.shape[0] + 1) // 2)
    return DOUBLING_FACTOR * float(np.max(np.linalg.norm(coarse[:n] - fine[: 2 * n : 2], axis=1)))


def measure_step(
    markers: Callable[[float, int], np.ndarray], duration: float, tol: float, base: float = MAX_STEP
) -> float:
    """The largest step base / j (j in LADDER) whose step-doubling error estimate is within ``tol``.

    ``markers(step, n_steps)`` integrates and returns the marker positions (n_steps + 1, 2) on
    the grid, or raises SimulationError when the step diverges.
    """
    runs: dict[int, np.ndarray | None] = {}

    def run(j: int) -> np.ndarray | None:
        if j not in runs:
            step = base / j
            try:
                runs[j] = markers(step, int(math.ceil(duration / step - 1e-9)))
            except SimulationError:
                runs[j] = None
        return runs[j]

    i = 0
    while i < len(LADDER):
        j = LADDER[i]
        coarse, fine = run(j), run(2 * j)
        if coarse is not None and fine is not None:
            estimate = doubling_estimate(coarse, fine)
            if estimate <= tol:
                return base / j
            # RK4's error falls at most as h^4: a jump by that rate lands on or before the step needed.
            target = j * (estimate / tol) ** (1 / 4)
            i = max(i + 1, next((k for k, v in enumerate(LADDER) if v >= target), len(LADDER) - 1))
        else:
            i += 1
        if base / LADDER[min(i, len(LADDER) - 1)] < MIN_STEP:
            break
    raise SimulationError(
        f"no RK4 step down to {base / LADDER[-1]:.3g} s keeps the marker within {tol:g} m over "
        f"{duration:g} s: the dynamics are too fast or unstable at these parameters"
    )


@functools.cache
def _table() -> tuple[str, float, float, list[np.ndarray], np.ndarray] | None:
    """The table as (dynamics fingerprint, tol, unit, axes, steps per unit), read once; None without one."""
    try:
        t = json.loads(TABLE_PATH.read_text())
        axes = [np.asarray(t[k], dtype=float) for k in ("frequency_hz", "amplitude_m", "bias_rad", "duration_s")]
        return t["dynamics"], float(t["tol_m"]), float(t["unit_s"]), axes, np.asarray(t["steps_per_unit"], dtype=float)
    except (OSError, ValueError, KeyError, TypeError):
        return None


def table_step(
    dynamics: str, frequency: float, amplitude: float, bias: float, duration: float, tol: float
) -> float | None:
    """The tabulated step for this gait of a model with ``dynamics`` (its fingerprint), or None where the
    table does not apply (then measure)."""
    table = _table()
    if table is None or table[0] != dynamics or tol != table[1]:
        return None
    _, _, unit, axes, steps_per_unit = table
    query = (frequency, amplitude, abs(bias), max(duration, axes[3][0]))  # a shorter swim errs less: same grid
    corners = []
    for axis, value in zip(axes, query):
        if not axis[0] <= value <= axis[-1] * (1 + 1e-12):
            return None
        hi = min(int(np.searchsorted(axis, value)), axis.size - 1)
        corners.append([hi] if axis[hi] == value else [hi - 1, hi])
    worst = float(steps_per_unit[np.ix_(*corners)].max())
    if not worst < 1e8:  # a gait no step of the ladder served (stored as 1e9): measure it
        return None
    return unit / (worst * SAFETY)


def cubic_weights(tau: np.ndarray, step: float, n_steps: int) -> tuple[np.ndarray, np.ndarray]:
    """Nodes (m, 4) and weights (m, 4) of the 4-point Lagrange interpolation of grid 0..n_steps at ``tau``.

    Fourth order, as RK4 itself: sampling between nodes adds no error of its own order. Times
    before 0 take node 0 (the fish is at rest until the CPG starts); a sample on a node takes
    that node exactly. With fewer than 4 nodes the interpolation is linear.
    """
    pos = np.clip(np.asarray(tau, dtype=float) / step, 0.0, n_steps)
    k = np.floor(pos + 1e-9).astype(int)
    frac = pos - k
    frac[np.abs(frac) < 1e-9] = 0.0
    if n_steps < 3:
        k = np.minimum(k, n_steps - 1)
        frac = np.clip(pos - k, 0.0, 1.0)
        zeros = np.zeros_like(frac)
        return np.column_stack([k, k + 1, k + 1, k + 1]), np.column_stack([1 - frac, frac, zeros, zeros])
    start = np.clip(k - 1, 0, n_steps - 3)
    nodes = start[:, None] + np.arange(4)
    x = pos - start  # position relative to the first node, in steps
    x1, x2, x3 = x - 1, x - 2, x - 3
    w = np.column_stack([-x1 * x2 * x3 / 6, x * x2 * x3 / 2, -x * x1 * x3 / 2, x * x1 * x2 / 6])
    on_node = frac == 0.0
    if on_node.any():
        w[on_node] = (nodes[on_node] == k[on_node, None]).astype(float)
    return nodes, w


def interpolate(states: np.ndarray, tau: np.ndarray, step: float) -> np.ndarray:
    """Rows of ``states`` (grid 0..n) at times ``tau``, by ``cubic_weights``."""
    nodes, w = cubic_weights(tau, step, states.shape[0] - 1)
    return np.einsum("mk,mkj->mj", w, states[nodes])
