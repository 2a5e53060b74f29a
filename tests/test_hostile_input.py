"""No input can hang a command or blow it up, nonsense is named, suspicious input warns (issue 27, items 9-17).

Each refusal is the command line run as a user would: exit code 2, one line on stderr
naming the option, file, line or key, no traceback, every file of the work folder
unchanged, and it comes before the work (the bounds are checked before any array or
simulation, so a case takes the command's start-up time, not the minutes or the memory
the input asks for). Suspicious-but-legal input is read and warned about.
"""

from __future__ import annotations

import json
import os
import resource
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from hostile import BASELINE, QUICK_FIT, ROOT, assert_refused, cli, snapshot, warnings_in

from werofi_cg.measurements.dataset import DataError, load_dataset
from werofi_cg.measurements.synth import Spec, make_dataset

HUGE = "9" * 400


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    runs = [Spec("f2.00", 2.0, duration=6.0), Spec("f3.00", 3.0, duration=6.0)]
    return make_dataset(tmp_path_factory.mktemp("data") / "set", runs, {}, noise=0.001, seed=3, speed_column=False)


@pytest.fixture
def work(tmp_path):
    w = tmp_path / "work"
    (w / "sentinel").mkdir(parents=True)
    (w / "sentinel" / "keep.txt").write_text("beside --out\n")
    return w


def copy_set(dataset: Path, to: Path, manifest=None, csv=None) -> Path:
    """A copy of the two-run set with its manifest and f2.00.csv edited by ``manifest(text)``, ``csv(text)``."""
    to.mkdir(parents=True)
    text = (dataset / "dataset.toml").read_text()
    (to / "dataset.toml").write_text(manifest(text) if manifest else text)
    for name in ("f2.00.csv", "f3.00.csv"):
        body = (dataset / name).read_text()
        (to / name).write_text(csv(body) if csv and name == "f2.00.csv" else body)
    return to


def key_edit(old: str, new: str):
    def edit(text: str) -> str:
        assert old in text, (old, text)
        return text.replace(old, new, 1)

    return edit


def line_edit(number: int, change):
    def edit(text: str) -> str:
        lines = text.splitlines()
        lines[number - 1] = change(lines[number - 1])
        return "\n".join(lines) + "\n"

    return edit


def cell(column: int, value: str):
    return lambda line: ",".join(value if i == column else c for i, c in enumerate(line.split(",")))


def refused_quickly(done: subprocess.CompletedProcess, started: float, *fragments: str, limit: float = 60) -> str:
    err = assert_refused(done, *fragments)
    assert time.perf_counter() - started < limit  # before the work: start-up time, not the work asked for
    return err


# --------------------------------------------------------------------------- bounded before the work

SWEEP = ["--amplitude", "0.07", "--max-duration", "10", "--workers", "1"]
BOUNDS = [
    ("sweep", ["--frequency", "1:5:100000000", *SWEEP], {}, ["--frequency", "on one axis alone", "WEROFI_MAX_GAITS"]),
    ("sweep", ["--frequency", "1:5:99999999999999", *SWEEP], {}, ["on one axis alone"]),
    # One argument holds at most 128 kB: a long list under a lowered bound stands for the 100001 values.
    ("sweep", ["--frequency", ",".join(["2"] * 1001), *SWEEP], {"WEROFI_MAX_GAITS": "1000"}, ["listed on one axis"]),
    ("sweep", ["--frequency", "1:5:400", "--amplitude", "0.055:0.09:300"], {}, ["1.2e+05 gaits", "of compiled work"]),
    ("sweep", ["--frequency", "1:5:20", *SWEEP], {"WEROFI_MAX_GAITS": "10"}, ["at most 10 are accepted"]),
    ("sweep", ["--frequency", "3", *SWEEP], {"WEROFI_MAX_GAITS": "many"}, ["environment variable WEROFI_MAX_GAITS"]),
    ("sweep", ["--frequency", "3", "--amplitude", "0.07", "--workers", "100000"], {}, ["--workers 100000", "cores"]),
    ("sweep", ["--frequency", "3", "--amplitude", "0.07", "--scheduler", "local:100000"], {}, ["local:N", "cores"]),
    ("synth", ["--experiment", "f=2,duration=30", "--rate", "1e9"], {}, ["3e+10 rows", "WEROFI_MAX_ROWS"]),
    ("synth", ["--experiment", "f=2,duration=30", "--rate", "1e300"], {}, ["rows"]),
    ("simulate", ["--rate", "1e9"], {}, ["output samples"]),
    ("identify", ["--bootstrap", "1000000000"], {}, ["--bootstrap", "1e+09 refits", "WEROFI_MAX_BOOTSTRAP"]),
    ("identify", ["--multistart", "1000000000"], {}, ["--multistart", "TiB", "WEROFI_MAX_MULTISTART"]),
]


