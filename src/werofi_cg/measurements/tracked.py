"""A tracking tool's file (tracking.py) as an experiment's track: pick, drop, time, calibrate.

In order: the individual (``individual``; a file with several is refused without it), the
marker's keypoint (``keypoint``; a file's only keypoint by default) and the points'
(``keypoints = { <point> = "<keypoint>" }``); frames where the marker is missing or below
``min_confidence`` are dropped, which leaves irregular sampling that the speed estimator
handles (estimator.py); a point's own bad frames lose only that point's sample (NaN). Frame
numbers become times t = frame / sample_rate_hz (the file's times when it has them, as a
pixels-csv may); ``t0_s`` is the CPG's start in that clock, as for a CSV. Pixels become
metres through ``[calibration]`` (calibration.py); a kept sample beyond the map's horizon is
refused, one outside the calibration's polygon is kept and counted (a warning).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from werofi_cg.measurements.errors import DataError
from werofi_cg.measurements.points import check_claims, claimed, point_warnings
from werofi_cg.measurements.reading import Context, PointReading, Reading, Source
from werofi_cg.measurements.tracking import PIXELS_MARKER, TOOL, Poses, load, require_tracking
from werofi_cg.measurements.tracks import MIN_SAMPLES


def _listed(names: tuple[str, ...]) -> str:
    shown = ", ".join(repr(n) for n in names[:12])
    return shown + (f" ... ({len(names)} in all)" if len(names) > 12 else "")


def _individual(poses: Poses, merged: dict[str, Any], shown: str, manifest: str, label: str) -> int:
    where = f"{label} key 'individual'"
    if "individual" not in merged:
        if len(poses.individuals) > 1:
            raise DataError(
                manifest,
                where,
                f"missing: {shown} holds {len(poses.individuals)} animals or tracks ({_listed(poses.individuals)}); "
                "expected individual = the fish's",
            )
        return 0
    if merged["individual"] not in poses.individuals:
        raise DataError(
            manifest, where, f"{merged['individual']!r} is not in {shown} (it has {_listed(poses.individuals)})"
        )
    return poses.individuals.index(merged["individual"])


def _keypoint(poses: Poses, name: str, shown: str, manifest: str, where: str) -> int:
    if name not in poses.keypoints:
        raise DataError(manifest, where, f"keypoint {name!r} is not in {shown} (it has {_listed(poses.keypoints)})")
    return poses.keypoints.index(name)


def _marker_keypoint(poses: Poses, merged: dict[str, Any], shown: str, manifest: str, label: str) -> int:
    where = f"{label} key 'keypoint'"
    if merged.get("format") == "pixels-csv":
        if "keypoint" in merged:
            raise DataError(manifest, where, "a pixels-csv's marker is its u, v columns; expected no keypoint key")
        return poses.keypoints.index(PIXELS_MARKER)
    if "keypoint" not in merged:
        if len(poses.keypoints) == 1:
            return 0
        raise DataError(manifest, where, f"missing; expected the marker's keypoint, one of {_listed(poses.keypoints)}")
    return _keypoint(poses, merged["keypoint"], shown, manifest, where)


def _times(poses: Poses, merged: dict[str, Any], manifest: str, label: str) -> np.ndarray:
    if poses.times is not None:
        return poses.times
    if "sample_rate_hz" not in merged:
        raise DataError(
            manifest,
            f"{label} key 'sample_rate_hz'",
            "missing (nor in [defaults]); expected the camera's frame rate: the file has frame numbers",
        )
    return poses.frames / merged["sample_rate_hz"]


def _drop(uv: np.ndarray, conf: np.ndarray, minimum: float | None) -> tuple[np.ndarray, np.ndarray]:
    """(missing, low): the frames without a position, and those below ``minimum``."""
    missing = np.any(~np.isfinite(uv), axis=1)
    low = np.zeros(len(uv), dtype=bool) if minimum is None else ~missing & ~(conf >= minimum)
    return missing, low


def _to_world(uv: np.ndarray, frames: np.ndarray, shown: str, ctx: Context, label: str) -> tuple[np.ndarray, int]:
    """Metres of the kept pixels, and how many lie outside the calibration's polygon."""
    cal = ctx.calibration
    if cal is None:
        raise DataError(
            ctx.manifest, label, f"{shown} holds pixels, and the data set has no [calibration]; expected one"
        )
    beyond = np.flatnonzero(cal.beyond_horizon(uv))
    if beyond.size:
        k = beyond[0]
        raise DataError(
            shown,
            f"frame {frames[k]:g}",
            f"pixel ({uv[k, 0]:g}, {uv[k, 1]:g}) lies beyond the horizon of [calibration]'s map: no point of the pool",
        )
    return cal.to_world(uv), int(np.sum(cal.outside(uv)))


