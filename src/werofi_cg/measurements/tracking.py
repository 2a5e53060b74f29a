"""Pose-tracking tools' own files, read through ``movement``; and ``pixels-csv``, our own.

DeepLabCut (.csv, .h5), SLEAP (.h5 analysis, .slp labels) and LightningPose (.csv) files are
read by ``movement.io.load_poses`` (``from_dlc_file``, ``from_sleap_file``, ``from_lp_file``),
never by a parser of ours: their formats are the tools', and movement keeps up with them.
What comes back is one array of pixel positions (frames, u/v, keypoints, individuals) and
one of confidences (frames, keypoints, individuals) on the tool's own scale (NaN: none given).

``pixels-csv`` is a header line then one row per frame: ``t`` (seconds) or ``frame``, the
marker's ``u, v`` [px] and optionally its ``confidence``, and for each other keypoint K the
columns ``K_u, K_v`` and optionally ``K_confidence``; an empty cell is a frame where that
keypoint was lost.

movement, xarray, pandas and OpenCV come with the ``[tracking]`` extra; without it a tracking
file (or a homography) is refused in one line that names the extra.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from werofi_cg.errors import UsageError
from werofi_cg.measurements.errors import DataError
from werofi_cg.measurements.tracks import read_text
from werofi_cg.numbers import parse_number

#: The ``format`` key's values; "csv" is DATA.md's own CSV of metres.
FORMATS = ("csv", "deeplabcut", "sleap", "lightning-pose", "pixels-csv")
TOOL = {"deeplabcut": "DeepLabCut", "sleap": "SLEAP", "lightning-pose": "LightningPose", "pixels-csv": "pixels-csv"}
EXTRA = "the [tracking] extra (pip install 'werofi_cg[tracking]')"
HDF5_MAGIC = b"\x89HDF\r\n\x1a\n"
#: The marker's keypoint name in a pixels-csv (its unprefixed u, v columns).
PIXELS_MARKER = ""


@dataclass(frozen=True, eq=False)
class Poses:
    """What a tracking file holds, in pixels.

    ``frames`` (n,) frame numbers, or ``times`` (n,) seconds when the file has them; ``position``
    (n, 2, keypoints, individuals) [px], NaN where a keypoint was not found; ``confidence``
    (n, keypoints, individuals), NaN where the file gives none.
    """

    keypoints: tuple[str, ...]
    individuals: tuple[str, ...]
    position: np.ndarray
    confidence: np.ndarray
    frames: np.ndarray | None = None
    times: np.ndarray | None = None


def require_tracking(error: DataError, modules: tuple[str, ...] = ("movement", "cv2")) -> None:
    """Raise ``error`` with the extra's name when a module of the ``[tracking]`` extra is missing."""
    import importlib

    for module in modules:
        try:
            importlib.import_module(module)
        except ImportError:
            raise DataError(error.file, error.where, f"{error.expected}: install {EXTRA}") from None


def _load_poses():
    """movement's ``load_poses``, with movement's log handlers removed (one-line errors, nothing on stderr)."""
    # Deferred: movement brings xarray, pandas, h5py and sleap-io (seconds of imports) that only
    # tracking files need.
    from loguru import logger
    from movement.io import load_poses

    # movement logs every error it raises to stderr and to ~/.movement/movement.log (its import
    # adds both sinks); the error itself is what the user gets, in one line.
    logger.remove()
    return load_poses


def sniff(path: Path) -> str | None:
    """The format a file looks like from its first bytes: "hdf5", "deeplabcut" (a DLC-style CSV), "csv", None."""
    if not path.is_file():  # a FIFO would block the open; the track reader names what it is
        return None
    try:
        with path.open("rb") as fh:
            head = fh.read(4096)
    except OSError:
        return None
    if head.startswith(HDF5_MAGIC):
        return "hdf5"
    first = head.decode("utf-8", "replace").lstrip("\ufeff").split("\n", 1)[0]
    cells = [c.strip().strip('"') for c in first.split(",")]
    if cells and cells[0] == "scorer":
        return "deeplabcut"
    if "u" in cells and "v" in cells:
        return "pixels-csv"
    if "t" in cells and "x" in cells:
        return "csv"
    return None


def _hint(path: Path, fmt: str) -> str:
    found = sniff(path)
    said = {
        "hdf5": 'an HDF5 file (format = "sleap" or "deeplabcut")',
        "deeplabcut": 'a DeepLabCut-style CSV (format = "deeplabcut" or "lightning-pose")',
        "pixels-csv": 'a pixels-csv (format = "pixels-csv")',
        "csv": "DATA.md's CSV of metres (no format key)",
    }
    return f"; it looks like {said[found]}" if found in said and found != fmt else ""


