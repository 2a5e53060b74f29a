"""The synthetic-data generator: format, exactness, noise, truth, refusals, bundled demo."""

from __future__ import annotations

import json
import math
import shlex
import subprocess
import sys
from dataclasses import asdict
from pathlib import Path

import numpy as np
import pytest

from werofi_cg.cli.common import run
from werofi_cg.cli.synth import main
from werofi_cg.errors import UsageError
from werofi_cg.measurements.dataset import load_dataset
from werofi_cg.measurements.synth import DEMO, Spec, make_dataset, paper_preset, parse_spec, reel_angles
from werofi_cg.model.fingerprint import dynamics_fingerprint
from werofi_cg.model.simulation import simulate

ROOT = Path(__file__).resolve().parents[1]
# Short runs keep the tests fast; 3 s is 6 tail beats at 2 Hz, above the reader's minimum.
RUNS = [Spec("a", 2.0, heading=0.7), Spec("b", 1.5, a=0.07, b=0.3, role="validate", duration=2.0)]
HIDDEN = {"u_cx": 0.02, "u_cy": -0.015, "c_d0": 2.0}


def make(out: Path, **kw) -> Path:
    kw.setdefault("experiments", RUNS)
    kw.setdefault("duration", 3.0)
    return make_dataset(out, **kw)


def cli(argv: list[str]) -> int:
    """The command line in-process (no interpreter start-up); argparse errors exit from Parser.error."""
    try:
        return run(main, argv)
    except SystemExit as exc:
        return int(exc.code)


def read_csv(path: Path) -> tuple[list[str], np.ndarray]:
    lines = path.read_text().splitlines()
    return lines[0].split(","), np.loadtxt(path, delimiter=",", skiprows=1)


def files(root: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(root.iterdir())}


def test_set_loads_with_the_manifest_keys(tmp_path):
    out = make(tmp_path / "set", params=HIDDEN, name="unit")
    ds = load_dataset(out)
    assert ds.name == "unit"
    assert [e.name for e in ds.experiments] == ["a", "b"]
    a, b = ds.experiments
    assert (a.role, a.frequency_hz, a.amplitude_m, a.bias_rad, a.heading0_rad) == ("identify", 2.0, 0.085, 0.0, 0.7)
    assert (b.role, b.frequency_hz, b.amplitude_m, b.bias_rad) == ("validate", 1.5, 0.07, 0.3)
    assert a.marker == (0.1315, 0.0)
    assert len(a.t) == 151 and len(b.t) == 101  # per-run duration wins over the set's
    assert a.t[0] == 0.0
    np.testing.assert_allclose(np.diff(a.t), 0.02, atol=1e-12)
    # The hidden parameters stay out of the manifest: only the truth file knows them.
    manifest = (out / "dataset.toml").read_text()
    assert "u_cx" not in manifest and "c_d0" not in manifest
    # ... and the hidden manifest of what synth wrote (werofi_cg.outputs), no lock, no staging folder.
    assert sorted(p.name for p in out.iterdir()) == [
        ".werofi-synth.json",
        "a.csv",
        "b.csv",
        "dataset.toml",
        "synth.json",
    ]


def test_noise_free_track_is_the_simulation(tmp_path, model):
    out = make(tmp_path / "set", params=HIDDEN, noise=0.0, speed_column=True, reels=True)
    ds = load_dataset(out)
    for spec, exp in zip(RUNS, ds.experiments, strict=True):
        swim = simulate(
            frequency=spec.f,
            amplitude=spec.a,
            bias=spec.b,
            duration=spec.duration or 3.0,
            rate=50.0,
            step=1 / 300,
            heading0=spec.heading,
            **HIDDEN,
        )
        header, _ = read_csv(exp.file)
        assert header == ["t", "x", "y", "speed", "A1", "A2"]
        tol = 5e-7 + 1e-12  # half the written 1e-6 resolution
        np.testing.assert_allclose(exp.t, swim.t, atol=5e-5)
        np.testing.assert_allclose(exp.x, swim.x, rtol=0, atol=tol)
        np.testing.assert_allclose(exp.y, swim.y, rtol=0, atol=tol)
        np.testing.assert_allclose(exp.speed, swim.speed, rtol=0, atol=tol)
        reel = reel_angles(model, swim.states, swim.p)
        np.testing.assert_allclose(exp.A1, reel[:, 0], rtol=0, atol=tol)
        np.testing.assert_allclose(exp.A2, reel[:, 1], rtol=0, atol=tol)
    # Starts at rest at the origin: the marker sits at the head CM turned by the heading.
    a = ds.experiments[0]
    assert (a.x[0], a.y[0]) == pytest.approx((0.1315 * math.cos(0.7), 0.1315 * math.sin(0.7)), abs=1e-6)