def read_tracking(path: Path, shown: str, merged: dict[str, Any], label: str, ctx: Context) -> Source:
    """``sources.read_source`` for a tracking file (module docstring). Over 60 lines: the steps in the order above."""
    fmt, manifest = merged["format"], ctx.manifest
    if fmt != "pixels-csv":
        require_tracking(DataError(manifest, f"{label} key 'format'", f"reading {TOOL[fmt]} files needs movement"))
    poses = load(path, shown, fmt)
    ind = _individual(poses, merged, shown, manifest, label)
    marker = _marker_keypoint(poses, merged, shown, manifest, label)
    mapping = dict(merged.get("keypoints", {}))
    check_claims(ctx.points, tuple(mapping), tuple(mapping), manifest, f"{label} key 'keypoints'", "keypoint")
    names = claimed(merged, tuple(mapping))
    check_claims(ctx.points, names, tuple(mapping), manifest, f"{label} key 'points'", "keypoints entry")
    point_kp = {n: _keypoint(poses, mapping[n], shown, manifest, f"{label} key 'keypoints'") for n in names}
    t_all = _times(poses, merged, manifest, label)
    minimum = merged.get("min_confidence")
    uv_all, conf_all = poses.position[:, :, marker, ind], poses.confidence[:, marker, ind]
    if minimum is not None and np.all(np.isnan(conf_all)):
        raise DataError(
            manifest,
            f"{label} key 'min_confidence'",
            f"{shown} gives no confidence for the marker; expected no min_confidence",
        )
    missing, low = _drop(uv_all, conf_all, minimum)
    keep = ~missing & ~low
    if not keep.any():
        best = np.nanmax(conf_all) if np.any(np.isfinite(conf_all)) else float("nan")
        why = (
            f"below min_confidence = {minimum:g} (the highest is {best:.3g}: the tool's own scale?)"
            if low.any()
            else "without a position"
        )
        raise DataError(
            manifest, f"{label} key 'min_confidence'" if low.any() else label, f"every frame of {shown} is {why}"
        )
    frames = poses.frames if poses.frames is not None else np.arange(len(t_all), dtype=float)
    span = f"frames {frames[0]:g}-{frames[-1]:g}"
    if keep.sum() < MIN_SAMPLES:
        raise DataError(shown, span, f"{int(keep.sum())} frames kept; expected at least {MIN_SAMPLES}")
    xy, outside = _to_world(uv_all[keep], frames[keep], shown, ctx, label)
    tracks, readings = {}, []
    for name, kp in point_kp.items():
        p_uv, p_conf = poses.position[keep, :, kp, ind], poses.confidence[keep, kp, ind]
        p_missing, p_low = _drop(p_uv, p_conf, minimum if np.any(np.isfinite(p_conf)) else None)
        world = np.full((int(keep.sum()), 2), np.nan)
        good = ~p_missing & ~p_low
        if good.any():
            world[good] = _to_world(p_uv[good], frames[keep][good], shown, ctx, label)[0]
        tracks[name] = world
        readings.append(PointReading(name, int(good.sum()), int(p_missing.sum()), int(p_low.sum())))
    warnings = point_warnings(tracks, xy[:, 0], xy[:, 1], shown, manifest, label)
    if outside:
        warnings.append(
            f"{shown}: {outside} of {int(keep.sum())} kept samples lie outside [calibration]'s points "
            "(extrapolated by the map; add calibration points there)"
        )
    columns = {"t": t_all[keep], "x": xy[:, 0], "y": xy[:, 1]}
    reading = Reading(fmt, len(t_all), int(low.sum()), int(missing.sum()), outside, tuple(readings))
    return columns, span, tracks, reading, warnings