@pytest.mark.parametrize(
    ("command", "extra", "env", "fragments"), BOUNDS, ids=[f"{c}:{' '.join(e)[:40]}" for c, e, _, _ in BOUNDS]
)
def test_every_size_is_bounded_before_the_work(work, dataset, command, extra, env, fragments):
    out = work / "out"
    args = {"identify": [str(dataset), "--out", str(out), "--quiet"], "synth": ["--out", str(out)]}.get(command, [])
    if command == "sweep":
        args = ["--out", str(out)]
    before = snapshot(work)
    started = time.perf_counter()
    refused_quickly(cli(command, *args, *extra, env=env, timeout=120), started, *fragments)
    assert snapshot(work) == before


@pytest.mark.parametrize(
    ("env", "fragments"),
    [
        ({"WEROFI_MAX_ROWS": "100"}, ["f2.00.csv", "rows", "WEROFI_MAX_ROWS"]),
        ({"WEROFI_MAX_FILE_BYTES": "1000"}, ["f2.00.csv", "bytes", "WEROFI_MAX_FILE_BYTES"]),
        ({"WEROFI_MAX_EXPERIMENTS": "1"}, ["key 'experiment'", "2 experiments", "WEROFI_MAX_EXPERIMENTS"]),
    ],
)
def test_tracks_are_bounded_before_they_are_read(work, dataset, env, fragments):
    before = snapshot(work)
    done = cli("identify", str(dataset), "--out", str(work / "out"), "--quiet", env=env)
    assert_refused(done, *fragments)
    assert snapshot(work) == before


def test_a_track_of_millions_of_rows_is_refused_before_it_is_parsed(work, dataset):
    data = copy_set(dataset, work / "set")
    with open(data / "f2.00.csv", "ab") as fh:  # 2.1 million more rows (25 MB), written in a blink
        fh.write(b"".join(b"%d,0,0\n" % (10_000 + k) for k in range(2_100_000)))
    started = time.perf_counter()
    refused_quickly(cli("identify", str(data), "--out", str(work / "out"), "--quiet"), started, "f2.00.csv", "rows")


# --------------------------------------------------------------------------- effect files

EFFECTS = {
    "endless loop": ("while True:\n    pass\n", "did not finish importing (an endless loop at import?)"),  # 30 s
    "sys.exit": ("import sys\nsys.exit(0)\n", "line 2: ends the derivation at import (sys.exit(0))"),
    "os._exit": ("import os\nos._exit(0)\n", "ends the derivation at import (the process exited with code 0)"),
    "KeyboardInterrupt": ("raise KeyboardInterrupt\n", "line 1: ends the derivation at import (KeyboardInterrupt)"),
    "SystemExit in terms": (None, "ends the derivation in terms() (sys.exit(3))"),
}


