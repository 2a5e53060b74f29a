"""Hostile and malformed command lines: refused in one line with exit code 2, before any work, nothing written.

The refused cases run in-process (``werofi_cg.cli.common.run``, as ``python -m`` does)
so that each costs milliseconds; the concurrency and interrupt tests are subprocesses,
because they are about processes.
"""

import hashlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from werofi_cg.cli import diagnose, identify, simulate, synth
from werofi_cg.cli.common import run
from werofi_cg.measurements.synth import Spec, make_dataset
from werofi_cg.outputs import claim

ROOT = Path(__file__).resolve().parents[1]
BASELINE = {"c_m": 0.1, "c_f0": 0.1, "c_f12": 0.3, "c_f3": 0.5, "c_d0": 2.0, "c_d12": 5.0, "c_d3": 1.0, "K_s": 1.5}
FIT_FILES = {"fit.json", "correlation.csv", "errors.png", "experiment_f2.00.png", "experiment_f3.00.png"}


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    runs = [Spec("f2.00", 2.0, duration=6.0), Spec("f3.00", 3.0, duration=6.0)]
    return make_dataset(tmp_path_factory.mktemp("data") / "set", runs, {}, noise=0.001, seed=3)


def snapshot(*roots: Path) -> dict[str, str]:
    """Every file and folder under ``roots`` (hidden ones too) with the hash of its content."""
    out = {}
    for root in roots:
        for dirpath, dirnames, filenames in os.walk(root):
            for name in dirnames:
                out[os.path.join(dirpath, name)] = "folder"
            for name in filenames:
                path = os.path.join(dirpath, name)
                out[path] = hashlib.sha256(Path(path).read_bytes()).hexdigest()
    return out


def fit_file(folder: Path, name: str, content: object) -> str:
    path = folder / name
    path.write_text(content if isinstance(content, str) else json.dumps(content))
    return str(path)


def fake_fit(folder: Path, command: str = "identify", files: dict[str, str] | None = None) -> None:
    """An earlier run's outputs, as the claim records them (no fit needed)."""
    with claim(folder, command) as c:
        for name, text in (files or {"fit.json": json.dumps({"parameters": BASELINE})}).items():
            (c.staging / name).write_text(text)
        c.publish()


def case(tool, extra, message, prepare=None):
    return pytest.param(tool, extra, message, prepare, id=f"{tool.__name__.rsplit('.', 1)[-1]}:{' '.join(extra)}"[:80])


def _set_with_out_file(w):
    (w / "out").write_text("not a folder")


def _user_fit(w):
    (w / "out").mkdir()
    (w / "out" / "fit.json").write_text('{"mine": true}')


def _changed_fit(w):
    fake_fit(w / "out")
    (w / "out" / "fit.json").write_text('{"edited": true}')


def _earlier_fit(w):
    fake_fit(w / "out")


def _foreign_manifest(w):
    (w / "out").mkdir()
    (w / "out" / ".werofi-identify.json").write_text("not json")


def _fits(w):
    fit_file(w, "nan.json", '{"parameters": {"c_m": NaN}}')
    fit_file(w, "null.json", {"parameters": {"c_m": None}})
    fit_file(w, "string.json", {"parameters": {"c_m": "0.1"}})
    fit_file(w, "bool.json", {"parameters": {"c_m": True}})
    fit_file(w, "list.json", [1, 2])
    fit_file(w, "broken.json", '{"parameters": {"c_m": 0.1,\n')
    fit_file(w, "noparams.json", {"fixed": {}})
    fit_file(w, "bounds.json", {"parameters": BASELINE | {"c_d0": 50.0}})
    fit_file(w, "unknown.json", {"parameters": BASELINE, "fixed": {"nope": 1.0}})
    fit_file(w, "ignored.json", {"parameters": BASELINE | {"u_cx": 0.02}})
    fit_file(w, "fixedtable.json", {"parameters": BASELINE, "fixed": [1]})
    (w / "binary.json").write_bytes(bytes(range(256)))
    (w / "adir.json").mkdir()


def _tracks(w):
    (w / "mine.csv").write_text("t,x,y\n0,0,0\n")
    (w / "old.csv").write_text("t,x,y,speed,X,Y,Theta,Phi\n0,0,0,0,0,0,0,0\n")


