"""The design verified, not just predicted: on data where the diagnosis cannot tell an effect from a
re-tuning, the suggested runs, synthesized with the same truth and added, make it name the effect best
with the truth inside its refit interval.

Starting data: three paper-style straight runs (1, 2, 3 Hz, 8.5 cm, 15 s at 50 Hz, 1 mm noise), the
effect at its typical value. The design suggests three runs of 15 s. fin_aoa_force goes through the
command line (design.json as a user gets it, and an existing design.json kept without --force),
pf_damping through the library. About a minute per effect. A baseline coefficient the data leave
open (c_f3) gets runs that determine it, verified the same way.
"""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from werofi_cg.design.gaits import ServoLimits
from werofi_cg.design.plan import design
from werofi_cg.design.record import to_json
from werofi_cg.diagnose.refits import diagnose
from werofi_cg.identify.fit import Identification
from werofi_cg.measurements.dataset import load_dataset
from werofi_cg.measurements.synth import Spec, make_dataset
from werofi_cg.model import ranges
from werofi_cg.model.compiled import compiled

pytestmark = pytest.mark.slow  # over 20 s each: `make test-all` runs them

ROOT = Path(__file__).resolve().parents[1]
TRUTH = {"c_m": 0.2, "c_f0": 0.1, "c_f12": 0.5, "c_f3": 0.6, "c_d0": 2.0, "c_d12": 6.0, "c_d3": 1.0, "K_s": 1.5}
START = [Spec("f1.00", 1.0, heading=0.0), Spec("f2.00", 2.0, heading=2.1), Spec("f3.00", 3.0, heading=4.2)]
DURATION = 15.0


def _truth(effect: str) -> dict[str, float]:
    model = compiled()
    return TRUTH | {p: model.param_info[p].typical for p in model.effects[effect]}


def _start(tmp_path: Path, effect: str):
    return load_dataset(make_dataset(tmp_path / "start", START, _truth(effect), noise=0.001, seed=5, duration=DURATION))


def _check_invisible(dataset, effect: str) -> None:
    record, _, _ = diagnose(dataset, top=2, verbose=False)
    row = next(r for r in record.ranking if r.effect == effect)
    assert not row.distinguishable and record.best != effect


def _check_runs(record: dict, effect: str) -> None:
    limits = ServoLimits()
    assert len(record["runs"]) == 3
    for run in record["runs"]:
        assert run["duration_s"] == DURATION
        for key, name in (("frequency_hz", "frequency"), ("amplitude_m", "amplitude"), ("bias_rad", "bias")):
            assert ranges.check(name, run[key], name) is None  # inside the operating range
        assert run["peak_torque_nm"] <= limits.torque_nm and run["peak_mechanical_power_w"] <= limits.power_w
    last = record["runs"][-1]["predictions"][effect]
    assert last["distinguishable"] and last["detection_probability"] >= 0.9


def _verify(tmp_path: Path, record: dict, effect: str) -> None:
    """Synthesize the suggested runs with the same truth, add them, diagnose the enlarged set."""
    new = [
        Spec(f"design{k}", r["frequency_hz"], a=r["amplitude_m"], b=r["bias_rad"], heading=r["heading0_rad"])
        for k, r in enumerate(record["runs"], start=1)
    ]
    truth = _truth(effect)
    enlarged = make_dataset(tmp_path / "enlarged", START + new, truth, noise=0.001, seed=5, duration=DURATION)
    result, _, _ = diagnose(load_dataset(enlarged), top=2, verbose=False)
    row = next(r for r in result.ranking if r.effect == effect)
    predicted = record["runs"][-1]["predictions"][effect]
    sys.stderr.write(
        f"{effect}: predicted noncentrality {predicted['noncentrality']:.1f}, half-width "
        f"{predicted['half_width']}; refit Delta AIC {row.delta_aic:.1f}, parameters {row.parameters}, "
        f"ci95 {row.ci95}\n"
    )
    assert result.best == effect
    for name, value in truth.items():
        if name in row.ci95:
            lo, hi = row.ci95[name]
            assert lo <= value <= hi


