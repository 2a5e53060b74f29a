"""The ``[calibration]`` table: image pixels (u, v) to the pool plane (x, y) in metres.

Two forms (docs/data.md, Tracking-tool files):

- ``image_points_px`` and ``world_points_m``, four or more pairs: a homography H, fitted by
  OpenCV's ``findHomography`` (least squares over all pairs; exact for four). An overhead
  camera is never exactly orthographic, and a homography is what a plane seen through a
  pinhole is. The reprojection error (metres, over the pairs) says how well the pairs agree.
- ``metres_per_pixel``, ``origin_px`` and ``y_axis``: x = s (u - u0), and y = s (v0 - v) for
  ``y_axis = "up"`` (world +y up the image: a camera above the pool), y = s (v - v0) for
  ``"down"`` (world +y along the image's v, which points down: a camera below the pool or a
  mirrored image). No pairs, so no reprojection error.

Refused: fewer than four pairs; a degenerate set (no four points in general position: for
four points, three on one line); a map that folds the pool through the horizon (its vanishing
line w = h31 u + h32 v + h33 = 0 between the calibration points, so that the pool would be
seen from both sides). An image's v axis points down, so a valid map may reverse orientation
(det H < 0): that is no fold. Tracks leaving the points' polygon (their convex hull) are
extrapolated and warned about, not refused; a tracked pixel beyond the horizon is refused.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from werofi_cg.measurements.errors import DataError

HOMOGRAPHY_KEYS = ("image_points_px", "world_points_m")
SCALE_KEYS = ("metres_per_pixel", "origin_px", "y_axis")
KEYS = (*HOMOGRAPHY_KEYS, *SCALE_KEYS)
MIN_PAIRS = 4
MAX_PAIRS = 1000
#: Three points whose triangle has less than this share of the set's squared diameter are on
#: one line as far as a homography can tell (a 5 m base 5 cm off the line is 1%).
COLLINEAR = 1e-2
#: A reprojection error above this (any pair) is a mistyped pair rather than lens distortion.
WARN_ERROR_M = 0.01
#: The vanishing line this close to a point (|w| relative to the largest) stretches the map without bound.
HORIZON_MARGIN = 1e-3

Fail = Callable[[str], DataError]


@dataclass(frozen=True, eq=False)
class Calibration:
    """Image -> pool plane map. ``matrix`` takes homogeneous pixels (u, v, 1) to metres (x w, y w, w)."""

    kind: Literal["homography", "scale"]
    matrix: np.ndarray
    polygon_px: np.ndarray | None = None  # (k, 2) convex hull of the image points, counter-clockwise
    rms_error_m: float | None = None
    max_error_m: float | None = None
    warnings: tuple[str, ...] = field(default=())
    side: float = 1.0  # the sign of w at the calibration points: the pool's side of the horizon
    pairs: int = 0  # the point pairs it was fitted to (0: the scale form)

    def __post_init__(self) -> None:
        m = np.array(self.matrix, dtype=float)
        m.setflags(write=False)
        object.__setattr__(self, "matrix", m)

    def _w(self, uv: np.ndarray) -> np.ndarray:
        return self.matrix[2, 0] * uv[:, 0] + self.matrix[2, 1] * uv[:, 1] + self.matrix[2, 2]

    def to_world(self, uv: np.ndarray) -> np.ndarray:
        """(n, 2) pixels -> (n, 2) metres (NaN stays NaN)."""
        uv = np.asarray(uv, dtype=float).reshape(-1, 2)
        h = np.column_stack([uv, np.ones(len(uv))]) @ self.matrix.T
        return h[:, :2] / h[:, 2:3]

    def beyond_horizon(self, uv: np.ndarray) -> np.ndarray:
        """True where a pixel lies on the far side of the map's vanishing line (or on it)."""
        uv = np.asarray(uv, dtype=float).reshape(-1, 2)
        return self._w(uv) * self.side <= 0

    def outside(self, uv: np.ndarray) -> np.ndarray:
        """True where a pixel lies outside the calibration points' convex hull (False for the scale form)."""
        uv = np.asarray(uv, dtype=float).reshape(-1, 2)
        if self.polygon_px is None:
            return np.zeros(len(uv), dtype=bool)
        poly = self.polygon_px
        edges = np.roll(poly, -1, axis=0) - poly
        rel = uv[:, None, :] - poly[None, :, :]
        cross = edges[None, :, 0] * rel[..., 1] - edges[None, :, 1] * rel[..., 0]
        return np.any(cross < -1e-9 * np.max(np.abs(poly)), axis=1)


