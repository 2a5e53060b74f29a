"""Before/after figures (report/comparison.py) and ``identify --compare`` (report/compare_fits.py).

On synthetic data with a hidden water current: the diagnosis's refit lowers every run's
error and the structure of the residual over the tail-beat phase; the figures are written
and land on diagnosis.html right after the verdict; ``--compare`` draws the same figures
for two fits of one data set and refuses a fit of another data set.
"""

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest

from werofi_cg.cli.common import run
from werofi_cg.cli.identify import main as identify_main
from werofi_cg.diagnose.analysis import analyse
from werofi_cg.diagnose.refits import diagnose
from werofi_cg.identify.fit import Identification
from werofi_cg.measurements.dataset import load_dataset
from werofi_cg.measurements.synth import Spec, make_dataset
from werofi_cg.outputs import claims
from werofi_cg.report.compare_fits import COMPARE_FILES
from werofi_cg.report.comparison import HEADING, KINDS, refit_comparison, refit_section
from werofi_cg.report.fit_report import write_fit
from werofi_cg.report.html import report_sections, write_html

TRUTH = {"c_m": 0.2, "c_f0": 0.1, "c_f12": 0.5, "c_f3": 0.6, "c_d0": 2.0, "c_d12": 6.0, "c_d3": 1.0, "K_s": 1.5}
CURRENT = {"u_cx": 0.02, "u_cy": -0.015}
RUNS = [
    Spec("f1.50", 1.5, heading=0.0),
    Spec("f2.25", 2.25, heading=2.1),
    Spec("f3.00", 3.0, heading=4.2),
    Spec("turn", 2.0, b=0.47, heading=1.0),
]
PNG = b"\x89PNG\r\n\x1a\n"


def _data(root: Path, seed: int = 5, runs: list[Spec] = RUNS):
    root.mkdir(parents=True, exist_ok=True)
    return load_dataset(make_dataset(root / "set", runs, TRUTH | CURRENT, noise=0.001, seed=seed, duration=12.0))


@pytest.fixture(scope="module")
def current(tmp_path_factory):
    """The data set, its diagnosis (baseline fitted, the best candidate refitted) and the comparison."""
    data = _data(tmp_path_factory.mktemp("current"))
    record, base, records = diagnose(data, top=1, verbose=False)
    return data, record, base, records


def test_the_refit_lowers_every_run_and_the_phase_structure(current):
    _, record, base, _ = current
    assert record.best == "water_current"
    c = refit_comparison(record, base)
    row = record.ranking[0]
    # Rebuilt from the ranking row at the refit's parameters: the refit's own error.
    assert math.isclose(c.best.fit.error_percent_, row.error_after_percent, rel_tol=1e-9)
    assert c.best.fit.params_["u_cx"] == pytest.approx(row.parameters["u_cx"], rel=1e-12)
    # A current changes the speed at every heading: every run's after-bar is lower than its before-bar.
    for name, before in c.before.runs.items():
        after = c.best.runs[name]
        assert after.error_percent < before.error_percent, name
    assert c.best.fit.error_percent_ < c.before.fit.error_percent_
    # The residual's structure over the tail-beat phase shrinks where the baseline leaves one.
    tested = [pair for pair in c.phases.values() if pair[0].rms is not None and pair[1].rms is not None]
    assert tested
    assert np.median([after.rms / before.rms for before, after in tested]) < 0.8
    for before, after in tested:
        if before.significant:
            assert after.rms < before.rms, before.name


def test_refit_figures_are_written_and_on_the_page(current, tmp_path):
    _, record, base, records = current
    section = refit_section(record, base, tmp_path)
    heading, said, figures = section
    assert heading == HEADING
    assert [f.name for f in figures] == [f"refit_{k}.png" for k in KINDS]
    for f in figures:
        assert f.read_bytes()[:8] == PNG and f.stat().st_size > 10_000
    assert "water_current" in said[0] and "→" in said[0]
    analysis = analyse(records, record.at_bound, record.error_percent, record.noise_floor_percent)
    sections = report_sections(analysis, [], None, section)
    assert [s[0] for s in sections[:2]] == ["Verdict", HEADING]
    assert report_sections(analysis, [], None) == [s for s in sections if s[0] != HEADING]
    write_html(tmp_path / "diagnosis.html", "t", sections)
    page = (tmp_path / "diagnosis.html").read_text()
    assert page.count("data:image/png;base64,") == len(KINDS) and "refit errors" in page


def test_no_refit_no_section(current, tmp_path):
    _, record, base, _ = current
    unrefitted = [dataclasses.replace(r, refitted=False, delta_aic=None) for r in record.ranking]
    assert refit_section(dataclasses.replace(record, ranking=unrefitted, best=None), base, tmp_path) is None
    assert not list(tmp_path.iterdir())


def _identify(argv: list[str], monkeypatch) -> int:
    # identify owns compare_*.png (outputs OWNED); added here only while the outputs package lacks it.
    owned = claims.OWNED["identify"]
    if "compare_*.png" not in owned:
        monkeypatch.setitem(claims.OWNED, "identify", (*owned, "compare_*.png"))
    return run(identify_main, argv)


def test_compare_draws_two_fits_of_one_data_set(current, tmp_path, monkeypatch, capsys):
    data, _, base, _ = current
    write_fit(tmp_path / "base", base)
    out = tmp_path / "with_current"
    argv = [str(data.root), "--out", str(out), "--free", "u_cx,u_cy", "--compare", str(tmp_path / "base/fit.json")]
    assert _identify([*argv, "--quiet"], monkeypatch) == 0
    printed = capsys.readouterr().out
    for name in COMPARE_FILES:
        assert (out / name).read_bytes()[:8] == PNG, name
    fit = json.loads((out / "fit.json").read_text())
    assert f"{base.error_percent_:.2f}% → {fit['error_percent']:.2f}%" in printed
    assert fit["error_percent"] < base.error_percent_


def test_compare_refuses_a_fit_of_another_data_set(current, tmp_path, monkeypatch, capsys):
    data, _, base, _ = current
    # The same runs, other tracks (another noise draw): only the noise floors can tell.
    other = _data(tmp_path / "seed", seed=6)
    write_fit(tmp_path / "other", Identification(verbose=False).evaluate(other, base.params_))
    # Other runs altogether.
    fewer = _data(tmp_path / "fewer", runs=RUNS[:2])
    write_fit(tmp_path / "fewer_fit", Identification(verbose=False).evaluate(fewer, base.params_))
    # A parameter the model in use lacks (an effect that is not loaded).
    alien = json.loads((tmp_path / "other/fit.json").read_text())
    alien["parameters"]["c_tether"] = 0.1
    (tmp_path / "alien.json").write_text(json.dumps(alien))
    cases = {
        "other/fit.json": "noise floor",
        "fewer_fit/fit.json": "lacks the data set's runs f3.00, turn",
        "alien.json": "c_tether, a parameter the model in use lacks",
    }
    for k, (fit_json, why) in enumerate(cases.items()):
        out = tmp_path / f"out{k}"
        argv = [str(data.root), "--out", str(out), "--compare", str(tmp_path / fit_json), "--quiet"]
        assert _identify(argv, monkeypatch) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "--compare" in err and why in err, err
        assert "another data set" in err or "lacks" in err
        assert not (out / "fit.json").exists()
