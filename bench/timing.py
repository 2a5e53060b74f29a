"""Timing helpers: repeated time.perf_counter measurements and their summary."""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable
from dataclasses import dataclass


@dataclass(frozen=True)
class Sample:
    """Seconds per call, one entry per repeat (each repeat averages ``number`` calls)."""

    seconds: list[float]
    number: int

    @property
    def median(self) -> float:
        return statistics.median(self.seconds)

    @property
    def min(self) -> float:
        return min(self.seconds)

    def as_dict(self) -> dict[str, object]:
        return {
            "median_s": self.median,
            "min_s": self.min,
            "repeats": len(self.seconds),
            "calls_per_repeat": self.number,
            "samples_s": self.seconds,
        }


def measure(fn: Callable[[], object], number: int = 1, repeats: int = 7, warmup: int = 1) -> Sample:
    """Time ``number`` calls of ``fn`` per repeat; warm-up calls first so caches and lazy loads are not timed."""
    for _ in range(warmup):
        fn()
    out = []
    for _ in range(repeats):
        start = time.perf_counter()
        for _ in range(number):
            fn()
        out.append((time.perf_counter() - start) / number)
    return Sample(out, number)


def from_seconds(seconds: list[float], number: int = 1) -> Sample:
    return Sample(list(seconds), number)


def fmt_time(seconds: float) -> str:
    """A duration with a unit that keeps 3 significant digits readable."""
    for unit, scale in (("s", 1.0), ("ms", 1e-3), ("us", 1e-6)):
        if abs(seconds) >= scale:
            return f"{seconds / scale:.3g} {unit}"
    return f"{seconds / 1e-9:.3g} ns"


def fmt_ratio(ratio: float) -> str:
    return f"{ratio:,.0f}x" if ratio >= 100 else f"{ratio:.3g}x"