ID, DG, SI, SY = identify, diagnose, simulate, synth
CASES = [
    # identify: the output folder
    case(ID, ["--out", ""], "--out '': empty path"),
    case(ID, ["--out", "{set}"], "holds a data set"),
    case(ID, ["--out", "{w}/out"], "exists and is not a folder", _set_with_out_file),
    case(ID, ["--out", "{w}/no/such/dir"], "does not exist"),
    case(ID, ["--out", "/proc/werofi-out"], "folder /proc is not writable"),  # os.access says yes to root
    case(ID, ["--out", "{w}/out"], "fit.json exists; pass --force", _earlier_fit),
    case(ID, ["--out", "{w}/out", "--force"], "fit.json exists and is not written by an earlier identify", _user_fit),
    case(ID, ["--out", "{w}/out", "--force"], "fit.json was changed since identify wrote it", _changed_fit),
    case(ID, ["--out", "{w}/out", "--force"], ".werofi-identify.json is not a manifest", _foreign_manifest),
    # identify: options that would be ignored or contradicted
    case(ID, ["--fix", "marker_x=0.5"], "--fix marker_x: the marker comes from the data set's manifest"),
    case(ID, ["--fix", "nu1=3"], "--fix nu1: each experiment's CPG comes from the data set's manifest"),
    case(ID, ["--bounds", "nope=1:2"], "--bounds nope: unknown parameter; known: c_m, "),
    case(ID, ["--start", "nope=1"], "--start nope: unknown parameter; known: c_m, "),
    case(ID, ["--bounds", "u_cx=0:1"], "--bounds u_cx: not a fitted parameter (fitted: c_m, "),
    case(ID, ["--start", "c_m=0.1", "--fix", "c_m=0.2"], "--start c_m: the parameter is fixed by --fix"),
    case(ID, ["--free", "u_cx", "--fix", "u_cx=0.01"], "--fix u_cx: also given to --free"),
    case(ID, ["--fix", "c_m"], "--fix 'c_m': expected NAME=VALUE, e.g. --fix"),
    case(ID, ["--start", "c_m=abc"], "--start 'c_m=abc': VALUE must be a number"),
    case(ID, ["--fix", "c_m=0.1", "--fix", "c_m=0.2"], "--fix c_m: given twice"),
    case(ID, ["--bounds", "c_d0=-1:5"], "--bounds c_d0=-1:5: the lower bound must be a number >= 0"),
    case(ID, ["--bounds", "c_d0=nan:5"], "--bounds 'c_d0=nan:5'"),
    case(ID, ["--bounds", "c_d0=0.1:inf", "--multistart", "2"], "--multistart: c_d0 has an infinite bound"),
    case(ID, ["--seed", "-1"], "--seed must be >= 0"),
    case(ID, ["--free", "nope"], "--free nope: unknown parameter"),
    # diagnose: --fit files
    case(DG, ["--fit", "{w}/nan.json"], "nan.json: parameters.c_m must be a finite number, got NaN", _fits),
    case(DG, ["--fit", "{w}/null.json"], "null.json: parameters.c_m must be a finite number, got null", _fits),
    case(DG, ["--fit", "{w}/string.json"], 'string.json: parameters.c_m must be a finite number, got "0.1"', _fits),
    case(DG, ["--fit", "{w}/bool.json"], "bool.json: parameters.c_m must be a finite number, got true", _fits),
    case(DG, ["--fit", "{w}/list.json"], "list.json: expected a JSON object with 'parameters', got a list", _fits),
    case(DG, ["--fit", "{w}/broken.json"], "broken.json line 2: not valid JSON", _fits),
    case(DG, ["--fit", "{w}/noparams.json"], "noparams.json: key 'parameters' missing", _fits),
    case(DG, ["--fit", "{w}/bounds.json"], "bounds.json: parameters.c_d0 = 50 is outside its bounds", _fits),
    case(
        DG,
        ["--fit", "{w}/unknown.json"],
        "unknown.json: fixed.nope: the model in use has no such parameter; if an effect of yours defines it",
        _fits,
    ),
    case(DG, ["--fit", "{w}/ignored.json"], "ignored.json: parameters.u_cx = 0.02: diagnose evaluates", _fits),
    case(DG, ["--fit", "{w}/fixedtable.json"], "fixedtable.json: key 'fixed' must be an object", _fits),
    case(DG, ["--fit", "{w}/binary.json"], "binary.json: not a text file", _fits),
    case(DG, ["--fit", "{w}/adir.json"], "adir.json: not a file", _fits),
    case(DG, ["--fit", "{w}/missing.json"], "missing.json: no such file"),
    case(DG, ["--out", ""], "--out '': empty path"),
    case(DG, ["--out", "{set}"], "holds a data set"),
    case(DG, ["--top", "-1"], "--top must be >= 0"),
    case(DG, ["--out", "/sys/werofi-out"], "folder /sys is not writable"),
    case(DG, ["--step", "nan"], "argument --step: expected a finite number (a plain number, not nan"),
    case(
        DG,
        ["--out", "{w}/out"],
        "diagnosis.json exists; pass --force",
        lambda w: fake_fit(w / "out", "diagnose", {"diagnosis.json": "{}"}),
    ),
    # simulate: the track file
    case(SI, ["--out", ""], "--out '': empty path"),
    case(SI, ["--out", "{set}/f2.00.csv"], "part of the data set"),
    case(SI, ["--out", "{set}/f2.00.csv", "--force"], "part of the data set"),
    case(SI, ["--out", "{w}/mine.csv", "--force"], "mine.csv exists and was not written by simulate", _tracks),
    case(SI, ["--out", "{w}/old.csv"], "old.csv exists and was not written by simulate", _tracks),
    case(SI, ["--out", "{w}"], "is a folder; expected a file name"),
    case(SI, ["--out", "/proc/werofi.csv"], "folder /proc is not writable"),
    case(SI, ["--set", "c_d0=1", "--set", "c_d0=2"], "--set c_d0: given twice"),
    case(SI, ["--set", "frequency=3"], "--set frequency: use --frequency"),
    # synth
    case(SY, ["--out", "{w}/new", "--experiment", "f=2,duration=3", "--seed", "-1"], "--seed must be a non-negative"),
    case(SY, ["--out", "", "--experiment", "f=2,duration=3"], "--out '': empty path"),
    case(SY, ["--out", "{w}/new", "--set", "c_d0"], "--set 'c_d0': expected NAME=VALUE"),
    case(SY, ["--out", "{set}", "--experiment", "f=2,duration=3"], "dataset.toml exists; pass --force"),
]