def test_noise_has_the_std_and_the_documented_stream(tmp_path):
    clean = load_dataset(make(tmp_path / "clean", noise=0.0))
    noisy = load_dataset(make(tmp_path / "noisy", noise=0.002, seed=7))
    rng = np.random.default_rng(7)
    residuals = []
    for c, n in zip(clean.experiments, noisy.experiments, strict=True):
        d = np.column_stack([n.x - c.x, n.y - c.y])
        # Exactly the documented draw, one generator for the set, runs in order.
        np.testing.assert_allclose(d, rng.normal(0.0, 0.002, size=d.shape), rtol=0, atol=1.01e-6)
        residuals.append(d.ravel())
    r = np.concatenate(residuals)
    se = 0.002 / math.sqrt(2 * r.size)  # standard error of a sample std
    assert abs(r.std() - 0.002) < 5 * se
    assert abs(r.mean()) < 5 * 0.002 / math.sqrt(r.size)


def test_seed_reproduces_bytes_and_another_seed_differs(tmp_path):
    one = files(make(tmp_path / "one", seed=3, command="x", name="n"))
    two = files(make(tmp_path / "two", seed=3, command="x", name="n"))
    other = files(make(tmp_path / "other", seed=4, command="x", name="n"))
    assert one == two
    assert one["a.csv"] != other["a.csv"] and one["b.csv"] != other["b.csv"]


def test_truth_round_trips(tmp_path, model):
    out = make(tmp_path / "set", params=HIDDEN, noise=0.0015, seed=5, rate=100.0, step=1 / 400)
    truth = json.loads((out / "synth.json").read_text())
    assert (truth["noise_m"], truth["seed"], truth["rate_hz"], truth["step_s"]) == (0.0015, 5, 100.0, 1 / 400)
    assert truth["set"] == HIDDEN
    assert truth["parameters"] == model.as_dict(model.params(**HIDDEN))
    specs = [Spec(**{k: e[k] for k in asdict(RUNS[0])}) for e in truth["experiments"]]
    assert specs == [Spec(**{**asdict(s), "duration": s.duration or 3.0}) for s in RUNS]
    exact = truth["experiments"][1]["parameters"]
    assert (exact["nu1"], exact["b2"], exact["u_cx"]) == (1.5, 0.3, 0.02)
    assert exact["gamma1"] == pytest.approx(0.66 * 0.07 / 0.085)
    # The recorded command line makes the very same files.
    argv = shlex.split(truth["command"])
    assert argv[:3] == ["python", "-m", "werofi_cg.synth"]
    again = tmp_path / "again"
    argv[argv.index("--out") + 1] = str(again)
    assert main(argv[3:]) == 0
    same = files(again)
    assert json.loads(same.pop("synth.json"))["experiments"] == truth["experiments"]
    # The hidden manifest holds synth.json's hash, which differs with the recorded command.
    other = (".werofi-synth.json", "synth.json")
    assert same.pop(".werofi-synth.json") and same == {k: v for k, v in files(out).items() if k not in other}


def test_cpg_and_marker_overrides_go_into_the_manifest(tmp_path):
    out = make(tmp_path / "set", experiments=[Spec("a", 2.0)], params={"delta12": -0.5, "marker_x": 0.2})
    exp = load_dataset(out).experiments[0]
    assert exp.cpg == {"delta12": -0.5}
    assert exp.marker == (0.2, 0.0)
    assert exp.x[0] == pytest.approx(0.2, abs=5e-3)