@pytest.mark.parametrize(
    "case",
    [pytest.param(c, marks=[pytest.mark.slow] if c == "endless loop" else []) for c in EFFECTS],
    ids=list(EFFECTS),
)
def test_an_effect_file_that_never_returns_or_exits_is_named(work, tmp_path, case):
    source, fragment = EFFECTS[case]
    folder = work / "effects"
    folder.mkdir()
    if source is None:  # a template whose terms() ends the process
        assert cli("effect", "new", "tether_drag", "--out", str(folder)).returncode == 0
        text = (folder / "tether_drag.py").read_text()
        (folder / "rude.py").write_text(text.replace("        head = ctx.links[0]", "        raise SystemExit(3)"))
        (folder / "tether_drag.py").unlink()
        (folder / ".werofi-effect.json").unlink()
    else:
        (folder / "rude.py").write_text(source)
    before = snapshot(work)
    env = {"WEROFI_CACHE": str(tmp_path / "cache"), "WEROFI_MAX_DERIVE_SECONDS": "30"}
    started = time.perf_counter()
    done = cli("simulate", "--duration", "2", "--effects", str(folder), env=env, timeout=200)
    lines = [ln for ln in done.stderr.splitlines() if not ln.startswith("werofi_cg: deriving")]
    assert done.returncode == 2 and len(lines) == 1 and "Traceback" not in done.stderr, done.stderr
    assert str(folder / "rude.py") in lines[0] and fragment in lines[0], lines[0]
    assert time.perf_counter() - started < 150
    assert snapshot(work) == before
    assert not [p for p in (tmp_path / "cache" / "models").iterdir() if p.name.startswith(".")]  # no half model


def test_the_same_effects_folder_twice_is_refused(work):
    (work / "effects").mkdir()
    assert cli("effect", "new", "tether_drag", "--out", str(work / "effects")).returncode == 0
    before = snapshot(work)
    args = ["--effects", str(work / "effects"), "--effects", str(work / "effects") + "/"]
    assert_refused(cli("simulate", "--duration", "2", *args), "given twice", "give each folder once")
    assert snapshot(work) == before


def test_the_docs_say_an_effect_file_runs_with_the_users_rights(work):
    assert cli("effect", "new", "tether_drag", "--out", str(work)).returncode == 0
    sentence = "an effect file is python code that runs with your rights"
    assert sentence in (work / "tether_drag.py").read_text().lower().replace("\n", " ")
    assert sentence in cli("effect", "new", "--help").stdout.lower().replace("\n", " ")
    assert sentence in " ".join((ROOT / "README.md").read_text().lower().split())


# --------------------------------------------------------------------------- tracebacks where a line was due

TRACEBACKS = {
    "400-digit frequency_hz": (key_edit("frequency_hz = 2.0", f"frequency_hz = {HUGE}"), None, ["key 'frequency_hz'"]),
    "400-digit marker": (key_edit("marker = [0.1315, 0.0]", f"marker = [{HUGE}, 0.0]"), None, ["key 'marker'"]),
    "400-digit heading0_rad": (key_edit("heading0_rad = 0.0", f"heading0_rad = -{HUGE}"), None,
                               ["key 'heading0_rad'", "digits"]),
    "5000-digit t0_s": (key_edit("frequency_hz = 2.0", f"frequency_hz = 2.0\nt0_s = {'7' * 5000}"), None,
                        ["dataset.toml line", "an integer of thousands of digits"]),
    "TOML nested 100000 deep": (lambda t: t + "\ndeep = " + "[" * 100_000 + "]" * 100_000 + "\n", None,
                                ["dataset.toml"]),
    "BOM in a CSV and CRLF": (None, lambda t: "\ufeff" + t.replace("\n", "\r\n"), None),
    "experiment name of 100 emoji": (key_edit('name = "f2.00"', 'name = "' + "\U0001f41f" * 100 + '"'), None,
                                     ["key 'name'", "400 bytes in UTF-8"]),
    "file name over 255 bytes": (key_edit('file = "f2.00.csv"', 'file = "' + "f" * 300 + '.csv"'), None,
                                 ["key 'file'", "too long"]),
}  # fmt: skip


@pytest.mark.parametrize("case", TRACEBACKS, ids=list(TRACEBACKS))
def test_what_ended_in_a_traceback_is_one_line(work, dataset, case):
    manifest, csv, fragments = TRACEBACKS[case]
    data = copy_set(dataset, work / "set", manifest, csv)
    before = snapshot(work)
    done = cli("identify", str(data), "--out", str(work / "out"), "--quiet", "--fix", "nu1=3")
    if fragments is None:  # read without a word: the refusal is the --fix after the data set loaded
        assert_refused(done, "--fix nu1: each experiment's CPG comes from the data set's manifest")
    else:
        assert_refused(done, *fragments)
    assert snapshot(work) == before


