"""Steady-gait tables and parameters held by a data set (docs/data.md): reading, checks, refusals."""

from __future__ import annotations

import dataclasses
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

from werofi_cg.measurements.dataset import DEFAULT_MARKER, DataError, load_dataset

ROOT = Path(__file__).resolve().parents[1]
DEMO = ROOT / "src" / "werofi_cg" / "data" / "demo"
HEADER = "frequency_hz,amplitude_m,bias_rad,speed_mps,speed_sd_mps"
ROWS = ["1.0,0.09,0.0,0.19,0.0095", "5.0,0.09,0.0,0.58,0.029", "2.0,0.085,0.47,0.2916,0.0146"]
TABLE = "\n".join([HEADER, *ROWS]) + "\n"
STEADY = '[[steady]]\nfile = "points.csv"\nrole = "identify"\n'


def write_set(tmp_path: Path, table: str = TABLE, manifest: str | None = None, extra: str = "") -> Path:
    (tmp_path / "points.csv").write_text(table)
    (tmp_path / "dataset.toml").write_text(manifest if manifest is not None else f'name = "t"\n{extra}{STEADY}')
    return tmp_path


def test_a_table_reads_into_frozen_rows(tmp_path):
    d = load_dataset(write_set(tmp_path), require_identify=False)
    assert d.experiments == () and len(d.steady) == 1 and d.warnings == ()
    rows = d.steady_rows
    assert [r.gait for r in rows] == [(1.0, 0.09, 0.0), (5.0, 0.09, 0.0), (2.0, 0.085, 0.47)]
    assert [r.speed_mps for r in rows] == [0.19, 0.58, 0.2916]
    assert [r.line for r in rows] == [2, 3, 4] and {r.role for r in rows} == {"identify"}
    assert rows[0].swimming_number is None and rows[0].source == ""
    assert d.steady[0].marker == DEFAULT_MARKER and not d.fixed
    with pytest.raises(dataclasses.FrozenInstanceError):
        rows[0].speed_mps = 1.0


def test_optional_columns_quoted_source_and_a_role_column(tmp_path):
    table = (
        f"{HEADER},role,swimming_number,P1_mean_w,P2_mean_w,source\n"
        '1.0,0.09,0.0,0.19,0.0095,validate,0.34,2.72,2.36,"Fig. 8, read off the plot"\n'
        "5.0,0.09,0.0,0.58,0.029,,0.2077,,,\n"
    )
    extra = '[defaults]\nmarker = [0.2, 0.01]\nalpha = 15.0\nrole = "validate"\n'
    d = load_dataset(write_set(tmp_path, table, extra=extra), require_identify=False)
    one, five = d.steady_rows
    assert (one.role, five.role) == ("validate", "identify")  # an empty cell keeps the entry's role
    assert one.source == "Fig. 8, read off the plot" and one.P2_mean_w == 2.36 and five.P1_mean_w is None
    assert d.steady[0].marker == (0.2, 0.01) and d.steady[0].cpg == {"alpha": 15.0}


def test_the_role_falls_back_to_defaults(tmp_path):
    manifest = 'name = "t"\n[defaults]\nrole = "validate"\n[[steady]]\nfile = "points.csv"\n'
    d = load_dataset(write_set(tmp_path, manifest=manifest), require_identify=False)
    assert {r.role for r in d.steady_rows} == {"validate"}


def test_a_set_without_tables_loads_as_before():
    d = load_dataset(DEMO)
    assert d.steady == () and d.steady_rows == () and not d.fixed and d.fixed.reason is None
    listed = tomllib.loads((DEMO / "dataset.toml").read_text())["experiment"]
    assert [e.name for e in d.experiments] == [e["name"] for e in listed] and d.warnings == ()


def test_tracks_and_tables_together(tmp_path):
    demo = (DEMO / "dataset.toml").read_text()
    for csv in DEMO.glob("*.csv"):
        (tmp_path / csv.name).write_text(csv.read_text())
    d = load_dataset(write_set(tmp_path, manifest=demo + "\n" + STEADY))
    assert len(d.experiments) == len(load_dataset(DEMO).experiments) and len(d.steady_rows) == 3


