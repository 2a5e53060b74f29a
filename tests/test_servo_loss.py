"""Measured servo power: the loss model recovers a known truth, comparisons are right, bad P columns are refused."""

import json
import math

import numpy as np
import pytest

from werofi_cg.cli import identify, synth
from werofi_cg.cli.common import run
from werofi_cg.identify.fit import Identification
from werofi_cg.identify.runs import setup
from werofi_cg.identify.servo_loss import assess
from werofi_cg.measurements.dataset import DataError, load_dataset
from werofi_cg.measurements.specs import DEFAULT_STEP
from werofi_cg.measurements.synth import Spec, make_dataset
from werofi_cg.model.compiled import compiled
from werofi_cg.model.servo_loss import LOSSLESS, NAMES, ServoLoss, parse_loss
from werofi_cg.model.simulation import simulate
from werofi_cg.report.fit_report import fit_record

RUNS = [Spec("a", 2.0, duration=10.0), Spec("b", 3.0, duration=10.0, heading=1.0)]
TRUTH = ServoLoss(P0=(0.5, 0.4), c_cu=(2.0, 3.0), eta=(0.6, 0.7), regen=(0.0, 0.0))
BASELINE = ("c_m", "c_f0", "c_f12", "c_f3", "c_d0", "c_d12", "c_d3", "K_s")


def _assess_at_truth(folder):
    """The loss fit with the hydrodynamics at their true (default) values: the regression alone."""
    model = compiled()
    data = load_dataset(folder)
    return assess(model, [setup(model, e, 1 / 300, {}) for e in data.experiments], {})


def test_loss_parameters_recovered_and_intervals_cover(tmp_path):
    """20 noisy sets from a known loss model: estimates near the truth, 95% intervals cover about 95%."""
    truth = TRUTH.as_dict()
    covered, total, worst = 0, 0, 0.0
    for seed in range(20):
        folder = make_dataset(tmp_path / f"s{seed}", RUNS, noise=0.001, seed=seed, servo_loss=TRUTH, power_noise=0.03)
        rec = _assess_at_truth(folder).record
        for name, value in truth.items():
            lo, hi = rec["ci95"][name]
            covered += (lo is None or lo <= value) and (hi is None or value <= hi)
            total += 1
            worst = max(worst, abs(rec["parameters"][name] - value) / rec["sigma"][name])
        assert rec["parameters"]["P0_1"] == pytest.approx(0.5, abs=0.02)
        assert rec["parameters"]["eta_1"] == pytest.approx(0.6, rel=0.02)
        assert rec["parameters"]["eta_2"] == pytest.approx(0.7, rel=0.1)
        assert rec["rms_residual_W"] == pytest.approx([0.03, 0.03], rel=0.15)  # the noise, nothing else
    # Binomial(160, 0.95) falls below 0.88 with probability ~1e-3; a covariance that ignored the
    # weights or the model's structure would not come near.
    assert covered / total >= 0.88, f"coverage {covered}/{total}"
    assert worst < 4.5


