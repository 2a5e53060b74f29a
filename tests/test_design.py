"""The design's pieces (design/criterion.py, gaits.py) and its command line's refusals, without a design run."""

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from werofi_cg.design.criterion import (
    Block,
    Box,
    Candidate,
    coefficient_half_widths,
    detection,
    expected_abs,
    noncentrality,
    retune,
    target_noncentrality,
    threshold,
)
from werofi_cg.design.gaits import HEADINGS, grid, spread_heading
from werofi_cg.model import ranges

ROOT = Path(__file__).resolve().parents[1]


def test_expected_abs_is_the_gaussian_mean_absolute_deviation():
    rng = np.random.default_rng(0)
    sigma = np.array([0.5, 1.0, 2.0])
    s = np.array([0.0, 0.7, -3.0])
    eps = rng.normal(0.0, 1.0, size=(400_000, 1)) * sigma
    assert np.allclose(expected_abs(s, sigma), np.mean(np.abs(eps - s), axis=0), rtol=5e-3)
    assert expected_abs(np.zeros(1), np.ones(1))[0] == pytest.approx(math.sqrt(2 / math.pi))


@pytest.mark.parametrize("k", [1, 2])
def test_target_noncentrality_is_where_the_refit_confirms_nine_times_in_ten(k):
    lam = target_noncentrality(k)
    assert detection(lam, k) == pytest.approx(0.9, abs=1e-9)
    assert detection(0.0, k) == 0.0 and detection(10 * lam, k) > 0.999
    assert threshold(k) == 10 + 2 * k


def test_retune_keeps_a_parameter_on_its_bound_from_crossing_it():
    rng = np.random.default_rng(1)
    j0 = rng.normal(size=(200, 3))
    target = j0 @ np.array([1.0, -2.0, 0.5])
    gram, rhs = j0.T @ j0, j0.T @ target
    assert np.allclose(retune(gram, rhs, None), [1.0, -2.0, 0.5])
    free = Box(np.full(3, -np.inf), np.full(3, np.inf))
    assert np.allclose(retune(gram, rhs, free), [1.0, -2.0, 0.5], atol=1e-8)
    on_bound = Box(np.array([-np.inf, 0.0, -np.inf]), np.full(3, np.inf))  # the second may only grow
    delta = retune(gram, rhs, on_bound)
    assert delta[1] >= -1e-12


def test_a_signature_a_re_tuning_mimics_is_not_detected_and_one_it_cannot_is():
    rng = np.random.default_rng(2)
    n = 3000
    t = np.linspace(0, 30, n)
    j0 = np.column_stack([np.ones(n), np.sin(t)])
    w = np.full(n, 30 / n)
    sigma = np.full(n, 0.01)
    cand = Candidate("x", ("x",), (1.0,))
    noise = rng.normal(0, 0.01, 10)

    def blocks(shape):  # ten measured samples and a planned run
        sig = (0.002 * shape)[:, None]
        return [Block(j0[:10], {"x": sig[:10]}, w[:10], sigma[:10], noise), Block(j0, {"x": sig}, w, sigma)]

    assert noncentrality(blocks(np.sin(t)), cand, n_eff=n) < 1e-6
    lam = noncentrality(blocks(np.sin(3 * t)), cand, n_eff=n)
    # Small signature: LR ~ n_eff sum w s^2 / sigma / sum w sigma = n * mean(s^2) / sigma^2.
    assert lam == pytest.approx(n * 0.5 * 0.002**2 / 0.01**2, rel=0.1)


def test_a_coefficients_half_width_is_the_least_absolute_deviation_limit():
    # One parameter, Gaussian noise sigma, unit weights: the LAD estimator's variance is
    # (pi/2) sigma^2 / sum J^2 (the median's efficiency). A second column that nearly repeats the
    # first (a coefficient traded off against another) widens it by 1/sqrt(1 - rho^2).
    rng = np.random.default_rng(3)
    j = rng.normal(size=(400, 1))
    sigma = np.full(400, 0.02)
    one = Block(j, {}, np.ones(400), sigma)
    expected = 1.959964 * math.sqrt(math.pi / 2 * 0.02**2 / float(j[:, 0] @ j[:, 0]))
    assert coefficient_half_widths([one], [0], 1.0)[0] == pytest.approx(expected, rel=1e-5)
    other = 0.99 * j[:, 0] + 0.01 * rng.normal(size=400)
    two = Block(np.column_stack([j[:, 0], other]), {}, np.ones(400), sigma)
    rho = float(np.corrcoef(j[:, 0], other)[0, 1])
    assert coefficient_half_widths([two], [0], 1.0)[0] == pytest.approx(expected / math.sqrt(1 - rho**2), rel=0.02)


def test_grid_stays_in_the_operating_range_and_headings_spread():
    for g in grid():
        for key, v in (("frequency", g.frequency_hz), ("amplitude", g.amplitude_m), ("bias", g.bias_rad)):
            assert ranges.check(key, v, key) is None
    assert spread_heading([]) == 0.0
    assert spread_heading([0.0]) == pytest.approx(math.pi)
    h = spread_heading([0.0, math.pi])
    assert h in HEADINGS and min(abs(h - math.pi / 2), abs(h - 3 * math.pi / 2)) < 1e-12


def _design(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "werofi_cg.design", *args], cwd=ROOT, capture_output=True, text=True, timeout=300
    )


def test_help_explains_the_method():
    done = _design("--help")
    assert done.returncode == 0
    assert "T-optimal" in done.stdout and "re-tuning" in done.stdout and "servo limits" in done.stdout
    assert "D_s-optimal" in done.stdout and "c_f3" in done.stdout  # baseline coefficients, too


@pytest.mark.parametrize(
    "args, said",
    [
        (["--budget", "0"], "--budget"),
        (["--budget", "x"], "--budget"),
        (["--duration", "-5"], "--duration"),
        (["--duration", "5000"], "--duration"),
        (["--duration", "nan"], "--duration"),
        (["--max-torque", "0"], "--max-torque"),
        (["--max-power", "inf"], "--max-power"),
        (["--candidates", "c_n,,c_s"], "--candidates"),
        (["--candidates", "no_such_effect"], "no_such_effect"),
        (["--candidates", "c_f3,c_n"], "c_f3 is a baseline coefficient and c_n is not"),
        (["--fit", ""], "--fit"),
        (["--bogus"], "--bogus"),
    ],
)
def test_bad_options_are_one_line_and_exit_2_before_any_work(tmp_path, args, said):
    out = tmp_path / "out"
    done = _design("--out", str(out), "--quiet", *args)
    assert done.returncode == 2, done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and said in lines[0]
    assert not out.exists()


def test_a_design_json_it_did_not_write_is_kept(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "design.json").write_text("mine\n")
    done = _design("--out", str(out), "--quiet", "--force")
    assert done.returncode == 2 and "design.json" in done.stderr
    assert (out / "design.json").read_text() == "mine\n"