@pytest.mark.parametrize(("tool", "extra", "message", "prepare"), CASES)
def test_refused_in_one_line_before_any_work(dataset, tmp_path, capsys, tool, extra, message, prepare):
    w = tmp_path / "work"
    w.mkdir()
    if prepare:
        prepare(w)
    argv = [a.replace("{w}", str(w)).replace("{set}", str(dataset)) for a in extra]
    if tool in (identify, diagnose):
        argv = [str(dataset), *argv, "--quiet"]
        if "--out" not in argv:
            argv += ["--out", str(w / "out")]
    elif tool is simulate:
        argv += ["--duration", "1"]
    before = snapshot(w, dataset)
    capsys.readouterr()
    start = time.perf_counter()
    code = run(tool.main, argv)
    err = capsys.readouterr().err
    assert code == 2, err
    assert len(err.strip().splitlines()) == 1, err
    assert message in err, err
    assert "Traceback" not in err
    assert snapshot(w, dataset) == before  # nothing written, created or changed
    assert time.perf_counter() - start < 5  # validation comes before any simulation or fit


def python_m(module: str, *args: str, **kw) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", f"werofi_cg.{module}", *args],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        **kw,
    )


def test_two_identical_runs_into_one_folder_exactly_one_wins(dataset, tmp_path):
    out = tmp_path / "out"
    runs = [python_m("identify", str(dataset), "--out", str(out), "--quiet") for _ in range(2)]
    done = [(p.wait(timeout=300), p.stderr.read()) for p in runs]
    codes = sorted(code for code, _ in done)
    assert codes == [0, 2], done
    loser = next(err for code, err in done if code == 2)
    assert loser.strip().splitlines() == [
        f"identify: error: --out {out}: in use by another identify run; wait for it or choose another folder"
    ]
    assert {p.name for p in out.iterdir()} == FIT_FILES | {".werofi-identify.json"}
    assert json.loads((out / "fit.json").read_text())["parameters"]


def _interrupt(tmp_path, dataset, sig, when):
    out = tmp_path / "out"
    proc = python_m("identify", str(dataset), "--out", str(out), "--quiet")
    deadline = time.monotonic() + 120
    while not when(out):
        assert proc.poll() is None and time.monotonic() < deadline, proc.communicate()
        time.sleep(0.005)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=60)
    return proc.returncode, err, out


def _staging_has_a_plot(out):
    return any(p.suffix == ".png" for p in out.glob(".werofi-identify.staging-*/*"))


def test_ctrl_c_during_the_fit_leaves_nothing(dataset, tmp_path):
    code, err, out = _interrupt(tmp_path, dataset, signal.SIGINT, lambda o: any(o.glob(".werofi-identify.staging-*")))
    assert code == 130, err
    assert err.strip().splitlines()[-1] == "identify: interrupted; nothing was written"
    assert err.count("interrupted") == 1 and "Traceback" not in err
    assert not out.exists()  # the folder it created, empty again, is gone


def test_sigterm_while_plots_are_written_leaves_nothing(dataset, tmp_path):
    # An existing folder with a user's file: after the interrupt it holds exactly that file.
    (tmp_path / "out").mkdir()
    (tmp_path / "out" / "notes.txt").write_text("mine")
    code, err, out = _interrupt(tmp_path, dataset, signal.SIGTERM, _staging_has_a_plot)
    assert code == 143, err
    assert err.strip().splitlines()[-1] == "identify: interrupted; nothing was written"
    assert "Traceback" not in err
    assert snapshot(out) == {str(out / "notes.txt"): hashlib.sha256(b"mine").hexdigest()}
