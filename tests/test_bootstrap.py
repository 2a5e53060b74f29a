"""The parametric bootstrap (identify --bootstrap N) and repeated solves on the sweep executor."""

import json
import math
import subprocess
import sys

import numpy as np
import pytest
from conftest import TRUTH

from werofi_cg.identify import bootstrap
from werofi_cg.identify.bootstrap import (
    METHOD,
    MIN_REPLICATES,
    POWER_RANGE,
    from_pivot_scale,
    on_pivot_scale,
    replicate,
    stabilising_power,
    t_interval,
    tail_ranks,
)
from werofi_cg.identify.fit import Identification
from werofi_cg.identify.runs import position_noise
from werofi_cg.sweep.executor import make_executor

MODEL_BOUNDS = {"c_m": (0.01, 10.0), "c_d3": (0.01, 10.0), "K_s": (0.01, 5.0)}  # MODEL.md Sec. 4

FIX = {n: v for n, v in TRUTH.items() if n not in ("c_m", "c_d3", "K_s")}


def test_studentized_interval_inverts_a_pivot_whose_spread_scales_with_the_parameter():
    # An estimator whose spread is proportional to its value, with a median bias b on the log scale:
    # log(theta_hat) = log(theta) + b + s e. Its refits from theta_hat, studentized by their own
    # standard errors (s theta_b), give the exact interval log(theta_hat) - b -+ 1.96 s.
    rng = np.random.default_rng(3)
    est, s, b = 2.0, 0.1, 0.05
    samples = est * np.exp(b + s * rng.normal(0.0, 1.0, 200_000))
    lo, hi = t_interval(est, s * est, samples, s * samples, (0.01, 10.0))
    assert math.log(lo) == pytest.approx(math.log(est) - b - 1.96 * s, abs=0.004)
    assert math.log(hi) == pytest.approx(math.log(est) - b + 1.96 * s, abs=0.004)
    # The percentile interval of the same refits sits 2b higher on the log scale: it carries the bias.
    q_lo, q_hi = np.quantile(samples, [0.025, 0.975])
    assert lo < q_lo and hi < q_hi
    # Parameters without a positive lower bound are studentized as they are; ends clip to the bounds.
    z = rng.normal(0.0, 1.0, 200_000)
    lo, hi = t_interval(0.0, 0.01, 0.01 * z, np.full(z.size, 0.01), (-0.015, 1.0))
    assert lo == -0.015 and hi == pytest.approx(0.0196, abs=4e-4)
    # With few refits the tails are the order statistics of rank (n + 1) 0.025: the extremes of 40,
    # which a 41st draw falls between with probability 39/41 (interpolated quantiles: 37/41).
    assert tail_ranks(np.arange(40.0), 0.025) == (0.0, 39.0)
    assert tail_ranks(np.arange(199.0), 0.025) == (4.0, 194.0)
    hits = [
        tail_ranks(np.sort(d[:40]), 0.025)[0] <= d[40] <= tail_ranks(np.sort(d[:40]), 0.025)[1]
        for d in rng.normal(size=(20_000, 41))
    ]
    assert np.mean(hits) == pytest.approx(39 / 41, abs=0.006)
    # No usable standard error: the interval says nothing, the bounds.
    assert t_interval(1.0, 0.0, samples, s * samples, (0.01, 10.0)) == (0.01, 10.0)


