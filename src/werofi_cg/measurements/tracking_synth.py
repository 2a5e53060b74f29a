"""A data set in metres written again as a tracking tool would have: pixels, confidences, garbage frames.

For tests and docs: a synthetic set (``python -m werofi_cg.synth``, with ``--point``s) goes
through a known homography (world metres -> image pixels) into DeepLabCut, SLEAP or
LightningPose files, written by ``movement.io.save_poses`` (the same library reads them back),
with a share of garbage frames: a random pixel anywhere in the image at a low confidence, for
the marker and for each point apart. The manifest gets ``format``, ``keypoint``, ``keypoints``,
``min_confidence`` and a ``[calibration]`` of four pairs, so that reading it back gives the
metres of the source wherever a frame was kept.
"""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import Literal

import numpy as np

from werofi_cg.errors import UsageError
from werofi_cg.measurements.dataset import MANIFEST, Dataset, Experiment, load_dataset
from werofi_cg.measurements.formats import TRUTH, _toml_value

IMAGE_PX = (1920.0, 1080.0)
#: Confidences: good frames in [0.95, 1), garbage in [0.01, 0.4); min_confidence between them.
GOOD, GARBAGE, MIN_CONFIDENCE = (0.95, 1.0), (0.01, 0.4), 0.9
MARKER_KEYPOINT = "head"
SUFFIX = {"deeplabcut": ".csv", "sleap": ".analysis.h5", "lightning-pose": ".csv"}


def apply(homography: np.ndarray, xy: np.ndarray) -> np.ndarray:
    """(n, 2) points through a 3x3 homography."""
    h = np.column_stack([xy, np.ones(len(xy))]) @ np.asarray(homography, dtype=float).T
    return h[:, :2] / h[:, 2:3]


def _frames(e: Experiment, rate: float) -> np.ndarray:
    frames = np.round(e.t * rate)
    if np.max(np.abs(frames - e.t * rate)) > 1e-6:
        raise UsageError(f"experiment {e.name}: its times are not frames at {rate:g} Hz")
    return frames


def _poses(
    e: Experiment, names: list[str], homography: np.ndarray, garbage: float, rng: np.random.Generator, others: int
):
    """Pixels (n, 2, keypoints, individuals) and confidences (n, keypoints, individuals) of one run."""
    lost = np.full((len(e.t), 2), np.nan)
    tracks = [np.column_stack([e.x, e.y]), *(e.points.get(name, lost) for name in names)]
    n, k = len(e.t), len(tracks)
    position = np.empty((n, 2, k, 1 + others))
    confidence = rng.uniform(*GOOD, size=(n, k, 1 + others))
    for j, xy in enumerate(tracks):
        uv = apply(homography, np.nan_to_num(xy, nan=0.0))
        uv[np.isnan(xy[:, 0])] = np.nan  # a point the source lost stays lost
        bad = rng.random(n) < garbage
        uv[bad] = rng.uniform((0, 0), IMAGE_PX, size=(int(bad.sum()), 2))
        confidence[bad, j, 0] = rng.uniform(*GARBAGE, size=int(bad.sum()))
        position[:, :, j, 0] = uv
    for other in range(1, 1 + others):  # another animal's keypoints, anywhere in the image
        position[..., other] = rng.uniform(0, IMAGE_PX[0], size=(n, 2, k))
    return position, confidence


def _save(fmt: str, position: np.ndarray, confidence: np.ndarray, keypoints: list[str], path: Path, names: list[str]):
    # Deferred: movement is the [tracking] extra.
    from loguru import logger
    from movement.io import load_poses, save_poses

    logger.remove()
    software = {"deeplabcut": "DeepLabCut", "sleap": "SLEAP", "lightning-pose": "LightningPose"}[fmt]
    ds = load_poses.from_numpy(position, confidence, names, keypoints, source_software=software)
    if fmt == "sleap":
        save_poses.to_sleap_analysis_file(ds, path)
        return
    if fmt == "lightning-pose":
        save_poses.to_lp_file(ds, path)
    else:
        save_poses.to_dlc_file(ds, path, split_individuals=len(names) == 1)
    if len(names) == 1:  # movement appends the individual's name to a single-animal file
        path.with_name(f"{path.stem}_{names[0]}{path.suffix}").rename(path)


