"""95% intervals: the sandwich's parts against Monte Carlo, profile intervals and their kind.

The coverage study itself is ``python -m bench.coverage`` (200 sets, minutes); its small
version here is 40 sets with the default (linear) intervals and lateral added mass freed. A calibrated 95% interval
covers fewer than 32 of 40 truths with probability below 1% (binomial), so 0.80 is the
threshold. It passes because the fit compares the measured speed with the simulated one
as camera noise biases it (``Identification.noise_bias``, the default); without that the
estimate is biased and c_m covers about 0.68.
"""

import json
import math
from pathlib import Path

import numpy as np
import pytest
from conftest import TRUTH
from scipy.signal import savgol_coeffs

from werofi_cg.identify.fit import Identification
from werofi_cg.identify.uncertainty import density_at_zero, long_run_covariance, score_covariance
from werofi_cg.measurements.dataset import load_dataset
from werofi_cg.measurements.synth import make_dataset


def _filtered_noise(rng: np.random.Generator, n: int) -> np.ndarray:
    """Camera noise through the speed estimator's interior rows (15 samples at 50 Hz)."""
    coef = savgol_coeffs(15, 3, deriv=1, delta=0.02, use="dot")
    return np.convolve(rng.normal(0, 1e-3, n + 14), coef[::-1], mode="valid")


def test_flat_top_score_variance_matches_monte_carlo_where_bartlett_overstates_it():
    # The L1 score sum_j sign(r_j) J_j for slowly varying J (tail-beat harmonics) and the
    # estimator's correlated noise: the flat-top kernel is within 25% of the true variance.
    rng = np.random.default_rng(1)
    n, rate = 1000, 50.0
    t = np.arange(n) / rate
    jac = np.column_stack([np.ones(n), np.sin(2 * np.pi * 3 * t), np.cos(2 * np.pi * 5 * t)])
    scores = [np.sign(_filtered_noise(rng, n))[:, None] * jac for _ in range(1500)]
    truth = np.var([g.sum(axis=0) for g in scores], axis=0)
    flat = np.mean([np.diag(long_run_covariance(g, [n], [rate])) for g in scores[:200]], axis=0)
    bartlett = np.mean([np.diag(score_covariance(g, [n], [rate])) for g in scores[:200]], axis=0)
    assert np.all(np.abs(flat / truth - 1) < 0.25), flat / truth
    # What the old intervals used: too high for a slowly varying column, too low at the beat's harmonics.
    assert bartlett[0] / truth[0] > 1.5 and np.all(bartlett[1:] / truth[1:] < 0.9), bartlett / truth


def test_density_at_zero_of_gaussian_residuals():
    rng = np.random.default_rng(2)
    scale = np.where(np.arange(4000) < 2000, 0.005, 0.01)
    r = rng.normal(0, 1, 4000) * scale
    f0 = density_at_zero(r, scale, np.ones(4000))
    assert f0 == pytest.approx(1 / (scale * math.sqrt(2 * math.pi)), rel=0.08)


def test_profile_intervals_say_their_kind_and_contain_the_estimate(two_runs):
    fix = {n: TRUTH[n] for n in TRUTH if n not in ("c_d3", "K_s")}
    fit = Identification(fix=fix, intervals="profile", verbose=False).fit(two_runs)
    unc = fit.uncertainty_
    assert set(unc.kind.values()) == {"profile"}
    assert set(unc.linear_ci95) == set(fit.names_)
    for name in fit.names_:
        lo, hi = unc.ci95[name]
        assert lo < fit.params_[name] < hi, name
        # Near a quadratic optimum, the profile interval is about the linear one (same scale).
        lin = unc.linear_ci95[name]
        assert 0.3 < (hi - lo) / (lin[1] - lin[0]) < 3.0, name
    assert fit.profile_cost_.refits >= 4
    linear = Identification(fix=fix, verbose=False).fit(two_runs)
    assert set(linear.uncertainty_.kind.values()) == {"linear"} and linear.profile_cost_ is None


def test_the_profile_of_a_single_free_parameter_is_its_objective(two_runs):
    # No other parameter to refit: the profile is S itself, and its interval holds the estimate.
    fix = {n: TRUTH[n] for n in TRUTH if n != "K_s"}
    fit = Identification(fix=fix, intervals="profile", verbose=False).fit(two_runs)
    lo, hi = fit.uncertainty_.ci95["K_s"]
    assert fit.uncertainty_.kind["K_s"] == "profile" and lo < fit.params_["K_s"] < hi
    assert fit.profile_cost_.unconverged == 0


