"""``python -m werofi_cg.compare`` and the equal amplitude it compares the designs at.

Amplitude (docs/fishes.md, Amplitude): half the tail tip's lateral excursion in the head
frame over a steady CPG cycle, passive joints at rest. For the serial fish it is checked
against the forward kinematics written out by hand; both fishes are matched to it; the
reference frequency matters exactly when a servo effect depends on frequency. The command's
outputs are checked for what they say (columns, values against a swim of the same gait,
verdicts), for being the same whatever runs the gaits and after a resume, and its refusals
for being one line with nothing written.
"""

from __future__ import annotations

import csv
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import brentq

from werofi_cg.errors import UsageError
from werofi_cg.model.amplitude import match_amplitude
from werofi_cg.model.compiled import compiled
from werofi_cg.model.fishes import load_fish

ROOT = Path(__file__).resolve().parents[1]
SHARK = ROOT / "fishes" / "robotshark.toml"
#: The CPG's stable phase lock xi_2 - xi_1 (docs/model.md, Actuation), and Table I's amplitudes.
LOCK, GAMMA = -1.197, (0.66, 0.57)


@pytest.fixture(scope="module")
def shark():
    return load_fish("robotshark", quiet=True)


def hand_tip_amplitude(k: float) -> float:
    """The serial fish's tail-tip amplitude by hand: joints k A_1, 0, 0, k A_2 on links of 75, 75, 75, 135.5 mm."""
    phase = np.linspace(0, 2 * np.pi, 20001)
    first = k * GAMMA[0] * np.cos(phase)
    last = first + k * GAMMA[1] * np.cos(phase + LOCK)
    y = 3 * 0.075 * np.sin(first) + 0.1355 * np.sin(last)
    return float((y.max() - y.min()) / 2)


def test_the_serial_fish_is_matched_to_the_amplitude_its_kinematics_give(shark):
    m = match_amplitude(shark, 0.085, 1.0)
    assert m.scale == "k_servo" and m.tip == pytest.approx(0.085, rel=1e-6)
    by_hand = brentq(lambda k: hand_tip_amplitude(k) - 0.085, 0.1, 1.0, xtol=1e-12)
    assert m.value == pytest.approx(by_hand, rel=2e-3)  # the phase lock is known to 3 digits
    assert m.command == 0.085  # its CPG runs at the command of a, as WE-Rofi's does
    # The default in its file is that value, to the digits written there.
    assert shark.param_info["k_servo"].default == pytest.approx(m.value, rel=1e-3)


def test_werofi_is_matched_by_its_cpg_and_its_wire_gain_gives_the_papers_amplitude():
    m = match_amplitude(compiled(), 0.085, 1.0)
    assert m.scale == "cpg" and m.tip == pytest.approx(0.085, rel=1e-6)
    # k = 0.67 was chosen so that Table I's gamma gives 8.5 cm (docs/model.md): the command is a itself.
    assert m.command == pytest.approx(0.085, rel=5e-3)


def test_the_reference_frequency_matters_only_with_a_servo_that_depends_on_frequency(shark):
    plain = [match_amplitude(shark, 0.085, f).value for f in (1.0, 4.0)]
    assert plain[1] == pytest.approx(plain[0], rel=1e-6)
    lagging = [match_amplitude(shark, 0.085, f, tau_s=0.05).value for f in (1.0, 4.0)]
    # A first-order servo falls short of its command as f rises: a larger gain reaches the same tip.
    assert lagging[1] > 1.2 * lagging[0] > 1.2 * plain[0]


def test_an_amplitude_beyond_a_servos_travel_is_refused(tmp_path):
    path = tmp_path / "stiff.toml"
    path.write_text(SHARK.read_text().replace('angle_limit = "90 deg"', 'angle_limit = "10 deg"'))
    with pytest.raises(UsageError, match=r"reaches at most 0\.0\d+ m .*servo1 at its 10 deg limit"):
        match_amplitude(load_fish(path, quiet=True), 0.12, 1.0)


def compare(*args: str, cwd: Path = ROOT) -> subprocess.CompletedProcess:
    cmd = [sys.executable, "-m", "werofi_cg.compare", "--quiet", *args]
    return subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, timeout=600)


@pytest.fixture(scope="module")
def default_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("compare") / "out"
    done = compare("--out", str(out))
    assert done.returncode == 0, done.stderr
    return out, done


def rows(out: Path) -> list[dict[str, str]]:
    with open(out / "compare.csv", newline="") as fh:
        return list(csv.DictReader(fh))


def test_the_default_comparison_writes_its_table_figures_and_verdicts(default_run):
    out, done = default_run
    assert sorted(p.name for p in out.iterdir() if not p.name.startswith(".")) == sorted(
        ["compare.csv", "compare.json", "verdicts.md", "servo_power.png", "speed_cot.png"]
    )
    table = rows(out)
    assert [(r["design"], float(r["f_Hz"])) for r in table] == [
        (d, f) for d in ("WE-Rofi", "RobotShark-like") for f in (1.0, 2.0, 3.0, 4.0)
    ]
    for r in table:
        assert float(r["amplitude_m"]) == pytest.approx(0.085, rel=1e-5)
        assert float(r["U_BL_s"]) == pytest.approx(float(r["U_m_s"]) / (0.5585 if r["design"] == "WE-Rofi" else 0.65))
        assert float(r["Sw"]) == pytest.approx(float(r["U_BL_s"]) / float(r["f_Hz"]))
        last = "2" if r["design"] == "WE-Rofi" else "4"
        assert float(r["balance_mech"]) == pytest.approx(float(r["P1_mean_W"]) / float(r[f"P{last}_mean_W"]))
        assert r["settled"] == "true" and r["limit_exceeded"] == "none"
        if r["design"] == "WE-Rofi":
            assert r["P3_mean_W"] == "" and r["tau4_mean_abs_Nm"] == ""  # two servos only
        else:
            assert float(r["P2_mean_W"]) == 0.0 and float(r["tau2_mean_abs_Nm"]) > 0  # held: torque, no work
    for name in ("servo_power.png", "speed_cot.png"):
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    verdicts = (out / "verdicts.md").read_text()
    for claim in ("Claim 1, load balance", "Claim 2, power smoothness", "Claim 3, frequency and COT"):
        assert claim in verdicts and claim in done.stdout
    assert verdicts.count("in the model.") >= 7 and "P0 = 0.5, c_cu = 2, eta = 0.6, regen = 0" in verdicts
    assert "8.88/2.99" in verdicts and "mechanical" in verdicts and "electrical" in verdicts