def test_tables_alone_are_not_identify_tracks(tmp_path):
    # Today's fit reads tracks only: a set of tables alone is refused by it, saying why.
    with pytest.raises(DataError, match=r"\[\[steady\]\] tables are not read by this command"):
        load_dataset(write_set(tmp_path))


def test_fixed_parameters_and_their_reason(tmp_path):
    extra = 'fixed_reason = "four points"\n[fixed]\nc_m = 0.01\nK_s = 2\nk1 = 1.2\n'
    d = load_dataset(write_set(tmp_path, extra=extra), require_identify=False)
    assert d.fixed.as_dict() == {"c_m": 0.01, "K_s": 2.0, "k1": 1.2} and d.fixed.reason == "four points"
    assert isinstance(d.fixed.as_dict()["K_s"], float)


def test_consistent_repeats_are_kept_with_a_warning(tmp_path):
    copy = TABLE + ROWS[0] + "\n"
    d = load_dataset(write_set(tmp_path, copy), require_identify=False)
    assert len(d.steady_rows) == 4
    assert any("line 5" in w and "line 2" in w and "counts twice" in w for w in d.warnings)
    repeat = TABLE + "1.0,0.090,0,0.20,0.0095\n"  # 0.01 apart, 0.74 combined sd: agrees
    d = load_dataset(write_set(tmp_path, repeat), require_identify=False)
    assert any("repeated measurements" in w for w in d.warnings)


def test_warnings_for_legal_but_odd_rows(tmp_path):
    table = f"{HEADER},swimming_number\n0.5,0.09,0.0,0.1,0.06,0.36\n2.0,0.09,0.0,0.3,0.015,0.40\n"
    d = load_dataset(write_set(tmp_path, table), require_identify=False)
    said = " | ".join(d.warnings)
    assert "points.csv line 2" in said and "operating range" in said  # 0.5 Hz
    assert "half the speed" in said
    assert "points.csv line 3" in said and "speed_mps / (f L) = 0.2686" in said


BAD = [
    # (table, where, what) -- each refused with one line naming file, line and column
    (
        TABLE.replace(",speed_sd_mps", "").replace(",0.0095", "").replace(",0.029", "").replace(",0.0146", ""),
        "line 1",
        "missing column 'speed_sd_mps'",
    ),
    (TABLE.replace("0.0095", ""), "line 2", "column 'speed_sd_mps' is empty"),
    (TABLE.replace("0.0095", "0"), "line 2", "'speed_sd_mps': expected the speed's standard uncertainty > 0"),
    (TABLE.replace("0.0095", "-0.01"), "line 2", "'speed_sd_mps'"),
    (TABLE.replace("5.0,", "20.0,"), "line 3", "column 'frequency_hz' = 20 Hz is outside the accepted range"),
    (TABLE.replace("0.085,", "8.5,"), "line 4", "looks like centimetres"),
    (TABLE.replace("0.47", "2.0"), "line 4", "column 'bias_rad' = 2 rad is outside the accepted range"),
    (TABLE.replace("0.58", "580"), "line 3", "millimetres per second"),
    (TABLE.replace("0.58", "0"), "line 3", "settled speed > 0"),
    (TABLE + "1.0,0.09,0.0,0.25,0.0095\n", "line 5", "also at points.csv line 2"),
    (
        TABLE.replace(HEADER, HEADER + ",role")
        .replace("0.0095", "0.0095,identify")
        .replace("0.029", "0.029,train")
        .replace("0.0146", "0.0146,"),
        "line 3",
        "column 'role' must be \"identify\" or \"validate\", got 'train'",
    ),
    (TABLE.replace("0.58", "0_58"), "line 3", "plain number"),
    (TABLE.replace("0.58", "\u0665.8"), "line 3", "plain number"),
    (TABLE.replace("0.58", "nan"), "line 3", "plain number"),
    (TABLE.replace("0.58", "inf"), "line 3", "plain number"),
    (TABLE.replace("0.58", "1e999"), "line 3", "finite number"),
    (TABLE.replace("0.58", "0x1"), "line 3", "plain number"),
    (TABLE.replace("0.58", "0,58"), "line 3", "expected 5 comma-separated fields"),
    ("# from the paper\n" + TABLE, "line 1", "comment lines"),
    (TABLE.replace(HEADER, HEADER + ",speed"), "line 1", "unknown column 'speed'"),
    (TABLE.replace(HEADER, HEADER + ",bias_rad"), "line 1", "column 'bias_rad' appears twice"),
    (HEADER + "\n", "line 1", "a header but no rows"),
    (f'{HEADER},source\n{ROWS[0]},"Fig. 8\n', "line 2", "text quoted with"),
    (f'{HEADER},source\n{ROWS[0]},"Fig." 8\n', "line 2", "text quoted with"),
    (TABLE.replace(HEADER, HEADER + ",P1_mean_w").replace("0.0095", "0.0095,2.7"), "line 2", "without 'P2_mean_w'"),
    ("", "line 1", "empty file"),
]