FITS = {
    "400-digit c_m": ('{"parameters": {"c_m": ' + HUGE + "}}", "beyond a float's range"),
    "5000-digit c_m": ('{"parameters": {"c_m": ' + "1" * 5000 + "}}", "an integer of 5000 digits"),
    "200000 deep": ("[" * 200_000 + "]" * 200_000, "nested too deeply"),
    "1e400": ('{"parameters": {"c_m": 1e400}}', "must be a finite number, got Infinity"),
}


@pytest.mark.parametrize("case", FITS, ids=list(FITS))
def test_a_hostile_fit_file_is_one_line(work, dataset, case):
    text, fragment = FITS[case]
    (work / "fit.json").write_text(text)
    before = snapshot(work)
    done = cli("diagnose", str(dataset), "--fit", str(work / "fit.json"), "--out", str(work / "out"), "--quiet")
    assert_refused(done, "--fit", fragment)
    assert snapshot(work) == before


LONG = "d" * 300
PATHS = [
    ("identify", lambda w, ds: [str(ds), "--out", str(w / LONG)], "file name too long"),
    ("identify", lambda w, ds: [str(ds), "--out", str(w / "/".join(["d" * 250] * 20))], "too long"),
    ("identify", lambda w, ds: [str(w / LONG), "--out", str(w / "out")], "too long"),
    ("simulate", lambda w, ds: ["--duration", "2", "--out", str(w / (LONG + ".csv"))], "file name too long"),
    ("simulate", lambda w, ds: ["--duration", "2", "--out", str(w / "/".join(["d" * 250] * 20) / "s.csv")], "too long"),
    ("synth", lambda w, ds: ["--out", str(w / LONG), "--experiment", "f=2,duration=3"], "file name too long"),
    ("sweep", lambda w, ds: ["--out", str(w / LONG), "--frequency", "3", *SWEEP], "file name too long"),
    ("effect", lambda w, ds: ["new", "x", "--out", str(w / LONG)], "file name too long"),
]


@pytest.mark.parametrize(("command", "args", "fragment"), PATHS, ids=[f"{c}-{k}" for k, (c, _, _) in enumerate(PATHS)])
def test_names_and_paths_too_long_are_one_line(work, dataset, command, args, fragment):
    before = snapshot(work)
    assert_refused(cli(command, *args(work, dataset)), fragment)
    assert snapshot(work) == before


# --------------------------------------------------------------------------- full disks and file-size limits


def _limit_file_size(n_bytes: int):
    return lambda: resource.setrlimit(resource.RLIMIT_FSIZE, (n_bytes, n_bytes))


FULL = [
    ("simulate", lambda w, ds: ["--duration", "20", "--out", str(w / "out" / "s.csv")]),
    ("synth", lambda w, ds: ["--out", str(w / "out"), "--experiment", "f=2,duration=20"]),
    ("sweep", lambda w, ds: ["--out", str(w / "out"), "--frequency", "3,4", *SWEEP]),
    ("identify", lambda w, ds: [str(ds), "--out", str(w / "out"), "--quiet", *QUICK_FIT]),
]


@pytest.mark.parametrize(("command", "args"), FULL, ids=[c for c, _ in FULL])
def test_a_file_size_limit_is_one_line_and_leaves_nothing_half_written(work, dataset, command, args):
    (work / "out").mkdir()
    before = snapshot(work)
    done = cli(command, *args(work, dataset), preexec_fn=_limit_file_size(8192), timeout=300)
    # identify and sweep say what they do before the work; the error is then the one more line.
    said = [ln for ln in done.stderr.splitlines() if not ln.startswith(("sweep: ", "identif")) or "error" in ln]
    err = assert_refused(subprocess.CompletedProcess(done.args, done.returncode, "", "\n".join(said)), "(EFBIG)")
    assert "file too large" in err and done.stderr.strip().endswith(err)
    after = snapshot(work)
    added = {k: v for k, v in after.items() if k not in before}
    if command == "sweep" and added:  # whole rows to resume from, said so; no partial file
        assert "--resume" in err and (work / "out" / "rows.csv").read_text().endswith("\n")
        assert not [k for k in added if ".werofi-tmp-" in k or k.endswith(".png")]
    else:
        assert after == before, added