@pytest.mark.slow
def test_coverage_of_forty_sets_is_at_least_080_with_an_effect_parameter_freed():
    # Lateral added mass hidden at a truth drawn in [0.2, 1] and freed with c_m, c_d3, K_s.
    from bench.coverage import one_set, summarise

    free = ("c_m", "c_d3", "K_s", "c_my")
    results = [one_set((i, 7, free, 8.0, 50.0, 1 / 300, "linear", "l1", True)) for i in range(40)]
    summary = summarise(results, free)
    assert summary["failed"] == 0
    for name, row in summary["table"].items():
        assert row["chosen"]["coverage"] >= 0.80, (name, row)


def test_the_diagnosis_refit_reaches_the_joint_fit_and_its_interval():
    # diagnose's path (a baseline without the effect, then refits.refit_with from the score test's
    # step) ends at the optimum of fitting the effect jointly, with the same interval: so the
    # coverage of the joint fit (above; python -m bench.coverage --refit for the path itself) is the refit's.
    from bench.coverage import one_set

    free = ("c_m", "c_d3", "K_s", "c_my")
    joint = one_set((1, 7, free, 8.0, 50.0, 1 / 300, "linear", "l1", True))
    refit = one_set((1, 7, free, 8.0, 50.0, 1 / 300, "linear", "l1", True, 0, "lateral_added_mass"))
    assert refit["estimate"]["c_my"] == pytest.approx(joint["estimate"]["c_my"], rel=1e-3)
    for end_r, end_j in zip(refit["intervals"]["c_my"]["chosen"], joint["intervals"]["c_my"]["chosen"]):
        assert end_r == pytest.approx(end_j, rel=1e-2, abs=1e-3)


def test_cli_intervals_auto_records_the_kind_of_each_interval(tmp_path):
    import json
    import subprocess
    import sys

    data, fit = tmp_path / "data", tmp_path / "fit"
    runs = ["--experiment", "f=1.5,duration=10", "--experiment", "f=3,duration=10,heading=1"]
    subprocess.run([sys.executable, "-m", "werofi_cg.synth", "--out", str(data), *runs, "--seed", "4"], check=True)
    cmd = [sys.executable, "-m", "werofi_cg.identify", str(data), "--out", str(fit), "--quiet"]
    cmd += ["--intervals", "auto", "--fix", "c_f0=0.1", "--fix", "c_f12=0.1", "--fix", "c_f3=0.1"]
    subprocess.run(cmd, check=True, capture_output=True)
    record = json.loads((fit / "fit.json").read_text())
    kinds = record["interval_kind"]
    assert set(kinds) == set(record["parameters"]) and set(kinds.values()) <= {"linear", "profile"}
    for name, kind in kinds.items():
        if kind == "profile":  # a profile is there because a check failed, and the check is named
            assert name in record["why_not_linear"] and name in record["linear_ci95"]
        lo, hi = record["ci95"][name]
        assert lo <= record["parameters"][name] <= hi


@pytest.fixture(scope="module")
def eight_free(tmp_path_factory):
    """Set 0 of the coverage study (python -m bench.coverage, seed 2024): all eight free, a shallower valley."""
    from bench.coverage import BASELINE, draw_set, run_specs

    truth, runs, noise_seed = draw_set(0, 2024, BASELINE)
    specs = run_specs(runs)
    root = tmp_path_factory.mktemp("eight") / "set"
    make_dataset(root, specs, truth, noise=0.001, seed=noise_seed, duration=10.0, rate=50.0, step=1 / 300)
    ds = load_dataset(root)
    linear = Identification(step=1 / 300, verbose=False).fit(ds)
    profiled = Identification(step=1 / 300, intervals="profile", verbose=False).fit(ds)
    return ds, linear, profiled


@pytest.mark.slow
def test_a_profile_below_the_optimum_restarts_the_fit_there(eight_free):
    # From its default start the eight-parameter fit stops in a shallower valley; a profile refit
    # finds a lower objective, and the fit restarts from it (intervals.settle).
    _, linear, profiled = eight_free
    assert linear.restarts_ == 0 and profiled.restarts_ >= 1
    assert profiled.objective_value_ < linear.objective_value_ * (1 - 1e-3)
    assert not any("lower objective" in w for w in profiled.uncertainty_.warnings)