def test_measured_equals_mechanical_gives_zero_error_and_a_lossless_servo(tmp_path):
    """P columns = the model's own mechanical power: zero error, P0 = c_cu = 0, eta = regen = 1."""
    lossless = ServoLoss(**{n: (LOSSLESS[n], LOSSLESS[n]) for n in NAMES})
    folder = make_dataset(tmp_path / "exact", RUNS, noise=0.001, seed=2, servo_loss=lossless)
    # The synth's own step: "the model's own power" is the same discretization, not one within --tol of it.
    fit = Identification(verbose=False, step=DEFAULT_STEP).evaluate(load_dataset(folder), compiled().defaults())
    rec = fit_record(fit)["servo_loss"]
    assert rec["fitted_on"] == ["a", "b"]
    for name, value in lossless.as_dict().items():
        assert rec["parameters"][name] == pytest.approx(value, abs=1e-4)  # the CSV holds 1 microwatt
    for e in rec["experiments"]:
        assert max(e["error"]["mechanical"]["rms_W"]) < 1e-6
        assert max(e["error"]["electrical"]["rms_W"]) < 1e-6
        assert e["measured"]["mean_W"] == pytest.approx(e["mechanical"]["mean_W"], abs=1e-6)
        assert e["measured"]["ptp_W"] == pytest.approx(e["mechanical"]["ptp_W"], abs=2e-6)
    # Independently: simulate's own servo measures of the same gait (RK4 grid, its own cycle).
    swim = simulate(frequency=2.0, duration=10.0)
    a = rec["experiments"][0]
    assert a["cycle_s"] == pytest.approx(list(swim.servo.cycle), abs=1e-6)
    assert a["mechanical"]["mean_W"] == pytest.approx(list(swim.servo.mean_power), abs=2e-3)
    assert a["mechanical"]["ptp_W"] == pytest.approx(list(swim.servo.ptp_power), rel=0.03)


def test_loss_model_turns_mechanical_into_electrical_power():
    """The loss model's formula on hand-checkable numbers: driving, back-driven, idle."""
    loss = ServoLoss(P0=(0.5, 0.5), c_cu=(2.0, 2.0), eta=(0.5, 0.5), regen=(0.25, 0.25))
    tau = np.array([[0.1, 0.1], [0.2, 0.2], [0.0, 0.0]])
    mech = np.array([[1.0, 1.0], [-0.4, -0.4], [0.0, 0.0]])
    expected = [0.5 + 0.02 + 2.0, 0.5 + 0.08 - 0.1, 0.5]
    assert loss.electrical(tau, mech)[:, 0] == pytest.approx(expected)


def test_identify_writes_the_power_comparison_and_plain_data_stays_as_it_was(tmp_path, capsys):
    """identify on a set with P columns records servo_loss; the same set without them has none."""
    fixed = [f"--fix={n}={v}" for n, v in compiled().defaults().items() if n in BASELINE and n != "c_m"]
    with_p = make_dataset(tmp_path / "p", RUNS, noise=0.001, seed=4, servo_loss=TRUTH, power_noise=0.03)
    without = make_dataset(tmp_path / "plain", RUNS, noise=0.001, seed=4)
    assert run(identify.main, [str(with_p), "--out", str(tmp_path / "fp"), "--quiet", *fixed]) == 0
    assert run(identify.main, [str(without), "--out", str(tmp_path / "fn"), "--quiet", *fixed]) == 0
    out = capsys.readouterr().out
    assert "servo loss model" in out
    fp = json.loads((tmp_path / "fp" / "fit.json").read_text())
    fn = json.loads((tmp_path / "fn" / "fit.json").read_text())
    assert "servo_loss" not in fn
    assert fp["parameters"] == fn["parameters"]  # x, y are the same draws with and without P columns
    rec = fp["servo_loss"]
    assert rec["hydrodynamics_propagated"]
    for name, value in TRUTH.as_dict().items():
        lo, hi = rec["ci95"][name]
        assert lo <= value <= hi, name  # c_m's own uncertainty is carried into the loss model's
        assert rec["sigma"][name] >= rec["sigma_given_hydrodynamics"][name]
    for e in rec["experiments"]:
        mech, elec = e["error"]["mechanical"]["rms_W"], e["error"]["electrical"]["rms_W"]
        assert max(elec) < 0.05 < min(mech)  # the loss model explains what the mechanical power misses


def test_power_only_in_a_validate_run_is_compared_not_fitted(tmp_path):
    runs = [*RUNS, Spec("v", 2.5, duration=10.0, role="validate")]
    folder = make_dataset(tmp_path / "v", runs, noise=0.001, seed=5, servo_loss=TRUTH, power_noise=0.03)
    for name in ("a", "b"):
        path = folder / f"{name}.csv"
        path.write_text("\n".join(",".join(line.split(",")[:3]) for line in path.read_text().splitlines()) + "\n")
    power = _assess_at_truth(folder)
    assert power.loss is None and "parameters" not in power.record
    (only,) = power.record["experiments"]
    assert only["name"] == "v" and "electrical" not in only
    assert min(only["error"]["mechanical"]["rms_W"]) > 0.1  # the losses the mechanical power lacks


