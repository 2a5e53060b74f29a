"""Irregular sampling: dropped frames, timestamp jitter and gaps, from the estimator to the CLI.

Irregular tracks are cut from one track sampled finely on the RK4 grid itself, so every
kept sample is the model's exact marker position at its (jittered) time: nothing is
interpolated, and the regular and irregular versions share the truth and the noise.
"""

from __future__ import annotations

import re
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from werofi_cg import simulate
from werofi_cg.identify.fit import Identification
from werofi_cg.identify.runs import setup
from werofi_cg.measurements.dataset import Experiment, load_dataset
from werofi_cg.measurements.estimator import estimate_speed, find_gaps, trapezoid_weights, velocity_operator
from werofi_cg.measurements.synth import Spec, make_dataset

ROOT = Path(__file__).resolve().parents[1]
RATE = 50  # the camera
FINE = 1000  # the finely sampled source track, on its own RK4 grid (step 1 / FINE)
GAP = (5.0, 7.0)  # a 2 s gap [s]
TRUTH = {"c_m": 0.2, "c_f0": 0.1, "c_f12": 0.5, "c_f3": 0.6, "c_d0": 2.0, "c_d12": 6.0, "c_d3": 1.0, "K_s": 1.5}


def regular(n_fine: int, fine: int = FINE) -> np.ndarray:
    """Indices of the camera frames in a track sampled at ``fine`` Hz."""
    return np.arange(0, n_fine, fine // RATE)


def irregular(
    n_fine: int,
    rng: np.random.Generator,
    fine: int = FINE,
    jitter: float = 0.1,
    drop: float = 0.05,
    gap: tuple[float, float] | None = GAP,
) -> np.ndarray:
    """Camera frames with +-``jitter`` of a frame of timing jitter, ``drop`` of them lost, and a gap."""
    every = fine // RATE
    base = np.arange(every, n_fine - every, every)
    k = int(round(jitter * every))
    idx = base + rng.integers(-k, k + 1, base.size)
    idx = idx[rng.random(idx.size) >= drop]
    idx = np.concatenate([[0], idx, [n_fine - 1]])
    if gap is not None:
        t = idx / fine
        idx = idx[(t < gap[0]) | (t >= gap[1])]
    return idx


def rewrite(src: Path, dst: Path, pick: Callable[[int], np.ndarray]) -> Path:
    """Copy data set ``src`` to ``dst`` keeping the CSV rows ``pick(n_rows)`` of each file."""
    dst.mkdir()
    manifest = (src / "dataset.toml").read_text()
    (dst / "dataset.toml").write_text(re.sub(r"sample_rate_hz = .*", f"sample_rate_hz = {RATE:.1f}", manifest))
    for csv in sorted(src.glob("*.csv")):
        header, *rows = csv.read_text().splitlines()
        kept = np.asarray(rows)[pick(len(rows))]
        (dst / csv.name).write_text("\n".join([header, *kept]) + "\n")
    return dst


# --------------------------------------------------------------------------- operators


def irregular_times(seed: int = 0, duration: float = 12.0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return irregular(int(duration * FINE) + 1, rng) / FINE


def test_operators_are_canonical_and_survive_casadi(model):
    t = irregular_times()
    exp = Experiment(name="e", file=Path("e.csv"), role="identify", frequency_hz=2.0, t=t, x=-0.1 * t, y=0 * t)
    s = setup(model, exp, 1 / 300, TRUTH)
    for op in (velocity_operator(t), s.sample, s.velocity):
        assert op.has_canonical_format and op.has_sorted_indices
        dense = op.T.toarray()
        assert np.array_equal(np.array(ca.DM(op.T.tocsc())), dense)
    assert s.gaps == exp.gaps == find_gaps(t) and len(s.gaps) == 1
    start, end = s.gaps[0]
    assert start < GAP[0] <= GAP[1] <= end < GAP[1] + 0.1


def test_no_window_and_no_weight_crosses_a_gap():
    t = irregular_times(1)
    ((start, end),) = find_gaps(t)
    d = velocity_operator(t).toarray()
    before, after = t <= start, t >= end
    assert not d[np.ix_(before, after)].any() and not d[np.ix_(after, before)].any()
    w = trapezoid_weights(t)
    assert w.sum() == pytest.approx(t[-1] - t[0] - (end - start), rel=1e-12)
    assert w[t == start][0] == pytest.approx((start - t[before][-2]) / 2)
    # Exact on cubics on every segment, one-sided windows at the gap's edges included.
    np.testing.assert_allclose(d @ (0.3 * t**3 - t), 0.9 * t**2 - 1, atol=1e-8)


# --------------------------------------------------------------------------- estimator accuracy


@pytest.fixture(scope="module")
def swim():
    # The model's exact marker track and speed at 3000 Hz (its RK4 grid).
    return simulate(frequency=2.0, duration=15.0, rate=3000.0, step=1 / 3000, **TRUTH)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_speed_estimate_as_close_at_irregular_times(swim, seed):
    def rms_error(idx: np.ndarray) -> float:
        t = swim.t[idx]
        err = estimate_speed(t, swim.x[idx], swim.y[idx]) - swim.speed[idx]
        return float(np.sqrt(np.mean(err[t > 2.0] ** 2)))  # after the start-up

    n = swim.t.size
    reg = rms_error(regular(n, 3000))
    irr = rms_error(irregular(n, np.random.default_rng(seed), 3000))
    jitter_only = rms_error(irregular(n, np.random.default_rng(seed), 3000, drop=0.0, gap=None))
    # Measured: reg 3.3e-4 m/s (the filter's smoothing of the speed ripple); irr 3.9e-4.
    assert reg < 1e-3
    assert irr < 1.5 * reg
    assert jitter_only < 1.1 * reg


# --------------------------------------------------------------------------- fits


@pytest.fixture(scope="module")
def fine_set(tmp_path_factory):
    runs = [Spec("f1.50", 1.5, heading=0.0), Spec("f2.25", 2.25, heading=1.2), Spec("f3.00", 3.0, heading=2.4)]
    out = tmp_path_factory.mktemp("fine") / "set"
    return make_dataset(out, runs, TRUTH, noise=0.001, seed=3, duration=12.0, rate=FINE, step=1 / FINE)


def test_noisy_fit_of_irregular_data_recovers_truth_like_regular(fine_set, tmp_path):
    rng = np.random.default_rng(5)
    reg = load_dataset(rewrite(fine_set, tmp_path / "regular", regular))
    irr = load_dataset(rewrite(fine_set, tmp_path / "irregular", lambda n: irregular(n, rng)))
    assert all(len(e.gaps) == 1 for e in irr.experiments) and not any(e.gaps for e in reg.experiments)
    fix = {k: TRUTH[k] for k in ("c_f0", "c_f12", "c_f3", "c_d0")}  # keeps it fast; four remain
    fits = {name: Identification(verbose=False, fix=fix).fit(ds) for name, ds in (("reg", reg), ("irr", irr))}
    sigma = {}
    for name, fit in fits.items():
        unc = fit.uncertainty_
        sigma[name] = dict(zip(fit.names_, unc.sigma, strict=True))
        for p in fit.names_:
            # Eight 95% intervals all holding their truth happens only 2 times in 3; within 3 sigma each
            # fails a calibrated fit 0.3% of the time (the coverage itself is bench.coverage's).
            err = abs(fit.params_[p] - TRUTH[p])
            assert err <= 3 * sigma[name][p], (
                f"{name} {p}: {fit.params_[p]:.4g}, truth {TRUTH[p]}, sigma {sigma[name][p]:.3g}"
            )
        assert fit.error_percent_ == pytest.approx(fit.noise_floor_percent_, rel=0.15)
    # c_m is well determined in both. Measured sigma: 0.013 regular, 0.015 irregular with the raw simulated
    # speed; 0.0147 and 0.0244 with the noise-biased comparison (the default), which takes less from the
    # samples whose estimated speed noise is large (one-sided windows at the gap, jittered rows).
    assert sigma["reg"]["c_m"] < 0.1 * TRUTH["c_m"]
    assert sigma["irr"]["c_m"] < 2.0 * sigma["reg"]["c_m"]


def test_identify_cli_on_jittered_data_with_a_gap(tmp_path):
    runs = [Spec("f2.00", 2.0, heading=0.3), Spec("turn", 2.0, b=0.47, role="validate")]
    fine = make_dataset(tmp_path / "fine", runs, TRUTH, noise=0.001, seed=1, duration=12.0, rate=FINE, step=1 / FINE)
    rng = np.random.default_rng(2)
    data = rewrite(fine, tmp_path / "irregular", lambda n: irregular(n, rng, drop=0.0))
    assert [len(e.gaps) for e in load_dataset(data).experiments] == [1, 1]
    fixes = [f"--fix={k}={TRUTH[k]}" for k in ("c_f0", "c_f12", "c_f3", "c_d0", "c_d12", "K_s")]
    out = tmp_path / "out"
    done = subprocess.run(
        [sys.executable, "-m", "werofi_cg.identify", str(data), "--out", str(out), *fixes],
        cwd=ROOT,
        capture_output=True,
        text=True,
    )
    assert done.returncode == 0, done.stderr[-2000:]
    assert (out / "fit.json").is_file()