def _in_a_small_tmpfs(folder: Path, size: str = "48k") -> list[str] | None:
    """A prefix: a private mount namespace with a tiny tmpfs at ``folder``, listed after; None if impossible."""
    unshare = shutil.which("unshare")
    if (
        unshare is None
        or subprocess.run([unshare, "--mount", "--map-root-user", "true"], capture_output=True).returncode
    ):
        return None
    script = f'mount -t tmpfs -o size={size} tmpfs "{folder}" || exit 9; "$@"; rc=$?; '
    script += f'echo LEFT: $(ls -A "{folder}"); exit $rc'
    return [unshare, "--mount", "--map-root-user", "sh", "-c", script, "sh"]


@pytest.mark.parametrize("command", ["simulate", "synth"])
def test_a_full_disk_is_one_line_and_leaves_nothing(work, command):
    (work / "out").mkdir()
    prefix = _in_a_small_tmpfs(work / "out")
    if prefix is None:
        pytest.skip("no private mount namespace here (unshare --mount --map-root-user)")
    args = ["--duration", "40", "--out", str(work / "out" / "s.csv")] if command == "simulate" else []
    args = args or ["--out", str(work / "out" / "set"), "--experiment", "f=2,duration=40", "--rate", "200"]
    cmd = [*prefix, sys.executable, "-m", f"werofi_cg.{command}", *args]
    done = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert_refused(done, "no space left on the device (ENOSPC)")
    assert done.stdout.strip().splitlines()[-1] == "LEFT:"  # nothing in the full folder: no file, lock or staging


# --------------------------------------------------------------------------- not a file where a file was meant


def _folder(path: Path) -> None:
    path.unlink()
    path.mkdir()


def _fifo(path: Path) -> None:
    path.unlink()
    os.mkfifo(path)


def _device(path: Path) -> None:
    path.unlink()
    os.symlink("/dev/zero", path)


SPECIAL = [
    ("f2.00.csv", _folder, "f2.00.csv: is a folder, not a file"),
    ("f2.00.csv", _fifo, "f2.00.csv: is a FIFO (named pipe), not a file"),
    ("f2.00.csv", _device, "f2.00.csv: is a character device, not a file"),
    ("dataset.toml", _fifo, "dataset.toml: is a FIFO (named pipe), not a file"),
]


@pytest.mark.parametrize(("name", "make", "fragment"), SPECIAL, ids=[f"{n}-{m.__name__}" for n, m, _ in SPECIAL])
def test_a_folder_fifo_or_device_where_a_file_was_meant(work, dataset, name, make, fragment):
    data = copy_set(dataset, work / "set")
    make(data / name)
    before = snapshot(work)
    done = cli("identify", str(data), "--out", str(work / "out"), "--quiet", timeout=60)  # a FIFO must not hang it
    assert_refused(done, fragment)
    assert snapshot(work) == before


@pytest.mark.parametrize("make", [os.mkfifo, lambda p: os.symlink("/dev/zero", p)], ids=["fifo", "dev-zero"])
def test_a_fit_file_that_is_no_file(work, dataset, make):
    make(work / "fit.json")
    before = snapshot(work)
    done = cli("diagnose", str(dataset), "--fit", str(work / "fit.json"), "--out", str(work / "out"), timeout=60)
    assert_refused(done, "--fit", "not a file")
    assert snapshot(work) == before


# --------------------------------------------------------------------------- numbers: plain ASCII only