def test_cli_writes_the_paper_preset(tmp_path, capsys):
    out = tmp_path / "paper"
    done = subprocess.run(
        [sys.executable, "-m", "werofi_cg.synth", "--out", str(out), "--duration", "3", "--noise", "0"],
        cwd=ROOT,
        capture_output=True,
        text=True,
    )
    assert done.returncode == 0, done.stderr
    assert "11 experiments (9 identify, 2 validate)" in done.stdout
    ds = load_dataset(out)
    assert [e.name for e in ds.experiments] == [s.name for s in paper_preset()]
    assert [e.heading0_rad for e in ds.identify] == pytest.approx([math.radians(40 * k) for k in range(9)])
    # Refused the second time, kept with --force.
    before = files(out)
    assert cli(["--out", str(out), "--duration", "3"]) == 2
    err = capsys.readouterr().err
    assert "dataset.toml exists; pass --force" in err and len(err.strip().splitlines()) == 1
    assert files(out) == before


def test_preset_matches_the_brief():
    runs = paper_preset()
    assert [s.name for s in runs[:9]] == [f"f{1 + 0.25 * k:.2f}" for k in range(9)]
    assert runs[-2] == Spec("turn", 2.0, b=0.47, role="validate")
    assert runs[-1] == Spec("f5.00a9", 5.0, a=0.09, role="validate")
    assert parse_spec("f=2.5,heading=1") == Spec("f2.50", 2.5, heading=1.0)


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--experiment", "name=x,f=2,colour=red"], "unknown key 'colour'"),
        (["--experiment", "name=x,a=0.05"], "missing f"),
        (["--experiment", "name=x,f=fast"], "f must be a number"),
        (["--experiment", "name=x,f=2,role=train"], "role must be 'identify' or 'validate'"),
        (["--experiment", "name=x,f=2", "--experiment", "name=x,f=3"], "duplicate experiment name 'x'"),
        (["--experiment", "name=x,f=2,f=3"], "given twice"),
        (["--experiment", "name=x,f=2,"], "expected key=value"),
        (["--experiment", "name=../x,f=2"], "experiment name '../x'"),
        (["--experiment", "name=x,f=-2"], "f must be a positive number"),
        (["--experiment", "name=x,f=2,a=8.5"], "looks like centimetres"),
        (["--experiment", "name=x,f=1000"], "outside the accepted range 0.1-15 Hz"),
        (["--experiment", "name=x,f=2,b=2"], "outside the accepted range"),
        (["--experiment", "name=x,f=0.5,duration=3"], "tail beats"),
        (["--set", "nope=1"], "unknown parameter 'nope'"),
        (["--set", "c_m=-1"], "'c_m' must be >= 0"),
        (["--set", "nu1=3"], "set per experiment"),
        (["--noise", "-0.001"], "noise must be >= 0"),
        (["--seed", "-1"], "seed must be a non-negative integer"),
        (["--rate", "0"], "rate must be a positive number"),
        (["--preset", "pool"], "invalid choice"),
        (["--name", " "], "name must be a non-empty string"),
        (["--step", "0.05"], "too coarse"),
    ],
)
def test_bad_input_is_one_line_exit_2_and_writes_nothing(tmp_path, capsys, args, message):
    out = tmp_path / "set"
    code = cli(["--out", str(out), "--duration", "3", *args])
    err = capsys.readouterr().err
    assert code == 2
    assert message in err, err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert list(tmp_path.iterdir()) == []  # no data set, no temporary folder left behind


