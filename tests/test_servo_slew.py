"""The second worked user effect, examples/effects/servo_slew.py: a rate-limited servo.

1. Its describing function against an ideal rate limiter simulated sample by sample
   (a sine in, the fundamental of what comes out): gain within 1%, lag within 0.05 rad.
2. Through the command lines, as a user would: ``synth --effects`` derives and compiles the
   extended model on first use and writes runs made with the limit on; ``identify
   --effects ... --free t_60`` brings the error to the noise floor and brackets the truth,
   where the library's model (t_60 held at 0) cannot. And the extended model shows what
   tells the limit from servo_bandwidth: its loss depends on the amplitude, not only on f.
"""

import importlib.util
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import sympy as sp

from werofi_cg.model.chunks import over_states
from werofi_cg.model.compiled import CompiledModel
from werofi_cg.model.simulation import experiment_params, initial_state

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples" / "effects"
T_60 = 0.12
TRUTH = ["--set", "c_m=0.2", "--set", "c_f0=0.1", "--set", "c_d0=2.0", "--set", "c_d12=6.0", "--set", f"t_60={T_60}"]
# Three frequencies at 9 cm and a second amplitude at 4 Hz: the limit bites at 4 and 5 Hz only.
RUNS = ["--experiment", "f=2,a=0.09,duration=10", "--experiment", "f=4,a=0.09,heading=2,duration=10"]
RUNS += ["--experiment", "f=5,a=0.09,heading=4,duration=10"]
RUNS += ["--experiment", "name=f4a6,f=4,a=0.06,heading=1,duration=10"]


def _example():
    spec = importlib.util.spec_from_file_location("servo_slew_example", EXAMPLES / "servo_slew.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def rate_limited(rho: float, per_period: int = 4000, periods: int = 4) -> complex:
    """Fundamental of an ideal rate limiter (limit 1/rho per radian of phase) driven by sin(theta)."""
    theta = np.linspace(0.0, 2 * np.pi * periods, per_period * periods + 1)
    step = (theta[1] - theta[0]) / rho
    u = np.sin(theta)
    y = np.empty_like(u)
    y[0] = 0.0
    for k in range(len(u) - 1):
        y[k + 1] = y[k] + min(max(u[k + 1] - y[k], -step), step)
    last, out = theta[-per_period - 1 : -1], y[-per_period - 1 : -1]
    return 2 * np.mean(out * np.exp(-1j * (last - np.pi / 2)))  # = gain e^{-j lag} for a sine input


def test_describing_function_matches_a_simulated_rate_limiter():
    rho = sp.Symbol("rho")
    gain, lag = (sp.lambdify(rho, e, "math") for e in _example().describing_function(rho))
    for r in (0.3, 0.8, 1.0, 1.2, 1.5, 1.8, 2.2, 3.0, 4.5, 6.0):
        exact = rate_limited(r)
        assert gain(r) == pytest.approx(abs(exact), rel=0.01), r
        assert lag(r) == pytest.approx(-np.angle(exact), abs=0.05), r
    assert gain(0.0) == 1.0 and lag(0.0) == 0.0  # off at rest and at t_60 = 0: the reel follows
    assert gain(10.0) == pytest.approx(4 / (10 * np.pi), rel=1e-3)  # the triangle wave's fundamental


def run(env, cwd, *args: str) -> subprocess.CompletedProcess:
    done = subprocess.run([sys.executable, "-m", *args], cwd=cwd, env=env, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    return done


@pytest.fixture(scope="module")
def slew(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("slew")
    env = {k: v for k, v in os.environ.items() if not k.startswith("WEROFI_")} | {"WEROFI_CACHE": str(tmp / "cache")}
    noise = ["--seed", "3", "--rate", "100", "--noise", "0.0005"]
    done = run(env, tmp, "werofi_cg.synth", "--out", "data", *RUNS, *TRUTH, *noise, "--effects", str(EXAMPLES))
    assert "deriving the model with servo_slew" in done.stderr  # derived on first use
    return env, tmp


def fit(env, tmp, out: str, *args: str) -> dict:
    run(env, tmp, "werofi_cg.identify", "data", "--out", out, "--quiet", "--effects", str(EXAMPLES), *args)
    return json.loads((tmp / out / "fit.json").read_text())


@pytest.mark.slow
def test_identify_frees_the_slew_limit_and_brackets_it(slew):
    env, tmp = slew
    # Off at 0 its first derivative vanishes (the gain is flat below the limit), so the fit
    # starts from a plausible servo, as a user would.
    with_limit = fit(env, tmp, "with", "--free", "t_60", "--start", "t_60=0.08")
    lo, hi = with_limit["ci95"]["t_60"]
    assert lo <= T_60 <= hi and hi - lo < 0.2 * T_60
    assert with_limit["error_percent"] < 1.1 * with_limit["noise_floor_percent"]
    without = fit(env, tmp, "without")
    assert without["parameters"].get("t_60", 0.0) == 0.0
    assert without["error_percent"] > 3 * without["noise_floor_percent"]


@pytest.mark.slow
@pytest.mark.slow
def test_the_limits_loss_depends_on_the_amplitude_the_bandwidths_does_not(slew, monkeypatch):
    env, tmp = slew
    monkeypatch.setenv("WEROFI_CACHE", env["WEROFI_CACHE"])  # the model synth compiled, in the scratch cache
    (generated,) = [m for m in (Path(env["WEROFI_CACHE"]) / "models").iterdir() if (m / "manifest.json").is_file()]
    model = CompiledModel(generated)
    loss = {}
    for name, value in (("t_60", T_60), ("tau_s", 0.03)):
        for a in (0.06, 0.09):
            p = experiment_params(model, 4.0, a, 0.0, None, **{name: value})
            states = model.simulate_steps(initial_state(model, p), p, 1 / 800, 8000, with_start=True)[0][-400:]
            reel = over_states(model, "shape", states, p)["A"][:, 0]
            loss[name, a] = np.ptp(reel) / (2 * states[:, model.state_index("chi1")].mean())
    assert loss["tau_s", 0.06] == pytest.approx(loss["tau_s", 0.09], rel=2e-3)  # the lag: f alone
    assert loss["t_60", 0.06] > loss["t_60", 0.09] + 0.1  # the limit: the smaller swing keeps up better
