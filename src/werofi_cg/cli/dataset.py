"""``python -m werofi_cg.dataset check DIR``: what the reader made of a data set; writes nothing.

Per run: the frames or rows in its file, the samples kept, those dropped below
``min_confidence``, without a position, or left alone between two gaps (no weight in the
speed comparison), the time span and the gaps; per extra point the same; the calibration
and its reprojection error; every warning. Refused data sets are one line, exit code 2.
"""

from __future__ import annotations

import sys

import numpy as np

from werofi_cg.cli.common import Parser
from werofi_cg.measurements.calibration import Calibration
from werofi_cg.measurements.dataset import Dataset, Experiment, load_dataset
from werofi_cg.measurements.estimator import trapezoid_weights


def _calibration(cal: Calibration | None) -> str:
    if cal is None:
        return "calibration: none (tracks in metres)"
    if cal.kind == "scale":
        s = cal.matrix[0, 0]
        up = "up" if cal.matrix[1, 1] < 0 else "down"
        return f"calibration: {1000 * s:.4g} mm per pixel, world y {up} the image (no reprojection error: no pairs)"
    return (
        f"calibration: homography from {cal.pairs} point pairs, reprojection error "
        f"rms {1000 * cal.rms_error_m:.3g} mm, max {1000 * cal.max_error_m:.3g} mm"
    )


def _run(e: Experiment) -> list[str]:
    r = e.reading
    weights = trapezoid_weights(e.t)
    isolated = int(np.sum(weights == 0)) if e.t.size > 1 else 0
    gaps = e.gaps
    span = f"{e.t[0]:.3f}-{e.t[-1]:.3f} s ({e.t[-1] - e.t[0]:.4g} s)"
    gap_text = f", {len(gaps)} gap(s) of {sum(b - a for a, b in gaps):.3g} s in all" if gaps else ", no gaps"
    fmt = "csv" if r is None else r.format
    lines = [f"run {e.name} ({e.role}, {fmt} {e.file.name}): {span}{gap_text}"]
    if r is None:
        lines.append(f"  marker: {e.t.size} samples kept")
        return lines
    outside = f", {r.outside_calibration} of them outside the calibration's points" if r.outside_calibration else ""
    lines.append(
        f"  marker: {r.frames} frames, kept {r.kept}{outside}; dropped {r.dropped_confidence} below min_confidence, "
        f"{r.dropped_missing} without a position; {isolated} kept but isolated by gaps (no weight)"
    )
    for pt in r.points:
        lines.append(
            f"  point {pt.name}: kept {pt.kept} of the marker's {r.kept}; lost {pt.lost} (no position), "
            f"dropped {pt.low_confidence} below min_confidence"
        )
    return lines


def report(data: Dataset) -> list[str]:
    """The lines ``check`` prints."""
    points = ", ".join(f"{p.name} (link {p.link} at {p.at[0]:g}, {p.at[1]:g} m)" for p in data.points.values())
    lines = [
        f"data set {data.name!r} ({data.root}): {len(data.experiments)} runs, {len(data.steady)} steady tables",
        f"points: {points or 'none (the marker only)'}",
        _calibration(data.calibration),
    ]
    for e in data.experiments:
        lines += _run(e)
    lines.append(f"warnings: {len(data.warnings) or 'none'}")
    lines += [f"  {w}" for w in data.warnings]
    return lines


def build_parser() -> Parser:
    ap = Parser(prog="python -m werofi_cg.dataset", description="Inspect a data set (docs/data.md) without fitting it.")
    sub = ap.add_subparsers(dest="command", required=True, metavar="check")
    check = sub.add_parser(
        "check",
        help="what the reader made of DIR: samples kept and dropped per run and point, spans, calibration, warnings",
        description=__doc__.splitlines()[0],
    )
    check.add_argument("dataset", metavar="DIR", help="data set folder or its dataset.toml")
    return ap


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit code (errors raise, see :func:`werofi_cg.cli.run`)."""
    args = build_parser().parse_args(sys.argv[1:] if argv is None else argv)
    data = load_dataset(args.dataset, require_identify=False)
    sys.stdout.write("\n".join(report(data)) + "\n")
    return 0
