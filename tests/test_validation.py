"""MODEL.md Sec. 9 ranges, clock and unit slips, unsafe names: refused in one line, or warned."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from test_dataset import MANIFEST, to_csv, track_csv, write_set

from werofi_cg import simulate
from werofi_cg.errors import UsageError
from werofi_cg.measurements.dataset import DataError, load_dataset
from werofi_cg.model import ranges

ROOT = Path(__file__).resolve().parents[1]
LONG = track_csv(duration=12.0)  # inside the operating duration, so only the edit under test warns
T12 = np.arange(0.0, 12.0 + 1e-9, 0.02)


def long_set(root: Path, manifest: str = MANIFEST, f1: str = LONG) -> Path:
    return write_set(root, manifest, {"f1.00.csv": f1, "turn.csv": track_csv(duration=12.0, extra=True)})


# --------------------------------------------------------------------------- the table


def test_check_refuses_warns_and_accepts():
    assert ranges.check("frequency", 2.0, "--frequency") is None
    assert "operating range 1-5 Hz" in ranges.check("frequency", 0.5, "--frequency")
    with pytest.raises(UsageError, match=r"^--frequency = 20 Hz is outside the accepted range 0.1-15 Hz$"):
        ranges.check("frequency", 20.0, "--frequency")
    with pytest.raises(UsageError, match="finite"):
        ranges.check("bias", math.nan, "--bias")
    assert "|value| <= 0.5 rad" in ranges.check("bias", -0.6, "--bias")
    with pytest.raises(UsageError, match="centimetres"):
        ranges.check("amplitude", 8.5, "--amplitude")
    with pytest.raises(DataError, match=r"^m\.toml key 'a': .*millimetres"):
        ranges.check("amplitude", 85.0, "a", lambda m: DataError("m.toml", "key 'a'", m))
    assert ranges.equivalent_amplitude(0.66) == pytest.approx(0.085)
    assert ranges.check_marker((0.1315, 0.0), "marker") is None
    assert "outside the head" in ranges.check_marker((0.3, 0.0), "marker")
    with pytest.raises(UsageError, match="distance from the head CM"):
        ranges.check_marker((0.7, 0.0), "marker")


# --------------------------------------------------------------------------- data sets: refused

# (manifest edit old -> new, fragments of the one-line message, which starts with the manifest)
REFUSED_KEYS = {
    "frequency 20 Hz": (("frequency_hz = 1.0", "frequency_hz = 20.0"),
                        ["#1 (f1.00) key 'frequency_hz'", "accepted range 0.1-15 Hz"]),
    "amplitude 0.3 m": (("frequency_hz = 1.0", "frequency_hz = 1.0\namplitude_m = 0.3"),
                        ["key 'amplitude_m'", "accepted range 0.005-0.2 m"]),
    "amplitude in mm": (("frequency_hz = 1.0", "frequency_hz = 1.0\namplitude_m = 85.0"),
                        ["key 'amplitude_m'", "millimetres"]),
    "bias 2 rad": (("bias_rad = 0.47", "bias_rad = 2.0"), ["#2 (turn) key 'bias_rad'", "|value| <= 1.571"]),
    "default bias": (("bias_rad = 0.0\n", "bias_rad = 3.0\n"), ["[defaults] key 'bias_rad'", "accepted"]),
    "gamma 50": (("gamma = [0.5, 0.4]", "gamma = [50.0, 0.4]"),
                 ["#2 (turn) key 'gamma'", "equivalent tail-tip amplitude", "accepted range"]),
    "marker 0.7 m": (("marker = [0.2, 0.01]", "marker = [0.7, 0.0]"),
                     ["key 'marker'", "distance from the head CM", "0-0.5 m"]),
    "nu1 1e6": (("delta12 = -0.5", "nu1 = 1e6"), ["key 'nu1'", "accepted range 0.1-15 Hz"]),
    "nu2 1e6": (("delta12 = -0.5", "nu2 = 1e6"), ["key 'nu2'", "accepted"]),
    "gamma1 50": (("delta12 = -0.5", "gamma1 = 50.0"), ["key 'gamma1'", "accepted"]),
    "alpha 0": (("delta12 = -0.5", "alpha = 0.0"), ["key 'alpha'", "never starts", "alpha > 0"]),
    "alpha negative": (("delta12 = -0.5", "alpha = -1.0"), ["key 'alpha'", "alpha > 0"]),
    "coupling 1e6": (("delta12 = -0.5", "delta12 = 1e6"), ["key 'delta12'", "accepted"]),
    "phase in degrees": (("delta12 = -0.5", "mu12 = 100.0"), ["key 'mu12'", "accepted"]),
    "t0_s 1e9": (("t0_s = 0.5", "t0_s = 1e9"), ["#2 (turn) key 't0_s'", "|t0_s| <= 3600"]),
    "t0_s -1e9": (("t0_s = 0.5", "t0_s = -1e9"), ["key 't0_s'", "3600"]),
    "t0_s after the track": (("t0_s = 0.5", "t0_s = 20.0"), ["key 't0_s'", "not before the last sample"]),
    "name with slash": (('name = "turn"', 'name = "a/b"'), ["key 'name'", "not safe as a file name"]),
    "name with backslash": (('name = "turn"', 'name = "a\\\\b"'), ["key 'name'", "not safe"]),
    "name dotdot": (('name = "turn"', 'name = ".."'), ["key 'name'", "not safe"]),
    "name control": (('name = "turn"', 'name = "a\\tb"'), ["key 'name'", "control characters"]),
    "name newline": (('name = "turn"', 'name = "a\\nb"'), ["key 'name'", "not safe"]),
    "name too long": (('name = "turn"', f'name = "{"n" * 101}"'), ["key 'name'", "101 characters", "at most 100"]),
    "rate contradicts times": (("sample_rate_hz = 50.0", "sample_rate_hz = 50000.0"),
                               ["f1.00.csv lines 2-602", "sample_rate_hz = 50000"]),
}  # fmt: skip


@pytest.mark.parametrize("case", REFUSED_KEYS, ids=list(REFUSED_KEYS))
def test_out_of_range_settings_refused_in_one_line(tmp_path, case):
    (old, new), fragments = REFUSED_KEYS[case]
    assert old in MANIFEST
    with pytest.raises(DataError) as info:
        load_dataset(long_set(tmp_path, MANIFEST.replace(old, new, 1)))
    message = str(info.value)
    assert "\n" not in message and len(message) < 400
    for fragment in fragments:
        assert fragment in message


REFUSED_TRACKS = {
    "epoch seconds": (to_csv(t=T12 + 1.7e9, x=-0.15 * T12, y=0 * T12), ["lines 2-602", "epoch", "seconds"]),
    "milliseconds": (to_csv(t=1000 * T12, x=-0.15 * T12, y=0 * T12), ["lines 2-602", "milliseconds"]),
    "longer than an hour": (to_csv(t=np.arange(0.0, 4000.0, 0.5), x=0.0 * np.arange(8000), y=0 * np.arange(8000.0)),
                            ["duration", "accepted range"]),
    "four samples": (to_csv(t=np.arange(4.0), x=np.arange(4.0) * -0.15, y=np.zeros(4)),
                     ["lines 2-5", "at least 5 data rows", "got 4"]),
}  # fmt: skip


@pytest.mark.parametrize("case", REFUSED_TRACKS, ids=list(REFUSED_TRACKS))
def test_tracks_in_the_wrong_clock_or_too_short_refused(tmp_path, case):
    text, fragments = REFUSED_TRACKS[case]
    manifest = MANIFEST.replace("sample_rate_hz = 50.0\n", "")  # the step alone decides here
    with pytest.raises(DataError) as info:
        load_dataset(long_set(tmp_path, manifest, f1=text))
    message = str(info.value)
    assert message.startswith("f1.00.csv ") and "\n" not in message
    for fragment in fragments:
        assert fragment in message


# --------------------------------------------------------------------------- data sets: warned


def warnings_of(root: Path) -> tuple[str, ...]:
    ds = load_dataset(root)
    own = tuple(w for e in ds.experiments for w in e.warnings)
    assert ds.warnings[: len(own)] == own  # the experiments' own, then the set's
    return ds.warnings


def test_a_clean_long_set_has_no_warnings(tmp_path):
    assert warnings_of(long_set(tmp_path)) == ()


def test_short_runs_warn(tmp_path):
    (w1, w2) = warnings_of(write_set(tmp_path))  # 3 s tracks
    assert w1.startswith("f1.00.csv: the track's duration") and "operating range 10-60 s" in w1
    assert w2.startswith("turn.csv")


WARNED = {
    "frequency 0.5 Hz": (("frequency_hz = 1.0", "frequency_hz = 0.5"), None,
                         "key 'frequency_hz': frequency_hz = 0.5 Hz"),
    "amplitude 0.1 m": (("frequency_hz = 1.0", "frequency_hz = 1.0\namplitude_m = 0.1"), None, "operating range 0.055"),
    "bias 0.6": (("bias_rad = 0.47", "bias_rad = 0.6"), None, "#2 (turn) key 'bias_rad'"),
    "marker off the head": (("marker = [0.2, 0.01]", "marker = [0.3, 0.01]"), None, "outside the head"),
    "sample rate 20% off": (("sample_rate_hz = 50.0", "sample_rate_hz = 60.0"), None, "not the 60 Hz"),
    "never moves": (None, to_csv(t=T12, x=0.001 * np.sin(T12), y=0 * T12), "f1.00.csv: the track never moves"),
    "starts at 100 s": (None, to_csv(t=T12 + 100, x=-0.15 * T12, y=0 * T12), "starts at 100 s, 100 s after"),
    "a gap": (None, to_csv(t=T12[(T12 < 5) | (T12 > 7)], x=-0.15 * T12[(T12 < 5) | (T12 > 7)],
                           y=0 * T12[(T12 < 5) | (T12 > 7)]), "1 gap(s) in column 't'"),
    "same file twice": (('file = "turn.csv"', 'file = "f1.00.csv"'), None, "read the same file f1.00.csv"),
}  # fmt: skip


@pytest.mark.parametrize("case", WARNED, ids=list(WARNED))
def test_suspicious_but_legal_data_warn(tmp_path, case):
    edit, csv, fragment = WARNED[case]
    manifest = MANIFEST if edit is None else MANIFEST.replace(*edit, 1)
    found = warnings_of(long_set(tmp_path, manifest, f1=LONG if csv is None else csv))
    # One warning, or one per file where a [defaults] value applies to both.
    assert len(found) == (2 if "rate" in case else 1), found
    assert fragment in found[0] and all("\n" not in w for w in found)


# --------------------------------------------------------------------------- simulate


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"frequency": 20.0}, "frequency = 20 Hz is outside the accepted range 0.1-15 Hz"),
        ({"amplitude": 0.3}, "amplitude = 0.3 m is outside the accepted range"),
        ({"amplitude": 8.5}, "looks like centimetres"),
        ({"bias": 2.0}, "bias = 2 rad is outside the accepted range"),
        ({"gamma": (50.0, 40.0)}, "gamma[0] = 50 rad (equivalent tail-tip amplitude)"),
        ({"nu1": 1e6}, "nu1 = 1e+06 Hz"),
        ({"alpha": 0.0}, "never starts"),
        ({"marker_x": 0.7}, "distance from the head CM"),
        ({"duration": 4000.0}, "duration = 4000 s is outside the accepted range"),
        ({"duration": 200.0, "step": 1e-6}, "2e+08 RK4 steps; at most 1e+08"),
        ({"duration": 2000.0, "step": 1e-4}, "GiB; at most 1 GiB"),
        ({"duration": 100.0, "rate": 1e7}, "1e+09 output samples"),
    ],
)
def test_simulate_refuses_out_of_range_and_huge_runs_before_work(kwargs, message):
    with pytest.raises(UsageError) as info:
        simulate(**kwargs)
    assert message in str(info.value) and "\n" not in str(info.value)


def test_simulate_warns_between_the_ranges():
    swim = simulate(frequency=0.5, duration=4.0)
    assert len(swim.warnings) == 2
    assert "frequency = 0.5 Hz is outside the operating range 1-5 Hz" in swim.warnings[0]
    assert "duration = 4 s is outside the operating range 10-60 s" in swim.warnings[1]
    assert simulate(duration=10.0).warnings == ()


def test_simulate_cli_refuses_out_of_range_in_one_line(tmp_path):
    out = tmp_path / "x.csv"
    done = subprocess.run(
        [sys.executable, "-m", "werofi_cg.simulate", "--frequency", "20", "--out", str(out)],
        cwd=ROOT,
        capture_output=True,
        text=True,
    )
    assert done.returncode == 2 and "accepted range 0.1-15 Hz" in done.stderr
    assert len(done.stderr.strip().splitlines()) == 1 and not out.exists()


@pytest.mark.parametrize("case", ["starts at 100 s", "same file twice"])
def test_warnings_reach_the_output_and_fit_json(tmp_path, case):
    import json

    edit, csv, fragment = WARNED[case]
    manifest = MANIFEST if edit is None else MANIFEST.replace(*edit, 1)
    data = long_set(tmp_path / "set", manifest, f1=LONG if csv is None else csv)
    fixed = [a for n in ("c_f0", "c_f12", "c_f3", "c_d0", "c_d12") for a in ("--fix", f"{n}=0.5")]
    cmd = [sys.executable, "-m", "werofi_cg.identify", str(data), "--out", str(tmp_path / "fit"), "--quiet", *fixed]
    done = subprocess.run(cmd, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert any(fragment in line and "warning" in line for line in done.stderr.splitlines()), done.stderr
    assert any(fragment in w for w in json.loads((tmp_path / "fit" / "fit.json").read_text())["warnings"])