CELLS = {
    "0_1": (line_edit(5, cell(1, "0_1")), "line 5: column 'x' must be a number (a plain number"),
    "Arabic-Indic digits": (line_edit(6, cell(2, "\u0661\u0662")), "line 6: column 'y' must be a number"),
    "full-width digits": (line_edit(7, cell(0, "\uff11")), "line 7: column 't' must be a number"),
    "1e999": (line_edit(8, cell(1, "1e999")), "line 8: column 'x' must be a finite number"),
    "inf": (line_edit(9, cell(1, "-inf")), "line 9: column 'x' must be a finite number"),
}


@pytest.mark.parametrize("case", CELLS, ids=list(CELLS))
def test_csv_cells_are_plain_ascii_numbers(work, dataset, case):
    edit, fragment = CELLS[case]
    data = copy_set(dataset, work / "set", csv=edit)
    before = snapshot(work)
    assert_refused(cli("identify", str(data), "--out", str(work / "out"), "--quiet"), "f2.00.csv", fragment)
    assert snapshot(work) == before


OPTIONS = [
    ("simulate", ["--frequency", "\u0662"], "argument --frequency: expected a number (a plain number"),
    ("simulate", ["--duration", "1_0"], "argument --duration: expected a number"),
    ("simulate", ["--duration", "inf"], "argument --duration: expected a finite number"),
    ("simulate", ["--heading0", "nan"], "argument --heading0: expected a finite number (a plain number, not nan"),
    ("simulate", ["--set", "c_d0=0_1"], "--set 'c_d0=0_1': VALUE must be a number"),
    ("simulate", ["--frequency", "2", "--frequency", "3"], "--frequency given twice (2, then 3); give it once"),
    ("simulate", ["--out", "a.csv", "--out", "b.csv"], "--out given twice"),
    ("identify", ["--bootstrap", "\u0661\u0660\u0660"], "argument --bootstrap: expected an integer (ASCII digits"),
    ("identify", ["--seed", "1" * 40], "argument --seed: expected an integer of at most 18 digits"),
    ("identify", ["--bounds", "c_d0=0_1:5"], "--bounds 'c_d0=0_1:5': expected NAME=LOWER:UPPER"),
    ("sweep", ["--frequency", "1_0:5:3"], "--frequency '1_0:5:3': each value must be a number"),
    ("sweep", ["--frequency", "1:5:\u0663"], "the count n of start:stop:n must be an integer"),
    ("sweep", ["--frequency", "3", "--task-seconds", "nan"], "argument --task-seconds: expected a finite number"),
    ("synth", ["--experiment", "f=0_2"], "--experiment 'f=0_2': f must be a number"),
    ("synth", ["--experiment", "f=2", "--servo-loss", "c_cu=0_2"], "c_cu must be a number"),
]


@pytest.mark.parametrize(
    ("command", "extra", "fragment"), OPTIONS, ids=[f"{c}:{' '.join(e)[:30]}" for c, e, _ in OPTIONS]
)
def test_options_read_plain_numbers_once(work, dataset, command, extra, fragment):
    out = work / "out"
    args = {"identify": [str(dataset), "--quiet"], "sweep": ["--amplitude", "0.07"]}.get(command, [])
    if "--out" not in extra:
        args += ["--out", str(out / "s.csv") if command == "simulate" else str(out)]
    before = snapshot(work)
    assert_refused(cli(command, *args, *extra), fragment)
    assert snapshot(work) == before


# --------------------------------------------------------------------------- nonsense and suspicious data


def _glitch(text: str) -> str:
    lines = text.splitlines()
    x = float(lines[100].split(",")[1])
    lines[100] = ",".join([lines[100].split(",")[0], f"{x + 15.0:.6f}", lines[100].split(",")[2]])
    return "\n".join(lines) + "\n"


def _shift(text: str, dt: float) -> str:
    lines = text.splitlines()
    rows = [",".join([f"{float(ln.split(',')[0]) + dt:.6f}", *ln.split(",")[1:]]) for ln in lines[1:]]
    return "\n".join([lines[0], *rows]) + "\n"


def _column(name: str, values):
    def edit(text: str) -> str:
        lines = text.splitlines()
        return "\n".join([lines[0] + f",{name}", *(f"{ln},{values(k)}" for k, ln in enumerate(lines[1:]))]) + "\n"

    return edit


