"""A DeepLabCut CSV and a SLEAP file made from a metres set fit as the metres set does.

The set (three 12 s runs, a turn among them) goes through a known homography into each
tool's file, 5% of the frames per keypoint replaced by garbage at low confidence; today's
``identify`` command line (tracks only: the tail tip is read but not yet fitted) recovers the
parameters of the metres set to well within their 95% intervals.
"""

import json

import pytest
from tracking_sets import metres_set, tracked_set

from werofi_cg.cli import identify
from werofi_cg.cli.common import run
from werofi_cg.measurements.synth import Spec

TRUTH = {"c_m": 0.2, "c_f0": 0.1, "c_f12": 0.5, "c_f3": 0.6, "c_d0": 2.0, "c_d12": 6.0, "c_d3": 1.0, "K_s": 1.5}
RUNS = [
    Spec("f1.50", 1.5, heading=0.0, duration=12.0),
    Spec("f2.50", 2.5, heading=1.2, duration=12.0),
    Spec("turn", 2.0, b=0.47, heading=0.5, duration=12.0),
]
FREE = ("c_d0", "c_d12", "c_d3", "K_s")
HELD = [a for k in TRUTH if k not in FREE for a in ("--fix", f"{k}={TRUTH[k]}")]


def fit(folder, out):
    assert run(identify.main, [str(folder), "--out", str(out), "--quiet", *HELD]) == 0
    return json.loads((out / "fit.json").read_text())


def test_dlc_and_sleap_files_fit_the_parameters_of_the_metres_set(tmp_path):
    metres = metres_set(tmp_path / "metres", runs=RUNS, params=TRUTH)
    reference = fit(metres, tmp_path / "fit-metres")
    for name in FREE:
        lo, hi = reference["ci95"][name]
        assert lo <= TRUTH[name] <= hi, name
    assert sum(hi - lo < TRUTH[n] for n, (lo, hi) in reference["ci95"].items()) >= 2  # not all flat
    for fmt in ("deeplabcut", "sleap"):
        got = fit(tracked_set(metres, tmp_path / fmt, fmt, seed=11), tmp_path / f"fit-{fmt}")
        for name in FREE:
            lo, hi = reference["ci95"][name]
            # The same data less 5% of the frames: the estimate moves by a fraction of its interval.
            assert abs(got["parameters"][name] - reference["parameters"][name]) < 0.25 * (hi - lo), (fmt, name)
        assert got["error_percent"] == pytest.approx(reference["error_percent"], rel=0.1)