def _experiment_lines(e: Experiment, file: str, fmt: str, keypoints: dict[str, str], others: int) -> list[str]:
    lines = ["", "[[experiment]]", f"name = {_toml_value(e.name)}", f"file = {_toml_value(file)}"]
    lines += [f"format = {_toml_value(fmt)}", f"keypoint = {_toml_value(MARKER_KEYPOINT)}"]
    if keypoints:
        lines.append("keypoints = { " + ", ".join(f"{k} = {_toml_value(v)}" for k, v in keypoints.items()) + " }")
    if others:
        lines.append('individual = "fish"')
    lines += [
        f"min_confidence = {MIN_CONFIDENCE!r}",
        f"frequency_hz = {e.frequency_hz!r}",
        f"role = {_toml_value(e.role)}",
    ]
    lines.append(f"amplitude_m = {e.amplitude_m!r}" if e.gamma is None else f"gamma = {_toml_value(e.gamma)}")
    lines += [f"bias_rad = {e.bias_rad!r}", f"heading0_rad = {e.heading0_rad!r}", f"t0_s = {e.t0_s!r}"]
    lines += [f"{k} = {v!r}" for k, v in e.cpg.items()]
    return lines


def _manifest(source: Dataset, rate: float, homography: np.ndarray, corners_m: np.ndarray, runs: list[str]) -> str:
    e0 = source.experiments[0]
    lines = [
        "# A synthetic set written as a tracking tool's files (werofi_cg.measurements.tracking_synth).",
        f"name = {_toml_value(source.name + '-tracked')}",
        "",
        "[defaults]",
        f"marker = {_toml_value(e0.marker)}",
        f"sample_rate_hz = {rate!r}",
        "",
        "[calibration]",
        f"image_points_px = {_toml_value([list(map(float, q)) for q in apply(homography, corners_m)])}",
        f"world_points_m = {_toml_value([list(map(float, q)) for q in corners_m])}",
    ]
    if source.points:
        lines += ["", "[points]"]
        lines += [f"{p.name} = {{ link = {p.link}, at = {_toml_value(p.at)} }}" for p in source.points.values()]
    return "\n".join(lines + runs) + "\n"


def write_tracking_set(
    source: Path,
    out: Path,
    fmt: Literal["deeplabcut", "sleap", "lightning-pose"],
    homography: np.ndarray,
    *,
    garbage: float = 0.05,
    seed: int = 0,
    others: int = 0,
) -> Path:
    """Write the data set ``source`` (metres) to ``out`` as ``fmt`` files through ``homography`` (metres -> pixels).

    ``garbage``: the share of frames (per keypoint) replaced by a random pixel at a confidence
    below ``min_confidence``; ``others``: further animals in each file (a multi-animal file, read
    with ``individual = "fish"``). The calibration's four pairs are the corners of the tracks'
    bounding box grown by 0.5 m. ``out`` must not exist yet. Returns ``out``.
    """
    data = load_dataset(source, require_identify=False)
    rates = {e.sample_rate_hz for e in data.experiments}
    if len(rates) != 1 or None in rates:
        raise UsageError(f"{source}: expected one sample_rate_hz for all experiments, got {sorted(map(str, rates))}")
    rate = float(rates.pop())
    if out.exists():
        raise UsageError(f"{out} exists; expected a new folder")
    allx = np.concatenate([e.x for e in data.experiments])
    ally = np.concatenate([e.y for e in data.experiments])
    lo, hi = (allx.min() - 0.5, ally.min() - 0.5), (allx.max() + 0.5, ally.max() + 0.5)
    corners = np.array([[lo[0], lo[1]], [hi[0], lo[1]], [hi[0], hi[1]], [lo[0], hi[1]]])
    rng = np.random.default_rng(seed)
    out.mkdir()
    keypoints = {name: f"kp_{name}" for name in data.points}
    runs = []
    for e in data.experiments:
        position, confidence = _poses(e, list(data.points), homography, garbage, rng, others)
        frames = _frames(e, rate)
        # movement numbers frames from 0: pad the frames before the first with nothing found.
        full_p = np.full((int(frames[-1]) + 1, *position.shape[1:]), np.nan)
        full_c = np.full((int(frames[-1]) + 1, *confidence.shape[1:]), np.nan)
        full_p[frames.astype(int)], full_c[frames.astype(int)] = position, confidence
        file = f"{e.name}{SUFFIX[fmt]}"
        names = ["fish", *(f"other{k}" for k in range(1, 1 + others))]
        _save(fmt, full_p, full_c, [MARKER_KEYPOINT, *keypoints.values()], out / file, names)
        runs += _experiment_lines(e, file, fmt, keypoints, others)
    (out / MANIFEST).write_text(_manifest(data, rate, homography, corners, runs), encoding="utf-8")
    if (Path(source) / TRUTH).is_file():
        shutil.copy(Path(source) / TRUTH, out / TRUTH)
    return out