def test_fin_aoa_force_through_the_command_line(tmp_path):
    effect = "fin_aoa_force"
    start = _start(tmp_path, effect)
    _check_invisible(start, effect)
    out = tmp_path / "design"
    cmd = [sys.executable, "-m", "werofi_cg.design", str(start.root), "--candidates", "c_n", "--budget", "3"]
    cmd += ["--duration", str(DURATION), "--out", str(out), "--quiet"]
    done = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    assert (out / "design.png").stat().st_size > 0
    text = (out / "design.json").read_text()
    record = json.loads(text)
    assert set(record["candidates"]) == {effect}
    _check_runs(record, effect)
    _verify(tmp_path, record, effect)
    again = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert again.returncode == 2 and "pass --force" in again.stderr
    assert (out / "design.json").read_text() == text


@pytest.mark.parametrize("effect", ["pf_damping"])
def test_a_second_library_effect_through_the_library(tmp_path, effect):
    start = _start(tmp_path, effect)
    _check_invisible(start, effect)
    model = compiled()
    d = design(start, candidates=list(model.effects[effect]), budget=3, duration=DURATION)
    record = json.loads(json.dumps(to_json(d)))  # what design.json holds
    _check_runs(record, effect)
    _verify(tmp_path, record, effect)


def test_runs_suggested_for_a_coefficient_the_data_leave_open_determine_it(tmp_path):
    # c_f3, the fin's axial drag, on four 10 s runs (the coverage study's kind): its profile runs from
    # bound to bound. The runs the design suggests for it, synthesized with the same truth and added,
    # close its profile interval around the truth, about as narrow as predicted.
    start_specs = [
        Spec("r0", 1.5, a=0.075, heading=0.0),
        Spec("r1", 2.5, a=0.075, heading=2.1),
        Spec("r2", 3.5, a=0.075, heading=4.2),
        Spec("r3", 2.0, a=0.085, b=0.47, heading=1.0),
    ]
    start = load_dataset(make_dataset(tmp_path / "start", start_specs, TRUTH, noise=0.001, seed=5, duration=10.0))
    before = Identification(intervals="profile", verbose=False).fit(start)
    assert any(w.startswith("c_f3 is not determined") for w in before.uncertainty_.warnings)
    record = json.loads(json.dumps(to_json(design(start, candidates=["c_f3"], budget=6, duration=30.0))))
    assert record["kind"] == "coefficients" and set(record["now"]) == {"c_f3"}
    widths = [record["now"]["c_f3"]["half_width"]["c_f3"]]
    widths += [r["predictions"]["c_f3"]["half_width"]["c_f3"] for r in record["runs"]]
    assert all(b < a for a, b in zip(widths, widths[1:])), widths  # each run adds information
    limits = ServoLimits()
    for run in record["runs"]:
        for key, name in (("frequency_hz", "frequency"), ("amplitude_m", "amplitude"), ("bias_rad", "bias")):
            assert ranges.check(name, run[key], name) is None
        assert run["peak_torque_nm"] <= limits.torque_nm and run["peak_mechanical_power_w"] <= limits.power_w
    new = [
        Spec(f"d{k}", r["frequency_hz"], a=r["amplitude_m"], b=r["bias_rad"], heading=r["heading0_rad"], duration=30.0)
        for k, r in enumerate(record["runs"], start=1)
    ]
    enlarged = load_dataset(
        make_dataset(tmp_path / "enlarged", start_specs + new, TRUTH, noise=0.001, seed=5, duration=10.0)
    )
    after = Identification(intervals="profile", verbose=False).fit(enlarged)
    lo, hi = after.uncertainty_.ci95["c_f3"]
    predicted = ", ".join(f"{w:.3g}" for w in widths)
    sys.stderr.write(f"c_f3: predicted +-{predicted} (now, then per run), profile [{lo:.3f}, {hi:.3f}]\n")
    assert not any(w.startswith("c_f3 is not determined") for w in after.uncertainty_.warnings)
    assert lo <= TRUTH["c_f3"] <= hi and hi - lo < 0.75 * (1.0 - 0.01)
    assert 0.4 < (hi - lo) / 2 / widths[-1] < 2.5