def test_the_interval_is_exact_on_the_scale_where_the_refits_spread_is_constant():
    # An estimator with se ~ theta^0.5 (counts, say): sqrt(theta_hat) = sqrt(theta) + b + s e.
    # Its refits' own standard errors, 2 s sqrt(theta_b), give k = 0.5; on h = 2 sqrt(theta) the
    # pivot is exact: sqrt(theta) in sqrt(theta_hat) - b -+ 1.96 s. On log(theta) it is not.
    rng = np.random.default_rng(5)
    est, s, b = 2.0, 0.3, 0.1
    root = math.sqrt(est) + b + s * rng.normal(0.0, 1.0, 200_000)
    samples, ses = root**2, 2 * s * root
    assert stabilising_power(samples, ses) == pytest.approx(0.5, abs=1e-9)
    lo, hi = t_interval(est, 2 * s * math.sqrt(est), samples, ses, (0.01, 10.0))
    assert math.sqrt(lo) == pytest.approx(math.sqrt(est) - b - 1.96 * s, abs=0.004)
    assert math.sqrt(hi) == pytest.approx(math.sqrt(est) - b + 1.96 * s, abs=0.004)
    u, su, ub, sb = on_pivot_scale(est, 2 * s * math.sqrt(est), samples, ses, 1.0)  # the log scale
    q_lo, q_hi = tail_ranks(np.sort((ub - u) / sb), 0.025)
    log_hi = math.exp(u - q_lo * su)
    assert abs(math.sqrt(log_hi) - (math.sqrt(est) - b + 1.96 * s)) > 0.02
    # The power is read off the refits within POWER_RANGE, and 1 (log) when they cannot tell.
    assert stabilising_power(samples, ses * samples**3) == POWER_RANGE[1]
    assert stabilising_power(np.full(50, 2.0), np.full(50, 0.1)) == 1.0
    assert from_pivot_scale(np.array([-1.0]), 0.5)[0] == 0.0  # past h's range: the lower bound's side
    assert from_pivot_scale(np.array([1.0]), 1.5)[0] == math.inf


def test_replicates_carry_the_tracks_noise_level_and_are_reproducible(two_runs):
    fit = Identification(fix=FIX, verbose=False).fit(two_runs)
    a, b, other = replicate(fit, 0), replicate(fit, 0), replicate(fit, 1)
    for ea, eb, eo, orig in zip(a.experiments, b.experiments, other.experiments, two_runs.experiments):
        assert np.array_equal(ea.x, eb.x) and not np.array_equal(ea.x, eo.x)
        # The synth drew 1 mm; the replicate's noise is the level estimated from the measured track.
        assert position_noise(ea.t, ea.x, ea.y) == pytest.approx(0.001, rel=0.15)
        assert position_noise(orig.t, orig.x, orig.y) == pytest.approx(0.001, rel=0.15)


def test_bootstrap_and_multistart_are_the_same_on_two_processes_as_serial(two_runs):
    serial = Identification(fix=FIX, bootstrap=MIN_REPLICATES, multistart=2, verbose=False).fit(two_runs)
    executor = make_executor(None, 2, "spawn")
    try:
        parallel = Identification(fix=FIX, bootstrap=MIN_REPLICATES, multistart=2, verbose=False)
        parallel.fit(two_runs, executor=executor)
    finally:
        executor.close()
    assert parallel.params_ == serial.params_
    assert parallel.uncertainty_.ci95 == serial.uncertainty_.ci95
    unc = serial.uncertainty_
    assert set(unc.kind.values()) == {"bootstrap"} and unc.bootstrap["replicates"] == MIN_REPLICATES
    # 20 refits: the tails are the extremes, which hold 19/21, and the fit says so.
    assert any("hold 0.905" in w for w in unc.warnings), unc.warnings
    for name in serial.names_:  # the estimate inside; same order of size as the linear interval
        lo, hi = unc.ci95[name]
        lin = unc.linear_ci95[name]
        assert lo <= serial.params_[name] <= hi, name
        assert 0.2 < (hi - lo) / (lin[1] - lin[0]) < 5.0, name


