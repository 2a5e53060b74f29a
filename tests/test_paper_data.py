"""The bundled data/paper/ set: it loads, and its numbers are the paper's (typed here from the text)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from werofi_cg.measurements.dataset import load_dataset

PAPER = Path(__file__).resolve().parents[1] / "data" / "paper"
L = 0.5585  # body length, Sec. II-A: 558.5 mm
TABLE_III = {  # the identified values lambda*
    "c_m": 0.0100,
    "c_f0": 0.0123,
    "c_f12": 0.5949,
    "c_f3": 1.0000,
    "c_d0": 2.1413,
    "c_d12": 10.00,
    "c_d3": 0.7232,
    "K_s": 1.5867,
}


@pytest.fixture(scope="module")
def paper():
    return load_dataset(PAPER, require_identify=False)


def rows_by_gait(paper):
    return {r.gait: r for r in paper.steady_rows}


def test_it_loads_without_warnings_and_holds_table_iii(paper):
    assert paper.experiments == () and len(paper.steady_rows) == 4 and paper.warnings == ()
    assert paper.fixed.as_dict() == TABLE_III
    assert "Table III" in paper.fixed.reason
    assert {r.role for r in paper.steady_rows} == {"identify"}


def test_the_speeds_are_the_paper_s(paper):
    rows = rows_by_gait(paper)
    turn, one, four, five = (
        rows[g] for g in [(2.0, 0.085, 0.47), (1.0, 0.09, 0.0), (4.0, 0.09, 0.0), (5.0, 0.09, 0.0)]
    )
    assert turn.speed_mps == 0.2916  # Sec. IV-B, measured mean resultant speed of the turn
    assert five.speed_mps == 0.58  # Sec. IV-C: 0.58 m/s at 5 Hz and 9 cm ...
    assert round(five.speed_mps / L, 2) == 1.04  # ... "i.e., 1.04 BL/s"
    assert one.speed_mps == pytest.approx(0.34 * 1.0 * L, abs=5e-5)  # Fig. 8: Sw about 0.34 at 1 Hz, 9 cm
    assert four.speed_mps == pytest.approx(0.91 * L, abs=5e-5)  # Sec. V: 0.91 BL/s at 4 Hz
    for r in rows.values():  # every Sw given is U / (f L)
        assert r.swimming_number == pytest.approx(r.speed_mps / (r.frequency_hz * L), rel=2e-3)


def test_the_trend_the_issue_quotes(paper):
    # Sw at 9 cm falls from 0.34 at 1 Hz to 0.21 at 5 Hz (0.23 at 4 Hz): what the model must explain.
    sw = {r.frequency_hz: r.speed_mps / (r.frequency_hz * L) for r in paper.steady_rows if r.bias_rad == 0}
    assert [round(sw[f], 2) for f in (1.0, 4.0, 5.0)] == [0.34, 0.23, 0.21]


def test_uncertainties_are_conservative_and_said_to_be_ours(paper):
    for r in paper.steady_rows:
        share = r.speed_sd_mps / r.speed_mps
        expected = 0.10 if r.frequency_hz == 4.0 else 0.05  # the 4 Hz amplitude is assumed too
        assert share == pytest.approx(expected, rel=0.01), r.source
        assert "our assumption" in r.source
        assert re.search(r"Sec\. I?[IV]+-?[A-D]?|Fig\. \d+", r.source), r.source


def test_the_servo_powers_of_fig_10(paper):
    one = rows_by_gait(paper)[(1.0, 0.09, 0.0)]
    assert (one.P1_mean_w, one.P2_mean_w, one.P1_ptp_w, one.P2_ptp_w) == (2.72, 2.36, 3.43, 2.46)
    assert "electrical" in one.source and "Fig. 10" in one.source
    others = [r for r in paper.steady_rows if r is not one]
    assert all(r.P1_mean_w is None and r.P1_ptp_w is None for r in others)
