"""What the reader made of one experiment's file, and what every experiment's reading shares.

``Reading`` is what ``python -m werofi_cg.dataset check`` reports: how many frames the file
had and why any were dropped; ``Context`` carries the manifest, ``[points]`` and
``[calibration]`` to each reader (sources.py for DATA.md's CSV, tracked.py for tracking files).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from werofi_cg.measurements.calibration import Calibration
from werofi_cg.model.points import BodyPoint


@dataclass(frozen=True)
class PointReading:
    """One extra point of one run: frames kept, lost in the file, dropped below ``min_confidence``."""

    name: str
    kept: int
    lost: int
    low_confidence: int = 0


@dataclass(frozen=True)
class Reading:
    """What the reader made of one experiment's file (its marker; ``points`` for the others).

    ``frames``: rows or frames in the file; ``dropped_confidence``: the marker below
    ``min_confidence``; ``dropped_missing``: the marker not found (no position); ``beyond``: of
    the kept samples, those outside the calibration's polygon (extrapolated, warned).
    """

    format: str
    frames: int
    dropped_confidence: int = 0
    dropped_missing: int = 0
    outside_calibration: int = 0
    points: tuple[PointReading, ...] = ()

    @property
    def kept(self) -> int:
        return self.frames - self.dropped_confidence - self.dropped_missing


@dataclass(frozen=True)
class Context:
    """What every experiment's reading shares: the manifest, [points] and [calibration]."""

    manifest: str
    points: dict[str, BodyPoint]
    calibration: Calibration | None


Source = tuple[dict[str, np.ndarray], str, dict[str, np.ndarray], Reading, list[str]]