def _with_columns(folder, header, rows):
    """Rewrite experiment a's CSV with ``header`` and each row's extra fields from ``rows(i)``."""
    path = folder / "a.csv"
    lines = path.read_text().splitlines()
    base = [line.split(",")[:3] for line in lines]
    text = [",".join(["t", "x", "y", *header])]
    text += [",".join([*b, *rows(i)]) for i, b in enumerate(base[1:])]
    path.write_text("\n".join(text) + "\n")


@pytest.fixture
def plain_set(tmp_path):
    return make_dataset(tmp_path / "set", RUNS[:1], noise=0.001, seed=1)


@pytest.mark.parametrize(
    ("header", "rows", "message"),
    [
        (["P1"], lambda i: ["1.0"], "column 'P1' without 'P2'"),
        (["P2"], lambda i: ["1.0"], "column 'P2' without 'P1'"),
        (["P1", "P2"], lambda i: ["nan" if i == 7 else "1.0", "1.0"], "line 9: column 'P1' must be a finite number"),
        (["P1", "P2"], lambda i: ["1.0", "" if i == 3 else "1.0"], "line 5: column 'P2' must be a number"),
        (["P1", "P2"], lambda i: ["2500.0", "1.0"], "looks like milliwatts"),
    ],
)
def test_bad_power_columns_are_refused_in_one_line(plain_set, tmp_path, capsys, header, rows, message):
    _with_columns(plain_set, header, rows)
    with pytest.raises(DataError, match=message):
        load_dataset(plain_set)
    capsys.readouterr()
    assert run(identify.main, [str(plain_set), "--out", str(tmp_path / "fit")]) == 2
    err = capsys.readouterr().err.strip()
    assert message.split(": ")[-1] in err and len(err.splitlines()) == 1 and "Traceback" not in err
    assert not (tmp_path / "fit").exists()


def test_negative_power_is_data(plain_set):
    """A back-driven servo's logger may read below zero: that is kept, not refused."""
    _with_columns(plain_set, ["P1", "P2"], lambda i: [f"{-0.3 + 0.01 * (i % 7):.3f}", "0.5"])
    exp = load_dataset(plain_set).experiments[0]
    assert exp.P1.min() == pytest.approx(-0.3)


@pytest.mark.parametrize(
    ("spec", "message"),
    [
        ("eta=1.5", "eta must be in (0, 1]"),
        ("P0=0.5,loss=2", "unknown key 'loss'"),
        ("P0=0.5,P0=0.6", "given twice"),
        ("noise=-1", "noise must be >= 0"),
        ("c_cu=inf", "c_cu must be a finite number"),
        ("P0", "expected key=value"),
    ],
)
def test_bad_servo_loss_option_is_refused(tmp_path, capsys, spec, message):
    with pytest.raises(ValueError, match=message.replace("(", r"\(").replace(")", r"\)").replace("]", r"\]")):
        parse_loss(spec)
    argv = ["--out", str(tmp_path / "s"), "--experiment", "f=2,duration=5", "--servo-loss", spec]
    assert run(synth.main, argv) == 2
    err = capsys.readouterr().err.strip()
    assert "--servo-loss" in err and len(err.splitlines()) == 1
    assert not (tmp_path / "s").exists()


def test_per_servo_keys_override_shared_ones():
    loss, noise = parse_loss("P0=0.5,P0_2=0.7,eta_1=0.9,noise=0.01")
    assert loss.P0 == (0.5, 0.7) and loss.eta == (0.9, 0.6) and noise == 0.01
    assert math.isclose(loss.c_cu[0], 2.0) and loss.regen == (0.0, 0.0)
