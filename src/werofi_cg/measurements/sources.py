"""An experiment's file, whatever its format, as DATA.md's columns, point tracks and a record of the reading.

``read_source`` is the one door: DATA.md's CSV (tracks.py, with the point columns of
points.py) or a tracking tool's file (tracked.py); what it made of the file is a ``Reading``
(reading.py). The experiment keys of tracking files and their value checks are here too.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from werofi_cg.measurements.errors import DataError
from werofi_cg.measurements.points import check_claims, claimed, point_columns, point_warnings, split_columns
from werofi_cg.measurements.reading import Context, PointReading, Reading, Source
from werofi_cg.measurements.tracked import read_tracking
from werofi_cg.measurements.tracking import FORMATS, sniff
from werofi_cg.measurements.tracks import read_csv


def read_source(path: Path, shown: str, merged: dict[str, Any], label: str, ctx: Context) -> Source:
    """(DATA.md columns, the span messages cite, point tracks (n, 2) by name, Reading, warnings)."""
    fmt = merged.get("format", "csv")
    if fmt != "csv":
        return read_tracking(path, shown, merged, label, ctx)
    looks = sniff(path)
    if looks not in (None, "csv"):
        said = {"hdf5": "an HDF5 file", "deeplabcut": "a DeepLabCut-style CSV", "pixels-csv": "a CSV of pixels (u, v)"}
        raise DataError(
            ctx.manifest,
            f"{label} key 'file'",
            f"{shown} is {said[looks]}, not DATA.md's CSV of metres; expected a format key "
            '("deeplabcut", "sleap", "lightning-pose" or "pixels-csv")',
        )
    for key in ("keypoint", "keypoints", "min_confidence", "individual"):
        if key in merged:
            raise DataError(
                ctx.manifest,
                f"{label} key {key!r}",
                'only for tracking files; expected a format key, e.g. "deeplabcut"',
            )
    columns, span = read_csv(path, shown, point_columns(ctx.points))
    base, tracks = split_columns(columns, ctx.points, shown)
    names = claimed(merged, tuple(tracks))
    check_claims(
        ctx.points, names, tuple(tracks), ctx.manifest, f"{label} key 'points'", "columns <point>_x, <point>_y"
    )
    tracks = {n: tracks[n] for n in names}
    warnings = point_warnings(tracks, base["x"], base["y"], shown, ctx.manifest, label)
    lost = tuple(
        PointReading(n, int(np.sum(~np.isnan(xy[:, 0]))), int(np.sum(np.isnan(xy[:, 0])))) for n, xy in tracks.items()
    )
    return base, span, tracks, Reading("csv", len(base["t"]), points=lost), warnings


def _format(value: Any, fail: Any) -> str:
    if value not in FORMATS:
        raise fail(f"expected one of {', '.join(repr(f) for f in FORMATS)}, got {value!r}")
    return value


def _name(value: Any, fail: Any) -> str:
    if not isinstance(value, str) or not value.strip() or len(value) > 200:
        raise fail(f"expected a name (a non-empty string), got {value!r}")
    return value


def _keypoints(value: Any, fail: Any) -> dict[str, str]:
    if not isinstance(value, dict) or not all(
        isinstance(k, str) and isinstance(v, str) and v for k, v in value.items()
    ):
        raise fail('expected a table of [points] names to the file\'s keypoints, e.g. { tail_tip = "tail" }')
    return dict(value)


def _point_names(value: Any, fail: Any) -> tuple[str, ...]:
    if not isinstance(value, list) or not all(isinstance(v, str) and v for v in value) or len(set(value)) < len(value):
        raise fail('expected a list of distinct [points] names, e.g. ["tail_tip"]')
    return tuple(value)


def _confidence(value: Any, fail: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not np.isfinite(value):
        raise fail(f"expected a number on the tracking tool's confidence scale, got {value!r}")
    return float(value)


#: The experiment keys of a tracked file (docs/data.md, Tracking-tool files), with their value checks.
SOURCE_PARSERS = {
    "format": _format,
    "keypoint": _name,
    "keypoints": _keypoints,
    "min_confidence": _confidence,
    "individual": _name,
    "points": _point_names,
}
SOURCE_KEYS = tuple(SOURCE_PARSERS)