def _constant_xy(text: str) -> str:
    lines = text.splitlines()
    return "\n".join([lines[0], *(ln.split(",")[0] + ",0.5,0.25" for ln in lines[1:])]) + "\n"


SECOND = '[[experiment]]\nname = "f3.00"'
WARNED = {
    "a single 15 m glitch": (None, _glitch, "the marker jumps 15 m in 0.02 s"),
    "times before the CPG": (None, lambda t: _shift(t, -2.0), "starts at -2 s, before the CPG starts"),
    "frequency_hz contradicted by nu1 = nu2": (key_edit("frequency_hz = 2.0", "frequency_hz = 2.0\nnu1 = 4\nnu2 = 4"),
                                               None, "nu1 = 4 and nu2 = 4 Hz override frequency_hz = 2 Hz"),
    "the same CSV twice at one frequency": (key_edit('file = "f3.00.csv"\nfrequency_hz = 3.0',
                                                     'file = "f2.00.csv"\nfrequency_hz = 2.0'),
                                            None, "read the same file f2.00.csv at the same frequency"),
    "a heading of 10 rad": (key_edit("heading0_rad = 0.0", "heading0_rad = 10.0"), None,
                            "key 'heading0_rad': heading0_rad = 10 rad is outside the operating range"),
    "reel angles in degrees": (None, _column("A1,A2", lambda k: "40.0,38.0"), "column 'A1' reaches 40 rad"),
}  # fmt: skip


@pytest.mark.parametrize("case", WARNED, ids=list(WARNED))
def test_suspicious_but_legal_data_warns(tmp_path, dataset, case):
    manifest, csv, fragment = WARNED[case]
    data = copy_set(dataset, tmp_path / "set", manifest, csv)
    found = load_dataset(data).warnings
    assert any(fragment in w for w in found), found
    assert all("\n" not in w for w in found)


REFUSED = {
    "reel angle 1e6 rad": (None, _column("A1,A2", lambda k: "1e6,0.1"), ["column 'A1' reaches 1e+06 rad"]),
    "a heading of 1e300": (key_edit("heading0_rad = 0.0", "heading0_rad = 1e300"), None,
                           ["key 'heading0_rad'", "accepted range |value| <= 1000 rad"]),
    "a speed column of zeros": (None, _column("speed", lambda k: "0"), ["column 'speed' is 0 in every row"]),
    "x and y never change": (None, _constant_xy, ["x and y are the same in every row"]),
    "an absolute file path": (key_edit('file = "f2.00.csv"', 'file = "/etc/hostname"'), None, ["an absolute path"]),
}  # fmt: skip


@pytest.mark.parametrize("case", REFUSED, ids=list(REFUSED))
def test_data_that_cannot_be_right_is_refused(tmp_path, dataset, case):
    manifest, csv, fragments = REFUSED[case]
    data = copy_set(dataset, tmp_path / "set", manifest, csv)
    with pytest.raises(DataError) as info:
        load_dataset(data)
    assert "\n" not in str(info.value) and all(f in str(info.value) for f in fragments), str(info.value)


def test_a_bom_in_dataset_toml_is_read(tmp_path, dataset):
    data = copy_set(dataset, tmp_path / "set", manifest=lambda t: "\ufeff" + t)
    assert [e.name for e in load_dataset(data).experiments] == ["f2.00", "f3.00"]


def test_warnings_reach_the_user_in_one_line_each(work, dataset, tmp_path):
    data = copy_set(dataset, work / "set", csv=_glitch)
    fit = tmp_path / "fit.json"
    fit.write_text(json.dumps({"parameters": BASELINE}))
    done = cli("diagnose", str(data), "--fit", str(fit), "--out", str(work / "out"), "--top", "0", "--quiet")
    assert done.returncode == 0, done.stderr
    assert any("the marker jumps 15 m" in w for w in warnings_in(done)), done.stderr
    assert "RuntimeWarning" not in done.stderr and "Traceback" not in done.stderr