def load(path: Path, shown: str, fmt: str) -> Poses:
    """The poses of tracking file ``path`` of format ``fmt`` (not "csv"); ``shown`` names it in messages."""
    if fmt == "pixels-csv":
        return _pixels_csv(path, shown)
    if not path.is_file():  # a FIFO would hang the tool's reader, a folder fail obscurely
        raise DataError(shown, "", f"is not a regular file; expected a {TOOL[fmt]} file")
    load_poses = _load_poses()
    reader = {
        "deeplabcut": load_poses.from_dlc_file,
        "sleap": load_poses.from_sleap_file,
        "lightning-pose": load_poses.from_lp_file,
    }[fmt]
    try:
        ds = reader(path)
        position = np.asarray(ds["position"].transpose("time", "space", "keypoints", "individuals").values, float)
        confidence = np.asarray(ds["confidence"].transpose("time", "keypoints", "individuals").values, float)
        frames = np.asarray(ds["time"].values, dtype=float)
        keypoints = tuple(str(k) for k in ds["keypoints"].values)
        individuals = tuple(str(k) for k in ds["individuals"].values)
    except Exception as exc:  # noqa: BLE001 -- whatever a third-party reader raises, the file is not of this format
        said = " ".join(str(exc).split())[:160] or type(exc).__name__
        raise DataError(shown, "", f"not a {TOOL[fmt]} file movement can read ({said}){_hint(path, fmt)}") from None
    if position.shape[1] != 2:
        raise DataError(shown, "", f"holds {position.shape[1]}-D positions; expected the camera's 2-D pixels")
    if len(frames) < 2 or np.any(np.diff(frames) <= 0):
        raise DataError(shown, "", "expected at least 2 frames in increasing order")
    return Poses(keypoints, individuals, position, confidence, frames=frames)


def _cell(text: str, column: str, shown: str, line: int) -> float:
    if not text:
        return math.nan  # that keypoint lost in this frame
    try:
        return parse_number(text, f"column {column!r}")
    except UsageError as exc:
        raise DataError(shown, f"line {line}", f"{exc} (or empty: lost)") from None


def _pixel_columns(names: list[str], shown: str) -> list[str]:
    """The keypoints of a pixels-csv header (PIXELS_MARKER for u, v), checking every column."""
    where = "line 1"
    clock = [c for c in ("t", "frame") if c in names]
    if len(clock) != 1:
        raise DataError(shown, where, "expected one of the columns t (seconds) or frame (numbers), and u, v")
    keypoints: list[str] = []
    for name in names:
        if name in clock:
            continue
        stem, _, coord = name.rpartition("_") if "_" in name else ("", "", name)
        if coord not in ("u", "v", "confidence") or (stem and not stem.replace("_", "").isalnum()):
            raise DataError(
                shown, where, f"unknown column {name!r}; expected t or frame, u, v, confidence, K_u, K_v, K_confidence"
            )
        if names.count(name) > 1:
            raise DataError(shown, where, f"column {name!r} appears twice")
        if stem not in keypoints:
            keypoints.append(stem)
    for stem in keypoints:
        prefix = f"{stem}_" if stem else ""
        for coord in ("u", "v"):
            if prefix + coord not in names:
                raise DataError(
                    shown,
                    where,
                    f"column {prefix + coord!r} missing beside the other columns of {stem or 'the marker'!r}",
                )
    if PIXELS_MARKER not in keypoints:
        raise DataError(shown, where, "missing columns 'u', 'v' (the marker's pixels)")
    return keypoints


def _pixels_csv(path: Path, shown: str) -> Poses:
    text = read_text(path, shown)  # the track reader's: a regular file, bounded, UTF-8
    lines = [(n, s) for n, s in enumerate(text.splitlines(), start=1) if s.strip()]
    if len(lines) < 3:
        raise DataError(shown, "", "expected a header line (t or frame, u, v[, confidence]) and rows of pixels")
    names = [c.strip().strip('"') for c in lines[0][1].split(",")]
    keypoints = _pixel_columns(names, shown)
    rows = []
    for number, line in lines[1:]:
        fields = [f.strip() for f in line.split(",")]
        if len(fields) != len(names):
            raise DataError(shown, f"line {number}", f"expected {len(names)} comma-separated fields, got {len(fields)}")
        rows.append([_cell(f, c, shown, number) for f, c in zip(fields, names, strict=True)])
    data = np.array(rows)
    col = {name: data[:, i] for i, name in enumerate(names)}
    clock = "t" if "t" in col else "frame"
    stamps = col[clock]
    if np.any(np.isnan(stamps)) or np.any(np.diff(stamps) <= 0):
        raise DataError(
            shown, f"lines {lines[1][0]}-{lines[-1][0]}", f"column {clock!r} must be filled and strictly increasing"
        )
    if clock == "frame" and np.any(stamps != np.round(stamps)):
        raise DataError(shown, f"lines {lines[1][0]}-{lines[-1][0]}", "column 'frame' must hold whole frame numbers")

    def named(stem: str, coord: str) -> str:
        return f"{stem}_{coord}" if stem else coord

    position = np.stack([np.stack([col[named(k, "u")], col[named(k, "v")]], axis=1) for k in keypoints], axis=2)
    nan = np.full(len(stamps), math.nan)
    confidence = np.stack([col.get(named(k, "confidence"), nan) for k in keypoints], axis=1)
    return Poses(
        tuple(keypoints),
        ("",),
        position[..., None],
        confidence[..., None],
        frames=stamps if clock == "frame" else None,
        times=stamps if clock == "t" else None,
    )
