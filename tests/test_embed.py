"""generated/ embeds with gcc and libm alone: the example C program agrees with the Python runtime."""

import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from werofi_cg.model.simulation import marker_track

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.skipif(shutil.which("gcc") is None, reason="needs gcc")
def test_example_c_program_matches_python(model, tmp_path):
    exe = tmp_path / "swim10"
    gen = ROOT / "generated"
    subprocess.run(
        [
            "gcc",
            "-O2",
            "-std=c99",
            "-Wall",
            "-Werror",
            f"-I{gen}",
            str(ROOT / "examples" / "swim10.c"),
            str(gen / "werofi.c"),
            str(gen / "werofi_sim.c"),
            "-lm",
            "-o",
            str(exe),
        ],
        check=True,
    )
    lines = dict(
        line.split(" ", 1)
        for line in subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout.splitlines()
    )
    final = np.array(lines["final_state"].split(), dtype=float)
    mean_speed = float(lines["mean_speed_last_second"])

    p = model.params()
    traj, failed = model.simulate_steps(np.zeros(14), p, 1 / 300, 3000)
    assert failed == 0
    np.testing.assert_allclose(final, traj[-1], rtol=1e-12, atol=1e-12)
    _, speed = marker_track(model, traj[-300:], p)
    assert mean_speed == pytest.approx(speed.mean(), rel=1e-12)
    assert final[0] < -0.5  # it swam forward (-X) in 10 s
