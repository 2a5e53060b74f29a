"""The README's walkthrough: an effect outside the library, found missing, added, and the error falls.

examples/effects/tether_drag.py is one more effect file; WEROFI_EXTRA_EFFECTS puts it in the
library of a model generated into a scratch folder (the same as dropping the file into
codegen/effects/ and running `make codegen`).
"""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
TRUTH = ["--set", "c_m=0.2", "--set", "c_f0=0.1", "--set", "c_d0=2.0", "--set", "c_d12=6.0"]


def run(env, *args: str) -> subprocess.CompletedProcess:
    done = subprocess.run([sys.executable, "-m", *args], cwd=ROOT, env=env, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    return done


@pytest.fixture(scope="module")
def tether(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("walk")
    env = os.environ | {
        "WEROFI_EXTRA_EFFECTS": str(ROOT / "examples" / "effects"),
        "WEROFI_GENERATED": str(tmp / "gen"),
        "WEROFI_BUILD": str(tmp / "build"),
    }
    run(env, "codegen", "--out", str(tmp / "gen"))
    run(env, "werofi_cg.build")
    data = tmp / "data"
    run(
        env,
        "werofi_cg.synth",
        "--out",
        str(data),
        "--experiment",
        "f=1,duration=12",
        "--experiment",
        "f=2,heading=2,duration=12",
        "--experiment",
        "f=3,heading=4,duration=12",
        "--set",
        "c_t=0.4",
        *TRUTH,
        "--seed",
        "2",
        "--rate",
        "100",
        "--noise",
        "0.0005",
    )
    return env, tmp, data


def test_the_library_does_not_explain_an_effect_outside_it(tether, tmp_path):
    _, _, data = tether
    run(dict(os.environ), "werofi_cg.diagnose", str(data), "--out", str(tmp_path / "d"), "--quiet", "--top", "2")
    diagnosis = json.loads((tmp_path / "d" / "diagnosis.json").read_text())
    assert diagnosis["error_percent"] > 1.2 * diagnosis["noise_floor_percent"]
    assert diagnosis["best"] is None
    assert diagnosis["unexplained"] is True
    html = (tmp_path / "d" / "diagnosis.html").read_text()
    assert "not in the library" in html


def test_adding_the_effect_makes_the_error_fall(tether):
    env, tmp, data = tether
    assert "tether_drag" in [e["name"] for e in json.loads((tmp / "gen" / "manifest.json").read_text())["effects"]]
    run(env, "werofi_cg.identify", str(data), "--out", str(tmp / "without"), "--quiet")
    run(env, "werofi_cg.identify", str(data), "--out", str(tmp / "with"), "--quiet", "--free", "c_t")
    without = json.loads((tmp / "without" / "fit.json").read_text())
    with_ = json.loads((tmp / "with" / "fit.json").read_text())
    assert without["error_percent"] > 1.2 * without["noise_floor_percent"]
    assert with_["error_percent"] < 1.1 * with_["noise_floor_percent"]
    lo, hi = with_["ci95"]["c_t"]
    assert lo <= 0.4 <= hi
    run(env, "werofi_cg.diagnose", str(data), "--out", str(tmp / "diag"), "--quiet", "--top", "1")
    diagnosis = json.loads((tmp / "diag" / "diagnosis.json").read_text())
    assert diagnosis["ranking"][0]["effect"] == "tether_drag"
    assert diagnosis["best"] == "tether_drag"