@pytest.mark.slow
def test_with_all_eight_free_the_linear_fit_distrusts_its_intervals(eight_free):
    # K_s's linear interval under-covers with all eight free (0.84, README); the default fit must say so.
    _, linear, _ = eight_free
    assert {"K_s", "c_d3"} <= set(linear.uncertainty_.why) <= set(linear.names_)


@pytest.mark.slow
def test_a_profile_from_bound_to_bound_is_named_not_determined(eight_free):
    # c_f3, the fin's axial drag, trades off against the head's (S_x3 is a tenth of S_x0): in set 0
    # its profile never reaches the threshold, and the fit says so in words, for it and for no
    # parameter whose interval ends inside its bounds.
    _, _, fit = eight_free
    bounds = zip(fit.names_, fit.problem_.lower * fit.problem_.scale, fit.problem_.upper * fit.problem_.scale)
    spanning = {n for n, lo, hi in bounds if np.allclose(fit.uncertainty_.ci95[n], (lo, hi), rtol=1e-12)}
    named = {w.split(" ")[0] for w in fit.uncertainty_.warnings if "is not determined by these data" in w}
    assert "c_f3" in spanning and named == spanning, (spanning, named)


@pytest.mark.slow
def test_profile_ends_lie_at_one_deviance_by_an_independent_constrained_fit(eight_free):
    # Both ends of a profile interval are at D = 3.84 with one scale kappa, so an independent fit
    # (the whole solver, the parameter held at the end, the others started at the optimum) rises
    # above the optimum by the same amount at either end. A refit that stops short or starts down
    # the wrong side of the valley puts an end too near the estimate, where the rise is smaller.
    ds, _, fit = eight_free
    for name in ("c_m", "c_d3", "K_s"):
        rises = []
        for end in fit.uncertainty_.ci95[name]:
            start = {n: v for n, v in fit.params_.items() if n != name}
            held = Identification(step=1 / 300, fix={name: end}, start=start, verbose=False).fit(ds)
            rises.append(held.objective_value_ - fit.objective_value_)
        assert min(rises) > 0, (name, rises)
        assert 0.75 < rises[0] / rises[1] < 1.33, (name, fit.uncertainty_.ci95[name], rises)


def test_a_resumed_coverage_study_keeps_its_sets_and_runs_only_the_missing_ones(tmp_path, capsys):
    # A long study interrupted (or extended from 40 sets to 200) must not redo or alter what it has.
    from bench.coverage import main

    common = ["--workers", "1", "--free", "c_m,K_s", "--duration", "3", "--intervals", "linear"]
    first, second = tmp_path / "first.json", tmp_path / "second.json"
    assert main(common + ["--sets", "1", "--json", str(first)]) == 0
    assert main(common + ["--sets", "2", "--json", str(second), "--resume", str(first)]) == 0
    a, b = json.loads(first.read_text()), json.loads(second.read_text())
    assert [r["index"] for r in b["sets"]] == [0, 1] and b["sets"][0] == a["sets"][0]
    assert b["summary"]["sets"] == 2
    with pytest.raises(SystemExit) as stop:
        main(["--free", "c_m", "--sets", "2", "--json", str(tmp_path / "x.json"), "--resume", str(first)])
    assert stop.value.code == 2 and "--free c_m,K_s" in capsys.readouterr().err
    assert not (tmp_path / "x.json").exists()
    # A study from before the multistart's screen (no "starts" recorded) resumes without extra
    # starts; with them it is another estimator's and is refused.
    before = {k: v for k, v in a["settings"].items() if k != "starts"}
    old = tmp_path / "random.json"
    old.write_text(json.dumps(a | {"settings": before}))
    assert main(common + ["--sets", "1", "--json", str(tmp_path / "same.json"), "--resume", str(old)]) == 0
    old.write_text(json.dumps(a | {"settings": before | {"multistart": 2}}))
    with pytest.raises(SystemExit) as stop:
        main(common + ["--multistart", "2", "--sets", "2", "--json", str(tmp_path / "y.json"), "--resume", str(old)])
    assert stop.value.code == 2 and "starts random" in capsys.readouterr().err
    assert not (tmp_path / "y.json").exists()
    with pytest.raises(SystemExit) as stop:  # the diagnosis's refits would ignore the extra starts
        main(common + ["--refit", "lateral_added_mass", "--multistart", "2", "--json", str(tmp_path / "z.json")])
    assert stop.value.code == 2 and "not with --refit" in capsys.readouterr().err