def _points(value: Any, fail: Fail, what: str) -> np.ndarray:
    def number(v: Any) -> bool:
        return isinstance(v, int | float) and not isinstance(v, bool) and abs(v) < 1e12 and math.isfinite(v)

    ok = isinstance(value, list) and all(isinstance(q, list) and len(q) == 2 and all(map(number, q)) for q in value)
    if not ok:
        raise fail(f"expected a list of [{what}] pairs of numbers, e.g. [[102, 88], [1812, 95], ...]")
    return np.array(value, dtype=float).reshape(-1, 2)


def _hull(points: np.ndarray) -> np.ndarray:
    """Convex hull, counter-clockwise in (u, v) (Andrew's monotone chain; few points)."""
    pts = sorted(map(tuple, points))

    def half(seq: list[tuple[float, float]]) -> list[tuple[float, float]]:
        out: list[tuple[float, float]] = []
        for q in seq:
            while len(out) >= 2 and _cross(np.array(out[-2]), np.array(out[-1]), np.array(q)) <= 0:
                out.pop()
            out.append(q)
        return out

    lower, upper = half(pts), half(pts[::-1])
    return np.array(lower[:-1] + upper[:-1])


def _cross(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> float:
    return float((b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]))


def _collinear(pts: np.ndarray, triple: tuple[int, int, int]) -> bool:
    diameter2 = float(np.max(np.sum((pts[:, None] - pts[None]) ** 2, axis=-1)))
    return abs(_cross(*pts[list(triple)])) < COLLINEAR * diameter2


def _general_four(img: np.ndarray, world: np.ndarray) -> tuple[int, ...] | None:
    """Four indices with no three on one line in either set, or None: greedy from the widest spread."""
    n = len(world)
    if n == MIN_PAIRS:
        quads: Any = [tuple(range(n))]
    else:
        d2 = np.sum((world[:, None] - world[None]) ** 2, axis=-1)
        i, j = np.unravel_index(np.argmax(d2), d2.shape)
        k = int(np.argmax([abs(_cross(world[i], world[j], q)) for q in world]))
        lines = [(i, j), (i, k), (j, k)]
        far = [min(abs(_cross(world[a], world[b], q)) for a, b in lines) for q in world]
        quads = [(int(i), int(j), k, int(np.argmax(far)))]
    for quad in quads:
        triples = list(itertools.combinations(quad, 3))
        if len(set(quad)) == 4 and not any(_collinear(s, t) for s in (img, world) for t in triples):
            return quad
    return None


def _refuse_degenerate(img: np.ndarray, world: np.ndarray, fail: Fail) -> None:
    for pts, key in ((img, "image_points_px"), (world, "world_points_m")):
        for a, b in itertools.combinations(range(len(pts)), 2):
            if np.allclose(pts[a], pts[b], rtol=0, atol=1e-9 * max(1.0, float(np.max(np.abs(pts))))):
                raise fail(f"{key} #{a + 1} and #{b + 1} are the same point; expected distinct points")
    if _general_four(img, world) is not None:
        return
    if len(world) == MIN_PAIRS:
        for t in itertools.combinations(range(4), 3):
            for pts, key in ((img, "image_points_px"), (world, "world_points_m")):
                if _collinear(pts, t):
                    said = ", ".join(f"#{i + 1}" for i in t)
                    raise fail(
                        f"{key} {said} lie on one line: a degenerate calibration; expected four points "
                        "with no three in line (e.g. the pool's corners)"
                    )
    raise fail(f"no four of the {len(world)} pairs have three points off one line: a degenerate calibration")