def test_fewer_refits_than_recommended_are_named_in_the_warnings(two_runs, monkeypatch):
    # The interval's ends are the refits of rank floor((N + 1) 0.025): the extremes below 79, rank 2 below 100.
    fit = Identification(fix=FIX, verbose=False).fit(two_runs)
    theta = np.array([fit.params_[n] for n in fit.names_])
    se = bootstrap.linear_sigma(fit)
    rng = np.random.default_rng(5)

    def refits(f, executor=None):
        samples = theta * np.exp(0.05 * rng.normal(size=(f.bootstrap, theta.size)))
        return samples, se * samples / theta, 0

    monkeypatch.setattr(bootstrap, "refits", refits)
    cases = ((38, "extremes, which hold 0.949"), (39, "of rank 1 from"), (79, "of rank 2 from"), (99, "of rank 2 from"))
    for n, says in (*cases, (100, None)):
        fit.bootstrap = n
        unc = bootstrap.apply_bootstrap(fit)
        assert set(unc.kind.values()) == {"bootstrap"}
        named = [w for w in unc.warnings if "extremes" in w or "ends rest on" in w]
        assert len(named) == (says is not None) and all(says in w for w in named), (n, named)


def test_cli_refuses_bad_bootstrap_and_idle_executor_options(tmp_path):
    from werofi_cg.cli import identify as cli

    assert cli.MIN_REPLICATES == MIN_REPLICATES
    for extra, says in (
        (["--bootstrap", "5"], "--bootstrap 5"),
        (["--workers", "2"], "--workers"),
        (["--scheduler", "local:2"], "--scheduler"),
        (["--bootstrap", "40", "--workers", "0"], "--workers 0"),
    ):
        out = tmp_path / "out"
        cmd = [sys.executable, "-m", "werofi_cg.identify", "--out", str(out), *extra]
        proc = subprocess.run(cmd, capture_output=True, text=True)
        assert proc.returncode == 2, proc.stderr
        assert len(proc.stderr.strip().splitlines()) == 1 and says in proc.stderr
        assert not out.exists()


def test_cli_bootstrap_records_its_kind_and_settings(tmp_path):
    data, fit = tmp_path / "data", tmp_path / "fit"
    runs = ["--experiment", "f=1.5,duration=6", "--experiment", "f=2.5,duration=6,heading=2"]
    subprocess.run([sys.executable, "-m", "werofi_cg.synth", "--out", str(data), *runs, "--seed", "4"], check=True)
    cmd = [sys.executable, "-m", "werofi_cg.identify", str(data), "--out", str(fit), "--quiet", "--workers", "2"]
    cmd += ["--bootstrap", "20", "--seed", "3"] + [f"--fix={n}={v}" for n, v in FIX.items()]
    subprocess.run(cmd, check=True, capture_output=True)
    record = json.loads((fit / "fit.json").read_text())
    assert set(record["interval_kind"].values()) == {"bootstrap"}
    # No linear interval is reported, so none is named as distrusted (intervals.distrusted).
    assert not record["why_not_linear"] and not any(w.startswith("the linear intervals of") for w in record["warnings"])
    assert record["bootstrap"]["replicates"] == 20 and record["bootstrap"]["seed"] == 3
    assert record["bootstrap"]["method"] == METHOD
    # The record holds what the interval was made of: t_interval on it gives fit.json's interval.
    boot = record["bootstrap"]
    for name in record["interval_kind"]:
        assert len(boot["estimates"][name]) == len(boot["standard_errors"][name]) == boot["converged"]
        refits = np.array(boot["estimates"][name]), np.array(boot["standard_errors"][name])
        again = t_interval(record["parameters"][name], boot["pivot_se"][name], *refits, MODEL_BOUNDS[name])
        assert again == pytest.approx(tuple(record["ci95"][name]), rel=1e-12), name


def test_every_executor_maps_in_the_items_order():
    pytest.importorskip("distributed")
    items = [-3, 1, -2, 5, 0]
    for scheduler, workers in ((None, 1), (None, 2), ("local:2", None)):
        executor = make_executor(scheduler, workers, "spawn")
        try:
            assert executor.map(abs, items) == [3, 1, 2, 5, 0], executor.name
        finally:
            executor.close()
