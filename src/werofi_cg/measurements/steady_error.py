"""How far a model is from a steady table: its error, its noise floor and its leave-one-out error.

Notation: rows i = 1..n of steady-gait tables, measured speed U_i with standard uncertainty
s_i (``speed_sd_mps``), the model's settled speed M_i.

    row error       e_i   = 100 (M_i - U_i) / U_i                                  [%, signed]
    table error     E     = (1/n) sum_i |e_i|                                      [%]
    noise floor     F     = (1/n) sum_i 100 sqrt(2/pi) s_i / U_i                   [%]
    leave-one-out   E_loo = (1/n) sum_i 100 |M_i^(-i) - U_i| / U_i,  M^(-i) fitted without row i

F is E of a right model (M_i the true speeds) on rows with normal errors of sd s_i, since
E|x| = sqrt(2/pi) s for x ~ N(0, s^2) (to O((s/U)^2): the U_i dividing it are measured
too, and at s = 5% of U the expectation is 0.5% above F): the least error any model can honestly leave, as the
tracks' noise floor is. A model fitted to the same rows leaves less than F in-sample (it fits
part of the noise: for a model linear in its p free parameters, equal s_i, at most
F sqrt((n - p)/n)), and its E_loo more (at least F sqrt(n/(n - p))); so with few rows E is
compared with F only as a check, and decisions use E_loo. A row with a small error but
a large s_i contributes a large floor: the floor says how well the table can be fitted at all.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

#: E|x| / sd for a normal error x.
MEAN_ABS_NORMAL = math.sqrt(2.0 / math.pi)


def _speeds(measured: Sequence[float] | np.ndarray, name: str = "measured") -> np.ndarray:
    u = np.asarray(measured, dtype=float).ravel()
    if u.size == 0 or not np.all(np.isfinite(u)) or np.any(u <= 0):
        raise ValueError(f"{name} speeds must be finite numbers > 0 (at least one), got {u!r}")
    return u


def _pair(measured: Sequence[float] | np.ndarray, other: Sequence[float] | np.ndarray, name: str) -> tuple:
    u = _speeds(measured)
    v = np.asarray(other, dtype=float).ravel()
    if v.shape != u.shape:
        raise ValueError(f"{name} has {v.size} values for {u.size} rows")
    return u, v


def row_errors(measured: Sequence[float] | np.ndarray, modelled: Sequence[float] | np.ndarray) -> np.ndarray:
    """e_i = 100 (M_i - U_i) / U_i [%]: positive where the model swims faster than measured."""
    u, m = _pair(measured, modelled, "modelled")
    return 100.0 * (m - u) / u


def table_error(measured: Sequence[float] | np.ndarray, modelled: Sequence[float] | np.ndarray) -> float:
    """E = mean |M_i - U_i| / U_i [%] (NaN when a modelled speed is NaN: a swim that failed)."""
    return float(np.mean(np.abs(row_errors(measured, modelled))))


def noise_floor(measured: Sequence[float] | np.ndarray, sd: Sequence[float] | np.ndarray) -> float:
    """F = mean sqrt(2/pi) s_i / U_i [%]: the table error a right model would leave (module docstring)."""
    u, s = _pair(measured, sd, "sd")
    if not np.all(np.isfinite(s)) or np.any(s <= 0):
        raise ValueError(f"standard uncertainties must be finite numbers > 0, got {s!r}")
    return float(100.0 * MEAN_ABS_NORMAL * np.mean(s / u))


@dataclass(frozen=True)
class LeaveOneOut:
    """Each row's speed predicted by a fit to the others, and their table error.

    Attributes
    ----------
    predicted : (n,) M_i^(-i) [m/s].
    errors : (n,) signed row errors of the predictions [%].
    error : E_loo [%].
    """

    predicted: np.ndarray
    errors: np.ndarray
    error: float


def leave_one_out(
    measured: Sequence[float] | np.ndarray, predict_held_out: Callable[[tuple[int, ...], int], float]
) -> LeaveOneOut:
    """E_loo of a fit: ``predict_held_out(kept, i)`` fits to rows ``kept`` and returns row i's speed.

    With nothing to fit, the prediction ignores ``kept`` and E_loo is E. A fit that fails for
    one held-out row returns NaN there, and E_loo is then NaN: it cannot be judged.
    """
    u = _speeds(measured)
    n = u.size
    if n < 2:
        raise ValueError("leave-one-out needs at least 2 rows")
    predicted = np.array(
        [float(predict_held_out(tuple(j for j in range(n) if j != i), i)) for i in range(n)], dtype=float
    )
    errors = row_errors(u, predicted)
    return LeaveOneOut(predicted, errors, float(np.mean(np.abs(errors))))


def improves_beyond_floor(loo_before: float, loo_after: float, floor: float) -> bool:
    """Whether a change lowers the leave-one-out error by more than the table's noise floor.

    The stop rule of a forward selection on steady tables: with one sample per row an
    information criterion cannot decide, and a drop smaller than the floor is within what
    the rows' own uncertainty moves.
    """
    return bool(loo_before - loo_after > floor)


__all__ = [
    "MEAN_ABS_NORMAL",
    "LeaveOneOut",
    "improves_beyond_floor",
    "leave_one_out",
    "noise_floor",
    "row_errors",
    "table_error",
]
