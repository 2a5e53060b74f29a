"""Bounds, start and natural scale of each identified parameter, validated by name."""

from __future__ import annotations

import math
from dataclasses import dataclass

from werofi_cg.errors import UsageError
from werofi_cg.model.compiled import CompiledModel


@dataclass(frozen=True)
class Bounds:
    lower: float
    upper: float
    start: float
    nominal: float = 0.0  # the parameter's natural size: Table III's start, or an effect's typical value

    @property
    def scale(self) -> float:
        """lambda = scale * theta. From the parameter's natural size, not from the start: a start on a
        tiny lower bound (a previous fit's) would make theta steps of O(1) meaningless."""
        if self.nominal != 0.0:
            return abs(self.nominal)
        span = self.upper - self.lower
        return span / 2 if math.isfinite(span) and span > 0 else 1.0


def free_bounds(
    model: CompiledModel,
    free: list[str],
    fix: dict[str, float],
    bounds: dict[str, tuple[float, float]],
    start: dict[str, float],
) -> dict[str, Bounds]:
    """Bounds and start of every free parameter, validated (names, start inside bounds)."""
    out = {}
    for name in free:
        info = model.param_info.get(name)
        if info is None:
            raise UsageError(f"--free {name}: unknown parameter; known: {', '.join(model.param_names)}")
        if info.group not in ("hydro", "effect"):
            raise UsageError(f"--free {name}: only hydrodynamic and effect parameters can be identified")
        lo, hi = bounds.get(name, (info.lower, info.upper))
        s = start.get(name, info.start if info.start is not None else info.default)
        if not lo < hi:
            raise UsageError(f"--bounds {name}: lower {lo:g} must be below upper {hi:g}")
        if not lo <= s <= hi:
            raise UsageError(f"--start {name}={s:g} is outside its bounds [{lo:g}, {hi:g}]")
        nominal = info.start if info.start else (info.typical or 0.0)
        out[name] = Bounds(float(lo), float(hi), float(s), float(nominal))
    for name in fix:
        if name in out:
            raise UsageError(f"--fix {name}: the parameter is also free")
    return out
