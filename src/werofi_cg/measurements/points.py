"""The ``[points]`` table and the point columns of a track (docs/data.md, more than one tracked point).

A body point is tracked beside the marker and rigid on a link: the head (link 0) or the fin
(link 3) of WE-Rofi, at coordinates in that link's frame [m] (X from the link's start joint
toward the tail); the tail tip is ``{ link = 3, at = [0.1355, 0.0] }``. Which links are rigid
comes from the generated model (manifest ``frames.rigid``): a point on an arc's chord (links
1, 2) would slide along the bending arc, so it is refused.

In DATA.md's CSV a point ``P`` is the columns ``P_x, P_y`` [m, world]; an empty cell is a frame
where it was lost. An experiment claims the points of its ``points`` key (or [defaults]'),
and without one those it has columns (or ``keypoints``) for; a claimed point without them is
refused, and so are columns of a point ``[points]`` does not declare.
"""

from __future__ import annotations

import functools
import math
import re
from collections.abc import Mapping
from typing import Any

import numpy as np

from werofi_cg.measurements.errors import DataError
from werofi_cg.model import build
from werofi_cg.model.points import BodyPoint

#: A point's name becomes column names (``<name>_x``): letters, digits and _, starting with a letter.
NAME = re.compile(r"[A-Za-z][A-Za-z0-9_]{0,39}")
POINT_KEYS = ("link", "at")
#: Farther than this from its link's start joint a "point on the link" is in other units.
MAX_OFFSET_M = 0.5
#: A point farther than this from the marker (a median over the track) is another animal's, or a slip.
MAX_APART_M = 1.0


@functools.cache
def _links() -> tuple[tuple[dict[str, Any], ...], tuple[int, ...]]:
    """The chain's links and the rigid ones, from generated/manifest.json (no compiled library needed)."""
    man = build.manifest()
    rigid = tuple(man.get("frames", {}).get("rigid", ()))
    return tuple(man["chain"]["links"]), rigid


def point_columns(points: Mapping[str, BodyPoint]) -> tuple[str, ...]:
    """The CSV columns of ``points``: ``<name>_x, <name>_y`` each."""
    return tuple(f"{name}_{c}" for name in points for c in ("x", "y"))


def _link(value: Any, fail: Any) -> int:
    links, rigid = _links()
    if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value < len(links):
        raise fail(f"expected a link number 0-{len(links) - 1}, got {value!r}")
    if value not in rigid:
        allowed = " or ".join(f"{i} ({links[i]['name']})" for i in rigid)
        raise fail(
            f"link {value} ({links[value]['name']}) bends (the chord of an arc): a point on it is not rigid; "
            f"expected a point on link {allowed}"
        )
    return value


def _at(value: Any, fail: Any) -> tuple[float, float]:
    def ok(v: Any) -> bool:
        return isinstance(v, int | float) and not isinstance(v, bool) and abs(v) < 1e12 and math.isfinite(v)

    if not (isinstance(value, list) and len(value) == 2 and all(map(ok, value))):
        raise fail(f"expected [x, y], the point in its link's frame [m], got {value!r}")
    at = (float(value[0]), float(value[1]))
    if math.hypot(*at) > MAX_OFFSET_M:
        raise fail(f"[{at[0]:g}, {at[1]:g}] is over {MAX_OFFSET_M:g} m from the link's start; expected metres")
    return at


def parse_points(raw: Any, manifest: str) -> tuple[dict[str, BodyPoint], list[str]]:
    """The ``[points]`` table as BodyPoints by name, and warnings (a point outside its link's outline)."""
    if raw is None:
        return {}, []
    if not isinstance(raw, dict):
        raise DataError(manifest, "key 'points'", "expected a [points] table: name = { link = 3, at = [x, y] }")
    links, _ = _links()
    points, warnings = {}, []
    for name, entry in raw.items():
        where = f"[points] key {name!r}"
        if not NAME.fullmatch(name):
            raise DataError(manifest, where, "expected a name of letters, digits and _ (its columns are <name>_x, _y)")
        if not isinstance(entry, dict):
            raise DataError(manifest, where, "expected { link = 0 or 3, at = [x, y] }")
        for key in entry:
            if key not in POINT_KEYS:
                raise DataError(manifest, f"{where} key {key!r}", "unknown key; expected link and at")
        for key in POINT_KEYS:
            if key not in entry:
                raise DataError(manifest, f"{where}", f"missing {key!r}; expected {{ link = 0 or 3, at = [x, y] }}")
        link = _link(entry["link"], lambda m, w=f"{where} key 'link'": DataError(manifest, w, m))
        at = _at(entry["at"], lambda m, w=f"{where} key 'at'": DataError(manifest, w, m))
        length, width = float(links[link]["length"]), float(links[link]["width"])
        if not (-1e-9 <= at[0] <= length + 1e-9 and abs(at[1]) <= width / 2 + 1e-9):
            warnings.append(
                f"{manifest} {where}: [{at[0]:g}, {at[1]:g}] m lies outside link {link} ({length:g} x {width:g} m, "
                "x from its start toward the tail): in metres, in that link's frame?"
            )
        points[name] = BodyPoint(name, link, at)
    return points, warnings