def test_a_row_is_the_swim_of_its_gait(default_run):
    # The WE-Rofi row at 2 Hz against the sweep's own settled gait at the same command.
    from werofi_cg.sweep.gait import GaitSettings, run_gait
    from werofi_cg.sweep.grid import Gait

    out, _ = default_run
    (row,) = [r for r in rows(out) if r["design"] == "WE-Rofi" and float(r["f_Hz"]) == 2.0]
    command = match_amplitude(compiled(), 0.085, 1.0).command
    want = run_gait(Gait(0, 2.0, command, 0.0), GaitSettings())
    assert float(row["U_m_s"]) == pytest.approx(want.U, rel=1e-9)
    assert float(row["P1_mean_W"]) == pytest.approx(want.P1, rel=1e-9)
    assert float(row["P2_ptp_W"]) == pytest.approx(want.PTP2, rel=1e-9)
    assert float(row["COT_J_m"]) == pytest.approx(want.COT, rel=1e-9)


def test_the_same_table_whatever_runs_the_gaits_and_after_a_resume(default_run, tmp_path):
    out, _ = default_run
    serial = compare("--out", str(tmp_path / "serial"), "--workers", "1")
    assert serial.returncode == 0, serial.stderr
    resumed = subprocess.run(
        [sys.executable, "-m", "werofi_cg.compare", "--out", str(tmp_path / "resumed"), "--resume"],
        cwd=ROOT,
        capture_output=True,
        text=True,
    )
    assert resumed.returncode == 0 and "resuming: 9 of 9 gaits already computed" in resumed.stderr
    for other in ("serial", "resumed"):
        assert (tmp_path / other / "compare.csv").read_bytes() == (out / "compare.csv").read_bytes()


def refused(done: subprocess.CompletedProcess, out: Path, message: str) -> None:
    assert done.returncode == 2, done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in done.stderr and message in lines[0], done.stderr
    assert not out.exists()


def _variant(tmp_path: Path, old: str, new: str, count: int = -1) -> Path:
    path = tmp_path / "variant.toml"
    path.write_text(SHARK.read_text().replace(old, new, count))
    return path


def test_a_malformed_fish_is_refused_in_one_line_with_nothing_written(tmp_path):
    bad = _variant(tmp_path, 'mass = "0.150 kg"', 'mass = "-0.150 kg"', 1)
    out = tmp_path / "out"
    refused(compare("--fish", "werofi", "--fish", str(bad), "--out", str(out)), out, f"{bad}: link 'L1': mass: must be")


def test_an_amplitude_a_design_cannot_reach_is_refused_in_one_line(tmp_path):
    stiff = _variant(tmp_path, 'angle_limit = "90 deg"', 'angle_limit = "10 deg"')
    out = tmp_path / "out"
    refused(
        compare("--fish", "werofi", "--fish", str(stiff), "--amplitude", "0.12", "--out", str(out)),
        out,
        "reaches at most",
    )


@pytest.mark.parametrize(
    "args, message",
    [
        (["--fish", "werofi"], "at least two designs"),
        (["--fish", "nowhere.toml", "--fish", "werofi"], "no such fish description file"),
        (["--frequency", "4:1:4"], "reversed"),
        (["--amplitude", "0.5"], "outside the accepted range"),
        (["--servo-loss", "eta=1.5"], "eta must be in (0, 1]"),
    ],
    ids=["one_design", "missing_file", "reversed_axis", "amplitude_range", "loss_parameter"],
)
def test_bad_options_are_refused_in_one_line(tmp_path, args, message):
    out = tmp_path / "out"
    refused(compare(*args, "--out", str(out)), out, message)


def test_an_earlier_comparison_is_kept_without_force(default_run):
    out, _ = default_run
    before = (out / "compare.csv").read_bytes()
    done = compare("--out", str(out))
    assert done.returncode == 2 and len(done.stderr.strip().splitlines()) == 1
    assert (out / "compare.csv").read_bytes() == before


@pytest.mark.slow
def test_a_dask_cluster_gives_the_same_table(default_run, tmp_path):
    out, _ = default_run
    done = compare("--out", str(tmp_path / "dask"), "--scheduler", "local:2")
    assert done.returncode == 0, done.stderr
    assert (tmp_path / "dask" / "compare.csv").read_bytes() == (out / "compare.csv").read_bytes()


def test_compare_answers_help():
    done = subprocess.run(
        [sys.executable, "-m", "werofi_cg.compare", "--help"], cwd=ROOT, capture_output=True, text=True
    )
    assert done.returncode == 0 and "python -m werofi_cg.compare" in done.stdout and "--resume" in done.stdout
