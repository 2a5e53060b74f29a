"""Diagnosis (diagnose/refits.py): the missing effect is found where the data can show it, and nothing is sold
otherwise."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from werofi_cg.diagnose.refits import diagnose
from werofi_cg.measurements.dataset import load_dataset
from werofi_cg.measurements.synth import Spec, make_dataset

ROOT = Path(__file__).resolve().parents[1]
TRUTH = {"c_m": 0.2, "c_f0": 0.1, "c_f12": 0.5, "c_f3": 0.6, "c_d0": 2.0, "c_d12": 6.0, "c_d3": 1.0, "K_s": 1.5}
# Straight runs at three headings and a turn, as the issue asks.
RUNS = [
    Spec("f1.50", 1.5, heading=0.0),
    Spec("f2.25", 2.25, heading=2.1),
    Spec("f3.00", 3.0, heading=4.2),
    Spec("turn", 2.0, b=0.47, heading=1.0),
]


def data(tmp_path_factory, name: str, **effect: float):
    return load_dataset(
        make_dataset(tmp_path_factory.mktemp(name) / "set", RUNS, TRUTH | effect, noise=0.001, seed=5, duration=15.0)
    )


@pytest.fixture(scope="module")
def current(tmp_path_factory):
    return data(tmp_path_factory, "current", u_cx=0.02, u_cy=-0.015)


def test_water_current_is_found_and_recovered(current, tmp_path):
    record, base, _ = diagnose(current, top=1, verbose=False)
    first = record.ranking[0]
    assert first.effect == "water_current" and first.distinguishable
    assert record.best == "water_current" and not record.unexplained
    assert first.error_after_percent <= 1.2 * record.noise_floor_percent
    assert first.delta_aic < -10
    for name, truth in (("u_cx", 0.02), ("u_cy", -0.015)):
        lo, hi = first.ci95[name]
        assert lo <= truth <= hi
    # The cheap score-test prediction already points at the current, before any refit.
    assert first.predicted_gain > 0.5 * (record.error_percent - record.noise_floor_percent)


def test_no_effect_nothing_is_sold(tmp_path_factory):
    record, _, _ = diagnose(data(tmp_path_factory, "none"), top=1, verbose=False)
    assert record.best is None
    assert record.unexplained is False
    assert record.error_percent < 1.05 * record.noise_floor_percent


@pytest.mark.parametrize(
    "effect", ["servo_delay", "pf_damping", "head_yaw_damping", "lateral_added_mass", "fin_aoa_force"]
)
def test_each_library_effect_is_found_or_reported_invisible(tmp_path_factory, effect):
    # Each effect on at its typical (plausible) value. Where this data can reveal it, it is found
    # and confirmed; where it cannot (much of an effect hides behind a re-tuning of the eight
    # baseline parameters), the report says so, names the absorbing parameters and what data
    # would show it, and no wrong effect is named best.
    from werofi_cg.model.compiled import compiled

    model = compiled()
    params = {p: model.param_info[p].typical for p in model.effects[effect]}
    record, _, _ = diagnose(data(tmp_path_factory, effect, **params), top=1, verbose=False)
    row = next(r for r in record.ranking if r.effect == effect)
    assert record.best in (None, effect)
    assert row.would_show_it
    if row.distinguishable:
        # Calibration: "distinguishable" promises that a refit confirms the effect at this value.
        assert record.ranking[0].effect == effect
        assert record.best == effect and row.delta_aic < -10
    else:
        assert row.detection_probability < 0.9
    if record.best == effect:
        assert row.error_after_percent <= 1.2 * record.noise_floor_percent
        for name, value in params.items():
            lo, hi = row.ci95[name]
            assert lo <= value <= hi
    if not row.distinguishable:
        assert row.absorbed_by or row.unmimicable_share < 0.5
        assert not record.unexplained or record.error_percent > 1.05 * record.noise_floor_percent


def test_cli_outputs_and_refusals(current, tmp_path):
    out = tmp_path / "diag"
    done = subprocess.run(
        [sys.executable, "-m", "werofi_cg.diagnose", str(current.root), "--out", str(out), "--quiet", "--top", "0"],
        cwd=ROOT,
        capture_output=True,
        text=True,
    )
    assert done.returncode == 0, done.stderr
    record = json.loads((out / "diagnosis.json").read_text())
    assert set(record) >= {"ranking", "best", "unexplained", "noise_floor_percent"}
    assert {r["effect"] for r in record["ranking"]} >= {
        "pf_damping",
        "water_current",
        "head_yaw_damping",
        "lateral_added_mass",
        "servo_delay",
        "fin_aoa_force",
    }
    for row in record["ranking"]:
        assert set(row) >= {
            "effect",
            "predicted_gain",
            "error_before_percent",
            "error_after_percent",
            "parameters",
            "ci95",
            "delta_aic",
            "distinguishable",
            "absorbed_by",
        }
    html = (out / "diagnosis.html").read_text()
    assert "data:image/png;base64," in html and "http://" not in html
    again = subprocess.run(
        [sys.executable, "-m", "werofi_cg.diagnose", str(current.root), "--out", str(out), "--quiet"],
        cwd=ROOT,
        capture_output=True,
        text=True,
    )
    assert again.returncode == 2 and "pass --force" in again.stderr
    bad = subprocess.run(
        [
            sys.executable,
            "-m",
            "werofi_cg.diagnose",
            str(current.root),
            "--out",
            str(tmp_path / "x"),
            "--fit",
            str(tmp_path / "missing.json"),
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
    )
    assert bad.returncode == 2 and "missing.json" in bad.stderr