NONSENSE = [
    ("simulate", ["--heading0", "1e300"], "heading0 = 1e+300 rad is outside the accepted range"),
    ("simulate", ["--rate", "0.1", "--duration", "5"], "rate = 0.1 Hz over 5 s gives 1 sample"),
    ("simulate", ["--duration", "0.2"], "duration = 0.2 s is 0.4 tail beats at 2 Hz"),  # was a traceback
    ("synth", ["--experiment", "f=2,heading=1e300"], "experiment f2.00: heading = 1e+300 rad"),
    ("synth", ["--experiment", "f=2,duration=3", "--name", "two\nlines"], "printable characters"),
]


@pytest.mark.parametrize(
    ("command", "extra", "fragment"), NONSENSE, ids=[f"{c}:{' '.join(e)[:30]}" for c, e, _ in NONSENSE]
)
def test_nonsense_options_are_refused(work, command, extra, fragment):
    (work / "out").mkdir()
    out = str(work / "out" / "s.csv") if command == "simulate" else str(work / "out" / "set")
    before = snapshot(work)
    assert_refused(cli(command, "--out", out, *extra), fragment)
    assert snapshot(work) == before


@pytest.mark.parametrize(
    ("extra", "fragment"),
    [
        (["--heading0", "10"], "heading0 = 10 rad is outside the operating range"),
        (["--rate", "3"], "rate = 3 Hz samples the 2 Hz tail beat fewer than twice a cycle"),
    ],
)
def test_suspicious_options_warn(extra, fragment):
    done = cli("simulate", "--duration", "10", *extra)
    assert done.returncode == 0, done.stderr
    assert fragment in done.stdout + done.stderr


def test_a_foreign_first_line_is_never_echoed(tmp_path, dataset):
    secret = "root:x:0:0:root:/root:/bin/bash"
    data = copy_set(dataset, tmp_path / "set", csv=lambda t: secret + "\n" + t.split("\n", 1)[1])
    with pytest.raises(DataError) as info:
        load_dataset(data)
    assert "root" not in str(info.value) and "not the header of a track" in str(info.value)
    data = copy_set(dataset, tmp_path / "set2", csv=lambda t: t.replace("t,x,y", "t,x,y,zz top", 1))
    with pytest.raises(DataError, match="unknown column #4 \\(not shown"):
        load_dataset(data)
    data = copy_set(dataset, tmp_path / "set3", csv=lambda t: t.replace("t,x,y", "t,x,y,speedd", 1))
    with pytest.raises(DataError, match="unknown column 'speedd'"):  # a track's own typo is worth quoting
        load_dataset(data)


def test_os_errors_name_the_path_and_the_errno():
    from werofi_cg.outputs import os_error_message

    for code, name, words in [
        (28, "ENOSPC", "no space left"),
        (27, "EFBIG", "file too large"),
        (36, "ENAMETOOLONG", "file name too long"),
        (13, "EACCES", "permission denied"),
        (21, "EISDIR", "is a folder"),
    ]:
        line = os_error_message(OSError(code, os.strerror(code), "/some/out/fit.json"))
        assert line == f"/some/out/fit.json: {words}" + line[len(f"/some/out/fit.json: {words}") :]
        assert line.endswith(f"({name})") and "\n" not in line
    assert os_error_message(OSError(2, "No such file", "x")) is None  # not a user's system: a bug shows as one
    assert os_error_message(ValueError("x")) is None
    long = "/" + "d" * 5000
    assert len(os_error_message(OSError(36, "too long", long))) < 300


def test_plain_notation_in_every_form_reads_as_written(tmp_path, dataset):
    data = copy_set(dataset, tmp_path / "set", csv=line_edit(5, lambda ln: " 0.06 , +.5e-1 , -2E-3 "))
    read = load_dataset(data).experiments[0]
    assert (read.t[3], read.x[3], read.y[3]) == (0.06, 0.05, -0.002)
    np.testing.assert_array_equal(np.delete(read.x, 3), np.delete(load_dataset(dataset).experiments[0].x, 3))