def test_existing_set_needs_force(tmp_path):
    out = make(tmp_path / "set", seed=1)
    before = files(out)
    with pytest.raises(UsageError, match="dataset.toml exists; pass --force"):
        make(out, seed=2)
    assert files(out) == before
    make(out, seed=2, force=True)
    assert files(out)["a.csv"] != before["a.csv"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["set"]


def test_a_set_made_before_manifests_is_never_replaced(tmp_path):
    # What synth wrote before werofi_cg.outputs: no .werofi-synth.json, so no hash tells an edit.
    out = make(tmp_path / "set", seed=1, experiments=[*RUNS, Spec("c", 2.5)])
    (out / ".werofi-synth.json").unlink()
    (out / "a.csv").write_text((out / "a.csv").read_text().replace("0.0", "0.1", 3))  # an edit by hand
    before = files(out)
    for force in (False, True):
        with pytest.raises(UsageError, match="synth wrote before it kept an ownership record"):
            make(out, seed=2, force=force)
    assert files(out) == before


@pytest.mark.parametrize(
    "measured",
    [
        lambda out: (out / "synth.json").unlink(),  # a measured set: no truth file
        lambda out: (out / "synth.json").write_text('{"generator": "the pool"}'),
        lambda out: (out / "synth.json").write_text("not json"),
        # A synthetic set a person added a measured run to: dataset.toml lists more than synth.json.
        lambda out: (out / "dataset.toml").write_text(
            (out / "dataset.toml").read_text() + '\n[[experiment]]\nname = "pool"\nfile = "pool.csv"\n'
        ),
    ],
)
def test_a_set_synth_did_not_write_is_never_replaced(tmp_path, measured):
    out = make(tmp_path / "set", seed=1)
    (out / ".werofi-synth.json").unlink()
    measured(out)
    before = files(out)
    for force in (False, True):
        refused = "dataset.toml exists and is not written by an earlier synth run|before it kept an ownership record"
        with pytest.raises(UsageError, match=refused):
            make(out, seed=2, force=force)
    assert files(out) == before


def test_a_set_the_reader_refuses_is_not_written(tmp_path):
    # 60 s at 5 Hz, 9 cm swims 26 m, which the reader takes for millimetres.
    with pytest.raises(UsageError, match="does not pass load_dataset: .*spans"):
        make(tmp_path / "set", experiments=[Spec("far", 5.0, a=0.09, duration=60.0)])
    assert list(tmp_path.iterdir()) == []


def test_bundled_demo():
    ds = load_dataset(DEMO)
    assert ds.name == "werofi-demo"
    assert len(ds.identify) == 9 and len(ds.validate) == 2
    assert [e.name for e in ds.experiments] == [s.name for s in paper_preset()]
    truth = json.loads((DEMO / "synth.json").read_text())
    assert truth["parameters"]["u_cx"] == 0.02 and truth["parameters"]["u_cy"] == -0.015
    assert truth["seed"] == 1 and truth["noise_m"] == 0.001
    assert all(len(e.t) == 1501 for e in ds.experiments)


def test_bundled_demo_is_the_model_plus_the_seeded_noise(model):
    """The 'turn' run of the demo is its truth simulated, plus the 10th draw of the seeded stream."""
    truth = json.loads((DEMO / "synth.json").read_text())
    # The dynamics, not the C: a new symbol prefix or function leaves the demo's tracks as they are.
    assert truth["model_dynamics"] == dynamics_fingerprint(model), "the dynamics changed: regenerate the demo"
    rng = np.random.default_rng(truth["seed"])
    for e in truth["experiments"]:
        noise = rng.normal(0.0, truth["noise_m"], size=(e["samples"], 2))
        if e["name"] == "turn":
            break
    swim = simulate(
        frequency=e["f"],
        amplitude=e["a"],
        bias=e["b"],
        duration=e["duration"],
        rate=truth["rate_hz"],
        step=truth["step_s"],
        heading0=e["heading"],
        **truth["set"],
    )
    _, data = read_csv(DEMO / e["file"])
    np.testing.assert_allclose(data[:, 1], np.round(swim.x + noise[:, 0], 6), rtol=0, atol=1e-9)
    np.testing.assert_allclose(data[:, 2], np.round(swim.y + noise[:, 1], 6), rtol=0, atol=1e-9)