def claimed(merged: Mapping[str, Any], found: tuple[str, ...]) -> tuple[str, ...]:
    """The points an experiment claims: its ``points`` key, else those its file has (``found``)."""
    return tuple(merged["points"]) if "points" in merged else found


def check_claims(
    points: Mapping[str, BodyPoint], names: tuple[str, ...], found: tuple[str, ...], manifest: str, where: str, how: str
) -> None:
    """Refuse a claimed point [points] lacks, or one the file has no ``how`` (columns, keypoint) for."""
    for name in names:
        if name not in points:
            declared = ", ".join(points) or "none"
            raise DataError(manifest, where, f"point {name!r} is not in [points] (declared: {declared})")
        if name not in found:
            raise DataError(manifest, where, f"point {name!r} is claimed, but the file has no {how} for it")


def split_columns(
    columns: dict[str, np.ndarray], points: Mapping[str, BodyPoint], shown: str
) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """DATA.md's columns without the point columns, and each point's (n, 2) track (NaN where lost)."""
    base = {k: v for k, v in columns.items() if k not in point_columns(points)}
    tracks = {}
    for name in points:
        have = [f"{name}_{c}" in columns for c in ("x", "y")]
        if not any(have):
            continue
        if not all(have):
            given, other = (f"{name}_x", f"{name}_y") if have[0] else (f"{name}_y", f"{name}_x")
            raise DataError(shown, "header", f"column {given!r} without {other!r}; expected both or neither")
        xy = np.column_stack([columns[f"{name}_x"], columns[f"{name}_y"]])
        odd = np.flatnonzero(np.isnan(xy[:, 0]) != np.isnan(xy[:, 1]))
        if odd.size:
            raise DataError(
                shown,
                f"data row {odd[0] + 1}",
                f"one of {name}_x, {name}_y is empty; expected both empty (the point lost) or both numbers",
            )
        tracks[name] = xy
    return base, tracks


def point_warnings(
    tracks: Mapping[str, np.ndarray], x: np.ndarray, y: np.ndarray, shown: str, manifest: str, where: str
) -> list[str]:
    """Refuse a claimed point never seen; warn for a point mostly lost or far from the marker."""
    warnings = []
    for name, xy in tracks.items():
        seen = ~np.isnan(xy[:, 0])
        if not seen.any():
            raise DataError(manifest, where, f"point {name!r} is lost in every kept frame of {shown}")
        if seen.mean() < 0.5:
            warnings.append(f"{shown}: point {name!r} is lost in {100 * (1 - seen.mean()):.0f}% of the kept frames")
        apart = float(np.median(np.hypot(xy[seen, 0] - x[seen], xy[seen, 1] - y[seen])))
        if apart > MAX_APART_M:
            warnings.append(
                f"{shown}: point {name!r} is a median {apart:.3g} m from the marker, more than the fish is long: "
                "another animal's keypoint, or the wrong column?"
            )
    return warnings


def parse_point_option(text: str, option: str = "--point") -> BodyPoint:
    """``NAME=LINK:X,Y`` (e.g. ``tail_tip=3:0.1355,0``) as a BodyPoint; a UsageError naming the option otherwise."""
    from werofi_cg.errors import UsageError

    def fail(message: str) -> UsageError:
        return UsageError(f"{option} {text!r}: {message}")

    name, _, rest = text.partition("=")
    link_text, _, at_text = rest.partition(":")
    if not NAME.fullmatch(name.strip()) or not at_text:
        raise fail("expected NAME=LINK:X,Y, e.g. tail_tip=3:0.1355,0 (the point in link 3's frame, metres)")
    try:
        link = int(link_text)
        at = [float(v) for v in at_text.split(",")]
    except ValueError:
        raise fail("LINK must be a whole number and X,Y two numbers, e.g. tail_tip=3:0.1355,0") from None
    return BodyPoint(name.strip(), _link(link, fail), _at(at, fail))
