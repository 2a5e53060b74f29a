"""`python -m werofi_cg.simulate`: output, summary and every bad input refused in one line."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]


def run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "werofi_cg.simulate", *args], cwd=ROOT, capture_output=True, text=True)


def test_writes_track_and_prints_measures(tmp_path):
    out = tmp_path / "turn.csv"
    done = run("--bias", "0.47", "--duration", "30", "--out", str(out))
    assert done.returncode == 0, done.stderr
    assert "steady speed U = 0.148" in done.stdout
    assert "turning radius" in done.stdout and "swimming number" in done.stdout
    assert out.read_text().splitlines()[0] == "t,x,y,speed,X,Y,Theta,Phi,tau1,tau2,P1,P2,A1,A2"
    data = np.loadtxt(out, delimiter=",", skiprows=1)
    assert data.shape == (30 * 50 + 1, 14)
    # The columns agree with themselves: P_i = tau_i dA_i/dt (central differences of the logged A).
    dadt = np.gradient(data[:, 12:14], data[:, 0], axis=0)
    np.testing.assert_allclose(
        data[5:-5, 10:12], (data[:, 8:10] * dadt)[5:-5], atol=0.02 * np.abs(data[:, 10:12]).max()
    )
    np.testing.assert_allclose(np.diff(data[:, 0]), 0.02, atol=1e-9)
    assert data[0, 1] == pytest.approx(0.1315)  # marker at the head CM, fish at the origin


def test_set_changes_the_model(tmp_path):
    base = run("--duration", "8")
    heavy = run("--duration", "8", "--set", "c_d0=5", "--set", "c_s=0.01")
    assert base.returncode == heavy.returncode == 0
    assert base.stdout != heavy.stdout


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--set", "nope=1"], "unknown parameter 'nope'"),
        (["--set", "c_d0"], "expected NAME=VALUE"),
        (["--set", "c_d0=abc"], "VALUE must be a number"),
        (["--set", "c_m=-0.5"], "'c_m' must be >= 0"),
        (["--duration", "-1"], "duration must be a positive number"),
        (["--step", "0"], "step must be a positive number"),
        (["--rate", "-5"], "rate must be a positive number"),
        (["--frequency", "0"], "frequency must be a positive number"),
        (["--step", "0.05", "--duration", "5"], "too coarse"),
        (["--duration", "abc"], "argument --duration: expected a number"),
    ],
)
def test_bad_input_is_one_line_exit_2(tmp_path, args, message):
    out = tmp_path / "out.csv"
    done = run(*args, "--out", str(out))
    assert done.returncode == 2
    assert message in done.stderr
    assert len(done.stderr.strip().splitlines()) == 1
    assert "Traceback" not in done.stderr
    assert not out.exists()


def test_unwritable_output_is_refused_before_work(tmp_path):
    done = run("--out", str(tmp_path / "missing" / "x.csv"))
    assert done.returncode == 2 and "does not exist" in done.stderr
    done = run("--out", str(tmp_path))
    assert done.returncode == 2 and "is a folder" in done.stderr


def test_python_api():
    import werofi_cg

    swim = werofi_cg.simulate(frequency=3.0, duration=5.0, rate=100.0, c_d0=2.0)
    assert swim.t.shape == swim.x.shape == swim.speed.shape == (501,)
    assert swim.q.shape == (501, 4)
    with pytest.raises(werofi_cg.UsageError, match="unknown parameter"):
        werofi_cg.simulate(duration=1.0, not_a_parameter=1.0)


def test_prints_servo_power_and_cost_of_transport(tmp_path):
    fig = tmp_path / "servo.png"
    done = run("--frequency", "1", "--duration", "30", "--servo-figure", str(fig))
    assert done.returncode == 0, done.stderr
    lines = {ln.split(":")[0]: ln for ln in done.stdout.splitlines()}
    for servo in ("servo 1", "servo 2"):
        assert "mean power" in lines[servo] and "PTP" in lines[servo] and "mean |tau|" in lines[servo]
    cot = next(ln for ln in done.stdout.splitlines() if ln.startswith("COT = "))
    u = float(next(ln for ln in done.stdout.splitlines() if ln.startswith("steady speed U")).split()[4])
    total = float(cot.split("(P1 + P2) = ")[1].split()[0])
    assert float(cot.split()[2]) == pytest.approx(total / u, rel=0.01)  # COT = (P1 + P2) / U
    assert fig.stat().st_size > 10_000
