"""The README's walkthrough: an effect outside the library, found missing, added with one flag.

The user writes one file, ``my_effects/tether_drag.py`` (here: the repo's example), and runs
``python -m werofi_cg.diagnose DATA --effects my_effects``. No environment variable, no
``make codegen``: the extended model is derived in a child process and cached. Every command
runs with a fresh library cache (WEROFI_CACHE) in a scratch folder, so the derivation and the
compilation really happen here.
"""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow  # over 20 s each: `make test-all` runs them

ROOT = Path(__file__).resolve().parents[1]
TRUTH = ["--set", "c_m=0.2", "--set", "c_f0=0.1", "--set", "c_d0=2.0", "--set", "c_d12=6.0"]
RUNS = ["--experiment", "f=1,duration=12", "--experiment", "f=2,heading=2,duration=12"]
RUNS += ["--experiment", "f=3,heading=4,duration=12"]


def run(env, cwd, *args: str) -> subprocess.CompletedProcess:
    done = subprocess.run([sys.executable, "-m", *args], cwd=cwd, env=env, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    return done


@pytest.fixture(scope="module")
def tether(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("walk")
    env = {k: v for k, v in os.environ.items() if not k.startswith("WEROFI_")} | {"WEROFI_CACHE": str(tmp / "cache")}
    run(env, tmp, "werofi_cg.build")  # the library's model too, so that no test's output depends on the order
    (tmp / "my_effects").mkdir()
    shutil.copy(ROOT / "examples" / "effects" / "tether_drag.py", tmp / "my_effects" / "tether_drag.py")
    data = tmp / "data"
    noise = ["--seed", "2", "--rate", "100", "--noise", "0.0005"]
    done = run(env, tmp, "werofi_cg.synth", "--out", str(data), *RUNS, "--set", "c_t=0.4", *TRUTH, *noise,
               "--effects", "my_effects")  # fmt: skip
    assert "deriving the model with tether_drag" in done.stderr  # derived once, on first use
    return env, tmp, data


def test_the_library_does_not_explain_an_effect_outside_it(tether, tmp_path):
    env, tmp, data = tether
    run(env, tmp, "werofi_cg.diagnose", str(data), "--out", str(tmp_path / "d"), "--quiet", "--top", "2")
    diagnosis = json.loads((tmp_path / "d" / "diagnosis.json").read_text())
    assert diagnosis["error_percent"] > 1.2 * diagnosis["noise_floor_percent"]
    assert diagnosis["best"] is None
    assert diagnosis["unexplained"] is True
    html = (tmp_path / "d" / "diagnosis.html").read_text()
    assert "not in the library" in html


def test_one_flag_adds_the_effect_and_the_error_falls(tether):
    env, tmp, data = tether
    # The README's second step, exactly: the cached model is reused (no second derivation).
    done = run(env, tmp, "werofi_cg.diagnose", str(data), "--effects", "my_effects", "--out", "diag", "--top", "1")
    assert "deriving" not in done.stderr
    diagnosis = json.loads((tmp / "diag" / "diagnosis.json").read_text())
    assert diagnosis["ranking"][0]["effect"] == "tether_drag"
    assert diagnosis["best"] == "tether_drag"
    row = diagnosis["ranking"][0]
    assert row["error_after_percent"] < 1.1 * diagnosis["noise_floor_percent"] < row["error_before_percent"]
    lo, hi = row["ci95"]["c_t"]
    assert lo <= 0.4 <= hi


def test_fit_files_record_the_model_and_refuse_a_model_that_lacks_their_parameters(tether):
    env, tmp, data = tether
    run(env, tmp, "werofi_cg.identify", str(data), "--out", "with", "--quiet", "--free", "c_t",
        "--effects", "my_effects")  # fmt: skip
    fit = json.loads((tmp / "with" / "fit.json").read_text())
    assert fit["model"]["effects"] == ["my_effects"] and fit["model"]["effect_files"] == ["tether_drag.py"]
    assert "tether_drag" in fit["model"]["effects_in_model"]
    assert fit["error_percent"] < 1.1 * fit["noise_floor_percent"]
    # The library's model has no c_t: a diagnosis from this fit without --effects is refused, saying why.
    done = subprocess.run(
        [sys.executable, "-m", "werofi_cg.diagnose", str(data), "--fit", "with/fit.json", "--out", "x"],
        cwd=tmp, env=env, capture_output=True, text=True,
    )  # fmt: skip
    assert done.returncode == 2 and "--effects" in done.stderr and "c_t" in done.stderr
    assert len(done.stderr.strip().splitlines()) == 1 and not (tmp / "x").exists()
