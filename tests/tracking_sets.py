"""Shared data of the tracking tests: a synthetic set in metres with a tail tip, and its tracking-tool copies."""

from pathlib import Path

import numpy as np

from werofi_cg.measurements.points import parse_point_option
from werofi_cg.measurements.synth import Spec, make_dataset
from werofi_cg.measurements.tracking_synth import write_tracking_set

# Metres -> pixels of an overhead camera slightly tilted; v down the image (y up the pool).
TO_IMAGE = np.array([[380.0, 12.0, 960.0], [-8.0, -372.0, 540.0], [0.01, -0.02, 1.0]])
TIP = parse_point_option("tail_tip=3:0.1355,0")
RUNS = [Spec("f2.00", 2.0, heading=0.4, duration=6.0), Spec("f3.00", 3.0, heading=2.0, duration=6.0)]


def metres_set(folder: Path, runs=RUNS, params=None, **kw) -> Path:
    kw = {"noise": 0.001, "seed": 4, "points": (TIP,), "point_noise": 0.002, **kw}
    return make_dataset(folder, runs, params or {}, **kw)


def tracked_set(source: Path, folder: Path, fmt: str, **kw) -> Path:
    return write_tracking_set(source, folder, fmt, TO_IMAGE, **kw)


def edit(folder: Path, old: str, new: str, count: int = 1) -> None:
    """Replace ``old`` by ``new`` in the folder's dataset.toml (``count`` times, -1: all)."""
    path = folder / "dataset.toml"
    text = path.read_text()
    assert old in text, old
    path.write_text(text.replace(old, new, count))
