"""One rule for "the error is above (or below) the noise floor", for every page and summary.

Before this module the failure analysis used an absolute 0.25 percentage points and the
refits a relative 5% of the floor, so one page could say both "misses something" and "at
its floor". Both parts are kept, joined into one tolerance:

    tolerance = max(ABSOLUTE_POINTS, RELATIVE * floor)     [percentage points]

- ABSOLUTE_POINTS: errors are read to two decimals; a quarter of a point is the smallest
  difference a reader would act on, and it keeps a small floor (fast runs, fine cameras)
  from calling hundredths of a point an effect.
- RELATIVE: the floor is an estimate (from the tracks' 4th differences, MODEL.md Sec. 5)
  whose uncertainty grows with it; on a 13% floor a quarter of a point is within it.
"""

from __future__ import annotations

ABSOLUTE_POINTS = 0.25  # percentage points
RELATIVE = 0.05  # of the floor


def tolerance_points(floor_percent: float) -> float:
    """How far [percentage points] an error may lie from ``floor_percent`` and still be at the floor."""
    return max(ABSOLUTE_POINTS, RELATIVE * float(floor_percent))


def above_floor(error_percent: float, floor_percent: float) -> bool:
    """True when the error exceeds the noise floor by more than ``tolerance_points(floor)``.

    The rule: error - floor > max(0.25 points, 5% of the floor). Above it the model misses
    something; a diagnosis then asks a named effect to remove at least half of that excess.
    """
    return float(error_percent) - float(floor_percent) > tolerance_points(floor_percent)


def below_floor(error_percent: float, floor_percent: float) -> bool:
    """True when the error lies below the floor by more than ``tolerance_points(floor)`` (the same rule)."""
    return float(floor_percent) - float(error_percent) > tolerance_points(floor_percent)


__all__ = ["ABSOLUTE_POINTS", "RELATIVE", "above_floor", "below_floor", "tolerance_points"]