def _homography(table: dict[str, Any], fail: Fail, manifest: str) -> Calibration:
    img = _points(
        table["image_points_px"], lambda m: DataError(manifest, "[calibration] key 'image_points_px'", m), "u, v"
    )
    world = _points(
        table["world_points_m"], lambda m: DataError(manifest, "[calibration] key 'world_points_m'", m), "x, y"
    )
    if len(img) != len(world):
        raise fail(
            f"{len(img)} image_points_px but {len(world)} world_points_m; expected one world point per image point"
        )
    if len(img) < MIN_PAIRS:
        raise fail(f"{len(img)} point pairs; expected four or more (a homography has 8 unknowns, two per pair)")
    if len(img) > MAX_PAIRS:
        raise fail(f"{len(img)} point pairs; expected at most {MAX_PAIRS}")
    _refuse_degenerate(img, world, fail)
    matrix = _find_homography(img, world, manifest)
    if matrix is None:
        raise fail("OpenCV found no homography for these pairs: a degenerate calibration")
    cal = Calibration("homography", matrix / np.linalg.norm(matrix), _hull(img))
    w = cal._w(img)
    if not (np.all(w > 0) or np.all(w < 0)) or np.min(np.abs(w)) < HORIZON_MARGIN * np.max(np.abs(w)):
        a, b = int(np.argmax(w)), int(np.argmin(w))
        raise fail(
            f"the map folds the pool through the horizon (image points #{a + 1} and #{b + 1} lie on either side of "
            "its vanishing line): are the pairs listed in the same order?"
        )
    err = np.hypot(*(cal.to_world(img) - world).T)
    rms, worst = float(np.sqrt(np.mean(err**2))), float(np.max(err))
    warnings = ()
    if worst > WARN_ERROR_M:
        warnings = (
            f"{manifest} [calibration]: pair #{int(np.argmax(err)) + 1} is {100 * worst:.3g} cm off the homography "
            f"of the others (rms {100 * rms:.3g} cm): a mistyped pair?",
        )
    return Calibration("homography", cal.matrix, cal.polygon_px, rms, worst, warnings, float(np.sign(w[0])), len(img))


def _find_homography(img: np.ndarray, world: np.ndarray, manifest: str) -> np.ndarray | None:
    from werofi_cg.measurements.tracking import require_tracking  # the [tracking] extra brings OpenCV

    require_tracking(DataError(manifest, "[calibration]", "a homography needs OpenCV"), ("cv2",))
    # Deferred: OpenCV is heavy to import and only a calibrated data set needs it.
    import cv2

    matrix, _ = cv2.findHomography(img.astype(np.float64), world.astype(np.float64), 0)
    return None if matrix is None or not np.all(np.isfinite(matrix)) else np.asarray(matrix, dtype=float)


def _scale(table: dict[str, Any], manifest: str) -> Calibration:
    def fail(key: str) -> Fail:
        return lambda m: DataError(manifest, f"[calibration] key {key!r}", m)

    for key in SCALE_KEYS:
        if key not in table:
            raise fail(key)('missing; expected metres_per_pixel, origin_px = [u0, v0] and y_axis = "up" | "down"')
    s = table["metres_per_pixel"]
    if isinstance(s, bool) or not isinstance(s, int | float) or not math.isfinite(s) or not 0 < s < 1:
        raise fail("metres_per_pixel")(f"expected a number of metres per pixel in (0, 1), got {s!r}")
    origin = _points([table["origin_px"]], fail("origin_px"), "u0, v0")[0]
    if table["y_axis"] not in ("up", "down"):
        raise fail("y_axis")(
            f'expected "up" (world y up the image) or "down" (along the image v), got {table["y_axis"]!r}'
        )
    sign = -1.0 if table["y_axis"] == "up" else 1.0
    u0, v0 = origin
    matrix = np.array([[s, 0.0, -s * u0], [0.0, sign * s, -sign * s * v0], [0.0, 0.0, 1.0]])
    return Calibration("scale", matrix)


def parse_calibration(raw: Any, manifest: str) -> Calibration | None:
    """The data set's ``[calibration]`` (None without one); a :class:`DataError` naming the key otherwise."""
    if raw is None:
        return None
    if not isinstance(raw, dict):
        raise DataError(manifest, "key 'calibration'", "expected a [calibration] table")
    for key in raw:
        if key not in KEYS:
            raise DataError(manifest, f"[calibration] key {key!r}", f"unknown key; allowed keys: {', '.join(KEYS)}")
    homography, scale = any(k in raw for k in HOMOGRAPHY_KEYS), any(k in raw for k in SCALE_KEYS)
    if homography and scale:
        raise DataError(
            manifest, "[calibration]", "both point pairs and metres_per_pixel given; expected one form of calibration"
        )
    if homography:
        for key in HOMOGRAPHY_KEYS:
            if key not in raw:
                raise DataError(
                    manifest, f"[calibration] key {key!r}", "missing; expected image_points_px and world_points_m"
                )
        return _homography(raw, lambda m: DataError(manifest, "[calibration]", m), manifest)
    if scale:
        return _scale(raw, manifest)
    raise DataError(
        manifest, "[calibration]", "empty; expected image_points_px and world_points_m, or metres_per_pixel"
    )
