"""Tests of the measurement-data reader (DATA.md) and the speed estimator."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from werofi_cg.measurements.dataset import DataError, Experiment, load_dataset

MANIFEST = """\
name = "pool-test"

[defaults]
bias_rad = 0.0
sample_rate_hz = 50.0

[[experiment]]
name = "f1.00"
file = "f1.00.csv"
frequency_hz = 1.0
role = "identify"

[[experiment]]
name = "turn"
file = "turn.csv"
frequency_hz = 2.0
role = "validate"
gamma = [0.5, 0.4]
bias_rad = 0.47
marker = [0.2, 0.01]
heading0_rad = 0.1
t0_s = 0.5
delta12 = -0.5
"""


def to_csv(**cols: np.ndarray) -> str:
    """Columns as CSV text, header first."""
    rows = (",".join(f"{v:.6f}" for v in row) for row in zip(*cols.values()))
    return ",".join(cols) + "\n" + "\n".join(rows) + "\n"


def track_csv(duration: float = 3.0, rate: float = 50.0, extra: bool = False, scale: float = 1.0) -> str:
    """A smooth swim, x = -0.15 t + 0.01 sin(2 pi 2 t), as CSV text."""
    t = np.arange(0.0, duration + 0.5 / rate, 1.0 / rate)
    x = scale * (-0.15 * t + 0.01 * np.sin(2 * np.pi * 2 * t))
    y = scale * 0.002 * np.sin(2 * np.pi * t)
    if not extra:
        return to_csv(t=t, x=x, y=y)
    one = np.ones_like(t)
    return to_csv(
        t=t,
        x=x,
        y=y,
        speed=0.15 * one,
        A1=np.sin(t),
        A2=np.cos(t),
        P1=0.1 * one,
        P2=0.2 * one,
    )


def write_set(root: Path, manifest: str = MANIFEST, csvs: dict[str, str] | None = None) -> Path:
    """Write a manifest and CSVs (default: the two good ones) into ``root``."""
    root.mkdir(parents=True, exist_ok=True)
    (root / "dataset.toml").write_text(manifest)
    if csvs is None:
        csvs = {"f1.00.csv": track_csv(), "turn.csv": track_csv(extra=True)}
    for name, text in csvs.items():
        (root / name).write_text(text)
    return root


def edit_csv(text: str, line: int, new: str) -> str:
    """Replace 1-based line ``line`` of a CSV text."""
    lines = text.splitlines()
    lines[line - 1] = new
    return "\n".join(lines) + "\n"


# --------------------------------------------------------------------------- valid


def test_valid_set_loads_with_values_and_defaults(tmp_path: Path) -> None:
    root = write_set(tmp_path / "ds")
    ds = load_dataset(root)
    assert ds.name == "pool-test"
    assert ds.root == root
    assert [e.name for e in ds.experiments] == ["f1.00", "turn"]
    assert [e.name for e in ds.identify] == ["f1.00"]
    assert [e.name for e in ds.validate] == ["turn"]

    plain, turn = ds.experiments
    assert plain.file == root / "f1.00.csv"
    assert plain.role == "identify"
    assert plain.frequency_hz == 1.0
    assert plain.amplitude_m == 0.085 and plain.gamma is None
    assert plain.bias_rad == 0.0
    assert plain.marker == (0.1315, 0.0)
    assert plain.heading0_rad == 0.0 and plain.t0_s == 0.0
    assert plain.cpg == {}
    assert plain.t.shape == plain.x.shape == plain.y.shape == (151,)
    assert plain.t[0] == 0.0 and plain.t[-1] == pytest.approx(3.0)
    assert plain.x[1] == pytest.approx(-0.003 + 0.01 * np.sin(0.08 * np.pi), abs=1e-6)
    assert plain.speed is None and plain.A1 is None and plain.P2 is None
    assert not plain.t.flags.writeable

    assert turn.amplitude_m is None and turn.gamma == (0.5, 0.4)
    assert turn.bias_rad == 0.47
    assert turn.marker == (0.2, 0.01)
    assert turn.heading0_rad == 0.1 and turn.t0_s == 0.5
    assert turn.cpg == {"delta12": -0.5}
    assert turn.speed is not None and np.allclose(turn.speed, 0.15)
    assert turn.A1 is not None and turn.A1[-1] == pytest.approx(np.sin(3.0), abs=1e-6)
    assert turn.P2 is not None and np.allclose(turn.P2, 0.2)

    by_file = load_dataset(str(root / "dataset.toml"))
    assert [e.name for e in by_file.experiments] == ["f1.00", "turn"]


def test_defaults_apply_and_experiment_gamma_replaces_default_amplitude(
    tmp_path: Path,
) -> None:
    manifest = MANIFEST.replace("bias_rad = 0.0\n", 'bias_rad = 0.1\namplitude_m = 0.07\nrole = "identify"\n').replace(
        'role = "identify"\n\n[[experiment]]', "\n[[experiment]]"
    )
    plain, turn = load_dataset(write_set(tmp_path, manifest)).experiments
    assert plain.amplitude_m == 0.07 and plain.bias_rad == 0.1
    assert plain.role == "identify"
    assert turn.amplitude_m is None and turn.gamma == (0.5, 0.4)


def test_validate_only_set_loads_when_identify_not_required(tmp_path: Path) -> None:
    manifest = MANIFEST.replace('role = "identify"', 'role = "validate"')
    root = write_set(tmp_path, manifest)
    with pytest.raises(DataError, match=r"dataset\.toml key 'role'.*identify"):
        load_dataset(root)
    assert len(load_dataset(root, require_identify=False).validate) == 2


def test_experiment_defaults_amplitude_when_neither_given() -> None:
    t = np.linspace(0.0, 1.0, 11)
    e = Experiment(name="e", file=Path("e.csv"), role="identify", frequency_hz=2.0, t=t, x=t, y=t)
    assert e.amplitude_m == 0.085 and e.gamma is None
    with pytest.raises(ValueError, match="not both"):
        Experiment(
            name="e",
            file=Path("e.csv"),
            role="identify",
            frequency_hz=2.0,
            amplitude_m=0.05,
            gamma=(0.1, 0.1),
            t=t,
            x=t,
            y=t,
        )


# --------------------------------------------------------------------------- manifest

# (manifest edit: old -> new, fragments the one-line message must contain)
BAD_MANIFESTS = {
    "invalid toml": (("frequency_hz = 1.0", "frequency_hz = "), ["line 10", "TOML"]),
    "missing name": (('name = "pool-test"\n', ""), ["key 'name'", "missing"]),
    "name not string": (('name = "pool-test"', "name = 3"), ["key 'name'", "string"]),
    "unknown top key": (("[defaults]", "colour = 1\n[defaults]"),
                        ["key 'colour'", "allowed keys: name, defaults, experiment"]),
    "unknown defaults key": (("bias_rad = 0.0", "bias = 0.0"),
                             ["[defaults] key 'bias'", "allowed keys", "bias_rad"]),
    "name in defaults": (("bias_rad = 0.0", 'name = "x"'),
                         ["[defaults] key 'name'", "allowed keys"]),
    "unknown experiment key": (('file = "f1.00.csv"', 'file = "f1.00.csv"\nfreq = 1'),
                               ["[[experiment]] #1 (f1.00) key 'freq'", "frequency_hz"]),
    "string frequency": (("frequency_hz = 1.0", 'frequency_hz = "1.0"'),
                         ["#1 (f1.00) key 'frequency_hz'", "number", "str '1.0'"]),
    "bool frequency": (("frequency_hz = 1.0", "frequency_hz = true"),
                       ["key 'frequency_hz'", "number", "bool"]),
    "nan frequency": (("frequency_hz = 1.0", "frequency_hz = nan"),
                      ["key 'frequency_hz'", "finite"]),
    "zero frequency": (("frequency_hz = 1.0", "frequency_hz = 0"),
                       ["key 'frequency_hz'", "> 0", "got 0"]),
    "negative frequency": (("frequency_hz = 1.0", "frequency_hz = -1.0"),
                           ["key 'frequency_hz'", "> 0"]),
    "missing frequency": (("frequency_hz = 1.0\n", ""),
                          ["#1 (f1.00) key 'frequency_hz'", "missing"]),
    "zero amplitude": (("frequency_hz = 1.0", "frequency_hz = 1.0\namplitude_m = 0.0"),
                       ["#1 (f1.00) key 'amplitude_m'", "> 0"]),
    "amplitude in cm": (("frequency_hz = 1.0", "frequency_hz = 1.0\namplitude_m = 8.5"),
                        ["key 'amplitude_m'", "centimetres; expected metres"]),
    "bad role": (('role = "identify"', 'role = "train"'),
                 ["#1 (f1.00) key 'role'", '"identify" or "validate"']),
    "missing role": (('role = "identify"\n', ""), ["#1 (f1.00) key 'role'", "missing"]),
    "marker one number": (("marker = [0.2, 0.01]", "marker = [0.2]"),
                          ["#2 (turn) key 'marker'", "two numbers"]),
    "marker string": (("marker = [0.2, 0.01]", 'marker = [0.2, "a"]'),
                      ["key 'marker'", "two numbers"]),
    "marker not list": (("marker = [0.2, 0.01]", "marker = 0.2"),
                        ["key 'marker'", "two numbers"]),
    "gamma negative": (("gamma = [0.5, 0.4]", "gamma = [0.5, -0.4]"),
                       ["#2 (turn) key 'gamma'", "two numbers > 0"]),
    "gamma three": (("gamma = [0.5, 0.4]", "gamma = [0.5, 0.4, 0.3]"),
                    ["key 'gamma'", "two numbers > 0"]),
    "amplitude and gamma": (("gamma = [0.5, 0.4]", "gamma = [0.5, 0.4]\namplitude_m = 0.05"),
                            ["#2 (turn) key 'gamma'", "both 'amplitude_m' and 'gamma'"]),
    "amplitude and gamma in defaults": (
        ("bias_rad = 0.0", "amplitude_m = 0.05\ngamma = [0.5, 0.4]"),
        ["[defaults] key 'gamma'", "both"]),
    "string cpg override": (("delta12 = -0.5", 'delta12 = "x"'),
                            ["#2 (turn) key 'delta12'", "number"]),
    "duplicate names": (('name = "turn"', 'name = "f1.00"'),
                        ["#2 (f1.00) key 'name'", "duplicate", "#1"]),
    "missing csv": (('file = "turn.csv"', 'file = "nope.csv"'),
                    ["#2 (turn) key 'file'", "'nope.csv' not found"]),
    "defaults not table": (("[defaults]\nbias_rad = 0.0\nsample_rate_hz = 50.0\n",
                            "defaults = 3\n"), ["key 'defaults'", "table"]),
}  # fmt: skip


@pytest.mark.parametrize("case", BAD_MANIFESTS, ids=list(BAD_MANIFESTS))
def test_bad_manifest_raises_one_line_error(tmp_path: Path, case: str) -> None:
    (old, new), fragments = BAD_MANIFESTS[case]
    assert old in MANIFEST
    root = write_set(tmp_path, MANIFEST.replace(old, new, 1))
    with pytest.raises(DataError) as info:
        load_dataset(root)
    message = str(info.value)
    assert "\n" not in message
    assert message.startswith(str(root / "dataset.toml"))
    for fragment in fragments:
        assert fragment in message


def test_missing_manifest(tmp_path: Path) -> None:
    with pytest.raises(DataError, match=r"dataset\.toml: manifest not found"):
        load_dataset(tmp_path)
    with pytest.raises(DataError, match=r"other\.toml: manifest not found"):
        load_dataset(tmp_path / "other.toml")


def test_no_experiment(tmp_path: Path) -> None:
    manifest = MANIFEST[: MANIFEST.index("[[experiment]]")]
    with pytest.raises(DataError, match=r"dataset\.toml key 'experiment'.*\[\[experiment\]\]"):
        load_dataset(write_set(tmp_path, manifest))


# --------------------------------------------------------------------------- CSV

GOOD = track_csv()
T3 = np.arange(0.0, 3.01, 0.02)
HEADER_ONLY = "t,x,y\n"
# (CSV text for f1.00.csv, fragments after the file name)
BAD_CSVS = {
    "empty": ("", ["line 1", "header"]),
    "no header": (GOOD.split("\n", 1)[1], ["line 1", "no header"]),
    "missing column": (edit_csv(GOOD, 1, "t,x,speed"), ["line 1", "missing column 'y'"]),
    "unknown column": (edit_csv(GOOD, 1, "t,x,y,z"),
                       ["line 1", "unknown column 'z'", "t,x,y,speed,A1,A2,P1,P2"]),
    "duplicate column": (edit_csv(GOOD, 1, "t,x,x"), ["line 1", "'x' appears twice"]),
    "too few fields": (edit_csv(GOOD, 17, "0.300000,-0.045"),
                       ["line 17", "expected 3 comma-separated fields", "got 2"]),
    "too many fields": (edit_csv(GOOD, 17, "0.300000,-0.045,0,1"), ["line 17", "got 4"]),
    "non-numeric": (edit_csv(GOOD, 17, "0.300000,abc,0"),
                    ["line 17", "column 'x' must be a number", "'abc'"]),
    "empty field": (edit_csv(GOOD, 17, "0.300000,,0"), ["line 17", "column 'x'"]),
    "nan": (edit_csv(GOOD, 17, "0.300000,-0.045,nan"),
            ["line 17", "column 'y' must be a finite number", "'nan'"]),
    "inf": (edit_csv(GOOD, 17, "0.300000,inf,0"), ["line 17", "column 'x'", "finite"]),
    "decreasing time": (edit_csv(GOOD, 17, "0.100000,-0.045,0"),
                        ["line 17", "column 't' must be strictly increasing",
                         "(0.100000 after 0.280000)"]),
    "duplicate time": (edit_csv(GOOD, 17, "0.280000,-0.045,0"),
                       ["line 17", "strictly increasing", "(duplicate time 0.280000)"]),
    "header only": (HEADER_ONLY, ["line 1", "at least 2 data rows"]),
    "short": (track_csv(duration=1.5), ["lines 2-77", "1.5 tail beats", "at least 2"]),
    "millimetre spread": (track_csv(scale=1000.0),
                          ["lines 2-152", "column 'x'", "looks like millimetres; expected metres"]),
    "millimetre step": (to_csv(t=T3, x=5 * np.sin(2 * np.pi * 3 * T3), y=0 * T3),
                        ["lines 2-152", "median", "looks like millimetres; expected metres"]),
}  # fmt: skip


@pytest.mark.parametrize("case", BAD_CSVS, ids=list(BAD_CSVS))
def test_bad_csv_raises_one_line_error(tmp_path: Path, case: str) -> None:
    text, fragments = BAD_CSVS[case]
    root = write_set(tmp_path, csvs={"f1.00.csv": text, "turn.csv": track_csv()})
    with pytest.raises(DataError) as info:
        load_dataset(root)
    message = str(info.value)
    assert "\n" not in message
    assert message.startswith("f1.00.csv ")
    for fragment in fragments:
        assert fragment in message


def test_bad_speed_column(tmp_path: Path) -> None:
    text = track_csv(extra=True)
    negative = edit_csv(text, 5, "0.060000,-0.009,0.0007,-0.1,0,0,0,0")
    root = write_set(tmp_path, csvs={"f1.00.csv": GOOD, "turn.csv": negative})
    with pytest.raises(DataError, match=r"^turn\.csv line 5: column 'speed' must be >= 0"):
        load_dataset(root)
    mm = text.replace(",0.150000,", ",150.000000,")
    write_set(tmp_path, csvs={"turn.csv": mm})
    with pytest.raises(DataError, match=r"^turn\.csv lines 2-152: column 'speed'.*m/s"):
        load_dataset(root)


def test_blank_lines_and_bom_are_tolerated(tmp_path: Path) -> None:
    text = "\ufeff" + edit_csv(GOOD, 30, "") + "\n\n"
    root = write_set(tmp_path, csvs={"f1.00.csv": text, "turn.csv": GOOD})
    plain = load_dataset(root).experiments[0]
    assert plain.t.size == 150


# --------------------------------------------------------------------------- speed


def test_public_names_stay_importable_from_dataset() -> None:
    # The reader is split into manifest.py and tracks.py; callers import from dataset.
    from werofi_cg.measurements import dataset
    from werofi_cg.model.compiled import compiled

    for name in dataset.__all__:
        assert getattr(dataset, name) is not None
    assert dataset.MANIFEST == "dataset.toml" and dataset.DEFAULT_MARKER == (0.1315, 0.0)
    assert dataset.DEFAULT_AMPLITUDE_M == compiled().a_ref  # from the manifest, not a literal