@pytest.mark.parametrize(("table", "where", "what"), BAD)
def test_bad_tables_are_refused_in_one_line(tmp_path, table, where, what):
    with pytest.raises(DataError) as err:
        load_dataset(write_set(tmp_path, table), require_identify=False)
    message = str(err.value)
    assert "\n" not in message and message.startswith(f"points.csv {where}:"), message
    assert what in message, message


BAD_MANIFESTS = [
    (STEADY.replace('"identify"', '"train"'), "[[steady]] #1 key 'role'", "expected \"identify\" or \"validate\""),
    (STEADY.replace("points.csv", "missing.csv"), "[[steady]] #1 key 'file'", "not found"),
    (STEADY + STEADY, "[[steady]] #2 key 'file'", "already [[steady]] #1"),
    (STEADY.replace('role = "identify"', 'weight = 2'), "[[steady]] #1 key 'weight'", "unknown key"),
    ('steady = "points.csv"\n', "key 'steady'", "expected one or more [[steady]] tables"),
    ('fixed_reason = "x"\n[fixed]\nc_q = 1.0\n' + STEADY, "[fixed] key 'c_q'", "unknown parameter"),
    ('fixed_reason = "x"\n[fixed]\nnu1 = 2.0\n' + STEADY, "[fixed] key 'nu1'", "a CPG setting"),
    ("[fixed]\nc_m = 0.01\n" + STEADY, "key 'fixed_reason'", "why [fixed] holds"),
    ('fixed_reason = "x"\n' + STEADY, "key 'fixed_reason'", "without a [fixed] table"),
    ('fixed_reason = "x"\n[fixed]\nc_m = true\n' + STEADY, "[fixed] key 'c_m'", "expected a finite number"),
    ('fixed_reason = "x"\n[fixed]\nc_m = -1.0\n' + STEADY, "[fixed] key 'c_m'", "expected a number >= 0"),
    ('fixed_reason = "x"\n[fixed]\nc_m = 1' + "0" * 400 + "\n" + STEADY, "[fixed] key 'c_m'", "beyond a float"),
    ('fixed_reason = "x"\n[defaults]\nmarker = [0.1, 0.0]\n[fixed]\nmarker_x = 0.2\n' + STEADY,
     "[fixed] key 'marker_x'", "also set by [defaults] key 'marker'"),
    ("", "key 'experiment'", "expected one or more [[experiment]] or [[steady]] tables"),
]  # fmt: skip


@pytest.mark.parametrize(("body", "where", "what"), BAD_MANIFESTS)
def test_bad_manifests_are_refused_in_one_line(tmp_path, body, where, what):
    with pytest.raises(DataError) as err:
        load_dataset(write_set(tmp_path, manifest=f'name = "t"\n{body}'), require_identify=False)
    message = str(err.value)
    assert "\n" not in message and f"dataset.toml {where}:" in message, message
    assert what in message, message


def test_a_no_role_row_is_refused(tmp_path):
    manifest = 'name = "t"\n[[steady]]\nfile = "points.csv"\n'
    with pytest.raises(DataError, match=r"points.csv line 2: no role"):
        load_dataset(write_set(tmp_path, manifest=manifest), require_identify=False)


def test_a_command_refuses_a_bad_table_with_exit_2(tmp_path):
    write_set(tmp_path, TABLE.replace("0.029", "-0.029"))
    done = subprocess.run(
        [sys.executable, "-m", "werofi_cg.identify", str(tmp_path), "--out", str(tmp_path / "out")],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 2 and done.stdout == ""
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and "points.csv line 3" in lines[0] and "'speed_sd_mps'" in lines[0], done.stderr
    assert not (tmp_path / "out").exists()
