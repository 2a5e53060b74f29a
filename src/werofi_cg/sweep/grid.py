"""The sweep's grid: axes from the command line, gaits in a fixed order, checked against MODEL.md Sec. 9.

An axis is ``start:stop:n`` (n values from start to stop, both included) or a comma
list. Both must increase strictly: a reversed or empty range is almost surely a typo,
and a sorted axis is what the Fig. 7 heatmap and the Fig. 8 lines are drawn over.
The gait order (frequency outermost, then amplitude, then bias) fixes each gait's
index ``i``, which is what a resumed sweep and the rows file are keyed on.
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import product

import numpy as np

from werofi_cg import limits
from werofi_cg.errors import UsageError
from werofi_cg.model import ranges
from werofi_cg.numbers import parse_integer, parse_number

#: MODEL.md Sec. 9's operating range: 1-5 Hz in 0.5 Hz steps, the paper's Amp-1..5, straight.
DEFAULT_FREQUENCY = "1:5:9"
DEFAULT_AMPLITUDE = "0.055,0.065,0.07,0.08,0.09"
DEFAULT_BIAS = "0"
#: The ranges.RANGES row each axis is checked against.
AXES = {"frequency": "frequency", "amplitude": "amplitude", "bias": "bias"}
#: Parameters a gait sets itself; --set or a fit naming them would silently lose to the grid.
GAIT_PARAMETERS = {"nu1": "frequency", "nu2": "frequency", "gamma1": "amplitude", "gamma2": "amplitude"}
GAIT_PARAMETERS |= {"b1": "bias", "b2": "bias"}
#: More gaits than this is a typo (1e6 gaits of 300 s is days of work); WEROFI_MAX_GAITS raises it.
MAX_GAITS = limits.GAITS.default


@dataclass(frozen=True)
class Gait:
    """One point of the grid: swing frequency [Hz], tail-tip amplitude [m], CPG bias [rad]."""

    i: int
    frequency: float
    amplitude: float
    bias: float


def _number(text: str, option: str, spec: str) -> float:
    return parse_number(text, f"{option} {spec!r}: each value")


def _count(text: str, option: str, spec: str) -> int:
    n = parse_integer(text, f"{option} {spec!r}: the count n of start:stop:n")
    if n < 1:
        raise UsageError(f"{option} {spec!r}: empty range (n = {n}); expected n >= 1")
    # Before any array of n values: 1:5:99999999999999 would ask for 728 TiB.
    limits.GAITS.check(n, f"{option} {spec!r}", "on one axis alone")
    return n


def parse_axis(spec: str, option: str) -> tuple[float, ...]:
    """Values of one axis from ``start:stop:n`` or ``v1,v2,...``; strictly increasing, never empty."""
    text = str(spec).strip()
    if not text:
        raise UsageError(f"{option} '': empty; expected start:stop:n or a comma list")
    if ":" in text:
        parts = text.split(":")
        if len(parts) != 3:
            raise UsageError(f"{option} {spec!r}: expected start:stop:n, e.g. {option} 1:5:9")
        start, stop = _number(parts[0], option, spec), _number(parts[1], option, spec)
        n = _count(parts[2], option, spec)
        if n == 1 and start != stop:
            raise UsageError(f"{option} {spec!r}: n = 1 needs start = stop; use a single value instead")
        if n > 1 and not start < stop:
            raise UsageError(f"{option} {spec!r}: reversed or empty range (start {start:g} >= stop {stop:g})")
        values = tuple(float(v) for v in np.linspace(start, stop, n))
    else:
        items = text.split(",")
        limits.GAITS.check(len(items), f"{option}", "listed on one axis alone")
        if any(not item.strip() for item in items):
            raise UsageError(f"{option} {spec!r}: an empty item in the list")
        values = tuple(_number(item, option, spec) for item in items)
        if any(b <= a for a, b in zip(values, values[1:])):
            raise UsageError(f"{option} {spec!r}: the values must increase strictly")
    return values


def check_axis(name: str, values: tuple[float, ...], option: str) -> list[str]:
    """Refuse values outside MODEL.md Sec. 9's accepted range; warnings for those outside the operating range."""
    if name == "amplitude" and (bad := [v for v in values if v <= 0]):
        raise UsageError(f"{option}: the amplitude must be positive, got {bad[0]:g} m")
    found = [ranges.check(AXES[name], v, f"{option} {v:g}") for v in values]
    return [w for w in found if w]


@dataclass(frozen=True)
class Grid:
    """The axes of a sweep and its gaits, in index order."""

    frequency: tuple[float, ...]
    amplitude: tuple[float, ...]
    bias: tuple[float, ...]

    @property
    def gaits(self) -> tuple[Gait, ...]:
        combos = product(self.frequency, self.amplitude, self.bias)
        return tuple(Gait(i, f, a, b) for i, (f, a, b) in enumerate(combos))

    def __len__(self) -> int:
        return len(self.frequency) * len(self.amplitude) * len(self.bias)


def make_grid(frequency: str, amplitude: str, bias: str) -> tuple[Grid, list[str]]:
    """The grid from three axis specs, and the warnings of values outside the operating range."""
    specs = {"frequency": frequency, "amplitude": amplitude, "bias": bias}
    axes = {name: parse_axis(spec, f"--{name}") for name, spec in specs.items()}
    warnings = [w for name, values in axes.items() for w in check_axis(name, values, f"--{name}")]
    grid = Grid(**axes)
    limits.GAITS.check(len(grid), "--frequency x --amplitude x --bias", _cost(grid))
    return grid, warnings


def _cost(grid: Grid) -> str:
    """What a grid's gaits take: up to 60 tail beats each at the default RK4 step (sweep/executor.py's estimate)."""
    seconds = sum(min(300.0, 60.0 / f + 4.0) for f in grid.frequency) * len(grid.amplitude) * len(grid.bias)
    return f"(about {limits.hours(seconds * 300 * 2e-6)} of compiled work to settle them all)"


__all__ = ["DEFAULT_AMPLITUDE", "DEFAULT_BIAS", "DEFAULT_FREQUENCY", "Gait", "Grid", "make_grid", "parse_axis"]