def test_a_linear_fit_names_the_intervals_auto_would_profile(two_runs):
    # The default intervals stay linear for cost; the checks auto applies cost two objective values
    # each, so a linear fit says which of its intervals the data do not support, and they are the
    # ones auto profiles (same data, same optimum: auto does not restart here).
    fix = {n: TRUTH[n] for n in TRUTH if n not in ("c_m", "c_d3", "K_s")}
    linear = Identification(fix=fix, verbose=False).fit(two_runs)
    auto = Identification(fix=fix, intervals="auto", verbose=False).fit(two_runs)
    assert auto.restarts_ == 0
    profiled = {n for n, k in auto.uncertainty_.kind.items() if k == "profile"}
    assert profiled and set(linear.uncertainty_.why) == profiled
    assert linear.uncertainty_.why == auto.uncertainty_.why
    named = [w for w in linear.uncertainty_.warnings if w.startswith("the linear intervals of ")]
    assert len(named) == 1 and all(n in named[0] for n in profiled)
    unchecked = Identification(fix=fix, check_linear=False, verbose=False).fit(two_runs)
    assert unchecked.uncertainty_.why == {} and unchecked.uncertainty_.ci95 == linear.uncertainty_.ci95


def test_two_coverage_studies_are_compared_on_the_sets_both_ran(tmp_path, capsys):
    from bench.coverage_pair import main

    def study(path, misses, design="c_f3"):
        sets = []
        for i, miss in enumerate(misses):
            hit = {"chosen": [0.5, 2.0]}
            gone = {"chosen": [3.0, 4.0]}
            intervals = {n: gone if n in miss else hit for n in ("a", "b")}
            sets.append({"index": i, "truth": {"a": 1.0, "b": 1.0}, "intervals": intervals, "objective": 1.0 + 0.1 * i})
        settings = {"seed": 2024, "free": "a,b", "design": design, "duration": 10.0, "rate": 50.0, "step": 0.01}
        path.write_text(json.dumps({"settings": settings, "sets": sets}))
        return str(path)

    old = study(tmp_path / "old.json", [(), ("a", "b"), ("a",), ()])
    new = study(tmp_path / "new.json", [(), (), ("b",)])  # cut short: three sets
    fitted = json.loads(Path(new).read_text())
    fitted["sets"][1]["objective"] = 1.0  # set 1 fitted deeper (1.0 against 1.1), set 2 tied
    Path(new).write_text(json.dumps(fitted))
    assert main([old, new, "--many", "2"]) == 0
    out = capsys.readouterr().out
    assert "3 sets in common" in out and "first: 0 failed fits" in out
    assert "| first | 0.333 | 0.667 |" in out and "| second | 1.000 | 0.667 |" in out
    assert "first: 1 sets miss 2 or more: 1" in out and "second: 0 sets miss 2 or more: -" in out
    assert "lower in 1: 1 (-9.09%)" in out and "higher in 0: -" in out
    with pytest.raises(SystemExit) as stop:
        main([old, study(tmp_path / "four.json", [()], design="four")])
    assert stop.value.code == 2 and "design four against c_f3" in capsys.readouterr().err


def test_an_objective_recomputed_for_an_old_study_is_the_one_the_fit_recorded(tmp_path, capsys):
    # Studies from before "objective" was recorded are compared by making each set's data again
    # and evaluating the model at its estimate: that must reproduce the fit's own objective.
    from bench.coverage import main as coverage
    from bench.coverage_pair import evaluate_objectives

    study = tmp_path / "study.json"
    args = ["--workers", "1", "--free", "c_m,K_s", "--duration", "3", "--intervals", "linear", "--sets", "2"]
    assert coverage(args + ["--json", str(study)]) == 0
    data = json.loads(study.read_text())
    recorded = {r["index"]: r.pop("objective") for r in data["sets"]}
    sets = {r["index"]: r for r in data["sets"]}
    evaluate_objectives(sets, data["settings"])
    for i, value in recorded.items():
        assert sets[i]["objective"] == pytest.approx(value, rel=1e-9)
    assert recorded[0] != pytest.approx(recorded[1], rel=1e-3)  # two sets, two data sets
