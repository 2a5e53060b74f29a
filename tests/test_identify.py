"""Identification (Eq. 22): recovers known parameters, honest intervals, refuses bad input."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from werofi_cg.identify.fit import Identification
from werofi_cg.measurements.dataset import load_dataset
from werofi_cg.measurements.synth import Spec, make_dataset

ROOT = Path(__file__).resolve().parents[1]
TRUTH = {"c_m": 0.2, "c_f0": 0.1, "c_f12": 0.5, "c_f3": 0.6, "c_d0": 2.0, "c_d12": 6.0, "c_d3": 1.0, "K_s": 1.5}
RUNS = [
    Spec("f1.50", 1.5, heading=0.0),
    Spec("f2.25", 2.25, heading=1.2),
    Spec("f3.00", 3.0, heading=2.4),
    Spec("turn", 2.0, b=0.47, role="validate"),
]


@pytest.fixture(scope="module")
def clean(tmp_path_factory):
    return load_dataset(make_dataset(tmp_path_factory.mktemp("clean") / "set", RUNS, TRUTH, noise=0.0, duration=10.0))


@pytest.fixture(scope="module")
def noisy(tmp_path_factory):
    # A 100 Hz camera and a turn among the identification runs: enough to pin down several parameters.
    runs = RUNS[:3] + [Spec("turn", 2.0, b=0.47, heading=0.5)]
    return load_dataset(
        make_dataset(
            tmp_path_factory.mktemp("noisy") / "set", runs, TRUTH, noise=0.001, seed=3, duration=20.0, rate=100.0
        )
    )


def test_noise_free_recovers_every_parameter_within_one_percent(clean):
    # From the Table III start values (MODEL.md Sec. 4), on positions written to 1 micrometre. Noise-free
    # data ask for an integration as exact as they are: at the default 0.1 mm, c_f0 comes out 1.4% off.
    fit = Identification(verbose=False, step_tol=1e-5).fit(clean)
    for name, value in TRUTH.items():
        assert fit.params_[name] == pytest.approx(value, rel=0.01), name
    assert fit.error_percent_ < 0.5
    assert fit.experiments_[-1]["role"] == "validate" and fit.experiments_[-1]["error_percent"] < 0.5


def test_with_noise_truth_in_intervals_and_error_at_noise_floor(noisy):
    fit = Identification(verbose=False).fit(noisy)
    unc = fit.uncertainty_
    # Well determined: off the bounds, relative standard error below 50%.
    well = [n for k, n in enumerate(fit.names_) if n not in unc.at_bound and unc.sigma[k] < 0.5 * fit.params_[n]]
    assert len(well) >= 3, f"too few well-determined parameters: {well}"
    for name in well:
        lo, hi = unc.ci95[name]
        assert lo <= TRUTH[name] <= hi, f"{name}: truth {TRUTH[name]} outside [{lo:.4g}, {hi:.4g}]"
    assert fit.error_percent_ == pytest.approx(fit.noise_floor_percent_, rel=0.1)
    assert 1.0 < fit.noise_floor_percent_ < 20.0


def test_true_model_error_equals_noise_floor(noisy):
    # Evaluate the truth itself: its error on the noisy data is what the noise floor claims.
    from werofi_cg.identify.runs import setup, tolerance_step
    from werofi_cg.identify.uncertainty import error_percent, noise_floor
    from werofi_cg.model.compiled import compiled

    model = compiled()
    fit = Identification(verbose=False)
    setups = [setup(model, e, tolerance_step(model, e, TRUTH, fit.step_tol), TRUTH) for e in noisy.identify]
    fit.model_, fit.names_, fit.params_ = model, list(TRUTH), dict(TRUTH)
    sims = fit.simulated(setups)
    num = sum(np.sum(s.weights * np.abs(s.v_meas - v)) for s, (v, _) in zip(setups, sims))
    den = sum(np.sum(s.weights * s.v_meas) for s in setups)
    floor, per = noise_floor(setups)
    assert 100 * num / den == pytest.approx(floor, rel=0.1)
    for s, (v, _), f in zip(setups, sims, per):
        assert error_percent(s, v) == pytest.approx(f, rel=0.2)


def test_trust_region_and_ipopt_find_the_same_optimum(tmp_path):
    # Two independent solvers of Eq. 22: the trust-region Gauss-Newton (exact LP steps) and Ipopt
    # on the whole NLP (residual copy and slacks). Noisy data, so the optimum is not the truth.
    ds = load_dataset(
        make_dataset(
            tmp_path / "set", [Spec("a", 1.5), Spec("b", 2.5, heading=1.0)], TRUTH, noise=0.001, seed=4, duration=6.0
        )
    )
    fix = {n: TRUTH[n] for n in ("c_f0", "c_f12", "c_d0", "K_s")}
    tr = Identification(fix=fix, verbose=False).fit(ds)
    ip = Identification(fix=fix, solver="ipopt", verbose=False).fit(ds)
    # The trust region may stop "acceptable": under 1e-6 relative progress over five steps (trust_region.py).
    assert tr.objective_value_ <= ip.objective_value_ * (1 + 1e-5)
    assert ip.objective_value_ <= tr.objective_value_ * (1 + 1e-4)
    for name in tr.names_:
        assert tr.params_[name] == pytest.approx(ip.params_[name], rel=2e-3), name
    assert tr.params_ != {n: TRUTH[n] for n in tr.names_}


def test_a_fit_is_reproducible_to_the_last_bit(tmp_path):
    ds = load_dataset(
        make_dataset(
            tmp_path / "set", [Spec("a", 2.0), Spec("b", 3.0, heading=2.0)], TRUTH, noise=0.001, seed=8, duration=6.0
        )
    )
    first = Identification(verbose=False).fit(ds)
    second = Identification(verbose=False).fit(ds)
    assert first.params_ == second.params_
    assert first.uncertainty_.ci95 == second.uncertainty_.ci95
    # The intervals use the solver's last Jacobian: it is the one a fresh AD evaluation gives.
    kept = first.jacobian()
    first._jac_cache = None
    assert np.array_equal(kept, first.jacobian())


def run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "werofi_cg.identify", *args], cwd=ROOT, capture_output=True, text=True)


def test_cli_writes_fit_json_and_never_overwrites(clean, tmp_path):
    out = tmp_path / "fit"
    done = run(str(clean.root), "--out", str(out), "--quiet")
    assert done.returncode == 0, done.stderr
    record = json.loads((out / "fit.json").read_text())
    assert set(record) >= {
        "parameters",
        "ci95",
        "at_bound",
        "objective",
        "noise_floor_percent",
        "experiments",
        "correlation",
    }
    assert {e["name"] for e in record["experiments"]} == {"f1.50", "f2.25", "f3.00", "turn"}
    # All eight free: the default linear intervals say which of them auto would replace, and why.
    distrusted = record.get("why_not_linear", {})
    assert set(distrusted) <= set(record["parameters"]) and set(record["interval_kind"].values()) == {"linear"}
    named = [w for w in record["warnings"] if w.startswith("the linear intervals of ")]
    assert distrusted and len(named) == 1 and all(n in named[0] for n in distrusted)
    assert (out / "errors.png").stat().st_size > 1000 and (out / "experiment_turn.png").exists()
    before = (out / "fit.json").read_bytes()
    again = run(str(clean.root), "--out", str(out), "--quiet")
    assert again.returncode == 2 and "pass --force" in again.stderr
    assert (out / "fit.json").read_bytes() == before


@pytest.fixture(scope="module")
def valid_set(tmp_path_factory):
    return make_dataset(tmp_path_factory.mktemp("valid") / "set", [Spec("a", 2.0)], TRUTH, duration=3.0)


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--free", "nope"], "--free nope: unknown parameter"),
        (["--free", "nu1"], "only hydrodynamic and effect parameters"),
        (["--start", "c_d0=50"], "outside its bounds"),
        (["--bounds", "c_d0=5"], "expected NAME=LOWER:UPPER"),
        (["--bounds", "c_d0=5:1"], "must be below upper"),
        (["--fix", "c_m=-1"], "'c_m' must be >= 0"),
        (["--objective", "l2"], "invalid choice"),
        (["--multistart", "-1"], "--multistart must be >= 0"),
    ],
)
def test_bad_options_are_refused(valid_set, tmp_path, args, message):
    out = tmp_path / "o"
    done = run(str(valid_set), "--out", str(out), "--quiet", *args)
    assert done.returncode == 2, done.stderr
    assert message in done.stderr and len(done.stderr.strip().splitlines()) == 1
    assert not (out / "fit.json").exists()


def test_bad_data_and_output_are_refused(valid_set, tmp_path):
    done = run(str(tmp_path / "missing"), "--out", str(tmp_path / "o"), "--quiet")
    assert done.returncode == 2 and "dataset.toml" in done.stderr
    only_validate = make_dataset(tmp_path / "v", [Spec("a", 2.0, role="validate")], TRUTH, duration=3.0)
    done = run(str(only_validate), "--out", str(tmp_path / "o"), "--quiet")
    assert done.returncode == 2 and "identify" in done.stderr
    done = run(str(valid_set), "--out", str(tmp_path / "no" / "such" / "dir"), "--quiet")
    assert done.returncode == 2 and "does not exist" in done.stderr
